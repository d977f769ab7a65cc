//! The shaper × blending problem under an energy budget over the whole stop (spec §21.4):
//! each candidate is screened on the transition window ([`ShaperProblem`], rtol 1e-6) at the
//! nominal parameters and at the robustness corners (backlash and mesh stiffness × factors),
//! and its regenerated energy over the whole stop (§21.3) is evaluated once at the nominal
//! parameters with the vehicle integrator (§20, RK4 at 0.8 h_stab; its energy error against
//! the accurate integrator is measured in tests/core_blending_shaped.rs). The objectives are the
//! worst case over the corners of the per-corner objectives; every corner's reference is the
//! conventional step with the fixed split (the paper's run) on that corner's parameters.
//!
//! Constraint: E_regen,stop ≥ `stop_energy_frac` × the nominal conventional fixed-split stop's,
//! beside the shaper problem's own (motor envelope, the cubic's monotonicity, the drive limit
//! after t0).

use crate::app::stop::{stop, StopMetrics};
use crate::metrics::Metrics;
use crate::optimize::shaper_problem::{CandidateMetrics, Objectives, ShaperProblem, Var};
use crate::optimize::{Evaluation, Problem};
use crate::params::{Blending, Integrator, Params, ShaperKind};
use crate::sim::SimError;
use serde::{Deserialize, Serialize};

/// One robustness corner: factors on the backlash and on the mean mesh stiffness.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Corner {
    /// Factor on `backlash_normal_total_mm`.
    pub backlash: f64,
    /// Factor on the mean mesh stiffness (through `iso_C_R`, which scales c' linearly, ISO
    /// 6336-1; both meshes).
    pub stiffness: f64,
}

impl Corner {
    /// The nominal parameters.
    pub const NOMINAL: Corner = Corner {
        backlash: 1.0,
        stiffness: 1.0,
    };

    /// The four corners backlash × {1 − d, 1 + d}, stiffness × {1 − d, 1 + d}.
    pub fn box_corners(d: f64) -> Vec<Corner> {
        let mut v = Vec::new();
        for b in [1.0 - d, 1.0 + d] {
            for k in [1.0 - d, 1.0 + d] {
                v.push(Corner {
                    backlash: b,
                    stiffness: k,
                });
            }
        }
        v
    }

    /// `p` at this corner.
    pub fn apply(&self, p: &Params) -> Params {
        let mut q = p.clone();
        q.backlash_normal_total_mm = p.backlash_normal_total_mm * self.backlash;
        q.iso_C_R = p.iso_C_R * self.stiffness;
        q
    }
}

/// The per-candidate data: the metrics at each corner (nominal first) and the stop's.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RobustMetrics {
    /// Transition-window metrics per corner (None: the run failed).
    pub corners: Vec<Option<Metrics>>,
    /// The nominal stop (None: failed or not evaluated).
    pub stop: Option<StopMetrics>,
}

/// The problem: one [`ShaperProblem`] per corner and the stop's energy constraint.
pub struct RobustProblem {
    /// Corners, the nominal first.
    pub corners: Vec<Corner>,
    /// One screening problem per corner (same decision variables), reference = the
    /// conventional step with the fixed split at that corner.
    pub problems: Vec<ShaperProblem>,
    /// Objective set: J (worst over the corners) or the four Pareto objectives
    /// [worst raw jerk ratio, worst a_rp ratio, E_regen,stop lost [kJ], worst t_track].
    pub objectives: Objectives,
    /// Floor on E_regen,stop as a fraction of the conventional fixed-split stop's.
    pub stop_energy_frac: Option<f64>,
    /// The nominal conventional fixed-split stop (vehicle integrator).
    pub stop_reference: StopMetrics,
    /// The nominal base parameters (shaper, blending and fixed options set).
    pub base: Params,
}

/// `p` for the stop's energy: the vehicle integrator (§20), online metrics on.
pub fn stop_params(p: &Params) -> Params {
    let mut q = p.clone();
    q.integrator = Integrator::Vehicle;
    q
}

impl RobustProblem {
    /// Sets the problem up at the screening tolerance `rtol`: per corner the MD stage, the
    /// candidate problem and the fixed-split conventional reference; the nominal conventional
    /// fixed-split stop.
    pub fn new(
        base: &Params,
        vars: Vec<Var>,
        rtol: f64,
        objectives: Objectives,
        corners: Vec<Corner>,
        stop_energy_frac: Option<f64>,
    ) -> Result<Self, SimError> {
        let mut problems = Vec::new();
        for c in &corners {
            let b = c.apply(base);
            let mut prob = ShaperProblem::new(&b, vars.clone(), rtol, objectives, None)?;
            let mut fixed = b.clone();
            fixed.blending = Blending::Fixed;
            fixed.shaper = ShaperKind::Conventional;
            if fixed != b {
                prob.reference =
                    ShaperProblem::new(&fixed, Vec::new(), rtol, objectives, None)?.reference;
            }
            problems.push(prob);
        }
        let mut conv = base.clone();
        conv.blending = Blending::Fixed;
        conv.shaper = ShaperKind::Conventional;
        let stop_reference = stop(&stop_params(&conv))?;
        Ok(RobustProblem {
            corners,
            problems,
            objectives,
            stop_energy_frac,
            stop_reference,
            base: base.clone(),
        })
    }

    /// The candidate's nominal parameters.
    pub fn params_for(&self, x: &[f64]) -> Result<Params, crate::params::ParamError> {
        self.problems[0].params_for(x)
    }

    /// Combines the per-corner evaluations and the stop into one: the worst case of every
    /// objective (the Pareto set's energy objective replaced by the stop's energy lost), the
    /// violations summed, plus the stop's energy floor.
    pub fn combine(&self, per: &[Evaluation], stop: Option<&StopMetrics>) -> Evaluation {
        let k = per[0].f.len();
        let mut f: Vec<f64> = (0..k)
            .map(|j| per.iter().map(|e| e.f[j]).fold(f64::NEG_INFINITY, f64::max))
            .collect();
        let mut violation: f64 = per.iter().map(|e| e.violation).sum();
        let e_ref = self.stop_reference.e_regen_stop_kj;
        match stop {
            Some(s) => {
                if let Some(frac) = self.stop_energy_frac {
                    violation += ((frac * e_ref - s.e_regen_stop_kj) / e_ref.abs()).max(0.0);
                }
                if self.objectives == Objectives::Pareto {
                    f[2] = e_ref - s.e_regen_stop_kj;
                }
            }
            None => violation += 1e3,
        }
        Evaluation { f, violation }
    }

    /// Per-corner screening of `x` (nominal first) and the nominal stop.
    fn run(&self, x: &[f64]) -> (Vec<(Evaluation, CandidateMetrics)>, Option<StopMetrics>) {
        let per: Vec<_> = self.problems.iter().map(|p| p.evaluate(x)).collect();
        let stop = if per.iter().all(|(_, m)| m.is_some()) {
            self.params_for(x)
                .ok()
                .and_then(|p| stop(&stop_params(&p)).ok())
        } else {
            None
        };
        (per, stop)
    }
}

impl Problem for RobustProblem {
    type Aux = RobustMetrics;
    fn bounds(&self) -> Vec<(f64, f64)> {
        self.problems[0].bounds()
    }
    fn n_objectives(&self) -> usize {
        self.problems[0].n_objectives()
    }
    fn evaluate(&self, x: &[f64]) -> (Evaluation, RobustMetrics) {
        let (per, stop) = self.run(x);
        let evals: Vec<Evaluation> = per.iter().map(|(e, _)| e.clone()).collect();
        let e = self.combine(&evals, stop.as_ref());
        (
            e,
            RobustMetrics {
                corners: per.into_iter().map(|(_, m)| m).collect(),
                stop,
            },
        )
    }
}
