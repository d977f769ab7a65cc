//! Speed of the physics core on the standard scenario (issue 2): wall time per simulated
//! second of the MD→RB transition at the tolerance that meets the reference agreement, with
//! RHS evaluations and step statistics printed once per configuration.
use criterion::{criterion_group, criterion_main, Criterion};
use pgep::params::{Params, ShaperKind};
use pgep::sim::{Simulation, SolverSettings};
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

criterion_group!(benches, bench);
criterion_main!(benches);
