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

use serde::{Deserialize, Serialize};
use std::cell::RefCell;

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

/// Illinois iterations per event function (the bracket usually converges in < 15).
const MAX_ROOT_ITER: usize = 100;

// ------------------------------------------------------------------------------------------
// DOP853 coefficients (Hairer & Wanner; identical to dop853.f / scipy dop853_coefficients.py).
// Stages are numbered 0..=15: 0..=11 the 12 stages of the method, 12 = f(t+h, y_new) (FSAL),
// 13..=15 the extra stages of the dense output.
// ------------------------------------------------------------------------------------------

type Row = &'static [(usize, f64)];

#[allow(clippy::excessive_precision)]
const C: [f64; 16] = [
    0.0,
    0.526001519587677318785587544488e-01,
    0.789002279381515978178381316732e-01,
    0.118350341907227396726757197510,
    0.281649658092772603273242802490,
    0.333333333333333333333333333333,
    0.25,
    0.307692307692307692307692307692,
    0.651282051282051282051282051282,
    0.6,
    0.857142857142857142857142857142,
    1.0,
    1.0,
    0.1,
    0.2,
    0.777777777777777777777777777778,
];

/// Sparse rows of the Butcher matrix (stage s uses A[s]); A[12] is the weight vector b.
#[allow(clippy::excessive_precision)]
const A: [Row; 16] = [
    &[],
    &[(0, 5.26001519587677318785587544488e-2)],
    &[
        (0, 1.97250569845378994544595329183e-2),
        (1, 5.91751709536136983633785987549e-2),
    ],
    &[
        (0, 2.95875854768068491816892993775e-2),
        (2, 8.87627564304205475450678981324e-2),
    ],
    &[
        (0, 2.41365134159266685502369798665e-1),
        (2, -8.84549479328286085344864962717e-1),
        (3, 9.24834003261792003115737966543e-1),
    ],
    &[
        (0, 3.7037037037037037037037037037e-2),
        (3, 1.70828608729473871279604482173e-1),
        (4, 1.25467687566822425016691814123e-1),
    ],
    &[
        (0, 3.7109375e-2),
        (3, 1.70252211019544039314978060272e-1),
        (4, 6.02165389804559606850219397283e-2),
        (5, -1.7578125e-2),
    ],
    &[
        (0, 3.70920001185047927108779319836e-2),
        (3, 1.70383925712239993810214054705e-1),
        (4, 1.07262030446373284651809199168e-1),
        (5, -1.53194377486244017527936158236e-2),
        (6, 8.27378916381402288758473766002e-3),
    ],
    &[
        (0, 6.24110958716075717114429577812e-1),
        (3, -3.36089262944694129406857109825),
        (4, -8.68219346841726006818189891453e-1),
        (5, 2.75920996994467083049415600797e1),
        (6, 2.01540675504778934086186788979e1),
        (7, -4.34898841810699588477366255144e1),
    ],
    &[
        (0, 4.77662536438264365890433908527e-1),
        (3, -2.48811461997166764192642586468),
        (4, -5.90290826836842996371446475743e-1),
        (5, 2.12300514481811942347288949897e1),
        (6, 1.52792336328824235832596922938e1),
        (7, -3.32882109689848629194453265587e1),
        (8, -2.03312017085086261358222928593e-2),
    ],
    &[
        (0, -9.3714243008598732571704021658e-1),
        (3, 5.18637242884406370830023853209),
        (4, 1.09143734899672957818500254654),
        (5, -8.14978701074692612513997267357),
        (6, -1.85200656599969598641566180701e1),
        (7, 2.27394870993505042818970056734e1),
        (8, 2.49360555267965238987089396762),
        (9, -3.0467644718982195003823669022),
    ],
    &[
        (0, 2.27331014751653820792359768449),
        (3, -1.05344954667372501984066689879e1),
        (4, -2.00087205822486249909675718444),
        (5, -1.79589318631187989172765950534e1),
        (6, 2.79488845294199600508499808837e1),
        (7, -2.85899827713502369474065508674),
        (8, -8.87285693353062954433549289258),
        (9, 1.23605671757943030647266201528e1),
        (10, 6.43392746015763530355970484046e-1),
    ],
    &[
        (0, B[0]),
        (5, B[1]),
        (6, B[2]),
        (7, B[3]),
        (8, B[4]),
        (9, B[5]),
        (10, B[6]),
        (11, B[7]),
    ],
    &[
        (0, 5.61675022830479523392909219681e-2),
        (6, 2.53500210216624811088794765333e-1),
        (7, -2.46239037470802489917441475441e-1),
        (8, -1.24191423263816360469010140626e-1),
        (9, 1.5329179827876569731206322685e-1),
        (10, 8.20105229563468988491666602057e-3),
        (11, 7.56789766054569976138603589584e-3),
        (12, -8.298e-3),
    ],
    &[
        (0, 3.18346481635021405060768473261e-2),
        (5, 2.83009096723667755288322961402e-2),
        (6, 5.35419883074385676223797384372e-2),
        (7, -5.49237485713909884646569340306e-2),
        (10, -1.08347328697249322858509316994e-4),
        (11, 3.82571090835658412954920192323e-4),
        (12, -3.40465008687404560802977114492e-4),
        (13, 1.41312443674632500278074618366e-1),
    ],
    &[
        (0, -4.28896301583791923408573538692e-1),
        (5, -4.69762141536116384314449447206),
        (6, 7.68342119606259904184240953878),
        (7, 4.06898981839711007970213554331),
        (8, 3.56727187455281109270669543021e-1),
        (12, -1.39902416515901462129418009734e-3),
        (13, 2.9475147891527723389556272149),
        (14, -9.15095847217987001081870187138),
    ],
];

/// Weights b of stages 0, 5, 6, 7, 8, 9, 10, 11 (all others are zero).
#[allow(clippy::excessive_precision)]
const B: [f64; 8] = [
    5.42937341165687622380535766363e-2,
    4.45031289275240888144113950566,
    1.89151789931450038304281599044,
    -5.8012039600105847814672114227,
    3.1116436695781989440891606237e-1,
    -1.52160949662516078556178806805e-1,
    2.01365400804030348374776537501e-1,
    4.47106157277725905176885569043e-2,
];

/// Weights of the 3rd-order embedded formula (Hairer's bhh1..3, stages 0, 8, 11).
#[allow(clippy::excessive_precision)]
const BHH: [f64; 3] = [
    0.244094488188976377952755905512,
    0.733846688281611857341361741547,
    0.220588235294117647058823529412e-1,
];

/// 5th-order error coefficients for stages 0, 5, .., 11.
#[allow(clippy::excessive_precision)]
const E5: [f64; 8] = [
    0.1312004499419488073250102996e-1,
    -0.1225156446376204440720569753e1,
    -0.4957589496572501915214079952,
    0.1664377182454986536961530415e1,
    -0.3503288487499736816886487290,
    0.3341791187130174790297318841,
    0.8192320648511571246570742613e-1,
    -0.2235530786388629525884427845e-1,
];

/// 3rd-order error coefficients (b − bhh) for stages 0, 5, .., 11.
const E3: [f64; 8] = [
    B[0] - BHH[0],
    B[1],
    B[2],
    B[3],
    B[4] - BHH[1],
    B[5],
    B[6],
    B[7] - BHH[2],
];

/// Dense-output coefficient rows d4..d7 (stages 0, 5..=15).
#[allow(clippy::excessive_precision)]
const D: [Row; 4] = [
    &[
        (0, -0.84289382761090128651353491142e1),
        (5, 0.56671495351937776962531783590),
        (6, -0.30689499459498916912797304727e1),
        (7, 0.23846676565120698287728149680e1),
        (8, 0.21170345824450282767155149946e1),
        (9, -0.87139158377797299206789907490),
        (10, 0.22404374302607882758541771650e1),
        (11, 0.63157877876946881815570249290),
        (12, -0.88990336451333310820698117400e-1),
        (13, 0.18148505520854727256656404962e2),
        (14, -0.91946323924783554000451984436e1),
        (15, -0.44360363875948939664310572000e1),
    ],
    &[
        (0, 0.10427508642579134603413151009e2),
        (5, 0.24228349177525818288430175319e3),
        (6, 0.16520045171727028198505394887e3),
        (7, -0.37454675472269020279518312152e3),
        (8, -0.22113666853125306036270938578e2),
        (9, 0.77334326684722638389603898808e1),
        (10, -0.30674084731089398182061213626e2),
        (11, -0.93321305264302278729567221706e1),
        (12, 0.15697238121770843886131091075e2),
        (13, -0.31139403219565177677282850411e2),
        (14, -0.93529243588444783865713862664e1),
        (15, 0.35816841486394083752465898540e2),
    ],
    &[
        (0, 0.19985053242002433820987653617e2),
        (5, -0.38703730874935176555105901742e3),
        (6, -0.18917813819516756882830838328e3),
        (7, 0.52780815920542364900561016686e3),
        (8, -0.11573902539959630126141871134e2),
        (9, 0.68812326946963000169666922661e1),
        (10, -0.10006050966910838403183860980e1),
        (11, 0.77771377980534432092869265740),
        (12, -0.27782057523535084065932004339e1),
        (13, -0.60196695231264120758267380846e2),
        (14, 0.84320405506677161018159903784e2),
        (15, 0.11992291136182789328035130030e2),
    ],
    &[
        (0, -0.25693933462703749003312586129e2),
        (5, -0.15418974869023643374053993627e3),
        (6, -0.23152937917604549567536039109e3),
        (7, 0.35763911791061412378285349910e3),
        (8, 0.93405324183624310003907691704e2),
        (9, -0.37458323136451633156875139351e2),
        (10, 0.10409964950896230045147246184e3),
        (11, 0.29840293426660503123344363579e2),
        (12, -0.43533456590011143754432175058e2),
        (13, 0.96324553959188282948394950600e2),
        (14, -0.39177261675615439165231486172e2),
        (15, -0.14972683625798562581422125276e3),
    ],
];

// ------------------------------------------------------------------------------------------
// small vector helpers (iterator based: no bounds checks in the loops)
// ------------------------------------------------------------------------------------------

/// `out = y + h·Σ_j a_Sj·k_j` for stage `S` in one pass (the row of A is a compile-time
/// constant, so the inner sum is unrolled; same summation order as Hairer's code).
#[inline(always)]
fn stage_arg<const S: usize>(out: &mut [f64], y: &[f64], h: f64, k: &[Vec<f64>]) {
    let n = out.len();
    let y = &y[..n];
    let row = A[S];
    for i in 0..n {
        let mut acc = 0.0;
        for &(j, a) in row {
            acc += a * k[j][i];
        }
        out[i] = y[i] + h * acc;
    }
}

/// `acc += a·x`.
#[inline(always)]
fn axpy(acc: &mut [f64], a: f64, x: &[f64]) {
    for (s, &xi) in acc.iter_mut().zip(x) {
        *s += a * xi;
    }
}

/// `out = y + h·out`.
#[inline(always)]
fn finish_stage(out: &mut [f64], y: &[f64], h: f64) {
    for (o, &yi) in out.iter_mut().zip(y) {
        *o = yi + h * *o;
    }
}

/// 0 when all entries are finite, NaN otherwise (branch-free, vectorisable).
#[inline(always)]
fn finite_probe(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |s, &x| s + x * 0.0)
}

#[inline]
fn all_finite(v: &[f64]) -> bool {
    finite_probe(v) == 0.0
}

fn first_nonfinite(v: &[f64]) -> Option<usize> {
    v.iter().position(|x| !x.is_finite())
}

fn bits_eq(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

/// Event time tolerance: max(1e-12·(1+|t|), 4 ulp(t)).
#[inline]
fn event_tol(t: f64) -> f64 {
    (1e-12 * (1.0 + t.abs())).max(4.0 * f64::EPSILON * t.abs())
}

/// g_k has a root between an old value `go` and a new value `gn` (strict sign change, or a
/// new exact zero from a nonzero value).
#[inline]
fn crosses(go: f64, gn: f64) -> bool {
    go * gn < 0.0 || (gn == 0.0 && go != 0.0)
}

// ------------------------------------------------------------------------------------------
// dense output
// ------------------------------------------------------------------------------------------

/// Lazily computed part of the dense output of one step.
#[derive(Clone, Debug)]
struct LazyDense {
    /// Whether `cont` belongs to the current step.
    valid: bool,
    /// Extra stages 13, 14, 15.
    kx: [Vec<f64>; 3],
    /// Interpolation coefficients (Hairer's rcont2..rcont8).
    cont: [Vec<f64>; 7],
    /// Stage argument scratch.
    ytmp: Vec<f64>,
    /// RHS evaluations made since the last collection.
    rhs_evals: u64,
}

impl LazyDense {
    fn new(n: usize) -> Self {
        LazyDense {
            valid: false,
            kx: std::array::from_fn(|_| vec![0.0; n]),
            cont: std::array::from_fn(|_| vec![0.0; n]),
            ytmp: vec![0.0; n],
            rhs_evals: 0,
        }
    }
}

/// Type-erased right-hand side used by the lazily computed dense-output stages.
type RhsDyn<'a> = dyn Fn(f64, &[f64], &mut [f64]) + 'a;

/// Dense output of the last accepted step, valid for t in [t_old, t_old + h].
///
/// The 7th-order interpolant needs 3 extra RHS evaluations, made on the first call of
/// [`eval`](Self::eval) / [`eval_component`](Self::eval_component) at a point strictly inside
/// the step (at most once per step); `t_old` and `t_new` return the stored endpoints bit-exactly.
pub struct DenseStep<'a> {
    t_old: f64,
    t_new: f64,
    h: f64,
    y_old: &'a [f64],
    y_new: &'a [f64],
    k: &'a [Vec<f64>; 13],
    lazy: &'a RefCell<LazyDense>,
    rhs: &'a RhsDyn<'a>,
    event: Option<usize>,
}

impl<'a> DenseStep<'a> {
    /// Start of the step.
    pub fn t_old(&self) -> f64 {
        self.t_old
    }
    /// End of the step (bit-exactly `t_end` for the last step of an `integrate` call).
    pub fn t_new(&self) -> f64 {
        self.t_new
    }
    /// Step size used by the method (t_new − t_old up to rounding).
    pub fn h(&self) -> f64 {
        self.h
    }
    /// State at `t_old`.
    pub fn y_old(&self) -> &[f64] {
        self.y_old
    }
    /// State at `t_new` (the new solver state).
    pub fn y_new(&self) -> &[f64] {
        self.y_new
    }
    /// Derivative at `t_old` (first stage of the step).
    pub fn f_old(&self) -> &[f64] {
        &self.k[0]
    }
    /// Derivative f(t_new, y_new) (left limit at an event).
    pub fn f_new(&self) -> &[f64] {
        &self.k[12]
    }
    /// `Some(k)` if the step ends at a located root of event function `k`.
    pub fn event(&self) -> Option<usize> {
        self.event
    }

    /// Compute the extra stages and interpolation coefficients (once per step).
    fn ensure(&self) {
        if self.lazy.borrow().valid {
            return;
        }
        let mut guard = self.lazy.borrow_mut();
        let LazyDense {
            valid,
            kx,
            cont,
            ytmp,
            rhs_evals,
        } = &mut *guard;
        let h = self.h;
        for s in 13..16 {
            let (done, rest) = kx.split_at_mut(s - 13);
            ytmp.fill(0.0);
            for &(j, a) in A[s] {
                let kj: &[f64] = if j < 13 { &self.k[j] } else { &done[j - 13] };
                axpy(ytmp, a, kj);
            }
            finish_stage(ytmp, self.y_old, h);
            (self.rhs)(self.t_old + C[s] * h, ytmp, &mut rest[0]);
        }
        *rhs_evals += 3;
        let [c0, c1, c2, c3, c4, c5, c6] = cont;
        {
            let it = c0
                .iter_mut()
                .zip(c1.iter_mut())
                .zip(c2.iter_mut())
                .zip(self.y_old.iter().zip(self.y_new))
                .zip(self.k[0].iter().zip(&self.k[12]));
            for ((((r0, r1), r2), (&yo, &yn)), (&f0, &f1)) in it {
                let ydiff = yn - yo;
                let bspl = h * f0 - ydiff;
                *r0 = ydiff;
                *r1 = bspl;
                *r2 = ydiff - h * f1 - bspl;
            }
        }
        for (row, c) in D.iter().zip([c3, c4, c5, c6]) {
            c.fill(0.0);
            for &(j, d) in *row {
                let kj: &[f64] = if j < 13 { &self.k[j] } else { &kx[j - 13] };
                axpy(c, d, kj);
            }
            for v in c.iter_mut() {
                *v *= h;
            }
        }
        *valid = true;
    }

    /// All components of the 7th-order interpolant at `t` (extrapolates outside the step).
    /// `out.len()` must equal the dimension.
    pub fn eval(&self, t: f64, out: &mut [f64]) {
        assert_eq!(out.len(), self.y_old.len(), "DenseStep::eval: wrong length");
        if t == self.t_new {
            out.copy_from_slice(self.y_new);
            return;
        }
        if t == self.t_old {
            out.copy_from_slice(self.y_old);
            return;
        }
        self.ensure();
        let lz = self.lazy.borrow();
        let s = (t - self.t_old) / self.h;
        let s1 = 1.0 - s;
        let [c0, c1, c2, c3, c4, c5, c6] = &lz.cont;
        let it = out
            .iter_mut()
            .zip(self.y_old)
            .zip(c0.iter().zip(c1))
            .zip(c2.iter().zip(c3))
            .zip(c4.iter().zip(c5))
            .zip(c6);
        for (((((o, &yo), (&r0, &r1)), (&r2, &r3)), (&r4, &r5)), &r6) in it {
            let par = r3 + s * (r4 + s1 * (r5 + s * r6));
            *o = yo + s * (r0 + s1 * (r1 + s * (r2 + s1 * par)));
        }
    }

    /// Component `i` of the interpolant at `t`.
    pub fn eval_component(&self, i: usize, t: f64) -> f64 {
        if t == self.t_new {
            return self.y_new[i];
        }
        if t == self.t_old {
            return self.y_old[i];
        }
        self.ensure();
        let lz = self.lazy.borrow();
        let s = (t - self.t_old) / self.h;
        let s1 = 1.0 - s;
        let c = &lz.cont;
        let par = c[3][i] + s * (c[4][i] + s1 * (c[5][i] + s * c[6][i]));
        self.y_old[i] + s * (c[0][i] + s1 * (c[1][i] + s * (c[2][i] + s1 * par)))
    }
}

// ------------------------------------------------------------------------------------------
// event location
// ------------------------------------------------------------------------------------------

enum EventScan {
    /// No root in (t_old, t_new].
    None,
    /// The earliest root is within the tolerance of t_new: keep the step.
    AtEnd(usize),
    /// Earliest root strictly inside: retake the step up to `t`.
    Root { t: f64, k: usize },
}

/// Earliest root over all event functions with a sign change in the step, by Illinois on the
/// dense output. `g_best` receives g at the upper end of the best bracket.
#[allow(clippy::too_many_arguments)]
fn scan_events<S: OdeSystem>(
    sys: &S,
    dense: &DenseStep,
    g_old: &[f64],
    g_new: &[f64],
    g_work: &mut [f64],
    g_best: &mut [f64],
    g_probe: &mut [f64],
    ybuf: &mut [f64],
) -> EventScan {
    let t0 = dense.t_old;
    let t1 = dense.t_new;
    let tol = event_tol(t1);
    // (root estimate on the old side, upper bracket end) of the best candidate
    let mut best: Option<(usize, f64, f64)> = None;
    let mut best_b = t1;
    g_best.copy_from_slice(g_new);
    for k in 0..g_old.len() {
        let go = g_old[k];
        if !crosses(go, g_best[k]) {
            continue;
        }
        if g_best[k] == 0.0 {
            // exact root at the current upper end
            if best.is_none() {
                best = Some((k, best_b, best_b));
            }
            continue;
        }
        // Illinois on [t0, best_b]
        g_work.copy_from_slice(g_best);
        let (mut a, mut ga) = (t0, go);
        let (mut b, mut gb) = (best_b, g_best[k]);
        let mut side = 0i8;
        for _ in 0..MAX_ROOT_ITER {
            if b - a <= tol {
                break;
            }
            let mut tm = b - gb * (b - a) / (gb - ga);
            if !(tm > a && tm < b) {
                tm = 0.5 * (a + b);
            }
            dense.eval(tm, ybuf);
            sys.events(tm, ybuf, g_probe);
            let gm = g_probe[k];
            if gm == 0.0 {
                a = tm;
                b = tm;
                g_work.copy_from_slice(g_probe);
                break;
            }
            if gm * go > 0.0 {
                a = tm;
                ga = gm;
                if side == -1 {
                    gb *= 0.5;
                }
                side = -1;
            } else if gm * go < 0.0 {
                b = tm;
                gb = gm;
                g_work.copy_from_slice(g_probe);
                if side == 1 {
                    ga *= 0.5;
                }
                side = 1;
            } else {
                // NaN from the event function: stop refining
                break;
            }
        }
        if b <= t0 + tol {
            // crossed (within tolerance) at t_old already: not an event of this step
            continue;
        }
        if best.is_none() || b < best_b {
            best = Some((k, a, b));
            best_b = b;
            g_best.copy_from_slice(g_work);
        }
    }
    match best {
        None => EventScan::None,
        Some((k, a, _)) => {
            if a >= t1 - tol {
                EventScan::AtEnd(k)
            } else {
                EventScan::Root { t: a.max(t0), k }
            }
        }
    }
}

// ------------------------------------------------------------------------------------------
// the integrator
// ------------------------------------------------------------------------------------------

/// DOP853 integrator with all work arrays (see the module documentation).
pub struct Dop853 {
    n: usize,
    opts: SolverOptions,
    ctrl: ControllerParams,
    /// Proposed next step (0 = unknown).
    h: f64,
    facold: f64,
    stats: SolverStats,
    /// Whether k[0] = f(t_cur, yold) may be reused.
    fsal_valid: bool,
    /// Whether g_old belongs to (t_cur, yold).
    g_valid: bool,
    t_cur: f64,
    /// Stages 0..=11 and f_new (12).
    k: [Vec<f64>; 13],
    /// Current point (step start).
    yold: Vec<f64>,
    /// Trial end point.
    ynew: Vec<f64>,
    /// Stage argument.
    ytmp: Vec<f64>,
    /// Post-event derivative candidate.
    fpost: Vec<f64>,
    /// Dense-output evaluation buffer for root finding.
    ydense: Vec<f64>,
    lazy: RefCell<LazyDense>,
    g_old: Vec<f64>,
    g_new: Vec<f64>,
    g_work: Vec<f64>,
    g_best: Vec<f64>,
    g_probe: Vec<f64>,
}

impl std::fmt::Debug for Dop853 {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Dop853")
            .field("dim", &self.n)
            .field("opts", &self.opts)
            .field("ctrl", &self.ctrl)
            .field("h", &self.h)
            .field("stats", &self.stats)
            .finish_non_exhaustive()
    }
}

impl Dop853 {
    /// New solver for dimension `dim`; validates the options (see [`SolverOptions::validate`]).
    /// Room for [`DEFAULT_EVENT_CAPACITY`] event functions is reserved.
    pub fn new(dim: usize, opts: SolverOptions) -> Result<Self, SolverError> {
        Self::with_events(dim, DEFAULT_EVENT_CAPACITY, opts)
    }

    /// Like [`new`](Self::new), reserving room for `n_events` event functions (an `integrate`
    /// call with more event functions allocates once).
    pub fn with_events(
        dim: usize,
        n_events: usize,
        opts: SolverOptions,
    ) -> Result<Self, SolverError> {
        opts.validate(dim)?;
        let v = || vec![0.0; dim];
        let g = || Vec::with_capacity(n_events);
        Ok(Dop853 {
            n: dim,
            opts,
            ctrl: ControllerParams::default(),
            h: 0.0,
            facold: 1e-4,
            stats: SolverStats::default(),
            fsal_valid: false,
            g_valid: false,
            t_cur: 0.0,
            k: std::array::from_fn(|_| v()),
            yold: v(),
            ynew: v(),
            ytmp: v(),
            fpost: v(),
            ydense: v(),
            lazy: RefCell::new(LazyDense::new(dim)),
            g_old: g(),
            g_new: g(),
            g_work: g(),
            g_best: g(),
            g_probe: g(),
        })
    }

    /// Dimension.
    pub fn dim(&self) -> usize {
        self.n
    }

    /// The options.
    pub fn options(&self) -> &SolverOptions {
        &self.opts
    }

    /// Change the relative tolerance (the step-size history is kept).
    pub fn set_rtol(&mut self, rtol: f64) -> Result<(), SolverError> {
        check_rtol(rtol)?;
        self.opts.rtol = rtol;
        Ok(())
    }

    /// Change the limit of step attempts per [`Dop853::integrate`] call (≥ 1): a call that
    /// needs more returns [`SolverError::TooManySteps`] at its last accepted point.
    pub fn set_max_steps_per_call(&mut self, n: u64) -> Result<(), SolverError> {
        if n == 0 {
            return Err(SolverError::InvalidOptions(
                "max_steps_per_call must be >= 1".into(),
            ));
        }
        self.opts.max_steps_per_call = n;
        Ok(())
    }

    /// Change the largest step size (finite, > 0); the step-size history is kept.
    pub fn set_max_step(&mut self, h: f64) -> Result<(), SolverError> {
        if !(h.is_finite() && h > 0.0) {
            return Err(SolverError::InvalidOptions(format!(
                "max_step = {h} must be finite and > 0"
            )));
        }
        self.opts.max_step = h;
        Ok(())
    }

    /// Controller parameters.
    pub fn controller(&self) -> &ControllerParams {
        &self.ctrl
    }

    /// Replace the controller parameters (validated).
    pub fn set_controller(&mut self, c: ControllerParams) -> Result<(), SolverError> {
        c.validate()?;
        self.ctrl = c;
        Ok(())
    }

    /// Counters.
    pub fn stats(&self) -> &SolverStats {
        &self.stats
    }

    /// Zero the counters.
    pub fn reset_stats(&mut self) {
        self.stats = SolverStats::default();
    }

    /// Proposed size of the next step (0 before the first step or after [`reset`](Self::reset)).
    pub fn next_step(&self) -> f64 {
        self.h
    }

    /// Forget step-size history and the FSAL derivative (call after a discontinuity in f, e.g.
    /// a torque step at a known time). The counters are kept.
    pub fn reset(&mut self) {
        self.h = 0.0;
        self.facold = 1e-4;
        self.fsal_valid = false;
        self.g_valid = false;
        self.lazy.get_mut().valid = false;
    }

    /// Snapshot of everything besides (t, y) that influences future steps.
    pub fn save_state(&self) -> SolverState {
        SolverState {
            h: self.h,
            stats: self.stats.clone(),
            facold: self.facold,
            fsal_valid: self.fsal_valid,
            fsal_t: self.t_cur,
            fsal_y: if self.fsal_valid {
                self.yold.clone()
            } else {
                Vec::new()
            },
            fsal_f: if self.fsal_valid {
                self.k[0].clone()
            } else {
                Vec::new()
            },
            g: if self.fsal_valid && self.g_valid {
                self.g_old.clone()
            } else {
                Vec::new()
            },
        }
    }

    /// Restore a snapshot taken by [`save_state`](Self::save_state) (of this or an identically
    /// configured solver). Calling `integrate` with the same (t, y) as at the snapshot then
    /// reproduces the original continuation bit-exactly.
    pub fn restore_state(&mut self, s: &SolverState) -> Result<(), SolverError> {
        let bad = |m: String| Err(SolverError::InvalidState(m));
        if !(s.h.is_finite() && s.h >= 0.0) {
            return bad(format!("h = {} must be finite and >= 0", s.h));
        }
        if !(s.facold.is_finite() && s.facold > 0.0) {
            return bad(format!("facold = {} must be finite and > 0", s.facold));
        }
        if s.fsal_valid {
            if s.fsal_y.len() != self.n || s.fsal_f.len() != self.n {
                return bad(format!(
                    "FSAL vectors have lengths {}/{}, dimension is {}",
                    s.fsal_y.len(),
                    s.fsal_f.len(),
                    self.n
                ));
            }
            if !s.fsal_t.is_finite() || !all_finite(&s.fsal_y) || !all_finite(&s.fsal_f) {
                return bad("non-finite FSAL data".into());
            }
        }
        self.h = s.h;
        self.facold = s.facold;
        self.stats = s.stats.clone();
        self.fsal_valid = s.fsal_valid;
        self.t_cur = s.fsal_t;
        self.lazy.get_mut().valid = false;
        if s.fsal_valid {
            self.yold.copy_from_slice(&s.fsal_y);
            self.k[0].copy_from_slice(&s.fsal_f);
            self.g_valid = !s.g.is_empty();
            self.g_old.clear();
            self.g_old.extend_from_slice(&s.g);
        } else {
            self.g_valid = false;
        }
        Ok(())
    }

    /// Advance from `*t` to exactly `t_end` (the last step is shortened so that `*t == t_end`
    /// bit-exactly on return), updating `y` in place. After every accepted step `on_step` is
    /// called with the dense output of the step just taken (`eval(t_new)` gives the new state).
    /// On error, `*t` and `y` hold the last accepted point.
    pub fn integrate<S: OdeSystem, F: FnMut(&DenseStep)>(
        &mut self,
        sys: &S,
        t: &mut f64,
        y: &mut [f64],
        t_end: f64,
        mut on_step: F,
    ) -> Result<(), SolverError> {
        let n = self.n;
        if sys.dim() != n {
            return Err(SolverError::DimensionMismatch {
                expected: n,
                got: sys.dim(),
            });
        }
        if y.len() != n {
            return Err(SolverError::DimensionMismatch {
                expected: n,
                got: y.len(),
            });
        }
        let t0 = *t;
        if !(t0.is_finite() && t_end.is_finite() && t_end >= t0) {
            return Err(SolverError::InvalidTime { t: t0, t_end });
        }
        if t_end == t0 {
            return Ok(());
        }
        if let Some(i) = first_nonfinite(y) {
            return Err(SolverError::NonFinite {
                t: t0,
                component: i,
            });
        }
        let n_ev = if self.opts.locate_events {
            sys.n_events()
        } else {
            0
        };
        let rhs_fn = |tt: f64, yy: &[f64], dd: &mut [f64]| sys.rhs(tt, yy, dd);

        // ---- current point, FSAL derivative, event functions
        let same_point = self.fsal_valid && self.t_cur.to_bits() == t0.to_bits() && {
            let yo: &[f64] = &self.yold;
            bits_eq(yo, y)
        };
        if !same_point {
            self.fsal_valid = false;
            self.g_valid = false;
            self.yold.copy_from_slice(y);
            self.t_cur = t0;
            sys.rhs(t0, &self.yold, &mut self.k[0]);
            self.stats.rhs_evals += 1;
            if let Some(i) = first_nonfinite(&self.k[0]) {
                return Err(SolverError::NonFinite {
                    t: t0,
                    component: i,
                });
            }
            self.fsal_valid = true;
        }
        if n_ev == 0 {
            self.g_valid = false;
        } else {
            for g in [
                &mut self.g_new,
                &mut self.g_work,
                &mut self.g_best,
                &mut self.g_probe,
            ] {
                g.resize(n_ev, 0.0);
            }
            if !(self.g_valid && self.g_old.len() == n_ev) {
                self.g_old.resize(n_ev, 0.0);
                sys.events(t0, &self.yold, &mut self.g_old);
                self.g_valid = true;
            }
        }
        if self.h <= 0.0 {
            self.h = match self.opts.initial_step {
                Some(h0) => h0,
                None => self.initial_step_estimate(sys, t0),
            };
        }

        let max_step = self.opts.max_step;
        let min_step = self.opts.min_step;
        let expo1 = 0.125 - 0.2 * self.ctrl.beta;
        let safe = self.ctrl.safe;
        let facc1 = 1.0 / self.ctrl.fac_min;
        let facc2 = 1.0 / self.ctrl.fac_max;

        let mut steps: u64 = 0;
        let mut reject = false;
        let mut nonfinite: u32 = 0;
        // component of the last rejection caused by non-finite values (None: error test)
        let mut last_nonfinite: Option<usize> = None;
        // forced step (event retake): (h, index of the event whose root the step ends at)
        let mut forced: Option<(f64, Option<usize>)> = None;
        // pull-backs of the current step (last stage across a switching surface)
        let mut pullbacks = 0u32;
        // step size to start with after the event step
        let mut cap: Option<f64> = None;

        loop {
            let tc = self.t_cur;
            steps += 1;
            if steps > self.opts.max_steps_per_call {
                return Err(SolverError::TooManySteps { t: tc });
            }
            let remaining = t_end - tc;
            let (h, last, h_ctrl) = match forced {
                Some((hf, _)) => (hf, false, hf),
                None => {
                    let h_ctrl = self.h.min(max_step);
                    if (h_ctrl < min_step || tc + h_ctrl == tc) && h_ctrl < remaining {
                        return Err(match last_nonfinite {
                            // the step was driven down by NaN/Inf, not by the error test
                            Some(component) => SolverError::NonFinite { t: tc, component },
                            None => SolverError::StepTooSmall { t: tc, h: h_ctrl },
                        });
                    }
                    if tc + 1.01 * h_ctrl >= t_end {
                        (remaining, true, h_ctrl)
                    } else {
                        (h_ctrl, false, h_ctrl)
                    }
                }
            };
            let t_new = if last { t_end } else { tc + h };
            self.lazy.get_mut().valid = false;

            let err = self.trial(sys, tc, h);
            let mut bad = !err.is_finite();

            if !bad && err > 1.0 {
                // ---- rejected by the error test
                self.stats.rejected += 1;
                last_nonfinite = None;
                reject = true;
                let fac11 = err.powf(expo1);
                let h_rej = h / facc1.min(fac11 / safe);
                // a kink inside the step? retake up to the (linearly interpolated) root
                let mut retake = None;
                if n_ev > 0 {
                    sys.events(t_new, &self.ynew, &mut self.g_new);
                    let tol = event_tol(t_new);
                    let mut t_root = f64::INFINITY;
                    for (kk, (&go, &gn)) in self.g_old.iter().zip(&self.g_new).enumerate() {
                        if crosses(go, gn) {
                            let r = if gn == 0.0 {
                                t_new
                            } else {
                                tc + h * (go / (go - gn))
                            };
                            if r < t_root && r > tc + tol && r < t_new - tol {
                                t_root = r;
                                retake = Some(kk);
                            }
                        }
                    }
                    if let Some(kk) = retake {
                        forced = Some((t_root - tc, Some(kk)));
                        if cap.is_none() {
                            cap = Some(h_ctrl);
                        }
                    }
                }
                if retake.is_none() && forced.is_some() && pullbacks < 3 {
                    // a retake that ends at a root but fails the error test: usually its last
                    // stage lies across the surface (f discontinuous there); pull back instead
                    let m = self.last_stage_overshoot(sys, t_new, h);
                    if m.0 > 0.0 && m.0 < 0.5 * h {
                        pullbacks += 1;
                        forced = Some((h - m.0, None));
                        continue;
                    }
                }
                if retake.is_none() {
                    forced = None;
                    cap = None;
                    self.h = h_rej;
                }
                continue;
            }
            if !bad {
                sys.rhs(t_new, &self.ynew, &mut self.k[12]);
                self.stats.rhs_evals += 1;
                bad = !all_finite(&self.k[12]);
            }
            if bad {
                // ---- non-finite: retry with a smaller step
                self.stats.rejected += 1;
                nonfinite += 1;
                // the first stage with a non-finite derivative points at the offending
                // component of f (its argument was still finite)
                let component = self.k[1..13]
                    .iter()
                    .find_map(|k| first_nonfinite(k))
                    .or_else(|| first_nonfinite(&self.ynew))
                    .unwrap_or(0);
                last_nonfinite = Some(component);
                if nonfinite > MAX_NONFINITE_RETRIES {
                    return Err(SolverError::NonFinite { t: tc, component });
                }
                reject = true;
                forced = None;
                cap = None;
                self.h = 0.25 * h;
                continue;
            }

            // ---- passed the error test: controller proposal
            let fac11 = err.powf(expo1);
            let fac = (fac11 / self.facold.powf(self.ctrl.beta) / safe)
                .min(facc1)
                .max(facc2);
            let mut h_next = h / fac;
            if reject {
                h_next = h_next.min(h);
            }
            if last && h < h_ctrl {
                // shortened to land on t_end: keep the controller's own step
                h_next = if reject { h_ctrl } else { h_next.max(h_ctrl) };
            }

            // ---- events
            let mut event_k = forced.and_then(|(_, kk)| kk);
            if n_ev > 0 {
                sys.events(t_new, &self.ynew, &mut self.g_new);
                let scan = {
                    let dense = DenseStep {
                        t_old: tc,
                        t_new,
                        h,
                        y_old: &self.yold,
                        y_new: &self.ynew,
                        k: &self.k,
                        lazy: &self.lazy,
                        rhs: &rhs_fn,
                        event: None,
                    };
                    scan_events(
                        sys,
                        &dense,
                        &self.g_old,
                        &self.g_new,
                        &mut self.g_work,
                        &mut self.g_best,
                        &mut self.g_probe,
                        &mut self.ydense,
                    )
                };
                self.stats.rhs_evals += std::mem::take(&mut self.lazy.get_mut().rhs_evals);
                match scan {
                    EventScan::None => {}
                    EventScan::AtEnd(kk) => event_k = Some(kk),
                    EventScan::Root { t: tr, k: kk } => {
                        // discard the trial and retake it up to the root
                        if cap.is_none() {
                            cap = Some(h_next.min(h_ctrl));
                        }
                        forced = Some((tr - tc, Some(kk)));
                        continue;
                    }
                }
                // The last stage (c = 1, argument Y11 still in ytmp) is only 5th-order accurate
                // and may lie across a switching surface that the step ends at (or touches):
                // its weight b11 ≈ 0.045 then feeds the wrong branch of f into y_new, which the
                // error estimate does not see. Pull the step end back by twice the overshoot.
                if pullbacks < 3 {
                    let tol = event_tol(t_new);
                    let (m_max, k_max) = self.last_stage_overshoot(sys, t_new, h);
                    if m_max > 0.0 && m_max < 0.5 * h {
                        if cap.is_none() {
                            cap = Some(h_next.min(h_ctrl));
                        }
                        pullbacks += 1;
                        // a pull-back within the event tolerance still ends "at" the root
                        let flag = if m_max <= tol { Some(k_max) } else { None };
                        forced = Some((h - m_max, flag));
                        continue;
                    }
                }
            }
            if let Some(c) = cap {
                h_next = c;
            }
            if n_ev > 0 && event_k.is_none() {
                // ending within the event tolerance in front of a surface, moving towards it,
                // counts as ending at the root
                let tol = event_tol(t_new);
                event_k = self.g_old.iter().zip(&self.g_new).position(|(&go, &gn)| {
                    let slope = (gn - go) / h;
                    go * gn > 0.0 && slope * go < 0.0 && gn.abs() <= slope.abs() * tol
                });
            }
            h_next = h_next.min(max_step);

            // ---- accept
            self.facold = err.max(1e-4);
            y.copy_from_slice(&self.ynew);
            *t = t_new;
            {
                let dense = DenseStep {
                    t_old: tc,
                    t_new,
                    h,
                    y_old: &self.yold,
                    y_new: &self.ynew,
                    k: &self.k,
                    lazy: &self.lazy,
                    rhs: &rhs_fn,
                    event: event_k,
                };
                on_step(&dense);
            }
            self.stats.rhs_evals += std::mem::take(&mut self.lazy.get_mut().rhs_evals);

            // post-event derivative from the new side of the switching surface
            let mut use_fpost = false;
            let mut use_gpost = false;
            if let Some(kk) = event_k {
                let crossed = n_ev > 0 && self.g_new[kk] * self.g_old[kk] < 0.0;
                if n_ev > 0 && !crossed {
                    let old_sign = self.g_old[kk];
                    // only roundoff-level distances are bridged (τ ≤ 64·tol): a step that ended
                    // visibly short of the surface is refined by the next step instead
                    let mut tau = event_tol(t_new);
                    for _ in 0..4 {
                        for ((o, &yn), &f) in self.ytmp.iter_mut().zip(&self.ynew).zip(&self.k[12])
                        {
                            *o = yn + tau * f;
                        }
                        sys.events(t_new, &self.ytmp, &mut self.g_work);
                        if self.g_work[kk] * old_sign < 0.0 {
                            use_gpost = true;
                            break;
                        }
                        tau *= 4.0;
                    }
                    if use_gpost {
                        // right limit f₊(y*) ≈ 2 f(y* + τf) − f(y* + 2τf) (error O(τ²))
                        sys.rhs(t_new, &self.ytmp, &mut self.fpost);
                        for ((o, &yn), &f) in self.ytmp.iter_mut().zip(&self.ynew).zip(&self.k[12])
                        {
                            *o = yn + 2.0 * tau * f;
                        }
                        sys.rhs(t_new, &self.ytmp, &mut self.ydense);
                        self.stats.rhs_evals += 2;
                        for (fp, &f2) in self.fpost.iter_mut().zip(&self.ydense) {
                            *fp = 2.0 * *fp - f2;
                        }
                        if all_finite(&self.fpost) {
                            // would using the old-side derivative matter in the next step?
                            let rtol = self.opts.rtol;
                            let mut jump: f64 = 0.0;
                            for (((&fp, &f), &yn), &at) in self
                                .fpost
                                .iter()
                                .zip(&self.k[12])
                                .zip(&self.ynew)
                                .zip(&self.opts.atol)
                            {
                                let sk = at + rtol * yn.abs();
                                jump = jump.max((fp - f).abs() / sk);
                            }
                            use_fpost = B[0] * h_next * jump > 1e-3;
                        }
                    }
                }
            }

            std::mem::swap(&mut self.yold, &mut self.ynew);
            self.k.swap(0, 12);
            if use_fpost {
                self.k[0].copy_from_slice(&self.fpost);
            }
            if n_ev > 0 {
                if use_gpost {
                    std::mem::swap(&mut self.g_old, &mut self.g_work);
                } else {
                    std::mem::swap(&mut self.g_old, &mut self.g_new);
                }
            }
            self.t_cur = t_new;
            self.stats.accepted += 1;
            if event_k.is_some() {
                self.stats.events += 1;
            }
            self.h = h_next;
            reject = false;
            nonfinite = 0;
            pullbacks = 0;
            forced = None;
            cap = None;
            if last || sys.stop_requested() {
                return Ok(());
            }
        }
    }

    /// How far (in time) the end of the trial step must be pulled back so that its last stage
    /// argument Y11 (still in `ytmp`) lies on the same side of every switching surface as the
    /// step start: `(2·overshoot/|ġ|, k)` of the worst event function, `(0, 0)` if none crossed.
    /// Needs `g_old` and `g_new` (at the trial end).
    fn last_stage_overshoot<S: OdeSystem>(&mut self, sys: &S, t_new: f64, h: f64) -> (f64, usize) {
        sys.events(t_new, &self.ytmp, &mut self.g_probe);
        let tol = event_tol(t_new);
        let mut m_max = 0.0f64;
        let mut k_max = 0;
        for (kk, ((&go, &gn), &gs)) in self
            .g_old
            .iter()
            .zip(&self.g_new)
            .zip(&self.g_probe)
            .enumerate()
        {
            if crosses(go, gs) {
                let slope = ((gn - go) / h).abs();
                let m = if gs == 0.0 {
                    tol
                } else {
                    2.0 * gs.abs() / slope
                };
                if m > m_max {
                    m_max = m;
                    k_max = kk;
                }
            }
        }
        (m_max, k_max)
    }

    /// One trial step of size `h` from (t, yold): stages 1..=11 into k, the new state into
    /// ynew; returns the error norm (NaN if the new state is not finite).
    #[inline]
    fn trial<S: OdeSystem>(&mut self, sys: &S, t: f64, h: f64) -> f64 {
        // stages 1..=11, each one fused pass with its row of A known at compile time
        macro_rules! stages {
            ($($s:literal)*) => {$(
                let (done, rest) = self.k.split_at_mut($s);
                stage_arg::<$s>(&mut self.ytmp, &self.yold, h, done);
                sys.rhs(t + C[$s] * h, &self.ytmp, &mut rest[0]);
            )*};
        }
        stages!(1 2 3 4 5 6 7 8 9 10 11);
        self.stats.rhs_evals += 11;

        let n = self.n;
        let rtol = self.opts.rtol;
        let y = &self.yold[..n];
        let yn = &mut self.ynew[..n];
        let atol = &self.opts.atol[..n];
        let k = &self.k;
        let (k0, k5, k6, k7) = (&k[0][..n], &k[5][..n], &k[6][..n], &k[7][..n]);
        let (k8, k9, k10, k11) = (&k[8][..n], &k[9][..n], &k[10][..n], &k[11][..n]);
        let mut err5 = 0.0;
        let mut err3 = 0.0;
        let mut probe = 0.0;
        for i in 0..n {
            let (a0, a5, a6, a7) = (k0[i], k5[i], k6[i], k7[i]);
            let (a8, a9, a10, a11) = (k8[i], k9[i], k10[i], k11[i]);
            let inc = B[0] * a0
                + B[1] * a5
                + B[2] * a6
                + B[3] * a7
                + B[4] * a8
                + B[5] * a9
                + B[6] * a10
                + B[7] * a11;
            let ynew = y[i] + h * inc;
            yn[i] = ynew;
            probe += ynew * 0.0;
            let sk = atol[i] + rtol * y[i].abs().max(ynew.abs());
            let e5 = (E5[0] * a0
                + E5[1] * a5
                + E5[2] * a6
                + E5[3] * a7
                + E5[4] * a8
                + E5[5] * a9
                + E5[6] * a10
                + E5[7] * a11)
                / sk;
            let e3 = (E3[0] * a0
                + E3[1] * a5
                + E3[2] * a6
                + E3[3] * a7
                + E3[4] * a8
                + E3[5] * a9
                + E3[6] * a10
                + E3[7] * a11)
                / sk;
            err5 += e5 * e5;
            err3 += e3 * e3;
        }
        let mut deno = err5 + 0.01 * err3;
        if deno <= 0.0 {
            deno = 1.0;
        }
        let err = h.abs() * err5 * (1.0 / (n as f64 * deno)).sqrt();
        if probe == 0.0 {
            err
        } else {
            f64::NAN
        }
    }

    /// Hairer's `hinit` (order 8) from (t, yold) with k[0] = f(t, yold); one RHS evaluation.
    fn initial_step_estimate<S: OdeSystem>(&mut self, sys: &S, t: f64) -> f64 {
        let hmax = self.opts.max_step;
        let rtol = self.opts.rtol;
        let (f0s, rest) = self.k.split_at_mut(1);
        let f0 = &f0s[0];
        let f1 = &mut rest[0];
        let mut dnf = 0.0;
        let mut dny = 0.0;
        for ((&yi, &fi), &at) in self.yold.iter().zip(f0).zip(&self.opts.atol) {
            let sk = at + rtol * yi.abs();
            dnf += (fi / sk) * (fi / sk);
            dny += (yi / sk) * (yi / sk);
        }
        let mut h = if dnf <= 1e-10 || dny <= 1e-10 {
            1e-6
        } else {
            (dny / dnf).sqrt() * 0.01
        };
        h = h.min(hmax);
        for ((o, &yi), &fi) in self.ytmp.iter_mut().zip(&self.yold).zip(f0) {
            *o = yi + h * fi;
        }
        sys.rhs(t + h, &self.ytmp, f1);
        self.stats.rhs_evals += 1;
        let mut der2 = 0.0;
        for (((&a, &b), &yi), &at) in f1.iter().zip(f0).zip(&self.yold).zip(&self.opts.atol) {
            let sk = at + rtol * yi.abs();
            der2 += ((a - b) / sk) * ((a - b) / sk);
        }
        let der2 = der2.sqrt() / h;
        let der12 = der2.abs().max(dnf.sqrt());
        let h1 = if der12 <= 1e-15 {
            (h * 1e-3).max(1e-6)
        } else {
            (0.01 / der12).powf(1.0 / 8.0)
        };
        let h = (100.0 * h).min(h1).min(hmax);
        if h.is_finite() && h > 0.0 {
            h
        } else {
            1e-6f64.min(hmax)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    const W1K: f64 = 2.0 * PI * 1000.0;

    /// x'' = −ω² x as y = [x, v].
    struct Osc {
        w: f64,
    }
    impl OdeSystem for Osc {
        fn dim(&self) -> usize {
            2
        }
        fn rhs(&self, _t: f64, y: &[f64], d: &mut [f64]) {
            d[0] = y[1];
            d[1] = -self.w * self.w * y[0];
        }
    }

    /// Error of the oscillator state against x = cos ωt (v scaled by 1/ω).
    fn osc_err(w: f64, t: f64, y: &[f64]) -> f64 {
        (y[0] - (w * t).cos())
            .abs()
            .max((y[1] + w * (w * t).sin()).abs() / w)
    }

    fn osc_opts(w: f64, rtol: f64) -> SolverOptions {
        SolverOptions {
            rtol,
            atol: vec![rtol, rtol * w],
            max_step: 1.0,
            min_step: 0.0,
            initial_step: None,
            max_steps_per_call: 10_000_000,
            locate_events: false,
        }
    }

    /// Options that make every step exactly `h` (the error test always passes).
    fn fixed_opts(dim: usize, h: f64) -> SolverOptions {
        SolverOptions {
            rtol: 1e3,
            atol: vec![1e3; dim],
            max_step: h,
            min_step: 0.0,
            initial_step: Some(h),
            max_steps_per_call: 10_000_000,
            locate_events: false,
        }
    }

    fn run_osc(w: f64, o: SolverOptions, tend: f64) -> ([f64; 2], Dop853) {
        let mut s = Dop853::new(2, o).unwrap();
        let mut t = 0.0;
        let mut y = [1.0, 0.0];
        s.integrate(&Osc { w }, &mut t, &mut y, tend, |_| {})
            .unwrap();
        assert_eq!(t, tend);
        (y, s)
    }

    #[test]
    fn solver_is_send() {
        fn assert_send<T: Send>() {}
        assert_send::<Dop853>();
        assert_send::<SolverState>();
    }

    #[test]
    fn coefficients_are_consistent() {
        // row sums of A equal the nodes c (stages 1..=15; row 12 is b with c = 1)
        for s in 1..16 {
            let sum: f64 = A[s].iter().map(|&(_, a)| a).sum();
            assert!((sum - C[s]).abs() < 1e-14, "row {s}: {sum} vs {}", C[s]);
            assert!(A[s].iter().all(|&(j, _)| j < s), "row {s} is not explicit");
        }
        let sb: f64 = B.iter().sum();
        assert!((sb - 1.0).abs() < 1e-14);
        // both embedded formulas are consistent: the error weights sum to 0
        let s5: f64 = E5.iter().sum();
        let s3: f64 = E3.iter().sum();
        assert!(s5.abs() < 1e-14 && s3.abs() < 1e-14, "{s5} {s3}");
    }

    /// Test 1: global error over 10 periods is proportional to rtol. An error-per-step
    /// controller gives a global error that grows linearly with the number of periods; DOP853
    /// keeps it at ≈ 1·rtol per period here, so 10 periods must stay below 20·rtol and above
    /// 0.1·rtol (tolerance proportionality), and tighten by > 100× per 1000× in rtol.
    #[test]
    fn oscillator_accuracy_scales_with_rtol() {
        let mut prev = f64::INFINITY;
        for rtol in [1e-6, 1e-9, 1e-12] {
            let (y, s) = run_osc(W1K, osc_opts(W1K, rtol), 0.01);
            let e = osc_err(W1K, 0.01, &y);
            assert!(e <= 20.0 * rtol, "rtol {rtol:e}: error {e:e}");
            assert!(
                e >= 0.1 * rtol,
                "rtol {rtol:e}: error {e:e} suspiciously small"
            );
            assert!(
                e < prev / 100.0,
                "rtol {rtol:e}: {e:e} vs previous {prev:e}"
            );
            assert!(s.stats().accepted > 10);
            prev = e;
        }
    }

    /// Test 2: with fixed steps the global error of an 8th-order method falls by 2^8 per
    /// halving of h.
    #[test]
    fn fixed_step_convergence_order_is_8() {
        let tend = 0.01;
        let err = |n: u32| {
            let (y, s) = run_osc(W1K, fixed_opts(2, tend / n as f64), tend);
            assert_eq!(s.stats().accepted, n as u64);
            assert_eq!(s.stats().rejected, 0);
            osc_err(W1K, tend, &y)
        };
        let (e1, e2, e3) = (err(50), err(100), err(200));
        for (a, b) in [(e1, e2), (e2, e3)] {
            let p = (a / b).log2();
            assert!(
                (7.5..=8.5).contains(&p),
                "observed order {p} ({a:e} -> {b:e})"
            );
        }
    }

    /// Test 3a: the 7th-order interpolant has local error O(h^8): from exact data, the worst
    /// interior error of one step falls by 2^8 when h halves.
    #[test]
    fn dense_output_local_order_is_8() {
        let dense_err = |h: f64| {
            let mut s = Dop853::new(2, fixed_opts(2, h)).unwrap();
            let (mut t, mut y) = (0.0, [1.0, 0.0]);
            let mut worst: f64 = 0.0;
            let mut calls = 0;
            s.integrate(&Osc { w: W1K }, &mut t, &mut y, h, |d| {
                calls += 1;
                let mut o = [0.0; 2];
                for th in [0.1, 0.25, 0.5, 0.75, 0.9] {
                    let tt = d.t_old() + th * d.h();
                    d.eval(tt, &mut o);
                    worst = worst.max(osc_err(W1K, tt, &o));
                    assert_eq!(o[1], d.eval_component(1, tt));
                }
            })
            .unwrap();
            assert_eq!(calls, 1);
            worst
        };
        let (e1, e2, e3) = (dense_err(1e-4), dense_err(5e-5), dense_err(2.5e-5));
        for (a, b) in [(e1, e2), (e2, e3)] {
            let p = (a / b).log2();
            assert!(
                (7.5..=8.5).contains(&p),
                "dense local order {p} ({a:e} -> {b:e})"
            );
        }
    }

    /// Test 3b: at 100 interior points of adaptive steps the interpolant matches the analytic
    /// solution to the level of the step errors (the global error there, ≤ 20·rtol as in test 1),
    /// and reproduces the step endpoints exactly.
    #[test]
    fn dense_output_matches_analytic_and_endpoints() {
        let rtol = 1e-9;
        let mut s = Dop853::new(2, osc_opts(W1K, rtol)).unwrap();
        let (mut t, mut y) = (0.0, [1.0, 0.0]);
        let mut worst: f64 = 0.0;
        let mut worst_end: f64 = 0.0;
        let mut npts = 0;
        let mut prev_new: Option<[f64; 2]> = None;
        s.integrate(&Osc { w: W1K }, &mut t, &mut y, 0.01, |d| {
            let mut o = [0.0; 2];
            // endpoints: bit-exact
            d.eval(d.t_old(), &mut o);
            assert_eq!(o, [d.y_old()[0], d.y_old()[1]]);
            if let Some(p) = prev_new {
                assert_eq!(o, p, "y_old is not the previous y_new");
            }
            d.eval(d.t_new(), &mut o);
            assert_eq!(o, [d.y_new()[0], d.y_new()[1]]);
            prev_new = Some(o);
            worst_end = worst_end.max(osc_err(W1K, d.t_new(), &o));
            // the polynomial itself meets the endpoints (value and slope): at ε = 1e-7·h from
            // an end it equals y ± ε·f up to O(ε²) and rounding
            let eps = 1e-7 * d.h();
            let scale = [1.0, W1K];
            d.eval(d.t_new() - eps, &mut o);
            for i in 0..2 {
                let lin = d.y_new()[i] - eps * d.f_new()[i];
                assert!(
                    (o[i] - lin).abs() <= 1e-14 * scale[i],
                    "end {i}: {}",
                    o[i] - lin
                );
            }
            d.eval(d.t_old() + eps, &mut o);
            for i in 0..2 {
                let lin = d.y_old()[i] + eps * d.f_old()[i];
                assert!(
                    (o[i] - lin).abs() <= 1e-14 * scale[i],
                    "start {i}: {}",
                    o[i] - lin
                );
            }
            if npts < 100 {
                let th = (0.137 + 0.618_034 * npts as f64).fract().clamp(0.05, 0.95);
                let tt = d.t_old() + th * d.h();
                d.eval(tt, &mut o);
                worst = worst.max(osc_err(W1K, tt, &o));
                npts += 1;
            }
        })
        .unwrap();
        assert_eq!(npts, 100, "need at least 100 steps");
        assert!(worst <= 20.0 * rtol, "dense error {worst:e}");
        assert!(
            worst <= 2.0 * worst_end,
            "{worst:e} vs endpoint errors {worst_end:e}"
        );
    }

    /// Duffing oscillator with forcing (explicitly time dependent, nonlinear).
    struct Duffing;
    impl OdeSystem for Duffing {
        fn dim(&self) -> usize {
            2
        }
        fn rhs(&self, t: f64, y: &[f64], d: &mut [f64]) {
            let w = 2.0 * PI * 50.0;
            d[0] = y[1];
            d[1] =
                -0.1 * w * y[1] - w * w * (y[0] + y[0] * y[0] * y[0]) + w * w * (1.3 * w * t).cos();
        }
    }

    fn duffing_opts() -> SolverOptions {
        SolverOptions {
            rtol: 1e-10,
            atol: vec![1e-12, 1e-10],
            max_step: 1e-3,
            min_step: 1e-14,
            initial_step: None,
            max_steps_per_call: 100_000,
            locate_events: false,
        }
    }

    /// Test 4: landing on t_end bit-exactly, determinism, and save/restore reproducibility.
    #[test]
    fn landing_determinism_and_save_restore() {
        let run = || {
            let mut s = Dop853::new(2, duffing_opts()).unwrap();
            let (mut t, mut y) = (0.0, [0.1, 0.0]);
            let mut times = Vec::new();
            s.integrate(&Duffing, &mut t, &mut y, 0.1234567, |d| {
                times.push(d.t_new())
            })
            .unwrap();
            assert_eq!(t, 0.1234567);
            assert_eq!(*times.last().unwrap(), 0.1234567);
            let (t1, y1, st) = (t, y, s.save_state());
            s.integrate(&Duffing, &mut t, &mut y, 0.2, |d| times.push(d.t_new()))
                .unwrap();
            assert_eq!(t, 0.2);
            assert!(times.windows(2).all(|w| w[1] > w[0]));
            (y, s.stats().clone(), times, t1, y1, st, s)
        };
        let (ya, sta, ta, t1, y1, st, mut sa) = run();
        let (yb, stb, tb, ..) = run();
        assert_eq!(ya.map(f64::to_bits), yb.map(f64::to_bits));
        assert_eq!(sta, stb);
        assert_eq!(ta, tb);

        // a fresh solver restored from the snapshot continues bit-identically
        let mut sc = Dop853::new(2, duffing_opts()).unwrap();
        sc.restore_state(&st).unwrap();
        let (mut t, mut y) = (t1, y1);
        sc.integrate(&Duffing, &mut t, &mut y, 0.2, |_| {}).unwrap();
        assert_eq!(y.map(f64::to_bits), ya.map(f64::to_bits));
        assert_eq!(sc.stats(), &sta);
        // ... and so does rewinding the original solver (serialised round trip)
        let st2: SolverState = toml::from_str(&toml::to_string(&st).unwrap()).unwrap();
        sa.restore_state(&st2).unwrap();
        let (mut t, mut y) = (t1, y1);
        sa.integrate(&Duffing, &mut t, &mut y, 0.2, |_| {}).unwrap();
        assert_eq!(y.map(f64::to_bits), ya.map(f64::to_bits));

        // the two-call result agrees with a single call to the tolerance level
        let mut s1 = Dop853::new(2, duffing_opts()).unwrap();
        let (mut t, mut y) = (0.0, [0.1, 0.0]);
        s1.integrate(&Duffing, &mut t, &mut y, 0.2, |_| {}).unwrap();
        assert_eq!(t, 0.2);
        assert!((y[0] - ya[0]).abs() < 1e-7 && (y[1] - ya[1]).abs() < 1e-4 * 2.0 * PI * 50.0);
    }

    /// Landing is exact even where t + (t_end − t) rounds away from t_end (0.3 → 0.9).
    #[test]
    fn landing_is_exact_when_the_difference_rounds() {
        assert_ne!(0.3 + (0.9 - 0.3), 0.9);
        let mut s = Dop853::new(2, fixed_opts(2, 1.0)).unwrap();
        let (mut t, mut y) = (0.3, [1.0, 0.0]);
        let mut ends = Vec::new();
        s.integrate(&Osc { w: 1.0 }, &mut t, &mut y, 0.9, |d| {
            ends.push(d.t_new())
        })
        .unwrap();
        assert_eq!(s.stats().accepted, 1);
        assert_eq!(t.to_bits(), 0.9f64.to_bits());
        assert_eq!(ends, vec![0.9]);
    }

    /// Many short calls (a 1e-5 s communication grid) land exactly and do not slow the
    /// controller down: the step proposal survives the shortened landing steps.
    #[test]
    fn communication_grid_landing_keeps_step_size() {
        let mut s = Dop853::new(2, osc_opts(W1K, 1e-9)).unwrap();
        let (mut t, mut y) = (0.0, [1.0, 0.0]);
        for i in 1..=1000 {
            let te = i as f64 * 1e-5;
            s.integrate(&Osc { w: W1K }, &mut t, &mut y, te, |_| {})
                .unwrap();
            assert_eq!(t.to_bits(), te.to_bits());
        }
        assert!(osc_err(W1K, t, &y) <= 20.0 * 1e-9);
        // one free run needs ≈ 133 steps; the grid forces ≥ 1000 but must not need many more
        assert!(s.stats().accepted <= 1300, "{:?}", s.stats());
        // FSAL across calls: no re-evaluation of f at the call boundaries
        let st = s.stats();
        assert_eq!(st.rhs_evals, 2 + 12 * st.accepted + 11 * st.rejected);
    }

    /// Tiny intervals between communication points (e.g. from an event-driven master) do not
    /// reset the step size: the controller's step survives a shortened landing step.
    #[test]
    fn sliver_intervals_do_not_shrink_the_step() {
        let mut s = Dop853::new(2, osc_opts(W1K, 1e-9)).unwrap();
        let (mut t, mut y) = (0.0, [1.0, 0.0]);
        for i in 1..=100 {
            let te = i as f64 * 1e-4;
            s.integrate(&Osc { w: W1K }, &mut t, &mut y, te - 1e-10, |_| {})
                .unwrap();
            s.integrate(&Osc { w: W1K }, &mut t, &mut y, te, |_| {})
                .unwrap();
            assert_eq!(t, te);
        }
        assert!(osc_err(W1K, t, &y) <= 20.0 * 1e-9);
        // ≈ 133 steps without the slivers + 1 per sliver + ≤ 1 per call for the remainder
        assert!(s.stats().accepted <= 133 + 2 * 100 + 10, "{:?}", s.stats());
    }

    /// Smooth event function (g = x − 0.3 on the oscillator, no effect on f): the located
    /// times match the analytic crossings cos ωt = 0.3, and each event costs few extra steps.
    #[test]
    fn smooth_event_function_is_located_accurately() {
        struct OscEv;
        impl OdeSystem for OscEv {
            fn dim(&self) -> usize {
                2
            }
            fn rhs(&self, t: f64, y: &[f64], d: &mut [f64]) {
                Osc { w: W1K }.rhs(t, y, d)
            }
            fn n_events(&self) -> usize {
                1
            }
            fn events(&self, _t: f64, y: &[f64], g: &mut [f64]) {
                g[0] = y[0] - 0.3;
            }
        }
        let mut o = osc_opts(W1K, 1e-11);
        o.locate_events = true;
        let mut s = Dop853::new(2, o).unwrap();
        let (mut t, mut y) = (0.0, [1.0, 0.0]);
        let mut flags = Vec::new();
        s.integrate(&OscEv, &mut t, &mut y, 0.01, |d| {
            if d.event().is_some() {
                flags.push(d.t_new());
            }
        })
        .unwrap();
        // cos ωt = 0.3 at ωt = ±acos(0.3) + 2πn
        let a = 0.3f64.acos();
        let mut an = Vec::new();
        for n in 0..10 {
            let base = 2.0 * PI * n as f64;
            an.push((base + a) / W1K);
            an.push((base + 2.0 * PI - a) / W1K);
        }
        assert_eq!(flags.len(), an.len(), "{flags:?}");
        for (f, e) in flags.iter().zip(&an) {
            assert!((f - e).abs() <= 1e-12, "event at {f} vs analytic {e}");
        }
        let (_, plain) = run_osc(W1K, osc_opts(W1K, 1e-11), 0.01);
        assert!(
            s.stats().accepted <= plain.stats().accepted + 2 * an.len() as u64,
            "{:?} vs {:?}",
            s.stats(),
            plain.stats()
        );
        assert!(osc_err(W1K, 0.01, &y) <= 20.0 * 1e-11);
    }

    /// FSAL: 12 RHS evaluations per accepted step, 11 per rejected one, + 2 at the start
    /// (f(t0, y0) and the initial-step estimate); +3 per step whose interior is sampled.
    #[test]
    fn rhs_evaluation_count() {
        let (_, s) = run_osc(W1K, osc_opts(W1K, 1e-8), 0.01);
        let st = s.stats();
        assert_eq!(st.rhs_evals, 2 + 12 * st.accepted + 11 * st.rejected);

        let mut s = Dop853::new(2, osc_opts(W1K, 1e-8)).unwrap();
        let (mut t, mut y) = (0.0, [1.0, 0.0]);
        let mut o = [0.0; 2];
        s.integrate(&Osc { w: W1K }, &mut t, &mut y, 0.01, |d| {
            d.eval(0.5 * (d.t_old() + d.t_new()), &mut o);
            d.eval(0.3 * d.t_old() + 0.7 * d.t_new(), &mut o);
        })
        .unwrap();
        let st = s.stats();
        assert_eq!(st.rhs_evals, 2 + 15 * st.accepted + 11 * st.rejected);
    }

    /// x'' = −ω² κ(x) − c·v·[|x| > b] with the dead zone κ (0 inside |x| ≤ b), events x ∓ b.
    struct DeadZone {
        w: f64,
        b: f64,
        c: f64,
    }
    impl OdeSystem for DeadZone {
        fn dim(&self) -> usize {
            2
        }
        fn rhs(&self, _t: f64, y: &[f64], d: &mut [f64]) {
            let x = y[0];
            let (kap, contact) = if x > self.b {
                (x - self.b, true)
            } else if x < -self.b {
                (x + self.b, true)
            } else {
                (0.0, false)
            };
            d[0] = y[1];
            d[1] = -self.w * self.w * kap - if contact { self.c * y[1] } else { 0.0 };
        }
        fn n_events(&self) -> usize {
            2
        }
        fn events(&self, _t: f64, y: &[f64], g: &mut [f64]) {
            g[0] = y[0] - self.b;
            g[1] = y[0] + self.b;
        }
    }
    impl DeadZone {
        fn energy(&self, y: &[f64]) -> f64 {
            let x = y[0];
            let kap = if x > self.b {
                x - self.b
            } else if x < -self.b {
                x + self.b
            } else {
                0.0
            };
            0.5 * y[1] * y[1] + 0.5 * self.w * self.w * kap * kap
        }
        /// Analytic crossing times of |x| = b up to `tend`, starting at x = 0 with v0 > 0.
        fn crossings(&self, v0: f64, tend: f64) -> Vec<f64> {
            let zeta = self.c / (2.0 * self.w);
            let wd = self.w * (1.0 - zeta * zeta).sqrt();
            let r = (-zeta * self.w * PI / wd).exp();
            let mut v = v0;
            let mut t = self.b / v0;
            let mut out = Vec::new();
            while t < tend {
                out.push(t);
                t += PI / wd; // contact arc
                v *= r;
                if t < tend {
                    out.push(t);
                }
                t += 2.0 * self.b / v; // flight across the gap
            }
            out
        }
    }

    fn dz_opts(rtol: f64, events: bool) -> SolverOptions {
        SolverOptions {
            rtol,
            atol: vec![rtol * 1e-4, rtol * 0.1],
            max_step: 5e-5,
            min_step: 0.0,
            initial_step: None,
            max_steps_per_call: 1_000_000,
            locate_events: events,
        }
    }

    /// Run the dead-zone system; returns final state, solver and the event-flagged step ends,
    /// keeping only the last of each cluster of flags closer than 1e-6 s (refinements).
    fn run_dz(
        sys: &DeadZone,
        v0: f64,
        rtol: f64,
        events: bool,
        tend: f64,
    ) -> ([f64; 2], Dop853, Vec<f64>) {
        let mut s = Dop853::new(2, dz_opts(rtol, events)).unwrap();
        let (mut t, mut y) = (0.0, [0.0, v0]);
        let mut flags: Vec<f64> = Vec::new();
        s.integrate(sys, &mut t, &mut y, tend, |d| {
            if d.event().is_some() {
                if let Some(l) = flags.last_mut() {
                    if d.t_new() - *l < 1e-6 {
                        *l = d.t_new();
                        return;
                    }
                }
                flags.push(d.t_new());
            }
        })
        .unwrap();
        assert_eq!(t, tend);
        (y, s, flags)
    }

    /// Test 5a: dead zone without damping (f continuous, kinks at |x| = b). The energy is
    /// conserved analytically; with event location the steps end at the kinks and the error is
    /// at the tolerance level, without it the kinked steps pass the error test with
    /// O(h·ω²·δ) errors. The located event times match the analytic ones (free flight: x linear
    /// in t inside the gap) to 1e-10.
    #[test]
    fn dead_zone_events_energy_and_times() {
        // generic parameters, and a case whose crossings fall exactly on max_step multiples
        for (b, v0) in [(1.13e-4, 0.0937), (1e-4, 0.1)] {
            let sys = DeadZone { w: W1K, b, c: 0.0 };
            let e0 = 0.5 * v0 * v0;
            let tend = 0.01;
            let an = sys.crossings(v0, tend);
            assert!(an.len() >= 6);
            let rtol = 1e-10;
            let (y_ev, s_ev, flags) = run_dz(&sys, v0, rtol, true, tend);
            let (y_no, s_no, _) = run_dz(&sys, v0, rtol, false, tend);
            let de_ev = (sys.energy(&y_ev) - e0).abs() / e0;
            let de_no = (sys.energy(&y_no) - e0).abs() / e0;
            assert!(de_ev < 1e3 * rtol, "energy error with events {de_ev:e}");
            assert!(de_ev * 30.0 < de_no, "with {de_ev:e} vs without {de_no:e}");
            assert_eq!(flags.len(), an.len(), "{flags:?} vs {an:?}");
            for (f, a) in flags.iter().zip(&an) {
                assert!((f - a).abs() <= 1e-10, "event at {f} vs analytic {a}");
            }
            assert!(s_ev.stats().events as usize >= an.len());
            assert_eq!(s_no.stats().events, 0);
        }
    }

    /// Test 5b: contact-only damping makes f discontinuous at the contact changes. Event
    /// location (with the post-event derivative from the new side) still matches the analytic
    /// crossing times and needs far fewer rejected steps than stepping blindly over the jumps.
    #[test]
    fn dead_zone_with_contact_damping_events() {
        let sys = DeadZone {
            w: W1K,
            b: 1.13e-4,
            c: 0.1 * W1K,
        };
        let v0 = 0.0937;
        let tend = 0.01;
        let an = sys.crossings(v0, tend);
        assert!(an.len() >= 4);
        for rtol in [1e-7, 1e-10] {
            let (_, s_ev, flags) = run_dz(&sys, v0, rtol, true, tend);
            let (_, s_no, _) = run_dz(&sys, v0, rtol, false, tend);
            assert_eq!(flags.len(), an.len(), "{flags:?} vs {an:?}");
            for (f, a) in flags.iter().zip(&an) {
                assert!(
                    (f - a).abs() <= 1e-10,
                    "rtol {rtol:e}: event at {f} vs analytic {a}"
                );
            }
            assert!(
                2 * s_ev.stats().rejected < s_no.stats().rejected,
                "{:?} vs {:?}",
                s_ev.stats(),
                s_no.stats()
            );
        }
    }

    /// Events do not disturb the landing on t_end, also across many short calls, and are
    /// deterministic (including save/restore with event state).
    #[test]
    fn events_with_short_calls_land_exactly() {
        let sys = DeadZone {
            w: W1K,
            b: 1.13e-4,
            c: 0.1 * W1K,
        };
        let run = |split: u32| {
            let mut s = Dop853::new(2, dz_opts(1e-9, true)).unwrap();
            let (mut t, mut y) = (0.0, [0.0, 0.0937]);
            let mut flags = Vec::new();
            for i in 1..=split {
                let te = 0.006 * i as f64 / split as f64;
                s.integrate(&sys, &mut t, &mut y, te, |d| {
                    if d.event().is_some() {
                        flags.push(d.t_new());
                    }
                })
                .unwrap();
                assert_eq!(t.to_bits(), te.to_bits());
            }
            (y, flags, s)
        };
        let (y1, f1, _) = run(1);
        let (y2, f2, _) = run(600);
        let (y3, f3, _) = run(600);
        assert_eq!(y2.map(f64::to_bits), y3.map(f64::to_bits));
        assert_eq!(f2, f3);
        assert!((y1[0] - y2[0]).abs() < 1e-12 && (y1[1] - y2[1]).abs() < 1e-8);
        let an = sys.crossings(0.0937, 0.006);
        for a in an {
            assert!(f1.iter().any(|f| (f - a).abs() < 1e-10));
            assert!(f2.iter().any(|f| (f - a).abs() < 1e-10));
        }
    }

    /// Oscillator whose RHS returns NaN for t > t_bad.
    struct NanAfter {
        t_bad: f64,
    }
    impl OdeSystem for NanAfter {
        fn dim(&self) -> usize {
            2
        }
        fn rhs(&self, t: f64, y: &[f64], d: &mut [f64]) {
            Osc { w: W1K }.rhs(t, y, d);
            if t > self.t_bad {
                d[1] = f64::NAN;
            }
        }
    }

    /// Test 6a: NaN from the RHS yields an error and leaves (t, y) at the last accepted point.
    #[test]
    fn nan_rhs_is_an_error_and_keeps_last_accepted_point() {
        for min_step in [0.0, 1e-9] {
            let mut o = osc_opts(W1K, 1e-9);
            o.min_step = min_step;
            let mut s = Dop853::new(2, o).unwrap();
            let (mut t, mut y) = (0.0, [1.0, 0.0]);
            let mut last = (0.0, [1.0, 0.0]);
            let r = s.integrate(&NanAfter { t_bad: 0.004 }, &mut t, &mut y, 0.01, |d| {
                last = (d.t_new(), [d.y_new()[0], d.y_new()[1]]);
            });
            match r {
                Err(SolverError::NonFinite { t: te, component }) => {
                    assert_eq!(te, t);
                    assert_eq!(component, 1);
                }
                other => panic!("unexpected {other:?}"),
            }
            assert!(t <= 0.004 && t > 0.0039, "t = {t}");
            assert_eq!(t, last.0);
            assert_eq!(y, last.1);
            assert!(y.iter().all(|v| v.is_finite()));
            assert!(osc_err(W1K, t, &y) < 1e-7);
        }
        // non-finite initial state or initial derivative
        let mut s = Dop853::new(2, osc_opts(W1K, 1e-9)).unwrap();
        let (mut t, mut y) = (0.0, [f64::NAN, 0.0]);
        let r = s.integrate(&Osc { w: W1K }, &mut t, &mut y, 1.0, |_| {});
        assert_eq!(
            r,
            Err(SolverError::NonFinite {
                t: 0.0,
                component: 0
            })
        );
        let (mut t, mut y) = (0.005, [1.0, 0.0]);
        let r = s.integrate(&NanAfter { t_bad: 0.004 }, &mut t, &mut y, 1.0, |_| {});
        assert_eq!(
            r,
            Err(SolverError::NonFinite {
                t: 0.005,
                component: 1
            })
        );
        assert_eq!((t, y), (0.005, [1.0, 0.0]));
    }

    /// Test 6b: invalid options and arguments are refused.
    #[test]
    fn invalid_options_are_refused() {
        let good = osc_opts(W1K, 1e-8);
        assert!(Dop853::new(2, good.clone()).is_ok());
        let mut bad = Vec::new();
        for rtol in [0.0, -1e-6, f64::NAN, f64::INFINITY] {
            bad.push(SolverOptions {
                rtol,
                ..good.clone()
            });
        }
        for atol in [
            vec![1e-8],
            vec![1e-8, 0.0],
            vec![1e-8, f64::NAN],
            vec![-1.0, 1.0],
        ] {
            bad.push(SolverOptions {
                atol,
                ..good.clone()
            });
        }
        for max_step in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            bad.push(SolverOptions {
                max_step,
                ..good.clone()
            });
        }
        for min_step in [-1e-9, 2.0, f64::NAN] {
            bad.push(SolverOptions {
                min_step,
                ..good.clone()
            });
        }
        for h0 in [0.0, -1e-6, f64::NAN] {
            bad.push(SolverOptions {
                initial_step: Some(h0),
                ..good.clone()
            });
        }
        bad.push(SolverOptions {
            max_steps_per_call: 0,
            ..good.clone()
        });
        for o in bad {
            assert!(
                matches!(
                    Dop853::new(2, o.clone()),
                    Err(SolverError::InvalidOptions(_))
                ),
                "accepted {o:?}"
            );
        }
        assert!(matches!(
            Dop853::new(
                0,
                SolverOptions {
                    atol: vec![],
                    ..good.clone()
                }
            ),
            Err(SolverError::InvalidOptions(_))
        ));

        let mut s = Dop853::new(2, good.clone()).unwrap();
        assert!(s.set_rtol(-1.0).is_err());
        assert!(s.set_rtol(1e-10).is_ok());
        assert_eq!(s.options().rtol, 1e-10);
        assert!(s
            .set_controller(ControllerParams {
                safe: 1.5,
                ..Default::default()
            })
            .is_err());
        let (mut t, mut y) = (0.0, [1.0, 0.0]);
        assert!(matches!(
            s.integrate(&Osc { w: W1K }, &mut t, &mut y, -1.0, |_| {}),
            Err(SolverError::InvalidTime { .. })
        ));
        let mut y3 = [1.0, 0.0, 0.0];
        assert!(matches!(
            s.integrate(&Osc { w: W1K }, &mut t, &mut y3, 1.0, |_| {}),
            Err(SolverError::DimensionMismatch { .. })
        ));
        let mut st = s.save_state();
        st.fsal_valid = true;
        st.fsal_y = vec![0.0; 3];
        assert!(matches!(
            s.restore_state(&st),
            Err(SolverError::InvalidState(_))
        ));
        // t_end == t is a no-op
        s.integrate(&Osc { w: W1K }, &mut t, &mut y, 0.0, |_| {
            panic!("no step expected")
        })
        .unwrap();
        assert_eq!(s.stats(), &SolverStats::default());
    }

    /// The step guard stops at the last accepted point.
    #[test]
    fn too_many_steps_keeps_last_accepted_point() {
        let mut o = osc_opts(W1K, 1e-9);
        o.max_steps_per_call = 5;
        let mut s = Dop853::new(2, o).unwrap();
        let (mut t, mut y) = (0.0, [1.0, 0.0]);
        let mut last = (0.0, [1.0, 0.0]);
        let r = s.integrate(&Osc { w: W1K }, &mut t, &mut y, 0.01, |d| {
            last = (d.t_new(), [d.y_new()[0], d.y_new()[1]]);
        });
        assert_eq!(r, Err(SolverError::TooManySteps { t }));
        assert_eq!((t, y), last);
        assert!(s.stats().accepted + s.stats().rejected <= 5);
        // continuing works and is consistent with a run that never stopped
        let mut o = osc_opts(W1K, 1e-9);
        o.max_steps_per_call = 1_000_000;
        let mut s2 = Dop853::new(2, o).unwrap();
        s2.restore_state(&s.save_state()).unwrap();
        s2.integrate(&Osc { w: W1K }, &mut t, &mut y, 0.01, |_| {})
            .unwrap();
        assert!(osc_err(W1K, 0.01, &y) <= 20.0 * 1e-9);
    }

    /// reset() forgets the step size and the FSAL derivative (so a changed f is seen at once).
    #[test]
    fn reset_forgets_history() {
        let mut s = Dop853::new(2, osc_opts(W1K, 1e-8)).unwrap();
        let (mut t, mut y) = (0.0, [1.0, 0.0]);
        s.integrate(&Osc { w: W1K }, &mut t, &mut y, 0.001, |_| {})
            .unwrap();
        assert!(s.next_step() > 0.0);
        let before = s.stats().clone();
        s.reset();
        assert_eq!(s.next_step(), 0.0);
        assert_eq!(s.stats(), &before);
        let st = s.save_state();
        assert!(!st.fsal_valid && st.fsal_f.is_empty() && st.h == 0.0);
        // same (t, y) but a different f: without reset the stale FSAL derivative would be used
        let w2 = 2.0 * W1K;
        s.integrate(&Osc { w: w2 }, &mut t, &mut y, 0.002, |_| {})
            .unwrap();
        let st = s.stats();
        let (acc, rej) = (st.accepted - before.accepted, st.rejected - before.rejected);
        assert_eq!(st.rhs_evals - before.rhs_evals, 2 + 12 * acc + 11 * rej);
        // exact: phase ω·0.001 then 2ω·0.001 from (x, v) at 0.001
        let (x1, v1) = ((W1K * 0.001).cos(), -W1K * (W1K * 0.001).sin());
        let tau = 0.001;
        let xe = x1 * (w2 * tau).cos() + v1 / w2 * (w2 * tau).sin();
        assert!((y[0] - xe).abs() < 1e-6, "{} vs {xe}", y[0]);
    }
}
