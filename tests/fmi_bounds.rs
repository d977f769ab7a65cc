//! Bounded work per FMI call (the reproducers of the reliability review): a step or a start
//! time beyond the FMU's time horizon is refused at once, and an integration that needs more
//! than one call's work budget ends in fmi2Discard (fmi2DoStep) or fmi2Error (initialization)
//! at the reached time instead of running on. The checks count the work through the status
//! and the time reached, never through wall-clock time.

mod fmi_common;
use fmi_common::*;
use pgep::fmi2::instance::{STEP_BUDGET, TIME_HORIZON_S};
use pgep::fmi2::vars::vr;

/// fmi2DoStep(0, h) with h = 1e20, 1e300, DBL_MAX and no stop time: refused (it used to
/// integrate for ever); the instance stays usable after fmi2Reset.
#[test]
fn step_beyond_the_horizon_is_refused() {
    let fmi = Fmi::load();
    for h in [1e20, 1e300, f64::MAX, TIME_HORIZON_S + 1.0] {
        let f = Fmu::new(&fmi, "horizon");
        f.init(None);
        assert_eq!(f.step(0.0, h), ERROR, "h = {h}");
        let e = f.errors();
        assert!(
            e.iter().any(|m| m.message.contains("time horizon")),
            "h = {h}: {e:?}"
        );
        // nothing was integrated
        assert_eq!(f.reset(), OK);
        f.init(None);
        assert_eq!(f.step(0.0, 1e-3), OK);
    }
}

/// fmi2SetupExperiment(startTime = 1e20) is refused (it was accepted and
/// fmi2ExitInitializationMode then integrated from 0 to 1e20); a getter in the Error state
/// answers at once.
#[test]
fn start_time_beyond_the_horizon_is_refused() {
    let fmi = Fmi::load();
    let f = Fmu::new(&fmi, "start");
    assert_eq!(f.setup_tol(1e-6, 1e20, None), ERROR);
    assert!(f
        .errors()
        .iter()
        .any(|m| m.message.contains("startTime") && m.message.contains("horizon")));
    // Error state: getters are allowed and must not integrate to the refused start time
    let (s, v) = f.get_reals(&[vr::V]);
    assert_eq!(s, OK);
    assert!((v[0] - 80.0 / 3.6).abs() < 1e-9, "v = {}", v[0]);
    // stopTime beyond the horizon likewise
    let g = Fmu::new(&fmi, "stop");
    assert_eq!(g.setup_tol(1e-6, 0.0, Some(2.0 * TIME_HORIZON_S)), ERROR);
}

/// A start time inside the horizon whose pre-integration needs more than one call's budget:
/// fmi2ExitInitializationMode returns fmi2Error naming the budget, after at most the budget.
#[test]
fn start_time_needing_more_than_the_budget_is_an_error() {
    let fmi = Fmi::load();
    let f = Fmu::new(&fmi, "long start");
    assert_eq!(f.setup_tol(1e-6, 1e5, None), OK);
    assert_eq!(f.enter(), OK);
    assert_eq!(f.exit(), ERROR);
    let e = f.errors();
    assert!(
        e.iter()
            .any(|m| m.message.contains("startTime") && m.message.contains("work budget")),
        "{e:?}"
    );
}

/// The scenario's times are absolute: with startTime > 0 the FMU starts where a run from t = 0
/// stands at startTime (here inside the transition, t0 = 0.2 s).
#[test]
fn start_time_continues_the_absolute_scenario() {
    let fmi = Fmi::load();
    let a = Fmu::new(&fmi, "from zero");
    assert_eq!(a.setup_tol(1e-8, 0.0, None), OK);
    assert_eq!(a.enter(), OK);
    assert_eq!(a.exit(), OK);
    for k in 0..25 {
        assert_eq!(a.step(k as f64 * 0.01, 0.01), OK);
    }
    let b = Fmu::new(&fmi, "from 0.25");
    assert_eq!(b.setup_tol(1e-8, 0.25, None), OK);
    assert_eq!(b.enter(), OK);
    assert_eq!(b.exit(), OK);
    let (_, t) = b.last_successful_time();
    assert_eq!(t, 0.25);
    let (va, vb) = (a.reals(&[vr::V, vr::T_M]), b.reals(&[vr::V, vr::T_M]));
    // both integrate the same trajectory at rtol 1e-8 with different restart points: v agrees
    // to the tolerance, T_m (the shaper's command) exactly in its regime
    assert!((va[0] - vb[0]).abs() < 1e-6 * va[0], "{va:?} vs {vb:?}");
    assert!(
        (va[1] - vb[1]).abs() < 1e-6 * va[1].abs().max(1.0),
        "{va:?} vs {vb:?}"
    );
}

/// Low speed (v0 = 0.5 m/s): the teeth chatter in the lash at the mesh frequency of the
/// initial speed; one 10 ms step used to take 1.4 million steps and 7–9 s. The step's work is
/// now bounded by the budget: it ends in fmi2Discard with fmi2LastSuccessfulTime at the
/// reached time (or completes, once the model needs fewer steps), and the FMU answers getters.
#[test]
fn low_speed_step_is_bounded_by_the_budget() {
    let fmi = Fmi::load();
    let f = Fmu::new(&fmi, "slow");
    assert_eq!(
        f.debug_logging(true, &["logSolver", "logStatusDiscard"]),
        OK
    );
    assert_eq!(f.setup(None), OK);
    assert_eq!(f.enter(), OK);
    assert_eq!(f.set_real(vr::V0, 0.5), OK);
    assert_eq!(f.exit(), OK);
    let s = f.step(0.0, 0.01);
    assert!(s == OK || s == DISCARD, "status {s}");
    // the retakes at events are not counted as steps: allow one per counted step
    let steps = f.steps_of_last_step();
    assert!(steps <= STEP_BUDGET, "{steps} steps in one call");
    let (st, t) = f.last_successful_time();
    assert_eq!(st, OK);
    if s == DISCARD {
        assert!(t > 0.0 && t < 0.01, "reached {t}");
        assert!(f.msgs().iter().any(|m| m.status == DISCARD
            && m.message
                .contains(&format!("{STEP_BUDGET} integrator steps"))));
    } else {
        assert_eq!(t, 0.01);
    }
    let (gs, v) = f.get_reals(&[vr::V]);
    assert_eq!(gs, OK);
    assert!(v[0].is_finite());
}

/// The work budget is the parameter `max_solver_steps_per_call` (default = STEP_BUDGET): with a
/// budget of 1000 steps a 0.1 s step of the standard scenario (about 7000 steps) is cut short
/// with fmi2Discard, and the instance answers at the reached time.
#[test]
fn the_work_budget_is_a_parameter() {
    assert_eq!(
        u64::from(pgep::params::Params::reference().solver_max_steps_per_call),
        STEP_BUDGET
    );
    let fmi = Fmi::load();
    let f = Fmu::new(&fmi, "budget");
    assert_eq!(
        f.debug_logging(true, &["logSolver", "logStatusDiscard"]),
        OK
    );
    assert_eq!(f.setup(None), OK);
    assert_eq!(f.enter(), OK);
    assert_eq!(f.set_int(vr::MAX_SOLVER_STEPS_PER_CALL, 1000), OK);
    assert_eq!(f.exit(), OK);
    assert_eq!(f.step(0.0, 0.1), DISCARD);
    assert!(f.steps_of_last_step() <= 1000);
    let (_, t) = f.last_successful_time();
    assert!(t > 0.0 && t < 0.1, "reached {t}");
    assert!(f
        .msgs()
        .iter()
        .any(|m| m.status == DISCARD && m.message.contains("1000 integrator steps")));
    // below the declared minimum: refused, naming the parameter
    let g = Fmu::new(&fmi, "budget too small");
    assert_eq!(g.set_int(vr::MAX_SOLVER_STEPS_PER_CALL, 999), ERROR);
    assert!(g
        .errors()
        .iter()
        .any(|m| m.message.contains("max_solver_steps_per_call")));
}
