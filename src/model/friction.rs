//! Stick/slip state of the braked degrees of freedom (spec §17.1): the friction brakes and the
//! rolling resistance only ever oppose motion and hold a DOF at rest exactly (an event-based,
//! Karnopp-type model). Each braked DOF is either slipping in a direction s = ±1, where the
//! friction torque is −s·C (C the capacity: commanded hydraulic torque + rolling resistance),
//! or stuck (s = 0), where its speed is held at exactly 0 and the friction torque is the
//! reaction −R that cancels the other torques R on it, as long as |R| ≤ C.
//!
//! The mode switches are events of [`crate::sim::Simulation`]: slip → stick when the speed of
//! a slipping DOF reaches 0 (g = s·ω), stick → slip when the reaction reaches the capacity
//! (g = C − |R|).

use serde::{Deserialize, Serialize};

/// Number of braked DOFs: the wheel (rigid set) or front hub (§15), the body (§15), and the
/// rigid reference ω_ref (§8).
pub const N_FRICTION: usize = 3;
/// Index of the wheel (rigid set) or front hub (§15).
pub const WHEEL: usize = 0;
/// Index of the body (§15 only).
pub const BODY: usize = 1;
/// Index of the rigid reference ω_ref.
pub const REFERENCE: usize = 2;

/// Stick/slip mode of each braked DOF (§17.1): +1 / −1 slipping forwards / backwards, 0 stuck
/// (speed held at 0). Indices [`WHEEL`], [`BODY`], [`REFERENCE`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Friction {
    /// Mode per braked DOF: +1, −1 slipping, 0 stuck.
    pub mode: [i8; N_FRICTION],
}

impl Default for Friction {
    /// Every DOF slipping forwards (a car in motion).
    fn default() -> Self {
        Friction {
            mode: [1; N_FRICTION],
        }
    }
}

impl Friction {
    /// Every DOF stuck (a car at rest).
    pub fn at_rest() -> Self {
        Friction {
            mode: [0; N_FRICTION],
        }
    }

    /// Whether any DOF is stuck.
    pub fn any_stuck(&self) -> bool {
        self.mode.contains(&0)
    }
}

/// The friction quantities of one braked DOF at a point (§17.1), for the event functions and
/// the outputs.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FrictionPoint {
    /// Speed ω of the DOF [rad/s] (angle-equivalent at the wheel).
    pub speed: f64,
    /// The other torques on the DOF R [N·m] (what the friction must cancel to hold it).
    pub load: f64,
    /// Capacity C ≥ 0 [N·m]: commanded hydraulic torque + rolling resistance.
    pub capacity: f64,
    /// The friction torque acting on the DOF (opposing, signed: −s C in slip, −R in stick) [N·m].
    pub torque: f64,
}

/// The torque of a slipping DOF in direction `s` (±1): `opposing`·s where `opposing` ≥ 0 is
/// the resistance magnitude (bit-identical to `opposing` for s = +1).
#[inline(always)]
pub fn directed(opposing: f64, s: i8) -> f64 {
    if s > 0 {
        opposing
    } else {
        -opposing
    }
}

/// Event value of a DOF in mode `s` (§17.1): s·ω while slipping (reaches 0 when the DOF
/// stops), C − |R| while stuck (reaches 0 when the load overcomes the capacity).
#[inline]
pub fn event_value(s: i8, p: &FrictionPoint) -> f64 {
    match s {
        0 => p.capacity - p.load.abs(),
        s => f64::from(s) * p.speed,
    }
}

/// The mode a DOF takes at a switching point (§17.1): stuck if the load does not exceed the
/// capacity, else slipping in the direction of the load.
#[inline]
pub fn mode_at_switch(p: &FrictionPoint) -> i8 {
    if p.load.abs() <= p.capacity {
        0
    } else if p.load > 0.0 {
        1
    } else {
        -1
    }
}

impl super::Model {
    /// Whether braked DOF `k` ([`WHEEL`], [`BODY`], [`REFERENCE`]) has a stick/slip state in
    /// this model: the rigid set's wheel and the §15 body belong to the outside vehicle model
    /// with `vehicle_coupling`, and the §15 body exists only with compliance.
    pub fn friction_watched(&self, k: usize) -> bool {
        match k {
            WHEEL => self.compliance.is_some() || !self.coupling,
            BODY => self.compliance.is_some() && !self.coupling,
            _ => true,
        }
    }

    /// The friction quantities of the braked DOFs at (t, y) under `run` (§17.1), as the
    /// right-hand side computes them (its `Outputs::friction`), without the gear meshes: the
    /// loads come from the shaft, half-shaft and tyre states and the motor command, the
    /// capacities from the braking command (with the fade of §17.2 and the hydraulic fill).
    pub fn friction_points(
        &self,
        run: &super::RunState,
        t: f64,
        t_branch: f64,
        y: &[f64],
    ) -> [FrictionPoint; N_FRICTION] {
        use super::Layout;
        let l = self.layout;
        let nq = l.nq;
        let r_w = self.vehicle.wheel_radius;
        let rolling = self.vehicle.rolling_torque();
        let [w_wheel, w_body, w_ref] = self.friction_speeds(y);
        let w_c = y[nq + Layout::PC];
        let w_s = y[nq + Layout::ES] + (1.0 + self.rho) * w_c;
        let (b, _, (t_m, _)) = self.braking_and_motor(run, t, t_branch, w_s, y);
        let e_w = y[l.ew()];
        let de_w = y[nq + l.ew()];
        let t_sh = -self.i0 * (self.k_w * e_w + self.c_w * de_w);
        let mut p = [FrictionPoint::default(); N_FRICTION];
        let at = |speed: f64, load: f64, capacity: f64, mode: i8, slip: f64| FrictionPoint {
            speed,
            load,
            capacity: capacity.max(0.0),
            torque: if mode == 0 { -load } else { -slip },
        };
        let modes = &run.friction.mode;
        match (self.compliance, l.body) {
            (Some(c), Some(ib)) => {
                let e_h = y[l.eh()];
                let de_h = y[nq + l.eh()];
                let t_hs = -(c.k_hs * e_h + c.c_hs * de_h);
                let f_x = c.kappa_over_sigma * y[ib + 1];
                p[WHEEL] = at(
                    w_wheel,
                    t_hs - r_w * f_x,
                    b.t_hyd_front,
                    modes[WHEEL],
                    directed(b.t_hyd_front, modes[WHEEL]),
                );
                let v = r_w * w_body;
                p[BODY] = at(
                    w_body,
                    r_w * f_x,
                    b.t_hyd_rear + rolling,
                    modes[BODY],
                    directed(self.vehicle.resistance_magnitude(v), modes[BODY])
                        + directed(b.t_hyd_rear, modes[BODY]),
                );
            }
            _ => {
                let v = r_w * w_wheel;
                p[WHEEL] = at(
                    w_wheel,
                    self.i0 * t_sh,
                    b.t_hyd + rolling,
                    modes[WHEEL],
                    directed(self.vehicle.resistance_magnitude(v), modes[WHEEL])
                        + directed(b.t_hyd, modes[WHEEL]),
                );
            }
        }
        // rigid reference (§8, §16.7): its own speed, power cap and resistance
        let (b_ref, t_m_ref) = self.reference_braking_and_motor(run, t, t_branch, w_ref, t_m, y);
        p[REFERENCE] = at(
            w_ref,
            self.i_tot * t_m_ref,
            b_ref.t_hyd + rolling,
            modes[REFERENCE],
            directed(
                self.vehicle.resistance_magnitude(r_w * w_ref),
                modes[REFERENCE],
            ) + directed(b_ref.t_hyd, modes[REFERENCE]),
        );
        p
    }

    /// Speeds of the braked DOFs at y [rad/s] (wheel or hub, body, reference), as the
    /// right-hand side computes them.
    pub fn friction_speeds(&self, y: &[f64]) -> [f64; N_FRICTION] {
        let l = self.layout;
        let w_w = y[l.rate(l.ew())] + y[l.rate(super::Layout::PC)] * self.inv.i0;
        let (wheel, body) = match l.body {
            Some(ib) => (w_w + y[l.rate(l.eh())], y[ib]),
            None => (w_w, w_w),
        };
        [wheel, body, y[l.w_ref]]
    }

    /// Sets the speed of braked DOF `k` in y to exactly 0 (entry into stick, §17.1), leaving
    /// every other absolute speed unchanged.
    pub fn friction_hold(&self, y: &mut [f64], k: usize) {
        let l = self.layout;
        match (k, l.body) {
            (WHEEL, None) => {
                y[l.rate(l.ew())] = -(y[l.rate(super::Layout::PC)] * self.inv.i0);
            }
            (WHEEL, Some(_)) => {
                let w_w = y[l.rate(l.ew())] + y[l.rate(super::Layout::PC)] * self.inv.i0;
                y[l.rate(l.eh())] = -w_w;
            }
            (BODY, Some(ib)) => y[ib] = 0.0,
            (REFERENCE, _) => y[l.w_ref] = 0.0,
            _ => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{Model, RunState};
    use crate::params::Params;

    /// The mesh-free [`Model::friction_points`] agrees with the right-hand side's own
    /// friction quantities (stuck DOFs: load, capacity, reaction), both parameter sets, with
    /// the pedal on, on a perturbed state.
    #[test]
    fn fast_friction_points_match_the_right_hand_side() {
        for base in [Params::reference(), Params::compliant()] {
            let mut p = base;
            p.initial_speed_kmh = 3.0;
            let m = Model::new(&p).unwrap();
            let mut y = m.initial_state();
            for (i, v) in y.iter_mut().enumerate() {
                *v *= 1.0 + 1e-3 * (i as f64).sin();
            }
            for modes in [[1, 1, 1], [0, 0, 0], [-1, 0, 1]] {
                let mut run = RunState::initial(&m);
                run.friction.mode = modes;
                for t in [0.1, 0.3, 0.7] {
                    let fast = m.friction_points(&run, t, t + 1e-12 * (1.0 + t), &y);
                    let full = m.outputs_at(&run, t, &y).friction;
                    for k in 0..N_FRICTION {
                        if !m.friction_watched(k) {
                            continue;
                        }
                        let (a, b) = (fast[k], full[k]);
                        let close = |x: f64, z: f64| (x - z).abs() <= 1e-12 * (1.0 + z.abs());
                        assert!(
                            close(a.speed, b.speed)
                                && close(a.load, b.load)
                                && close(a.capacity, b.capacity)
                                && (modes[k] != 0 || close(a.torque, b.torque)),
                            "t = {t}, modes {modes:?}, DOF {k}: {a:?} vs {b:?}"
                        );
                    }
                }
            }
        }
    }
}
