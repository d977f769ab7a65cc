//! Standstill through the C ABI (spec §17): the FMU started at rest (v0 = 0, no drive torque)
//! stays at v = 0 for 10 s with status OK at every step, through the brake application of the
//! internal scenario, in a few communication steps (each well inside the work budget).

mod fmi_common;
use fmi_common::*;
use pgep::fmi2::instance::STEP_BUDGET;
use pgep::fmi2::vars::vr;

/// Integrator steps of one 1 s fmi2DoStep from t = 0 of a fresh FMU with initial speed `v0`.
fn steps_of_first_second(fmi: &Fmi, v0: f64, t_md: f64) -> (i32, u64) {
    let f = Fmu::new(fmi, "cost");
    assert_eq!(f.debug_logging(true, &["logSolver"]), OK);
    assert_eq!(f.set_real(vr::V0, v0), OK);
    assert_eq!(f.set_real(vr::T_MD, t_md), OK);
    f.init(None);
    let s = f.step(0.0, 1.0);
    (s, f.steps_of_last_step())
}

#[test]
fn fmu_at_rest_stays_at_rest_for_10_s() {
    let fmi = Fmi::load();
    let (s80, steps80) = steps_of_first_second(&fmi, 80.0 / 3.6, 50.0);
    assert_eq!(s80, OK);
    let f = Fmu::new(&fmi, "at rest");
    assert_eq!(f.debug_logging(true, &["logSolver"]), OK);
    assert_eq!(f.set_real(vr::V0, 0.0), OK);
    assert_eq!(f.set_real(vr::T_MD, 0.0), OK);
    f.init(None);
    let v = f.reals(&[vr::V, vr::V_REF]);
    assert_eq!(v, vec![0.0, 0.0]);
    for k in 0..10 {
        assert_eq!(f.step(k as f64, 1.0), OK, "step {k}");
        // a second at rest costs no more integrator steps than a second at 80 km/h (§17.5)
        let steps = f.steps_of_last_step();
        assert!(
            steps <= steps80 && steps < STEP_BUDGET,
            "t = {}: {steps} steps (80 km/h: {steps80})",
            k + 1
        );
        let x = f.reals(&[vr::V, vr::V_REF, vr::T_M, vr::T_HYD]);
        assert!(x[0].abs() <= 1e-6, "t = {}: v = {}", k + 1, x[0]);
        assert!(x[1].abs() <= 1e-6, "t = {}: v_ref = {}", k + 1, x[1]);
        assert!(x[2].abs() <= 1e-9, "t = {}: T_m = {}", k + 1, x[2]);
        // the internal pedal ramp has applied the brake (z = 0.35) from t = 0.5 s on
        assert!(x[3] > 1000.0, "t = {}: T_hyd = {}", k + 1, x[3]);
    }
    let (s, t) = f.last_successful_time();
    assert_eq!(s, OK);
    assert_eq!(t, 10.0);
}
