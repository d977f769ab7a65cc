//! The braking quantities and the motor command at one instant (spec §7, §8, §17.2, §18): the
//! braking demand and its electric/hydraulic split, the shaper or driver command, the motor
//! envelope and the hydraulic fill, for the model and the rigid reference (which shares the
//! speed-independent terms with the model). Called by the right-hand side ([`super::rhs`]) and
//! the stick/slip quantities ([`super::friction`]).

use super::run_state::RunState;
use super::vehicle::{BrakeForces, Braking};
use super::Model;
use crate::shaper::Shaper;

/// The terms of the model's braking and motor command at one instant that the rigid
/// reference shares (§8): the speed-independent braking forces and, for its reuse, the
/// command before the envelope with the T_reg, Ṫ_reg (bits) it was computed from.
#[derive(Debug, Clone, Copy)]
pub(super) struct Shared {
    /// The braking forces of the instant (speed-independent).
    pub(super) forces: BrakeForces,
    /// T_reg, Ṫ_reg (bits) the command was computed from.
    reg: (u64, u64),
    /// The command before the envelope and its rate.
    raw: (f64, f64),
    /// The brake actuator's state rates ([dx_F, dx_R], dT_F/dt, dT_R/dt) of the instant, from
    /// [`Model::apply_brake_actuator`] (zeros without the actuator), for the right-hand side.
    pub(super) actuator_rates: ([f64; 2], f64, f64),
    /// dE_def/dt of the shaping-aware blending (§21.2, Eq. 21.5) [W] (0 without it).
    pub(super) deficit_rate: f64,
}

impl Model {
    /// The braking quantities (§7, with the hydraulic fill of the shaped torque), the motor
    /// torque command and the applied motor torque (T_m, dT_m/dt: the command, or the lagged
    /// state) at (t, y) for the motor speed `w_s`: shared by the right-hand side and the
    /// friction quantities of the stick/slip events (§17.1).
    #[inline(always)]
    pub(super) fn braking_and_motor(
        &self,
        run: &RunState,
        t: f64,
        t_branch: f64,
        w_s: f64,
        y: &[f64],
    ) -> (Braking, f64, (f64, f64)) {
        let (braking, t_cmd, tm, _) = self.braking_and_motor_shared(run, t, t_branch, w_s, y);
        (braking, t_cmd, tm)
    }

    /// [`Model::braking_and_motor`] and the terms the rigid reference can share at the same
    /// instant ([`Shared`]).
    #[inline(always)]
    pub(super) fn braking_and_motor_shared(
        &self,
        run: &RunState,
        t: f64,
        t_branch: f64,
        w_s: f64,
        y: &[f64],
    ) -> (Braking, f64, (f64, f64), Shared) {
        let forces = self
            .vehicle
            .brake_forces(t, t_branch, run.inputs.brake_pedal.as_ref());
        let mut braking = self.vehicle.braking_at(&forces, w_s);
        let raw = self.command_before_envelope(run, t, t_branch, w_s, &braking);
        let (t_cmd, dt_cmd) = self.envelope(
            self.with_recovery(raw, t, t_branch, w_s, &braking, y),
            w_s,
            &braking,
        );
        let (t_m, dt_m) = match self.layout.lag {
            Some(il) => (y[il], (t_cmd - y[il]) / self.lag),
            None => (t_cmd, dt_cmd),
        };
        let reg = (braking.t_reg.to_bits(), braking.dt_reg.to_bits());
        // Eq. 21.5: the deficit grows while the motor regenerates less than the fixed split's
        // target T_reg, and falls while it regenerates more
        let deficit_rate = if self.layout.deficit.is_some() && t_branch >= self.t0 {
            (t_m - braking.t_reg) * w_s
        } else {
            0.0
        };
        self.apply_hydraulic_fill(t_branch, &mut braking, t_m, dt_m);
        self.apply_shaped_blending(t_branch, &mut braking, t_m, dt_m);
        let actuator_rates = self.apply_brake_actuator(&mut braking, y);
        let shared = Shared {
            forces,
            reg,
            raw,
            actuator_rates,
            deficit_rate,
        };
        (braking, t_cmd, (t_m, dt_m), shared)
    }

    /// Brake actuator dynamics (§21.1): the commanded friction torques become `cmd_front`,
    /// `cmd_rear`, and the torques that act are the actuator states T_F, T_R (T_hyd their sum,
    /// dT_hyd/dt their rates, Eq. 21.2). Without the actuator the command acts at once.
    /// Returns the actuator states' rates ([`Model::brake_actuator_rates`], computed once here
    /// for the right-hand side's dy; zeros without the actuator).
    #[inline(always)]
    pub(super) fn apply_brake_actuator(&self, b: &mut Braking, y: &[f64]) -> ([f64; 2], f64, f64) {
        b.cmd_front = b.t_hyd_front;
        b.cmd_rear = b.t_hyd_rear;
        let rates = self.brake_actuator_rates(b, y);
        if let Some(ib) = self.layout.brake {
            let (tf, tr) = (y[ib + 1], y[ib + 3]);
            b.t_hyd_front = tf;
            b.t_hyd_rear = tr;
            b.t_hyd = tf + tr;
            b.dt_hyd = rates.1 + rates.2;
        }
        rates
    }

    /// Rates of the brake-actuator states (§21.1, Eqs. 21.1–21.2) for the commands in `b`:
    /// dx/dt = (T_cmd − x)/T_d (the dead time as a lag), dT/dt = clamp((x − T)/τ_b, −R_b, R_b);
    /// returns ([dx_F, dx_R], dT_F/dt, dT_R/dt).
    #[inline(always)]
    pub(super) fn brake_actuator_rates(&self, b: &Braking, y: &[f64]) -> ([f64; 2], f64, f64) {
        let Some(ib) = self.layout.brake else {
            return ([0.0; 2], 0.0, 0.0);
        };
        let (td, tau, rate) = self.brake_actuator;
        let lagged = |cmd: f64, x: f64| if td > 0.0 { (cmd - x) / td } else { 0.0 };
        let (xf, xr) = if td > 0.0 {
            (y[ib], y[ib + 2])
        } else {
            (b.cmd_front, b.cmd_rear)
        };
        let torque = |x: f64, t: f64| ((x - t) / tau).clamp(-rate, rate);
        (
            [lagged(b.cmd_front, y[ib]), lagged(b.cmd_rear, y[ib + 2])],
            torque(xf, y[ib + 1]),
            torque(xr, y[ib + 3]),
        )
    }

    /// The rigid reference's braking quantities and motor torque (§8, §16.7): the same commands,
    /// power cap and fill at its own motor speed i_tot ω_ref; with a motor lag it takes the
    /// model's applied torque `t_m`.
    #[inline(always)]
    pub(super) fn reference_braking_and_motor(
        &self,
        run: &RunState,
        t: f64,
        t_branch: f64,
        w_ref: f64,
        t_m: f64,
        y: &[f64],
    ) -> (Braking, f64) {
        let forces = self
            .vehicle
            .brake_forces(t, t_branch, run.inputs.brake_pedal.as_ref());
        self.reference_from_shared(run, t, t_branch, w_ref, t_m, &forces, None, y)
    }

    /// [`Model::reference_braking_and_motor`] from the speed-independent braking `forces` of
    /// the instant and, when given, the model's [`Shared`] terms: the command before the
    /// envelope is reused when it does not depend on the motor speed (no driver mode, no
    /// input-shaped regenerative command) and the reference's T_reg, Ṫ_reg equal the model's
    /// bit for bit (the same inputs give the same bits).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub(super) fn reference_from_shared(
        &self,
        run: &RunState,
        t: f64,
        t_branch: f64,
        w_ref: f64,
        t_m: f64,
        forces: &BrakeForces,
        shared: Option<&Shared>,
        y: &[f64],
    ) -> (Braking, f64) {
        let w_s_ref = w_ref * self.i_tot;
        let mut b_ref = self.vehicle.braking_at(forces, w_s_ref);
        let (t_m_ref, dt_m_ref) = match self.layout.lag {
            Some(_) => (t_m, 0.0),
            None => {
                let raw = match shared {
                    Some(sh)
                        if self.command_speed_free()
                            && sh.reg == (b_ref.t_reg.to_bits(), b_ref.dt_reg.to_bits()) =>
                    {
                        sh.raw
                    }
                    _ => self.command_before_envelope(run, t, t_branch, w_s_ref, &b_ref),
                };
                let raw = self.with_recovery(raw, t, t_branch, w_s_ref, &b_ref, y);
                self.envelope(raw, w_s_ref, &b_ref)
            }
        };
        self.apply_hydraulic_fill(t_branch, &mut b_ref, t_m_ref, dt_m_ref);
        self.apply_shaped_blending(t_branch, &mut b_ref, t_m_ref, dt_m_ref);
        // the same friction brakes act on the reference (the actuator states, §21.1; the
        // reference reads T_hyd only, its own commands' rates are not needed)
        let _ = self.apply_brake_actuator(&mut b_ref, y);
        (b_ref, t_m_ref)
    }

    /// Whether the motor command before the envelope depends on the motor speed only through
    /// T_reg, Ṫ_reg (no driver mode, no input-shaped regenerative command at shifted times).
    #[inline(always)]
    fn command_speed_free(&self) -> bool {
        self.driver.is_none() && !matches!(&self.shaper, Shaper::InputShaped(z) if z.shape_regen)
    }

    /// Motor torque command (shaper, then the motor envelope) and its rate.
    #[inline(always)]
    pub(super) fn motor_command(
        &self,
        run: &RunState,
        t: f64,
        t_branch: f64,
        omega_sun: f64,
        b: &Braking,
    ) -> (f64, f64) {
        let raw = self.command_before_envelope(run, t, t_branch, omega_sun, b);
        self.envelope(raw, omega_sun, b)
    }

    /// The motor torque command and its rate before the motor envelope: the driver mode's
    /// shaped demand, the outside command, or the shaper's.
    #[inline(always)]
    fn command_before_envelope(
        &self,
        run: &RunState,
        t: f64,
        t_branch: f64,
        omega_sun: f64,
        b: &Braking,
    ) -> (f64, f64) {
        match (&self.driver, &run.inputs.t_m_cmd) {
            // driver mode (§18): the pedal demand, shaped after each reversal
            (Some(d), _) => {
                let dem = self.driver_demand(run, t, omega_sun, b);
                match &run.driver {
                    Some(st) => d.command(st, &self.shaper, run.shaper.as_ref(), t, t_branch, dem),
                    None => dem,
                }
            }
            (None, Some(r)) => r.at(t),
            (None, None) => self.shaper_torque(run, t, t_branch, omega_sun, b),
        }
    }

    /// The motor envelope (§7, §17.2) on the command (cmd, dcmd) at motor speed ω_s.
    #[inline(always)]
    pub(super) fn envelope(
        &self,
        (cmd, dcmd): (f64, f64),
        omega_sun: f64,
        b: &Braking,
    ) -> (f64, f64) {
        // under a brake command the regenerative envelope fades with the speed (§17.2): the
        // motor never drives the car backwards while braking
        let lo = if b.z > 0.0 {
            let fade = self.vehicle.regen_fade(omega_sun);
            if fade < 1.0 {
                -fade * self.vehicle.regen_limit(omega_sun)
            } else {
                -self.vehicle.regen_limit(omega_sun)
            }
        } else {
            -self.vehicle.regen_limit(omega_sun)
        };
        let hi = self.vehicle.drive_limit(omega_sun);
        if cmd < lo {
            (lo, 0.0)
        } else if cmd > hi {
            (hi, 0.0)
        } else {
            (cmd, dcmd)
        }
    }

    /// The driver mode's motor-torque demand (T_dem, Ṫ_dem) at t and motor speed ω_s for the
    /// braking `b` (§18.1); without the driver mode, the regenerative command.
    #[inline(always)]
    pub fn driver_demand(&self, run: &RunState, t: f64, omega_sun: f64, b: &Braking) -> (f64, f64) {
        match &self.driver {
            Some(d) => {
                let accel = run.inputs.accel_pedal.as_ref().map(|r| r.at(t));
                d.demand(&self.vehicle, accel, omega_sun, b)
            }
            None => (b.t_reg, b.dt_reg),
        }
    }

    /// Motor-torque command of the shaper at (t, t_branch) and motor speed ω_s, given the
    /// braking quantities `b` at t (before the motor envelope). The input-shaped ramp evaluates
    /// the regenerative command at the shifted times t − t_i.
    #[inline]
    pub fn shaper_torque(
        &self,
        run: &RunState,
        t: f64,
        t_branch: f64,
        omega_sun: f64,
        b: &Braking,
    ) -> (f64, f64) {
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
                        let pedal = run.inputs.brake_pedal.as_ref();
                        let bb = self
                            .vehicle
                            .braking(t - ti, t_branch - ti, omega_sun, pedal);
                        (bb.t_reg, bb.dt_reg)
                    };
                    let (x, dx) = z.base(t - ti, t_branch - ti, self.t0, self.t_md, reg);
                    v += a * x;
                    dv += a * dx;
                }
                (v, dv)
            }
            s => s.command(
                run.shaper.as_ref(),
                t,
                t_branch,
                self.t0,
                self.t_md,
                b.t_reg,
                b.dt_reg,
            ),
        }
    }

    /// The motor command (cmd, dcmd) before the envelope with the shaping-aware blending's
    /// recovery (§21.2, Eq. 21.5) added: from t_r = t0 + `blend_recovery_start_s` on, the extra
    /// regenerative torque ΔT = s(t) min(E_def / (τ_r ω_s), λ T_gen,max(ω_s) − |T_reg|,
    /// (T_F + min(T_R, φ F_zF r_w − F_xF r_w)) / i_tot) (the deficit back at the rate E_def/τ_r,
    /// within the faded motor envelope and the friction the fixed split leaves: the front's, then
    /// the rear's up to the front axle's adhesion), s the C¹ smoothstep over [t_r, t_r + τ_r]; its
    /// rate at constant deficit and motor speed. Unchanged without the shaping-aware blending.
    #[inline(always)]
    fn with_recovery(
        &self,
        (cmd, dcmd): (f64, f64),
        t: f64,
        t_branch: f64,
        w_s: f64,
        b: &Braking,
        y: &[f64],
    ) -> (f64, f64) {
        let Some(id) = self.layout.deficit else {
            return (cmd, dcmd);
        };
        let tau = self.params.blend_recovery_time_s;
        let t_r = self.t0 + self.params.blend_recovery_start_s;
        let e = y[id];
        if t_branch < t_r || e <= 0.0 || w_s <= 1e-3 {
            return (cmd, dcmd);
        }
        let v = &self.vehicle;
        let r = v.wheel_radius;
        let f_zf = v.mass * v.gravity * (v.l_rear + b.z * v.cg_height) / v.wheelbase();
        let front_room = (v.adhesion * f_zf - b.f_front).max(0.0) * r;
        let friction = b.t_hyd_front + b.t_hyd_rear.min(front_room);
        let headroom =
            (v.regen_fade(w_s) * v.regen_limit(w_s) + b.t_reg).min(friction / self.i_tot);
        if headroom <= 0.0 {
            return (cmd, dcmd);
        }
        let d = (e / (tau * w_s)).min(headroom);
        let x = (t - t_r) / tau;
        let (s, ds) = if x >= 1.0 {
            (1.0, 0.0)
        } else {
            (x * x * (3.0 - 2.0 * x), 6.0 * x * (1.0 - x) / tau)
        };
        (cmd - s * d, dcmd - ds * d)
    }

    /// Shaping-aware blending (§21.2, Eq. 21.5): from t0 on the friction commands are the ideal
    /// axle torques less what the applied motor torque T_m delivers, the front first:
    /// T_F = max(F_xF r_w + i_tot T_m, 0), T_R = max(F_xR r_w − max(−(F_xF r_w + i_tot T_m), 0), 0),
    /// so the total braking torque at the wheels is the pedal's F_b r_w whatever the shaper and
    /// the recovery do (within the actuator's dynamics, §21.1). Unchanged without it or before t0.
    #[inline]
    pub fn apply_shaped_blending(&self, t_branch: f64, b: &mut Braking, t_m: f64, dt_m: f64) {
        if self.layout.deficit.is_none() || t_branch < self.t0 {
            return;
        }
        let r = self.vehicle.wheel_radius;
        let front = b.f_front * r + self.i_tot * t_m;
        let d_front = b.df_front * r + self.i_tot * dt_m;
        if front >= 0.0 {
            b.t_hyd_front = front;
            b.t_hyd = front + b.t_hyd_rear;
            b.dt_hyd = d_front + b.dt_hyd_rear;
        } else {
            // the motor brakes the front beyond its ideal share: the rear friction eases off
            let rear = b.t_hyd_rear + front;
            let (rear, d_rear) = if rear > 0.0 {
                (rear, b.dt_hyd_rear + d_front)
            } else {
                (0.0, 0.0)
            };
            b.t_hyd_front = 0.0;
            b.t_hyd_rear = rear;
            b.t_hyd = rear;
            b.dt_hyd = d_rear;
            b.dt_hyd_rear = d_rear;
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
}
