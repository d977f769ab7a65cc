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
        let (t_cmd, dt_cmd) = self.envelope(raw, w_s, &braking);
        let (t_m, dt_m) = match self.layout.lag {
            Some(il) => (y[il], (t_cmd - y[il]) / self.lag),
            None => (t_cmd, dt_cmd),
        };
        let shared = Shared {
            forces,
            reg: (braking.t_reg.to_bits(), braking.dt_reg.to_bits()),
            raw,
        };
        self.apply_hydraulic_fill(t_branch, &mut braking, t_m, dt_m);
        self.apply_brake_actuator(&mut braking, y);
        (braking, t_cmd, (t_m, dt_m), shared)
    }

    /// Brake actuator dynamics (§21.1): the commanded friction torques become `cmd_front`,
    /// `cmd_rear`, and the torques that act are the actuator states T_F, T_R (T_hyd their sum,
    /// dT_hyd/dt their rates, Eq. 21.2). Without the actuator the command acts at once.
    #[inline(always)]
    pub(super) fn apply_brake_actuator(&self, b: &mut Braking, y: &[f64]) {
        b.cmd_front = b.t_hyd_front;
        b.cmd_rear = b.t_hyd_rear;
        if let Some(ib) = self.layout.brake {
            let (tf, tr) = (y[ib + 1], y[ib + 3]);
            let (_, dfront, drear) = self.brake_actuator_rates(b, y);
            b.t_hyd_front = tf;
            b.t_hyd_rear = tr;
            b.t_hyd = tf + tr;
            b.dt_hyd = dfront + drear;
        }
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
                self.envelope(raw, w_s_ref, &b_ref)
            }
        };
        self.apply_hydraulic_fill(t_branch, &mut b_ref, t_m_ref, dt_m_ref);
        // the same friction brakes act on the reference (the actuator states, §21.1)
        if let Some(ib) = self.layout.brake {
            let (tf, tr) = (y[ib + 1], y[ib + 3]);
            b_ref.t_hyd_front = tf;
            b_ref.t_hyd_rear = tr;
            b_ref.t_hyd = tf + tr;
        }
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
