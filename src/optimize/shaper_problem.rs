//! The shaper optimisation problem on the PGEP model (spec §8, §15.7): decision variables are
//! parameter keys of one shaper ([`Var`]), the objective is J of [`metrics::objective`]
//! (κ1 ĵ/ĵ_ref + κ2 RMS(a_rp)/RMS_ref on the fixed windows, normalised by the conventional run,
//! with the anti-gaming guard), the constraints are the motor envelope and monotonicity of a
//! cubic and, optionally, a floor on the regenerated energy (Deb's feasibility rules).
//!
//! The MD stage (0 … t0) is the same for every candidate (no shaper acts before t0): it is
//! simulated once, and every candidate starts from its snapshot at t0 in a new
//! [`Simulation`] built from the candidate's parameters (the layouts are checked to match).
//! The candidate's metrics are streamed ([`Accumulator`]): the MD stage's grid samples (the few
//! columns the metrics read) are fed first, so the zero-phase jerk filters see the whole run
//! from t = 0 (§16.2), then each sample as the integration reaches it; no record of outputs
//! is kept (issue 12 item 3).

use super::{Evaluation, Problem};
use crate::metrics::stream::{Accumulator, MetricSample};
use crate::metrics::{self, Metrics};
use crate::model::{Layout, Model};
use crate::params::validate::range_of;
use crate::params::{CubicForm, ParamError, Params, ShaperKind};
use crate::sim::{Outputs, SimError, SimState, Simulation, SolverSettings};
use serde::{Deserialize, Serialize};

/// Metric grid (§16.1) [s].
pub const METRIC_DT: f64 = 1e-5;

/// One decision variable: a parameter key and its box.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Var {
    /// Parameter key (src/params/mod.rs).
    pub key: String,
    /// Lower bound.
    pub lo: f64,
    /// Upper bound.
    pub hi: f64,
}

impl Var {
    fn new(key: &str, lo: f64, hi: f64) -> Self {
        Var {
            key: key.to_string(),
            lo,
            hi,
        }
    }
}

/// The default parameter box of each shaper (spec §15.7 for the cubic: Δt ∈ [0.03, 0.20] s,
/// u0, u1 ∈ [0, 3], Hermite form).
pub fn default_space(kind: ShaperKind) -> Vec<Var> {
    match kind {
        ShaperKind::Conventional | ShaperKind::External => Vec::new(),
        ShaperKind::Tsrbm => vec![
            Var::new("ts_delta_t_s", 0.03, 0.20),
            Var::new("ts_u0", 0.0, 3.0),
            Var::new("ts_u1", 0.0, 3.0),
        ],
        ShaperKind::RateLimit => vec![Var::new("rate_limit_Nm_per_s", 100.0, 5000.0)],
        ShaperKind::TwoStage => vec![
            Var::new("lash_hold_torque_Nm", -10.0, 5.0),
            Var::new("lash_rate1_Nm_per_s", 200.0, 5000.0),
            Var::new("lash_rate2_Nm_per_s", 200.0, 5000.0),
            Var::new("lash_delay_s", 0.0, 0.05),
        ],
        ShaperKind::InputShaped => vec![
            Var::new("zv_freq_Hz", 3.0, 15.0),
            Var::new("zv_damping_ratio", 0.0, 0.6),
            Var::new("zv_base_rate_Nm_per_s", 0.0, 3000.0),
        ],
    }
}

/// Objective set of the problem.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Objectives {
    /// J of §8/§15.7 (one objective, the GA).
    Weighted,
    /// [raw jerk / ref, RMS a_rp (long) / ref, regenerated energy lost [kJ], t_track [s]] (NSGA-II).
    Pareto,
}

/// Per-candidate data: the metrics of its run (None if the run failed).
pub type CandidateMetrics = Option<Metrics>;

/// The shaper problem.
pub struct ShaperProblem {
    /// Base parameters (the shaper kind and its fixed options set; decision keys overwritten).
    pub base: Params,
    /// Decision variables (fixed at [`ShaperProblem::new`], which resolves their keys).
    pub vars: Vec<Var>,
    /// The typed field writer of each decision variable, resolved from its key once.
    setters: Vec<fn(&mut Params, f64) -> Result<(), String>>,
    /// Screening solver settings.
    pub settings: SolverSettings,
    /// Objective set.
    pub objectives: Objectives,
    /// Optional floor on E_regen as a fraction of the conventional run's (constraint).
    pub min_energy_frac: Option<f64>,
    /// Constraint: the motor stops driving (T_m ≤ 0) within this time after t0 [s]. Default
    /// 0.20 s, what every admissible cubic of §15.7 satisfies; it keeps other shapers from
    /// gaming the guard by driving on while the driver brakes.
    pub max_drive_after_t0: Option<f64>,
    /// Metrics of the conventional run on the same windows and tolerance (the reference).
    pub reference: Metrics,
    md: SimState,
    /// The MD stage's grid samples (0 … t0, t0 excluded), as the metrics read them.
    md_samples: Vec<MetricSample>,
    layout: Layout,
}

impl ShaperProblem {
    /// Sets the problem up: simulates the MD stage once (at the screening tolerance `rtol`),
    /// then the conventional run from its snapshot (the reference).
    pub fn new(
        base: &Params,
        vars: Vec<Var>,
        rtol: f64,
        objectives: Objectives,
        min_energy_frac: Option<f64>,
    ) -> Result<Self, SimError> {
        let mut base = base.clone();
        if base.shaper == ShaperKind::Tsrbm
            && vars.iter().any(|v| v.key == "ts_u0" || v.key == "ts_u1")
        {
            base.ts_form = CubicForm::Hermite;
        }
        base.validate()?;
        let setters = vars
            .iter()
            .map(|v| {
                range_of(&v.key)
                    .map(|r| r.set)
                    .ok_or_else(|| ParamError::UnknownKey {
                        key: v.key.clone(),
                        near: Vec::new(),
                    })
            })
            .collect::<Result<Vec<_>, _>>()?;
        let settings = SolverSettings::with_rtol(&base, rtol);
        let mut conv = base.clone();
        conv.shaper = ShaperKind::Conventional;
        let mut sim = Simulation::offline(&conv, settings)?;
        let t0 = base.transition_time_s;
        let db_s = sim.model().db_s;
        let mut md_samples = Vec::with_capacity((t0 / METRIC_DT) as usize + 2);
        md_samples.push(MetricSample::from_outputs(&sim.outputs(), db_s));
        sim.advance_sampled(t0, Some(METRIC_DT), |o| {
            md_samples.push(MetricSample::from_outputs(o, db_s))
        })?;
        // the sample at t0 belongs to each candidate (right-continuous command)
        md_samples.pop();
        let md = sim.save_state();
        let layout = sim.model().layout;
        let mut p = ShaperProblem {
            base,
            vars,
            setters,
            settings,
            objectives,
            min_energy_frac,
            max_drive_after_t0: Some(0.20),
            reference: Metrics::default(),
            md,
            md_samples,
            layout,
        };
        p.reference = p.run_params(&conv)?;
        Ok(p)
    }

    /// The candidate's parameters: the base with the decision keys set (typed field writes),
    /// then validated.
    pub fn params_for(&self, x: &[f64]) -> Result<Params, ParamError> {
        let mut p = self.base.clone();
        for ((v, set), &xi) in self.vars.iter().zip(&self.setters).zip(x) {
            set(&mut p, xi).map_err(|message| ParamError::BadValue {
                key: v.key.clone(),
                message,
            })?;
        }
        p.validate()?;
        Ok(p)
    }

    /// Runs `p` from the MD snapshot to `sim_end_s` at the screening tolerance and returns its
    /// metrics, streamed during the integration (the same bits as [`metrics::compute`] on the
    /// whole 1e-5 s record from t = 0, MD part included, as [`full_run`] gives them; tested in
    /// tests/core_optimize.rs).
    pub fn run_params(&self, p: &Params) -> Result<Metrics, SimError> {
        self.run_sim(self.candidate_sim(p)?, p)
    }

    /// [`ShaperProblem::run_params`] on the candidate simulation `sim` of `p`.
    fn run_sim(&self, mut sim: Simulation, p: &Params) -> Result<Metrics, SimError> {
        let n = ((p.sim_end_s - self.md.t) / METRIC_DT) as usize + 2;
        let db_s = sim.model().db_s;
        let mut acc = Accumulator::new(p, METRIC_DT, self.md_samples.len() + n);
        for s in &self.md_samples {
            acc.push(s);
        }
        acc.push_outputs(&sim.outputs(), db_s);
        sim.advance_sampled(p.sim_end_s, Some(METRIC_DT), |o| acc.push_outputs(o, db_s))?;
        Ok(acc.finish())
    }

    /// A new simulation of `p` at the screening tolerance, restored to the MD snapshot.
    fn candidate_sim(&self, p: &Params) -> Result<Simulation, SimError> {
        let mut sim = Simulation::offline(p, self.settings)?;
        if sim.model().layout != self.layout {
            return Err(SimError::BadState(format!(
                "candidate layout {:?} differs from the MD snapshot's {:?}",
                sim.model().layout,
                self.layout
            )));
        }
        sim.restore_state(&self.md)?;
        Ok(sim)
    }

    /// Constraint violation of the parameters `p` before running, from their model: cubic
    /// envelope and monotonicity.
    pub fn static_violation(model: &Model, p: &Params) -> f64 {
        let mut v = 0.0;
        if let Some(c) = model.shaper.cubic() {
            let omega_s = model.omega_wheel0 * model.i_tot;
            let lo = -model.vehicle.regen_limit(omega_s);
            let hi = model.vehicle.drive_limit(omega_s);
            let scale = p.md_motor_torque_Nm.abs().max(1.0);
            let mut worst_rise: f64 = 0.0;
            for i in 0..=64 {
                let (f, df) = c.eval(c.dt * i as f64 / 64.0);
                v += ((f - hi).max(0.0) + (lo - f).max(0.0)) / scale / 65.0;
                worst_rise = worst_rise.max(df);
            }
            v += (worst_rise * c.dt / scale).max(0.0);
        }
        v
    }

    /// The objective vector and the violation of a candidate's metrics.
    pub fn score(&self, p: &Params, m: &Metrics) -> Evaluation {
        let mut violation = 0.0;
        if let Some(frac) = self.min_energy_frac {
            let need = frac * self.reference.e_regen_kj;
            violation +=
                ((need - m.e_regen_kj) / self.reference.e_regen_kj.abs().max(1e-9)).max(0.0);
        }
        if let Some(lim) = self.max_drive_after_t0 {
            let late = m.t_tm_zero - p.transition_time_s - lim;
            violation += if late.is_nan() {
                1.0
            } else {
                (late / lim).max(0.0)
            };
        }
        match self.objectives {
            Objectives::Weighted => Evaluation {
                f: vec![metrics::objective(m, &self.reference, p)],
                violation,
            },
            Objectives::Pareto => {
                let guard = p.metric_arp_window_long_s[1] - 0.1;
                if !(m.t_lash <= guard) {
                    violation += 1.0;
                }
                Evaluation {
                    f: vec![
                        m.jerk_peak_raw / self.reference.jerk_peak_raw,
                        m.arp_rms_long / self.reference.arp_rms_long,
                        self.reference.e_regen_kj - m.e_regen_kj,
                        m.t_track,
                    ],
                    violation,
                }
            }
        }
    }

    fn failed(&self) -> Evaluation {
        let k = match self.objectives {
            Objectives::Weighted => 1,
            Objectives::Pareto => 4,
        };
        Evaluation {
            f: vec![10.0; k],
            violation: 1e3,
        }
    }
}

impl Problem for ShaperProblem {
    type Aux = CandidateMetrics;
    fn bounds(&self) -> Vec<(f64, f64)> {
        self.vars.iter().map(|v| (v.lo, v.hi)).collect()
    }
    fn n_objectives(&self) -> usize {
        match self.objectives {
            Objectives::Weighted => 1,
            Objectives::Pareto => 4,
        }
    }
    fn evaluate(&self, x: &[f64]) -> (Evaluation, CandidateMetrics) {
        let Ok(p) = self.params_for(x) else {
            return (self.failed(), None);
        };
        // one model per candidate: the static violation reads the simulation's
        let run = self.candidate_sim(&p).and_then(|sim| {
            let sv = Self::static_violation(sim.model(), &p);
            self.run_sim(sim, &p).map(|m| (sv, m))
        });
        match run {
            Ok((sv, m)) => {
                let mut e = self.score(&p, &m);
                e.violation += sv;
                (e, Some(m))
            }
            Err(_) => (self.failed(), None),
        }
    }
}

/// A full run from t = 0 at relative tolerance `rtol` (the final re-run of an optimum):
/// the 1e-5 s record and its metrics.
pub fn full_run(p: &Params, rtol: f64) -> Result<(Vec<Outputs>, Metrics), SimError> {
    let mut sim = Simulation::offline(p, SolverSettings::with_rtol(p, rtol))?;
    let rec = sim.run_sampled(p.sim_end_s, METRIC_DT)?;
    let m = metrics::compute(&rec, METRIC_DT, p, sim.model().db_s);
    Ok((rec, m))
}
