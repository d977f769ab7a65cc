//! Dense output of one accepted step: Hairer's 7th-order continuous extension of DOP853, whose
//! 3 extra stages are computed lazily (at most once per step, only when the interior of the
//! step is sampled or an event has to be located).

use super::tableau::{A, C, D};
use std::cell::RefCell;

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

/// Lazily computed part of the dense output of one step.
#[derive(Clone, Debug)]
pub(super) struct LazyDense {
    /// Whether `cont` belongs to the current step.
    pub(super) valid: bool,
    /// Extra stages 13, 14, 15.
    kx: [Vec<f64>; 3],
    /// Interpolation coefficients (Hairer's rcont2..rcont8).
    cont: [Vec<f64>; 7],
    /// Stage argument scratch.
    ytmp: Vec<f64>,
    /// RHS evaluations made since the last collection.
    pub(super) rhs_evals: u64,
}

impl LazyDense {
    pub(super) fn new(n: usize) -> Self {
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
pub(super) type RhsDyn<'a> = dyn Fn(f64, &[f64], &mut [f64]) + 'a;

/// Dense output of the last accepted step, valid for t in [t_old, t_old + h].
///
/// The 7th-order interpolant needs 3 extra RHS evaluations, made on the first call of
/// [`eval`](Self::eval) / [`eval_component`](Self::eval_component) at a point strictly inside
/// the step (at most once per step); `t_old` and `t_new` return the stored endpoints bit-exactly.
pub struct DenseStep<'a> {
    pub(super) t_old: f64,
    pub(super) t_new: f64,
    pub(super) h: f64,
    pub(super) y_old: &'a [f64],
    pub(super) y_new: &'a [f64],
    /// Stages 0..=11 and f_new (12).
    pub(super) k: &'a [Vec<f64>; 13],
    pub(super) lazy: &'a RefCell<LazyDense>,
    pub(super) rhs: &'a RhsDyn<'a>,
    pub(super) event: Option<usize>,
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
