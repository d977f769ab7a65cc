//! The accurate integrator's tolerance study (spec §20.1, `pgep tolerance`, issue 12): every
//! metric of §8/§15.4 (on the 1e-5 s grid) of the standard scenario on both parameter sets at
//! a ladder of relative tolerances, as the change against rtol 1e-9; the optimiser's objective
//! J (§8, §15.7) of fixed candidates evaluated exactly as the GA screens them (from the MD
//! snapshot, [`ShaperProblem`]); the cost as right-hand-side evaluations and wall time per
//! simulated second. A tolerance is *converged* when every metric that is not rattle-sensitive
//! and every J is within [`CONVERGED_PCT`] of rtol 1e-9; the rattle-sensitive metrics
//! (post-impact rattle, §13) are reported beside.
//!
//! The result is a Markdown file (`scripts/results/tolerance.md`); the defaults it supports
//! are [`DEFAULT_RTOL`] (the accurate integrator, `solver_rtol` of both sets and the FMU's
//! default tolerance) and [`SCREEN_RTOL`] (the optimiser's screening runs).

use crate::app::table::{
    change_pct, change_table, metric_fields, rattle_sensitive, Cell, RATTLE_NOTE,
};
use crate::app::AppError;
use crate::metrics::{self, Metrics};
use crate::model::Layout;
use crate::optimize::shaper_problem::{default_space, Objectives, ShaperProblem};
use crate::optimize::Problem;
use crate::params::{Params, ShaperKind};
use crate::sim::{SimError, Simulation, SolverSettings};
use crate::solver::ErrorCensus;
use std::fmt::Write as _;
use std::time::Instant;

/// The metrics grid [s] (§16.1).
const GRID: f64 = 1e-5;

/// The reference tolerance of the study [-].
pub const REFERENCE_RTOL: f64 = 1e-9;

/// The tolerances of the study, the reference first [-].
pub const RTOLS: [f64; 7] = [1e-9, 3e-9, 1e-8, 3e-8, 1e-7, 3e-7, 1e-6];

/// A converged metric is within this of its value at [`REFERENCE_RTOL`] [%].
pub const CONVERGED_PCT: f64 = 0.5;

/// The default tolerance of the accurate integrator (`solver_rtol` of both sets, the FMU's
/// default tolerance). The study (`scripts/results/tolerance.md`) finds every metric of the
/// compliant set converged at every rtol of the ladder down to 1e-6; on the paper set the
/// long-window a_rp metrics (and J, which contains one) move by up to ±3 % without a trend
/// between 1e-8 and 1e-7 (post-impact rattle) while every other metric is converged. The
/// default stays 1e-8, the tolerance the FMU's tests document (see the report's reading).
pub const DEFAULT_RTOL: f64 = 1e-8;

/// The optimiser's screening tolerance (`pgep optimize --rtol-screen`): the loosest rtol of
/// the ladder at which the J of every study candidate is within [`CONVERGED_PCT`] of rtol 1e-9
/// on both sets (the optimum is re-run at 1e-9).
pub const SCREEN_RTOL: f64 = 1e-6;

/// One run of the study at one tolerance.
#[derive(Debug, Clone)]
pub struct Run {
    /// The metrics of the full run (§8/§15.4, 1e-5 s grid).
    pub metrics: Metrics,
    /// Right-hand-side evaluations per simulated second (full run).
    pub rhs_per_s: f64,
    /// Wall time per simulated second of the full run, sampling and metrics included [ms].
    pub wall_ms_per_s: f64,
    /// J of each [`candidates`] point, screened as the GA does (from the MD snapshot).
    pub j: Vec<f64>,
    /// Accepted and rejected steps of the full run.
    pub steps: (u64, u64),
    /// What set the full run's steps: the integrator's error census.
    pub census: ErrorCensus,
    /// The state layout of the run (the census's components are named by
    /// [`Layout::component_name`]).
    pub layout: Layout,
}

impl Run {
    /// The group of state components (a name with its planet number dropped: `d/dt e_p*`)
    /// that dominates the error estimate of the most trial steps, and its share of them [%].
    pub fn limiting_group(&self) -> (String, f64) {
        let mut groups: Vec<(String, u64)> = Vec::new();
        for (i, &c) in self.census.limiting.iter().enumerate() {
            let name = self.layout.component_name(i);
            let g = match name.trim_end_matches(|ch: char| ch.is_ascii_digit()) {
                stem if stem.len() < name.len() => format!("{stem}*"),
                _ => name.clone(),
            };
            match groups.iter_mut().find(|(n, _)| *n == g) {
                Some((_, total)) => *total += c,
                None => groups.push((g, c)),
            }
        }
        let (g, c) = groups
            .into_iter()
            .max_by(|a, b| a.1.cmp(&b.1).then(b.0.cmp(&a.0)))
            .unwrap_or_default();
        (g, 100.0 * c as f64 / self.census.trials.max(1) as f64)
    }
}

/// The GA candidates whose J the study follows (TSRBM, Hermite form: Δt [s], u0, u1): the
/// paper set's GA optimum (`scripts/results/ga_paper_tsrbm.json`), the box's centre and a
/// short, steep cubic.
pub fn candidates() -> Vec<[f64; 3]> {
    vec![
        [
            0.139_047_594_275_390_46,
            2.778_376_081_201_406,
            2.175_197_938_047_522,
        ],
        [0.115, 1.5, 1.5],
        [0.05, 0.5, 2.5],
    ]
}

/// Runs the study's configurations of `base` at `rtol`: the full standard run and the GA's
/// screening of [`candidates`].
pub fn run(base: &Params, rtol: f64) -> Result<Run, SimError> {
    let settings = SolverSettings::with_rtol(base, rtol);
    let start = Instant::now();
    let mut sim = Simulation::offline(base, settings)?;
    sim.set_error_census(true);
    let rec = sim.run_sampled(base.sim_end_s, GRID)?;
    let m = metrics::compute(&rec, GRID, base, sim.model().db_s);
    let wall = start.elapsed().as_secs_f64();
    let mut tsrbm = base.clone();
    tsrbm.shaper = ShaperKind::Tsrbm;
    let problem = ShaperProblem::new(
        &tsrbm,
        default_space(ShaperKind::Tsrbm),
        rtol,
        Objectives::Weighted,
        None,
    )?;
    let j = candidates()
        .iter()
        .map(|x| problem.evaluate(x).0.f[0])
        .collect();
    let stats = sim.stats();
    Ok(Run {
        metrics: m,
        rhs_per_s: stats.rhs_evals as f64 / base.sim_end_s,
        wall_ms_per_s: 1e3 * wall / base.sim_end_s,
        j,
        steps: (stats.accepted, stats.rejected),
        census: sim.error_census().cloned().unwrap_or_default(),
        layout: sim.model().layout,
    })
}

/// The largest |change| [%] of `r` against `r0`: over the converged metrics and every J, and
/// over the rattle-sensitive metrics of its set ([`rattle_sensitive`]; none when `compliant`).
pub fn worst_changes(r: &Run, r0: &Run, compliant: bool) -> (f64, f64) {
    let (mut conv, mut rattle) = (0.0f64, 0.0f64);
    for ((field, x0), (_, x)) in metric_fields(&r0.metrics)
        .iter()
        .zip(metric_fields(&r.metrics))
    {
        let d = match change_pct(x, *x0) {
            Some(d) => d.abs(),
            None if x == *x0 => 0.0,
            None => f64::INFINITY,
        };
        if rattle_sensitive(field, compliant) {
            rattle = rattle.max(d);
        } else {
            conv = conv.max(d);
        }
    }
    for (&j, &j0) in r.j.iter().zip(&r0.j) {
        conv = conv.max(change_pct(j, j0).map_or(f64::INFINITY, f64::abs));
    }
    (conv, rattle)
}

/// The reading of the step rows (from the error census of each set's runs, in report order:
/// name, the set's `max_step_mesh_fraction`, runs over [`RTOLS`]): what sets the step at the
/// default and the screening tolerance.
fn steps_reading(sets: &[(&str, f64, Vec<Run>)]) -> String {
    let at = |rtol: f64| RTOLS.iter().position(|&r| r == rtol).unwrap_or(0);
    let (d, sc) = (at(DEFAULT_RTOL), at(SCREEN_RTOL));
    let mut parts = Vec::new();
    for (name, fraction, runs) in sets {
        let set = name.split(" (").next().unwrap_or(name);
        let (group, share) = runs[d].limiting_group();
        let cap =
            |k: usize| 100.0 * runs[k].census.at_cap as f64 / runs[k].census.trials.max(1) as f64;
        parts.push(format!(
            "on the {set} the term of `{group}` dominates the error estimate of {share:.1} % of \
             the trial steps at rtol {DEFAULT_RTOL:e}, and {:.1} % of them run at the step cap \
             max_step = {fraction} / f_mesh ({:.1} % at {SCREEN_RTOL:e})",
            cap(d),
            cap(sc)
        ));
    }
    format!(
        "What sets the step (the integrator's error census, `Simulation::set_error_census`): {}. \
         The tolerance buys the accuracy of those components; where the steps reach the cap, a \
         looser rtol no longer lengthens them.",
        parts.join("; ")
    )
}

/// The Markdown report of both sets: per set a table of every metric at rtol 1e-9 and its
/// change at each looser tolerance in %, the J of the GA candidates, the worst changes, the
/// verdict and the cost.
pub fn report() -> Result<String, AppError> {
    let mut md = String::new();
    let _ = writeln!(
        md,
        "Command: `pgep tolerance` (standard scenario, Ec-BD, 80 km/h, metrics on the 1e-5 s \
         grid, spec §8/§15.4; accurate integrator DOP853). Change against rtol 1e-9, in %; \
         † = rattle-sensitive on the paper set ({RATTLE_NOTE}: reproducible between \
         implementations only statistically, tests/data/README.md), reported beside. J = the GA's objective of a TSRBM candidate \
         (Δt, u0, u1) screened from the MD snapshot as `pgep optimize` does. Converged: every \
         metric without † and every J within {CONVERGED_PCT} % of rtol 1e-9. Cost: RHS \
         evaluations per simulated second (deterministic) and wall ms per simulated second of \
         the full run with sampling and metrics (one core, machine-dependent). Steps (the full \
         run, deterministic): accepted per simulated second, the rejected and the capped \
         (h = max_step) share of the trial steps, and the state components whose term \
         dominates the error estimate (the integrator's error census; `d/dt e_p*` = the \
         planets' elastic rates together).\n"
    );
    let mut steps_read: Vec<(&str, f64, Vec<Run>)> = Vec::new();
    for (name, base, compliant) in [
        (
            "paper set (`pgep-reference.toml`)",
            Params::reference(),
            false,
        ),
        (
            "compliant set (`pgep-compliant.toml`, §15)",
            Params::compliant(),
            true,
        ),
    ] {
        let runs: Vec<Run> = RTOLS
            .iter()
            .map(|&r| run(&base, r))
            .collect::<Result<_, _>>()?;
        let labels: Vec<String> = RTOLS[1..].iter().map(|r| format!("{r:e}")).collect();
        let metrics: Vec<&Metrics> = runs.iter().map(|r| &r.metrics).collect();
        let mut t = change_table("rtol 1e-9", &labels, &metrics, compliant);
        for (k, x) in candidates().iter().enumerate() {
            let j0 = runs[0].j[k];
            let mut row = vec![
                Cell::text(format!("J ({:.3}, {:.2}, {:.2})", x[0], x[1], x[2])),
                Cell::num(j0, format!("{j0:.5}")),
            ];
            for r in &runs[1..] {
                let d = change_pct(r.j[k], j0).unwrap_or(f64::NAN);
                row.push(Cell::num(d, format!("{d:+.2}")));
            }
            t.row(row);
        }
        let mut worst = vec![Cell::text("worst converged change [%]"), Cell::text("")];
        let mut worst_r = vec![
            Cell::text("worst rattle-sensitive change † [%]"),
            Cell::text(""),
        ];
        let mut verdict = vec![Cell::text("converged"), Cell::text("yes")];
        for r in &runs[1..] {
            let (c, rt) = worst_changes(r, &runs[0], compliant);
            worst.push(Cell::num(c, format!("{c:.2}")));
            // the compliant set has no rattle-sensitive metric (see the rattle section of src/app/table.rs)
            worst_r.push(if compliant {
                Cell::text("-")
            } else {
                Cell::num(rt, format!("{rt:.2}"))
            });
            verdict.push(Cell::text(if c <= CONVERGED_PCT { "yes" } else { "no" }));
        }
        t.row(worst);
        t.row(worst_r);
        t.row(verdict);
        let mut cost = vec![Cell::text("RHS evaluations per simulated second")];
        let mut wall = vec![Cell::text("wall ms per simulated second")];
        for r in &runs {
            cost.push(Cell::num(r.rhs_per_s, format!("{:.0}", r.rhs_per_s)));
            wall.push(Cell::num(
                r.wall_ms_per_s,
                format!("{:.0}", r.wall_ms_per_s),
            ));
        }
        t.row(cost);
        t.row(wall);
        let mut accepted = vec![Cell::text("accepted steps per simulated second")];
        let mut rejected = vec![Cell::text("rejected steps [% of trial steps]")];
        let mut capped = vec![Cell::text("trial steps at the step cap [%]")];
        let mut limiting = vec![Cell::text("error estimate set by [% of trial steps]")];
        for r in &runs {
            let (acc, rej) = r.steps;
            accepted.push(Cell::num(
                acc as f64 / base.sim_end_s,
                format!("{:.0}", acc as f64 / base.sim_end_s),
            ));
            let trials = r.census.trials.max(1) as f64;
            let rej_pct = 100.0 * rej as f64 / (acc + rej).max(1) as f64;
            rejected.push(Cell::num(rej_pct, format!("{rej_pct:.1}")));
            let cap_pct = 100.0 * r.census.at_cap as f64 / trials;
            capped.push(Cell::num(cap_pct, format!("{cap_pct:.1}")));
            let (group, share) = r.limiting_group();
            limiting.push(Cell::text(format!("{group} {share:.1}")));
        }
        t.row(accepted);
        t.row(rejected);
        t.row(capped);
        t.row(limiting);
        steps_read.push((name, base.max_step_mesh_fraction, runs));
        let _ = writeln!(md, "**{name}**\n\n{}", t.markdown());
    }
    let _ = writeln!(
        md,
        "Reading: the screening tolerance of `pgep optimize` is the loosest rtol of the ladder \
         at which every J is within {CONVERGED_PCT} % of rtol 1e-9 on both sets: \
         {SCREEN_RTOL:e} (the optimum is re-run at 1e-9). The accurate integrator's default \
         stays {DEFAULT_RTOL:e}: the compliant set is converged at every rtol of the ladder, the \
         paper set's long-window a_rp metrics (and J) jitter without a trend between 1e-8 and \
         1e-7 (post-impact rattle after the first impact at 0.207 s), and the FMU's tests \
         document their bounds at 1e-8."
    );
    let _ = writeln!(md, "\n{}", steps_reading(&steps_read));
    Ok(md)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The limiting group adds the planets' components up under one name and reports its share
    /// of the trial steps; a name without a number stays itself.
    #[test]
    fn limiting_group_sums_the_planets() {
        // the paper set: e_s = 0, …, d/dt e_p1 … d/dt e_p4 = 11 … 14, omega_ref = 16
        let layout = crate::model::Model::new(&Params::reference())
            .unwrap()
            .layout;
        let run = |counts: &[(usize, u64)]| {
            let mut limiting = vec![0; layout.dim];
            for &(i, c) in counts {
                limiting[i] = c;
            }
            Run {
                metrics: Metrics::default(),
                rhs_per_s: 0.0,
                wall_ms_per_s: 0.0,
                j: Vec::new(),
                steps: (0, 0),
                census: ErrorCensus {
                    trials: limiting.iter().sum(),
                    rejected: vec![0; layout.dim],
                    limiting,
                    at_cap: 0,
                },
                layout,
            }
        };
        let ep = |k: usize| layout.rate(Layout::EP + k);
        // 30 of 100 on e_s alone, 60 over the three planets
        let (g, share) = run(&[
            (0, 30),
            (ep(0), 20),
            (ep(1), 20),
            (ep(2), 20),
            (layout.w_ref, 10),
        ])
        .limiting_group();
        assert_eq!((g.as_str(), share), ("d/dt e_p*", 60.0));
        let (g, share) =
            run(&[(0, 70), (ep(0), 10), (ep(1), 10), (layout.w_ref, 10)]).limiting_group();
        assert_eq!((g.as_str(), share), ("e_s", 70.0));
    }
}
