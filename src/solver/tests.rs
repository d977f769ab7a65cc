// ~750 lines: the solver's unit tests only (one file, so that the code files stay short).
//! Unit tests of the DOP853 solver (order, dense output, landing, events, errors).

use super::tableau::{A, B, C, E3, E5};
use super::test_problems::{DeadZone, Oscillator};
use super::*;
use std::f64::consts::PI;

const W1K: f64 = 2.0 * PI * 1000.0;

/// Error of the oscillator state against x = cos ωt (v scaled by 1/ω).
fn osc_err(w: f64, t: f64, y: &[f64]) -> f64 {
    Oscillator { w }.error(t, y)
}

fn osc_opts(w: f64, rtol: f64) -> SolverOptions {
    Oscillator { w }.options(rtol)
}

/// Options that make every step exactly `h` (the error test always passes).
fn fixed_opts(dim: usize, h: f64) -> SolverOptions {
    SolverOptions {
        rtol: 1e3,
        atol: vec![1e3; dim],
        max_step: h,
        min_step: 0.0,
        initial_step: Some(h),
        max_steps_per_call: 10_000_000,
        locate_events: false,
        flush_below: 0.0,
    }
}

fn run_osc(w: f64, o: SolverOptions, tend: f64) -> ([f64; 2], Dop853) {
    let mut s = Dop853::new(2, o).unwrap();
    let mut t = 0.0;
    let mut y = [1.0, 0.0];
    s.integrate(&Oscillator { w }, &mut t, &mut y, tend, |_| {})
        .unwrap();
    assert_eq!(t, tend);
    (y, s)
}

#[test]
fn solver_is_send() {
    fn assert_send<T: Send>() {}
    assert_send::<Dop853>();
    assert_send::<SolverState>();
}

#[test]
fn coefficients_are_consistent() {
    // row sums of A equal the nodes c (stages 1..=15; row 12 is b with c = 1)
    for s in 1..16 {
        let sum: f64 = A[s].iter().map(|&(_, a)| a).sum();
        assert!((sum - C[s]).abs() < 1e-14, "row {s}: {sum} vs {}", C[s]);
        assert!(A[s].iter().all(|&(j, _)| j < s), "row {s} is not explicit");
    }
    let sb: f64 = B.iter().sum();
    assert!((sb - 1.0).abs() < 1e-14);
    // both embedded formulas are consistent: the error weights sum to 0
    let s5: f64 = E5.iter().sum();
    let s3: f64 = E3.iter().sum();
    assert!(s5.abs() < 1e-14 && s3.abs() < 1e-14, "{s5} {s3}");
}

/// Test 1: global error over 10 periods is proportional to rtol. An error-per-step
/// controller gives a global error that grows linearly with the number of periods; DOP853
/// keeps it at ≈ 1·rtol per period here, so 10 periods must stay below 20·rtol and above
/// 0.1·rtol (tolerance proportionality), and tighten by > 100× per 1000× in rtol.
#[test]
fn oscillator_accuracy_scales_with_rtol() {
    let mut prev = f64::INFINITY;
    for rtol in [1e-6, 1e-9, 1e-12] {
        let (y, s) = run_osc(W1K, osc_opts(W1K, rtol), 0.01);
        let e = osc_err(W1K, 0.01, &y);
        assert!(e <= 20.0 * rtol, "rtol {rtol:e}: error {e:e}");
        assert!(
            e >= 0.1 * rtol,
            "rtol {rtol:e}: error {e:e} suspiciously small"
        );
        assert!(
            e < prev / 100.0,
            "rtol {rtol:e}: {e:e} vs previous {prev:e}"
        );
        assert!(s.stats().accepted > 10);
        prev = e;
    }
}

/// Test 2: with fixed steps the global error of an 8th-order method falls by 2^8 per
/// halving of h.
#[test]
fn fixed_step_convergence_order_is_8() {
    let tend = 0.01;
    let err = |n: u32| {
        let (y, s) = run_osc(W1K, fixed_opts(2, tend / n as f64), tend);
        assert_eq!(s.stats().accepted, n as u64);
        assert_eq!(s.stats().rejected, 0);
        osc_err(W1K, tend, &y)
    };
    let (e1, e2, e3) = (err(50), err(100), err(200));
    for (a, b) in [(e1, e2), (e2, e3)] {
        let p = (a / b).log2();
        assert!(
            (7.5..=8.5).contains(&p),
            "observed order {p} ({a:e} -> {b:e})"
        );
    }
}

/// Test 3a: the 7th-order interpolant has local error O(h^8): from exact data, the worst
/// interior error of one step falls by 2^8 when h halves.
#[test]
fn dense_output_local_order_is_8() {
    let dense_err = |h: f64| {
        let mut s = Dop853::new(2, fixed_opts(2, h)).unwrap();
        let (mut t, mut y) = (0.0, [1.0, 0.0]);
        let mut worst: f64 = 0.0;
        let mut calls = 0;
        s.integrate(&Oscillator { w: W1K }, &mut t, &mut y, h, |d| {
            calls += 1;
            let mut o = [0.0; 2];
            for th in [0.1, 0.25, 0.5, 0.75, 0.9] {
                let tt = d.t_old() + th * d.h();
                d.eval(tt, &mut o);
                worst = worst.max(osc_err(W1K, tt, &o));
                assert_eq!(o[1], d.eval_component(1, tt));
            }
        })
        .unwrap();
        assert_eq!(calls, 1);
        worst
    };
    let (e1, e2, e3) = (dense_err(1e-4), dense_err(5e-5), dense_err(2.5e-5));
    for (a, b) in [(e1, e2), (e2, e3)] {
        let p = (a / b).log2();
        assert!(
            (7.5..=8.5).contains(&p),
            "dense local order {p} ({a:e} -> {b:e})"
        );
    }
}

/// Test 3b: at 100 interior points of adaptive steps the interpolant matches the analytic
/// solution to the level of the step errors (the global error there, ≤ 20·rtol as in test 1),
/// and reproduces the step endpoints exactly.
#[test]
fn dense_output_matches_analytic_and_endpoints() {
    let rtol = 1e-9;
    let mut s = Dop853::new(2, osc_opts(W1K, rtol)).unwrap();
    let (mut t, mut y) = (0.0, [1.0, 0.0]);
    let mut worst: f64 = 0.0;
    let mut worst_end: f64 = 0.0;
    let mut npts = 0;
    let mut prev_new: Option<[f64; 2]> = None;
    s.integrate(&Oscillator { w: W1K }, &mut t, &mut y, 0.01, |d| {
        let mut o = [0.0; 2];
        // endpoints: bit-exact
        d.eval(d.t_old(), &mut o);
        assert_eq!(o, [d.y_old()[0], d.y_old()[1]]);
        if let Some(p) = prev_new {
            assert_eq!(o, p, "y_old is not the previous y_new");
        }
        d.eval(d.t_new(), &mut o);
        assert_eq!(o, [d.y_new()[0], d.y_new()[1]]);
        prev_new = Some(o);
        worst_end = worst_end.max(osc_err(W1K, d.t_new(), &o));
        // the polynomial itself meets the endpoints (value and slope): at ε = 1e-7·h from
        // an end it equals y ± ε·f up to O(ε²) and rounding
        let eps = 1e-7 * d.h();
        let scale = [1.0, W1K];
        d.eval(d.t_new() - eps, &mut o);
        for i in 0..2 {
            let lin = d.y_new()[i] - eps * d.f_new()[i];
            assert!(
                (o[i] - lin).abs() <= 1e-14 * scale[i],
                "end {i}: {}",
                o[i] - lin
            );
        }
        d.eval(d.t_old() + eps, &mut o);
        for i in 0..2 {
            let lin = d.y_old()[i] + eps * d.f_old()[i];
            assert!(
                (o[i] - lin).abs() <= 1e-14 * scale[i],
                "start {i}: {}",
                o[i] - lin
            );
        }
        if npts < 100 {
            let th = (0.137 + 0.618_034 * npts as f64).fract().clamp(0.05, 0.95);
            let tt = d.t_old() + th * d.h();
            d.eval(tt, &mut o);
            worst = worst.max(osc_err(W1K, tt, &o));
            npts += 1;
        }
    })
    .unwrap();
    assert_eq!(npts, 100, "need at least 100 steps");
    assert!(worst <= 20.0 * rtol, "dense error {worst:e}");
    assert!(
        worst <= 2.0 * worst_end,
        "{worst:e} vs endpoint errors {worst_end:e}"
    );
}

/// Duffing oscillator with forcing (explicitly time dependent, nonlinear).
struct Duffing;
impl OdeSystem for Duffing {
    fn dim(&self) -> usize {
        2
    }
    fn rhs(&self, t: f64, y: &[f64], d: &mut [f64]) {
        let w = 2.0 * PI * 50.0;
        d[0] = y[1];
        d[1] = -0.1 * w * y[1] - w * w * (y[0] + y[0] * y[0] * y[0]) + w * w * (1.3 * w * t).cos();
    }
}

fn duffing_opts() -> SolverOptions {
    SolverOptions {
        rtol: 1e-10,
        atol: vec![1e-12, 1e-10],
        max_step: 1e-3,
        min_step: 1e-14,
        initial_step: None,
        max_steps_per_call: 100_000,
        locate_events: false,
        flush_below: 0.0,
    }
}

/// Test 4: landing on t_end bit-exactly, determinism, and save/restore reproducibility.
#[test]
fn landing_determinism_and_save_restore() {
    let run = || {
        let mut s = Dop853::new(2, duffing_opts()).unwrap();
        let (mut t, mut y) = (0.0, [0.1, 0.0]);
        let mut times = Vec::new();
        s.integrate(&Duffing, &mut t, &mut y, 0.1234567, |d| {
            times.push(d.t_new())
        })
        .unwrap();
        assert_eq!(t, 0.1234567);
        assert_eq!(*times.last().unwrap(), 0.1234567);
        let (t1, y1, st) = (t, y, s.save_state());
        s.integrate(&Duffing, &mut t, &mut y, 0.2, |d| times.push(d.t_new()))
            .unwrap();
        assert_eq!(t, 0.2);
        assert!(times.windows(2).all(|w| w[1] > w[0]));
        (y, s.stats().clone(), times, t1, y1, st, s)
    };
    let (ya, sta, ta, t1, y1, st, mut sa) = run();
    let (yb, stb, tb, ..) = run();
    assert_eq!(ya.map(f64::to_bits), yb.map(f64::to_bits));
    assert_eq!(sta, stb);
    assert_eq!(ta, tb);

    // a fresh solver restored from the snapshot continues bit-identically
    let mut sc = Dop853::new(2, duffing_opts()).unwrap();
    sc.restore_state(&st).unwrap();
    let (mut t, mut y) = (t1, y1);
    sc.integrate(&Duffing, &mut t, &mut y, 0.2, |_| {}).unwrap();
    assert_eq!(y.map(f64::to_bits), ya.map(f64::to_bits));
    assert_eq!(sc.stats(), &sta);
    // ... and so does rewinding the original solver (serialised round trip)
    let st2: SolverState = toml::from_str(&toml::to_string(&st).unwrap()).unwrap();
    sa.restore_state(&st2).unwrap();
    let (mut t, mut y) = (t1, y1);
    sa.integrate(&Duffing, &mut t, &mut y, 0.2, |_| {}).unwrap();
    assert_eq!(y.map(f64::to_bits), ya.map(f64::to_bits));

    // the two-call result agrees with a single call to the tolerance level
    let mut s1 = Dop853::new(2, duffing_opts()).unwrap();
    let (mut t, mut y) = (0.0, [0.1, 0.0]);
    s1.integrate(&Duffing, &mut t, &mut y, 0.2, |_| {}).unwrap();
    assert_eq!(t, 0.2);
    assert!((y[0] - ya[0]).abs() < 1e-7 && (y[1] - ya[1]).abs() < 1e-4 * 2.0 * PI * 50.0);
}

/// Landing is exact even where t + (t_end − t) rounds away from t_end (0.3 → 0.9).
#[test]
fn landing_is_exact_when_the_difference_rounds() {
    assert_ne!(0.3 + (0.9 - 0.3), 0.9);
    let mut s = Dop853::new(2, fixed_opts(2, 1.0)).unwrap();
    let (mut t, mut y) = (0.3, [1.0, 0.0]);
    let mut ends = Vec::new();
    s.integrate(&Oscillator { w: 1.0 }, &mut t, &mut y, 0.9, |d| {
        ends.push(d.t_new())
    })
    .unwrap();
    assert_eq!(s.stats().accepted, 1);
    assert_eq!(t.to_bits(), 0.9f64.to_bits());
    assert_eq!(ends, vec![0.9]);
}

/// Many short calls (a 1e-5 s communication grid) land exactly and do not slow the
/// controller down: the step proposal survives the shortened landing steps.
#[test]
fn communication_grid_landing_keeps_step_size() {
    let mut s = Dop853::new(2, osc_opts(W1K, 1e-9)).unwrap();
    let (mut t, mut y) = (0.0, [1.0, 0.0]);
    for i in 1..=1000 {
        let te = i as f64 * 1e-5;
        s.integrate(&Oscillator { w: W1K }, &mut t, &mut y, te, |_| {})
            .unwrap();
        assert_eq!(t.to_bits(), te.to_bits());
    }
    assert!(osc_err(W1K, t, &y) <= 20.0 * 1e-9);
    // one free run needs ≈ 133 steps; the grid forces ≥ 1000 but must not need many more
    assert!(s.stats().accepted <= 1300, "{:?}", s.stats());
    // FSAL across calls: no re-evaluation of f at the call boundaries
    let st = s.stats();
    assert_eq!(st.rhs_evals, 2 + 12 * st.accepted + 11 * st.rejected);
}

/// Tiny intervals between communication points (e.g. from an event-driven master) do not
/// reset the step size: the controller's step survives a shortened landing step.
#[test]
fn sliver_intervals_do_not_shrink_the_step() {
    let mut s = Dop853::new(2, osc_opts(W1K, 1e-9)).unwrap();
    let (mut t, mut y) = (0.0, [1.0, 0.0]);
    for i in 1..=100 {
        let te = i as f64 * 1e-4;
        s.integrate(&Oscillator { w: W1K }, &mut t, &mut y, te - 1e-10, |_| {})
            .unwrap();
        s.integrate(&Oscillator { w: W1K }, &mut t, &mut y, te, |_| {})
            .unwrap();
        assert_eq!(t, te);
    }
    assert!(osc_err(W1K, t, &y) <= 20.0 * 1e-9);
    // ≈ 133 steps without the slivers + 1 per sliver + ≤ 1 per call for the remainder
    assert!(s.stats().accepted <= 133 + 2 * 100 + 10, "{:?}", s.stats());
}

/// Smooth event function (g = x − 0.3 on the oscillator, no effect on f): the located
/// times match the analytic crossings cos ωt = 0.3, and each event costs few extra steps.
#[test]
fn smooth_event_function_is_located_accurately() {
    struct OscEv;
    impl OdeSystem for OscEv {
        fn dim(&self) -> usize {
            2
        }
        fn rhs(&self, t: f64, y: &[f64], d: &mut [f64]) {
            Oscillator { w: W1K }.rhs(t, y, d)
        }
        fn n_events(&self) -> usize {
            1
        }
        fn events(&self, _t: f64, y: &[f64], g: &mut [f64]) {
            g[0] = y[0] - 0.3;
        }
    }
    let mut o = osc_opts(W1K, 1e-11);
    o.locate_events = true;
    let mut s = Dop853::new(2, o).unwrap();
    let (mut t, mut y) = (0.0, [1.0, 0.0]);
    let mut flags = Vec::new();
    s.integrate(&OscEv, &mut t, &mut y, 0.01, |d| {
        if d.event().is_some() {
            flags.push(d.t_new());
        }
    })
    .unwrap();
    // cos ωt = 0.3 at ωt = ±acos(0.3) + 2πn
    let a = 0.3f64.acos();
    let mut an = Vec::new();
    for n in 0..10 {
        let base = 2.0 * PI * n as f64;
        an.push((base + a) / W1K);
        an.push((base + 2.0 * PI - a) / W1K);
    }
    assert_eq!(flags.len(), an.len(), "{flags:?}");
    for (f, e) in flags.iter().zip(&an) {
        assert!((f - e).abs() <= 1e-12, "event at {f} vs analytic {e}");
    }
    let (_, plain) = run_osc(W1K, osc_opts(W1K, 1e-11), 0.01);
    assert!(
        s.stats().accepted <= plain.stats().accepted + 2 * an.len() as u64,
        "{:?} vs {:?}",
        s.stats(),
        plain.stats()
    );
    assert!(osc_err(W1K, 0.01, &y) <= 20.0 * 1e-11);
}

/// FSAL: 12 RHS evaluations per accepted step, 11 per rejected one, + 2 at the start
/// (f(t0, y0) and the initial-step estimate); +3 per step whose interior is sampled.
#[test]
fn rhs_evaluation_count() {
    let (_, s) = run_osc(W1K, osc_opts(W1K, 1e-8), 0.01);
    let st = s.stats();
    assert_eq!(st.rhs_evals, 2 + 12 * st.accepted + 11 * st.rejected);

    let mut s = Dop853::new(2, osc_opts(W1K, 1e-8)).unwrap();
    let (mut t, mut y) = (0.0, [1.0, 0.0]);
    let mut o = [0.0; 2];
    s.integrate(&Oscillator { w: W1K }, &mut t, &mut y, 0.01, |d| {
        d.eval(0.5 * (d.t_old() + d.t_new()), &mut o);
        d.eval(0.3 * d.t_old() + 0.7 * d.t_new(), &mut o);
    })
    .unwrap();
    let st = s.stats();
    assert_eq!(st.rhs_evals, 2 + 15 * st.accepted + 11 * st.rejected);
}

fn dz_opts(rtol: f64, events: bool) -> SolverOptions {
    DeadZone::options(rtol, events)
}

/// Run the dead-zone system; returns final state, solver and the event-flagged step ends,
/// keeping only the last of each cluster of flags closer than 1e-6 s (refinements).
fn run_dz(
    sys: &DeadZone,
    v0: f64,
    rtol: f64,
    events: bool,
    tend: f64,
) -> ([f64; 2], Dop853, Vec<f64>) {
    let mut s = Dop853::new(2, dz_opts(rtol, events)).unwrap();
    let (mut t, mut y) = (0.0, [0.0, v0]);
    let mut flags: Vec<f64> = Vec::new();
    s.integrate(sys, &mut t, &mut y, tend, |d| {
        if d.event().is_some() {
            if let Some(l) = flags.last_mut() {
                if d.t_new() - *l < 1e-6 {
                    *l = d.t_new();
                    return;
                }
            }
            flags.push(d.t_new());
        }
    })
    .unwrap();
    assert_eq!(t, tend);
    (y, s, flags)
}

/// Test 5a: dead zone without damping (f continuous, kinks at |x| = b). The energy is
/// conserved analytically; with event location the steps end at the kinks and the error is
/// at the tolerance level, without it the kinked steps pass the error test with
/// O(h·ω²·δ) errors. The located event times match the analytic ones (free flight: x linear
/// in t inside the gap) to 1e-10.
#[test]
fn dead_zone_events_energy_and_times() {
    // generic parameters, and a case whose crossings fall exactly on max_step multiples
    for (b, v0) in [(1.13e-4, 0.0937), (1e-4, 0.1)] {
        let sys = DeadZone { w: W1K, b, c: 0.0 };
        let e0 = 0.5 * v0 * v0;
        let tend = 0.01;
        let an = sys.crossings(v0, tend);
        assert!(an.len() >= 6);
        let rtol = 1e-10;
        let (y_ev, s_ev, flags) = run_dz(&sys, v0, rtol, true, tend);
        let (y_no, s_no, _) = run_dz(&sys, v0, rtol, false, tend);
        let de_ev = (sys.energy(&y_ev) - e0).abs() / e0;
        let de_no = (sys.energy(&y_no) - e0).abs() / e0;
        assert!(de_ev < 1e3 * rtol, "energy error with events {de_ev:e}");
        assert!(de_ev * 30.0 < de_no, "with {de_ev:e} vs without {de_no:e}");
        assert_eq!(flags.len(), an.len(), "{flags:?} vs {an:?}");
        for (f, a) in flags.iter().zip(&an) {
            assert!((f - a).abs() <= 1e-10, "event at {f} vs analytic {a}");
        }
        assert!(s_ev.stats().events as usize >= an.len());
        assert_eq!(s_no.stats().events, 0);
    }
}

/// Test 5b: contact-only damping makes f discontinuous at the contact changes. Event
/// location (with the post-event derivative from the new side) still matches the analytic
/// crossing times and needs far fewer rejected steps than stepping blindly over the jumps.
#[test]
fn dead_zone_with_contact_damping_events() {
    let sys = DeadZone {
        w: W1K,
        b: 1.13e-4,
        c: 0.1 * W1K,
    };
    let v0 = 0.0937;
    let tend = 0.01;
    let an = sys.crossings(v0, tend);
    assert!(an.len() >= 4);
    for rtol in [1e-7, 1e-10] {
        let (_, s_ev, flags) = run_dz(&sys, v0, rtol, true, tend);
        let (_, s_no, _) = run_dz(&sys, v0, rtol, false, tend);
        assert_eq!(flags.len(), an.len(), "{flags:?} vs {an:?}");
        for (f, a) in flags.iter().zip(&an) {
            assert!(
                (f - a).abs() <= 1e-10,
                "rtol {rtol:e}: event at {f} vs analytic {a}"
            );
        }
        assert!(
            2 * s_ev.stats().rejected < s_no.stats().rejected,
            "{:?} vs {:?}",
            s_ev.stats(),
            s_no.stats()
        );
    }
}

/// Events do not disturb the landing on t_end, also across many short calls, and are
/// deterministic (including save/restore with event state).
#[test]
fn events_with_short_calls_land_exactly() {
    let sys = DeadZone {
        w: W1K,
        b: 1.13e-4,
        c: 0.1 * W1K,
    };
    let run = |split: u32| {
        let mut s = Dop853::new(2, dz_opts(1e-9, true)).unwrap();
        let (mut t, mut y) = (0.0, [0.0, 0.0937]);
        let mut flags = Vec::new();
        for i in 1..=split {
            let te = 0.006 * i as f64 / split as f64;
            s.integrate(&sys, &mut t, &mut y, te, |d| {
                if d.event().is_some() {
                    flags.push(d.t_new());
                }
            })
            .unwrap();
            assert_eq!(t.to_bits(), te.to_bits());
        }
        (y, flags, s)
    };
    let (y1, f1, _) = run(1);
    let (y2, f2, _) = run(600);
    let (y3, f3, _) = run(600);
    assert_eq!(y2.map(f64::to_bits), y3.map(f64::to_bits));
    assert_eq!(f2, f3);
    assert!((y1[0] - y2[0]).abs() < 1e-12 && (y1[1] - y2[1]).abs() < 1e-8);
    let an = sys.crossings(0.0937, 0.006);
    for a in an {
        assert!(f1.iter().any(|f| (f - a).abs() < 1e-10));
        assert!(f2.iter().any(|f| (f - a).abs() < 1e-10));
    }
}

/// Oscillator whose RHS returns NaN for t > t_bad.
struct NanAfter {
    t_bad: f64,
}
impl OdeSystem for NanAfter {
    fn dim(&self) -> usize {
        2
    }
    fn rhs(&self, t: f64, y: &[f64], d: &mut [f64]) {
        Oscillator { w: W1K }.rhs(t, y, d);
        if t > self.t_bad {
            d[1] = f64::NAN;
        }
    }
}

/// Test 6a: NaN from the RHS yields an error and leaves (t, y) at the last accepted point.
#[test]
fn nan_rhs_is_an_error_and_keeps_last_accepted_point() {
    for min_step in [0.0, 1e-9] {
        let mut o = osc_opts(W1K, 1e-9);
        o.min_step = min_step;
        let mut s = Dop853::new(2, o).unwrap();
        let (mut t, mut y) = (0.0, [1.0, 0.0]);
        let mut last = (0.0, [1.0, 0.0]);
        let r = s.integrate(&NanAfter { t_bad: 0.004 }, &mut t, &mut y, 0.01, |d| {
            last = (d.t_new(), [d.y_new()[0], d.y_new()[1]]);
        });
        match r {
            Err(SolverError::NonFinite { t: te, component }) => {
                assert_eq!(te, t);
                assert_eq!(component, 1);
            }
            other => panic!("unexpected {other:?}"),
        }
        assert!(t <= 0.004 && t > 0.0039, "t = {t}");
        assert_eq!(t, last.0);
        assert_eq!(y, last.1);
        assert!(y.iter().all(|v| v.is_finite()));
        assert!(osc_err(W1K, t, &y) < 1e-7);
    }
    // non-finite initial state or initial derivative
    let mut s = Dop853::new(2, osc_opts(W1K, 1e-9)).unwrap();
    let (mut t, mut y) = (0.0, [f64::NAN, 0.0]);
    let r = s.integrate(&Oscillator { w: W1K }, &mut t, &mut y, 1.0, |_| {});
    assert_eq!(
        r,
        Err(SolverError::NonFinite {
            t: 0.0,
            component: 0
        })
    );
    let (mut t, mut y) = (0.005, [1.0, 0.0]);
    let r = s.integrate(&NanAfter { t_bad: 0.004 }, &mut t, &mut y, 1.0, |_| {});
    assert_eq!(
        r,
        Err(SolverError::NonFinite {
            t: 0.005,
            component: 1
        })
    );
    assert_eq!((t, y), (0.005, [1.0, 0.0]));
}

/// Test 6b: invalid options and arguments are refused.
#[test]
fn invalid_options_are_refused() {
    let good = osc_opts(W1K, 1e-8);
    assert!(Dop853::new(2, good.clone()).is_ok());
    let mut bad = Vec::new();
    for rtol in [0.0, -1e-6, f64::NAN, f64::INFINITY] {
        bad.push(SolverOptions {
            rtol,
            ..good.clone()
        });
    }
    for atol in [
        vec![1e-8],
        vec![1e-8, 0.0],
        vec![1e-8, f64::NAN],
        vec![-1.0, 1.0],
    ] {
        bad.push(SolverOptions {
            atol,
            ..good.clone()
        });
    }
    for max_step in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        bad.push(SolverOptions {
            max_step,
            ..good.clone()
        });
    }
    for min_step in [-1e-9, 2.0, f64::NAN] {
        bad.push(SolverOptions {
            min_step,
            ..good.clone()
        });
    }
    for h0 in [0.0, -1e-6, f64::NAN] {
        bad.push(SolverOptions {
            initial_step: Some(h0),
            ..good.clone()
        });
    }
    bad.push(SolverOptions {
        max_steps_per_call: 0,
        ..good.clone()
    });
    for o in bad {
        assert!(
            matches!(
                Dop853::new(2, o.clone()),
                Err(SolverError::InvalidOptions(_))
            ),
            "accepted {o:?}"
        );
    }
    assert!(matches!(
        Dop853::new(
            0,
            SolverOptions {
                atol: vec![],
                ..good.clone()
            }
        ),
        Err(SolverError::InvalidOptions(_))
    ));

    let mut s = Dop853::new(2, good.clone()).unwrap();
    assert!(s.set_rtol(-1.0).is_err());
    assert!(s.set_rtol(1e-10).is_ok());
    assert_eq!(s.options().rtol, 1e-10);
    assert!(s
        .set_controller(ControllerParams {
            safe: 1.5,
            ..Default::default()
        })
        .is_err());
    let (mut t, mut y) = (0.0, [1.0, 0.0]);
    assert!(matches!(
        s.integrate(&Oscillator { w: W1K }, &mut t, &mut y, -1.0, |_| {}),
        Err(SolverError::InvalidTime { .. })
    ));
    let mut y3 = [1.0, 0.0, 0.0];
    assert!(matches!(
        s.integrate(&Oscillator { w: W1K }, &mut t, &mut y3, 1.0, |_| {}),
        Err(SolverError::DimensionMismatch { .. })
    ));
    let mut st = s.save_state();
    st.fsal_valid = true;
    st.fsal_y = vec![0.0; 3];
    assert!(matches!(
        s.restore_state(&st),
        Err(SolverError::InvalidState(_))
    ));
    // t_end == t is a no-op
    s.integrate(&Oscillator { w: W1K }, &mut t, &mut y, 0.0, |_| {
        panic!("no step expected")
    })
    .unwrap();
    assert_eq!(s.stats(), &SolverStats::default());
}

/// The step guard stops at the last accepted point.
#[test]
fn too_many_steps_keeps_last_accepted_point() {
    let mut o = osc_opts(W1K, 1e-9);
    o.max_steps_per_call = 5;
    let mut s = Dop853::new(2, o).unwrap();
    let (mut t, mut y) = (0.0, [1.0, 0.0]);
    let mut last = (0.0, [1.0, 0.0]);
    let r = s.integrate(&Oscillator { w: W1K }, &mut t, &mut y, 0.01, |d| {
        last = (d.t_new(), [d.y_new()[0], d.y_new()[1]]);
    });
    assert_eq!(r, Err(SolverError::TooManySteps { t }));
    assert_eq!((t, y), last);
    assert!(s.stats().accepted + s.stats().rejected <= 5);
    // continuing works and is consistent with a run that never stopped
    let mut o = osc_opts(W1K, 1e-9);
    o.max_steps_per_call = 1_000_000;
    let mut s2 = Dop853::new(2, o).unwrap();
    s2.restore_state(&s.save_state()).unwrap();
    s2.integrate(&Oscillator { w: W1K }, &mut t, &mut y, 0.01, |_| {})
        .unwrap();
    assert!(osc_err(W1K, 0.01, &y) <= 20.0 * 1e-9);
}

/// reset() forgets the step size and the FSAL derivative (so a changed f is seen at once).
#[test]
fn reset_forgets_history() {
    let mut s = Dop853::new(2, osc_opts(W1K, 1e-8)).unwrap();
    let (mut t, mut y) = (0.0, [1.0, 0.0]);
    s.integrate(&Oscillator { w: W1K }, &mut t, &mut y, 0.001, |_| {})
        .unwrap();
    assert!(s.next_step() > 0.0);
    let before = s.stats().clone();
    s.reset();
    assert_eq!(s.next_step(), 0.0);
    assert_eq!(s.stats(), &before);
    let st = s.save_state();
    assert!(!st.fsal_valid && st.fsal_f.is_empty() && st.h == 0.0);
    // same (t, y) but a different f: without reset the stale FSAL derivative would be used
    let w2 = 2.0 * W1K;
    s.integrate(&Oscillator { w: w2 }, &mut t, &mut y, 0.002, |_| {})
        .unwrap();
    let st = s.stats();
    let (acc, rej) = (st.accepted - before.accepted, st.rejected - before.rejected);
    assert_eq!(st.rhs_evals - before.rhs_evals, 2 + 12 * acc + 11 * rej);
    // exact: phase ω·0.001 then 2ω·0.001 from (x, v) at 0.001
    let (x1, v1) = ((W1K * 0.001).cos(), -W1K * (W1K * 0.001).sin());
    let tau = 0.001;
    let xe = x1 * (w2 * tau).cos() + v1 / w2 * (w2 * tau).sin();
    assert!((y[0] - xe).abs() < 1e-6, "{} vs {xe}", y[0]);
}
