//! The shaper × blending search under the stop's energy budget (spec §21.4,
//! [`super::robust_problem`]) with its reports: the GA optimum (worst case over the robustness
//! corners, with the nominal and every corner re-run from t = 0 at the final tolerance against
//! the conventional step with the fixed split, and the whole stop with the accurate integrator)
//! and the NSGA-II front.

use super::optimum_report::{changes, fmu_parameters, front_table, overrides, Changes};
use super::robust_problem::{stop_params, Corner, RobustMetrics, RobustProblem};
use super::stop::{stop, StopMetrics};
use super::table::Table;
use crate::metrics::{self, Metrics};
use crate::optimize::ga::{self, GaSettings, GenerationRecord};
use crate::optimize::nsga2::{self, Nsga2Settings};
use crate::optimize::shaper_problem::{full_run, Objectives, Var};
use crate::params::{Blending, Params, ShaperKind};
use crate::sim::SimError;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Options of [`optimize_robust`] and [`pareto_robust`].
#[derive(Debug, Clone)]
pub struct RobustOptions {
    /// Screening tolerance of the transition runs.
    pub rtol_screen: f64,
    /// Tolerance of the final re-runs (transition windows and the stop).
    pub rtol_final: f64,
    /// Floor on E_regen,stop as a fraction of the conventional fixed-split stop's.
    pub stop_energy_frac: Option<f64>,
    /// Robustness: backlash and mesh stiffness × (1 ± d) at the four corners (None: nominal).
    pub robust: Option<f64>,
    /// Initial points placed in the first population (GA).
    pub initial: Vec<Vec<f64>>,
    /// Constraint: T_m ≤ 0 within this time after t0 [s].
    pub max_drive_after_t0: Option<f64>,
}

impl RobustOptions {
    /// The corners: the nominal first, then the four box corners if robust.
    pub fn corners(&self) -> Vec<Corner> {
        let mut c = vec![Corner::NOMINAL];
        if let Some(d) = self.robust {
            c.extend(Corner::box_corners(d));
        }
        c
    }
}

/// One corner's final re-run: the candidate and the fixed-split conventional step from t = 0.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CornerRun {
    /// The corner's factors.
    pub corner: Corner,
    /// Relative tolerance.
    pub rtol: f64,
    /// J (§8/§15.7) against the reference.
    pub objective: f64,
    /// Candidate metrics.
    pub metrics: Metrics,
    /// The conventional step with the fixed split, same corner, windows and tolerance.
    pub reference: Metrics,
    /// Changes against the reference [%].
    pub changes: Changes,
}

/// The GA optimum's report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobustReport {
    /// The command line that wrote it.
    pub command: Vec<String>,
    /// Base parameter set the overrides apply to ("compliant" or "paper").
    pub base: String,
    /// Shaper name.
    pub shaper: String,
    /// Blending name.
    pub blending: String,
    /// Brake actuator dynamics on (§21.1).
    pub brake_actuator: bool,
    /// Decision variables with their boxes.
    pub space: Vec<Var>,
    /// The optimum's decision values.
    pub variables: BTreeMap<String, f64>,
    /// Every key to set on the base set to reproduce the optimum.
    pub overrides: BTreeMap<String, serde_json::Value>,
    /// The FMU parameter values that reproduce it from the FMU's defaults.
    pub fmu_parameters: BTreeMap<String, serde_json::Value>,
    /// Override keys without an FMU variable.
    pub keys_not_in_fmu: Vec<String>,
    /// Floor on E_regen,stop (fraction of the conventional fixed-split stop's).
    pub stop_energy_frac: Option<f64>,
    /// Robustness half-width d of the corners (backlash, mesh stiffness × 1 ± d).
    pub robust: Option<f64>,
    /// Drive-time constraint [s].
    pub max_drive_after_t0: Option<f64>,
    /// Screening tolerance.
    pub rtol_screen: f64,
    /// The GA's own (screening) objective of the optimum: J, worst over the corners.
    pub screening_objective: f64,
    /// Constraint violation at screening (0 = feasible).
    pub violation: f64,
    /// The final re-runs, nominal first.
    pub corners: Vec<CornerRun>,
    /// Worst change over the corners of each metric [%] (the largest, i.e. the least good).
    pub worst: Changes,
    /// The optimum's stop (accurate integrator at the final tolerance).
    pub stop: StopMetrics,
    /// The conventional fixed-split stop (same).
    pub stop_reference: StopMetrics,
    /// E_regen,stop change against it [%].
    pub stop_change_pct: f64,
    /// The optimum's stop with the screening's vehicle integrator (§20), and its E_regen,stop
    /// difference against the accurate stop [%].
    pub stop_vehicle: StopMetrics,
    /// See `stop_vehicle`.
    pub stop_vehicle_error_pct: f64,
    /// GA settings (seed included).
    pub ga: GaSettings,
    /// Number of candidate evaluations (each: every corner's transition and the stop).
    pub evaluations: usize,
    /// Wall time of the search [s].
    pub wall_s: f64,
    /// CPU time of the process over the search [s] (NaN where /proc is not readable).
    pub cpu_s: f64,
    /// Evaluations per second of wall time.
    pub evals_per_s: f64,
    /// Convergence history.
    pub history: Vec<GenerationRecord>,
}

/// CPU time (user + system) of this process [s], from /proc/self/stat (NaN if unreadable).
pub fn process_cpu_s() -> f64 {
    let Ok(s) = std::fs::read_to_string("/proc/self/stat") else {
        return f64::NAN;
    };
    // fields after the command name's closing parenthesis: state is field 3, utime 14, stime 15
    let Some(rest) = s.rsplit_once(')').map(|x| x.1) else {
        return f64::NAN;
    };
    let f: Vec<&str> = rest.split_whitespace().collect();
    let tick = |i: usize| f.get(i).and_then(|x| x.parse::<f64>().ok());
    match (tick(11), tick(12)) {
        (Some(u), Some(k)) => (u + k) / 100.0,
        _ => f64::NAN,
    }
}

/// The conventional step with the fixed split on `p`'s parameters.
fn fixed_conventional(p: &Params) -> Params {
    let mut c = p.clone();
    c.shaper = ShaperKind::Conventional;
    c.blending = Blending::Fixed;
    c
}

/// Re-runs `p` at every corner from t = 0 at `rtol` against the fixed-split conventional step.
pub fn corner_runs(p: &Params, corners: &[Corner], rtol: f64) -> Result<Vec<CornerRun>, SimError> {
    corners
        .iter()
        .map(|c| {
            let q = c.apply(p);
            let (_, r) = full_run(&fixed_conventional(&q), rtol)?;
            let (_, m) = full_run(&q, rtol)?;
            Ok(CornerRun {
                corner: *c,
                rtol,
                objective: metrics::objective(&m, &r, &q),
                changes: changes(&m, &r),
                metrics: m,
                reference: r,
            })
        })
        .collect()
}

/// The stop of `p` with the accurate integrator at `rtol`.
pub fn accurate_stop(p: &Params, rtol: f64) -> Result<StopMetrics, SimError> {
    let mut q = p.clone();
    q.integrator = crate::params::Integrator::Accurate;
    q.solver_rtol = rtol;
    stop(&q)
}

/// The worst (largest) change of every metric over `runs`.
pub fn worst_changes(runs: &[CornerRun]) -> Changes {
    let w = |f: fn(&Changes) -> f64| {
        runs.iter()
            .map(|r| f(&r.changes))
            .fold(f64::NEG_INFINITY, f64::max)
    };
    Changes {
        jerk_raw_pct: w(|c| c.jerk_raw_pct),
        jerk_lp10_pct: w(|c| c.jerk_lp10_pct),
        jerk_lp2_pct: w(|c| c.jerk_lp2_pct),
        arp_paper_pct: w(|c| c.arp_paper_pct),
        arp_long_pct: w(|c| c.arp_long_pct),
        speed_pct: w(|c| c.speed_pct),
        e_regen_pct: w(|c| c.e_regen_pct),
    }
}

/// The search's problem: `vars` of `base` screened at the options' tolerance at every corner,
/// with the stop's energy floor and the drive-time constraint.
fn robust_problem(
    base: &Params,
    vars: &[Var],
    o: &RobustOptions,
    objectives: Objectives,
) -> Result<RobustProblem, SimError> {
    let mut prob = RobustProblem::new(
        base,
        vars.to_vec(),
        o.rtol_screen,
        objectives,
        o.corners(),
        o.stop_energy_frac,
    )?;
    for p in &mut prob.problems {
        p.max_drive_after_t0 = o.max_drive_after_t0;
    }
    Ok(prob)
}

/// GA over `vars` of the shaper and blending set in `base` (worst-case J over the corners,
/// the stop's energy floor), then the final re-runs.
pub fn optimize_robust<F: FnMut(&GenerationRecord)>(
    base: &Params,
    vars: Vec<Var>,
    ga_settings: &GaSettings,
    o: &RobustOptions,
    progress: F,
) -> Result<RobustReport, SimError> {
    let start = std::time::Instant::now();
    let cpu0 = process_cpu_s();
    let prob = robust_problem(base, &vars, o, Objectives::Weighted)?;
    let res = ga::minimize(&prob, ga_settings, &o.initial, progress);
    let wall = start.elapsed().as_secs_f64();
    let cpu = process_cpu_s() - cpu0;
    let p = prob.params_for(&res.x)?;
    let runs = corner_runs(&p, &prob.corners, o.rtol_final)?;
    let st = accurate_stop(&p, o.rtol_final)?;
    let st_ref = accurate_stop(&fixed_conventional(&p), o.rtol_final)?;
    let st_veh = res.aux.stop.map_or_else(|| stop(&stop_params(&p)), Ok)?;
    let canon = if base.driveline_compliance {
        Params::compliant()
    } else {
        Params::reference()
    };
    let always = ["shaper", "ts_form", "blending", "brake_actuator"];
    let (fmu, missing) = fmu_parameters(&p);
    Ok(RobustReport {
        command: Vec::new(),
        base: if base.driveline_compliance {
            "compliant"
        } else {
            "paper"
        }
        .to_string(),
        shaper: p.shaper.name().to_string(),
        blending: format!("{:?}", p.blending).to_lowercase(),
        brake_actuator: p.brake_actuator,
        variables: vars
            .iter()
            .zip(&res.x)
            .map(|(v, &x)| (v.key.clone(), x))
            .collect(),
        space: vars,
        overrides: overrides(&canon, &p, &always),
        fmu_parameters: fmu,
        keys_not_in_fmu: missing,
        stop_energy_frac: o.stop_energy_frac,
        robust: o.robust,
        max_drive_after_t0: o.max_drive_after_t0,
        rtol_screen: o.rtol_screen,
        screening_objective: res.eval.f[0],
        violation: res.eval.violation,
        worst: worst_changes(&runs),
        corners: runs,
        stop_change_pct: 100.0 * (st.e_regen_stop_kj - st_ref.e_regen_stop_kj)
            / st_ref.e_regen_stop_kj,
        stop_vehicle_error_pct: 100.0 * (st_veh.e_regen_stop_kj - st.e_regen_stop_kj)
            / st.e_regen_stop_kj,
        stop: st,
        stop_reference: st_ref,
        stop_vehicle: st_veh,
        ga: ga_settings.clone(),
        evaluations: res.evaluations,
        wall_s: wall,
        cpu_s: cpu,
        evals_per_s: res.evaluations as f64 / wall.max(1e-9),
        history: res.history,
    })
}

/// One member of the robust Pareto front (screening values).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RobustFrontPoint {
    /// Decision values by key.
    pub variables: BTreeMap<String, f64>,
    /// Raw jerk peak / conventional fixed-split, worst corner.
    pub jerk_ratio: f64,
    /// RMS a_rp (long window) / conventional fixed-split, worst corner.
    pub arp_ratio: f64,
    /// E_regen,stop lost against the conventional fixed-split stop [kJ] (vehicle integrator).
    pub e_stop_lost_kj: f64,
    /// t_track, worst corner [s].
    pub t_track_s: f64,
    /// Raw jerk and a_rp ratios at the nominal parameters.
    pub nominal_jerk_ratio: f64,
    /// See `nominal_jerk_ratio`.
    pub nominal_arp_ratio: f64,
    /// The stop (vehicle integrator).
    pub stop: StopMetrics,
}

/// A front member re-run at the final tolerance: every corner from t = 0 against the
/// fixed-split conventional step, and the stop with the accurate integrator.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FrontRerun {
    /// Decision values by key.
    pub variables: BTreeMap<String, f64>,
    /// The FMU parameter values that reproduce it from the FMU's defaults.
    pub fmu_parameters: BTreeMap<String, serde_json::Value>,
    /// The corners' re-runs, nominal first.
    pub corners: Vec<CornerRun>,
    /// Worst change over the corners of each metric [%].
    pub worst: Changes,
    /// The member's stop (accurate integrator at the final tolerance).
    pub stop: StopMetrics,
    /// The conventional fixed-split stop (same).
    pub stop_reference: StopMetrics,
    /// E_regen,stop change against it [%].
    pub stop_change_pct: f64,
}

/// Re-runs the candidate `p` (decision values `x` of `vars`) at `rtol` at every corner and
/// over the whole stop (the GA optimum's final re-run, for any point).
pub fn rerun_point(
    p: &Params,
    vars: &[Var],
    x: &[f64],
    corners: &[Corner],
    rtol: f64,
) -> Result<FrontRerun, SimError> {
    let runs = corner_runs(p, corners, rtol)?;
    let st = accurate_stop(p, rtol)?;
    let st_ref = accurate_stop(&fixed_conventional(p), rtol)?;
    Ok(FrontRerun {
        variables: vars
            .iter()
            .zip(x)
            .map(|(v, &x)| (v.key.clone(), x))
            .collect(),
        fmu_parameters: fmu_parameters(p).0,
        worst: worst_changes(&runs),
        corners: runs,
        stop_change_pct: 100.0 * (st.e_regen_stop_kj - st_ref.e_regen_stop_kj)
            / st_ref.e_regen_stop_kj,
        stop: st,
        stop_reference: st_ref,
    })
}

/// The report of the robust NSGA-II run.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RobustParetoReport {
    /// The command line that wrote it (empty in files written before it was recorded).
    #[serde(default)]
    pub command: Vec<String>,
    /// Shaper, blending, actuator.
    pub shaper: String,
    /// See `shaper`.
    pub blending: String,
    /// See `shaper`.
    pub brake_actuator: bool,
    /// Decision variables.
    pub space: Vec<Var>,
    /// Corners (nominal first).
    pub corners: Vec<Corner>,
    /// The nominal conventional fixed-split stop (vehicle integrator).
    pub stop_reference: StopMetrics,
    /// The feasible first front, by worst jerk ratio.
    pub front: Vec<RobustFrontPoint>,
    /// Settings.
    pub settings: Nsga2Settings,
    /// Evaluations, wall and CPU time [s].
    pub evaluations: usize,
    /// See `evaluations`.
    pub wall_s: f64,
    /// See `evaluations`.
    pub cpu_s: f64,
    /// The front's least-jerk member (first of `front`) re-run at the final tolerance (None
    /// in files written before it was).
    #[serde(default)]
    pub jerk_end: Option<FrontRerun>,
}

/// NSGA-II over [worst jerk, worst a_rp, E_regen,stop lost, worst t_track].
pub fn pareto_robust<F: FnMut(usize, usize)>(
    base: &Params,
    vars: Vec<Var>,
    s: &Nsga2Settings,
    o: &RobustOptions,
    progress: F,
) -> Result<RobustParetoReport, SimError> {
    let start = std::time::Instant::now();
    let cpu0 = process_cpu_s();
    let prob = robust_problem(base, &vars, o, Objectives::Pareto)?;
    let res = nsga2::minimize(&prob, s, progress);
    let mut front = Vec::new();
    for &i in &res.front {
        let m = &res.population[i];
        let RobustMetrics {
            corners,
            stop: Some(st),
        } = &m.aux
        else {
            continue;
        };
        let Some(Some(nom)) = corners.first() else {
            continue;
        };
        let r = &prob.problems[0].reference;
        front.push(RobustFrontPoint {
            variables: vars
                .iter()
                .zip(&m.x)
                .map(|(v, &x)| (v.key.clone(), x))
                .collect(),
            jerk_ratio: m.eval.f[0],
            arp_ratio: m.eval.f[1],
            e_stop_lost_kj: m.eval.f[2],
            t_track_s: m.eval.f[3],
            nominal_jerk_ratio: nom.jerk_peak_raw / r.jerk_peak_raw,
            nominal_arp_ratio: nom.arp_rms_long / r.arp_rms_long,
            stop: *st,
        });
    }
    front.sort_by(|a, b| a.jerk_ratio.total_cmp(&b.jerk_ratio));
    let wall_s = start.elapsed().as_secs_f64();
    let cpu_s = process_cpu_s() - cpu0;
    let jerk_end = match front.first() {
        Some(f) => {
            let x: Vec<f64> = vars.iter().map(|v| f.variables[&v.key]).collect();
            let p = prob.params_for(&x)?;
            Some(rerun_point(&p, &vars, &x, &prob.corners, o.rtol_final)?)
        }
        None => None,
    };
    Ok(RobustParetoReport {
        command: Vec::new(),
        shaper: base.shaper.name().to_string(),
        blending: format!("{:?}", base.blending).to_lowercase(),
        brake_actuator: base.brake_actuator,
        space: vars,
        corners: prob.corners.clone(),
        stop_reference: prob.stop_reference,
        front,
        settings: s.clone(),
        evaluations: res.evaluations,
        wall_s,
        cpu_s,
        jerk_end,
    })
}

impl RobustReport {
    /// The optimum as text lines: decision values, every corner's changes, the stop.
    pub fn summary(&self) -> String {
        use std::fmt::Write as _;
        let mut s = String::new();
        let _ = writeln!(
            s,
            "optimum ({}, blending {}, actuator {}):",
            self.shaper, self.blending, self.brake_actuator
        );
        for (k, v) in &self.variables {
            let _ = writeln!(s, "  {k:<32} {v:.6}");
        }
        for r in &self.corners {
            let c = &r.changes;
            let _ = writeln!(
                s,
                "  backlash x{:.2}, stiffness x{:.2} (rtol {:.0e}): J = {:.4}; raw jerk {:+.1} %, LP10 {:+.1} %, a_rp long {:+.1} %, a_rp paper {:+.1} %, E_regen window {:+.1} %",
                r.corner.backlash, r.corner.stiffness, r.rtol, r.objective, c.jerk_raw_pct,
                c.jerk_lp10_pct, c.arp_long_pct, c.arp_paper_pct, c.e_regen_pct
            );
        }
        let _ = writeln!(
            s,
            "  worst corner: raw jerk {:+.1} %, a_rp long {:+.1} %",
            self.worst.jerk_raw_pct, self.worst.arp_long_pct
        );
        let _ = writeln!(
            s,
            "  stop: E_regen {:.3} kJ vs {:.3} kJ conventional fixed split ({:+.2} %; vehicle integrator {:+.3} % off), {:.2} m vs {:.2} m, {:.3} s",
            self.stop.e_regen_stop_kj,
            self.stop_reference.e_regen_stop_kj,
            self.stop_change_pct,
            self.stop_vehicle_error_pct,
            self.stop.distance_m,
            self.stop_reference.distance_m,
            self.stop.t_stop_s
        );
        s
    }
}

impl RobustParetoReport {
    /// The front as a table (CSV with fixed decimals).
    pub fn front_table(&self) -> Table {
        let mut names: Vec<&str> = self.space.iter().map(|v| v.key.as_str()).collect();
        names.extend([
            "jerk_ratio_worst",
            "arp_ratio_worst",
            "e_stop_lost_kJ",
            "t_track_worst_s",
            "jerk_ratio_nominal",
            "arp_ratio_nominal",
            "e_regen_stop_kJ",
            "distance_m",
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
                        (f.e_stop_lost_kj, 3),
                        (f.t_track_s, 4),
                        (f.nominal_jerk_ratio, 4),
                        (f.nominal_arp_ratio, 4),
                        (f.stop.e_regen_stop_kj, 3),
                        (f.stop.distance_m, 3),
                    ],
                )
            }),
        )
    }
}
