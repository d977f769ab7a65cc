//! `pgep optimize`: the GA search of a shaper's parameters (spec §8, §15.7), or NSGA-II with
//! `--pareto`; the runs and reports are [`pgep::app::optimum_report`]'s.

use crate::progress::Progress;
use crate::{parse_shaper, ParamArgs};
use pgep::app::optimum_report::{self, OptimizeOptions};
use pgep::app::robust_report::{self, RobustOptions};
use pgep::app::{robust_problem, stop, write_file, AppError};
use pgep::optimize::{
    self,
    ga::GaSettings,
    nsga2::Nsga2Settings,
    shaper_problem::{default_space, Var},
};
use pgep::params::Params;
use pgep::params::ShaperKind;
use pgep::sim::{Simulation, SolverSettings};
use std::path::PathBuf;

/// Arguments of `pgep optimize`.
#[derive(clap::Args)]
pub struct OptimizeArgs {
    #[command(flatten)]
    p: ParamArgs,
    /// Shaper whose parameter box is searched (names and codes as for `simulate --shaper`).
    #[arg(long, value_parser = parse_shaper, default_value = "tsrbm")]
    shaper: ShaperKind,
    /// Decision variable KEY=LO:HI (repeatable; replaces the shaper's default box).
    #[arg(long = "var", value_name = "KEY=LO:HI")]
    vars: Vec<String>,
    /// Population size.
    #[arg(long, default_value_t = 50)]
    pop: usize,
    /// Generations.
    #[arg(long, default_value_t = 60)]
    gens: usize,
    /// Random seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Worker threads (default: available parallelism).
    #[arg(long)]
    jobs: Option<usize>,
    /// Screening tolerance of the candidate runs (the tolerance study's choice,
    /// scripts/results/tolerance.md).
    #[arg(long, default_value_t = pgep::app::tolerance::SCREEN_RTOL)]
    rtol_screen: f64,
    /// Tolerance of the final re-run of the optimum (from t = 0).
    #[arg(long, default_value_t = 1e-9)]
    rtol_final: f64,
    /// Hydraulic fill of the shaped torque (sets hydraulic_fill = true).
    #[arg(long)]
    hydraulic_fill: bool,
    /// Constraint: E_regen >= FRAC x the conventional run's.
    #[arg(long)]
    min_energy_frac: Option<f64>,
    /// Constraint: the motor stops driving (T_m <= 0) within this time after t0 [s]; 0 = off.
    #[arg(long, default_value_t = 0.20)]
    max_drive_after_t0: f64,
    /// Initial point(s) "v1,v2,..." placed in the first population.
    #[arg(long = "init", value_name = "V1,V2,..")]
    init: Vec<String>,
    /// Multi-objective NSGA-II over jerk, a_rp, regenerated energy lost and t_track.
    #[arg(long)]
    pareto: bool,
    /// Brake blending of the candidates (spec §21.2; sets `blending`): fixed | series | shaped,
    /// or the code 0 | 1 | 2. In the shaper x blending search (--stop-energy-frac, --robust) the
    /// reference is the conventional step with the fixed split; otherwise the conventional step
    /// with this blending.
    #[arg(long)]
    blending: Option<String>,
    /// Energy budget over the whole stop (spec §21.3-§21.4): E_regen,stop >= FRAC x the
    /// conventional fixed-split stop's (nominal parameters, vehicle integrator). Switches to
    /// the shaper x blending search (report: the corners, the stop, CPU time).
    #[arg(long, value_name = "FRAC")]
    stop_energy_frac: Option<f64>,
    /// Robustness (spec §21.4): also evaluate every candidate with the backlash and the mean
    /// mesh stiffness x (1 - D) and x (1 + D) (four corners; D = 0.5: x0.5/x1.5) and optimise the
    /// worst case; the nominal is reported beside. Switches to the shaper x blending search.
    #[arg(long, value_name = "D")]
    robust: Option<f64>,
    /// Output JSON file.
    #[arg(long, default_value = "optimum.json")]
    out: PathBuf,
    /// With --pareto: also write the front as CSV here.
    #[arg(long)]
    front_csv: Option<PathBuf>,
}

/// Runs `pgep optimize`: writes the JSON report (and the front CSV) and prints a summary.
pub fn run(a: OptimizeArgs) -> Result<(), AppError> {
    let mut params = a.p.load().map_err(AppError::Usage)?;
    params.shaper = a.shaper;
    if a.hydraulic_fill {
        params.hydraulic_fill = true;
    }
    if let Some(b) = &a.blending {
        params
            .set_from_str("blending", b)
            .map_err(|e| AppError::Usage(format!("--blending {b}: {e}")))?;
    }
    params.validate()?;
    if let Some(d) = a.robust {
        if !(d > 0.0 && d < 1.0) {
            return Err(AppError::Usage(format!(
                "--robust {d}: the corners' half-width D must lie in (0, 1) (factors 1 - D, 1 + D)"
            )));
        }
    }
    if let Some(f) = a.stop_energy_frac {
        if !(f > 0.0 && f <= 2.0) {
            return Err(AppError::Usage(format!(
                "--stop-energy-frac {f}: must lie in (0, 2]"
            )));
        }
    }
    let space = if a.vars.is_empty() {
        default_space(params.shaper)
    } else {
        a.vars
            .iter()
            .map(|v| parse_var(v))
            .collect::<Result<Vec<_>, _>>()?
    };
    if space.is_empty() {
        return Err(AppError::Usage(format!(
            "shaper {} has no parameters to optimise",
            params.shaper.name()
        )));
    }
    let jobs = a.jobs.unwrap_or_else(optimize::default_jobs);
    let initial = a
        .init
        .iter()
        .map(|s| {
            s.split(',')
                .map(|x| {
                    x.trim()
                        .parse::<f64>()
                        .map_err(|e| AppError::Usage(format!("--init {s}: {e}")))
                })
                .collect()
        })
        .collect::<Result<Vec<Vec<f64>>, AppError>>()?;
    let out = &a.out;
    // the expected duration, before the run: one candidate-length run of the set at the
    // screening tolerance, times the evaluations, over the threads
    let evaluations = a.pop * (a.gens + 1);
    let robust = a.stop_energy_frac.is_some() || a.robust.is_some();
    let t_eval = if robust {
        // each candidate of the robust search: one transition run per corner and one stop
        let corners = robust_options(&a, Vec::new()).corners().len();
        corners as f64 * time_one_evaluation(&params, a.rtol_screen)? + time_one_stop(&params)?
    } else {
        time_one_evaluation(&params, a.rtol_screen)?
    };
    let expected = expected_duration(evaluations, t_eval, jobs);
    eprintln!(
        "{}: population {} over {} generations (with the initial one): at most {evaluations} \
         candidates of ~{t_eval:.2} s of runs each on {jobs} threads, expected ~{expected:.0} s \
         (~{:.1} min) plus the final re-run at rtol {:e}; the bar shows the ETA",
        if a.pareto { "NSGA-II" } else { "GA" },
        a.pop,
        a.gens + 1,
        expected / 60.0,
        a.rtol_final
    );
    if robust {
        return run_robust(&a, &params, space, initial, jobs);
    }
    if a.pareto {
        let s = Nsga2Settings {
            population: a.pop,
            generations: a.gens,
            seed: a.seed,
            jobs,
            ..Default::default()
        };
        let mut bar = Progress::new(a.gens + 1, "NSGA-II");
        let rep = optimum_report::pareto_shaper(&params, space, &s, a.rtol_screen, |g, n| {
            bar.set(g + 1, &format!("{n} evaluations"))
        })?;
        bar.finish();
        return front_out(
            &a,
            &serde_json::to_string_pretty(&rep)?,
            rep.front_table(),
            (rep.evaluations, rep.wall_s, f64::NAN),
        );
    }
    let o = OptimizeOptions {
        ga: GaSettings {
            population: a.pop,
            generations: a.gens,
            seed: a.seed,
            jobs,
            ..Default::default()
        },
        rtol_screen: a.rtol_screen,
        rtol_final: a.rtol_final,
        min_energy_frac: a.min_energy_frac,
        initial,
        max_drive_after_t0: (a.max_drive_after_t0 > 0.0).then_some(a.max_drive_after_t0),
    };
    let mut bar = Progress::new(a.gens + 1, "GA");
    let mut rep = optimum_report::optimize_shaper(&params, space, &o, |r| {
        bar.set(
            r.generation + 1,
            &format!("best J {:.4} ({} evaluations)", r.best_f, r.evaluations),
        )
    })?;
    bar.finish();
    // the command that wrote the report, so a results file says how to reproduce it
    rep.command = command_line();
    write_file(out, &serde_json::to_string_pretty(&rep)?)?;
    println!(
        "GA ({} x {}): {} evaluations ({} distinct candidates simulated) in {:.1} s wall ({:.2} evaluations/s, {jobs} threads) -> {}",
        a.pop,
        a.gens,
        rep.evaluations,
        rep.distinct_evaluations,
        rep.wall_s,
        rep.evals_per_s,
        out.display()
    );
    print!("{}", rep.summary());
    Ok(())
}

/// The shaper x blending search under the stop's energy budget and the robustness corners
/// (`--stop-energy-frac`, `--robust`): GA, or NSGA-II with `--pareto`.
fn run_robust(
    a: &OptimizeArgs,
    params: &Params,
    space: Vec<Var>,
    initial: Vec<Vec<f64>>,
    jobs: usize,
) -> Result<(), AppError> {
    let o = robust_options(a, initial);
    let n_corners = o.corners().len();
    eprintln!(
        "{} over shaper {} x blending {:?}: population {} over {} generations, each candidate \
         {n_corners} transition run(s) at rtol {:e} and one stop (vehicle integrator), {jobs} threads",
        if a.pareto { "NSGA-II" } else { "GA" },
        params.shaper.name(),
        params.blending,
        a.pop,
        a.gens + 1,
        a.rtol_screen
    );
    let out = &a.out;
    if a.pareto {
        let s = Nsga2Settings {
            population: a.pop,
            generations: a.gens,
            seed: a.seed,
            jobs,
            ..Default::default()
        };
        let mut bar = Progress::new(a.gens + 1, "NSGA-II");
        let mut rep = robust_report::pareto_robust(params, space, &s, &o, |g, n| {
            bar.set(g + 1, &format!("{n} evaluations"))
        })?;
        bar.finish();
        rep.command = command_line();
        return front_out(
            a,
            &serde_json::to_string_pretty(&rep)?,
            rep.front_table(),
            (rep.evaluations, rep.wall_s, rep.cpu_s),
        );
    }
    let ga = GaSettings {
        population: a.pop,
        generations: a.gens,
        seed: a.seed,
        jobs,
        ..Default::default()
    };
    let mut bar = Progress::new(a.gens + 1, "GA");
    let mut rep = robust_report::optimize_robust(params, space, &ga, &o, |r| {
        bar.set(
            r.generation + 1,
            &format!("best J {:.4} ({} evaluations)", r.best_f, r.evaluations),
        )
    })?;
    bar.finish();
    rep.command = command_line();
    write_file(out, &serde_json::to_string_pretty(&rep)?)?;
    println!(
        "GA ({} x {}): {} evaluations in {:.1} s wall, {:.1} s CPU ({:.2} evaluations/s, {jobs} threads) -> {}",
        a.pop,
        a.gens,
        rep.evaluations,
        rep.wall_s,
        rep.cpu_s,
        rep.evals_per_s,
        out.display()
    );
    print!("{}", rep.summary());
    Ok(())
}

/// Wall time [s] of one run of `params` over the candidate runs' span (t = 0 to the end of the
/// last metric window) at the screening tolerance.
fn time_one_evaluation(params: &Params, rtol: f64) -> Result<f64, AppError> {
    let t_end = [
        params.metric_jerk_window_s[1],
        params.metric_arp_window_long_s[1],
        params.metric_speed_window_s[1],
    ]
    .into_iter()
    .fold(0.0, f64::max);
    let start = std::time::Instant::now();
    let mut sim = Simulation::offline(params, SolverSettings::with_rtol(params, rtol))
        .map_err(|e| AppError::Usage(format!("cannot build the model: {e}")))?;
    let _ = sim.run_sampled(t_end, 1e-5);
    Ok(start.elapsed().as_secs_f64())
}

/// Writes an NSGA-II report (`json`) to `--out`, prints its summary line and its front, and
/// writes the front to `--front-csv` if given; `run` = (evaluations, wall s, CPU s or NaN).
fn front_out(
    a: &OptimizeArgs,
    json: &str,
    front: pgep::app::table::Table,
    run: (usize, f64, f64),
) -> Result<(), AppError> {
    let (evaluations, wall, cpu) = run;
    write_file(&a.out, json)?;
    let cpu = if cpu.is_nan() {
        String::new()
    } else {
        format!(" wall, {cpu:.1} s CPU")
    };
    println!(
        "NSGA-II: {evaluations} evaluations in {wall:.1} s{cpu} ({:.2} evaluations/s); front of {} points -> {}",
        evaluations as f64 / wall,
        front.len(),
        a.out.display()
    );
    let csv = front.csv();
    print!("{csv}");
    if let Some(path) = &a.front_csv {
        write_file(path, &csv)?;
    }
    Ok(())
}

/// The command line that wrote a report ("pgep" and the arguments), so a results file says how
/// to reproduce it.
fn command_line() -> Vec<String> {
    std::iter::once("pgep".to_string())
        .chain(std::env::args().skip(1))
        .collect()
}

/// The robust search's options from the command line, with the initial points `initial`.
fn robust_options(a: &OptimizeArgs, initial: Vec<Vec<f64>>) -> RobustOptions {
    RobustOptions {
        rtol_screen: a.rtol_screen,
        rtol_final: a.rtol_final,
        stop_energy_frac: a.stop_energy_frac,
        robust: a.robust,
        initial,
        max_drive_after_t0: (a.max_drive_after_t0 > 0.0).then_some(a.max_drive_after_t0),
    }
}

/// Wall time [s] of one stop of `params` as the robust search runs it (the vehicle
/// integrator, `robust_problem::stop_params`).
fn time_one_stop(params: &Params) -> Result<f64, AppError> {
    let start = std::time::Instant::now();
    stop::stop(&robust_problem::stop_params(params))
        .map_err(|e| AppError::Usage(format!("cannot run the stop: {e}")))?;
    Ok(start.elapsed().as_secs_f64())
}

/// Expected wall time [s] of `evaluations` runs of `t_eval` seconds each on `jobs` threads.
fn expected_duration(evaluations: usize, t_eval: f64, jobs: usize) -> f64 {
    evaluations as f64 * t_eval / jobs.max(1) as f64
}

/// Parses a decision variable `KEY=LO:HI` (a known parameter key, finite LO < HI).
fn parse_var(s: &str) -> Result<Var, AppError> {
    let bad = |why: String| AppError::Usage(format!("--var {s}: {why}"));
    let (k, r) = s
        .split_once('=')
        .ok_or_else(|| bad("expected KEY=LO:HI".into()))?;
    let (lo, hi) = r
        .split_once(':')
        .ok_or_else(|| bad("expected KEY=LO:HI".into()))?;
    let lo: f64 = lo.trim().parse().map_err(|e| bad(format!("{e}")))?;
    let hi: f64 = hi.trim().parse().map_err(|e| bad(format!("{e}")))?;
    if !(lo.is_finite() && hi.is_finite() && hi > lo) {
        return Err(bad("need finite LO < HI".into()));
    }
    if !Params::keys().iter().any(|x| x == k.trim()) {
        return Err(bad("unknown parameter key".into()));
    }
    Ok(Var {
        key: k.trim().to_string(),
        lo,
        hi,
    })
}
