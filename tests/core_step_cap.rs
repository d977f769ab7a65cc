//! The integrator step cap `max_step_mesh_fraction` (spec §17.5) over its whole allowed range
//! (validated `> 0, <= 10`): a loose cap must neither multiply the work nor change the
//! trajectory. With a cap of several mesh periods, the first trial step (Hairer's initial
//! estimate, ≈ 2.8 mesh periods on the paper set) ends far off the solution and across some
//! backlash surface; the solver used to retake it up to the spurious linearly interpolated
//! root and try the rejected size again, without end (1.8 million rejections and events in
//! 0.01 s at fraction 10).

use pgep::params::{Params, ShaperKind};
use pgep::sim::{Outputs, Simulation, SolverSettings};

/// The first part of the MD stage, long before the transition at t0 = 0.2 s.
const T_END: f64 = 0.02;
/// Relative tolerance of both runs.
const RTOL: f64 = 1e-8;

/// The paper set (conventional shaper, no online metrics) with the cap `fraction`, advanced
/// to [`T_END`] sampling every 1e-5 s.
fn run(fraction: f64) -> (Simulation, Vec<Outputs>) {
    let mut p = Params::reference();
    p.shaper = ShaperKind::Conventional;
    p.online_metrics = false;
    let mut s = SolverSettings::with_rtol(&p, RTOL);
    s.max_step_mesh_fraction = fraction;
    let mut sim = Simulation::with_settings(&p, s).unwrap();
    // a storm must fail the test, not hang it: 10x any bound below
    sim.set_step_budget(Some(200_000)).unwrap();
    let rec = sim.run_sampled(T_END, 1e-5).unwrap();
    (sim, rec)
}

/// Contact region of a mesh deflection `d` with half backlash `db`: +1 / −1 in contact on
/// the drive / coast flank, 0 in the backlash.
fn region(d: f64, db: f64) -> i8 {
    if d > db {
        1
    } else if d < -db {
        -1
    } else {
        0
    }
}

/// Smallest distance of any sun or ring mesh deflection to the backlash surfaces ±Δb over
/// the record, relative to Δb, or −1 if a mesh changes its contact region.
fn contact_margin(sim: &Simulation, rec: &[Outputs]) -> f64 {
    let m = sim.model();
    let mut margin = f64::INFINITY;
    for o in rec {
        for i in 0..o.n {
            for (d, d0, db) in [
                (o.delta_s[i], rec[0].delta_s[i], m.db_s),
                (o.delta_r[i], rec[0].delta_r[i], m.db_r),
            ] {
                if region(d, db) != region(d0, db) {
                    return -1.0;
                }
                margin = margin.min((d - db).abs().min((d + db).abs()) / db);
            }
        }
    }
    margin
}

/// §17.5 at fractions 1.1 … 10 (the storm set in between 1.0 and 1.1): the same work as the default
/// cap 0.1 up to the search for the first step, no event (the default-cap run shows that no
/// mesh changes contact before T_END), and the same state within the tolerance.
#[test]
fn loose_step_cap_costs_no_more_and_gives_the_same_trajectory() {
    let (sim0, rec0) = run(0.1);
    let st0 = sim0.stats();
    // the MD stage before t0: every mesh stays in (or out of) contact, so no event is due
    // (the closest approach to a surface is ≈ 0.3 % of Δb)
    let margin = contact_margin(&sim0, &rec0);
    assert!(
        margin > 0.0,
        "a mesh changes contact before {T_END} s: margin {margin}"
    );
    assert_eq!(st0.events, 0);
    // the step is set by accuracy (≈ 16 steps per mesh period at rtol 1e-8), not by the cap
    // 0.1/f_mesh: a looser cap may cost the first step's search (each rejection shrinks the
    // trial at least by the controller's 1/0.9, at most 3x: from ≈ 2.8 mesh periods down to
    // the accuracy-limited 0.06 of one in < 40 rejections), nothing else
    let steps0 = st0.accepted + st0.rejected;
    let y0 = sim0.state_vector();
    let atol = sim0.model().atol(RTOL / 1e-8);
    for fraction in [1.1, 1.5, 2.0, 5.0, 10.0] {
        let (sim, _) = run(fraction);
        let st = sim.stats();
        let steps = st.accepted + st.rejected;
        assert!(
            steps <= steps0 + 40 && st.rejected <= st0.rejected + 40,
            "fraction {fraction}: {} accepted + {} rejected steps, {} with the cap 0.1",
            st.accepted,
            st.rejected,
            steps0
        );
        assert_eq!(st.events, 0, "fraction {fraction}: spurious events");
        // both runs keep the local error per step below atol + rtol |y|, and they take the
        // same ≈ 1900 accuracy-limited steps: their states differ by a fraction of that
        // (measured: < 0.07 of it); 10x allows for the different first steps
        for (i, (&a, &b)) in sim.state_vector().iter().zip(y0).enumerate() {
            let tol = 10.0 * (atol[i] + RTOL * b.abs());
            assert!(
                (a - b).abs() <= tol,
                "fraction {fraction}: y[{i}] = {a}, {b} with the cap 0.1 (tolerance {tol})"
            );
        }
    }
}
