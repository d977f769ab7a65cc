//! The integrators' work–precision study (spec §20, `pgep integrators`): every metric of
//! §8/§15.4 (on the 1e-5 s grid) of the standard scenario on both parameter sets with the
//! accurate integrator at its default tolerance, with RK4 at fixed steps, and with the
//! `vehicle` step, as the change against the accurate integrator at rtol 1e-9; the cost as
//! right-hand-side evaluations per simulated second (deterministic, unlike wall time).
//!
//! The result is a Markdown file (`scripts/results/integrators.md`) that README quotes between
//! the markers [`BEGIN`] and [`END`]; `pgep integrators --check README.md` fails when README
//! differs from what the command writes now.

use crate::app::table::{change_table, Cell, RATTLE_NOTE};
use crate::app::AppError;
use crate::metrics::{self, Metrics};
use crate::params::{Integrator, Params};
use crate::sim::{SimError, Simulation, SolverSettings};
use std::fmt::Write as _;

/// Marker before the generated block in README.md.
pub const BEGIN: &str = "<!-- BEGIN INTEGRATORS -->";
/// Marker after the generated block in README.md.
pub const END: &str = "<!-- END INTEGRATORS -->";

/// The metrics grid [s] (§16.1).
const GRID: f64 = 1e-5;

/// One configuration of the study.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Config {
    /// Column label.
    pub label: &'static str,
    /// Integrator.
    pub integrator: Integrator,
    /// rtol (accurate) [-].
    pub rtol: f64,
    /// Fixed step (realtime) [s].
    pub step: f64,
}

/// The study's columns: the reference (accurate at 1e-9) first.
pub const CONFIGS: [Config; 5] = [
    Config {
        label: "accurate, rtol 1e-9 (reference)",
        integrator: Integrator::Accurate,
        rtol: 1e-9,
        step: 0.0,
    },
    Config {
        label: "accurate, rtol 1e-8 (default)",
        integrator: Integrator::Accurate,
        rtol: 1e-8,
        step: 0.0,
    },
    Config {
        label: "realtime, h = 10 µs (default)",
        integrator: Integrator::Realtime,
        rtol: 1e-8,
        step: 1e-5,
    },
    Config {
        label: "realtime, h = 20 µs",
        integrator: Integrator::Realtime,
        rtol: 1e-8,
        step: 2e-5,
    },
    Config {
        label: "vehicle (0.8 × RK4 limit)",
        integrator: Integrator::Vehicle,
        rtol: 1e-8,
        step: 0.0,
    },
];

/// One run of the study: its metrics, RHS evaluations per simulated second and the step used.
#[derive(Debug, Clone)]
pub struct Run {
    /// The metrics (§8/§15.4, 1e-5 s grid).
    pub metrics: Metrics,
    /// Right-hand-side evaluations per simulated second.
    pub rhs_per_s: f64,
    /// The fixed step [s] (`None`: accurate).
    pub step: Option<f64>,
}

/// Runs one configuration on `base` (the standard scenario to its `sim_end_s`).
pub fn run(base: &Params, c: &Config) -> Result<Run, SimError> {
    let mut p = base.clone();
    p.integrator = c.integrator;
    if c.step > 0.0 {
        p.realtime_step_s = c.step;
    }
    let settings = SolverSettings::with_rtol(&p, c.rtol);
    let mut sim = Simulation::with_settings(&p, settings)?;
    let rec = sim.run_sampled(p.sim_end_s, GRID)?;
    let m = metrics::compute(&rec, GRID, &p, sim.model().db_s);
    Ok(Run {
        metrics: m,
        rhs_per_s: sim.stats().rhs_evals as f64 / p.sim_end_s,
        step: sim.fixed_step(),
    })
}

/// The Markdown report of both sets: per set a table of every metric, its value with the
/// reference integrator and the change of each other configuration in %, then the cost.
pub fn report() -> Result<String, AppError> {
    let mut md = String::new();
    let _ = writeln!(
        md,
        "Command: `pgep integrators` (standard scenario, Ec-BD, 80 km/h, metrics on the 1e-5 s \
         grid, spec §8/§15.4). Change against the accurate integrator at rtol 1e-9, in %; \
         † = rattle-sensitive on the paper set ({RATTLE_NOTE}: reproducible between \
         implementations only statistically, tests/data/README.md). Cost: right-hand-side \
         evaluations per simulated second.\n"
    );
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
        let runs: Vec<Run> = CONFIGS
            .iter()
            .map(|c| run(&base, c))
            .collect::<Result<_, _>>()?;
        let labels: Vec<String> = CONFIGS[1..].iter().map(|c| c.label.to_string()).collect();
        let metrics: Vec<&Metrics> = runs.iter().map(|r| &r.metrics).collect();
        let mut t = change_table("reference", &labels, &metrics, compliant);
        let mut cost = vec![
            Cell::text("RHS evaluations per simulated second"),
            Cell::num(runs[0].rhs_per_s, format!("{:.0}", runs[0].rhs_per_s)),
        ];
        for r in &runs[1..] {
            cost.push(Cell::num(r.rhs_per_s, format!("{:.0}", r.rhs_per_s)));
        }
        t.row(cost);
        let mut steps = vec![Cell::text("fixed step [µs]"), Cell::text("")];
        for r in &runs[1..] {
            steps.push(match r.step {
                Some(h) => Cell::num(h, format!("{:.2}", h * 1e6)),
                None => Cell::text(""),
            });
        }
        t.row(steps);
        let _ = writeln!(md, "**{name}**\n\n{}", t.markdown());
    }
    Ok(md)
}

/// `text` with the block between [`BEGIN`] and [`END`] replaced by `block`; `None` if the
/// markers are missing.
pub fn splice(text: &str, block: &str) -> Option<String> {
    splice_between(text, BEGIN, END, block)
}

/// `text` with the block between the markers `begin` and `end` replaced by `block`; `None` if
/// the markers are missing. The marker format (`<!-- BEGIN NAME -->` … `<!-- END NAME -->`,
/// the body starting on the line after BEGIN) is described once, in
/// `scripts/pgep_py/tools/readme_block.py`, whose Python splice writes the same.
pub fn splice_between(text: &str, begin: &str, end: &str, block: &str) -> Option<String> {
    let a = text.find(begin)? + begin.len();
    let b = text[a..].find(end)? + a;
    Some(format!("{}\n{}{}", &text[..a], block, &text[b..]))
}
