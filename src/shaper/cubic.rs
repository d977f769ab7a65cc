//! The TS-RBM cubic of [W21] Eq. 19 (spec §7), in the Hermite (Δt, u0, u1) or the paper's
//! c1..c4 form.

/// The TS-RBM cubic f(τ) = c1 τ³ + c2 τ² + c3 τ + c4 on τ = t − t0 ∈ [0, Δt] ([W21] Eq. 19).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cubic {
    /// Coefficients c1 [N·m/s³], c2 [N·m/s²], c3 [N·m/s], c4 [N·m].
    pub c: [f64; 4],
    /// Duration Δt [s].
    pub dt: f64,
}

impl Cubic {
    /// Hermite cubic through f(0) = `f0`, f(Δt) = `f1` with end slopes `s0`, `s1` (spec §7):
    /// c3 = f'(0), c2 = [3ΔT − (2f'(0) + f'(Δt))Δt]/Δt², c1 = [−2ΔT + (f'(0) + f'(Δt))Δt]/Δt³.
    pub fn hermite(f0: f64, f1: f64, s0: f64, s1: f64, dt: f64) -> Self {
        let d = f1 - f0;
        let c3 = s0;
        let c2 = (3.0 * d - (2.0 * s0 + s1) * dt) / (dt * dt);
        let c1 = (-2.0 * d + (s0 + s1) * dt) / (dt * dt * dt);
        Cubic {
            c: [c1, c2, c3, f0],
            dt,
        }
    }

    /// f(τ) and f'(τ).
    #[inline]
    pub fn eval(&self, tau: f64) -> (f64, f64) {
        let [c1, c2, c3, c4] = self.c;
        (
            ((c1 * tau + c2) * tau + c3) * tau + c4,
            (3.0 * c1 * tau + 2.0 * c2) * tau + c3,
        )
    }

    /// Whether f is non-increasing on [0, Δt] (spec §7 constraint 4), checked on 65 points.
    pub fn is_monotone_nonincreasing(&self) -> bool {
        let n = 64;
        (0..=n)
            .all(|i| self.eval(self.dt * i as f64 / n as f64).1 <= 1e-9 * (1.0 + self.c[2].abs()))
    }
}
