use pgep::params::{Params, ShaperKind};
use pgep::sim::{Simulation, SolverSettings};
fn main() {
    let mut p = Params::reference();
    p.shaper = ShaperKind::RateLimit;
    p.rate_limit_Nm_per_s = 260.0;
    let mut sim = Simulation::with_settings(&p, SolverSettings::with_rtol(&p, 1e-7)).unwrap();
    let rec = sim.run_sampled(0.55, 1e-5).unwrap();
    for o in rec.iter().step_by(1000) { println!("{:.4} {:.6} {:.6}", o.t, o.t_m, o.t_reg); }
    println!("{:?}", sim.model().shaper.discrete());
}
