//! Bit-exact fingerprint and timing of the standard scenario (issue 12): every field of every
//! 1e-5 s sample (`Outputs`, Debug = shortest round-trip decimal, so equal text ⇔ equal bits)
//! hashed (FNV-1a 64), with the solver statistics and the wall time (best of `reps`) of the
//! unsampled run with and without the online metrics.
//! `cargo run --release --example bit_dump [rtol|default] [reps] [hash|time]`; compare the
//! printed lines of two builds to prove a change keeps the same bits (`time`: only the
//! unsampled runs, for instruction counts under valgrind).
use pgep::params::{Params, ShaperKind};
use pgep::sim::{Simulation, SolverSettings};
use std::fmt::Write;

/// FNV-1a 64 of a byte string.
fn fnv(h: &mut u64, bytes: &[u8]) {
    for b in bytes {
        *h ^= *b as u64;
        *h = h.wrapping_mul(0x100_0000_01b3);
    }
}

fn settings(p: &Params, rtol: Option<f64>) -> SolverSettings {
    rtol.map_or_else(
        || SolverSettings::from_params(p),
        |r| SolverSettings::with_rtol(p, r),
    )
}

fn main() {
    let rtol: Option<f64> = std::env::args()
        .nth(1)
        .filter(|s| s != "default")
        .map(|s| s.parse().expect("rtol"));
    let reps: usize = std::env::args()
        .nth(2)
        .map_or(3, |s| s.parse().expect("reps"));
    let hash = std::env::args().nth(3).is_none_or(|s| s != "time");
    for (set, base) in [
        ("reference", Params::reference()),
        ("compliant", Params::compliant()),
    ] {
        for shaper in [ShaperKind::Conventional, ShaperKind::Tsrbm] {
            let mut p = base.clone();
            p.shaper = shaper;
            let mut sim = Simulation::with_settings(&p, settings(&p, rtol)).unwrap();
            let rec = if hash {
                sim.run_sampled(p.sim_end_s, 1e-5).unwrap()
            } else {
                sim.advance_to(p.sim_end_s).unwrap();
                Vec::new()
            };
            let mut h = 0xcbf2_9ce4_8422_2325u64;
            let mut line = String::new();
            for o in &rec {
                line.clear();
                write!(line, "{o:?}").unwrap();
                fnv(&mut h, line.as_bytes());
            }
            let y = format!("{:?}", sim.state_vector());
            fnv(&mut h, y.as_bytes());
            let s = sim.stats();
            // CPU-bound timing of the unsampled run: with the online metrics (the FMU's
            // default, §19) and without (`Simulation::offline`)
            let time = |offline: bool| {
                let mut best = f64::INFINITY;
                let mut rhs = 0;
                for _ in 0..reps {
                    let t0 = std::time::Instant::now();
                    let st = settings(&p, rtol);
                    let mut sim = if offline {
                        Simulation::offline(&p, st).unwrap()
                    } else {
                        Simulation::with_settings(&p, st).unwrap()
                    };
                    sim.advance_to(p.sim_end_s).unwrap();
                    best = best.min(t0.elapsed().as_secs_f64());
                    rhs = sim.stats().rhs_evals;
                }
                (best * 1e3 / p.sim_end_s, rhs)
            };
            let (ms_on, rhs_on) = time(false);
            let (ms_off, rhs_off) = time(true);
            println!(
                "{set} {shaper:?} rtol {:e}: hash {h:016x} over {} samples; {} RHS, {} accepted, {} rejected, {} events; unsampled ms per simulated second (best of {reps}, wall, under load): {ms_on:.1} with online metrics ({rhs_on} RHS), {ms_off:.1} without ({rhs_off} RHS)",
                sim.settings().rtol,
                rec.len(),
                s.rhs_evals,
                s.accepted,
                s.rejected,
                s.events,
            );
        }
    }
}
