// ~820 lines: Dop853 with its API, call/step phases and trial-step formulas (one struct); events in events.rs.
//! The DOP853 integrator [`Dop853`]: construction, options, save/restore, and `integrate`,
//! split into its phases (trial step → error test → event scan → accept / reject / retake).

use super::dense::{DenseStep, LazyDense};
use super::tableau::{A, B, C, E3, E5};
use super::{
    check_rtol, ControllerParams, OdeSystem, SolverError, SolverOptions, SolverState, SolverStats,
    DEFAULT_EVENT_CAPACITY, MAX_NONFINITE_RETRIES,
};
use std::cell::RefCell;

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

/// `w·a` over the 8 stages a DOP853 step's solution and error estimates combine (k1, k6 … k12),
/// summed left to right as Hairer's code writes the terms.
#[inline(always)]
pub(super) fn weighted8(w: &[f64; 8], a: &[f64; 8]) -> f64 {
    w[0] * a[0]
        + w[1] * a[1]
        + w[2] * a[2]
        + w[3] * a[3]
        + w[4] * a[4]
        + w[5] * a[5]
        + w[6] * a[6]
        + w[7] * a[7]
}

/// The error scale of one component: atol + rtol · max(|y_old|, |y_new|).
#[inline(always)]
pub(super) fn error_scale(atol: f64, rtol: f64, y_old: f64, y_new: f64) -> f64 {
    atol + rtol * y_old.abs().max(y_new.abs())
}

/// 0 when all entries are finite, NaN otherwise (branch-free, vectorisable).
#[inline(always)]
fn finite_probe(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |s, &x| s + x * 0.0)
}

/// Whether all entries are finite.
#[inline]
pub(super) fn all_finite(v: &[f64]) -> bool {
    finite_probe(v) == 0.0
}

fn first_nonfinite(v: &[f64]) -> Option<usize> {
    v.iter().position(|x| !x.is_finite())
}

fn bits_eq(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

/// DOP853 integrator with all work arrays (see the module documentation).
pub struct Dop853 {
    pub(super) n: usize,
    pub(super) opts: SolverOptions,
    pub(super) ctrl: ControllerParams,
    /// Proposed next step (0 = unknown).
    pub(super) h: f64,
    pub(super) facold: f64,
    pub(super) stats: SolverStats,
    /// Whether k[0] = f(t_cur, yold) may be reused.
    pub(super) fsal_valid: bool,
    /// Whether g_old belongs to (t_cur, yold).
    pub(super) g_valid: bool,
    pub(super) t_cur: f64,
    /// Stages 0..=11 and f_new (12).
    pub(super) k: [Vec<f64>; 13],
    /// Current point (step start).
    pub(super) yold: Vec<f64>,
    /// Trial end point.
    pub(super) ynew: Vec<f64>,
    /// Stage argument.
    pub(super) ytmp: Vec<f64>,
    /// Post-event derivative candidate.
    pub(super) fpost: Vec<f64>,
    /// Dense-output evaluation buffer for root finding.
    pub(super) ydense: Vec<f64>,
    pub(super) lazy: RefCell<LazyDense>,
    pub(super) g_old: Vec<f64>,
    pub(super) g_new: Vec<f64>,
    pub(super) g_work: Vec<f64>,
    pub(super) g_best: Vec<f64>,
    pub(super) g_probe: Vec<f64>,
    /// Which state component sets each trial step's error estimate (a diagnostic, off by
    /// default: [`Dop853::set_error_census`]).
    pub(super) census: Option<super::census::ErrorCensus>,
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

/// Step-size controller constants of one `integrate` call (Hairer's `expo1`, `safe`,
/// `facc1 = 1/fac_min`, `facc2 = 1/fac_max`, and `beta`).
struct Controller {
    expo1: f64,
    safe: f64,
    facc1: f64,
    facc2: f64,
    beta: f64,
}

impl Controller {
    fn new(c: &ControllerParams) -> Self {
        Controller {
            expo1: 0.125 - 0.2 * c.beta,
            safe: c.safe,
            facc1: 1.0 / c.fac_min,
            facc2: 1.0 / c.fac_max,
            beta: c.beta,
        }
    }
}

/// What the event scan of a trial step that passed the error test asks for.
pub(super) enum StepEvents {
    /// Keep the step; `Some(k)` if it ends at a root of g_k.
    Keep(Option<usize>),
    /// Discard the trial and retake it (`StepLoop::forced` holds the new step).
    Retake,
}

/// State of the step loop of one `integrate` call.
#[derive(Default)]
pub(super) struct StepLoop {
    /// Step attempts so far (accepted, rejected or discarded).
    steps: u64,
    /// The last attempt of the current step was rejected.
    reject: bool,
    /// Consecutive non-finite trials.
    nonfinite: u32,
    /// Component of the last rejection caused by non-finite values (None: error test).
    last_nonfinite: Option<usize>,
    /// Forced step (event retake): (h, index of the event whose root the step ends at).
    pub(super) forced: Option<(f64, Option<usize>)>,
    /// Pull-backs of the current step (last stage across a switching surface).
    pub(super) pullbacks: u32,
    /// Step size to start with after the event step.
    pub(super) cap: Option<f64>,
}

impl StepLoop {
    /// A step was accepted: the next one starts afresh (the step count and the cause of the
    /// last non-finite rejection are kept).
    fn accepted(&mut self) {
        self.reject = false;
        self.nonfinite = 0;
        self.pullbacks = 0;
        self.forced = None;
        self.cap = None;
    }
}

/// One step attempt from `t_old` to `t_new`.
pub(super) struct Attempt {
    /// Start of the step (the current point).
    pub(super) t_old: f64,
    /// End of the step (bit-exactly `t_end` for the landing step).
    pub(super) t_new: f64,
    /// Step size.
    pub(super) h: f64,
    /// The step lands on `t_end`.
    last: bool,
    /// The step before shortening to land on `t_end` (== `h` for a forced step).
    pub(super) h_ctrl: f64,
}

/// Outcome of the error test.
enum Verdict {
    /// err ≤ 1 and f(t_new, y_new) finite.
    Passed,
    /// err > 1.
    TooLarge,
    /// Non-finite new state or derivative.
    NonFinite,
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
            census: None,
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
    ///
    /// Each attempt runs the phases `plan` → `trial` → `error_test` → (rejected: `reject`,
    /// non-finite: `retry_nonfinite`) → `propose` → `scan_step` (event scan, in `events.rs`,
    /// which may ask for a retake) → `accept`.
    pub fn integrate<S: OdeSystem, F: FnMut(&DenseStep)>(
        &mut self,
        sys: &S,
        t: &mut f64,
        y: &mut [f64],
        t_end: f64,
        mut on_step: F,
    ) -> Result<(), SolverError> {
        let Some(n_ev) = self.start(sys, *t, y, t_end)? else {
            return Ok(());
        };
        let ctl = Controller::new(&self.ctrl);
        let mut run = StepLoop::default();
        loop {
            let at = self.plan(&mut run, t_end)?;
            self.lazy.get_mut().valid = false;
            let err = self.trial(sys, at.t_old, at.h);
            let verdict = self.error_test(sys, &at, err);
            if self.census.is_some() {
                self.census_record(at.h, matches!(verdict, Verdict::TooLarge));
            }
            match verdict {
                Verdict::Passed => {}
                Verdict::TooLarge => {
                    self.reject(sys, &mut run, &at, err, n_ev, &ctl);
                    continue;
                }
                Verdict::NonFinite => {
                    self.retry_nonfinite(&mut run, &at)?;
                    continue;
                }
            }
            let mut h_next = self.propose(&run, &at, err, &ctl);
            let mut event_k = run.forced.and_then(|(_, kk)| kk);
            if n_ev > 0 {
                match self.scan_step(sys, &mut run, &at, h_next) {
                    StepEvents::Retake => continue,
                    StepEvents::Keep(Some(kk)) => event_k = Some(kk),
                    StepEvents::Keep(None) => {}
                }
            }
            if let Some(c) = run.cap {
                h_next = c;
            }
            if n_ev > 0 && event_k.is_none() {
                event_k = self.ends_in_front(&at);
            }
            h_next = h_next.min(self.opts.max_step);
            self.accept(sys, t, y, &at, err, h_next, event_k, n_ev, &mut on_step);
            run.accepted();
            if at.last || sys.stop_requested() {
                return Ok(());
            }
        }
    }

    /// Start of an `integrate` call: check the arguments, set up the current point, its FSAL
    /// derivative and event functions, and the first step size. Returns the number of event
    /// functions in use, or `None` if there is nothing to do (`t_end == t`).
    fn start<S: OdeSystem>(
        &mut self,
        sys: &S,
        t0: f64,
        y: &[f64],
        t_end: f64,
    ) -> Result<Option<usize>, SolverError> {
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
        if !(t0.is_finite() && t_end.is_finite() && t_end >= t0) {
            return Err(SolverError::InvalidTime { t: t0, t_end });
        }
        if t_end == t0 {
            return Ok(None);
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
        Ok(Some(n_ev))
    }

    /// Phase 1: the next attempt from the current point: a forced step (event retake or
    /// pull-back), or the controller's step, shortened to land on `t_end` (Hairer's rule).
    /// Fails when the step guard is exhausted or the step is too small.
    fn plan(&self, run: &mut StepLoop, t_end: f64) -> Result<Attempt, SolverError> {
        let tc = self.t_cur;
        run.steps += 1;
        if run.steps > self.opts.max_steps_per_call {
            return Err(SolverError::TooManySteps { t: tc });
        }
        let remaining = t_end - tc;
        let (h, last, h_ctrl) = match run.forced {
            Some((hf, _)) => (hf, false, hf),
            None => {
                let h_ctrl = self.h.min(self.opts.max_step);
                if (h_ctrl < self.opts.min_step || tc + h_ctrl == tc) && h_ctrl < remaining {
                    return Err(match run.last_nonfinite {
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
        Ok(Attempt {
            t_old: tc,
            t_new,
            h,
            last,
            h_ctrl,
        })
    }

    /// Phase 3: the error test of the trial step with error norm `err`; a passing step gets
    /// its end derivative f(t_new, y_new) (FSAL, stage 12), which must be finite too.
    fn error_test<S: OdeSystem>(&mut self, sys: &S, at: &Attempt, err: f64) -> Verdict {
        if !err.is_finite() {
            return Verdict::NonFinite;
        }
        if err > 1.0 {
            return Verdict::TooLarge;
        }
        sys.rhs(at.t_new, &self.ynew, &mut self.k[12]);
        self.stats.rhs_evals += 1;
        if all_finite(&self.k[12]) {
            Verdict::Passed
        } else {
            Verdict::NonFinite
        }
    }

    /// Rejected by the error test: retake up to the (linearly interpolated) root if an event
    /// function changed sign in the step (the kink is the likely cause), pull back a retake
    /// whose last stage lies across a surface, or else shrink the step by the controller.
    fn reject<S: OdeSystem>(
        &mut self,
        sys: &S,
        run: &mut StepLoop,
        at: &Attempt,
        err: f64,
        n_ev: usize,
        ctl: &Controller,
    ) {
        self.stats.rejected += 1;
        run.last_nonfinite = None;
        run.reject = true;
        let fac11 = err.powf(ctl.expo1);
        let h_rej = at.h / ctl.facc1.min(fac11 / ctl.safe);
        // a kink inside the step? retake up to the (linearly interpolated) root
        let mut retake = None;
        if n_ev > 0 {
            retake = self.root_in_rejected_step(sys, at);
            if let Some((t_root, kk)) = retake {
                run.forced = Some((t_root - at.t_old, Some(kk)));
                if run.cap.is_none() {
                    run.cap = Some(at.h_ctrl);
                }
            }
        }
        if retake.is_none() && run.forced.is_some() && run.pullbacks < 3 {
            // a retake that ends at a root but fails the error test: usually its last
            // stage lies across the surface (f discontinuous there); pull back instead
            let m = self.last_stage_overshoot(sys, at.t_new, at.h);
            if m.0 > 0.0 && m.0 < 0.5 * at.h {
                run.pullbacks += 1;
                run.forced = Some((at.h - m.0, None));
                return;
            }
        }
        if retake.is_none() {
            run.forced = None;
            run.cap = None;
            self.h = h_rej;
        }
    }

    /// Non-finite trial: retry with a 4× smaller step, or fail after
    /// [`MAX_NONFINITE_RETRIES`] consecutive failures.
    fn retry_nonfinite(&mut self, run: &mut StepLoop, at: &Attempt) -> Result<(), SolverError> {
        self.stats.rejected += 1;
        run.nonfinite += 1;
        // the first stage with a non-finite derivative points at the offending
        // component of f (its argument was still finite)
        let component = self.k[1..13]
            .iter()
            .find_map(|k| first_nonfinite(k))
            .or_else(|| first_nonfinite(&self.ynew))
            .unwrap_or(0);
        run.last_nonfinite = Some(component);
        if run.nonfinite > MAX_NONFINITE_RETRIES {
            return Err(SolverError::NonFinite {
                t: at.t_old,
                component,
            });
        }
        run.reject = true;
        run.forced = None;
        run.cap = None;
        self.h = 0.25 * at.h;
        Ok(())
    }

    /// Passed the error test: Hairer's controller proposal for the next step (not larger
    /// than `h` after a rejection; a step shortened to land on `t_end` keeps the controller's
    /// own step).
    fn propose(&self, run: &StepLoop, at: &Attempt, err: f64, ctl: &Controller) -> f64 {
        let h = at.h;
        let fac11 = err.powf(ctl.expo1);
        let fac = (fac11 / self.facold.powf(ctl.beta) / ctl.safe)
            .min(ctl.facc1)
            .max(ctl.facc2);
        let mut h_next = h / fac;
        if run.reject {
            h_next = h_next.min(h);
        }
        if at.last && h < at.h_ctrl {
            // shortened to land on t_end: keep the controller's own step
            h_next = if run.reject {
                at.h_ctrl
            } else {
                h_next.max(at.h_ctrl)
            };
        }
        h_next
    }

    /// Accept the trial step: write (t, y), report the step's dense output to `on_step`, take
    /// the post-event derivative if the step ends at a root, and make the end the current
    /// point (FSAL).
    #[allow(clippy::too_many_arguments)]
    fn accept<S: OdeSystem, F: FnMut(&DenseStep)>(
        &mut self,
        sys: &S,
        t: &mut f64,
        y: &mut [f64],
        at: &Attempt,
        err: f64,
        h_next: f64,
        event_k: Option<usize>,
        n_ev: usize,
        on_step: &mut F,
    ) {
        let t_new = at.t_new;
        self.facold = err.max(1e-4);
        if self.opts.flush_below > 0.0 {
            let lim = self.opts.flush_below;
            flush_tiny(&mut self.ynew, lim);
            flush_tiny(&mut self.k[12], lim);
        }
        y.copy_from_slice(&self.ynew);
        *t = t_new;
        {
            let rhs_fn = |tt: f64, yy: &[f64], dd: &mut [f64]| sys.rhs(tt, yy, dd);
            let dense = DenseStep {
                t_old: at.t_old,
                t_new,
                h: at.h,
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
        let (use_fpost, use_gpost) = match event_k {
            Some(kk) if n_ev > 0 => self.post_event_derivative(sys, kk, t_new, h_next),
            _ => (false, false),
        };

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
    }

    /// Phase 2: one trial step of size `h` from (t, yold): stages 1..=11 into k, the new state into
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
            let a = [k0[i], k5[i], k6[i], k7[i], k8[i], k9[i], k10[i], k11[i]];
            let ynew = y[i] + h * weighted8(&B, &a);
            yn[i] = ynew;
            probe += ynew * 0.0;
            let sk = error_scale(atol[i], rtol, y[i], ynew);
            let e5 = weighted8(&E5, &a) / sk;
            let e3 = weighted8(&E3, &a) / sk;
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

/// Sets the components of `v` with 0 < |x| < `lim` to a zero of their sign.
#[inline]
fn flush_tiny(v: &mut [f64], lim: f64) {
    for x in v.iter_mut() {
        if x.abs() < lim {
            *x = 0.0f64.copysign(*x);
        }
    }
}
