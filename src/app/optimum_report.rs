//! Optimisation runs with their reports (JSON): the GA optimum of a shaper with the paper's
//! c1..c4 and Δt for a cubic, every metric at the screening and at the final tolerance, the
//! FMU parameter values that reproduce it, the convergence history; and the NSGA-II front.
//! (Was `optimize/report.rs`: naming the FMU variables of an optimum reads [`crate::fmi2::vars`],
//! which an application may do and the optimiser core should not.)

use super::table::{Cell, Table};
use crate::fmi2::vars::{Access, Value, VARIABLES};
use crate::metrics::{self, Metrics};
use crate::model::Model;
use crate::optimize::ga::{self, GaSettings, GenerationRecord};
use crate::optimize::nsga2::{self, Nsga2Settings};
use crate::optimize::shaper_problem::{full_run, Objectives, ShaperProblem, Var};
use crate::optimize::Problem;
use crate::params::{CubicForm, Params, ShaperKind};
use crate::sim::SimError;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The paper's Eq. 19 form of a cubic result: T_m = c1 τ³ + c2 τ² + c3 τ + c4 on [0, Δt].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CubicCoefficients {
    /// c1 [N·m/s³].
    pub c1: f64,
    /// c2 [N·m/s²].
    pub c2: f64,
    /// c3 [N·m/s].
    pub c3: f64,
    /// c4 [N·m].
    pub c4: f64,
    /// Δt [s].
    pub delta_t_s: f64,
}

/// Metric changes against the conventional run, in % (negative = better).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct Changes {
    /// Raw jerk peak.
    pub jerk_raw_pct: f64,
    /// 10 Hz jerk peak.
    pub jerk_lp10_pct: f64,
    /// 2 Hz jerk peak.
    pub jerk_lp2_pct: f64,
    /// RMS a_rp, paper window.
    pub arp_paper_pct: f64,
    /// RMS a_rp, long window.
    pub arp_long_pct: f64,
    /// Body speed fluctuation.
    pub speed_pct: f64,
    /// E_regen.
    pub e_regen_pct: f64,
}

/// % changes of `m` against `r`.
pub fn changes(m: &Metrics, r: &Metrics) -> Changes {
    let pc = |a: f64, b: f64| 100.0 * (a - b) / b;
    Changes {
        jerk_raw_pct: pc(m.jerk_peak_raw, r.jerk_peak_raw),
        jerk_lp10_pct: pc(m.jerk_peak_filt, r.jerk_peak_filt),
        jerk_lp2_pct: pc(m.jerk_peak_lp2, r.jerk_peak_lp2),
        arp_paper_pct: pc(m.arp_rms_paper, r.arp_rms_paper),
        arp_long_pct: pc(m.arp_rms_long, r.arp_rms_long),
        speed_pct: pc(m.speed_fluct_kmh, r.speed_fluct_kmh),
        e_regen_pct: pc(m.e_regen_kj, r.e_regen_kj),
    }
}

/// Metrics of a candidate and of the conventional run at one tolerance, with J.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Evaluated {
    /// Relative tolerance.
    pub rtol: f64,
    /// Objective J (§8/§15.7, with the guard).
    pub objective: f64,
    /// Candidate metrics.
    pub metrics: Metrics,
    /// Conventional metrics on the same windows and tolerance.
    pub reference: Metrics,
    /// Changes against the conventional run [%].
    pub changes: Changes,
}

/// The report of a GA run (`pgep optimize`).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct OptimumReport {
    /// The command line that wrote this report (`pgep optimize ...`), empty if not recorded.
    #[serde(default)]
    pub command: Vec<String>,
    /// The base parameter set the overrides apply to: "paper", "compliant" or "custom".
    #[serde(default)]
    pub base: String,
    /// Shaper name.
    pub shaper: String,
    /// Hydraulic fill on.
    pub hydraulic_fill: bool,
    /// Decision variables with their boxes.
    pub space: Vec<Var>,
    /// The optimum's decision values, by parameter key.
    pub variables: BTreeMap<String, f64>,
    /// Every parameter key (TOML) to set on the base set to reproduce the optimum (`--set`).
    pub overrides: BTreeMap<String, serde_json::Value>,
    /// The FMU parameter values (by FMU variable name) that reproduce the optimum, starting from
    /// the FMU's defaults (the reference set), so the compliant set's keys are included.
    pub fmu_parameters: BTreeMap<String, serde_json::Value>,
    /// Override keys that no FMU variable exposes (the FMU cannot take them yet).
    pub keys_not_in_fmu: Vec<String>,
    /// For a cubic: the paper's c1..c4 and Δt.
    pub cubic: Option<CubicCoefficients>,
    /// Screening result (the GA's own evaluation).
    pub screening: Evaluated,
    /// The optimum re-run from t = 0 at the final tolerance.
    pub final_run: Evaluated,
    /// Energy floor (fraction of the conventional E_regen), if constrained.
    pub min_energy_frac: Option<f64>,
    /// Drive-time constraint (T_m ≤ 0 within this time after t0) [s], if constrained.
    #[serde(default)]
    pub max_drive_after_t0: Option<f64>,
    /// Constraint violation of the optimum at screening (0 = feasible).
    pub violation: f64,
    /// GA settings.
    pub ga: GaSettings,
    /// Number of evaluations.
    pub evaluations: usize,
    /// Distinct candidates simulated (a repeated decision vector reuses its result; 0 in
    /// files written before this field).
    #[serde(default)]
    pub distinct_evaluations: usize,
    /// Wall time of the GA [s].
    pub wall_s: f64,
    /// Evaluations per second of wall time.
    pub evals_per_s: f64,
    /// Convergence history.
    pub history: Vec<GenerationRecord>,
}

fn json_of(v: &toml::Value) -> serde_json::Value {
    serde_json::to_value(v).unwrap_or(serde_json::Value::Null)
}

/// The overrides that turn `base` into `p` (keys whose value differs, plus the shaper keys).
pub fn overrides(
    base: &Params,
    p: &Params,
    always: &[&str],
) -> BTreeMap<String, serde_json::Value> {
    let (Ok(toml::Value::Table(a)), Ok(toml::Value::Table(b))) =
        (toml::Value::try_from(base), toml::Value::try_from(p))
    else {
        return BTreeMap::new();
    };
    b.iter()
        .filter(|(k, v)| a.get(*k) != Some(*v) || always.contains(&k.as_str()))
        .map(|(k, v)| (k.clone(), json_of(v)))
        .collect()
}

/// FMU values (by variable name) of the parameters behind `keys`; also the keys with no FMU variable.
pub fn fmu_values(
    p: &Params,
    keys: &[String],
) -> (BTreeMap<String, serde_json::Value>, Vec<String>) {
    let mut out = BTreeMap::new();
    let mut missing = Vec::new();
    for k in keys {
        let mut found = false;
        for v in VARIABLES.iter() {
            if let Access::Param { key, get, .. } = &v.access {
                if *key == k.as_str() {
                    found = true;
                    let val = match get(p) {
                        Value::Real(x) => serde_json::json!(x),
                        Value::Integer(i) => serde_json::json!(i),
                        Value::Boolean(b) => serde_json::json!(b),
                    };
                    out.insert(v.name.to_string(), val);
                }
            }
        }
        if !found {
            missing.push(k.clone());
        }
    }
    (out, missing)
}

/// Keys that only configure the metrics or the solver (not FMU parameters: an FMU user computes
/// the metrics outside, and sets the tolerance with fmi2SetupExperiment).
pub fn metric_only_key(k: &str) -> bool {
    k.starts_with("metric_")
        || k.starts_with("kappa_")
        || k.starts_with("solver_")
        || matches!(k, "sim_end_s" | "jerk_lowpass_Hz")
}

/// The FMU parameter values (by variable name) that turn the FMU's defaults (the reference
/// set) into `p`, and the keys that no FMU variable exposes.
pub fn fmu_parameters(p: &Params) -> (BTreeMap<String, serde_json::Value>, Vec<String>) {
    let always = ["shaper", "ts_form"];
    let keys: Vec<String> = overrides(&Params::reference(), p, &always)
        .into_keys()
        .filter(|k| !metric_only_key(k))
        .collect();
    fmu_values(p, &keys)
}

/// The parameters of a cubic optimum restated in the paper's coefficient form (c1..c4, Δt).
pub fn as_coefficients(p: &Params) -> Option<(Params, CubicCoefficients)> {
    let m = Model::new(p).ok()?;
    let c = *m.shaper.cubic()?;
    let mut q = p.clone();
    q.ts_form = CubicForm::Coefficients;
    q.ts_c1 = c.c[0];
    q.ts_c2 = c.c[1];
    q.ts_c3 = c.c[2];
    q.ts_c4 = c.c[3];
    Some((
        q,
        CubicCoefficients {
            c1: c.c[0],
            c2: c.c[1],
            c3: c.c[2],
            c4: c.c[3],
            delta_t_s: c.dt,
        },
    ))
}

/// Options of [`optimize_shaper`].
#[derive(Debug, Clone)]
pub struct OptimizeOptions {
    /// GA settings.
    pub ga: GaSettings,
    /// Screening tolerance (the reference used 1e-7).
    pub rtol_screen: f64,
    /// Final tolerance of the re-run.
    pub rtol_final: f64,
    /// Energy floor as a fraction of the conventional run's E_regen.
    pub min_energy_frac: Option<f64>,
    /// Initial points placed in the first population.
    pub initial: Vec<Vec<f64>>,
    /// Constraint: T_m ≤ 0 within this time after t0 [s] (None = off; default 0.20 s).
    pub max_drive_after_t0: Option<f64>,
}

/// Evaluates `p` and the conventional run from t = 0 at `rtol`.
pub fn evaluate_full(p: &Params, rtol: f64) -> Result<Evaluated, SimError> {
    let mut conv = p.clone();
    conv.shaper = ShaperKind::Conventional;
    let (_, r) = full_run(&conv, rtol)?;
    let (_, m) = full_run(p, rtol)?;
    Ok(Evaluated {
        rtol,
        objective: metrics::objective(&m, &r, p),
        changes: changes(&m, &r),
        metrics: m,
        reference: r,
    })
}

/// GA search over `vars` of the shaper set in `base` (spec §15.7), then the final re-run.
pub fn optimize_shaper<F: FnMut(&GenerationRecord)>(
    base: &Params,
    vars: Vec<Var>,
    o: &OptimizeOptions,
    progress: F,
) -> Result<OptimumReport, SimError> {
    let start = std::time::Instant::now();
    let mut prob = ShaperProblem::new(
        base,
        vars.clone(),
        o.rtol_screen,
        Objectives::Weighted,
        o.min_energy_frac,
    )?;
    prob.max_drive_after_t0 = o.max_drive_after_t0;
    let res = ga::minimize(&prob, &o.ga, &o.initial, progress);
    let wall = start.elapsed().as_secs_f64();
    let p = prob.params_for(&res.x)?;
    let screening_metrics = res.aux.unwrap_or_default();
    let screening = Evaluated {
        rtol: o.rtol_screen,
        objective: res.eval.f[0],
        changes: changes(&screening_metrics, &prob.reference),
        metrics: screening_metrics,
        reference: prob.reference,
    };
    // restate a cubic in the paper's coefficient form; the FMU takes these by name
    let (p_out, cubic) = match as_coefficients(&p) {
        Some((q, c)) => (q, Some(c)),
        None => (p.clone(), None),
    };
    let final_run = evaluate_full(&p_out, o.rtol_final)?;
    let always = ["shaper", "ts_form", "hydraulic_fill"];
    // relative to the named set, so that "base set + overrides" reproduces the optimum
    let canon = if base.driveline_compliance {
        Params::compliant()
    } else {
        Params::reference()
    };
    let ov = overrides(&canon, &p_out, &always);
    let (fmu, missing) = fmu_parameters(&p_out);
    let variables = vars
        .iter()
        .zip(&res.x)
        .map(|(v, &x)| (v.key.clone(), x))
        .collect();
    Ok(OptimumReport {
        command: Vec::new(),
        base: if base.driveline_compliance {
            "compliant"
        } else {
            "paper"
        }
        .to_string(),
        shaper: p.shaper.name().to_string(),
        hydraulic_fill: p.hydraulic_fill,
        space: vars,
        variables,
        overrides: ov,
        fmu_parameters: fmu,
        keys_not_in_fmu: missing,
        cubic,
        screening,
        final_run,
        min_energy_frac: o.min_energy_frac,
        max_drive_after_t0: o.max_drive_after_t0,
        violation: res.eval.violation,
        ga: o.ga.clone(),
        evaluations: res.evaluations,
        distinct_evaluations: res.distinct_evaluations,
        wall_s: wall,
        evals_per_s: res.evaluations as f64 / wall.max(1e-9),
        history: res.history,
    })
}

/// One member of a Pareto front.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FrontPoint {
    /// Decision values by key.
    pub variables: BTreeMap<String, f64>,
    /// Raw jerk peak / conventional.
    pub jerk_ratio: f64,
    /// RMS a_rp (long window) / conventional.
    pub arp_ratio: f64,
    /// Regenerated energy lost against the conventional run [kJ].
    pub e_lost_kj: f64,
    /// t_track [s].
    pub t_track_s: f64,
    /// J of §8/§15.7 for this point.
    pub objective: f64,
    /// The full metrics.
    pub metrics: Metrics,
}

/// The report of an NSGA-II run.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ParetoReport {
    /// Shaper name.
    pub shaper: String,
    /// Hydraulic fill on.
    pub hydraulic_fill: bool,
    /// Decision variables.
    pub space: Vec<Var>,
    /// Conventional metrics (screening tolerance).
    pub reference: Metrics,
    /// The feasible first front, by jerk ratio.
    pub front: Vec<FrontPoint>,
    /// Settings.
    pub settings: Nsga2Settings,
    /// Evaluations.
    pub evaluations: usize,
    /// Wall time [s].
    pub wall_s: f64,
}

/// NSGA-II over [jerk, a_rp, E_lost, t_track] of the shaper in `base`.
pub fn pareto_shaper<F: FnMut(usize, usize)>(
    base: &Params,
    vars: Vec<Var>,
    s: &Nsga2Settings,
    rtol: f64,
    progress: F,
) -> Result<ParetoReport, SimError> {
    let start = std::time::Instant::now();
    let prob = ShaperProblem::new(base, vars.clone(), rtol, Objectives::Pareto, None)?;
    let res = nsga2::minimize(&prob, s, progress);
    let mut front = Vec::new();
    for &i in &res.front {
        let m = &res.population[i];
        let Some(met) = m.aux else { continue };
        let p = prob.params_for(&m.x)?;
        front.push(FrontPoint {
            variables: vars
                .iter()
                .zip(&m.x)
                .map(|(v, &x)| (v.key.clone(), x))
                .collect(),
            jerk_ratio: m.eval.f[0],
            arp_ratio: m.eval.f[1],
            e_lost_kj: m.eval.f[2],
            t_track_s: m.eval.f[3],
            objective: metrics::objective(&met, &prob.reference, &p),
            metrics: met,
        });
    }
    let _ = prob.n_objectives();
    Ok(ParetoReport {
        shaper: base.shaper.name().to_string(),
        hydraulic_fill: base.hydraulic_fill,
        space: vars,
        reference: prob.reference,
        front,
        settings: s.clone(),
        evaluations: res.evaluations,
        wall_s: start.elapsed().as_secs_f64(),
    })
}

impl OptimumReport {
    /// The optimum as text lines: the decision values, the cubic's coefficients, the screening
    /// and final evaluations with their changes against Conventional, and the keys the FMU lacks.
    pub fn summary(&self) -> String {
        use std::fmt::Write as _;
        let mut s = String::new();
        let _ = writeln!(s, "optimum ({}):", self.shaper);
        for (k, v) in &self.variables {
            let _ = writeln!(s, "  {k:<32} {v:.6}");
        }
        if let Some(c) = &self.cubic {
            let _ = writeln!(
                s,
                "  cubic: c1 = {:.6e} N·m/s³, c2 = {:.6e} N·m/s², c3 = {:.6e} N·m/s, c4 = {:.4} N·m, Δt = {:.5} s",
                c.c1, c.c2, c.c3, c.c4, c.delta_t_s
            );
        }
        for (name, e) in [("screening", &self.screening), ("final", &self.final_run)] {
            let _ = writeln!(
                s,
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
        if !self.keys_not_in_fmu.is_empty() {
            let _ = writeln!(
                s,
                "  note: keys without an FMU variable yet: {}",
                self.keys_not_in_fmu.join(", ")
            );
        }
        s
    }
}

impl ParetoReport {
    /// The front as a table: the decision values, the four objectives, J and the main metrics
    /// (CSV with fixed decimals, as `pgep optimize --pareto --front-csv` writes it).
    pub fn front_table(&self) -> Table {
        let mut names: Vec<&str> = self.space.iter().map(|v| v.key.as_str()).collect();
        names.extend([
            "jerk_ratio",
            "arp_ratio",
            "e_lost_kJ",
            "t_track_s",
            "objective",
            "jerk_raw",
            "jerk_lp10",
            "arp_rms_long",
            "e_regen_kJ",
            "t_lash_s",
        ]);
        front_table(
            &self.space,
            &names,
            self.front.iter().map(|f| {
                (
                    &f.variables,
                    vec![
                        (f.jerk_ratio, 4),
                        (f.arp_ratio, 4),
                        (f.e_lost_kj, 4),
                        (f.t_track_s, 4),
                        (f.objective, 4),
                        (f.metrics.jerk_peak_raw, 3),
                        (f.metrics.jerk_peak_filt, 3),
                        (f.metrics.arp_rms_long, 3),
                        (f.metrics.e_regen_kj, 4),
                        (f.metrics.t_lash, 5),
                    ],
                )
            }),
        )
    }
}

/// A Pareto front as a table: one row per member, its decision variables (the columns of
/// `space`, 6 decimals) then its values, each `(value, decimals)`, under `names` (the
/// variables' keys then the value columns). The CSV of `pgep optimize --pareto` (plain and
/// robust).
pub(crate) fn front_table<'a>(
    space: &[Var],
    names: &[&str],
    rows: impl Iterator<Item = (&'a BTreeMap<String, f64>, Vec<(f64, usize)>)>,
) -> Table {
    let mut t = Table::with_headers(names);
    for (variables, values) in rows {
        let mut cells: Vec<Cell> = space
            .iter()
            .map(|v| Cell::fixed(format!("{:.6}", variables[&v.key])))
            .collect();
        for (x, d) in values {
            cells.push(Cell::fixed(format!("{x:.d$}")));
        }
        t.row(cells);
    }
    t
}
