//! `pgep`: command-line front end of the PGEP model (simulate, modes).

use clap::{Parser, Subcommand};
use pgep::metrics;
use pgep::modes;
use pgep::optimize::{
    self,
    ga::GaSettings,
    nsga2::Nsga2Settings,
    report::{self, OptimizeOptions},
    shaper_problem::{default_space, Var},
};
use pgep::params::{Distribution, ParamFile, Params, ShaperKind};
use pgep::sim::{Outputs, Simulation, SolverSettings};
use std::io::Write;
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
    },
    /// Genetic-algorithm search of a shaper's parameters (spec §8, §15.7), or NSGA-II with --pareto.
    Optimize {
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
        /// Screening tolerance of the candidate runs.
        #[arg(long, default_value_t = 1e-7)]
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
        /// Output JSON file.
        #[arg(long, default_value = "optimum.json")]
        out: PathBuf,
        /// With --pareto: also write the front as CSV here.
        #[arg(long)]
        front_csv: Option<PathBuf>,
    },
    /// The paper's comparison (Table 3 layout, Table 2 sensitivity, distributions, backlash sweep,
    /// robustness) on the paper set and the compliant set; writes Markdown and CSV to --out-dir.
    Compare {
        #[command(flatten)]
        opts: pgep::compare::CompareArgs,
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

fn run(cli: Cli) -> Result<(), String> {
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
        } => {
            let mut params = p.load()?;
            if let Some(s) = shaper {
                params.shaper = s;
            }
            if let Some(d) = distribution {
                params.distribution_case = d;
            }
            params.validate().map_err(|e| e.to_string())?;
            let t_end = t_end.unwrap_or(params.sim_end_s);
            let settings = match rtol {
                Some(r) => SolverSettings::with_rtol(&params, r),
                None => SolverSettings::from_params(&params),
            };
            let fine = 1e-5;
            let ratio = (dt_out / fine).round();
            if !(ratio >= 1.0 && (ratio * fine - dt_out).abs() < 1e-12) {
                return Err(format!(
                    "--dt-out {dt_out} must be a positive multiple of 1e-5 s"
                ));
            }
            let start = std::time::Instant::now();
            let mut sim =
                Simulation::with_settings(&params, settings).map_err(|e| e.to_string())?;
            for w in &sim.model().gear.warnings {
                eprintln!("warning: {w}");
            }
            let rec = sim.run_sampled(t_end, fine).map_err(|e| e.to_string())?;
            let wall = start.elapsed().as_secs_f64();
            let db = sim.model().db_s;
            let m = metrics::compute(&rec, fine, &params, db);
            if let Some(path) = out {
                write_csv(&path, &rec, fine, ratio as usize, &params)
                    .map_err(|e| format!("{}: {e}", path.display()))?;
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
            print_metrics(&m);
            if let Some(path) = metrics_json {
                let s = serde_json::to_string_pretty(&m).map_err(|e| e.to_string())?;
                std::fs::write(&path, s).map_err(|e| format!("{}: {e}", path.display()))?;
            }
            Ok(())
        }
        Cmd::Optimize {
            p,
            shaper,
            vars,
            pop,
            gens,
            seed,
            jobs,
            rtol_screen,
            rtol_final,
            hydraulic_fill,
            min_energy_frac,
            max_drive_after_t0,
            init,
            pareto,
            out,
            front_csv,
        } => {
            let mut params = p.load()?;
            params.shaper = shaper;
            if hydraulic_fill {
                params.hydraulic_fill = true;
            }
            params.validate().map_err(|e| e.to_string())?;
            let space = if vars.is_empty() {
                default_space(params.shaper)
            } else {
                vars.iter()
                    .map(|v| parse_var(v))
                    .collect::<Result<Vec<_>, _>>()?
            };
            if space.is_empty() {
                return Err(format!(
                    "shaper {} has no parameters to optimise",
                    params.shaper.name()
                ));
            }
            let jobs = jobs.unwrap_or_else(optimize::default_jobs);
            let initial = init
                .iter()
                .map(|s| {
                    s.split(',')
                        .map(|x| {
                            x.trim()
                                .parse::<f64>()
                                .map_err(|e| format!("--init {s}: {e}"))
                        })
                        .collect()
                })
                .collect::<Result<Vec<Vec<f64>>, String>>()?;
            if pareto {
                let s = Nsga2Settings {
                    population: pop,
                    generations: gens,
                    seed,
                    jobs,
                    ..Default::default()
                };
                let mut bar = Progress::new(gens + 1, "NSGA-II");
                let rep = report::pareto_shaper(&params, space, &s, rtol_screen, |g, n| {
                    bar.set(g + 1, &format!("{n} evaluations"))
                })
                .map_err(|e| e.to_string())?;
                bar.finish();
                let js = serde_json::to_string_pretty(&rep).map_err(|e| e.to_string())?;
                std::fs::write(&out, js).map_err(|e| format!("{}: {e}", out.display()))?;
                println!(
                    "NSGA-II: {} evaluations in {:.1} s ({:.2} evaluations/s); front of {} points -> {}",
                    rep.evaluations,
                    rep.wall_s,
                    rep.evaluations as f64 / rep.wall_s,
                    rep.front.len(),
                    out.display()
                );
                let mut lines = vec![format!(
                    "{},jerk_ratio,arp_ratio,e_lost_kJ,t_track_s,objective,jerk_raw,jerk_lp10,arp_rms_long,e_regen_kJ,t_lash_s",
                    rep.space.iter().map(|v| v.key.clone()).collect::<Vec<_>>().join(",")
                )];
                println!("{}", lines[0]);
                for f in &rep.front {
                    let vals: Vec<String> = rep
                        .space
                        .iter()
                        .map(|v| format!("{:.6}", f.variables[&v.key]))
                        .collect();
                    let l = format!(
                        "{},{:.4},{:.4},{:.4},{:.4},{:.4},{:.3},{:.3},{:.3},{:.4},{:.5}",
                        vals.join(","),
                        f.jerk_ratio,
                        f.arp_ratio,
                        f.e_lost_kj,
                        f.t_track_s,
                        f.objective,
                        f.metrics.jerk_peak_raw,
                        f.metrics.jerk_peak_filt,
                        f.metrics.arp_rms_long,
                        f.metrics.e_regen_kj,
                        f.metrics.t_lash
                    );
                    println!("{l}");
                    lines.push(l);
                }
                if let Some(path) = front_csv {
                    std::fs::write(&path, lines.join("\n") + "\n")
                        .map_err(|e| format!("{}: {e}", path.display()))?;
                }
                return Ok(());
            }
            let o = OptimizeOptions {
                ga: GaSettings {
                    population: pop,
                    generations: gens,
                    seed,
                    jobs,
                    ..Default::default()
                },
                rtol_screen,
                rtol_final,
                min_energy_frac,
                initial,
                max_drive_after_t0: (max_drive_after_t0 > 0.0).then_some(max_drive_after_t0),
            };
            let mut bar = Progress::new(gens + 1, "GA");
            let rep = report::optimize_shaper(&params, space, &o, |r| {
                bar.set(
                    r.generation + 1,
                    &format!("best J {:.4} ({} evaluations)", r.best_f, r.evaluations),
                )
            })
            .map_err(|e| e.to_string())?;
            bar.finish();
            let js = serde_json::to_string_pretty(&rep).map_err(|e| e.to_string())?;
            std::fs::write(&out, js).map_err(|e| format!("{}: {e}", out.display()))?;
            println!(
                "GA ({} x {}): {} evaluations in {:.1} s wall ({:.2} evaluations/s, {jobs} threads) -> {}",
                pop,
                gens,
                rep.evaluations,
                rep.wall_s,
                rep.evals_per_s,
                out.display()
            );
            println!("optimum ({}):", rep.shaper);
            for (k, v) in &rep.variables {
                println!("  {k:<32} {v:.6}");
            }
            if let Some(c) = &rep.cubic {
                println!(
                    "  cubic: c1 = {:.6e} N·m/s³, c2 = {:.6e} N·m/s², c3 = {:.6e} N·m/s, c4 = {:.4} N·m, Δt = {:.5} s",
                    c.c1, c.c2, c.c3, c.c4, c.delta_t_s
                );
            }
            for (name, e) in [("screening", &rep.screening), ("final", &rep.final_run)] {
                println!(
                    "  {name:<9} rtol {:.0e}: J = {:.4}; jerk raw {:.3} ({:+.1} %), LP10 {:.3} ({:+.1} %), LP2 {:.3} ({:+.1} %); a_rp long {:.3} ({:+.1} %); E_regen {:.3} kJ ({:+.1} %); t_lash {:.4} s; t_track {:.4} s",
                    e.rtol,
                    e.objective,
                    e.metrics.jerk_peak_raw,
                    e.changes.jerk_raw_pct,
                    e.metrics.jerk_peak_filt,
                    e.changes.jerk_lp10_pct,
                    e.metrics.jerk_peak_lp2,
                    e.changes.jerk_lp2_pct,
                    e.metrics.arp_rms_long,
                    e.changes.arp_long_pct,
                    e.metrics.e_regen_kj,
                    e.changes.e_regen_pct,
                    e.metrics.t_lash,
                    e.metrics.t_track
                );
            }
            if !rep.keys_not_in_fmu.is_empty() {
                println!(
                    "  note: keys without an FMU variable yet: {}",
                    rep.keys_not_in_fmu.join(", ")
                );
            }
            Ok(())
        }
        Cmd::Compare { opts } => {
            let md = pgep::compare::run_report(&opts, &mut |l| eprintln!("{l}"))?;
            println!("{md}");
            println!("(written to {}/compare.md)", opts.out_dir.display());
            Ok(())
        }
        Cmd::Modes { p, damped } => {
            let params = p.load()?;
            let model = pgep::model::Model::new(&params).map_err(|e| e.to_string())?;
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
                for md in modes::damped_modes(&params).map_err(|e| e.to_string())? {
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

fn parse_var(s: &str) -> Result<Var, String> {
    let (k, r) = s
        .split_once('=')
        .ok_or_else(|| format!("--var {s}: expected KEY=LO:HI"))?;
    let (lo, hi) = r
        .split_once(':')
        .ok_or_else(|| format!("--var {s}: expected KEY=LO:HI"))?;
    let lo: f64 = lo.trim().parse().map_err(|e| format!("--var {s}: {e}"))?;
    let hi: f64 = hi.trim().parse().map_err(|e| format!("--var {s}: {e}"))?;
    if !(lo.is_finite() && hi.is_finite() && hi > lo) {
        return Err(format!("--var {s}: need finite LO < HI"));
    }
    if !Params::keys().iter().any(|x| x == k.trim()) {
        return Err(format!("--var {s}: unknown parameter key"));
    }
    Ok(Var {
        key: k.trim().to_string(),
        lo,
        hi,
    })
}

/// A progress bar on stderr (hidden when stderr is not a terminal).
struct Progress {
    total: usize,
    label: &'static str,
    tty: bool,
    start: std::time::Instant,
}

impl Progress {
    fn new(total: usize, label: &'static str) -> Self {
        use std::io::IsTerminal;
        Progress {
            total,
            label,
            tty: std::io::stderr().is_terminal(),
            start: std::time::Instant::now(),
        }
    }
    fn set(&mut self, done: usize, msg: &str) {
        if !self.tty {
            return;
        }
        let w = 30;
        let f = (done.min(self.total) * w) / self.total.max(1);
        eprint!(
            "\r{} [{}{}] {}/{} {:.0}s {msg}   ",
            self.label,
            "#".repeat(f),
            "-".repeat(w - f),
            done,
            self.total,
            self.start.elapsed().as_secs_f64()
        );
    }
    fn finish(&mut self) {
        if self.tty {
            eprintln!();
        }
    }
}

fn print_metrics(m: &metrics::Metrics) {
    println!("metrics (1e-5 s grid, spec §8/§15.4):");
    let rows: [(&str, f64, &str); 19] = [
        ("jerk_peak_raw", m.jerk_peak_raw, "m/s3"),
        ("jerk_peak_lp10", m.jerk_peak_filt, "m/s3"),
        ("jerk_peak_lp2", m.jerk_peak_lp2, "m/s3"),
        ("arp_rms_paper", m.arp_rms_paper, "m/s2"),
        ("arp_rms_long", m.arp_rms_long, "m/s2"),
        ("arp_planet_rms_paper", m.arp_planet_rms_paper, "m/s2"),
        ("arp_planet_rms_long", m.arp_planet_rms_long, "m/s2"),
        ("speed_fluct", m.speed_fluct_kmh, "km/h"),
        ("speed_dev_max", m.speed_dev_max_kmh, "km/h"),
        ("speed_fluct_hub", m.speed_fluct_hub_kmh, "km/h"),
        ("speed_fluct_fd", m.speed_fluct_fd_kmh, "km/h"),
        ("speed_fluct_motor", m.speed_fluct_motor_kmh, "km/h"),
        (
            "speed_fluct_fd_slipcorr",
            m.speed_fluct_fd_slipcorr_kmh,
            "km/h",
        ),
        ("acc_min", m.acc_min, "m/s2"),
        ("t_Tm_zero", m.t_tm_zero, "s"),
        ("t_lash", m.t_lash, "s"),
        ("t_track", m.t_track, "s"),
        ("E_regen", m.e_regen_kj, "kJ"),
        (
            "speed_fluct_hub_slipcorr",
            m.speed_fluct_hub_slipcorr_kmh,
            "km/h",
        ),
    ];
    for (k, v, u) in rows {
        println!("  {k:<26} {v:>14.6} {u}");
    }
}

/// Writes the reference-format CSV (columns of `shared/reference/README.md`) every `stride`
/// fine samples; `jerk_lp10`/`jerk_lp2` are filtered on the fine grid, then decimated.
fn write_csv(
    path: &PathBuf,
    rec: &[Outputs],
    fine: f64,
    stride: usize,
    p: &Params,
) -> std::io::Result<()> {
    let n = rec[0].n;
    let a: Vec<f64> = rec.iter().map(|o| o.a).collect();
    let lp10 = metrics::lowpass_jerk(&a, fine, p.jerk_lowpass_Hz);
    let lp2 = metrics::lowpass_jerk(&a, fine, 2.0);
    let compliant = p.driveline_compliance;
    let mut f = std::io::BufWriter::new(std::fs::File::create(path)?);
    let mut head = vec![
        "time",
        "v",
        "a",
        "jerk",
        "jerk_lp10",
        "a_rp",
        "T_m",
        "T_hyd",
        "w_sun",
        "w_carrier",
        "w_ring",
    ]
    .into_iter()
    .map(String::from)
    .collect::<Vec<_>>();
    for pre in ["delta_s", "delta_r", "F_s", "F_r"] {
        for i in 1..=n {
            head.push(format!("{pre}{i}"));
        }
    }
    head.push("v_ref".into());
    head.push("a_rp_planet_rms".into());
    if compliant {
        for c in [
            "jerk_lp2",
            "v_fd",
            "v_hub",
            "T_hs",
            "F_x",
            "a_rp_binrms",
            "a_rp_planet_binrms",
        ] {
            head.push(c.into());
        }
    }
    writeln!(f, "{}", head.join(","))?;
    let half = stride / 2;
    for (i, o) in rec.iter().enumerate().step_by(stride) {
        let mut row = vec![
            o.t,
            o.v,
            o.a,
            o.jerk,
            lp10[i],
            o.a_rp,
            o.t_m,
            o.t_hyd,
            o.w_sun,
            o.w_carrier,
            o.w_ring,
        ];
        row.extend_from_slice(&o.delta_s[..n]);
        row.extend_from_slice(&o.delta_r[..n]);
        row.extend_from_slice(&o.f_s[..n]);
        row.extend_from_slice(&o.f_r[..n]);
        row.push(o.v_ref);
        row.push(o.a_rp_planet_rms);
        if compliant {
            // bin RMS over the fine samples of [t - stride/2, t + stride/2)
            let lo = i.saturating_sub(half);
            let hi = (i + stride - half).min(rec.len());
            let bin = |g: &dyn Fn(&Outputs) -> f64| {
                let s: f64 = rec[lo..hi].iter().map(|x| g(x).powi(2)).sum();
                (s / (hi - lo) as f64).sqrt()
            };
            row.extend_from_slice(&[
                lp2[i],
                o.v_fd,
                o.v_hub,
                o.t_hs,
                o.f_x,
                bin(&|x| x.a_rp),
                bin(&|x| x.a_rp_planet_rms),
            ]);
        }
        let s: Vec<String> = row.iter().map(|x| format!("{x:.7e}")).collect();
        writeln!(f, "{}", s.join(","))?;
    }
    f.flush()
}
