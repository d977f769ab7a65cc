//! Motor-torque shapers for the motor-driven (MD) → regenerative-braking (RB) transition
//! (spec §7): the conventional step and the TS-RBM cubic of [W21] Eq. 19 in both forms.

use crate::params::{CubicForm, Params, ShaperKind};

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
        Cubic { c: [c1, c2, c3, f0], dt }
    }

    /// f(τ) and f'(τ).
    #[inline]
    pub fn eval(&self, tau: f64) -> (f64, f64) {
        let [c1, c2, c3, c4] = self.c;
        (((c1 * tau + c2) * tau + c3) * tau + c4, (3.0 * c1 * tau + 2.0 * c2) * tau + c3)
    }

    /// Whether f is non-increasing on [0, Δt] (spec §7 constraint 4), checked at the stationary
    /// points of f'.
    pub fn is_monotone_nonincreasing(&self) -> bool {
        let n = 64;
        (0..=n).all(|i| self.eval(self.dt * i as f64 / n as f64).1 <= 1e-9 * (1.0 + self.c[2].abs()))
    }
}

/// A motor-torque transition profile (spec §7).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shaper {
    /// Conventional RBM: T_m = T_md before t0, T_reg from t0 on (instantaneous step).
    Conventional,
    /// TS-RBM: the cubic on [t0, t0 + Δt], then T_reg.
    Cubic(Cubic),
}

impl Shaper {
    /// Builds the shaper chosen in the parameters. `t_reg_end` and `dt_reg_end` are the
    /// regenerative command and its rate at t0 + Δt (at the motor speed expected then).
    pub fn from_params(p: &Params, t_reg_end: f64, dt_reg_end: f64) -> Self {
        match p.shaper {
            ShaperKind::Conventional => Shaper::Conventional,
            ShaperKind::Tsrbm => {
                let dt = p.ts_delta_t_s;
                let f0 = p.md_motor_torque_Nm;
                let cubic = match p.ts_form {
                    CubicForm::Smooth => Cubic::hermite(f0, t_reg_end, 0.0, dt_reg_end, dt),
                    CubicForm::Hermite => {
                        let slope = (t_reg_end - f0) / dt;
                        Cubic::hermite(f0, t_reg_end, p.ts_u0 * slope, p.ts_u1 * slope, dt)
                    }
                    CubicForm::Coefficients => Cubic {
                        c: [p.ts_c1, p.ts_c2, p.ts_c3, p.ts_c4],
                        dt,
                    },
                };
                Shaper::Cubic(cubic)
            }
        }
    }

    /// Times after t0 at which the command is not smooth (integration breakpoints).
    pub fn breakpoints(&self, t0: f64) -> Vec<f64> {
        match self {
            Shaper::Conventional => vec![t0],
            Shaper::Cubic(c) => vec![t0, t0 + c.dt],
        }
    }

    /// Motor-torque command and its time derivative at t (branch chosen by `t_branch`).
    /// `t_md` is the MD torque, `t_reg`/`dt_reg` the regenerative command and its rate.
    #[inline]
    pub fn command(&self, t: f64, t_branch: f64, t0: f64, t_md: f64, t_reg: f64, dt_reg: f64) -> (f64, f64) {
        if t_branch < t0 {
            return (t_md, 0.0);
        }
        match self {
            Shaper::Conventional => (t_reg, dt_reg),
            Shaper::Cubic(c) => {
                if t_branch < t0 + c.dt {
                    c.eval(t - t0)
                } else {
                    (t_reg, dt_reg)
                }
            }
        }
    }

    /// The cubic, if this is a TS-RBM shaper.
    pub fn cubic(&self) -> Option<&Cubic> {
        match self {
            Shaper::Cubic(c) => Some(c),
            Shaper::Conventional => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hermite_meets_its_end_conditions() {
        let c = Cubic::hermite(50.0, -21.1, 0.0, -243.9, 0.09);
        let (f0, s0) = c.eval(0.0);
        let (f1, s1) = c.eval(0.09);
        assert!((f0 - 50.0).abs() < 1e-12 && s0.abs() < 1e-12);
        assert!((f1 + 21.1).abs() < 1e-9 && (s1 + 243.9).abs() < 1e-7);
        assert!(c.is_monotone_nonincreasing());
    }

    #[test]
    fn conventional_steps_at_t0() {
        let s = Shaper::Conventional;
        assert_eq!(s.command(0.19, 0.19, 0.2, 50.0, -1.0, -2.0).0, 50.0);
        assert_eq!(s.command(0.2, 0.2, 0.2, 50.0, -1.0, -2.0).0, -1.0);
    }
}
