// ~710 lines: one table of bad inputs, each case a few lines; splitting it would scatter the table.
//! A table of bad inputs, each run in-process on a fresh instance of the built libpgep.so:
//! the expected status, no crash, and a log message that names the variable or function.

mod fmi_common;
use fmi_common::*;
use pgep::fmi2::vars::vr;
use std::ffi::{c_char, c_int, c_void};
use std::ptr::{null, null_mut};

type Run = fn(&Fmu) -> c_int;

struct Case {
    name: &'static str,
    run: Run,
    status: c_int,
    /// Text the error message must contain (None: no instance to log with).
    needle: Option<&'static str>,
}

fn init(f: &Fmu) {
    f.init(Some(0.1));
}

fn state_bytes(f: &Fmu) -> Vec<u8> {
    init(f);
    f.run(0.0, 0.01, 1e-3, &[vr::V]);
    let st = f.get_state();
    let b = f.serialize(st);
    f.free_state(st);
    b
}

fn deser(f: &Fmu, b: &[u8]) -> c_int {
    let (s, st) = f.deserialize(b);
    if !st.is_null() {
        f.free_state(st);
    }
    s
}

fn api<'a>(f: &'a Fmu) -> &'a Api {
    &f.fmi.api
}

const CASES: &[Case] = &[
    Case {
        name: "N = 0",
        run: |f| f.set_int(vr::N, 0),
        status: ERROR,
        needle: Some("N = 0"),
    },
    Case {
        name: "N = 9",
        run: |f| f.set_int(vr::N, 9),
        status: ERROR,
        needle: Some("N = 9"),
    },
    Case {
        name: "v0 = NaN",
        run: |f| f.set_real(vr::V0, f64::NAN),
        status: ERROR,
        needle: Some("v0"),
    },
    Case {
        name: "v0 = +Inf",
        run: |f| f.set_real(vr::V0, f64::INFINITY),
        status: ERROR,
        needle: Some("v0"),
    },
    Case {
        name: "v0 = -Inf",
        run: |f| f.set_real(vr::V0, f64::NEG_INFINITY),
        status: ERROR,
        needle: Some("v0"),
    },
    Case {
        // v0 = 0 is a valid launch from rest (spec §17.4); a negative speed is refused
        name: "v0 = -1 m/s",
        run: |f| f.set_real(vr::V0, -1.0),
        status: ERROR,
        needle: Some("v0"),
    },
    Case {
        name: "T_md = NaN",
        run: |f| f.set_real(vr::T_MD, f64::NAN),
        status: ERROR,
        needle: Some("T_md"),
    },
    Case {
        name: "T_md above the motor envelope",
        run: |f| f.set_real(vr::T_MD, 300.0),
        status: ERROR,
        needle: Some("T_md"),
    },
    Case {
        name: "tsrbm_dt = 0",
        run: |f| f.set_real(vr::TSRBM_DT, 0.0),
        status: ERROR,
        needle: Some("tsrbm_dt"),
    },
    Case {
        name: "backlash_sun < 0",
        run: |f| f.set_real(vr::BACKLASH_SUN, -1e-5),
        status: ERROR,
        needle: Some("backlash_sun"),
    },
    Case {
        name: "distribution = 0",
        run: |f| f.set_int(vr::DISTRIBUTION, 0),
        status: ERROR,
        needle: Some("distribution"),
    },
    Case {
        name: "shaper = 6",
        run: |f| f.set_int(vr::SHAPER, 6),
        status: ERROR,
        needle: Some("shaper"),
    },
    Case {
        name: "mesh_stiffness_scale = 25",
        run: |f| f.set_real(vr::MESH_STIFFNESS_SCALE, 25.0),
        status: ERROR,
        needle: Some("mesh_stiffness_scale"),
    },
    Case {
        name: "tsrbm_c1 = Inf",
        run: |f| f.set_real(vr::TSRBM_C1, f64::INFINITY),
        status: ERROR,
        needle: Some("tsrbm_c1"),
    },
    Case {
        name: "vehicle_mass = 1e30 (past the declared max)",
        run: |f| f.set_real(vr::VEHICLE_MASS, 1e30),
        status: ERROR,
        needle: Some("vehicle_mass = 1e30 kg is outside [100, 100000] kg"),
    },
    Case {
        name: "wheel_radius = 5 m (past the declared max)",
        run: |f| f.set_real(vr::WHEEL_RADIUS, 5.0),
        status: ERROR,
        needle: Some("wheel_radius = 5 m is outside [0.05, 2] m"),
    },
    Case {
        name: "motor_rotor_inertia = 1e3 (past the declared max)",
        run: |f| f.set_real(vr::MOTOR_ROTOR_INERTIA, 1e3),
        status: ERROR,
        needle: Some("motor_rotor_inertia = 1000 kg.m2 is outside [0, 10] kg.m2"),
    },
    Case {
        name: "v0 = 100 m/s (above the declared max; 0 is a launch from rest, §17.4)",
        run: |f| f.set_real(vr::V0, 100.0),
        status: ERROR,
        needle: Some("v0 = 100 m/s is outside [0, 83.33333333333333] m/s"),
    },
    Case {
        name: "T_md inside the declared range but outside the motor envelope",
        run: |f| f.set_real(vr::T_MD, 1000.0),
        status: ERROR,
        needle: Some("envelope"),
    },
    Case {
        name: "shaper = 6 names the range",
        run: |f| f.set_int(vr::SHAPER, 6),
        status: ERROR,
        needle: Some("shaper = 6 is outside [0, 5]"),
    },
    Case {
        name: "inconsistent parameters (hub inertia) found at exit",
        run: |f| {
            assert_eq!(f.set_bool(vr::DRIVELINE_COMPLIANCE, true), OK);
            assert_eq!(f.set_real(vr::FRONT_HUB_INERTIA, 1e6), OK);
            assert_eq!(f.setup(None), OK);
            assert_eq!(f.enter(), OK);
            f.exit()
        },
        status: ERROR,
        needle: Some("front_hub_inertia"),
    },
    Case {
        name: "unknown vr in fmi2SetReal",
        run: |f| f.set_real(999_999, 1.0),
        status: ERROR,
        needle: Some("999999"),
    },
    Case {
        name: "unknown vr in fmi2GetReal",
        run: |f| {
            init(f);
            f.get_reals(&[vr::V, 999_999]).0
        },
        status: ERROR,
        needle: Some("999999"),
    },
    Case {
        name: "Integer vr in fmi2GetReal",
        run: |f| {
            init(f);
            f.get_reals(&[vr::N]).0
        },
        status: ERROR,
        needle: Some("Integer variable N"),
    },
    Case {
        name: "Real vr in fmi2SetInteger",
        run: |f| f.set_int(vr::V0, 3),
        status: ERROR,
        needle: Some("Real variable v0"),
    },
    Case {
        name: "Real vr in fmi2SetBoolean",
        run: |f| f.set_bool(vr::T_MD, true),
        status: ERROR,
        needle: Some("T_md"),
    },
    Case {
        name: "setting an output",
        run: |f| f.set_real(vr::V, 1.0),
        status: ERROR,
        needle: Some("v (vr 100) is an output"),
    },
    Case {
        name: "fixed parameter after initialization",
        run: |f| {
            init(f);
            f.set_int(vr::N, 3)
        },
        status: ERROR,
        needle: Some("N (vr 1) is a fixed parameter"),
    },
    Case {
        name: "String variable",
        run: |f| {
            let v = vr::V;
            let s = cstr("x");
            let p = s.as_ptr();
            unsafe { (api(f).fmi2SetString)(f.c, &v, 1, &p) }
        },
        status: ERROR,
        needle: Some("not a String"),
    },
    Case {
        name: "negative step",
        run: |f| {
            init(f);
            f.step(0.0, -1e-3)
        },
        status: ERROR,
        needle: Some("communicationStepSize"),
    },
    Case {
        name: "zero step",
        run: |f| {
            init(f);
            f.step(0.0, 0.0)
        },
        status: ERROR,
        needle: Some("communicationStepSize"),
    },
    Case {
        name: "NaN step",
        run: |f| {
            init(f);
            f.step(0.0, f64::NAN)
        },
        status: ERROR,
        needle: Some("communicationStepSize"),
    },
    Case {
        name: "step past the stop time",
        run: |f| {
            init(f);
            f.run(0.0, 0.1, 1e-2, &[vr::V]);
            f.step(0.1, 1e-3)
        },
        status: ERROR,
        needle: Some("stop time"),
    },
    Case {
        name: "wrong currentCommunicationPoint",
        run: |f| {
            init(f);
            f.step(0.05, 1e-3)
        },
        status: ERROR,
        needle: Some("currentCommunicationPoint"),
    },
    Case {
        name: "fmi2DoStep before initialization",
        run: |f| f.step(0.0, 1e-3),
        status: ERROR,
        needle: Some("fmi2DoStep: illegal call sequence"),
    },
    Case {
        name: "fmi2DoStep in initialization mode",
        run: |f| {
            assert_eq!(f.enter(), OK);
            f.step(0.0, 1e-3)
        },
        status: ERROR,
        needle: Some("fmi2DoStep: illegal call sequence: not allowed in state initializationMode"),
    },
    Case {
        name: "exit without enter",
        run: |f| f.exit(),
        status: ERROR,
        needle: Some("fmi2ExitInitializationMode: illegal"),
    },
    Case {
        name: "enter twice",
        run: |f| {
            assert_eq!(f.enter(), OK);
            f.enter()
        },
        status: ERROR,
        needle: Some("fmi2EnterInitializationMode: illegal"),
    },
    Case {
        name: "setup after initialization",
        run: |f| {
            init(f);
            f.setup(None)
        },
        status: ERROR,
        needle: Some("fmi2SetupExperiment: illegal"),
    },
    Case {
        name: "fmi2GetReal when instantiated",
        run: |f| f.get_reals(&[vr::V]).0,
        status: ERROR,
        needle: Some("fmi2GetReal: illegal"),
    },
    Case {
        name: "fmi2Terminate when instantiated",
        run: |f| f.terminate(),
        status: ERROR,
        needle: Some("fmi2Terminate: illegal"),
    },
    Case {
        name: "fmi2DoStep after terminate",
        run: |f| {
            init(f);
            assert_eq!(f.terminate(), OK);
            f.step(0.0, 1e-3)
        },
        status: ERROR,
        needle: Some("not allowed in state terminated"),
    },
    Case {
        name: "calls after an error",
        run: |f| {
            init(f);
            assert_eq!(f.step(0.0, -1.0), ERROR);
            f.step(0.0, 1e-3)
        },
        status: ERROR,
        needle: Some("not allowed in state error"),
    },
    Case {
        name: "tolerance out of range",
        run: |f| f.setup_tol(0.5, 0.0, None),
        status: ERROR,
        needle: Some("tolerance"),
    },
    Case {
        name: "negative start time",
        run: |f| f.setup_tol(1e-8, -1.0, None),
        status: ERROR,
        needle: Some("startTime"),
    },
    Case {
        name: "stop before start",
        run: |f| f.setup_tol(1e-8, 0.5, Some(0.1)),
        status: ERROR,
        needle: Some("stopTime"),
    },
    Case {
        name: "null vr[] with nvr > 0",
        run: |f| {
            let x = 1.0;
            unsafe { (api(f).fmi2SetReal)(f.c, null(), 1, &x) }
        },
        status: ERROR,
        needle: Some("vr[] is NULL"),
    },
    Case {
        name: "null value[] with nvr > 0",
        run: |f| {
            init(f);
            let v = vr::V;
            unsafe { (api(f).fmi2GetReal)(f.c, &v, 1, null_mut()) }
        },
        status: ERROR,
        needle: Some("value[] is NULL"),
    },
    Case {
        name: "null FMUstate pointer in fmi2GetFMUstate",
        run: |f| {
            init(f);
            unsafe { (api(f).fmi2GetFMUstate)(f.c, null_mut()) }
        },
        status: ERROR,
        needle: Some("fmi2GetFMUstate: FMUstate"),
    },
    Case {
        name: "null FMUstate in fmi2SetFMUstate",
        run: |f| {
            init(f);
            f.set_state(null_mut())
        },
        status: ERROR,
        needle: Some("fmi2SetFMUstate: FMUstate"),
    },
    Case {
        name: "foreign pointer as FMUstate",
        run: |f| {
            init(f);
            let mut junk = [0u64; 64];
            f.set_state(junk.as_mut_ptr() as *mut c_void)
        },
        status: ERROR,
        needle: Some("not an FMU state"),
    },
    Case {
        name: "empty state bytes",
        run: |f| {
            init(f);
            deser(f, &[])
        },
        status: ERROR,
        needle: Some("truncated"),
    },
    Case {
        name: "truncated state bytes",
        run: |f| {
            let b = state_bytes(f);
            deser(f, &b[..b.len() / 2])
        },
        status: ERROR,
        needle: Some("truncated"),
    },
    Case {
        name: "state bytes with a flipped payload byte",
        run: |f| {
            let mut b = state_bytes(f);
            let i = b.len() / 2;
            b[i] ^= 0x01;
            deser(f, &b)
        },
        status: ERROR,
        needle: Some("checksum"),
    },
    Case {
        name: "state bytes with trailing bytes",
        run: |f| {
            let mut b = state_bytes(f);
            b.extend_from_slice(&[0; 16]);
            deser(f, &b)
        },
        status: ERROR,
        needle: Some("trailing"),
    },
    Case {
        name: "state bytes of another GUID (checksum recomputed)",
        run: |f| {
            let mut b = state_bytes(f);
            b[15] ^= 0x01; // inside the GUID text
            let n = b.len() - 4;
            let crc = pgep::fmi2::state::crc32(&b[..n]).to_le_bytes();
            b[n..].copy_from_slice(&crc);
            deser(f, &b)
        },
        status: ERROR,
        needle: Some("GUID"),
    },
    Case {
        name: "fmi2SerializeFMUstate with a wrong size",
        run: |f| {
            init(f);
            let st = f.get_state();
            let mut buf = [0u8; 8];
            unsafe { (api(f).fmi2SerializeFMUstate)(f.c, st, buf.as_mut_ptr() as *mut c_char, 8) }
        },
        status: ERROR,
        needle: Some("size"),
    },
    Case {
        name: "fmi2GetDirectionalDerivative",
        run: |f| {
            init(f);
            unsafe {
                (api(f).fmi2GetDirectionalDerivative)(f.c, null(), 0, null(), 0, null(), null_mut())
            }
        },
        status: ERROR,
        needle: Some("fmi2GetDirectionalDerivative"),
    },
    Case {
        name: "fmi2SetRealInputDerivatives order 2",
        run: |f| {
            let (v, o, x) = ([vr::BRAKE_PEDAL], [2i32], [0.1f64]);
            unsafe {
                (api(f).fmi2SetRealInputDerivatives)(f.c, v.as_ptr(), 1, o.as_ptr(), x.as_ptr())
            }
        },
        status: ERROR,
        needle: Some("derivative order 2"),
    },
    Case {
        name: "fmi2GetRealOutputDerivatives order 2",
        run: |f| {
            init(f);
            let (v, o, mut x) = ([vr::V], [2i32], [0.0f64]);
            unsafe {
                (api(f).fmi2GetRealOutputDerivatives)(
                    f.c,
                    v.as_ptr(),
                    1,
                    o.as_ptr(),
                    x.as_mut_ptr(),
                )
            }
        },
        status: ERROR,
        needle: Some(
            "output v: derivative order 2 is not supported (maxOutputDerivativeOrder = 1)",
        ),
    },
    Case {
        name: "fmi2GetRealOutputDerivatives of a parameter",
        run: |f| {
            init(f);
            let (v, o, mut x) = ([vr::VEHICLE_MASS], [1i32], [0.0f64]);
            unsafe {
                (api(f).fmi2GetRealOutputDerivatives)(
                    f.c,
                    v.as_ptr(),
                    1,
                    o.as_ptr(),
                    x.as_mut_ptr(),
                )
            }
        },
        status: ERROR,
        needle: Some("vehicle_mass (vr 50) is not an output"),
    },
    Case {
        name: "fmi2GetRealOutputDerivatives null value[]",
        run: |f| {
            init(f);
            let (v, o) = ([vr::V], [1i32]);
            unsafe {
                (api(f).fmi2GetRealOutputDerivatives)(f.c, v.as_ptr(), 1, o.as_ptr(), null_mut())
            }
        },
        status: ERROR,
        needle: Some("value[]"),
    },
    Case {
        name: "v_body out of range",
        run: |f| {
            init(f);
            f.set_real(vr::V_BODY, 150.0)
        },
        status: ERROR,
        needle: Some("input v_body = 150 is out of range: allowed [-100, 100]"),
    },
    Case {
        name: "fmi2CancelStep (no asynchronous step)",
        run: |f| {
            init(f);
            unsafe { (api(f).fmi2CancelStep)(f.c) }
        },
        status: ERROR,
        needle: Some("fmi2CancelStep"),
    },
    Case {
        name: "fmi2GetStatus(fmi2DoStepStatus)",
        run: |f| {
            init(f);
            let mut s = 0;
            unsafe { (api(f).fmi2GetStatus)(f.c, 0, &mut s) }
        },
        status: DISCARD,
        needle: Some("fmi2GetStatus"),
    },
    Case {
        name: "unknown log category",
        run: |f| f.debug_logging(true, &["logFoo"]),
        status: ERROR,
        needle: Some("logFoo"),
    },
];

#[test]
fn bad_inputs_give_the_expected_status_and_a_named_message() {
    assert!(CASES.len() >= 30);
    let fmi = Fmi::load();
    let mut failures = Vec::new();
    for case in CASES {
        let fmu = Fmu::new(&fmi, case.name);
        let s = (case.run)(&fmu);
        if s != case.status {
            failures.push(format!(
                "{}: status {s}, expected {}: {:?}",
                case.name,
                case.status,
                fmu.errors()
            ));
            continue;
        }
        if let Some(needle) = case.needle {
            let errs = fmu.errors();
            if !errs
                .iter()
                .any(|m| m.message.contains(needle) && m.format == "%s")
            {
                failures.push(format!(
                    "{}: no message containing {needle:?}: {errs:?}",
                    case.name
                ));
            }
        }
        // the instance still answers (and can be reset unless it is fatal)
        if s == ERROR {
            assert_eq!(fmu.reset(), OK, "{}: reset after the error", case.name);
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} cases failed:\n{}",
        failures.len(),
        CASES.len(),
        failures.join("\n")
    );
}

#[test]
fn bad_instantiation_arguments() {
    let fmi = Fmi::load();
    let (f, msgs) = Fmu::try_new(
        &fmi,
        "x",
        "{00000000-0000-0000-0000-000000000000}",
        CO_SIMULATION,
    );
    assert!(f.is_none());
    assert!(
        msgs.iter()
            .any(|m| m.status == ERROR && m.message.contains("GUID")),
        "{msgs:?}"
    );
    let (f, msgs) = Fmu::try_new(&fmi, "x", pgep::fmi2::GUID, 0);
    assert!(f.is_none());
    assert!(
        msgs.iter().any(|m| m.message.contains("fmuType = 0")),
        "{msgs:?}"
    );
    let (f, msgs) = Fmu::try_new(&fmi, "", pgep::fmi2::GUID, CO_SIMULATION);
    assert!(f.is_none());
    assert!(
        msgs.iter().any(|m| m.message.contains("instanceName")),
        "{msgs:?}"
    );
    unsafe {
        let g = cstr(pgep::fmi2::GUID);
        // null callback struct, null name: NULL, no crash
        assert!(
            (fmi.api.fmi2Instantiate)(cstr("x").as_ptr(), 1, g.as_ptr(), null(), null(), 0, 0)
                .is_null()
        );
        let cb = Callbacks {
            logger: None,
            allocate_memory: None,
            free_memory: None,
            step_finished: None,
            component_environment: null_mut(),
        };
        assert!((fmi.api.fmi2Instantiate)(null(), 1, g.as_ptr(), null(), &cb, 0, 0).is_null());
        // a null logger and a null resource location are accepted (logs nowhere)
        let c = (fmi.api.fmi2Instantiate)(cstr("quiet").as_ptr(), 1, g.as_ptr(), null(), &cb, 0, 1);
        assert!(!c.is_null());
        let v = vr::N;
        let bad = 0;
        assert_eq!((fmi.api.fmi2SetInteger)(c, &v, 1, &bad), ERROR);
        (fmi.api.fmi2FreeInstance)(c);
    }
}

#[test]
fn null_instance_everywhere() {
    let fmi = Fmi::load();
    let a = &fmi.api;
    let c: Comp = null_mut();
    let mut x = 0.0;
    let mut i = 0;
    let mut st: *mut c_void = null_mut();
    unsafe {
        assert_eq!((a.fmi2SetupExperiment)(c, 0, 0.0, 0.0, 0, 0.0), ERROR);
        assert_eq!((a.fmi2EnterInitializationMode)(c), ERROR);
        assert_eq!((a.fmi2ExitInitializationMode)(c), ERROR);
        assert_eq!((a.fmi2DoStep)(c, 0.0, 1e-3, 0), ERROR);
        assert_eq!((a.fmi2GetReal)(c, &vr::V, 1, &mut x), ERROR);
        assert_eq!((a.fmi2GetInteger)(c, &vr::N, 1, &mut i), ERROR);
        assert_eq!((a.fmi2GetFMUstate)(c, &mut st), ERROR);
        assert_eq!((a.fmi2GetRealStatus)(c, 2, &mut x), ERROR);
        assert_eq!((a.fmi2Terminate)(c), ERROR);
        assert_eq!((a.fmi2Reset)(c), ERROR);
        assert_eq!((a.fmi2SetDebugLogging)(c, 1, 0, null()), ERROR);
        (a.fmi2FreeInstance)(c); // ignored
    }
}
