//! `pgep`: command-line front end of the PGEP model (simulate, optimize, compare, modes). The
//! argument parsing (clap) lives here; the work is the library's and its application layer's
//! ([`pgep::app`]).

// the binary's modules sit in src/bin/pgep/ (a file directly in src/bin/ would be another binary)
#[path = "pgep/compare_args.rs"]
mod compare_args;
#[path = "pgep/optimize.rs"]
mod optimize;
#[path = "pgep/pack.rs"]
mod pack;
#[path = "pgep/progress.rs"]
mod progress;

use clap::{Parser, Subcommand};
use pgep::app::{table::metrics_table, trajectory, AppError};
use pgep::metrics;
use pgep::model::modes;
use pgep::params::{Distribution, ParamFile, Params, ShaperKind};
use pgep::sim::{Simulation, SolverSettings};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "pgep",
    version,
    about = "Planetary-gear electrical powertrain (PGEP) transient torsional model"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

/// `--shaper`: a name of `ShaperKind` (`tsrbm`, `rate-limit`, `two_stage`, …) or its FMU code.
fn parse_shaper(s: &str) -> Result<ShaperKind, String> {
    ShaperKind::parse(s)
        .ok_or_else(|| format!("unknown shaper {s:?}: allowed {}", ShaperKind::allowed()))
}

/// `--distribution`: `Hd_BD`, `hd-bd`, `Hd-BD`, … or the FMU code 1, 2, 3.
fn parse_distribution(s: &str) -> Result<Distribution, String> {
    Distribution::parse(s).ok_or_else(|| {
        format!(
            "unknown distribution {s:?}: allowed {}",
            Distribution::allowed()
        )
    })
}

#[derive(clap::Args)]
struct ParamArgs {
    /// Parameter file (TOML, full set or overrides on top of the reference set).
    #[arg(long)]
    params: Option<PathBuf>,
    /// Start from the compliant-driveline set of spec §15 instead of the reference set.
    #[arg(long)]
    compliant: bool,
    /// KEY=VALUE override of any TOML key (VALUE is TOML, or a plain string) or FMU parameter
    /// name in the FMU's unit (`--set N=3`, `--set tsrbm_dt=0.09`, `--set v0=20` in m/s,
    /// `--set shaper=tsrbm` or `--set shaper=1`).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
}

impl ParamArgs {
    fn load(&self) -> Result<Params, String> {
        let mut p = if self.compliant {
            Params::compliant()
        } else {
            Params::reference()
        };
        if let Some(path) = &self.params {
            let text =
                std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
            // a complete file replaces the set; a partial one overrides keys
            match ParamFile::parse(&text) {
                Ok(f) => p = f.params,
                Err(_) => p
                    .apply_toml_overrides(&text)
                    .map_err(|e| format!("{}: {e}", path.display()))?,
            }
        }
        for kv in &self.set {
            let (k, v) = kv
                .split_once('=')
                .ok_or_else(|| format!("--set {kv}: expected KEY=VALUE"))?;
            let k = k.trim();
            if Params::keys().iter().any(|x| x == k) {
                p.set_from_str(k, v.trim())
                    .map_err(|e| format!("--set {kv}: {e}"))?;
            } else if let Some(r) = pgep::fmi2::vars::set_parameter_from_str(&mut p, k, v) {
                r.map_err(|e| format!("--set {kv}: {e}"))?;
            } else {
                // neither a key nor an FMU name: the key error, with its near keys
                p.set_from_str(k, v.trim())
                    .map_err(|e| format!("--set {kv}: {e} (nor is it an FMU parameter name)"))?;
            }
        }
        Ok(p)
    }
}

#[derive(Subcommand)]
enum Cmd {
    /// Simulate the MD→RB transition and write the reference-format CSV; prints the metrics.
    Simulate {
        #[command(flatten)]
        p: ParamArgs,
        /// Motor-torque shaper: conventional, tsrbm, rate_limit, two_stage, input_shaped,
        /// external (`-` or `_`), or the FMU code 0..5.
        #[arg(long, value_parser = parse_shaper)]
        shaper: Option<ShaperKind>,
        /// Braking distribution: Hd_BD, Eq_BD, Ec_BD (any case, `-` or `_`), or the code 1..3.
        #[arg(long, value_parser = parse_distribution)]
        distribution: Option<Distribution>,
        /// End time [s] (default: sim_end_s of the parameters).
        #[arg(long)]
        t_end: Option<f64>,
        /// CSV output interval [s]; metrics are always computed on the 1e-5 s grid (§16.1).
        #[arg(long, default_value_t = 1e-4)]
        dt_out: f64,
        /// Relative tolerance of the integrator (absolute tolerances scale alike).
        #[arg(long)]
        rtol: Option<f64>,
        /// Output CSV file.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Also write the metrics as JSON here.
        #[arg(long)]
        metrics_json: Option<PathBuf>,
        /// Also print what sets the accurate integrator's steps: the state components whose
        /// term dominates the error estimate, and the share of steps at the step cap (the
        /// error census).
        #[arg(long)]
        census: bool,
    },
    /// Genetic-algorithm search of a shaper's parameters (spec §8, §15.7), or NSGA-II with --pareto.
    Optimize(optimize::OptimizeArgs),
    /// The paper's comparison (Table 3 layout, Table 2 sensitivity, distributions, backlash sweep,
    /// robustness) on the paper set and the compliant set; writes Markdown and CSV to --out-dir.
    Compare {
        #[command(flatten)]
        opts: compare_args::CompareArgs,
    },
    /// Pack the FMU (dist/PGEP.fmu) around the built shared library (scripts/build-fmu).
    Pack(pack::PackArgs),
    /// The integrators' work–precision study (spec §20): every metric with the accurate, the
    /// realtime and the vehicle integrator on both sets; writes the Markdown table.
    Integrators {
        /// Write the table here.
        #[arg(long, default_value = "scripts/results/integrators.md")]
        out: PathBuf,
        /// Also rewrite the block between the markers of this README.
        #[arg(long)]
        readme: Option<PathBuf>,
        /// Check instead: exit 1 if this README's block differs from the table computed now.
        #[arg(long)]
        check: Option<PathBuf>,
    },
    /// Energy over a whole stop (spec §21.3): the scenario from t0 to rest; prints the
    /// regenerated and friction-brake energy, the time to rest and the stopping distance.
    Stop {
        #[command(flatten)]
        p: ParamArgs,
        /// Motor-torque shaper (as for `simulate`).
        #[arg(long, value_parser = parse_shaper)]
        shaper: Option<ShaperKind>,
        /// Also write the metrics as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
        /// Instead: the stop table (compliant set; shapers × blending × actuator), written to
        /// scripts/results/stop.md.
        #[arg(long)]
        table: bool,
        /// With --table: also rewrite the block between the markers of this README.
        #[arg(long)]
        readme: Option<PathBuf>,
        /// With --table: exit 1 if this README's block differs from the table computed now.
        #[arg(long)]
        check: Option<PathBuf>,
    },
    /// The accurate integrator's tolerance study (spec §20.1): every metric and the GA's J at
    /// rtol 1e-9 … 1e-6 on both sets; writes the Markdown table.
    Tolerance {
        /// Write the table here.
        #[arg(long, default_value = "scripts/results/tolerance.md")]
        out: PathBuf,
    },
    /// Linearised natural frequencies with multiplicities (§10), and damped modes (§15.5).
    Modes {
        #[command(flatten)]
        p: ParamArgs,
        /// Also print damped modes from the Jacobian eigenvalues.
        #[arg(long)]
        damped: bool,
    },
}

/// The error census of `sim` (`pgep simulate --census`): the components that dominate at least
/// 1 % of the trial steps' error estimates, and the share of steps at the step cap.
fn print_census(sim: &Simulation) {
    let Some(c) = sim.error_census() else {
        return;
    };
    if let Some(h) = sim.fixed_step() {
        println!(
            "what sets the step: the fixed step {h:e} s of the {} integrator (no error estimate)",
            sim.settings().integrator.name()
        );
        return;
    }
    let trials = c.trials.max(1) as f64;
    println!(
        "what sets the step (error census of {} trial steps; {:.1} % at the step cap): the \
         term that dominates the error estimate",
        c.trials,
        100.0 * c.at_cap as f64 / trials
    );
    let layout = sim.model().layout;
    for (i, share) in c.ranked().into_iter().filter(|&(_, s)| s >= 0.01) {
        println!(
            "  {:<12} {:5.1} % of the trial steps, {} of them rejected",
            layout.component_name(i),
            100.0 * share,
            c.rejected[i]
        );
    }
}

/// A generated Markdown table `md` (written by `command`): with `check`, exit 1 unless that
/// README's block between `markers` equals it; else write it to `out` and, with `readme`,
/// into that README's block.
fn generated_block(
    md: &str,
    command: &str,
    (begin, end): (&str, &str),
    out: &PathBuf,
    readme: Option<PathBuf>,
    check: Option<PathBuf>,
) -> Result<(), AppError> {
    use pgep::app::integrators::splice_between;
    let spliced = |path: &PathBuf| -> Result<(String, String), AppError> {
        let text = std::fs::read_to_string(path).map_err(AppError::io(path))?;
        let new = splice_between(&text, begin, end, md)
            .ok_or_else(|| AppError::Usage(format!("{}: no {begin} … {end}", path.display())))?;
        Ok((text, new))
    };
    if let Some(path) = check {
        let (text, want) = spliced(&path)?;
        if want != text {
            return Err(AppError::Usage(format!(
                "{}: the table differs from `{command}` (run it with --readme)",
                path.display()
            )));
        }
        println!("{}: the table of `{command}` is current", path.display());
        return Ok(());
    }
    pgep::app::write_file(out, md)?;
    if let Some(path) = readme {
        let (_, new) = spliced(&path)?;
        pgep::app::write_file(&path, &new)?;
    }
    print!("{md}");
    eprintln!("(written to {})", out.display());
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<(), AppError> {
    match cli.cmd {
        Cmd::Simulate {
            p,
            shaper,
            distribution,
            t_end,
            dt_out,
            rtol,
            out,
            metrics_json,
            census,
        } => {
            let mut params = p.load().map_err(AppError::Usage)?;
            if let Some(s) = shaper {
                params.shaper = s;
            }
            if let Some(d) = distribution {
                params.distribution_case = d;
            }
            params.validate()?;
            let t_end = t_end.unwrap_or(params.sim_end_s);
            let settings = match rtol {
                Some(r) => SolverSettings::with_rtol(&params, r),
                None => SolverSettings::from_params(&params),
            };
            let fine = 1e-5;
            let ratio = (dt_out / fine).round();
            if !(ratio >= 1.0 && (ratio * fine - dt_out).abs() < 1e-12) {
                return Err(AppError::Usage(format!(
                    "--dt-out {dt_out} must be a positive multiple of 1e-5 s"
                )));
            }
            let start = std::time::Instant::now();
            let mut sim = Simulation::offline(&params, settings)?;
            sim.set_error_census(census);
            for w in &sim.model().gear.warnings {
                eprintln!("warning: {w}");
            }
            let rec = sim.run_sampled(t_end, fine)?;
            let wall = start.elapsed().as_secs_f64();
            let db = sim.model().db_s;
            let m = metrics::compute(&rec, fine, &params, db);
            if let Some(path) = out {
                let f = std::fs::File::create(&path).map_err(AppError::io(&path))?;
                let mut w = std::io::BufWriter::new(f);
                trajectory::write_reference_csv(&mut w, &rec, fine, ratio as usize, &params)
                    .map_err(AppError::io(&path))?;
            }
            let stats = sim.stats();
            println!(
                "simulated {t_end} s in {wall:.3} s wall ({:.1} ms per simulated second); steps {} accepted, {} rejected, {} events, {} RHS evaluations",
                1e3 * wall / t_end,
                stats.accepted,
                stats.rejected,
                stats.events,
                stats.rhs_evals
            );
            if census {
                print_census(&sim);
            }
            println!("metrics (1e-5 s grid, spec §8/§15.4):");
            print!("{}", metrics_table(&m).text("  "));
            if let Some(path) = metrics_json {
                pgep::app::write_file(&path, &serde_json::to_string_pretty(&m)?)?;
            }
            Ok(())
        }
        Cmd::Optimize(a) => optimize::run(a),
        Cmd::Compare { opts } => {
            let o: pgep::app::compare::CompareOptions = opts.into();
            let md = pgep::app::compare::run_report(&o, &mut |l| eprintln!("{l}"))?;
            println!("{md}");
            println!("(written to {}/compare.md)", o.out_dir.display());
            Ok(())
        }
        Cmd::Pack(a) => pack::run(a),
        Cmd::Stop {
            table: true,
            readme,
            check,
            ..
        } => {
            use pgep::app::stop::{table, BEGIN, END};
            let md = table()?;
            let out = PathBuf::from("scripts/results/stop.md");
            generated_block(&md, "pgep stop --table", (BEGIN, END), &out, readme, check)
        }
        Cmd::Stop {
            p, shaper, json, ..
        } => {
            let mut params = p.load().map_err(AppError::Usage)?;
            if let Some(s) = shaper {
                params.shaper = s;
            }
            params.validate()?;
            let m = pgep::app::stop::stop(&params)?;
            println!(
                "stop from t0 = {} s: at rest after {:.3} s and {:.2} m; E_regen over the stop {:.3} kJ, \
                 friction brakes {:.3} kJ, kinetic energy at t0 {:.3} kJ",
                params.transition_time_s,
                m.t_stop_s,
                m.distance_m,
                m.e_regen_stop_kj,
                m.e_friction_stop_kj,
                m.e_kinetic_kj
            );
            if let Some(path) = json {
                pgep::app::write_file(&path, &serde_json::to_string_pretty(&m)?)?;
            }
            Ok(())
        }
        Cmd::Integrators { out, readme, check } => {
            use pgep::app::integrators::{report, BEGIN, END};
            let md = report()?;
            generated_block(&md, "pgep integrators", (BEGIN, END), &out, readme, check)
        }
        Cmd::Tolerance { out } => {
            let md = pgep::app::tolerance::report()?;
            pgep::app::write_file(&out, &md)?;
            print!("{md}");
            eprintln!("(written to {})", out.display());
            Ok(())
        }
        Cmd::Modes { p, damped } => {
            let params = p.load().map_err(AppError::Usage)?;
            let model = pgep::model::Model::new(&params)?;
            println!("{:>12}  {:>5}  type", "f [Hz]", "mult");
            for md in modes::natural_modes(&model) {
                println!("{:>12.3}  {:>5}  {}", md.f_hz, md.multiplicity, md.kind);
            }
            println!(
                "planet-mode closed form sqrt(r_bp^2 (k_sp + k_rp)/J_p)/2pi = {:.3} Hz",
                modes::planet_mode_closed_form(&model)
            );
            if damped {
                println!("\ndamped modes (Jacobian eigenvalues at the MD state, mean stiffness):");
                println!("{:>12}  {:>7}  {:>5}", "f [Hz]", "zeta", "mult");
                for md in modes::damped_modes(&params)? {
                    println!(
                        "{:>12.3}  {:>7.4}  {:>5}",
                        md.f_hz, md.zeta, md.multiplicity
                    );
                }
            }
            Ok(())
        }
    }
}
