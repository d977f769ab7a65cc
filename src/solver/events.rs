//! Event location: the scan of a trial step for sign changes of the event functions with the
//! Illinois variant of regula falsi on the dense output, the check of the last stage argument
//! `Y11`, the root estimate of a rejected step and the post-event (new-side) derivative.

use super::dense::DenseStep;
use super::dop853::{all_finite, Attempt, Dop853, StepEvents, StepLoop};
use super::tableau::B;
use super::OdeSystem;

/// Illinois iterations per event function (the bracket usually converges in < 15).
const MAX_ROOT_ITER: usize = 100;

/// Event time tolerance: max(1e-12·(1+|t|), 4 ulp(t)).
#[inline]
pub(super) fn event_tol(t: f64) -> f64 {
    (1e-12 * (1.0 + t.abs())).max(4.0 * f64::EPSILON * t.abs())
}

/// g_k has a root between an old value `go` and a new value `gn` (strict sign change, or a
/// new exact zero from a nonzero value).
#[inline]
pub(super) fn crosses(go: f64, gn: f64) -> bool {
    go * gn < 0.0 || (gn == 0.0 && go != 0.0)
}

/// Result of [`scan_events`].
pub(super) enum EventScan {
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
pub(super) fn scan_events<S: OdeSystem>(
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

impl Dop853 {
    /// Phase 4 (event scan) of a trial step that passed the error test: evaluate g at the
    /// trial end, locate the earliest root in the step, and ask for a retake up to it, or for
    /// a pull-back if the last stage argument lies across a switching surface.
    pub(super) fn scan_step<S: OdeSystem>(
        &mut self,
        sys: &S,
        run: &mut StepLoop,
        at: &Attempt,
        h_next: f64,
    ) -> StepEvents {
        let (tc, t_new, h) = (at.t_old, at.t_new, at.h);
        let mut event_k = None;
        sys.events(t_new, &self.ynew, &mut self.g_new);
        let scan = {
            let rhs_fn = |tt: f64, yy: &[f64], dd: &mut [f64]| sys.rhs(tt, yy, dd);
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
                if run.cap.is_none() {
                    run.cap = Some(h_next.min(at.h_ctrl));
                }
                run.forced = Some((tr - tc, Some(kk)));
                return StepEvents::Retake;
            }
        }
        // The last stage (c = 1, argument Y11 still in ytmp) is only 5th-order accurate
        // and may lie across a switching surface that the step ends at (or touches):
        // its weight b11 ≈ 0.045 then feeds the wrong branch of f into y_new, which the
        // error estimate does not see. Pull the step end back by twice the overshoot.
        if run.pullbacks < 3 {
            let tol = event_tol(t_new);
            let (m_max, k_max) = self.last_stage_overshoot(sys, t_new, h);
            if m_max > 0.0 && m_max < 0.5 * h {
                if run.cap.is_none() {
                    run.cap = Some(h_next.min(at.h_ctrl));
                }
                run.pullbacks += 1;
                // a pull-back within the event tolerance still ends "at" the root
                let flag = if m_max <= tol { Some(k_max) } else { None };
                run.forced = Some((h - m_max, flag));
                return StepEvents::Retake;
            }
        }
        StepEvents::Keep(event_k)
    }

    /// Earliest root in a trial step rejected by the error test, linearly interpolated
    /// between g at its ends (g is evaluated at the trial end into `g_new`): `(t_root, k)` if
    /// one lies strictly inside the step (beyond the event tolerance from both ends).
    pub(super) fn root_in_rejected_step<S: OdeSystem>(
        &mut self,
        sys: &S,
        at: &Attempt,
    ) -> Option<(f64, usize)> {
        let (tc, t_new, h) = (at.t_old, at.t_new, at.h);
        sys.events(t_new, &self.ynew, &mut self.g_new);
        let tol = event_tol(t_new);
        let mut t_root = f64::INFINITY;
        let mut retake = None;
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
        retake.map(|kk| (t_root, kk))
    }

    /// A step that ends within the event tolerance in front of a surface, moving towards it,
    /// counts as ending at the root: the first such event function.
    pub(super) fn ends_in_front(&self, at: &Attempt) -> Option<usize> {
        let h = at.h;
        let tol = event_tol(at.t_new);
        self.g_old.iter().zip(&self.g_new).position(|(&go, &gn)| {
            let slope = (gn - go) / h;
            go * gn > 0.0 && slope * go < 0.0 && gn.abs() <= slope.abs() * tol
        })
    }

    /// How far (in time) the end of the trial step must be pulled back so that its last stage
    /// argument Y11 (still in `ytmp`) lies on the same side of every switching surface as the
    /// step start: `(2·overshoot/|ġ|, k)` of the worst event function, `(0, 0)` if none crossed.
    /// Needs `g_old` and `g_new` (at the trial end).
    pub(super) fn last_stage_overshoot<S: OdeSystem>(
        &mut self,
        sys: &S,
        t_new: f64,
        h: f64,
    ) -> (f64, usize) {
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

    /// Post-event derivative at the end (t_new, y_new) of an accepted step that ends at the
    /// root of g_k on its old side: probe the new side at `y* + τ f` (τ = tol·4^m ≤ 64·tol) and
    /// estimate the right limit `f₊ ≈ 2 f(y*+τf) − f(y*+2τf)` into `fpost`. Returns
    /// `(use_fpost, use_gpost)`: whether `fpost` differs enough from f(t_new, y_new) to replace
    /// it as the next first stage, and whether g at the probe (in `g_work`) becomes the
    /// current g.
    pub(super) fn post_event_derivative<S: OdeSystem>(
        &mut self,
        sys: &S,
        kk: usize,
        t_new: f64,
        h_next: f64,
    ) -> (bool, bool) {
        let mut use_fpost = false;
        let mut use_gpost = false;
        let crossed = self.g_new[kk] * self.g_old[kk] < 0.0;
        if crossed {
            return (use_fpost, use_gpost);
        }
        let old_sign = self.g_old[kk];
        // only roundoff-level distances are bridged (τ ≤ 64·tol): a step that ended
        // visibly short of the surface is refined by the next step instead
        let mut tau = event_tol(t_new);
        for _ in 0..4 {
            for ((o, &yn), &f) in self.ytmp.iter_mut().zip(&self.ynew).zip(&self.k[12]) {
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
            for ((o, &yn), &f) in self.ytmp.iter_mut().zip(&self.ynew).zip(&self.k[12]) {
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
        (use_fpost, use_gpost)
    }
}
