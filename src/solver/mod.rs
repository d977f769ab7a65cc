//! # DOP853: explicit embedded Runge–Kutta 8(5,3) with dense output and event location
//!
//! This module implements Hairer's **DOP853** (Dormand–Prince 8(5,3); E. Hairer, S. P. Nørsett,
//! G. Wanner, *Solving Ordinary Differential Equations I*, 2nd ed., Sec. II.10, and the Fortran
//! code `dop853.f`) with the standard coefficients (the same constants as Hairer's code and
//! scipy's `dop853_coefficients.py`):
//!
//! * 12 stages per step, order 8 for the solution; FSAL (the derivative at the end of an
//!   accepted step is the first stage of the next), so an accepted step costs **12** right-hand
//!   side evaluations and a rejected one **11**;
//! * embedded 5th- and 3rd-order error estimates combined into one error norm (below);
//! * a 7th-order continuous extension (dense output) that needs **3 extra stages** per step.
//!
//! ## Why DOP853 here
//!
//! The gear-dynamics model has ≈ 10–20 states and mesh/shaft modes of 5–12 kHz that must be
//! resolved over long runs at tight `rtol` (tolerance studies go down to 1e-12). An 8th-order
//! method needs far fewer steps than a 4th/5th-order one at such tolerances. The stiffness ratio
//! is moderate (the fastest mode also sets the accuracy-limited step), so an explicit method is
//! cheaper than an implicit one (no Jacobians, no linear solves). The 7th-order dense output
//! samples the solution on the fixed 1e-5 s metric grids without forcing the step size, and
//! locates backlash contact changes (events). It is the same method as the independent
//! reference implementation, which makes tolerance studies directly comparable.
//!
//! ## Error norm and step-size controller
//!
//! Error norm (identical in Hairer's `dop853.f` and scipy): with
//! `sk_i = atol_i + rtol·max(|y_i|, |y_new,i|)`, `e5_i = Σ_j E5_j k_j,i`, `e3_i = Σ_j E3_j k_j,i`,
//!
//! ```text
//! err = |h| · Σ(e5_i/sk_i)² / sqrt( n · (Σ(e5_i/sk_i)² + 0.01·Σ(e3_i/sk_i)²) )
//! ```
//!
//! The step is accepted if `err ≤ 1`. The controller is **Hairer's own** (`dop853.f`, with the
//! `facold`/`beta` stabilisation; the defaults are those of `dop853.f`, see [`ControllerParams`]):
//! `fac11 = err^(1/8 − 0.2·beta)`, `fac = fac11 / facold^beta`,
//! `fac = clamp(fac/safe, 1/fac_max, 1/fac_min)`, `h_new = h/fac`; on acceptance
//! `facold = max(err, 1e-4)`, `h_new ≤ max_step`, and after a rejection within the same step
//! `h_new ≤ h`; on rejection `h_new = h / min(1/fac_min, fac11/safe)`. The initial step (if
//! `initial_step` is `None`) is Hairer's `hinit` estimate (one extra RHS evaluation).
//!
//! The last step of [`Dop853::integrate`] is shortened (Hairer's rule: if `t + 1.01·h ≥ t_end`
//! then `h = t_end − t`) and `t` is set to `t_end` bit-exactly. The controller proposal is not
//! degraded by this shortening (the pre-shortening step is remembered), so calling `integrate`
//! on a fixed communication grid costs little.
//!
//! ## Non-finite values
//!
//! A trial step whose new state or end derivative is not finite is rejected (counted in
//! `rejected`) and retried with a 4× smaller step. After [`MAX_NONFINITE_RETRIES`] consecutive
//! failures, or when the step driven down this way falls below `min_step` / the resolution of
//! `t`, [`SolverError::NonFinite`] is returned (component: the first non-finite component of the
//! earliest stage derivative, i.e. of f itself). `*t` and `y` then hold the last accepted point;
//! a partially advanced or NaN state is never written back.
//!
//! ## Calls, FSAL and `reset`
//!
//! The FSAL derivative is kept across [`Dop853::integrate`] calls and reused only if the call
//! starts at bit-identically the (t, y) where the previous one ended; otherwise f(t, y) is
//! evaluated anew (1 RHS evaluation). A change *inside* the system (an input step, a new
//! segment of piecewise inputs) cannot be detected: call [`Dop853::reset`] then.
//!
//! ## Event location (`locate_events = true` and `n_events() > 0`)
//!
//! `g` is kept at the current point. After a trial step that passes the error test, `g` is
//! evaluated at the new point; `g_k` has a root in the step if `g_old·g_new < 0`, or
//! `g_new == 0` with `g_old ≠ 0`. The earliest root over all such `k` is found by the Illinois
//! variant of regula falsi on the dense output, to a bracket width of
//! `tol = max(1e-12·(1+|t|), 4 ulp(t))`. The trial step is then **discarded** (not counted as a
//! rejection) and retaken with `h = t* − t_old`, `t*` being the end of the final bracket on the
//! *old* side, so that the stages of the retaken step lie on one side of the switching surface;
//! integration then continues normally. Details that matter for backlash models:
//!
//! * A root within `tol` of `t_old` counts as crossed at `t_old` (the step is kept: no infinite
//!   loop); one within `tol` of `t_new`, or a step that ends within `tol` (in time) in front of
//!   a surface it is moving towards, counts as ending at the root.
//! * **Last-stage check.** Stage 11 of DOP853 (c = 1) has only stage order 5, so its argument
//!   `Y11` can lie across a surface that `y_new` has not reached yet (always a risk when a step
//!   ends at a root). Through its weight b₁₁ ≈ 0.045 the wrong branch of f then enters `y_new`,
//!   and the DOP853 error norm (whose denominator is dominated by the 3rd-order estimate) does
//!   not notice. So `g(Y11)` is checked too; if it lies across a surface the step end is pulled
//!   back by twice the overshoot (at most 3 times per step) and the remaining sliver is taken by
//!   the next, very short, step.
//! * A trial step *rejected* by the error test whose `g` changed sign is usually rejected
//!   because of the kink/jump; it is retaken up to the linearly interpolated root instead of
//!   being shrunk by the controller (avoids the cascade of rejections in front of a jump).
//! * The step after an event starts with `min(h_trial, controller proposal of h_trial)`, where
//!   `h_trial` is the step that was retaken (not the possibly tiny retaken step).
//! * **Post-event derivative.** A step ending at a root normally ends on the old side, so the
//!   FSAL derivative f(t*, y*) is the old-side (left) value. If f jumps there (e.g. contact-only
//!   mesh damping) that would be wrong for the next step. The solver probes the new side at
//!   `y* + τ f(t*, y*)` with the smallest `τ = tol·4^m ≤ 64·tol` that changes the sign of `g_k`,
//!   estimates the right limit `f₊ ≈ 2 f(y*+τf) − f(y*+2τf)` (error O(τ²); 2 RHS evaluations)
//!   and uses it as the first stage of the next step if it differs from f(t*, y*) by more than
//!   1e-3 of the error tolerance (scaled by b₁·h). For a continuous f (kink only) nothing is
//!   replaced and FSAL stays exact. Either way `g` at the probe becomes the "current" `g`, so
//!   the crossing is not detected a second time.
//! * Every accepted step that ends at a located root reports `Some(k)` in [`DenseStep::event`]
//!   and is counted in [`SolverStats::events`]. If a first estimate fell short (e.g. from a
//!   rejected trial), a second, very short step refines it: the last flagged step of such a
//!   cluster (within a few ns) is the accurate one.
//!
//! Only sign changes at step ends and at `Y11` are seen (an even number of crossings inside a
//! step is missed): keep `max_step` below the shortest contact or free-flight duration. With
//! events on, `events()` is called twice per step plus ≈ 5–15 times per located root.
//!
//! ## Cost of dense output
//!
//! The 3 extra stages of the 7th-order interpolant are computed **lazily**: only when
//! [`DenseStep::eval`]/[`DenseStep::eval_component`] is called at a point strictly inside the
//! step, or when an event has to be located, and then at most once per step (3 RHS evaluations,
//! counted in [`SolverStats::rhs_evals`]). Evaluating at `t_old` or `t_new` returns the stored
//! endpoint bit-exactly and costs nothing.
//!
//! ## Determinism and allocation
//!
//! No allocation happens inside [`Dop853::integrate`] (all work arrays are sized in
//! [`Dop853::new`]; room for [`DEFAULT_EVENT_CAPACITY`] event functions is reserved, use
//! [`Dop853::with_events`] for more). Results depend only on the inputs and the
//! [`SolverState`]: the same inputs give the same bits, and
//! [`Dop853::save_state`]/[`Dop853::restore_state`] reproduce a continuation bit-exactly.
//! Only forward integration (`t_end ≥ t`) is supported.
//!
//! ## Files
//!
//! * `mod.rs`: the system trait [`OdeSystem`], [`SolverOptions`], [`ControllerParams`],
//!   [`SolverStats`], [`SolverState`] and [`SolverError`];
//! * `tableau.rs`: the DOP853 coefficients;
//! * `dop853.rs`: [`Dop853`], whose `integrate` runs the phases trial step → error test →
//!   event scan → accept / reject / retake;
//! * `dense.rs`: the dense output [`DenseStep`] and its lazily computed extra stages;
//! * `census.rs`: the error census [`ErrorCensus`] (which component sets the step; a
//!   diagnostic, off by default);
//! * `events.rs`: the event scan (Illinois regula falsi), the last-stage check and the
//!   post-event derivative;
//! * `test_problems.rs`: problems with analytic solutions, shared by the unit tests and the
//!   benchmarks ([`test_problems`]).

mod census;
mod dense;
mod dop853;
mod events;
pub mod rk4;
mod tableau;
pub mod test_problems;
#[cfg(test)]
mod tests;

pub use census::ErrorCensus;
pub use dense::DenseStep;
pub use dop853::Dop853;

use serde::{Deserialize, Serialize};

/// The ODE dy/dt = f(t, y) to integrate.
pub trait OdeSystem {
    /// Dimension of the state vector.
    fn dim(&self) -> usize;
    /// Right-hand side: write f(t, y) into `dydt` (length `dim()`).
    fn rhs(&self, t: f64, y: &[f64], dydt: &mut [f64]);
    /// Number of event (switching) functions; 0 = none.
    fn n_events(&self) -> usize {
        0
    }
    /// Event functions g_k(t, y); a sign change of any g_k inside a step is an event (e.g. a
    /// backlash contact change).
    fn events(&self, _t: f64, _y: &[f64], _g: &mut [f64]) {}
    /// Polled after every accepted step (after `on_step`): `true` ends the
    /// [`Dop853::integrate`] call there, before `t_end` (e.g. a mode switch the caller must
    /// apply first). Default: never.
    fn stop_requested(&self) -> bool {
        false
    }
}

/// Options of [`Dop853`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SolverOptions {
    /// Relative tolerance (finite, > 0).
    pub rtol: f64,
    /// Absolute tolerance per component (finite, > 0), length == dim.
    pub atol: Vec<f64>,
    /// Hard upper bound on the step size (finite, > 0).
    pub max_step: f64,
    /// A controller step below this (while more than it remains to `t_end`) is an error
    /// [`SolverError::StepTooSmall`] (finite, ≥ 0, ≤ `max_step`).
    pub min_step: f64,
    /// First step; `None` → Hairer's automatic initial step estimate.
    pub initial_step: Option<f64>,
    /// Maximum number of step attempts (accepted, rejected or discarded) per `integrate` call.
    pub max_steps_per_call: u64,
    /// Locate sign changes of [`OdeSystem::events`] and end steps exactly at the roots.
    pub locate_events: bool,
    /// At every accepted step, components of the new state and its derivative with
    /// 0 < |x| < `flush_below` become a zero of their sign (0 = off). Decaying vibrations at
    /// rest otherwise reach the subnormal range, where every operation is slow.
    pub flush_below: f64,
}

impl SolverOptions {
    /// Options with scalar tolerances, no step bounds (`max_step = f64::MAX`, `min_step = 0`),
    /// automatic initial step, 10⁹ steps per call and event location off.
    pub fn with_tolerances(dim: usize, rtol: f64, atol: f64) -> Self {
        SolverOptions {
            rtol,
            atol: vec![atol; dim],
            max_step: f64::MAX,
            min_step: 0.0,
            initial_step: None,
            max_steps_per_call: 1_000_000_000,
            locate_events: false,
            flush_below: 0.0,
        }
    }

    /// Check the options for a system of dimension `dim`.
    pub fn validate(&self, dim: usize) -> Result<(), SolverError> {
        let bad = |m: String| Err(SolverError::InvalidOptions(m));
        if dim == 0 {
            return bad("dimension must be at least 1".into());
        }
        check_rtol(self.rtol)?;
        if self.atol.len() != dim {
            return bad(format!(
                "atol has {} entries, the system has dimension {dim}",
                self.atol.len()
            ));
        }
        if let Some((i, a)) = self
            .atol
            .iter()
            .enumerate()
            .find(|(_, a)| !(a.is_finite() && **a > 0.0))
        {
            return bad(format!("atol[{i}] = {a} must be finite and > 0"));
        }
        if !(self.max_step.is_finite() && self.max_step > 0.0) {
            return bad(format!(
                "max_step = {} must be finite and > 0",
                self.max_step
            ));
        }
        if !(self.min_step.is_finite() && self.min_step >= 0.0 && self.min_step <= self.max_step) {
            return bad(format!(
                "min_step = {} must be finite, >= 0 and <= max_step = {}",
                self.min_step, self.max_step
            ));
        }
        if !(self.flush_below.is_finite() && (0.0..1e-30).contains(&self.flush_below)) {
            return bad(format!(
                "flush_below = {} must be finite, >= 0 and < 1e-30",
                self.flush_below
            ));
        }
        if let Some(h0) = self.initial_step {
            if !(h0.is_finite() && h0 > 0.0) {
                return bad(format!("initial_step = {h0} must be finite and > 0"));
            }
        }
        if self.max_steps_per_call == 0 {
            return bad("max_steps_per_call must be >= 1".into());
        }
        Ok(())
    }
}

fn check_rtol(rtol: f64) -> Result<(), SolverError> {
    if rtol.is_finite() && rtol > 0.0 {
        Ok(())
    } else {
        Err(SolverError::InvalidOptions(format!(
            "rtol = {rtol} must be finite and > 0"
        )))
    }
}

/// Parameters of Hairer's step-size controller (defaults = those of `dop853.f`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ControllerParams {
    /// Safety factor `safe` (0 < safe < 1), default 0.9.
    pub safe: f64,
    /// Smallest ratio h_new/h_old, Hairer's `fac1` (0 < fac_min ≤ 1), default 0.333.
    pub fac_min: f64,
    /// Largest ratio h_new/h_old, Hairer's `fac2` (≥ 1), default 6.0.
    pub fac_max: f64,
    /// Lund stabilisation exponent `beta` (0 ≤ beta ≤ 0.2), default 0.0 (Hairer's DOP853
    /// default; 0.04 is the DOPRI5 default and damps step-size oscillation).
    pub beta: f64,
}

impl Default for ControllerParams {
    fn default() -> Self {
        ControllerParams {
            safe: 0.9,
            fac_min: 0.333,
            fac_max: 6.0,
            beta: 0.0,
        }
    }
}

impl ControllerParams {
    fn validate(&self) -> Result<(), SolverError> {
        let ok = self.safe > 0.0
            && self.safe < 1.0
            && self.fac_min > 0.0
            && self.fac_min <= 1.0
            && self.fac_max >= 1.0
            && self.fac_max.is_finite()
            && self.beta >= 0.0
            && self.beta <= 0.2;
        if ok {
            Ok(())
        } else {
            Err(SolverError::InvalidOptions(format!(
                "invalid controller parameters {self:?} (need 0<safe<1, 0<fac_min<=1, \
                 1<=fac_max<inf, 0<=beta<=0.2)"
            )))
        }
    }
}

/// Counters (cumulative over all `integrate` calls; not changed by [`Dop853::reset`]).
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct SolverStats {
    /// Right-hand side evaluations (including the initial-step estimate and dense output).
    pub rhs_evals: u64,
    /// Accepted steps.
    pub accepted: u64,
    /// Rejected steps (error test failed or non-finite values); event retakes are not counted.
    pub rejected: u64,
    /// Accepted steps that end at a located event root.
    pub events: u64,
}

/// Everything besides (t, y) that influences future steps (so that save/restore reproduces bits
/// exactly).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SolverState {
    /// Proposed next step (0 = not yet known: estimate at the next `integrate` call).
    pub h: f64,
    /// Counters.
    pub stats: SolverStats,
    /// Controller memory `facold` (Hairer).
    pub facold: f64,
    /// Whether `fsal_f` is the derivative to use at (`fsal_t`, `fsal_y`).
    pub fsal_valid: bool,
    /// Time of the FSAL point.
    pub fsal_t: f64,
    /// State at the FSAL point (the derivative is reused only for exactly this t and y).
    pub fsal_y: Vec<f64>,
    /// Derivative used as the first stage of the next step.
    pub fsal_f: Vec<f64>,
    /// Event function values at the FSAL point (empty when not valid).
    pub g: Vec<f64>,
}

/// Errors of [`Dop853`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SolverError {
    /// The step size needed by the error control fell below `min_step` or the resolution of t.
    #[error("step size too small at t = {t}: h = {h} (below min_step or the resolution of t)")]
    StepTooSmall {
        /// Time of the last accepted point.
        t: f64,
        /// The step size that was refused.
        h: f64,
    },
    /// A state or derivative component became NaN/infinite and smaller steps did not help.
    #[error("non-finite state or derivative (component {component}) in the step from t = {t}")]
    NonFinite {
        /// Time of the last accepted point.
        t: f64,
        /// First offending component.
        component: usize,
    },
    /// `max_steps_per_call` step attempts were made without reaching `t_end`.
    #[error("too many steps in one integrate call; stopped at t = {t}")]
    TooManySteps {
        /// Time of the last accepted point.
        t: f64,
    },
    /// Invalid options or controller parameters.
    #[error("invalid solver options: {0}")]
    InvalidOptions(String),
    /// The system or state dimension differs from the solver's.
    #[error("dimension mismatch: the solver was built for dimension {expected}, got {got}")]
    DimensionMismatch {
        /// Dimension given to [`Dop853::new`].
        expected: usize,
        /// Offending dimension.
        got: usize,
    },
    /// `t` or `t_end` not finite, or `t_end < t` (only forward integration is supported).
    #[error("invalid time interval: t = {t}, t_end = {t_end} (need finite t <= t_end)")]
    InvalidTime {
        /// Start time.
        t: f64,
        /// End time.
        t_end: f64,
    },
    /// A [`SolverState`] that does not fit this solver.
    #[error("invalid solver state: {0}")]
    InvalidState(String),
}

/// Consecutive non-finite trial steps tolerated (each with a 4× smaller step) before
/// [`SolverError::NonFinite`] is returned.
pub const MAX_NONFINITE_RETRIES: u32 = 8;

/// Number of event functions for which [`Dop853::new`] reserves room.
pub const DEFAULT_EVENT_CAPACITY: usize = 64;
