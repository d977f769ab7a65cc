//! `pgep`: command-line front end of the PGEP model (simulate, modes).

use clap::{Parser, Subcommand, ValueEnum};
use pgep::metrics;
use pgep::modes;
use pgep::params::{Distribution, ParamFile, Params, ShaperKind};
use pgep::sim::{Outputs, Simulation, SolverSettings};
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(name = "pgep", version, about = "Planetary-gear electrical powertrain (PGEP) transient torsional model")]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Clone, Copy, ValueEnum)]
enum ShaperArg {
    Conventional,
    Tsrbm,
    RateLimit,
    TwoStage,
    InputShaped,
}

impl ShaperArg {
    fn kind(self) -> ShaperKind {
        match self {
            ShaperArg::Conventional => ShaperKind::Conventional,
            ShaperArg::Tsrbm => ShaperKind::Tsrbm,
            ShaperArg::RateLimit => ShaperKind::RateLimit,
            ShaperArg::TwoStage => ShaperKind::TwoStage,
            ShaperArg::InputShaped => ShaperKind::InputShaped,
        }
    }
}

#[derive(Clone, Copy, ValueEnum)]
#[allow(non_camel_case_types)]
enum DistArg {
    Hd_BD,
    Eq_BD,
    Ec_BD,
}

#[derive(clap::Args)]
struct ParamArgs {
    /// Parameter file (TOML, full set or overrides on top of the reference set).
    #[arg(long)]
    params: Option<PathBuf>,
    /// Start from the compliant-driveline set of spec §15 instead of the reference set.
    #[arg(long)]
    compliant: bool,
    /// KEY=VALUE override of any TOML key (VALUE is TOML, or a plain string).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
}

impl ParamArgs {
    fn load(&self) -> Result<Params, String> {
        let mut p = if self.compliant { Params::compliant() } else { Params::reference() };
        if let Some(path) = &self.params {
            let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
            // a complete file replaces the set; a partial one overrides keys
            match ParamFile::parse(&text) {
                Ok(f) => p = f.params,
                Err(_) => p.apply_toml_overrides(&text).map_err(|e| format!("{}: {e}", path.display()))?,
            }
        }
        for kv in &self.set {
            let (k, v) = kv.split_once('=').ok_or_else(|| format!("--set {kv}: expected KEY=VALUE"))?;
            p.set_from_str(k.trim(), v.trim()).map_err(|e| e.to_string())?;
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
        /// Motor-torque shaper.
        #[arg(long, value_enum)]
        shaper: Option<ShaperArg>,
        /// Braking distribution.
        #[arg(long, value_enum)]
        distribution: Option<DistArg>,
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
                params.shaper = s.kind();
            }
            if let Some(d) = distribution {
                params.distribution_case = match d {
                    DistArg::Hd_BD => Distribution::HdBd,
                    DistArg::Eq_BD => Distribution::EqBd,
                    DistArg::Ec_BD => Distribution::EcBd,
                };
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
                return Err(format!("--dt-out {dt_out} must be a positive multiple of 1e-5 s"));
            }
            let start = std::time::Instant::now();
            let mut sim = Simulation::with_settings(&params, settings).map_err(|e| e.to_string())?;
            for w in &sim.model().gear.warnings {
                eprintln!("warning: {w}");
            }
            let rec = sim.run_sampled(t_end, fine).map_err(|e| e.to_string())?;
            let wall = start.elapsed().as_secs_f64();
            let db = sim.model().db_s;
            let m = metrics::compute(&rec, fine, &params, db);
            if let Some(path) = out {
                write_csv(&path, &rec, fine, ratio as usize, &params).map_err(|e| format!("{}: {e}", path.display()))?;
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
                    println!("{:>12.3}  {:>7.4}  {:>5}", md.f_hz, md.zeta, md.multiplicity);
                }
            }
            Ok(())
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
        ("speed_fluct_fd_slipcorr", m.speed_fluct_fd_slipcorr_kmh, "km/h"),
        ("acc_min", m.acc_min, "m/s2"),
        ("t_Tm_zero", m.t_tm_zero, "s"),
        ("t_lash", m.t_lash, "s"),
        ("t_track", m.t_track, "s"),
        ("E_regen", m.e_regen_kj, "kJ"),
        ("speed_fluct_hub_slipcorr", m.speed_fluct_hub_slipcorr_kmh, "km/h"),
    ];
    for (k, v, u) in rows {
        println!("  {k:<26} {v:>14.6} {u}");
    }
}

/// Writes the reference-format CSV (columns of `shared/reference/README.md`) every `stride`
/// fine samples; `jerk_lp10`/`jerk_lp2` are filtered on the fine grid, then decimated.
fn write_csv(path: &PathBuf, rec: &[Outputs], fine: f64, stride: usize, p: &Params) -> std::io::Result<()> {
    let n = rec[0].n;
    let a: Vec<f64> = rec.iter().map(|o| o.a).collect();
    let lp10 = metrics::lowpass_jerk(&a, fine, p.jerk_lowpass_Hz);
    let lp2 = metrics::lowpass_jerk(&a, fine, 2.0);
    let compliant = p.driveline_compliance;
    let mut f = std::io::BufWriter::new(std::fs::File::create(path)?);
    let mut head = vec!["time", "v", "a", "jerk", "jerk_lp10", "a_rp", "T_m", "T_hyd", "w_sun", "w_carrier", "w_ring"]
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
        for c in ["jerk_lp2", "v_fd", "v_hub", "T_hs", "F_x", "a_rp_binrms", "a_rp_planet_binrms"] {
            head.push(c.into());
        }
    }
    writeln!(f, "{}", head.join(","))?;
    let half = stride / 2;
    for (i, o) in rec.iter().enumerate().step_by(stride) {
        let mut row = vec![o.t, o.v, o.a, o.jerk, lp10[i], o.a_rp, o.t_m, o.t_hyd, o.w_sun, o.w_carrier, o.w_ring];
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
