//! The FMI 2.0 CS API of the built libpgep.so, loaded with libloading: full call sequence,
//! FMU state (get/set and serialization across instances), threads, reset, logging, and the
//! independence of the results from the communication step size.

mod fmi_common;
use fmi_common::*;
use pgep::fmi2::vars::vr;
use std::ffi::CStr;

const CONTRACT: [Vr; 6] = [vr::V, vr::A, vr::JERK, vr::A_RP, vr::T_M, vr::T_HYD];
const GEAR: [Vr; 6] = [
    vr::DELTA_S1,
    vr::DELTA_R1,
    vr::F_S1,
    vr::F_R1,
    vr::A_RP,
    vr::W_RING,
];

fn all_outputs() -> Vec<Vr> {
    pgep::fmi2::vars::VARIABLES
        .iter()
        .filter(|v| {
            v.causality == pgep::fmi2::vars::Causality::Output
                && v.ty == pgep::fmi2::vars::VarType::Real
        })
        .map(|v| v.vr)
        .collect()
}

#[test]
fn every_symbol_resolves_and_identifies_the_platform() {
    let fmi = Fmi::load();
    assert_eq!(SYMBOLS.len(), 34);
    let v = unsafe { CStr::from_ptr((fmi.api.fmi2GetVersion)()) };
    assert_eq!(v.to_str().unwrap(), "2.0");
    let p = unsafe { CStr::from_ptr((fmi.api.fmi2GetTypesPlatform)()) };
    assert_eq!(p.to_str().unwrap(), "default");
    // the packed model description is this build's
    assert!(pgep::fmi2::MODEL_DESCRIPTION_XML.contains(pgep::fmi2::GUID));
}

#[test]
fn full_call_sequence() {
    let fmi = Fmi::load();
    let fmu = Fmu::new(&fmi, "seq%s%n");
    assert_eq!(fmu.setup(Some(1.0)), OK);
    assert_eq!(fmu.enter(), OK);
    // outputs are calculated: available in initialization mode
    let v_init = fmu.reals(&[vr::V])[0];
    assert!((v_init - 80.0 / 3.6).abs() < 1e-9);
    assert_eq!(fmu.exit(), OK);
    let outs = all_outputs();
    let rows = fmu.run(0.0, 0.3, 1e-3, &outs);
    assert_eq!(rows.len(), 300);
    for r in &rows {
        assert!(r.iter().all(|x| x.is_finite()));
    }
    let c = fmu.reals(&CONTRACT);
    // after the transition: braking, regenerative motor torque, Ec-BD (no hydraulic share at the front)
    let v_idx = outs.iter().position(|&x| x == vr::V).unwrap();
    assert!(c[0] < rows[199][v_idx] && c[1] < 0.0 && c[4] < 0.0, "{c:?}");
    // slots above N = 4 are 0
    let hi = fmu.reals(&[vr::DELTA_S5, vr::F_R8, vr::DELTA_R8]);
    assert_eq!(hi, vec![0.0; 3]);
    let cs = fmu.ints(&[vr::CONTACT_SUN1, vr::CONTACT_RING4, vr::CONTACT_SUN8]);
    assert!(cs[0].abs() <= 1 && cs[1].abs() <= 1 && cs[2] == 0);
    // parameters read back
    let p = fmu.reals(&[vr::V0, vr::T_MD, vr::BACKLASH_SUN]);
    assert_eq!(p[0], 80.0 / 3.6);
    assert_eq!(p[1], 50.0);
    assert!((p[2] - 5.682079616599097e-05).abs() < 1e-15);
    assert_eq!(fmu.terminate(), OK);
    // Get* still allowed after terminate
    assert_eq!(fmu.get_reals(&[vr::V]).0, OK);
    // no errors; every message was passed as "%s" with the copied instance name
    assert!(fmu.errors().is_empty(), "{:?}", fmu.errors());
    let msgs = fmu.msgs();
    assert!(!msgs.is_empty());
    assert!(
        msgs.iter()
            .all(|m| m.format == "%s" && m.instance == "seq%s%n"),
        "{msgs:?}"
    );
}

#[test]
fn nvr_zero_with_null_arrays_is_ok() {
    let fmi = Fmi::load();
    let fmu = Fmu::new(&fmi, "zero");
    fmu.init(None);
    let n = std::ptr::null();
    let m = std::ptr::null_mut();
    unsafe {
        assert_eq!((fmi.api.fmi2GetReal)(fmu.c, n, 0, m), OK);
        assert_eq!(
            (fmi.api.fmi2GetInteger)(fmu.c, n, 0, std::ptr::null_mut()),
            OK
        );
        assert_eq!(
            (fmi.api.fmi2GetBoolean)(fmu.c, n, 0, std::ptr::null_mut()),
            OK
        );
        assert_eq!(
            (fmi.api.fmi2GetString)(fmu.c, n, 0, std::ptr::null_mut()),
            OK
        );
        assert_eq!((fmi.api.fmi2SetReal)(fmu.c, n, 0, std::ptr::null()), OK);
        assert_eq!((fmi.api.fmi2SetInteger)(fmu.c, n, 0, std::ptr::null()), OK);
        assert_eq!((fmi.api.fmi2SetBoolean)(fmu.c, n, 0, std::ptr::null()), OK);
        assert_eq!((fmi.api.fmi2SetString)(fmu.c, n, 0, std::ptr::null()), OK);
    }
}

fn run_rows(fmu: &Fmu, t0: f64, t1: f64) -> Vec<Vec<f64>> {
    let mut outs = all_outputs();
    outs.extend_from_slice(&CONTRACT);
    fmu.run(t0, t1, 1e-3, &outs)
}

#[test]
fn state_save_step_restore_step_is_bit_identical() {
    let fmi = Fmi::load();
    let fmu = Fmu::new(&fmi, "state");
    fmu.init(Some(0.3));
    run_rows(&fmu, 0.0, 0.19);
    let st = fmu.get_state();
    let a = run_rows(&fmu, 0.19, 0.23); // through t0 and the first backlash impact
    assert_eq!(fmu.set_state(st), OK);
    let b = run_rows(&fmu, 0.19, 0.23);
    assert_eq!(a, b);
    // reuse of the same state memory by fmi2GetFMUstate (non-null *state is overwritten)
    let mut st2 = st;
    assert_eq!(unsafe { (fmi.api.fmi2GetFMUstate)(fmu.c, &mut st2) }, OK);
    assert_eq!(st2, st);
    let c = run_rows(&fmu, 0.23, 0.25);
    assert_eq!(fmu.set_state(st), OK);
    assert_eq!(c, run_rows(&fmu, 0.23, 0.25));
    fmu.free_state(st);
}

#[test]
fn serialized_state_continues_identically_in_a_fresh_instance() {
    let fmi = Fmi::load();
    let a = Fmu::new(&fmi, "a");
    // non-default parameters travel with the state
    assert_eq!(a.set_int(vr::N, 3), OK);
    assert_eq!(a.set_int(vr::SHAPER, 1), OK);
    a.init(Some(0.3));
    run_rows(&a, 0.0, 0.19);
    let st = a.get_state();
    let bytes = a.serialize(st);
    assert!(bytes.len() < 64 * 1024, "{} bytes", bytes.len());
    let ra = run_rows(&a, 0.19, 0.23);
    a.free_state(st);
    drop(a);

    let b = Fmu::new(&fmi, "b");
    b.init(Some(0.3)); // default parameters (N = 4)
    let (s, st) = b.deserialize(&bytes);
    assert_eq!(s, OK, "{:?}", b.errors());
    assert_eq!(b.set_state(st), OK, "{:?}", b.errors());
    let rb = run_rows(&b, 0.19, 0.23);
    assert_eq!(ra, rb);
    b.free_state(st);
}

#[test]
fn four_threads_match_the_serial_runs() {
    let fmi = Fmi::load();
    let ns = [3, 4, 5, 4];
    let run = |n: i32| {
        let fmu = Fmu::new(&fmi, &format!("thread{n}"));
        assert_eq!(fmu.set_int(vr::N, n), OK);
        fmu.init(Some(0.3));
        run_rows(&fmu, 0.0, 0.3)
    };
    let serial: Vec<_> = ns.iter().map(|&n| run(n)).collect();
    let parallel: Vec<_> = std::thread::scope(|s| {
        let hs: Vec<_> = ns.iter().map(|&n| s.spawn(move || run(n))).collect();
        hs.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for (i, (a, b)) in serial.iter().zip(&parallel).enumerate() {
        assert!(a == b, "thread {i} differs from its serial run");
    }
}

#[test]
fn reset_is_a_fresh_instance() {
    let fmi = Fmi::load();
    let fresh = Fmu::new(&fmi, "fresh");
    fresh.init(Some(0.05));
    let want = run_rows(&fresh, 0.0, 0.05);
    let fmu = Fmu::new(&fmi, "reset");
    assert_eq!(fmu.set_int(vr::N, 2), OK);
    assert_eq!(fmu.set_real(vr::V0, 10.0), OK);
    assert_eq!(fmu.setup_tol(1e-6, 0.0, Some(0.5)), OK);
    assert_eq!(fmu.enter(), OK);
    assert_eq!(fmu.exit(), OK);
    run_rows(&fmu, 0.0, 0.02);
    assert_eq!(fmu.step(0.5, 1e-3), ERROR); // wrong time: error state
    assert_eq!(fmu.reset(), OK);
    fmu.init(Some(0.05));
    assert_eq!(run_rows(&fmu, 0.0, 0.05), want);
}

#[test]
fn start_time_after_zero_continues_the_scenario() {
    let fmi = Fmi::load();
    let a = Fmu::new(&fmi, "a");
    assert_eq!(a.setup_tol(1e-8, 0.1, Some(0.2)), OK);
    assert_eq!(a.enter(), OK);
    assert_eq!(a.exit(), OK);
    let b = Fmu::new(&fmi, "b");
    b.init(Some(0.2));
    assert_eq!(b.step(0.0, 0.1), OK);
    assert_eq!(a.reals(&CONTRACT), b.reals(&CONTRACT));
    assert_eq!(
        a.run(0.1, 0.15, 1e-3, &CONTRACT),
        b.run(0.1, 0.15, 1e-3, &CONTRACT)
    );
}

#[test]
fn log_categories_and_percent_signs() {
    let fmi = Fmi::load();
    let fmu = Fmu::new(&fmi, "log");
    assert_eq!(fmu.debug_logging(false, &[]), OK); // all off
    assert_eq!(fmu.debug_logging(true, &["logSolver", "logBacklash"]), OK);
    fmu.init(Some(0.3));
    fmu.clear();
    fmu.run(0.0, 0.25, 1e-3, &[vr::V]);
    let msgs = fmu.msgs();
    assert!(msgs
        .iter()
        .any(|m| m.category == "logSolver" && m.message.contains("accepted")));
    assert!(
        msgs.iter()
            .any(|m| m.category == "logBacklash" && m.message.contains("sun mesh 1")),
        "no backlash contact change logged before 0.25 s"
    );
    assert!(msgs
        .iter()
        .all(|m| m.category == "logSolver" || m.category == "logBacklash"));
    // a '%' in a message is safe: it travels as the argument of "%s"
    let other = Fmu::new(&fmi, "pct");
    assert_eq!(other.debug_logging(true, &["%s%n%x"]), ERROR);
    let e = other.errors();
    assert!(
        e.iter()
            .any(|m| m.message.contains("%s%n%x") && m.format == "%s"),
        "{e:?}"
    );
}

#[test]
fn integrator_failure_is_a_discard_with_the_time_reached() {
    let fmi = Fmi::load();
    let fmu = Fmu::new(&fmi, "discard");
    // a motor lag of 1e-16 s is far too stiff for the explicit integrator (step < min_step)
    assert_eq!(fmu.set_real(vr::MOTOR_TORQUE_LAG, 1e-16), OK);
    fmu.init(None);
    // the lag state is at rest before t0: the failure comes with the torque change at t0 = 0.2
    let s = fmu.step(0.0, 0.3);
    assert_eq!(s, DISCARD, "{:?}", fmu.errors());
    let (st, t) = fmu.last_successful_time();
    assert_eq!(st, OK);
    assert!((0.0..0.3).contains(&t), "{t}");
    assert!(fmu
        .errors()
        .iter()
        .any(|m| m.status == DISCARD && m.message.contains("fmi2DoStep")));
    // stepFailed: outputs can be read, the step cannot be repeated, terminate is allowed
    assert_eq!(fmu.get_reals(&[vr::V]).0, OK);
    assert_eq!(fmu.step(t, 1e-3), ERROR);
}

/// Communication steps of 1e-5, 1e-4, 1e-3 and one 0.3 s step agree at common times.
///
/// Tolerances: the integrator runs at rtol = 1e-8 with atol scaled alike; the communication
/// step only changes where steps end (each DoStep ends exactly on its point), so two runs
/// differ by about the global error, a few hundred times the local tolerance over ~1e4 steps.
/// Hence 1e-6 relative (on the signal's scale) for v, a and T_m. The gear quantities
/// (deflections, mesh forces, a_rp, w_ring) are compared only before the first backlash impact
/// (~0.206 s, after which the rattle is chaotic and amplifies any difference), at 0.2 and
/// 0.205 s, to 1e-4 of their scale: they are small differences of large rotations, and jerk
/// and a_rp are accelerations of the stiff mesh modes (observed at most 6e-5 of the scale, so
/// the bound keeps a margin of about 2; v, a, T_m, T_hyd observed below 2e-8).
#[test]
fn communication_step_size_does_not_change_the_result() {
    let fmi = Fmi::load();
    let checks = [0.1, 0.2, 0.205, 0.3];
    let mut vrs = CONTRACT.to_vec();
    vrs.extend_from_slice(&GEAR);
    let sample = |h: f64| -> Vec<Option<Vec<f64>>> {
        let fmu = Fmu::new(&fmi, "h");
        fmu.init(Some(0.3));
        let n = (0.3 / h).round() as usize;
        let mut out = vec![None; checks.len()];
        for k in 0..n {
            assert_eq!(fmu.step(k as f64 * h, h), OK);
            let t = (k + 1) as f64 * h;
            for (i, &c) in checks.iter().enumerate() {
                if (t - c).abs() < 1e-12 {
                    out[i] = Some(fmu.reals(&vrs));
                }
            }
        }
        out
    };
    let runs: Vec<_> = [1e-5, 1e-4, 1e-3].iter().map(|&h| sample(h)).collect();
    let big = sample(0.3);
    // scales: v, a, jerk, a_rp, T_m, T_hyd, delta_s1, delta_r1, F_s1, F_r1, a_rp, w_ring
    let scale = [
        22.0, 1.0, 10.0, 10.0, 50.0, 1000.0, 5.7e-5, 5.7e-5, 200.0, 200.0, 10.0, 0.01,
    ];
    let mut worst = [0.0f64; 12];
    let reference = &runs[0];
    for other in runs[1..].iter().chain(std::iter::once(&big)) {
        for (i, &c) in checks.iter().enumerate() {
            let (Some(a), Some(b)) = (&reference[i], &other[i]) else {
                continue;
            };
            for j in 0..vrs.len() {
                let d = (a[j] - b[j]).abs() / scale[j];
                let gear = j >= 6 || j == 2 || j == 3;
                if gear && c > 0.205 + 1e-9 {
                    continue;
                }
                worst[j] = worst[j].max(d);
            }
        }
    }
    eprintln!("worst scaled differences: {worst:?}");
    for j in [0usize, 1, 4, 5] {
        assert!(worst[j] < 1e-6, "contract output {j}: {}", worst[j]);
    }
    for (j, w) in worst.iter().enumerate().skip(2) {
        if j != 4 && j != 5 {
            assert!(*w < 1e-4, "gear output {j}: {w}");
        }
    }
}
