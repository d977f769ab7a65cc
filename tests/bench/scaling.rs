//! How the cost scales (issue 12, item 4): wall time of the standard scenario per simulated
//! second for both integrators (accurate DOP853 at its default rtol, realtime RK4 at its
//! default 10 µs step, spec §20) against the number of planets N = 1..8 and against the
//! simulated time; and GA evaluations per second (`ShaperProblem::evaluate` on the compliant
//! set, the screening tolerance, 1 and 2 threads).
//!
//! `cargo bench --bench scaling` (criterion); `cargo bench --bench scaling -- quick` runs each
//! configuration once and prints one table (RHS evaluations are deterministic, the times are
//! the machine's). Never a timed test: nothing here asserts a duration.
use criterion::{criterion_group, Criterion};
use pgep::app::tolerance::{candidates, SCREEN_RTOL};
use pgep::optimize::evaluate_all;
use pgep::optimize::shaper_problem::{default_space, Objectives, ShaperProblem};
use pgep::params::{Integrator, Params, ShaperKind};
use pgep::sim::Simulation;
use std::hint::black_box;
use std::time::Instant;

/// The standard scenario (reference set, TS-RBM) with `n` planets and integrator `integ`.
fn scenario(n: u32, integ: Integrator) -> Params {
    let mut p = Params::reference();
    p.shaper = ShaperKind::Tsrbm;
    p.n_planets = n;
    p.planet_angles_deg = None;
    p.integrator = integ;
    p
}

/// Runs `p` from 0 to `t_end` with its own settings; returns the RHS evaluations.
fn run(p: &Params, t_end: f64) -> u64 {
    let mut sim = Simulation::new(p).expect("valid scenario");
    sim.advance_to(t_end).expect("the scenario runs");
    sim.stats().rhs_evals
}

const INTEGRATORS: [(&str, Integrator); 2] = [
    ("accurate", Integrator::Accurate),
    ("realtime", Integrator::Realtime),
];

/// GA screening problem of the compliant set (TS-RBM box), as `pgep optimize` sets it up.
fn ga_problem() -> ShaperProblem {
    let mut p = Params::compliant();
    p.shaper = ShaperKind::Tsrbm;
    ShaperProblem::new(
        &p,
        default_space(ShaperKind::Tsrbm),
        SCREEN_RTOL,
        Objectives::Weighted,
        None,
    )
    .expect("the compliant set sets up")
}

/// The candidates a GA batch evaluates: the tolerance study's three, repeated to `n`.
fn batch(n: usize) -> Vec<Vec<f64>> {
    let c = candidates();
    (0..n).map(|i| c[i % c.len()].to_vec()).collect()
}

fn bench_planets(c: &mut Criterion) {
    let mut g = c.benchmark_group("planets_1s");
    g.sample_size(10);
    for (name, integ) in INTEGRATORS {
        for n in 1..=8 {
            let p = scenario(n, integ);
            g.bench_function(format!("{name}_N{n}"), |b| {
                b.iter(|| black_box(run(&p, 1.0)))
            });
        }
    }
    g.finish();
}

fn bench_time(c: &mut Criterion) {
    let mut g = c.benchmark_group("simulated_time");
    g.sample_size(10);
    for (name, integ) in INTEGRATORS {
        for t_end in [0.25, 0.5, 1.0, 2.0] {
            let p = scenario(4, integ);
            g.bench_function(format!("{name}_{t_end}s"), |b| {
                b.iter(|| black_box(run(&p, t_end)))
            });
        }
    }
    g.finish();
}

fn bench_ga(c: &mut Criterion) {
    let prob = ga_problem();
    let xs = batch(8);
    let mut g = c.benchmark_group("ga_batch_of_8");
    g.sample_size(10);
    for jobs in [1, 2] {
        g.bench_function(format!("jobs{jobs}"), |b| {
            b.iter(|| black_box(evaluate_all(&prob, &xs, jobs).len()))
        });
    }
    g.finish();
}

criterion_group!(benches, bench_planets, bench_time, bench_ga);

/// Seconds of `f`, fastest of `reps` runs.
fn best_of<R>(reps: usize, mut f: impl FnMut() -> R) -> (f64, R) {
    let mut best = f64::INFINITY;
    let mut out = None;
    for _ in 0..reps {
        let t = Instant::now();
        let r = f();
        best = best.min(t.elapsed().as_secs_f64());
        out = Some(r);
    }
    (best, out.expect("reps >= 1"))
}

/// One pass of every configuration, printed as Markdown tables (fastest of 2 runs).
fn quick() {
    println!("| integrator | N | RHS evaluations / simulated s | ms / simulated s |");
    println!("|---|---|---|---|");
    for (name, integ) in INTEGRATORS {
        for n in 1..=8 {
            let p = scenario(n, integ);
            let (s, rhs) = best_of(2, || run(&p, 1.0));
            println!("| {name} | {n} | {rhs} | {:.1} |", 1e3 * s);
        }
    }
    println!();
    println!("| integrator | simulated time [s] | RHS evaluations | ms | ms / simulated s |");
    println!("|---|---|---|---|---|");
    for (name, integ) in INTEGRATORS {
        for t_end in [0.25, 0.5, 1.0, 2.0] {
            let p = scenario(4, integ);
            let (s, rhs) = best_of(2, || run(&p, t_end));
            println!(
                "| {name} | {t_end} | {rhs} | {:.1} | {:.1} |",
                1e3 * s,
                1e3 * s / t_end
            );
        }
    }
    println!();
    let prob = ga_problem();
    let xs = batch(8);
    println!("GA screening evaluations (compliant set, TS-RBM, rtol {SCREEN_RTOL:e}, from the MD snapshot):");
    for jobs in [1, 2] {
        let (s, r) = best_of(2, || evaluate_all(&prob, &xs, jobs));
        let feasible = r.iter().filter(|(e, _)| e.feasible()).count();
        println!(
            "  {jobs} thread(s): {:.2} evaluations/s ({} of {} feasible; {:.0} ms per evaluation)",
            xs.len() as f64 / s,
            feasible,
            xs.len(),
            1e3 * s / xs.len() as f64
        );
    }
}

fn main() {
    if std::env::args().any(|a| a == "quick") {
        quick();
    } else {
        benches();
        Criterion::default().configure_from_args().final_summary();
    }
}
