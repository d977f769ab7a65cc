//! Motor-torque shapers for the motor-driven (MD) → regenerative-braking (RB) transition
//! (spec §7, §15.8), each a small type with its own parameters, selected by the `shaper` key
//! (FMI codes: 0 conventional, 1 TS-RBM cubic, 2 torque-gradient limit, 3 two-stage backlash
//! traversal, 4 input-shaped (ZV/ZVD) ramp, 5 external command):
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
//! independent of the communication step. A [`Shaper`] is the constant design; the running
//! discrete state ([`DiscreteState`]) is owned by the simulation
//! ([`crate::model::RunState::shaper`]) and is part of [`crate::sim::SimState`].
//!
//! **Hydraulic fill** ([`crate::model::Model::apply_hydraulic_fill`], key `hydraulic_fill`): from t0 on the
//! front hydraulic brake makes up the regenerative demand the shaped motor torque does not
//! deliver, i_tot (min(T_m, 0) − T_reg) ≥ 0 at the wheels (with `hydraulic_fill_drive` also a
//! remaining positive drive torque: i_tot (T_m − T_reg)), so the deceleration follows the pedal
//! and the energy cost of shaping shows up as lost regeneration.

//!
//! Files: [`cubic`], [`ramps`] (the stateful shapers), [`input_shaped`].

pub mod cubic;
pub mod input_shaped;
pub mod ramps;

pub use cubic::Cubic;
pub use input_shaped::InputShaped;
pub use ramps::{RateLimit, TwoStage};

use crate::model::vehicle::Vehicle;
use crate::params::{CubicForm, Params, ShaperKind};
use serde::{Deserialize, Serialize};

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

/// The discrete state of a stateful shaper (runtime state of the simulation, part of
/// [`crate::sim::SimState`]).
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

/// The signals the conditions need, at one point (t, y)
/// ([`crate::model::Model::shaper_signals`]).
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

impl Shaper {
    /// Builds the shaper chosen in the parameters. `vehicle` and `omega_sun0` (the initial motor
    /// speed [rad/s]) give the regenerative command at the start of the transition; `reg_end`
    /// = (T_reg, dT_reg/dt) at t0 + Δt at the motor speed expected then (TS-RBM end
    /// conditions); `zv_mode` = (f_n [Hz], ζ) the input-shaped ramp's design mode, resolved by
    /// the caller ([`crate::model::modes::first_driveline_mode`] when `zv_freq_Hz` = 0).
    pub fn from_params(
        p: &Params,
        vehicle: &Vehicle,
        omega_sun0: f64,
        reg_end: (f64, f64),
        zv_mode: (f64, f64),
    ) -> Self {
        let (t_reg_end, dt_reg_end) = reg_end;
        let t0 = p.transition_time_s;
        let t_md = p.md_motor_torque_Nm;
        match p.shaper {
            // External: the command is the input T_m_cmd (RunState::inputs); T_md until set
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
                let reg0 = vehicle.braking(t0, t0, omega_sun0, None).t_reg;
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
                    initial: st,
                })
            }
            ShaperKind::InputShaped => {
                let (f, z) = zv_mode;
                let (a, t) = InputShaped::design(p.zv_order, f, z);
                // meeting time of the base ramp with T_reg at the initial motor speed
                let (v, w) = (vehicle, omega_sun0);
                let base_meet = if p.zv_base_rate_Nm_per_s > 0.0 {
                    let g = |tau: f64| {
                        let r = v.braking(t0 + tau, t0 + tau, w, None).t_reg;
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

    /// Motor-torque command and its time derivative at t (branch chosen by `t_branch`) in the
    /// discrete state `st` (`None`: the initial state). `t_md` is the MD torque, `t_reg`/`dt_reg`
    /// the regenerative command and its rate. (The input-shaped ramp needs the command at
    /// earlier times: [`crate::model::Model::shaper_torque`].)
    #[allow(clippy::too_many_arguments)]
    #[inline]
    pub fn command(
        &self,
        st: Option<&DiscreteState>,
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
            Shaper::RateLimit(r) => r.command(st.unwrap_or(&r.initial), t, t_reg, dt_reg),
            Shaper::TwoStage(w) => w.command(st.unwrap_or(&w.initial), t, t_reg, dt_reg),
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

    /// The discrete state at the start of a run, for the stateful shapers (`None` for the
    /// stateless ones).
    pub fn initial_state(&self) -> Option<DiscreteState> {
        match self {
            Shaper::RateLimit(r) => Some(r.initial),
            Shaper::TwoStage(w) => Some(w.initial),
            _ => None,
        }
    }

    /// The conditions that end the mode of the discrete state `st` at time `t` (none before t0).
    /// Returns the array and the number of valid entries.
    pub fn conditions(
        &self,
        st: Option<&DiscreteState>,
        t: f64,
        t0: f64,
    ) -> ([Condition; 2], usize) {
        let none = [Condition::MeetsCommand; 2];
        if t < t0 {
            return (none, 0);
        }
        match self {
            Shaper::RateLimit(r) => r.conditions(st.unwrap_or(&r.initial)),
            Shaper::TwoStage(w) => w.conditions(st.unwrap_or(&w.initial)),
            _ => (none, 0),
        }
    }

    /// Value g of a condition at the signals `s` in the discrete state `st` (the condition
    /// fires at g ≤ 0).
    pub fn condition_value(&self, st: Option<&DiscreteState>, c: Condition, s: &Signals) -> f64 {
        match c {
            Condition::CoastContact => s.coast_margin,
            Condition::SlipBelow(th) => s.slip_speed + th,
            Condition::SlipAbove(th) => -(s.slip_speed + th),
            Condition::CommandRateAbove(r) => r - s.dt_reg.abs(),
            Condition::MeetsCommand => {
                let (d, rate) = match self {
                    Shaper::RateLimit(r) => (st.unwrap_or(&r.initial), r.rate),
                    Shaper::TwoStage(w) => (st.unwrap_or(&w.initial), w.rate2),
                    _ => return 1.0,
                };
                let (l, _) = ramps::line(d, rate, s.t);
                d.dir * (s.t_reg - l)
            }
        }
    }

    /// Time of the next timed mode change in the discrete state `st`, if any.
    pub fn next_time_switch(&self, st: Option<&DiscreteState>) -> Option<f64> {
        match self {
            Shaper::TwoStage(w) => w.next_time_switch(st.unwrap_or(&w.initial)),
            _ => None,
        }
    }

    /// Applies to `st` the timed mode change due at `t` ([`Shaper::next_time_switch`]).
    pub fn on_time(&self, st: &mut DiscreteState, t: f64, s: &Signals) {
        if let Shaper::TwoStage(w) = self {
            w.on_time(st, t, s);
        }
    }

    /// Applies to `st` the mode change of condition `c`, which fired at `t`.
    pub fn on_condition(&self, st: &mut DiscreteState, c: Condition, t: f64, s: &Signals) {
        match self {
            Shaper::RateLimit(r) => r.on_condition(st, c, t, s),
            Shaper::TwoStage(w) => w.on_condition(st, c, t, s),
            _ => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::vehicle::Vehicle;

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
        assert_eq!(s.command(None, 0.19, 0.19, 0.2, 50.0, -1.0, -2.0).0, 50.0);
        assert_eq!(s.command(None, 0.2, 0.2, 0.2, 50.0, -1.0, -2.0).0, -1.0);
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
        let v = Vehicle::new(&p, 4.3 * (1.0 + 111.0 / 61.0));
        let s = Shaper::from_params(&p, &v, 900.0, (0.0, 0.0), (7.0, 0.0));
        let mut st = s.initial_state().unwrap();
        let (c, n) = s.conditions(Some(&st), 0.1, 0.2);
        assert_eq!(n, 0, "{c:?}");
        let (c, n) = s.conditions(Some(&st), 0.2, 0.2);
        assert_eq!((n, c[0]), (1, Condition::CoastContact));
        let sig = Signals {
            t: 0.21,
            coast_margin: 1e-6,
            ..Default::default()
        };
        assert!(s.condition_value(Some(&st), c[0], &sig) > 0.0);
        // Ramp1 ends at t0 + (50 + 3)/1000
        assert!((s.next_time_switch(Some(&st)).unwrap() - 0.253).abs() < 1e-12);
        s.on_time(&mut st, 0.253, &sig);
        assert_eq!(st.mode, Mode::Hold);
        s.on_condition(&mut st, Condition::CoastContact, 0.27, &sig);
        assert_eq!(st.mode, Mode::Delay);
        assert!((s.next_time_switch(Some(&st)).unwrap() - 0.28).abs() < 1e-12);
        s.on_time(
            &mut st,
            0.28,
            &Signals {
                t_reg: -20.0,
                ..sig
            },
        );
        assert_eq!((st.mode, st.dir), (Mode::Ramp2, -1.0));
        // the design is untouched: a new run starts in Ramp1
        assert_eq!(s.initial_state().unwrap().mode, Mode::Ramp1);
    }
}
