//! Quick timing of the physics core (no sampling): `cargo run --release --example core_speed [rtol]`.
//! The criterion benchmark `cargo bench --bench core` is the authoritative measurement.
use pgep::params::{Params, ShaperKind};
use pgep::sim::{Simulation, SolverSettings};

fn main() {
    let rtol: f64 = std::env::args()
        .nth(1)
        .map_or(1e-8, |s| s.parse().expect("rtol"));
    let t_end: f64 = std::env::args()
        .nth(2)
        .map_or(1.0, |s| s.parse().expect("t_end"));
    let reps: usize = std::env::args()
        .nth(3)
        .map_or(3, |s| s.parse().expect("reps"));
    for shaper in [ShaperKind::Conventional, ShaperKind::Tsrbm] {
        let mut p = Params::reference();
        p.shaper = shaper;
        let t = std::time::Instant::now();
        let mut best = f64::INFINITY;
        let mut stats = None;
        for _ in 0..reps {
            let t0 = std::time::Instant::now();
            let mut sim =
                Simulation::with_settings(&p, SolverSettings::with_rtol(&p, rtol)).unwrap();
            sim.advance_to(t_end).unwrap();
            best = best.min(t0.elapsed().as_secs_f64());
            stats = Some(sim.stats());
        }
        let s = stats.unwrap();
        println!(
            "{shaper:?} rtol {rtol:e}: {:.1} ms per simulated second (best of reps, total {:.2} s); {} RHS, {} accepted, {} rejected, {} events",
            best * 1e3 / t_end,
            t.elapsed().as_secs_f64(),
            s.rhs_evals,
            s.accepted,
            s.rejected,
            s.events
        );
    }
}
