//! The paper's comparison (`pgep compare`), on the paper set (spec §11) and on the compliant
//! driveline (spec §15):
//!
//! * **Table 3 layout** ([W21] Table 3, spec §13/§15.8): conventional RBM against every shaper
//!   and the GA optimum — peak jerk raw / 10 Hz / 2 Hz, RMS a_rp on the paper window and the
//!   long window, per-planet RMS, speed fluctuation, t_track, t_lash, E_regen, J, and the
//!   changes in % — with the paper's numbers beside ours; once without and once with hydraulic
//!   fill.
//! * **Table 2 sensitivity** ([W21] §3): four TS-RBM curves, their change rates of jerk and
//!   a_rp against the conventional run, the sums, and the weights κ1 = S_arp/(S_jerk + S_arp),
//!   κ2 = S_jerk/(S_jerk + S_arp) (the paper: sums 1.42 and 0.75 → κ1 = 0.35, κ2 = 0.65).
//! * **Distributions** ([W21] Figs. 13–17): Hd-BD, Eq-BD, Ec-BD time series and metrics.
//! * **Backlash sweep** ([W21] Figs. 18–20): speed, jerk and the a_rp envelope for backlashes
//!   from 0.2× to 2× the ISO value.
//! * **Robustness** of the optimum: backlash and stiffness fluctuation ±50 %.
//!
//! Every run starts at t = 0 (MD stage included) at the table tolerance; metrics on the 1e-5 s
//! grid (§16.1). Markdown and CSV files are written to the output directory.

use crate::metrics::Metrics;
use crate::optimize::ga::GaSettings;
use crate::optimize::report::{self, changes, Changes, OptimizeOptions, OptimumReport};
use crate::optimize::shaper_problem::{default_space, full_run, METRIC_DT};
use crate::optimize::{default_jobs, par_map};
use crate::params::{CubicForm, Distribution, LashDetection, Params, ShaperKind};
use crate::sim::Outputs;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Options of `pgep compare`.
#[derive(Debug, Clone, clap::Args)]
pub struct CompareArgs {
    /// Output directory for the Markdown report and the CSV data files.
    #[arg(long, default_value = "out")]
    pub out_dir: PathBuf,
    /// Quick mode (tests/CI): rtol 1e-7, a tiny GA, fewer sweep and robustness points.
    #[arg(long)]
    pub quick: bool,
    /// Relative tolerance of the table runs (default 1e-8; 1e-7 with --quick).
    #[arg(long)]
    pub rtol: Option<f64>,
    /// Population of the GA run per parameter set (cubic, spec §15.7).
    #[arg(long, default_value_t = 16)]
    pub pop: usize,
    /// Generations of that GA.
    #[arg(long, default_value_t = 8)]
    pub gens: usize,
    /// GA seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Worker threads (default: available parallelism).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Optimiser results (`pgep optimize` JSON) to add as rows; each applies to its base set.
    #[arg(long = "optimum")]
    pub optima: Vec<PathBuf>,
    /// Skip the built-in GA runs (use only --optimum results).
    #[arg(long)]
    pub skip_ga: bool,
    /// Parameter sets to compare: paper, compliant (comma separated).
    #[arg(long, default_value = "paper,compliant")]
    pub sets: String,
}

/// One row of the Table 3 layout.
#[derive(Debug, Clone)]
pub struct Row {
    /// Profile name.
    pub name: String,
    /// Metrics.
    pub m: Metrics,
    /// Objective J against the conventional run.
    pub j: f64,
    /// Changes against the conventional run [%].
    pub c: Changes,
}

fn set_params(set: &str) -> Params {
    if set == "compliant" {
        Params::compliant()
    } else {
        Params::reference()
    }
}

/// The profiles of the Table 3 layout (name, parameters) on base set `p`.
pub fn shaper_profiles(p: &Params) -> Vec<(String, Params)> {
    let mut v = Vec::new();
    let with = |f: &dyn Fn(&mut Params)| {
        let mut q = p.clone();
        f(&mut q);
        q
    };
    v.push((
        "Conventional (step, then T_reg)".to_string(),
        with(&|q| q.shaper = ShaperKind::Conventional),
    ));
    v.push((
        "TS-RBM reference cubic dt = 0.09 s".into(),
        with(&|q| {
            q.shaper = ShaperKind::Tsrbm;
            q.ts_form = CubicForm::Smooth;
            q.ts_delta_t_s = 0.09;
        }),
    ));
    for r in [1000.0, 3000.0] {
        v.push((
            format!("rate limit {r:.0} N·m/s"),
            with(&|q| {
                q.shaper = ShaperKind::RateLimit;
                q.rate_limit_Nm_per_s = r;
            }),
        ));
    }
    for (d, label) in [
        (LashDetection::Model, "model (coast contact)"),
        (LashDetection::Speed, "speed (slip-speed rule)"),
        (LashDetection::Time, "time (hold 50 ms)"),
    ] {
        v.push((
            format!("two-stage, -3 N·m, detection {label}"),
            with(&|q| {
                q.shaper = ShaperKind::TwoStage;
                q.lash_detection = d;
            }),
        ));
    }
    for (o, label) in [(1, "ZV"), (2, "ZVD")] {
        v.push((
            format!("{label} input shaper, first mode (modal analysis), step base"),
            with(&|q| {
                q.shaper = ShaperKind::InputShaped;
                q.zv_order = o;
            }),
        ));
    }
    v
}

/// Runs every profile at `rtol` (in parallel) and forms the rows against the first profile.
pub fn table(profiles: &[(String, Params)], rtol: f64, jobs: usize) -> Result<Vec<Row>, String> {
    let res = par_map(profiles, jobs, |(_, p)| full_run(p, rtol).map(|(_, m)| m));
    let mut ms = Vec::new();
    for (r, (n, _)) in res.into_iter().zip(profiles) {
        ms.push(r.map_err(|e| format!("{n}: {e}"))?);
    }
    let reference = ms[0];
    Ok(profiles
        .iter()
        .zip(ms)
        .map(|((n, p), m)| Row {
            name: n.clone(),
            j: crate::metrics::objective(&m, &reference, p),
            c: changes(&m, &reference),
            m,
        })
        .collect())
}

fn pct(x: f64) -> String {
    if x.is_finite() {
        format!("{x:+.1} %")
    } else {
        "–".into()
    }
}

fn f3(x: f64) -> String {
    if x.is_finite() {
        format!("{x:.3}")
    } else {
        "–".into()
    }
}

/// Markdown of the Table 3 layout.
pub fn table_markdown(rows: &[Row], compliant: bool) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "| profile | jerk raw [m/s³] | jerk LP10 | jerk LP2 | a_rp RMS paper window [m/s²] | a_rp RMS long | a_rp per-planet long | dv body [km/h] | {} | t_track [s] | t_lash [s] | E_regen [kJ] | J |",
        if compliant { "dv FD-out slip-corr. [km/h]" } else { "dv wheel [km/h]" }
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for (i, r) in rows.iter().enumerate() {
        let m = &r.m;
        let c = &r.c;
        let cell = |v: f64, d: f64| {
            if i == 0 {
                f3(v)
            } else {
                format!("{} ({})", f3(v), pct(d))
            }
        };
        let dv2 = if compliant {
            m.speed_fluct_fd_slipcorr_kmh
        } else {
            m.speed_fluct_fd_kmh
        };
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {:.3} | {} | {} | {:.3} |",
            r.name,
            cell(m.jerk_peak_raw, c.jerk_raw_pct),
            cell(m.jerk_peak_filt, c.jerk_lp10_pct),
            cell(m.jerk_peak_lp2, c.jerk_lp2_pct),
            cell(m.arp_rms_paper, c.arp_paper_pct),
            cell(m.arp_rms_long, c.arp_long_pct),
            f3(m.arp_planet_rms_long),
            cell(m.speed_fluct_kmh, c.speed_pct),
            f3(dv2),
            m.t_track,
            if m.t_lash.is_finite() {
                format!("{:.4}", m.t_lash)
            } else {
                "never".into()
            },
            cell(m.e_regen_kj, c.e_regen_pct),
            r.j
        );
    }
    s
}

fn table_csv(rows: &[Row]) -> String {
    let mut s = String::from(
        "profile,jerk_raw,jerk_lp10,jerk_lp2,arp_rms_paper,arp_rms_long,arp_planet_rms_long,speed_fluct_body_kmh,speed_fluct_fd_kmh,speed_fluct_fd_slipcorr_kmh,t_track_s,t_lash_s,e_regen_kJ,J,jerk_raw_pct,jerk_lp10_pct,jerk_lp2_pct,arp_paper_pct,arp_long_pct,speed_pct,e_regen_pct\n",
    );
    for r in rows {
        let m = &r.m;
        let c = &r.c;
        let _ = writeln!(
            s,
            "\"{}\",{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            r.name,
            m.jerk_peak_raw,
            m.jerk_peak_filt,
            m.jerk_peak_lp2,
            m.arp_rms_paper,
            m.arp_rms_long,
            m.arp_planet_rms_long,
            m.speed_fluct_kmh,
            m.speed_fluct_fd_kmh,
            m.speed_fluct_fd_slipcorr_kmh,
            m.t_track,
            m.t_lash,
            m.e_regen_kj,
            r.j,
            c.jerk_raw_pct,
            c.jerk_lp10_pct,
            c.jerk_lp2_pct,
            c.arp_paper_pct,
            c.arp_long_pct,
            c.speed_pct,
            c.e_regen_pct
        );
    }
    s
}

/// Applies an optimiser report's overrides to its base set.
pub fn params_from_report(r: &OptimumReport) -> Result<Params, String> {
    let mut p = set_params(&r.base);
    for (k, v) in &r.overrides {
        let tv: toml::Value = serde_json::from_value(v.clone()).map_err(|e| format!("{k}: {e}"))?;
        p.set(k, tv).map_err(|e| e.to_string())?;
    }
    Ok(p)
}

/// Time series of one run, decimated to 1e-4 s: t, v − v_ref [km/h], a, jerk, jerk_lp10,
/// a_rp bin-RMS and bin-peak (envelope) over the 1e-4 s bin, T_m, T_hyd.
fn series(rec: &[Outputs], p: &Params) -> Vec<[f64; 9]> {
    let a: Vec<f64> = rec.iter().map(|o| o.a).collect();
    let lp10 = crate::metrics::lowpass_jerk(&a, METRIC_DT, p.jerk_lowpass_Hz);
    let stride = 10;
    let mut out = Vec::new();
    for (i, o) in rec.iter().enumerate().step_by(stride) {
        let lo = i.saturating_sub(stride / 2);
        let hi = (i + stride / 2).min(rec.len());
        let bin = &rec[lo..hi];
        let rms =
            (bin.iter().map(|x| x.a_rp * x.a_rp).sum::<f64>() / bin.len().max(1) as f64).sqrt();
        let peak = bin.iter().map(|x| x.a_rp.abs()).fold(0.0, f64::max);
        out.push([
            o.t,
            3.6 * (o.v - o.v_ref),
            o.a,
            o.jerk,
            lp10[i],
            rms,
            peak,
            o.t_m,
            o.t_hyd,
        ]);
    }
    out
}

fn write(dir: &Path, name: &str, text: &str) -> Result<(), String> {
    let path = dir.join(name);
    std::fs::write(&path, text).map_err(|e| format!("{}: {e}", path.display()))
}

fn series_csv(cases: &[(String, Vec<[f64; 9]>)]) -> String {
    let cols = [
        "dv_kmh",
        "a",
        "jerk",
        "jerk_lp10",
        "a_rp_binrms",
        "a_rp_envelope",
        "T_m",
        "T_hyd",
    ];
    let mut s = String::from("time");
    for (n, _) in cases {
        for c in cols {
            let _ = write!(s, ",{n}:{c}");
        }
    }
    s.push('\n');
    let len = cases.iter().map(|c| c.1.len()).min().unwrap_or(0);
    for i in 0..len {
        let _ = write!(s, "{:.5}", cases[0].1[i][0]);
        for (_, v) in cases {
            for x in &v[i][1..] {
                let _ = write!(s, ",{x:.6e}");
            }
        }
        s.push('\n');
    }
    s
}

/// Runs the whole comparison; returns the Markdown report (also written to the output dir).
/// `log` receives progress lines.
pub fn run_report(o: &CompareArgs, log: &mut dyn FnMut(&str)) -> Result<String, String> {
    let jobs = o.jobs.unwrap_or_else(default_jobs);
    let rtol = o.rtol.unwrap_or(if o.quick { 1e-7 } else { 1e-8 });
    let dir = &o.out_dir;
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let start = std::time::Instant::now();
    let mut md = String::new();
    let _ = writeln!(md, "# PGEP shaper comparison (`pgep compare`)\n");
    let _ = writeln!(
        md,
        "Runs from t = 0 (MD stage included) at rtol {rtol:.0e}; metrics on the 1e-5 s grid (spec §16.1); windows of each set's TOML (paper set: jerk/long a_rp/speed [0.20, 0.50] s; compliant set: [0.20, 0.70] s; paper a_rp window [0.20, 0.22] s). Percentages against Conventional (negative = better). J = 0.35 jerk/jerk_ref + 0.65 a_rp/a_rp_ref on the long window with the guard of §15.7.\n"
    );
    let mut reports: Vec<OptimumReport> = Vec::new();
    for path in &o.optima {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let r: OptimumReport =
            serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
        reports.push(r);
    }
    for set in o.sets.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let compliant = set == "compliant";
        let base = set_params(set);
        log(&format!(
            "[{:.0} s] {set}: Table 3 profiles",
            start.elapsed().as_secs_f64()
        ));
        let _ = writeln!(
            md,
            "## {} set\n",
            if compliant {
                "Compliant-driveline (§15)"
            } else {
                "Paper (§11)"
            }
        );
        // ---- GA optimum (cubic, §15.7) on this set, and with hydraulic fill + energy floor
        let mut optima: Vec<(String, Params, Option<OptimumReport>)> = Vec::new();
        if !o.skip_ga {
            let (pop, gens) = if o.quick { (6, 1) } else { (o.pop, o.gens) };
            for fill in [false, true] {
                if fill && !compliant {
                    continue;
                }
                let mut p = base.clone();
                p.shaper = ShaperKind::Tsrbm;
                p.hydraulic_fill = fill;
                let opts = OptimizeOptions {
                    ga: GaSettings {
                        population: pop,
                        generations: gens,
                        seed: o.seed,
                        jobs,
                        ..Default::default()
                    },
                    rtol_screen: 1e-7,
                    rtol_final: rtol,
                    min_energy_frac: if fill { Some(0.95) } else { None },
                    initial: Vec::new(),
                    max_drive_after_t0: Some(0.20),
                };
                log(&format!(
                    "[{:.0} s] {set}: GA cubic {pop} x {gens}{}",
                    start.elapsed().as_secs_f64(),
                    if fill {
                        " (hydraulic fill, E_regen >= 95 %)"
                    } else {
                        ""
                    }
                ));
                let rep =
                    report::optimize_shaper(&p, default_space(ShaperKind::Tsrbm), &opts, |_| {})
                        .map_err(|e| e.to_string())?;
                let js = serde_json::to_string_pretty(&rep).map_err(|e| e.to_string())?;
                write(
                    dir,
                    &format!("ga_{set}{}.json", if fill { "_fill" } else { "" }),
                    &js,
                )?;
                let q = params_from_report(&rep)?;
                let name =
                    format!(
                    "GA cubic ({pop} x {gens}, seed {}){}: dt = {:.4} s, u0 = {:.3}, u1 = {:.3}",
                    o.seed,
                    if fill { " + hydraulic fill, E >= 95 %" } else { "" },
                    rep.variables.get("ts_delta_t_s").copied().unwrap_or(f64::NAN),
                    rep.variables.get("ts_u0").copied().unwrap_or(f64::NAN),
                    rep.variables.get("ts_u1").copied().unwrap_or(f64::NAN)
                );
                optima.push((name, q, Some(rep)));
            }
        }
        for r in reports.iter().filter(|r| r.base == set) {
            let q = params_from_report(r)?;
            let mut vars: Vec<String> = r
                .variables
                .iter()
                .map(|(k, v)| format!("{k} = {v:.4}"))
                .collect();
            // fixed options of the run that are not decision variables (e.g. zv_shape_regen)
            for (k, v) in &r.overrides {
                let shaper_key =
                    matches!(k.as_str(), "shaper" | "hydraulic_fill") || k.starts_with("ts_");
                if !shaper_key
                    && !r.variables.contains_key(k)
                    && !crate::optimize::report::metric_only_key(k)
                {
                    vars.push(format!("{k} = {v}"));
                }
            }
            optima.push((
                format!(
                    "optimum {} ({}x{}){}: {}",
                    r.shaper,
                    r.ga.population,
                    r.ga.generations,
                    if r.hydraulic_fill { " + fill" } else { "" },
                    vars.join(", ")
                ),
                q,
                Some(r.clone()),
            ));
        }
        // ---- Table 3 layout, without and with hydraulic fill
        for fill in [false, true] {
            // first table: the shapers without fill, the optima with their own setting;
            // second table: everything with hydraulic fill
            let mut profiles = shaper_profiles(&base);
            for (_, q) in profiles.iter_mut() {
                q.hydraulic_fill = fill;
            }
            for (n, q, _) in &optima {
                let mut q = q.clone();
                q.hydraulic_fill |= fill;
                profiles.push((n.clone(), q));
            }
            let rows = table(&profiles, rtol, jobs)?;
            let _ = writeln!(
                md,
                "### Table 3 layout{} ({set} set)\n",
                if fill {
                    ", every profile with hydraulic fill"
                } else {
                    ""
                }
            );
            md.push_str(&table_markdown(&rows, compliant));
            if !fill {
                let _ = writeln!(
                    md,
                    "| [W21] Table 3 (simulation): Conventional → TS-RBM | 10.1 → 4.50 (−55.4 %) | | | 5.60 → 3.60 (−35.7 %) | | | 2.0 → 0.8 km/h (text, Fig. 24) | | | | | |"
                );
            }
            md.push('\n');
            write(
                dir,
                &format!("table3_{set}{}.csv", if fill { "_fill" } else { "" }),
                &table_csv(&rows),
            )?;
            if !fill {
                summarize_goal(&mut md, &rows, &optima, compliant);
            }
        }
        // ---- Table 2 sensitivity
        log(&format!(
            "[{:.0} s] {set}: Table 2 sensitivity",
            start.elapsed().as_secs_f64()
        ));
        sensitivity(&mut md, dir, set, &base, rtol, jobs)?;
        // ---- distributions
        log(&format!(
            "[{:.0} s] {set}: distributions",
            start.elapsed().as_secs_f64()
        ));
        distributions(&mut md, dir, set, &base, rtol, jobs)?;
        // ---- backlash sweep
        log(&format!(
            "[{:.0} s] {set}: backlash sweep",
            start.elapsed().as_secs_f64()
        ));
        let factors: Vec<f64> = if o.quick {
            vec![0.5, 1.0, 2.0]
        } else {
            vec![0.2, 0.5, 1.0, 1.5, 2.0]
        };
        backlash_sweep(&mut md, dir, set, &base, &factors, rtol, jobs)?;
        // ---- robustness of the optimum
        if let Some((name, q, _)) = optima.first() {
            log(&format!(
                "[{:.0} s] {set}: robustness",
                start.elapsed().as_secs_f64()
            ));
            let grid: Vec<f64> = if o.quick {
                vec![0.5, 1.5]
            } else {
                vec![0.5, 1.0, 1.5]
            };
            robustness(&mut md, dir, set, name, q, &grid, rtol, jobs)?;
        }
    }
    let _ = writeln!(
        md,
        "\nTotal wall time {:.1} s ({jobs} threads).",
        start.elapsed().as_secs_f64()
    );
    write(dir, "compare.md", &md)?;
    Ok(md)
}

fn summarize_goal(
    md: &mut String,
    rows: &[Row],
    optima: &[(String, Params, Option<OptimumReport>)],
    compliant: bool,
) {
    if !compliant {
        return;
    }
    let _ = writeln!(
        md,
        "Goal (issue 4) on the compliant set: raw jerk below −55 % (paper) and −42 % (reference DE), long-window a_rp below −36 % (paper) and −51 % (reference DE); with hydraulic fill at most 5 % less E_regen than Conventional.\n"
    );
    let k = rows.len() - optima.len();
    for (r, (_, q, _)) in rows[k..].iter().zip(optima) {
        let beats_paper = r.c.jerk_raw_pct < -55.4 && r.c.arp_long_pct < -35.7;
        let beats_de = r.c.jerk_raw_pct < -42.0 && r.c.arp_long_pct < -51.0;
        let energy_ok = r.c.e_regen_pct >= -5.0;
        let _ = writeln!(
            md,
            "* {}: jerk {:+.1} %, a_rp {:+.1} %, E_regen {:+.1} %{} → beats the paper's claim: {}; beats the reference DE: {}; energy within 5 %: {}",
            r.name,
            r.c.jerk_raw_pct,
            r.c.arp_long_pct,
            r.c.e_regen_pct,
            if q.hydraulic_fill { " (with fill)" } else { "" },
            if beats_paper { "yes" } else { "no" },
            if beats_de { "yes" } else { "no" },
            if energy_ok { "yes" } else { "no" }
        );
    }
    md.push('\n');
}

/// [W21] Table 2 on our model: four smooth TS-RBM cubics (Δt = 0.03, 0.06, 0.09, 0.12 s; the
/// paper's Fig. 22 shapes are not given), change rates (reductions, positive = better) of the
/// peak jerk and of RMS a_rp against Conventional, their sums, and the inverse-sensitivity
/// weights κ1 = S_arp/(S_jerk + S_arp), κ2 = S_jerk/(S_jerk + S_arp).
fn sensitivity(
    md: &mut String,
    dir: &Path,
    set: &str,
    base: &Params,
    rtol: f64,
    jobs: usize,
) -> Result<(), String> {
    let mut profiles = vec![("Conventional".to_string(), {
        let mut q = base.clone();
        q.shaper = ShaperKind::Conventional;
        q
    })];
    for (l, dt) in [("A", 0.03), ("B", 0.06), ("C", 0.09), ("D", 0.12)] {
        let mut q = base.clone();
        q.shaper = ShaperKind::Tsrbm;
        q.ts_form = CubicForm::Smooth;
        q.ts_delta_t_s = dt;
        profiles.push((format!("f_Tm_{l}: smooth cubic dt = {dt} s"), q));
    }
    let rows = table(&profiles, rtol, jobs)?;
    let _ = writeln!(md, "### Table 2 sensitivity ({set} set)\n");
    let _ = writeln!(
        md,
        "Four TS-RBM curves (the paper's Fig. 22 shapes are not published: here smooth cubics of §7 with Δt = 0.03/0.06/0.09/0.12 s). Change rate = reduction against Conventional (positive = better), as in [W21] Table 2.\n"
    );
    let _ = writeln!(md, "| curve | jerk raw | rate | jerk LP10 | rate | a_rp paper window | rate | a_rp long | rate |");
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|");
    let r0 = &rows[0].m;
    let _ = writeln!(
        md,
        "| Conventional | {:.3} | | {:.3} | | {:.3} | | {:.3} | |",
        r0.jerk_peak_raw, r0.jerk_peak_filt, r0.arp_rms_paper, r0.arp_rms_long
    );
    let mut sums = [0.0; 4];
    let mut csv = String::from("curve,jerk_raw,rate_jerk_raw,jerk_lp10,rate_jerk_lp10,arp_paper,rate_arp_paper,arp_long,rate_arp_long\n");
    for r in &rows[1..] {
        let rates = [
            -r.c.jerk_raw_pct,
            -r.c.jerk_lp10_pct,
            -r.c.arp_paper_pct,
            -r.c.arp_long_pct,
        ];
        for (s, x) in sums.iter_mut().zip(rates) {
            *s += x / 100.0;
        }
        let _ = writeln!(
            md,
            "| {} | {:.3} | {:.1} % | {:.3} | {:.1} % | {:.3} | {:.1} % | {:.3} | {:.1} % |",
            r.name,
            r.m.jerk_peak_raw,
            rates[0],
            r.m.jerk_peak_filt,
            rates[1],
            r.m.arp_rms_paper,
            rates[2],
            r.m.arp_rms_long,
            rates[3]
        );
        let _ = writeln!(
            csv,
            "\"{}\",{},{},{},{},{},{},{},{}",
            r.name,
            r.m.jerk_peak_raw,
            rates[0],
            r.m.jerk_peak_filt,
            rates[1],
            r.m.arp_rms_paper,
            rates[2],
            r.m.arp_rms_long,
            rates[3]
        );
    }
    let _ = writeln!(
        md,
        "| sum of change rates | | {:.2} | | {:.2} | | {:.2} | | {:.2} |\n",
        sums[0], sums[1], sums[2], sums[3]
    );
    let kappa = |sj: f64, sa: f64| {
        if sj > 0.0 && sa > 0.0 {
            format!("κ1 = {:.2}, κ2 = {:.2}", sa / (sj + sa), sj / (sj + sa))
        } else {
            format!("undefined (sums {sj:.2} and {sa:.2}: a sum ≤ 0 means the curves make that metric worse on average)")
        }
    };
    let _ = writeln!(md, "[W21]: sums 1.42 (jerk) and 0.75 (a_rp) → κ1 = 0.35, κ2 = 0.65. Ours, with the same inverse-sensitivity normalisation:\n");
    let _ = writeln!(
        md,
        "* raw jerk and the paper's a_rp window [0.20, 0.22] s: {}",
        kappa(sums[0], sums[2])
    );
    let _ = writeln!(
        md,
        "* raw jerk and the long a_rp window: {}",
        kappa(sums[0], sums[3])
    );
    let _ = writeln!(
        md,
        "* 10 Hz jerk and the long a_rp window: {}\n",
        kappa(sums[1], sums[3])
    );
    write(dir, &format!("table2_{set}.csv"), &csv)
}

fn distributions(
    md: &mut String,
    dir: &Path,
    set: &str,
    base: &Params,
    rtol: f64,
    jobs: usize,
) -> Result<(), String> {
    let mut profiles = Vec::new();
    for d in [Distribution::HdBd, Distribution::EqBd, Distribution::EcBd] {
        for k in [ShaperKind::Conventional, ShaperKind::Tsrbm] {
            let mut q = base.clone();
            q.distribution_case = d;
            q.shaper = k;
            q.ts_form = CubicForm::Smooth;
            q.ts_delta_t_s = 0.09;
            profiles.push((format!("{}_{}", d.name(), k.name()), q));
        }
    }
    let res = par_map(&profiles, jobs, |(_, p)| {
        full_run(p, rtol).map(|(rec, m)| (series(&rec, p), m))
    });
    let mut cases = Vec::new();
    let _ = writeln!(
        md,
        "### Braking distributions (Figs. 13–17 data: `distributions_{set}.csv`)\n"
    );
    let _ = writeln!(md, "| case | jerk raw | jerk LP10 | a_rp paper window | a_rp long | dv body [km/h] | E_regen [kJ] |");
    let _ = writeln!(md, "|---|---|---|---|---|---|---|");
    for (r, (n, _)) in res.into_iter().zip(&profiles) {
        let (s, m) = r.map_err(|e| format!("{n}: {e}"))?;
        let _ = writeln!(
            md,
            "| {n} | {:.3} | {:.3} | {:.3} | {:.3} | {:.4} | {:.3} |",
            m.jerk_peak_raw,
            m.jerk_peak_filt,
            m.arp_rms_paper,
            m.arp_rms_long,
            m.speed_fluct_kmh,
            m.e_regen_kj
        );
        cases.push((n.clone(), s));
    }
    md.push('\n');
    write(
        dir,
        &format!("distributions_{set}.csv"),
        &series_csv(&cases),
    )
}

#[allow(clippy::too_many_arguments)]
fn backlash_sweep(
    md: &mut String,
    dir: &Path,
    set: &str,
    base: &Params,
    factors: &[f64],
    rtol: f64,
    jobs: usize,
) -> Result<(), String> {
    let mut profiles = Vec::new();
    for &f in factors {
        for k in [ShaperKind::Conventional, ShaperKind::Tsrbm] {
            let mut q = base.clone();
            q.backlash_normal_total_mm = base.backlash_normal_total_mm * f;
            q.shaper = k;
            q.ts_form = CubicForm::Smooth;
            q.ts_delta_t_s = 0.09;
            profiles.push((
                format!("jbn{:.3}mm_{}", q.backlash_normal_total_mm, k.name()),
                q,
            ));
        }
    }
    let res = par_map(&profiles, jobs, |(_, p)| {
        full_run(p, rtol).map(|(rec, m)| (series(&rec, p), m))
    });
    let _ = writeln!(
        md,
        "### Backlash sweep (Figs. 18–20 data: `backlash_sweep_{set}.csv`)\n"
    );
    let _ = writeln!(md, "| j_bn [mm] | profile | jerk raw | jerk LP10 | a_rp paper window | a_rp long | max a_rp envelope | dv body [km/h] | t_lash [s] |");
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|");
    let mut cases = Vec::new();
    let mut summary = String::from("jbn_mm,profile,jerk_raw,jerk_lp10,arp_paper,arp_long,arp_envelope_max,speed_fluct_kmh,t_lash_s\n");
    for (r, (n, q)) in res.into_iter().zip(&profiles) {
        let (s, m) = r.map_err(|e| format!("{n}: {e}"))?;
        let env = s
            .iter()
            .filter(|x| x[0] >= q.transition_time_s)
            .map(|x| x[6])
            .fold(0.0, f64::max);
        let _ = writeln!(
            md,
            "| {:.4} | {} | {:.3} | {:.3} | {:.3} | {:.3} | {:.1} | {:.4} | {:.4} |",
            q.backlash_normal_total_mm,
            q.shaper.name(),
            m.jerk_peak_raw,
            m.jerk_peak_filt,
            m.arp_rms_paper,
            m.arp_rms_long,
            env,
            m.speed_fluct_kmh,
            m.t_lash
        );
        let _ = writeln!(
            summary,
            "{},{},{},{},{},{},{},{},{}",
            q.backlash_normal_total_mm,
            q.shaper.name(),
            m.jerk_peak_raw,
            m.jerk_peak_filt,
            m.arp_rms_paper,
            m.arp_rms_long,
            env,
            m.speed_fluct_kmh,
            m.t_lash
        );
        cases.push((n.clone(), s));
    }
    md.push('\n');
    write(
        dir,
        &format!("backlash_sweep_{set}.csv"),
        &series_csv(&cases),
    )?;
    write(dir, &format!("backlash_summary_{set}.csv"), &summary)
}

#[allow(clippy::too_many_arguments)]
fn robustness(
    md: &mut String,
    dir: &Path,
    set: &str,
    name: &str,
    opt: &Params,
    grid: &[f64],
    rtol: f64,
    jobs: usize,
) -> Result<(), String> {
    let mut profiles = Vec::new();
    for &fb in grid {
        for &fk in grid {
            for conv in [true, false] {
                let mut q = opt.clone();
                q.backlash_normal_total_mm *= fb;
                q.mesh_stiffness_scale *= fk;
                if conv {
                    q.shaper = ShaperKind::Conventional;
                }
                profiles.push(((fb, fk, conv), q));
            }
        }
    }
    let res = par_map(&profiles, jobs, |(_, p)| full_run(p, rtol).map(|(_, m)| m));
    let _ = writeln!(md, "### Robustness of the optimum ({set} set)\n");
    let _ = writeln!(
        md,
        "Optimum: {name}, unchanged, while the backlash (j_bn) and the stiffness fluctuation (`mesh_stiffness_scale`) vary; each point against Conventional at the same parameters.\n"
    );
    let _ = writeln!(md, "| backlash × | stiffness fluctuation × | J | jerk raw | a_rp long | E_regen | t_lash [s] |");
    let _ = writeln!(md, "|---|---|---|---|---|---|---|");
    let mut csv = String::from("backlash_factor,stiffness_fluct_factor,J,jerk_raw_pct,arp_long_pct,e_regen_pct,t_lash_s,jerk_raw,arp_long,jerk_raw_conv,arp_long_conv\n");
    let mut it = profiles.iter().zip(res);
    while let (Some((((fb, fk, _), _), rc)), Some(((_, q), ro))) = (it.next(), it.next()) {
        let rc = rc.map_err(|e| e.to_string())?;
        let ro = ro.map_err(|e| e.to_string())?;
        let c = changes(&ro, &rc);
        let j = crate::metrics::objective(&ro, &rc, q);
        let _ = writeln!(
            md,
            "| {fb} | {fk} | {j:.3} | {} | {} | {} | {:.4} |",
            pct(c.jerk_raw_pct),
            pct(c.arp_long_pct),
            pct(c.e_regen_pct),
            ro.t_lash
        );
        let _ = writeln!(
            csv,
            "{fb},{fk},{j},{},{},{},{},{},{},{},{}",
            c.jerk_raw_pct,
            c.arp_long_pct,
            c.e_regen_pct,
            ro.t_lash,
            ro.jerk_peak_raw,
            ro.arp_rms_long,
            rc.jerk_peak_raw,
            rc.arp_rms_long
        );
    }
    md.push('\n');
    write(dir, &format!("robustness_{set}.csv"), &csv)
}
