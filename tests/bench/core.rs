//! Speed of the physics core on the standard scenario (issue 2): wall time per simulated
//! second of the MD→RB transition at the tolerance that meets the reference agreement, with
//! RHS evaluations and step statistics printed once per configuration; and the DOP853 solver
//! alone on the analytic test problems it shares with its unit tests (`solver::test_problems`).
use criterion::{criterion_group, criterion_main, Criterion};
use pgep::params::{Params, ShaperKind};
use pgep::sim::{Simulation, SolverSettings};
use pgep::solver::test_problems::{DeadZone, Oscillator};
use pgep::solver::{Dop853, OdeSystem, SolverOptions};
use std::f64::consts::PI;
use std::hint::black_box;

fn run(p: &Params, rtol: f64, t_end: f64) -> Simulation {
    let mut sim = Simulation::with_settings(p, SolverSettings::with_rtol(p, rtol)).unwrap();
    sim.advance_to(t_end).unwrap();
    sim
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("standard_scenario_1s");
    g.sample_size(10);
    for (name, shaper) in [
        ("conventional", ShaperKind::Conventional),
        ("tsrbm", ShaperKind::Tsrbm),
    ] {
        for rtol in [1e-8, 1e-9] {
            let mut p = Params::reference();
            p.shaper = shaper;
            let s = run(&p, rtol, 1.0);
            let st = s.stats();
            eprintln!(
                "{name} rtol {rtol:e}: {} RHS evaluations, {} accepted, {} rejected, {} events per simulated second",
                st.rhs_evals, st.accepted, st.rejected, st.events
            );
            g.bench_function(format!("{name}_rtol{rtol:e}"), |b| {
                b.iter(|| black_box(run(&p, rtol, 1.0).time()))
            });
        }
    }
    g.finish();
}

/// Integrate `sys` from `y0` over [0, t_end] in one call; returns the final state.
fn solve<S: OdeSystem>(sys: &S, opts: &SolverOptions, y0: [f64; 2], t_end: f64) -> [f64; 2] {
    let mut s = Dop853::new(2, opts.clone()).unwrap();
    let (mut t, mut y) = (0.0, y0);
    s.integrate(sys, &mut t, &mut y, t_end, |_| {}).unwrap();
    y
}

/// The solver without the gear model: 10 periods of a 1 kHz oscillator (checked against the
/// analytic solution), and the dead-zone oscillator with contact damping and event location.
fn bench_solver(c: &mut Criterion) {
    let mut g = c.benchmark_group("solver_dop853");
    let rtol = 1e-9;
    let osc = Oscillator {
        w: 2.0 * PI * 1000.0,
    };
    let o = osc.options(rtol);
    let y = solve(&osc, &o, Oscillator::Y0, 0.01);
    assert!(osc.error(0.01, &y) <= 20.0 * rtol);
    g.bench_function("oscillator_10_periods", |b| {
        b.iter(|| black_box(solve(&osc, &o, Oscillator::Y0, 0.01)))
    });
    let dz = DeadZone {
        w: 2.0 * PI * 1000.0,
        b: 1.13e-4,
        c: 0.2 * PI * 1000.0,
    };
    let o = DeadZone::options(rtol, true);
    g.bench_function("dead_zone_events_10ms", |b| {
        b.iter(|| black_box(solve(&dz, &o, [0.0, 0.0937], 0.01)))
    });
    g.finish();
}

criterion_group!(benches, bench, bench_solver);
criterion_main!(benches);
