//! Motor-torque shapers for the motor-driven (MD) → regenerative-braking (RB) transition
//! (spec §7, §15.8), each a small type with its own parameters, selected by the `shaper` key
//! (FMI codes: 0 conventional, 1 TS-RBM cubic, 2 torque-gradient limit, 3 two-stage backlash
//! traversal, 4 input-shaped (ZV/ZVD) ramp):
//!
//! * [`Shaper::Conventional`]: the instantaneous step T_md → T_reg at t0 (spec §7).
//! * [`Cubic`]: the TS-RBM cubic of [W21] Eq. 19 on [t0, t0 + Δt], in the Hermite (Δt, u0, u1)
//!   or the paper's c1..c4 form (spec §7).
//! * [`RateLimit`]: |dT_m/dt| ≤ R from t0 on, towards T_reg, then tracking T_reg subject to the
//!   same limit (a true rate limiter, with discrete state).
//! * [`TwoStage`]: ramp to a small torque, hold until the lash is crossed (+ a delay), ramp onto
//!   T_reg (spec §15.8), with a model-internal, a speed-based (controller-observable) or a timed
//!   crossing detection.
//! * [`InputShaped`]: a zero-vibration (ZV) or ZVD shaper at the first driveline mode
//!   (modal analysis, spec §10/§15.5) convolving a base step or ramp.
//!
//! **Discrete state.** The rate limiter and the two-stage shaper switch mode on conditions of
//! the state (the line meets T_reg, the last sun mesh reaches its coast flank, the slip speed
//! crosses a threshold). Each mode lists its [`Condition`]s; [`crate::sim::Simulation`] adds
//! them as event functions of the integrator, stops at the located root, switches the mode
//! ([`Shaper::on_condition`]) and restarts the integrator there as at a breakpoint. Timed mode
//! changes ([`Shaper::next_time_switch`]) are breakpoints too. The result is deterministic and
//! independent of the communication step. The discrete state ([`DiscreteState`]) is part of
//! [`crate::sim::SimState`].
//!
//! **Hydraulic fill** ([`Model::apply_hydraulic_fill`], key `hydraulic_fill`): from t0 on the
//! front hydraulic brake makes up the regenerative demand the shaped motor torque does not
//! deliver, i_tot (min(T_m, 0) − T_reg) ≥ 0 at the wheels (with `hydraulic_fill_drive` also a
//! remaining positive drive torque: i_tot (T_m − T_reg)), so the deceleration follows the pedal
//! and the energy cost of shaping shows up as lost regeneration.

use crate::model::{Layout, Model};
use crate::params::{CubicForm, LashDetection, Params, ShaperKind};
use crate::vehicle::{Braking, Vehicle};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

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

/// Discrete mode of a stateful shaper ([`RateLimit`], [`TwoStage`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Mode {
    /// Straight line from (t_anchor, torque_anchor) at the limited rate towards T_reg.
    Limited,
    /// Two-stage: first ramp T_md → hold torque.
    Ramp1,
    /// Two-stage: holding the small torque until the lash crossing is detected.
    Hold,
    /// Two-stage: still holding, for the delay after the detected crossing.
    Delay,
    /// Two-stage: second ramp hold torque → T_reg.
    Ramp2,
    /// T_m = T_reg.
    Tracking,
}

/// The discrete state of a stateful shaper (part of [`crate::sim::SimState`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DiscreteState {
    /// Current mode.
    pub mode: Mode,
    /// Start time of the current ramp or mode [s].
    pub t_anchor: f64,
    /// Torque at `t_anchor` [N·m].
    pub torque_anchor: f64,
    /// Ramp direction: −1 down, +1 up.
    pub dir: f64,
    /// End of a timed mode (hold time-out or time detection, delay) [s].
    pub t_until: Option<f64>,
    /// Time of the detected lash crossing [s].
    pub t_detect: Option<f64>,
    /// Speed detection armed (the slip speed has fallen below −threshold).
    pub armed: bool,
}

/// A condition on the state that ends a mode: it fires when its value g ([`Shaper::condition_value`])
/// reaches g ≤ 0 from g > 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Condition {
    /// Every sun mesh in coast-flank contact: g = max_n δ_sn + Δb (spec §15.4 t_lash).
    CoastContact,
    /// The slip speed falls below −threshold: g = (ω_s − i_tot ω_w) + threshold.
    SlipBelow(f64),
    /// The slip speed comes back above −threshold: g = −((ω_s − i_tot ω_w) + threshold).
    SlipAbove(f64),
    /// The ramp line reaches the regenerative command: g = dir (T_reg − line(t)).
    MeetsCommand,
    /// The command moves faster than the limit R: g = R − |dT_reg/dt|.
    CommandRateAbove(f64),
}

/// The signals the conditions need, at one point (t, y) ([`Model::shaper_signals`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Signals {
    /// Time [s].
    pub t: f64,
    /// max_n δ_sn + Δb_s [m]: < 0 when every sun mesh is in coast-flank contact.
    pub coast_margin: f64,
    /// Motor-to-wheel slip speed ω_s − i_tot ω_w at the motor [rad/s] (ω_w: final-drive output).
    pub slip_speed: f64,
    /// Regenerative command T_reg [N·m].
    pub t_reg: f64,
    /// dT_reg/dt [N·m/s].
    pub dt_reg: f64,
}

/// Torque-gradient (rate) limit (spec §15.8 "rate limit"): from t0 on, T_m moves towards T_reg
/// at |dT_m/dt| = R; once it meets T_reg it tracks it for as long as |dT_reg/dt| ≤ R, and falls
/// back onto the limited line when T_reg moves faster.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RateLimit {
    /// Rate limit R [N·m/s].
    pub rate: f64,
    /// Discrete state.
    pub state: DiscreteState,
    initial: DiscreteState,
}

/// Two-stage backlash traversal (spec §15.8): ramp at `rate1` to `hold_torque`, hold it until the
/// lash crossing is detected, hold `delay` longer, then ramp at `rate2` onto T_reg and track it.
///
/// Detection ([`LashDetection`]):
/// * `model`: the instant the last sun mesh reaches its coast flank (δ_sn < −Δb for every n,
///   the §15.4 t_lash): what the reference implementation used; a controller cannot see it.
/// * `speed`: a controller-observable rule on the motor-to-wheel slip speed
///   Δω = ω_s − i_tot ω_w (motor resolver and the output speed ω_w of the gear train: the wheel
///   speed of the paper set, the final-drive output on the compliant set). While the gears fly
///   through the lash the motor falls behind the wheel side (Δω < 0, the rotor decelerating
///   freely under the negative hold torque); the coast-flank impact stops the relative motion.
///   The rule: the detection is *armed* when Δω < −θ (θ = `lash_speed_threshold_rad_per_s`) and
///   *fires* when Δω comes back above −θ/2 (hysteresis against mesh-frequency ripple). Both
///   crossings are located as events.
/// * `time`: open loop, the ramp starts `lash_hold_time_s` after the hold began (no delay added).
///
/// The detection is active from t0 on (also during the first ramp); a crossing detected before
/// the hold torque is reached releases the second ramp at max(end of ramp 1, t_detect + delay).
/// `hold_max` is a controller time-out: the second ramp starts at the latest `hold_max` after
/// the hold began.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TwoStage {
    /// Rate of the first ramp [N·m/s].
    pub rate1: f64,
    /// Held torque [N·m].
    pub hold_torque: f64,
    /// Rate of the second ramp [N·m/s].
    pub rate2: f64,
    /// Delay after the detected crossing [s].
    pub delay: f64,
    /// Detection.
    pub detection: LashDetection,
    /// Hold duration for `time` detection [s].
    pub hold_time: f64,
    /// Hold time-out [s].
    pub hold_max: f64,
    /// Slip-speed threshold θ for `speed` detection [rad/s].
    pub speed_threshold: f64,
    /// Discrete state.
    pub state: DiscreteState,
    initial: DiscreteState,
}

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
    fn md_part(&self, t: f64, t_branch: f64, t0: f64, t_md: f64) -> (f64, f64) {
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
    fn base(&self, t: f64, t_branch: f64, t0: f64, t_md: f64, reg: (f64, f64)) -> (f64, f64) {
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

/// A motor-torque transition profile (spec §7, §15.8).
#[derive(Debug, Clone, PartialEq)]
pub enum Shaper {
    /// Conventional RBM: T_m = T_md before t0, T_reg from t0 on (instantaneous step).
    Conventional,
    /// TS-RBM: the cubic on [t0, t0 + Δt], then T_reg.
    Cubic(Cubic),
    /// Torque-gradient limit.
    RateLimit(RateLimit),
    /// Two-stage backlash traversal.
    TwoStage(TwoStage),
    /// ZV/ZVD input-shaped ramp.
    InputShaped(InputShaped),
}

/// The regenerative command and its rate at the start of the transition and the time after t0
/// at which a line from T_md at `rate` meets it, at the initial motor speed (spec §7).
fn command_at_start(p: &Params) -> (Vehicle, f64) {
    let i_tot = p.final_drive_ratio * (1.0 + p.z_ring as f64 / p.z_sun as f64);
    let v = Vehicle::new(p, i_tot);
    let omega_s = p.initial_speed_kmh / 3.6 / p.wheel_radius_m * i_tot;
    (v, omega_s)
}

/// First oscillatory driveline mode (f_n [Hz], ζ) of the parameters (modal analysis: damped
/// modes of the Jacobian, spec §15.5; the paper set's 174 Hz mode of §10 likewise).
pub fn first_driveline_mode(p: &Params) -> Option<(f64, f64)> {
    let mut q = p.clone();
    q.shaper = ShaperKind::Conventional;
    let modes = crate::modes::damped_modes(&q).ok()?;
    modes
        .iter()
        .find(|m| m.f_hz > 0.1)
        .map(|m| (m.f_hz, m.zeta))
}

impl Shaper {
    /// Builds the shaper chosen in the parameters. `t_reg_end` and `dt_reg_end` are the
    /// regenerative command and its rate at t0 + Δt (at the motor speed expected then).
    pub fn from_params(p: &Params, t_reg_end: f64, dt_reg_end: f64) -> Self {
        let t0 = p.transition_time_s;
        let t_md = p.md_motor_torque_Nm;
        match p.shaper {
            // External: the command is the input T_m_cmd (Model::t_m_input); T_md until set
            ShaperKind::Conventional | ShaperKind::External => Shaper::Conventional,
            ShaperKind::Tsrbm => {
                let dt = p.ts_delta_t_s;
                let f0 = t_md;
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
            ShaperKind::RateLimit => {
                let (v, w) = command_at_start(p);
                let reg0 = v.braking(t0, t0, w).t_reg;
                let st = DiscreteState {
                    mode: if reg0 == t_md {
                        Mode::Tracking
                    } else {
                        Mode::Limited
                    },
                    t_anchor: t0,
                    torque_anchor: t_md,
                    dir: if reg0 < t_md { -1.0 } else { 1.0 },
                    t_until: None,
                    t_detect: None,
                    armed: false,
                };
                Shaper::RateLimit(RateLimit {
                    rate: p.rate_limit_Nm_per_s,
                    state: st,
                    initial: st,
                })
            }
            ShaperKind::TwoStage => {
                let hold = p.lash_hold_torque_Nm;
                let st = DiscreteState {
                    mode: Mode::Ramp1,
                    t_anchor: t0,
                    torque_anchor: t_md,
                    dir: if hold < t_md { -1.0 } else { 1.0 },
                    t_until: Some(t0 + (t_md - hold).abs() / p.lash_rate1_Nm_per_s),
                    t_detect: None,
                    armed: false,
                };
                Shaper::TwoStage(TwoStage {
                    rate1: p.lash_rate1_Nm_per_s,
                    hold_torque: hold,
                    rate2: p.lash_rate2_Nm_per_s,
                    delay: p.lash_delay_s,
                    detection: p.lash_detection,
                    hold_time: p.lash_hold_time_s,
                    hold_max: p.lash_hold_max_s,
                    speed_threshold: p.lash_speed_threshold_rad_per_s,
                    state: st,
                    initial: st,
                })
            }
            ShaperKind::InputShaped => {
                let (f, z) = if p.zv_freq_Hz > 0.0 {
                    (p.zv_freq_Hz, p.zv_damping_ratio)
                } else {
                    first_driveline_mode(p).unwrap_or((7.0, 0.0))
                };
                let (a, t) = InputShaped::design(p.zv_order, f, z);
                // meeting time of the base ramp with T_reg at the initial motor speed
                let (v, w) = command_at_start(p);
                let base_meet = if p.zv_base_rate_Nm_per_s > 0.0 {
                    let g = |tau: f64| {
                        let r = v.braking(t0 + tau, t0 + tau, w).t_reg;
                        (t_md - r).signum() * (t_md - r) - p.zv_base_rate_Nm_per_s * tau
                    };
                    let (mut lo, mut hi) = (0.0, 10.0);
                    if g(hi) > 0.0 {
                        f64::INFINITY
                    } else {
                        for _ in 0..80 {
                            let mid = 0.5 * (lo + hi);
                            if g(mid) > 0.0 {
                                lo = mid;
                            } else {
                                hi = mid;
                            }
                        }
                        hi
                    }
                } else {
                    0.0
                };
                Shaper::InputShaped(InputShaped {
                    amplitudes: a,
                    times: t,
                    f_hz: f,
                    zeta: z,
                    base_rate: p.zv_base_rate_Nm_per_s,
                    pedal_ramp: p.pedal_ramp_s,
                    base_meet: if p.zv_shape_regen {
                        base_meet
                    } else if p.zv_base_rate_Nm_per_s > 0.0 {
                        t_md.abs() / p.zv_base_rate_Nm_per_s
                    } else {
                        0.0
                    },
                    shape_regen: p.zv_shape_regen,
                })
            }
        }
    }

    /// Times at which the command is not smooth (integration breakpoints); timed mode changes of
    /// the stateful shapers come from [`Shaper::next_time_switch`].
    pub fn breakpoints(&self, t0: f64) -> Vec<f64> {
        match self {
            Shaper::Conventional | Shaper::RateLimit(_) | Shaper::TwoStage(_) => vec![t0],
            Shaper::Cubic(c) => vec![t0, t0 + c.dt],
            Shaper::InputShaped(z) => {
                let mut b = Vec::new();
                b.push(t0 + z.pedal_ramp);
                for &ti in &z.times {
                    b.push(t0 + ti);
                    if z.shape_regen {
                        b.push(t0 + ti + z.pedal_ramp);
                    }
                    if z.base_meet.is_finite() && z.base_meet > 0.0 {
                        b.push(t0 + ti + z.base_meet);
                    }
                }
                b.sort_by(|x, y| x.total_cmp(y));
                b.dedup();
                b
            }
        }
    }

    /// Motor-torque command and its time derivative at t (branch chosen by `t_branch`).
    /// `t_md` is the MD torque, `t_reg`/`dt_reg` the regenerative command and its rate.
    /// (The input-shaped ramp needs the command at earlier times: [`Model::shaper_torque`].)
    #[inline]
    pub fn command(
        &self,
        t: f64,
        t_branch: f64,
        t0: f64,
        t_md: f64,
        t_reg: f64,
        dt_reg: f64,
    ) -> (f64, f64) {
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
            Shaper::RateLimit(r) => {
                let s = &r.state;
                match s.mode {
                    Mode::Tracking => (t_reg, dt_reg),
                    _ => line(s, r.rate, t),
                }
            }
            Shaper::TwoStage(w) => {
                let s = &w.state;
                match s.mode {
                    Mode::Ramp1 => line(s, w.rate1, t),
                    Mode::Hold | Mode::Delay => (w.hold_torque, 0.0),
                    Mode::Ramp2 | Mode::Limited => line(s, w.rate2, t),
                    Mode::Tracking => (t_reg, dt_reg),
                }
            }
            // without the shifted commands: the undelayed part only (see Model::shaper_torque)
            Shaper::InputShaped(z) => {
                let b = z.base(t, t_branch, t0, t_md, (t_reg, dt_reg));
                (b.0, b.1)
            }
        }
    }

    /// The cubic, if this is a TS-RBM shaper.
    pub fn cubic(&self) -> Option<&Cubic> {
        match self {
            Shaper::Cubic(c) => Some(c),
            _ => None,
        }
    }

    /// The discrete state, for the stateful shapers.
    pub fn discrete(&self) -> Option<&DiscreteState> {
        match self {
            Shaper::RateLimit(r) => Some(&r.state),
            Shaper::TwoStage(w) => Some(&w.state),
            _ => None,
        }
    }

    /// Replaces the discrete state (restore of a snapshot); `None` = the initial state.
    pub fn set_discrete(&mut self, s: Option<DiscreteState>) {
        match self {
            Shaper::RateLimit(r) => r.state = s.unwrap_or(r.initial),
            Shaper::TwoStage(w) => w.state = s.unwrap_or(w.initial),
            _ => {}
        }
    }

    /// The conditions that end the current mode at time `t` (none before t0). Returns the
    /// array and the number of valid entries.
    pub fn conditions(&self, t: f64, t0: f64) -> ([Condition; 2], usize) {
        let none = [Condition::MeetsCommand; 2];
        if t < t0 {
            return (none, 0);
        }
        match self {
            Shaper::RateLimit(r) => match r.state.mode {
                Mode::Tracking => (
                    [Condition::CommandRateAbove(r.rate), Condition::MeetsCommand],
                    1,
                ),
                _ => (none, 1),
            },
            Shaper::TwoStage(w) => {
                let s = &w.state;
                let detecting = matches!(s.mode, Mode::Ramp1 | Mode::Hold) && s.t_detect.is_none();
                let det = match w.detection {
                    LashDetection::Model => Some(Condition::CoastContact),
                    LashDetection::Speed if s.armed => {
                        Some(Condition::SlipAbove(0.5 * w.speed_threshold))
                    }
                    LashDetection::Speed => Some(Condition::SlipBelow(w.speed_threshold)),
                    LashDetection::Time => None,
                };
                match (s.mode, det) {
                    (Mode::Ramp2, _) => (none, 1),
                    (_, Some(c)) if detecting => ([c, c], 1),
                    _ => (none, 0),
                }
            }
            _ => (none, 0),
        }
    }

    /// Value g of a condition at the signals `s` (the condition fires at g ≤ 0).
    pub fn condition_value(&self, c: Condition, s: &Signals) -> f64 {
        match c {
            Condition::CoastContact => s.coast_margin,
            Condition::SlipBelow(th) => s.slip_speed + th,
            Condition::SlipAbove(th) => -(s.slip_speed + th),
            Condition::CommandRateAbove(r) => r - s.dt_reg.abs(),
            Condition::MeetsCommand => match self.discrete() {
                Some(d) => {
                    let rate = match self {
                        Shaper::RateLimit(r) => r.rate,
                        Shaper::TwoStage(w) => w.rate2,
                        _ => 0.0,
                    };
                    let (l, _) = line(d, rate, s.t);
                    d.dir * (s.t_reg - l)
                }
                None => 1.0,
            },
        }
    }

    /// Time of the next timed mode change after the current mode began, if any.
    pub fn next_time_switch(&self) -> Option<f64> {
        match self {
            Shaper::TwoStage(w) => match w.state.mode {
                Mode::Ramp1 | Mode::Hold | Mode::Delay => w.state.t_until,
                _ => None,
            },
            _ => None,
        }
    }

    /// Applies the timed mode change due at `t` ([`Shaper::next_time_switch`]).
    pub fn on_time(&mut self, t: f64, s: &Signals) {
        if let Shaper::TwoStage(w) = self {
            let st = &mut w.state;
            match st.mode {
                Mode::Ramp1 => {
                    // hold torque reached
                    st.mode = Mode::Hold;
                    st.t_anchor = t;
                    st.torque_anchor = w.hold_torque;
                    st.t_until = Some(match w.detection {
                        LashDetection::Time => t + w.hold_time.min(w.hold_max),
                        _ => t + w.hold_max,
                    });
                    if let Some(td) = st.t_detect {
                        let release = td + w.delay;
                        if release > t {
                            st.mode = Mode::Delay;
                            st.t_until = Some(release);
                        } else {
                            start_ramp2(w, t, s);
                        }
                    }
                }
                Mode::Hold | Mode::Delay => start_ramp2(w, t, s),
                _ => {}
            }
        }
    }

    /// Applies the mode change of condition `c`, which fired at `t`.
    pub fn on_condition(&mut self, c: Condition, t: f64, s: &Signals) {
        match self {
            Shaper::RateLimit(r) => {
                let st = &mut r.state;
                match (st.mode, c) {
                    (Mode::Limited, Condition::MeetsCommand) => st.mode = Mode::Tracking,
                    (Mode::Tracking, Condition::CommandRateAbove(_)) => {
                        st.mode = Mode::Limited;
                        st.t_anchor = t;
                        st.torque_anchor = s.t_reg;
                        st.dir = if s.dt_reg < 0.0 { -1.0 } else { 1.0 };
                    }
                    _ => {}
                }
            }
            Shaper::TwoStage(w) => match (w.state.mode, c) {
                (Mode::Ramp2, Condition::MeetsCommand) => w.state.mode = Mode::Tracking,
                (_, Condition::SlipBelow(_)) => w.state.armed = true,
                (Mode::Ramp1, Condition::CoastContact | Condition::SlipAbove(_)) => {
                    w.state.t_detect = Some(t)
                }
                (Mode::Hold, Condition::CoastContact | Condition::SlipAbove(_)) => {
                    w.state.t_detect = Some(t);
                    if w.delay > 0.0 {
                        w.state.mode = Mode::Delay;
                        w.state.t_until = Some(t + w.delay);
                    } else {
                        start_ramp2(w, t, s);
                    }
                }
                _ => {}
            },
            _ => {}
        }
    }
}

/// The ramp line of a mode: torque_anchor + dir · rate · (t − t_anchor), and its slope.
#[inline]
fn line(s: &DiscreteState, rate: f64, t: f64) -> (f64, f64) {
    (
        s.torque_anchor + s.dir * rate * (t - s.t_anchor),
        s.dir * rate,
    )
}

fn start_ramp2(w: &mut TwoStage, t: f64, s: &Signals) {
    let st = &mut w.state;
    st.mode = Mode::Ramp2;
    st.t_anchor = t;
    st.torque_anchor = w.hold_torque;
    st.dir = if s.t_reg < w.hold_torque { -1.0 } else { 1.0 };
    st.t_until = None;
}

impl Model {
    /// Motor-torque command of the shaper at (t, t_branch) and motor speed ω_s, given the
    /// braking quantities `b` at t (before the motor envelope). The input-shaped ramp evaluates
    /// the regenerative command at the shifted times t − t_i.
    #[inline]
    pub fn shaper_torque(&self, t: f64, t_branch: f64, omega_sun: f64, b: &Braking) -> (f64, f64) {
        match &self.shaper {
            Shaper::InputShaped(z) if !z.shape_regen => {
                // T_reg unshaped, only the removal of T_md convolved with the impulses
                if t_branch < self.t0 {
                    return (self.t_md, 0.0);
                }
                let (mut v, mut dv) = (b.t_reg, b.dt_reg);
                for (&a, &ti) in z.amplitudes.iter().zip(&z.times) {
                    let (x, dx) = z.md_part(t - ti, t_branch - ti, self.t0, self.t_md);
                    v += a * x;
                    dv += a * dx;
                }
                (v, dv)
            }
            Shaper::InputShaped(z) => {
                if t_branch < self.t0 {
                    return (self.t_md, 0.0);
                }
                let (mut v, mut dv) = (0.0, 0.0);
                for (&a, &ti) in z.amplitudes.iter().zip(&z.times) {
                    let reg = if ti == 0.0 {
                        (b.t_reg, b.dt_reg)
                    } else {
                        let bb = self.vehicle.braking(t - ti, t_branch - ti, omega_sun);
                        (bb.t_reg, bb.dt_reg)
                    };
                    let (x, dx) = z.base(t - ti, t_branch - ti, self.t0, self.t_md, reg);
                    v += a * x;
                    dv += a * dx;
                }
                (v, dv)
            }
            s => s.command(t, t_branch, self.t0, self.t_md, b.t_reg, b.dt_reg),
        }
    }

    /// Hydraulic fill (key `hydraulic_fill`): from t0 on, adds to the front hydraulic torque the
    /// regenerative demand the motor does not deliver, i_tot (min(T_m, 0) − T_reg) when positive
    /// (with `hydraulic_fill_drive`: i_tot (T_m − T_reg)), at the wheels [N·m].
    #[inline]
    pub fn apply_hydraulic_fill(&self, t_branch: f64, b: &mut Braking, t_m: f64, dt_m: f64) {
        if !self.params.hydraulic_fill || t_branch < self.t0 {
            return;
        }
        let (tm, dtm) = if self.params.hydraulic_fill_drive || t_m < 0.0 {
            (t_m, dt_m)
        } else {
            (0.0, 0.0)
        };
        let gap = tm - b.t_reg;
        if gap > 0.0 {
            let fill = self.i_tot * gap;
            let dfill = self.i_tot * (dtm - b.dt_reg);
            b.t_hyd_front += fill;
            b.t_hyd += fill;
            b.dt_hyd += dfill;
        }
    }

    /// The signals of the shaper conditions at (t, y) (branch of the braking command from
    /// `t_branch`): coast-flank margin of the sun meshes, slip speed ω_s − i_tot ω_w, T_reg.
    pub fn shaper_signals(&self, t: f64, t_branch: f64, y: &[f64]) -> Signals {
        let l = &self.layout;
        let nq = l.nq;
        let e_s = y[Layout::ES];
        let mut dmax = f64::NEG_INFINITY;
        for i in 0..l.n {
            dmax = dmax.max(self.r_bs * e_s + self.r_bp * y[Layout::EP + i]);
        }
        let w_c = y[nq + Layout::PC];
        let w_s = y[nq + Layout::ES] + (1.0 + self.rho) * w_c;
        let w_w = y[nq + l.ew()] + w_c / self.i0;
        let b = self.vehicle.braking(t, t_branch, w_s);
        Signals {
            t,
            coast_margin: dmax + self.db_s,
            slip_speed: w_s - self.i_tot * w_w,
            t_reg: b.t_reg,
            dt_reg: b.dt_reg,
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

    /// ZV and ZVD: amplitudes sum to 1, and the residual vibration of the impulse train vanishes
    /// for the design mode, undamped and damped (Singer & Seering 1990).
    #[test]
    fn zv_impulses_sum_to_one_and_cancel_the_mode() {
        for order in [1, 2] {
            for (f, z) in [(7.0, 0.0), (6.98, 0.27), (174.0, 0.05)] {
                let (a, t) = InputShaped::design(order, f, z);
                assert!((a.iter().sum::<f64>() - 1.0).abs() < 1e-14);
                assert!(a.iter().all(|&x| x > 0.0));
                let r = InputShaped::residual(&a, &t, f, z);
                assert!(r < 1e-12, "order {order}, f {f}, zeta {z}: residual {r}");
                // an unshaped step leaves the full amplitude; a detuned ZV leaves some
                assert!((InputShaped::residual(&[1.0], &[0.0], f, z) - 1.0).abs() < 1e-14);
                assert!(InputShaped::residual(&a, &t, 1.3 * f, z) > 0.05);
            }
        }
        // ZVD is more robust to a frequency error than ZV (flat residual curve)
        let (a1, t1) = InputShaped::design(1, 7.0, 0.27);
        let (a2, t2) = InputShaped::design(2, 7.0, 0.27);
        assert!(
            InputShaped::residual(&a2, &t2, 8.0, 0.27) < InputShaped::residual(&a1, &t1, 8.0, 0.27)
        );
        // ZV half period at 7 Hz, ζ = 0: 1/14 s
        assert!((t1[1] - 0.5 / (7.0 * (1.0f64 - 0.27 * 0.27).sqrt())).abs() < 1e-12);
    }

    #[test]
    fn conditions_fire_from_positive_values() {
        let mut p = Params::reference();
        p.shaper = ShaperKind::TwoStage;
        let mut s = Shaper::from_params(&p, 0.0, 0.0);
        let (c, n) = s.conditions(0.1, 0.2);
        assert_eq!(n, 0, "{c:?}");
        let (c, n) = s.conditions(0.2, 0.2);
        assert_eq!((n, c[0]), (1, Condition::CoastContact));
        let sig = Signals {
            t: 0.21,
            coast_margin: 1e-6,
            ..Default::default()
        };
        assert!(s.condition_value(c[0], &sig) > 0.0);
        // Ramp1 ends at t0 + (50 + 3)/1000
        assert!((s.next_time_switch().unwrap() - 0.253).abs() < 1e-12);
        s.on_time(0.253, &sig);
        assert_eq!(s.discrete().unwrap().mode, Mode::Hold);
        s.on_condition(Condition::CoastContact, 0.27, &sig);
        assert_eq!(s.discrete().unwrap().mode, Mode::Delay);
        assert!((s.next_time_switch().unwrap() - 0.28).abs() < 1e-12);
        s.on_time(
            0.28,
            &Signals {
                t_reg: -20.0,
                ..sig
            },
        );
        let d = *s.discrete().unwrap();
        assert_eq!((d.mode, d.dir), (Mode::Ramp2, -1.0));
        s.set_discrete(None);
        assert_eq!(s.discrete().unwrap().mode, Mode::Ramp1);
    }
}
