//! Longitudinal vehicle: driving resistance, braking demand, ideal front/rear split and the
//! hydraulic/electric distributions Hd-BD, Eq-BD, Ec-BD (spec §6–§7).

use crate::inputs::Ramp;
use crate::params::Params;

/// Constants of the vehicle and braking model (spec §6–§7), SI.
#[derive(Debug, Clone, PartialEq)]
pub struct Vehicle {
    /// Vehicle mass m [kg].
    pub mass: f64,
    /// Gravity g [m/s²].
    pub gravity: f64,
    /// Rolling-resistance coefficient f_r [-].
    pub rolling_coeff: f64,
    /// C_D·A [m²].
    pub cd_area: f64,
    /// Wheel radius r_w [m].
    pub wheel_radius: f64,
    /// CG height h_g [m].
    pub cg_height: f64,
    /// CG to front axle L_F [m].
    pub l_front: f64,
    /// CG to rear axle L_R [m].
    pub l_rear: f64,
    /// Road adhesion φ [-].
    pub adhesion: f64,
    /// Start of the pedal ramp t0 [s].
    pub t0: f64,
    /// Pedal ramp duration T_p [s].
    pub ramp: f64,
    /// Final braking severity z [-].
    pub z_final: f64,
    /// Electric share of the front braking torque [-] (distribution case).
    pub electric_share: f64,
    /// Overall motor → wheel ratio i0 (1 + z_r/z_s) [-].
    pub ratio_total: f64,
    /// Motor power limit P_max [W].
    pub motor_power: f64,
    /// Motor peak driving torque [N·m].
    pub motor_peak_torque: f64,
    /// Motor peak regenerative torque magnitude [N·m] (> 0).
    pub motor_regen_torque: f64,
    /// Final pedal position of the internal ramp [-] (maps an outside pedal onto z).
    pub pedal_final: f64,
    /// Upper speed of the regenerative fade v_fade,hi [m/s] (§17.2).
    pub fade_high: f64,
    /// Lower speed of the regenerative fade v_fade,lo [m/s] (§17.2).
    pub fade_low: f64,
    /// Series blending (§21.2): regeneration first, the friction brakes fill the rest.
    pub series: bool,
}

/// The speed-independent braking quantities at one instant (spec §7): severity and the ideal
/// axle forces.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BrakeForces {
    /// Braking severity z [-].
    pub z: f64,
    /// dz/dt [1/s].
    pub dz: f64,
    /// Total braking force F_b = z m g [N].
    pub f_b: f64,
    /// Front-axle braking force F_xF [N].
    pub f_front: f64,
    /// dF_xF/dt [N/s].
    pub df_front: f64,
    /// Rear-axle braking force F_xR [N].
    pub f_rear: f64,
}

/// Braking quantities at one instant (spec §7), wheel-side torques in N·m.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Braking {
    /// Braking severity z [-].
    pub z: f64,
    /// dz/dt [1/s].
    pub dz: f64,
    /// Front-axle braking force F_xF [N].
    pub f_front: f64,
    /// Rear-axle braking force F_xR [N].
    pub f_rear: f64,
    /// dF_xF/dt [N/s].
    pub df_front: f64,
    /// Electric part of the front braking torque at the wheels T_bF,m [N·m].
    pub electric_wheel: f64,
    /// Regenerative motor-torque command T_reg [N·m] (≤ 0), Eq. 17.
    pub t_reg: f64,
    /// dT_reg/dt at constant motor speed [N·m/s].
    pub dt_reg: f64,
    /// Total hydraulic torque at the wheels T_hyd = F_xF r_w − T_bF,m + F_xR r_w [N·m].
    pub t_hyd: f64,
    /// dT_hyd/dt at constant motor speed [N·m/s].
    pub dt_hyd: f64,
    /// Front hydraulic part T_bF − T_bF,m [N·m].
    pub t_hyd_front: f64,
    /// Rear hydraulic part F_xR r_w [N·m].
    pub t_hyd_rear: f64,
    /// Whether the motor envelope limits the electric share.
    pub motor_limited: bool,
    /// Commanded front and rear friction torques at the wheels before the actuator (§21.1)
    /// [N·m]; without actuator dynamics equal to `t_hyd_front`, `t_hyd_rear`.
    pub cmd_front: f64,
    /// See `cmd_front`.
    pub cmd_rear: f64,
    /// d(t_hyd_rear)/dt of the command at constant motor speed [N·m/s].
    pub dt_hyd_rear: f64,
}

impl Vehicle {
    /// Builds the vehicle constants from the parameters.
    pub fn new(p: &Params, ratio_total: f64) -> Self {
        Vehicle {
            mass: p.vehicle_mass_kg,
            gravity: p.gravity_m_per_s2,
            rolling_coeff: p.rolling_resistance_coeff,
            cd_area: p.drag_coefficient * p.frontal_area_m2,
            wheel_radius: p.wheel_radius_m,
            cg_height: p.cg_height_m,
            l_front: p.cg_to_front_axle_m,
            l_rear: p.cg_to_rear_axle_m,
            adhesion: p.road_adhesion_coeff,
            t0: p.transition_time_s,
            ramp: p.pedal_ramp_s,
            z_final: p.braking_severity_final,
            electric_share: p.electric_share(),
            ratio_total,
            motor_power: p.motor_max_power_W,
            motor_peak_torque: p.motor_peak_torque_Nm,
            motor_regen_torque: -p.motor_peak_regen_torque_Nm,
            pedal_final: p.pedal_final,
            fade_high: p.regen_fade_high_kmh / 3.6,
            fade_low: p.regen_fade_low_kmh / 3.6,
            series: p.blending == crate::params::Blending::Series,
        }
    }

    /// Wheelbase L = L_F + L_R [m].
    pub fn wheelbase(&self) -> f64 {
        self.l_front + self.l_rear
    }

    /// Driving resistance at the wheel T_res(v) = r_w (m g f_r + C_D A v_kmh²/21.15) sgn v
    /// [N·m] and its derivative dT_res/dv [N·m·s/m] (spec §6).
    #[inline]
    pub fn resistance(&self, v: f64) -> (f64, f64) {
        let vk = 3.6 * v;
        let sgn = if v > 0.0 {
            1.0
        } else if v < 0.0 {
            -1.0
        } else {
            0.0
        };
        let t = self.wheel_radius
            * (self.mass * self.gravity * self.rolling_coeff + self.cd_area * vk * vk / 21.15)
            * sgn;
        let dt = self.wheel_radius * self.cd_area * 2.0 * vk.abs() * 3.6 / 21.15;
        (t, dt)
    }

    /// Magnitude of the driving resistance at the wheel r_w (m g f_r + C_D A v_kmh²/21.15)
    /// [N·m] (§6); the resistance of a DOF slipping in direction s is s times this (§17.1).
    #[inline]
    pub fn resistance_magnitude(&self, v: f64) -> f64 {
        let vk = 3.6 * v;
        self.wheel_radius
            * (self.mass * self.gravity * self.rolling_coeff + self.cd_area * vk * vk / 21.15)
    }

    /// Rolling-resistance torque at the wheel r_w m g f_r [N·m]: the part of the resistance
    /// that can hold the car at rest (§17.1; the drag vanishes at v = 0).
    #[inline]
    pub fn rolling_torque(&self) -> f64 {
        self.wheel_radius * self.mass * self.gravity * self.rolling_coeff
    }

    /// Braking severity z(t) = z_f clip((t − t0)/T_p, 0, 1) and dz/dt; the branch (before,
    /// during, after the ramp) is taken from `t_branch` so that an integration segment
    /// between breakpoints sees one smooth formula (spec §7). An outside brake pedal `pedal`
    /// (0..1, src/inputs.rs), if given, replaces the internal ramp.
    #[inline(always)]
    pub fn severity(&self, t: f64, t_branch: f64, pedal: Option<&Ramp>) -> (f64, f64) {
        if let Some(r) = pedal {
            // outside pedal: z = z_f · pedal / pedal_final (pedal_final = 0: z = z_f · pedal)
            let (u, du) = r.at(t);
            let g = if self.pedal_final > 0.0 {
                self.z_final / self.pedal_final
            } else {
                self.z_final
            };
            return (g * u, g * du);
        }
        if t_branch < self.t0 {
            (0.0, 0.0)
        } else if t_branch < self.t0 + self.ramp {
            (
                self.z_final * (t - self.t0) / self.ramp,
                self.z_final / self.ramp,
            )
        } else {
            (self.z_final, 0.0)
        }
    }

    /// Whether [`Vehicle::severity`] selects the same formula at the branches `t_a` and `t_b`
    /// (an outside pedal has one; the internal ramp compares the branch with t0 and t0 + ramp,
    /// exactly as `severity` does): then it, and everything computed from it, has the same
    /// bits at both.
    #[inline(always)]
    pub fn same_severity_branch(&self, t_a: f64, t_b: f64, pedal: Option<&Ramp>) -> bool {
        pedal.is_some()
            || ((t_a < self.t0) == (t_b < self.t0)
                && (t_a < self.t0 + self.ramp) == (t_b < self.t0 + self.ramp))
    }

    /// Motor regenerative torque limit magnitude at motor speed ω_s: min(T_gen, P/|ω_s|) [N·m].
    #[inline(always)]
    pub fn regen_limit(&self, omega_sun: f64) -> f64 {
        let w = omega_sun.abs().max(1e-9);
        self.motor_regen_torque.min(self.motor_power / w)
    }

    /// Regenerative fade factor λ(v) (§17.2, Eq. 17.3) at motor speed ω_s, with v = r_w ω_s /
    /// i_tot the motor speed referred to the road: 1 at and above v_fade,hi, 0 at and below
    /// v_fade,lo (and backwards), linear between.
    #[inline(always)]
    pub fn regen_fade(&self, omega_sun: f64) -> f64 {
        let v = self.wheel_radius * omega_sun / self.ratio_total;
        if v >= self.fade_high {
            1.0
        } else if v <= self.fade_low {
            0.0
        } else {
            (v - self.fade_low) / (self.fade_high - self.fade_low)
        }
    }

    /// Driving torque limit at motor speed ω_s: min(T_max, P/|ω_s|) [N·m].
    #[inline(always)]
    pub fn drive_limit(&self, omega_sun: f64) -> f64 {
        let w = omega_sun.abs().max(1e-9);
        self.motor_peak_torque.min(self.motor_power / w)
    }

    /// Braking demand, ideal front/rear split and electric/hydraulic split at time t and motor
    /// speed ω_s (spec §7, [W21] Eqs. 14–17 corrected: axle totals, F_xF = F_b (L_R + z h_g)/L).
    /// `pedal`: the outside brake pedal, if switched on ([`Vehicle::severity`]).
    #[inline(always)]
    pub fn braking(&self, t: f64, t_branch: f64, omega_sun: f64, pedal: Option<&Ramp>) -> Braking {
        self.braking_at(&self.brake_forces(t, t_branch, pedal), omega_sun)
    }

    /// The speed-independent part of [`Vehicle::braking`] at time t: severity and the ideal
    /// axle forces (§7), shared by the model and the rigid reference (§8) at one instant.
    #[inline(always)]
    pub fn brake_forces(&self, t: f64, t_branch: f64, pedal: Option<&Ramp>) -> BrakeForces {
        let (z, dz) = self.severity(t, t_branch, pedal);
        let l = self.wheelbase();
        let mg = self.mass * self.gravity;
        let f_b = z * mg;
        let f_front = f_b * (self.l_rear + z * self.cg_height) / l;
        let df_front = dz * mg * (self.l_rear + 2.0 * z * self.cg_height) / l;
        let f_rear = f_b - f_front;
        BrakeForces {
            z,
            dz,
            f_b,
            f_front,
            df_front,
            f_rear,
        }
    }

    /// [`Vehicle::braking`] from its speed-independent part `forces` at motor speed ω_s: the
    /// regenerative fade (§17.2), the motor envelope and the electric/hydraulic split (§7).
    #[inline(always)]
    pub fn braking_at(&self, forces: &BrakeForces, omega_sun: f64) -> Braking {
        let BrakeForces {
            z,
            dz,
            f_b,
            f_front,
            df_front,
            f_rear,
        } = *forces;
        let mg = self.mass * self.gravity;
        let r = self.wheel_radius;
        // electric share, faded out at low speed (§17.2): the hydraulic part takes over
        let fade = self.regen_fade(omega_sun);
        let (demand, d_demand) = if fade < 1.0 {
            (
                fade * self.electric_share * f_front * r,
                fade * self.electric_share * df_front * r,
            )
        } else {
            (
                self.electric_share * f_front * r,
                self.electric_share * df_front * r,
            )
        };
        let cap = self.ratio_total * self.regen_limit(omega_sun);
        if self.series {
            return self.series_braking(z, dz, f_front, df_front, fade * cap);
        }
        let (electric_wheel, d_electric, limited) = if demand <= cap {
            (demand, d_demand, false)
        } else {
            (cap, 0.0, true)
        };
        let t_hyd = f_b * r - electric_wheel;
        let dt_hyd = dz * mg * r - d_electric;
        Braking {
            z,
            dz,
            f_front,
            f_rear,
            df_front,
            electric_wheel,
            t_reg: -electric_wheel / self.ratio_total,
            dt_reg: -d_electric / self.ratio_total,
            t_hyd,
            dt_hyd,
            t_hyd_front: f_front * r - electric_wheel,
            t_hyd_rear: f_rear * r,
            motor_limited: limited,
            cmd_front: f_front * r - electric_wheel,
            cmd_rear: f_rear * r,
            dt_hyd_rear: r * (dz * mg - df_front),
        }
    }

    /// Series blending (§21.2, Eq. 21.4): the motor takes the whole braking torque F_b r_w up
    /// to `cap` (its envelope at the wheels, faded at low speed) and the front adhesion
    /// φ F_zF r_w; the friction brakes fill the rest, the rear at most its ideal share F_xR r_w
    /// (rear before front lock is unstable), the front the remainder.
    fn series_braking(&self, z: f64, dz: f64, f_front: f64, df_front: f64, cap: f64) -> Braking {
        let l = self.wheelbase();
        let mg = self.mass * self.gravity;
        let r = self.wheel_radius;
        let total = z * mg * r;
        let d_total = dz * mg * r;
        let adhesion = self.adhesion * mg * (self.l_rear + z * self.cg_height) / l * r;
        let d_adhesion = self.adhesion * mg * dz * self.cg_height / l * r;
        let (electric, d_electric, limited) = if total <= cap.min(adhesion) {
            (total, d_total, false)
        } else if cap <= adhesion {
            (cap, 0.0, true)
        } else {
            (adhesion, d_adhesion, false)
        };
        let rest = total - electric;
        let d_rest = d_total - d_electric;
        let f_rear = z * mg - f_front;
        let (rear, d_rear) = if rest <= 0.0 {
            (0.0, 0.0)
        } else if rest < f_rear * r {
            (rest, d_rest)
        } else {
            (f_rear * r, r * (dz * mg - df_front))
        };
        let front = rest - rear;
        Braking {
            z,
            dz,
            f_front,
            f_rear,
            df_front,
            electric_wheel: electric,
            t_reg: -electric / self.ratio_total,
            dt_reg: -d_electric / self.ratio_total,
            t_hyd: rest,
            dt_hyd: d_rest,
            t_hyd_front: front,
            t_hyd_rear: rear,
            motor_limited: limited,
            cmd_front: front,
            cmd_rear: rear,
            dt_hyd_rear: d_rear,
        }
    }

    /// Front-axle adhesion check F_xF ≤ φ F_zF at severity z (spec §7).
    pub fn front_adhesion_ok(&self, z: f64) -> bool {
        let mg = self.mass * self.gravity;
        let l = self.wheelbase();
        let f_zf = mg * (self.l_rear + z * self.cg_height) / l;
        let f_xf = z * mg * (self.l_rear + z * self.cg_height) / l;
        f_xf <= self.adhesion * f_zf
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::{Distribution, Params};

    fn vehicle(d: Distribution) -> Vehicle {
        let mut p = Params::reference();
        p.distribution_case = d;
        Vehicle::new(&p, 4.3 * (1.0 + 111.0 / 61.0))
    }

    #[test]
    fn ideal_split_satisfies_eq16_and_spec_numbers() {
        let v = vehicle(Distribution::EcBd);
        let b = v.braking(0.6, 0.6, 932.3, None);
        // F_xF at z = 0.35: 3229 N (spec §7)
        assert!((b.f_front - 3229.0).abs() < 1.0, "{}", b.f_front);
        // ideal split: F_xF / F_xR = F_zF / F_zR
        let mg = v.mass * v.gravity;
        let l = v.wheelbase();
        let fzf = mg * (v.l_rear + b.z * v.cg_height) / l;
        let fzr = mg * (v.l_front - b.z * v.cg_height) / l;
        assert!((b.f_front / b.f_rear - fzf / fzr).abs() < 1e-12);
        assert!(v.front_adhesion_ok(b.z));
        // Ec-BD needs 77.0 N·m at z = 0.35 and is not power-limited at 80 km/h (85.8 N·m)
        assert!((b.t_reg + 77.0).abs() < 0.1, "{}", b.t_reg);
        assert!(!b.motor_limited);
        assert!((v.regen_limit(932.3) - 85.8).abs() < 0.1);
        // total braking = hydraulic + electric
        assert!((b.t_hyd + b.electric_wheel - 0.35 * mg * v.wheel_radius).abs() < 1e-9);
    }

    #[test]
    fn distributions_scale_the_electric_share() {
        for (d, s) in [
            (Distribution::HdBd, 0.2),
            (Distribution::EqBd, 0.5),
            (Distribution::EcBd, 1.0),
        ] {
            let b = vehicle(d).braking(0.6, 0.6, 932.3, None);
            assert!((b.electric_wheel - s * b.f_front * 0.289).abs() < 1e-9);
        }
    }

    #[test]
    fn derivatives_match_finite_differences() {
        let v = vehicle(Distribution::EqBd);
        let t = 0.33;
        let h = 1e-6;
        let b = v.braking(t, t, 900.0, None);
        let bp = v.braking(t + h, t, 900.0, None);
        let bm = v.braking(t - h, t, 900.0, None);
        assert!(((bp.t_reg - bm.t_reg) / (2.0 * h) - b.dt_reg).abs() < 1e-4 * b.dt_reg.abs());
        assert!(((bp.t_hyd - bm.t_hyd) / (2.0 * h) - b.dt_hyd).abs() < 1e-4 * b.dt_hyd.abs());
        let (r0, dr) = v.resistance(22.0);
        let (r1, _) = v.resistance(22.0 + 1e-4);
        assert!(((r1 - r0) / 1e-4 - dr).abs() < 1e-4);
    }
}
