//! Dense output of one accepted step: Hairer's 7th-order continuous extension of DOP853, whose
//! 3 extra stages are computed lazily (at most once per step, only when the interior of the
//! step is sampled or an event has to be located).

use super::tableau::{A, C, D};
use std::cell::RefCell;

/// The stages a dense-output term reads, each cut to the dimension: 0..=12 of the step,
/// 13..=15 the extra ones computed so far (empty before they are).
type StageSlices<'s> = [&'s [f64]; 16];

/// `out = y + h·Σ_j a_Sj·k_j` for the extra stage `S` (13..=15) in one pass over the
/// components. The row of A is a compile-time constant (unrolled), and each component takes
/// the same operations in the same order as a zeroed accumulator with one `acc += a·k_j`
/// pass per term and then `y + h·acc`: the same bits (tested below).
#[inline(always)]
fn extra_stage_arg<const S: usize>(out: &mut [f64], y: &[f64], h: f64, ks: &StageSlices) {
    let n = out.len();
    let y = &y[..n];
    for i in 0..n {
        let mut acc = 0.0;
        for &(j, a) in A[S] {
            acc += a * ks[j][i];
        }
        out[i] = y[i] + h * acc;
    }
}

/// `c = h·Σ_j d_Rj·k_j` for dense-output row `R` in one pass (as [`extra_stage_arg`]: the
/// same operations in the same order as accumulating the terms and then scaling by h).
#[inline(always)]
fn dense_row<const R: usize>(c: &mut [f64], h: f64, ks: &StageSlices) {
    let n = c.len();
    for i in 0..n {
        let mut acc = 0.0;
        for &(j, d) in D[R] {
            acc += d * ks[j][i];
        }
        c[i] = acc * h;
    }
}

/// The stage slices of a step: its 13 stages and the extra ones in `kx`, cut to `n`.
#[inline(always)]
fn stage_slices<'s>(k: &'s [Vec<f64>; 13], kx: &'s [Vec<f64>], n: usize) -> StageSlices<'s> {
    let mut ks: StageSlices = [&[]; 16];
    for (s, kj) in ks.iter_mut().zip(k.iter().chain(kx)) {
        *s = &kj[..n];
    }
    ks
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
        let n = self.y_old.len();
        macro_rules! extra_stages {
            ($($s:literal)*) => {$(
                let (done, rest) = kx.split_at_mut($s - 13);
                let ks = stage_slices(self.k, done, n);
                extra_stage_arg::<$s>(ytmp, self.y_old, h, &ks);
                (self.rhs)(self.t_old + C[$s] * h, ytmp, &mut rest[0]);
            )*};
        }
        extra_stages!(13 14 15);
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
        let ks = stage_slices(self.k, kx, n);
        dense_row::<0>(c3, h, &ks);
        dense_row::<1>(c4, h, &ks);
        dense_row::<2>(c5, h, &ks);
        dense_row::<3>(c6, h, &ks);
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The interpolation coefficients as the textbook loop computes them: a zeroed accumulator
    /// and one `acc += a·k_j` pass per term, then `y + h·acc` (stages) or `h·acc` (rows).
    fn naive_cont(
        step: &DenseStep,
        rhs: &dyn Fn(f64, &[f64], &mut [f64]),
    ) -> ([Vec<f64>; 3], [Vec<f64>; 4]) {
        let n = step.y_old.len();
        let h = step.h;
        let mut kx: [Vec<f64>; 3] = std::array::from_fn(|_| vec![0.0; n]);
        for s in 13..16 {
            let mut ytmp = vec![0.0; n];
            for &(j, a) in A[s] {
                let kj = if j < 13 { &step.k[j] } else { &kx[j - 13] };
                for (t, &x) in ytmp.iter_mut().zip(kj) {
                    *t += a * x;
                }
            }
            for (t, &yi) in ytmp.iter_mut().zip(step.y_old) {
                *t = yi + h * *t;
            }
            rhs(step.t_old + C[s] * h, &ytmp, &mut kx[s - 13]);
        }
        let mut rows: [Vec<f64>; 4] = std::array::from_fn(|_| vec![0.0; n]);
        for (row, c) in D.iter().zip(rows.iter_mut()) {
            for &(j, d) in *row {
                let kj = if j < 13 { &step.k[j] } else { &kx[j - 13] };
                for (t, &x) in c.iter_mut().zip(kj) {
                    *t += d * x;
                }
            }
            for v in c.iter_mut() {
                *v *= h;
            }
        }
        (kx, rows)
    }

    /// The one-pass stages and rows of `ensure` give the same bits as the textbook loop
    /// (issue 12: the accurate path's outputs stay bit-identical).
    #[test]
    fn fused_dense_coefficients_are_bit_identical_to_the_textbook_loop() {
        let n = 7;
        // deterministic, irregular stage values over many magnitudes
        let mut x = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let u = (x >> 11) as f64 / (1u64 << 53) as f64;
            (u - 0.5) * 10f64.powi(((x >> 3) % 9) as i32 - 4)
        };
        let y_old: Vec<f64> = (0..n).map(|_| next()).collect();
        let y_new: Vec<f64> = (0..n).map(|_| next()).collect();
        let k: [Vec<f64>; 13] = std::array::from_fn(|_| (0..n).map(|_| next()).collect());
        let rhs = |t: f64, y: &[f64], out: &mut [f64]| {
            for (i, (o, &v)) in out.iter_mut().zip(y).enumerate() {
                *o = (v * (i as f64 + 1.3)).sin() * 1e3 + t * v - 0.1 * v * v;
            }
        };
        let lazy = RefCell::new(LazyDense::new(n));
        let step = DenseStep {
            t_old: 0.25,
            t_new: 0.25 + 1.7e-5,
            h: 1.7e-5,
            y_old: &y_old,
            y_new: &y_new,
            k: &k,
            lazy: &lazy,
            rhs: &rhs,
            event: None,
        };
        step.ensure();
        let (kx, rows) = naive_cont(&step, &rhs);
        let lz = lazy.borrow();
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        for s in 0..3 {
            assert_eq!(bits(&lz.kx[s]), bits(&kx[s]), "extra stage {}", s + 13);
        }
        for r in 0..4 {
            assert_eq!(bits(&lz.cont[r + 3]), bits(&rows[r]), "dense row {r}");
        }
        assert_eq!(lz.rhs_evals, 3);
    }
}
