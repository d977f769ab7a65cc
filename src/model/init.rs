//! The quasi-static initial state (spec §7 "MD stage", §15.2), absolute coordinates, the
//! mechanical energy (§10) and the integrator's absolute tolerances.

use super::layout::Layout;
use super::rhs::dead_zone;
use super::Model;

/// Inverse dead zone for a static force: δ such that k κ(δ) = F.
pub(super) fn inverse_dead_zone(force: f64, k: f64, db: f64) -> f64 {
    if force > 0.0 {
        force / k + db
    } else if force < 0.0 {
        force / k - db
    } else {
        0.0
    }
}

impl Model {
    /// Quasi-static loaded initial state at t = 0 (§7 "MD stage", §15.2): rigid-body
    /// acceleration under T_md, mesh, brake and shaft deflections that carry it exactly
    /// (mean stiffness, drive-flank contact), φ_c(0) = 0.
    pub fn initial_state(&self) -> Vec<f64> {
        let l = self.layout;
        let n = l.n as f64;
        let mut y = vec![0.0; l.dim];
        let r_w = self.vehicle.wheel_radius;
        let t_m = self.t_md;
        let omega_body = self.omega_wheel0;
        // at rest (v0 = 0, §17.4) the rolling resistance opposes the drive up to its capacity
        let t_res = if omega_body == 0.0 {
            let drive = self.i_tot * t_m;
            drive.clamp(
                -self.vehicle.rolling_torque(),
                self.vehicle.rolling_torque(),
            )
        } else {
            self.vehicle.resistance(r_w * omega_body).0
        };
        let alpha = (self.i_tot * t_m - t_res) / self.j_eq;
        // wheel-side speed of the gear train and shaft torque
        let (omega_w, t_sh) = match self.compliance {
            Some(c) => {
                let f_x = (c.j_body * alpha + t_res) / r_w;
                let u = f_x * c.sigma / c.c_kappa;
                let omega_hub = omega_body + (r_w * omega_body).abs() * u / (c.sigma * r_w);
                let t_hs = c.j_hub * alpha + r_w * f_x;
                let eh = l.eh();
                y[eh] = -t_hs / c.k_hs;
                let ib = l.body.expect("body state with compliance");
                y[ib] = omega_body;
                y[ib + 1] = u;
                (omega_hub, (c.j_fd * alpha + t_hs) / self.i0)
            }
            None => (omega_body, (self.j_vehicle * alpha + t_res) / self.i0),
        };
        let omega_c = self.i0 * omega_w;
        let acc_c = self.i0 * alpha;
        let acc_s = (1.0 + self.rho) * acc_c;
        let acc_p = -self.kappa_p * acc_c;
        let f_s = (t_m - self.j_sun * acc_s) / (n * self.r_bs);
        let f_r = f_s + self.j_planet * acc_p / self.r_bp;
        let phi_r = -self.r_br * n * f_r / self.k_b1;
        let d_s = inverse_dead_zone(f_s, self.k_sp, self.db_s);
        let d_r = inverse_dead_zone(f_r, self.k_rp, self.db_r);
        let e_p = (self.r_br * phi_r - d_r) / self.r_bp;
        let e_s = (d_s - self.r_bp * e_p) / self.r_bs;
        y[Layout::ES] = e_s;
        y[Layout::PR] = phi_r;
        y[Layout::PC] = 0.0;
        for i in 0..l.n {
            y[Layout::EP + i] = e_p;
        }
        y[l.ew()] = -t_sh / (self.i0 * self.k_w);
        y[l.rate(Layout::PC)] = omega_c;
        y[l.w_ref] = omega_body;
        y[l.work] = 0.0;
        if let Some(il) = l.lag {
            y[il] = t_m;
        }
        // brake actuator (§21.1): released at t = 0 (the scenario brakes from t0 on; an outside
        // pedal held from the start builds its pressure from 0)
        if let Some(ib) = l.brake {
            y[ib..ib + 4].fill(0.0);
        }
        // the shaping-aware blending's energy deficit (§21.2): none before t0
        if let Some(id) = l.deficit {
            y[id] = 0.0;
        }
        y
    }

    /// Absolute angles and speeds [φ_s, φ_r, φ_c, φ_p.., φ_w] from a state.
    pub fn absolute(&self, y: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let l = self.layout;
        let nq = l.nq;
        let map = |v: &[f64]| {
            let mut a = vec![0.0; 4 + l.n];
            a[0] = v[Layout::ES] + (1.0 + self.rho) * v[Layout::PC];
            a[1] = v[Layout::PR];
            a[2] = v[Layout::PC];
            for i in 0..l.n {
                a[3 + i] = v[Layout::EP + i] - self.kappa_p * v[Layout::PC];
            }
            a[3 + l.n] = v[l.ew()] + v[Layout::PC] / self.i0;
            a
        };
        (map(&y[..nq]), map(&y[nq..2 * nq]))
    }

    /// Mechanical energy (kinetic + elastic with *mean* mesh stiffness) [J] (§10), rigid
    /// driveline only; with compliance the half-shaft, hub, body and tyre terms are added. With
    /// `vehicle_coupling` the outside body (rigid set: wheel and body) is not counted: the work
    /// W then includes the power delivered to it.
    pub fn energy(&self, y: &[f64]) -> f64 {
        let l = self.layout;
        let (_, w) = self.absolute(y);
        let mut e = 0.5
            * (self.j_sun * w[0] * w[0] + self.j_ring * w[1] * w[1] + self.j_carrier * w[2] * w[2]);
        for i in 0..l.n {
            e += 0.5 * self.j_planet * w[3 + i] * w[3 + i];
        }
        // with vehicle_coupling the rigid set's wheel (with the body) is outside
        if self.compliance.is_some() || !self.coupling {
            e += 0.5 * self.j_wheel * w[3 + l.n] * w[3 + l.n];
        }
        let phi_r = y[Layout::PR];
        e += 0.5 * self.k_b1 * phi_r * phi_r;
        let tw = self.i0 * y[l.ew()];
        e += 0.5 * self.k_w * tw * tw;
        for i in 0..l.n {
            let e_p = y[Layout::EP + i];
            let (ks, _) = dead_zone(self.r_bs * y[Layout::ES] + self.r_bp * e_p, self.db_s);
            let (kr, _) = dead_zone(self.r_br * phi_r - self.r_bp * e_p, self.db_r);
            e += 0.5 * (self.k_sp * ks * ks + self.k_rp * kr * kr);
        }
        if let (Some(c), Some(ib)) = (self.compliance, l.body) {
            let e_h = y[l.eh()];
            let w_hub = w[3 + l.n] + y[l.rate(l.eh())];
            e += 0.5 * c.k_hs * e_h * e_h + 0.5 * c.j_hub * w_hub * w_hub;
            if !self.coupling {
                e += 0.5 * c.j_body * y[ib] * y[ib];
            }
            let u = y[ib + 1];
            e += 0.5 * c.c_kappa / c.sigma * u * u;
        }
        e
    }

    /// Absolute tolerances per state component (spec §1, reference README), scaled by `scale`.
    pub fn atol(&self, scale: f64) -> Vec<f64> {
        let l = self.layout;
        let angle = self.params.solver_atol_angle_rad * scale;
        let rate = self.params.solver_atol_rate_rad_per_s * scale;
        let mut a = vec![angle; l.dim];
        for i in 0..l.nq {
            a[l.rate(i)] = rate;
        }
        // carrier angle and speed are large: looser absolute tolerance (reference: 1e-9 rad, 1e-7 rad/s)
        a[Layout::PC] = 1e4 * angle;
        a[l.rate(Layout::PC)] = 1e2 * rate;
        a[l.w_ref] = 1e2 * rate;
        a[l.work] = 1e10 * angle;
        if let Some(il) = l.lag {
            a[il] = 1e6 * angle;
        }
        if let Some(ib) = l.brake {
            a[ib..ib + 4].fill(1e6 * angle);
        }
        if let Some(id) = l.deficit {
            a[id] = 1e8 * angle;
        }
        if let Some(ib) = l.body {
            a[ib] = 1e2 * rate;
            a[ib + 1] = 1e3 * angle;
            a[l.eh()] = 1e2 * angle;
            a[l.rate(l.eh())] = rate;
        }
        a
    }
}
