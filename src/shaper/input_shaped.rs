//! The input-shaped (ZV/ZVD) ramp (Singer & Seering 1990) at the first driveline mode
//! (spec §10, §15.5, §15.8).

use std::f64::consts::PI;

/// Input-shaped ramp: the base command b(t) (the conventional step T_md → T_reg, or a ramp at
/// `base_rate` from T_md until it meets T_reg) convolved with a zero-vibration shaper,
/// T_m(t) = Σ_i A_i b(t − t_i), designed for one mode (f_n, ζ) (Singer & Seering 1990):
/// ZV: A = [1, K]/(1 + K), t = [0, T_d/2]; ZVD: A = [1, 2K, K²]/(1 + K)², t = [0, T_d/2, T_d],
/// with K = exp(−ζπ/√(1 − ζ²)) and T_d = 2π/ω_d, ω_d = 2π f_n √(1 − ζ²).
#[derive(Debug, Clone, PartialEq)]
pub struct InputShaped {
    /// Impulse amplitudes A_i (sum 1).
    pub amplitudes: Vec<f64>,
    /// Impulse times t_i after t0 [s].
    pub times: Vec<f64>,
    /// Mode frequency f_n (undamped) [Hz].
    pub f_hz: f64,
    /// Mode damping ratio ζ [-].
    pub zeta: f64,
    /// Base ramp rate [N·m/s] (0 = step).
    pub base_rate: f64,
    /// Pedal ramp duration T_p [s] (for the breakpoints of the shifted commands).
    pub pedal_ramp: f64,
    /// Time after t0 at which the base ramp meets T_reg (at the initial motor speed) [s].
    pub base_meet: f64,
    /// Shape the whole base command (true), or only the removal of T_md (false).
    pub shape_regen: bool,
}

impl InputShaped {
    /// ZV (`order` = 1) or ZVD (`order` = 2) shaper for a mode of undamped frequency `f_hz` and
    /// damping ratio `zeta`.
    pub fn design(order: u32, f_hz: f64, zeta: f64) -> (Vec<f64>, Vec<f64>) {
        let z = zeta.clamp(0.0, 0.99);
        let wd = 2.0 * PI * f_hz * (1.0 - z * z).sqrt();
        let k = (-z * PI / (1.0 - z * z).sqrt()).exp();
        let half = PI / wd;
        if order >= 2 {
            let s = (1.0 + k) * (1.0 + k);
            (
                vec![1.0 / s, 2.0 * k / s, k * k / s],
                vec![0.0, half, 2.0 * half],
            )
        } else {
            (vec![1.0 / (1.0 + k), k / (1.0 + k)], vec![0.0, half])
        }
    }

    /// Residual vibration of the shaped impulse train for a mode (f_hz, zeta): the amplitude
    /// |Σ A_i e^{ζω_n t_i} e^{iω_d t_i}| relative to that of a unit impulse (0 = cancelled).
    pub fn residual(amplitudes: &[f64], times: &[f64], f_hz: f64, zeta: f64) -> f64 {
        let wn = 2.0 * PI * f_hz;
        let wd = wn * (1.0 - zeta * zeta).sqrt();
        let tn = times.iter().copied().fold(0.0, f64::max);
        let (mut c, mut s) = (0.0, 0.0);
        for (&a, &t) in amplitudes.iter().zip(times) {
            let w = a * (-zeta * wn * (tn - t)).exp();
            c += w * (wd * t).cos();
            s += w * (wd * t).sin();
        }
        (c * c + s * s).sqrt()
    }

    /// The removal of the MD torque for `shape_regen` = false: s = T_md before t0, then a ramp
    /// to 0 at `base_rate` (a step for 0).
    #[inline]
    pub(crate) fn md_part(&self, t: f64, t_branch: f64, t0: f64, t_md: f64) -> (f64, f64) {
        if t_branch < t0 {
            return (t_md, 0.0);
        }
        if self.base_rate <= 0.0 {
            return (0.0, 0.0);
        }
        let rest = t_md.abs() - self.base_rate * (t - t0);
        if t_branch < t0 + t_md.abs() / self.base_rate && rest > 0.0 {
            (t_md.signum() * rest, -t_md.signum() * self.base_rate)
        } else {
            (0.0, 0.0)
        }
    }

    /// The base command b at time t (branch from `t_branch`) given the regenerative command
    /// (value, rate) at that time.
    #[inline]
    pub(crate) fn base(
        &self,
        t: f64,
        t_branch: f64,
        t0: f64,
        t_md: f64,
        reg: (f64, f64),
    ) -> (f64, f64) {
        if t_branch < t0 {
            return (t_md, 0.0);
        }
        if self.base_rate <= 0.0 {
            return reg;
        }
        let tau = t - t0;
        if t_md >= reg.0 {
            let line = t_md - self.base_rate * tau;
            if line > reg.0 {
                (line, -self.base_rate)
            } else {
                reg
            }
        } else {
            let line = t_md + self.base_rate * tau;
            if line < reg.0 {
                (line, self.base_rate)
            } else {
                reg
            }
        }
    }
}
