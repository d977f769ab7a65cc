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

mod studies;
mod table3;

pub use studies::{backlash_sweep, distributions, robustness, sensitivity};
pub use table3::{
    goal_summary, table3, table_markdown, PaperTable3, PaperValue, PAPER_TABLE3_TOML,
};

use crate::app::optimum_report::{
    self, changes, metric_only_key, Changes, OptimizeOptions, OptimumReport,
};
use crate::app::{write_file, AppError};
use crate::metrics::Metrics;
use crate::optimize::ga::GaSettings;
use crate::optimize::shaper_problem::{default_space, full_run};
use crate::optimize::{default_jobs, par_map};
use crate::params::{CubicForm, LashDetection, Params, ShaperKind};
use std::fmt::Write as _;
use std::path::PathBuf;

/// Options of the comparison (`pgep compare` maps its arguments to these).
#[derive(Debug, Clone, PartialEq)]
pub struct CompareOptions {
    /// Output directory for the Markdown report and the CSV data files.
    pub out_dir: PathBuf,
    /// Quick mode (tests/CI): rtol 1e-7, a tiny GA, fewer sweep and robustness points.
    pub quick: bool,
    /// Relative tolerance of the table runs (default 1e-8; 1e-7 with `quick`).
    pub rtol: Option<f64>,
    /// Population of the GA run per parameter set (cubic, spec §15.7).
    pub pop: usize,
    /// Generations of that GA.
    pub gens: usize,
    /// GA seed.
    pub seed: u64,
    /// Worker threads (default: available parallelism).
    pub jobs: Option<usize>,
    /// Optimiser results (`pgep optimize` JSON) to add as rows; each applies to its base set.
    pub optima: Vec<PathBuf>,
    /// Skip the built-in GA runs (use only `optima`).
    pub skip_ga: bool,
    /// Parameter sets to compare: paper, compliant (comma separated).
    pub sets: String,
}

impl Default for CompareOptions {
    /// The defaults of `pgep compare`.
    fn default() -> Self {
        CompareOptions {
            out_dir: PathBuf::from("out"),
            quick: false,
            rtol: None,
            pop: 16,
            gens: 8,
            seed: 1,
            jobs: None,
            optima: Vec::new(),
            skip_ga: false,
            sets: "paper,compliant".into(),
        }
    }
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
/// Runs every profile at `rtol` (in parallel) and forms the rows against the first profile.
pub fn table(profiles: &[(String, Params)], rtol: f64, jobs: usize) -> Result<Vec<Row>, AppError> {
    let res = par_map(profiles, jobs, |(_, p)| full_run(p, rtol).map(|(_, m)| m));
    let mut ms = Vec::new();
    for (r, (n, _)) in res.into_iter().zip(profiles) {
        ms.push(r.map_err(|source| AppError::Run {
            name: n.clone(),
            source,
        })?);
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

pub(super) fn pct(x: f64) -> String {
    if x.is_finite() {
        format!("{x:+.1} %")
    } else {
        "–".into()
    }
}

pub(super) fn f3(x: f64) -> String {
    if x.is_finite() {
        format!("{x:.3}")
    } else {
        "–".into()
    }
}

/// Applies an optimiser report's overrides to its base set.
pub fn params_from_report(r: &OptimumReport) -> Result<Params, AppError> {
    let mut p = set_params(&r.base);
    for (k, v) in &r.overrides {
        let tv: toml::Value =
            serde_json::from_value(v.clone()).map_err(|source| AppError::Override {
                key: k.clone(),
                source,
            })?;
        p.set(k, tv)?;
    }
    Ok(p)
}

/// A part of the report: its Markdown and the data files `(name, text)` it comes with.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Section {
    /// Markdown text.
    pub md: String,
    /// Data files (file name in the output directory, contents).
    pub files: Vec<(String, String)>,
}

impl Section {
    fn file(&mut self, name: String, text: String) {
        self.files.push((name, text));
    }
}

/// Runs the whole comparison; returns the Markdown report (also written to the output dir,
/// with the CSV data files and the GA reports). `log` receives progress lines.
pub fn run_report(o: &CompareOptions, log: &mut dyn FnMut(&str)) -> Result<String, AppError> {
    let jobs = o.jobs.unwrap_or_else(default_jobs);
    let rtol = o.rtol.unwrap_or(if o.quick { 1e-7 } else { 1e-8 });
    let dir = &o.out_dir;
    std::fs::create_dir_all(dir).map_err(AppError::io(dir))?;
    let write = |name: &str, text: &str| write_file(&dir.join(name), text);
    let paper = PaperTable3::load();
    let start = std::time::Instant::now();
    let mut md = String::new();
    let _ = writeln!(md, "# PGEP shaper comparison (`pgep compare`)\n");
    let _ = writeln!(
        md,
        "Runs from t = 0 (MD stage included) at rtol {rtol:.0e}; metrics on the 1e-5 s grid (spec §16.1); windows of each set's TOML (paper set: jerk/long a_rp/speed [0.20, 0.50] s; compliant set: [0.20, 0.70] s; paper a_rp window [0.20, 0.22] s). Percentages against Conventional (negative = better). J = 0.35 jerk/jerk_ref + 0.65 a_rp/a_rp_ref on the long window with the guard of §15.7.\n"
    );
    let mut reports: Vec<OptimumReport> = Vec::new();
    for path in &o.optima {
        let text = std::fs::read_to_string(path).map_err(AppError::io(path))?;
        let r: OptimumReport =
            serde_json::from_str(&text).map_err(|source| AppError::JsonFile {
                path: path.clone(),
                source,
            })?;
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
        let mut optima: Vec<(String, Params)> = Vec::new();
        if !o.skip_ga {
            let (pop, gens) = if o.quick { (6, 1) } else { (o.pop, o.gens) };
            for fill in [false, true] {
                if fill && !compliant {
                    continue;
                }
                log(&format!(
                    "[{:.0} s] {set}: GA cubic {pop} x {gens}{}",
                    start.elapsed().as_secs_f64(),
                    if fill {
                        " (hydraulic fill, E_regen >= 95 %)"
                    } else {
                        ""
                    }
                ));
                let (rep, q) = ga_optimum(&base, fill, pop, gens, o.seed, rtol, jobs)?;
                let js = serde_json::to_string_pretty(&rep)?;
                write(
                    &format!("ga_{set}{}.json", if fill { "_fill" } else { "" }),
                    &js,
                )?;
                let name =
                    format!(
                    "GA cubic ({pop} x {gens}, seed {}){}: dt = {:.4} s, u0 = {:.3}, u1 = {:.3}",
                    o.seed,
                    if fill { " + hydraulic fill, E >= 95 %" } else { "" },
                    rep.variables.get("ts_delta_t_s").copied().unwrap_or(f64::NAN),
                    rep.variables.get("ts_u0").copied().unwrap_or(f64::NAN),
                    rep.variables.get("ts_u1").copied().unwrap_or(f64::NAN)
                );
                optima.push((name, q));
            }
        }
        for r in reports.iter().filter(|r| r.base == set) {
            optima.push((optimum_name(r), params_from_report(r)?));
        }
        // ---- Table 3 layout, without and with hydraulic fill
        for fill in [false, true] {
            // first table: the shapers without fill, the optima with their own setting;
            // second table: everything with hydraulic fill
            let mut profiles = shaper_profiles(&base);
            for (_, q) in profiles.iter_mut() {
                q.hydraulic_fill = fill;
            }
            for (n, q) in &optima {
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
            let t = table3(&rows, compliant, (!fill).then_some(&paper));
            md.push_str(&t.markdown());
            md.push('\n');
            if !compliant {
                let _ = writeln!(md, "{}\n", table3::RATTLE_NOTE);
            }
            write(
                &format!("table3_{set}{}.csv", if fill { "_fill" } else { "" }),
                &t.csv(),
            )?;
            if !fill && compliant {
                md.push_str(&goal_summary(&rows, &optima, &paper));
            }
        }
        let mut sections = Vec::new();
        // ---- Table 2 sensitivity
        log(&format!(
            "[{:.0} s] {set}: Table 2 sensitivity",
            start.elapsed().as_secs_f64()
        ));
        sections.push(sensitivity(set, &base, rtol, jobs)?);
        // ---- distributions
        log(&format!(
            "[{:.0} s] {set}: distributions",
            start.elapsed().as_secs_f64()
        ));
        sections.push(distributions(set, &base, rtol, jobs)?);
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
        sections.push(backlash_sweep(set, &base, &factors, rtol, jobs)?);
        // ---- robustness of the optimum
        if let Some((name, q)) = optima.first() {
            log(&format!(
                "[{:.0} s] {set}: robustness",
                start.elapsed().as_secs_f64()
            ));
            let grid: Vec<f64> = if o.quick {
                vec![0.5, 1.5]
            } else {
                vec![0.5, 1.0, 1.5]
            };
            sections.push(robustness(set, name, q, &grid, rtol, jobs)?);
        }
        for s in sections {
            md.push_str(&s.md);
            for (name, text) in &s.files {
                write(name, text)?;
            }
        }
    }
    let _ = writeln!(
        md,
        "\nTotal wall time {:.1} s ({jobs} threads).",
        start.elapsed().as_secs_f64()
    );
    write("compare.md", &md)?;
    Ok(md)
}

/// The GA optimum of the cubic (§15.7) on `base`, with hydraulic fill and a 95 % energy floor
/// when `fill`: its report and the parameters that reproduce it.
pub fn ga_optimum(
    base: &Params,
    fill: bool,
    pop: usize,
    gens: usize,
    seed: u64,
    rtol: f64,
    jobs: usize,
) -> Result<(OptimumReport, Params), AppError> {
    let mut p = base.clone();
    p.shaper = ShaperKind::Tsrbm;
    p.hydraulic_fill = fill;
    let opts = OptimizeOptions {
        ga: GaSettings {
            population: pop,
            generations: gens,
            seed,
            jobs,
            ..Default::default()
        },
        rtol_screen: 1e-7,
        rtol_final: rtol,
        min_energy_frac: if fill { Some(0.95) } else { None },
        initial: Vec::new(),
        max_drive_after_t0: Some(0.20),
    };
    let rep = optimum_report::optimize_shaper(&p, default_space(ShaperKind::Tsrbm), &opts, |_| {})?;
    let q = params_from_report(&rep)?;
    Ok((rep, q))
}

/// The row name of an optimiser report: shaper, GA size, fill, and its decision values plus the
/// fixed options of the run that are not decision variables (e.g. `zv_shape_regen`).
pub fn optimum_name(r: &OptimumReport) -> String {
    let mut vars: Vec<String> = r
        .variables
        .iter()
        .map(|(k, v)| format!("{k} = {v:.4}"))
        .collect();
    for (k, v) in &r.overrides {
        let shaper_key = matches!(k.as_str(), "shaper" | "hydraulic_fill") || k.starts_with("ts_");
        if !shaper_key && !r.variables.contains_key(k) && !metric_only_key(k) {
            vars.push(format!("{k} = {v}"));
        }
    }
    format!(
        "optimum {} ({}x{}){}: {}",
        r.shaper,
        r.ga.population,
        r.ga.generations,
        if r.hydraulic_fill { " + fill" } else { "" },
        vars.join(", ")
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `pgep compare` re-runs an optimum from its report's overrides: they must read back with
    /// the bits that were written. Numbers of scripts/results/standard_scenario.json and of
    /// GA reports that serde_json's fast float parser (without its `float_roundtrip` feature,
    /// Cargo.toml) returned 1 ulp off: 161 of the 2108 numbers of the result files.
    #[test]
    fn report_numbers_read_back_bit_exactly() {
        for s in [
            "13.518799881856445",
            "0.11009647788624763",
            "0.13362141641278955",
        ] {
            let v: serde_json::Value = serde_json::from_str(s).unwrap();
            let exact: f64 = s.parse().unwrap();
            assert_eq!(v.as_f64().map(f64::to_bits), Some(exact.to_bits()), "{s}");
        }
        // through the report path: an override written and read back sets the same bits
        let text = r#"{"ts_delta_t_s": 0.11009647788624763}"#;
        let ov: std::collections::BTreeMap<String, serde_json::Value> =
            serde_json::from_str(text).unwrap();
        let tv: toml::Value = serde_json::from_value(ov["ts_delta_t_s"].clone()).unwrap();
        let mut p = Params::reference();
        p.set("ts_delta_t_s", tv).unwrap();
        assert_eq!(p.ts_delta_t_s.to_bits(), 0.11009647788624763f64.to_bits());
    }
}
