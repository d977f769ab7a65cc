//! Classic fourth-order Runge–Kutta at a fixed step (the `realtime` and `vehicle` integrators,
//! spec §20): four right-hand-side evaluations per step, the last derivative reused as the
//! first stage of the next (one evaluation at the step's end serves both the next step and the
//! cubic Hermite dense output), no error estimate, no rejection, no event location. The work
//! per step is fixed, which is what a real-time host needs; accuracy comes from the step,
//! chosen against the model's eigenvalues ([`stable_step`]) and a measured work–precision
//! comparison (README).
//!
//! Why RK4: among explicit fixed-step schemes it has the largest stability interval on the
//! imaginary axis per stage (|hω| ≤ 2√2 ≈ 2.83 for an undamped mode, 0.71 per stage against
//! 0.5 for Heun and 0 for forward Euler), and the mesh modes of this model are lightly damped
//! oscillators (ζ ≈ 0.07), so that interval sets the largest usable step.

use super::OdeSystem;

/// Work arrays of one RK4 integrator (allocated once; no allocation per step).
#[derive(Debug, Clone)]
pub struct Rk4 {
    k2: Vec<f64>,
    k3: Vec<f64>,
    k4: Vec<f64>,
    tmp: Vec<f64>,
    /// Right-hand-side evaluations so far.
    pub rhs_evals: u64,
    /// Steps so far.
    pub steps: u64,
}

impl Rk4 {
    /// Work arrays for a system of dimension `dim`.
    pub fn new(dim: usize) -> Self {
        Rk4 {
            k2: vec![0.0; dim],
            k3: vec![0.0; dim],
            k4: vec![0.0; dim],
            tmp: vec![0.0; dim],
            rhs_evals: 0,
            steps: 0,
        }
    }

    /// One step of size h from (t, y) with the derivative `f0` = f(t, y) given: writes y(t + h)
    /// into `y1` and f(t + h, y1) into `f1` (the next step's first stage). 4 evaluations.
    #[allow(clippy::too_many_arguments)]
    pub fn step<S: OdeSystem + ?Sized>(
        &mut self,
        sys: &S,
        t: f64,
        y: &[f64],
        f0: &[f64],
        h: f64,
        y1: &mut [f64],
        f1: &mut [f64],
    ) {
        self.advance(sys, t, y, f0, h, y1);
        sys.rhs(t + h, y1, f1);
        self.rhs_evals += 1;
    }

    /// [`Rk4::step`] without the end derivative: writes y(t + h) into `y1` (3 evaluations);
    /// the caller evaluates f(t + h, y1) itself (e.g. together with the outputs there) and
    /// counts it.
    pub fn advance<S: OdeSystem + ?Sized>(
        &mut self,
        sys: &S,
        t: f64,
        y: &[f64],
        f0: &[f64],
        h: f64,
        y1: &mut [f64],
    ) {
        let n = y.len();
        let half = 0.5 * h;
        for i in 0..n {
            self.tmp[i] = y[i] + half * f0[i];
        }
        sys.rhs(t + half, &self.tmp, &mut self.k2);
        for i in 0..n {
            self.tmp[i] = y[i] + half * self.k2[i];
        }
        sys.rhs(t + half, &self.tmp, &mut self.k3);
        for i in 0..n {
            self.tmp[i] = y[i] + h * self.k3[i];
        }
        sys.rhs(t + h, &self.tmp, &mut self.k4);
        let h6 = h / 6.0;
        for i in 0..n {
            y1[i] = y[i] + h6 * (f0[i] + 2.0 * (self.k2[i] + self.k3[i]) + self.k4[i]);
        }
        self.rhs_evals += 3;
        self.steps += 1;
    }
}

/// Cubic Hermite interpolation on a step [t0, t0 + h] from the values and derivatives at its
/// ends, at θ = (t − t0)/h ∈ [0, 1] (third order, the dense output of the fixed-step path).
pub fn hermite(
    h: f64,
    theta: f64,
    y0: &[f64],
    f0: &[f64],
    y1: &[f64],
    f1: &[f64],
    out: &mut [f64],
) {
    let t2 = theta * theta;
    let t3 = t2 * theta;
    let h00 = 2.0 * t3 - 3.0 * t2 + 1.0;
    let h10 = t3 - 2.0 * t2 + theta;
    let h01 = -2.0 * t3 + 3.0 * t2;
    let h11 = t3 - t2;
    for i in 0..out.len() {
        out[i] = h00 * y0[i] + h * h10 * f0[i] + h01 * y1[i] + h * h11 * f1[i];
    }
}

/// |R(z)| of RK4, R(z) = 1 + z + z²/2 + z³/6 + z⁴/24, at z = (re, im).
fn amplification(re: f64, im: f64) -> f64 {
    // Horner in complex arithmetic: R = 1 + z(1 + z/2(1 + z/3(1 + z/4)))
    let mul = |a: (f64, f64), b: (f64, f64)| (a.0 * b.0 - a.1 * b.1, a.0 * b.1 + a.1 * b.0);
    let mut r = (1.0 + re / 4.0, im / 4.0);
    for k in [3.0, 2.0, 1.0] {
        let zr = mul((re / k, im / k), r);
        r = (1.0 + zr.0, zr.1);
    }
    (r.0 * r.0 + r.1 * r.1).sqrt()
}

/// The largest step h with |R(hλ)| ≤ 1 for the mode λ = 2π f (−ζ + i√(1 − ζ²)) (frequency f
/// [Hz], damping ratio ζ): the RK4 linear stability limit of that mode [s].
pub fn stable_step(f_hz: f64, zeta: f64) -> f64 {
    let w = 2.0 * std::f64::consts::PI * f_hz;
    let z = zeta.clamp(0.0, 1.0);
    let (re, im) = (-z * w, (1.0 - z * z).max(0.0).sqrt() * w);
    // |R| ≤ 1 from h = 0 up to the limit (the region is star-shaped along these rays); the
    // limit lies below 3/|λ| (the region's extent is 2.79 along the real axis, 2.83 on the
    // imaginary axis)
    let (mut lo, mut hi) = (0.0, 3.0 / w);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if amplification(mid * re, mid * im) <= 1.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Osc(f64);
    impl OdeSystem for Osc {
        fn dim(&self) -> usize {
            2
        }
        fn rhs(&self, _t: f64, y: &[f64], d: &mut [f64]) {
            d[0] = y[1];
            d[1] = -self.0 * self.0 * y[0];
        }
    }

    /// Fourth order: halving h cuts the error of an oscillator by 2⁴ (within 10 %), and the
    /// Hermite output matches the exact solution to third order mid-step.
    #[test]
    fn fourth_order_and_dense_output() {
        let w = 2.0 * std::f64::consts::PI * 10.0;
        let err = |h: f64| {
            let sys = Osc(w);
            let mut rk = Rk4::new(2);
            let (mut y, mut f) = (vec![1.0, 0.0], vec![0.0; 2]);
            sys.rhs(0.0, &y, &mut f);
            let (mut y1, mut f1) = (vec![0.0; 2], vec![0.0; 2]);
            // an end time off the period's multiples, where the phase error shows to first order
            let n = (0.0125 / h).round() as usize;
            for k in 0..n {
                rk.step(&sys, k as f64 * h, &y, &f, h, &mut y1, &mut f1);
                y.copy_from_slice(&y1);
                f.copy_from_slice(&f1);
            }
            assert_eq!(rk.rhs_evals, 4 * n as u64);
            (y[0] - (w * 0.0125).cos()).abs()
        };
        let ratio = err(1.25e-4) / err(6.25e-5);
        assert!((ratio / 16.0 - 1.0).abs() < 0.1, "{ratio}");
        let sys = Osc(w);
        let y0 = [1.0, 0.0];
        let mut f0 = [0.0; 2];
        sys.rhs(0.0, &y0, &mut f0);
        let (mut y1, mut f1) = ([0.0; 2], [0.0; 2]);
        let h = 1e-3;
        Rk4::new(2).step(&sys, 0.0, &y0, &f0, h, &mut y1, &mut f1);
        let mut mid = [0.0; 2];
        hermite(h, 0.5, &y0, &f0, &y1, &f1, &mut mid);
        assert!((mid[0] - (w * 0.5 * h).cos()).abs() < 1e-7, "{}", mid[0]);
    }

    /// The stability limit: 2√2/ω for an undamped mode, larger with damping, and the step
    /// just above it grows the oscillation.
    #[test]
    fn stability_limit_of_rk4() {
        let f = 11.8e3;
        let w = 2.0 * std::f64::consts::PI * f;
        let h0 = stable_step(f, 0.0);
        assert!((h0 * w - 2.0 * 2f64.sqrt()).abs() < 1e-9, "{}", h0 * w);
        let h1 = stable_step(f, 0.074);
        assert!(h1 > h0, "{h1} vs {h0}");
        // the independent study: 39.5 µs at 11.8 kHz, ζ 0.074
        assert!((h1 - 39.5e-6).abs() < 1.0e-6, "{h1}");
        let grows = |h: f64| {
            let sys = Osc(w);
            let mut rk = Rk4::new(2);
            let (mut y, mut f) = (vec![1.0, 0.0], vec![0.0, -w * w]);
            let (mut y1, mut f1) = (vec![0.0; 2], vec![0.0; 2]);
            for _ in 0..2000 {
                rk.step(&sys, 0.0, &y, &f, h, &mut y1, &mut f1);
                y.copy_from_slice(&y1);
                f.copy_from_slice(&f1);
            }
            y[0].abs() > 1.0
        };
        assert!(grows(1.01 * h0) && !grows(0.99 * h0));
    }
}
