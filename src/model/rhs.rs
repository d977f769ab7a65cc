//! The right-hand side of the equations of motion (spec §1–§7, §15): mesh deflections, the
//! backlash dead zone (§4.2), angle-varying stiffness (§4.4), contact-only mesh damping (§4.5),
//! brake B1, output shaft, final drive and vehicle (§5, §15.2), the rigid reference (§8) and
//! the external work; the braking quantities and the motor command (shaper, envelope, hydraulic
//! fill, §7) are in [`super::command`]. The constant [`Model`] reads the runtime state ([`RunState`]: outside
//! inputs and the shaper's discrete state) that the simulation owns and hands in per segment.

use super::friction::{directed, FrictionPoint, BODY, REFERENCE, WHEEL};
use super::gear::sin_cos_cycles2;
use super::layout::Layout;
use super::outputs::Outputs;
use super::run_state::RunState;
use super::vehicle::Braking;
use super::{Model, MAX_HARMONICS, MAX_PLANETS};
use crate::shaper::Signals;
use crate::solver::OdeSystem;
use std::f64::consts::PI;

/// Dead zone κ(δ) of §4.2 and whether the mesh is in contact.
#[inline(always)]
pub(super) fn dead_zone(d: f64, db: f64) -> (f64, bool) {
    if d > db {
        (d - db, true)
    } else if d < -db {
        (d + db, true)
    } else {
        (0.0, false)
    }
}

impl Model {
    /// Outside body speed and its rate (v [m/s], v̇ [m/s²]) at t with `vehicle_coupling`.
    #[inline(always)]
    fn body_input(&self, run: &RunState, t: f64) -> (f64, f64) {
        match &run.inputs.v_body {
            Some(r) => r.at(t),
            None => (self.vehicle.wheel_radius * self.omega_wheel0, 0.0),
        }
    }

    /// Motor speed ω_s = ω̇_es + (1 + ρ) ω_c at state y [rad/s].
    #[inline(always)]
    fn motor_speed(&self, y: &[f64]) -> f64 {
        let nq = self.layout.nq;
        y[nq + Layout::ES] + (1.0 + self.rho) * y[nq + Layout::PC]
    }

    /// The driver mode's motor command (shaper and envelope, before the lag) and demand at
    /// (t, y), branch `t_branch` (§18).
    pub fn driver_command_at(
        &self,
        run: &RunState,
        t: f64,
        t_branch: f64,
        y: &[f64],
    ) -> (f64, f64) {
        let w_s = self.motor_speed(y);
        let b = self
            .vehicle
            .braking(t, t_branch, w_s, run.inputs.brake_pedal.as_ref());
        let dem = self.driver_demand(run, t, w_s, &b);
        (
            self.driver_command_of(run, t, t_branch, w_s, &b, dem),
            dem.0,
        )
    }

    /// The left limit of the driver mode's motor command (branch `t_left`) and the right limit
    /// of its demand (branch `t_right`) at (t, y) (§18.2): the same bits as
    /// `driver_command_at(run, t, t_left, y).0` and `driver_command_at(run, t, t_right, y).1`.
    /// The braking quantities and the demand read the branch only through the severity's
    /// ([`Vehicle::same_severity_branch`]); where both branches select the same formula they
    /// are evaluated once (one evaluation instead of two at every fixed step's end).
    pub fn driver_command_limits(
        &self,
        run: &RunState,
        t: f64,
        t_left: f64,
        t_right: f64,
        y: &[f64],
    ) -> (f64, f64) {
        let w_s = self.motor_speed(y);
        let pedal = run.inputs.brake_pedal.as_ref();
        let b_right = self.vehicle.braking(t, t_right, w_s, pedal);
        let dem_right = self.driver_demand(run, t, w_s, &b_right);
        let (b_left, dem_left) = if self.vehicle.same_severity_branch(t_left, t_right, pedal) {
            (b_right, dem_right)
        } else {
            let b = self.vehicle.braking(t, t_left, w_s, pedal);
            (b, self.driver_demand(run, t, w_s, &b))
        };
        let cmd_left = self.driver_command_of(run, t, t_left, w_s, &b_left, dem_left);
        (cmd_left, dem_right.0)
    }

    /// The motor command (shaper and envelope, before the lag) from the braking quantities `b`
    /// and the driver's demand `dem` at motor speed `w_s`, branch `t_branch` (§18).
    #[inline(always)]
    fn driver_command_of(
        &self,
        run: &RunState,
        t: f64,
        t_branch: f64,
        w_s: f64,
        b: &Braking,
        dem: (f64, f64),
    ) -> f64 {
        let raw = match (&self.driver, &run.driver) {
            // the demand evaluated once for the command and the return value (the same bits as
            // `motor_command`, which evaluates it again inside)
            (Some(d), Some(st)) => {
                d.command(st, &self.shaper, run.shaper.as_ref(), t, t_branch, dem)
            }
            (Some(_), None) => dem,
            (None, _) => return self.motor_command(run, t, t_branch, w_s, b).0,
        };
        self.envelope(raw, w_s, b).0
    }

    /// Event value of the driver mode's demand reversal at (t, y) (§18.2; 1 without the
    /// driver mode).
    #[inline]
    pub fn reversal_value(&self, run: &RunState, t: f64, t_branch: f64, y: &[f64]) -> f64 {
        match (&self.driver, &run.driver) {
            (Some(_), Some(st)) => {
                let w_s = self.motor_speed(y);
                let b = self
                    .vehicle
                    .braking(t, t_branch, w_s, run.inputs.brake_pedal.as_ref());
                st.reversal_value(self.driver_demand(run, t, w_s, &b).0)
            }
            _ => 1.0,
        }
    }

    /// Time from which the shaper's conditions are watched: t0, or from the start in the
    /// driver mode (§18.2).
    pub fn shaper_start(&self) -> f64 {
        if self.driver.is_some() {
            f64::NEG_INFINITY
        } else {
            self.t0
        }
    }

    /// cos jθ, sin jθ for j = 1..J from (cos θ, sin θ) by the angle-addition recurrence.
    #[inline(always)]
    fn powers<const J: usize>(c1: f64, s1: f64) -> [(f64, f64); MAX_HARMONICS] {
        let mut p = [(0.0, 0.0); MAX_HARMONICS];
        let (mut c, mut s) = (c1, s1);
        for pj in p.iter_mut().take(J) {
            *pj = (c, s);
            let cn = c * c1 - s * s1;
            s = s * c1 + c * s1;
            c = cn;
        }
        p
    }

    /// 1 + Σ_j (P_j cos jθ + Q_j sin jθ) (§4.4).
    #[inline(always)]
    fn stiffness_factor<const J: usize>(
        pw: &[(f64, f64); MAX_HARMONICS],
        pq: &[(f64, f64); MAX_HARMONICS],
    ) -> f64 {
        let mut f = 1.0;
        for j in 0..J {
            f += pq[j].0 * pw[j].0 + pq[j].1 * pw[j].1;
        }
        f
    }

    /// Evaluates the right-hand side at (t, y); the piecewise inputs take their branch from
    /// `t_branch` (equal to t except at breakpoints). With `FULL` fills `out` with the internals (the
    /// fields the right-hand side computes; [`Model::outputs_at`] completes the rest).
    #[inline(always)]
    pub fn eval<const FULL: bool>(
        &self,
        run: &RunState,
        t: f64,
        t_branch: f64,
        y: &[f64],
        dy: &mut [f64],
        out: &mut Outputs,
    ) {
        // the number of stiffness harmonics is a compile-time constant of the hot loop
        match self.n_harm {
            0 => self.eval_j::<FULL, 0>(run, t, t_branch, y, dy, out),
            1 => self.eval_j::<FULL, 1>(run, t, t_branch, y, dy, out),
            2 => self.eval_j::<FULL, 2>(run, t, t_branch, y, dy, out),
            3 => self.eval_j::<FULL, 3>(run, t, t_branch, y, dy, out),
            4 => self.eval_j::<FULL, 4>(run, t, t_branch, y, dy, out),
            5 => self.eval_j::<FULL, 5>(run, t, t_branch, y, dy, out),
            6 => self.eval_j::<FULL, 6>(run, t, t_branch, y, dy, out),
            7 => self.eval_j::<FULL, 7>(run, t, t_branch, y, dy, out),
            _ => self.eval_j::<FULL, MAX_HARMONICS>(run, t, t_branch, y, dy, out),
        }
    }

    #[inline(always)]
    fn eval_j<const FULL: bool, const J: usize>(
        &self,
        run: &RunState,
        t: f64,
        t_branch: f64,
        y: &[f64],
        dy: &mut [f64],
        out: &mut Outputs,
    ) {
        let l = &self.layout;
        let n = l.n;
        let nq = l.nq;
        let (q, qd) = (&y[..nq], &y[nq..2 * nq]);
        let e_s = q[Layout::ES];
        let phi_r = q[Layout::PR];
        let phi_c = q[Layout::PC];
        let de_s = qd[Layout::ES];
        let w_r = qd[Layout::PR];
        let w_c = qd[Layout::PC];
        let ew = l.ew();
        let e_w = q[ew];
        let de_w = qd[ew];
        let w_s = de_s + (1.0 + self.rho) * w_c;
        let w_w = de_w + w_c * self.inv.i0;

        // mesh angles (§4.4): z_s (φ_s − φ_c) = z_s e_s + z_r φ_c; z_r (φ_c − φ_r)
        let [(ss, cs), (sr, cr)] = sin_cos_cycles2([
            (self.gear.z_sun * e_s + self.gear.z_ring * phi_c) * (0.5 / PI),
            self.gear.z_ring * (phi_c - phi_r) * (0.5 / PI),
        ]);
        let pw_s = Self::powers::<J>(cs, ss);
        let pw_r = Self::powers::<J>(cr, sr);

        // the mesh forces of every planet (§4.1–§4.5) first, with selects for the damping
        // switch, then the sums in planet order (the same operations in the same order as one
        // loop, so the same bits)
        let (rbs, rbp, rbr) = (self.r_bs, self.r_bp, self.r_br);
        let damp_always = !self.contact_only;
        let mut fs = [0.0f64; MAX_PLANETS];
        let mut fr = [0.0f64; MAX_PLANETS];
        let mut ds = [0.0f64; MAX_PLANETS];
        let mut dr = [0.0f64; MAX_PLANETS];
        let mut kss = [0.0f64; MAX_PLANETS];
        let mut krs = [0.0f64; MAX_PLANETS];
        let planets = q[Layout::EP..Layout::EP + n]
            .iter()
            .zip(&qd[Layout::EP..Layout::EP + n])
            .zip(self.pq_s[..n].iter().zip(&self.pq_r[..n]));
        for (i, ((&e_p, &de_p), (pqs, pqr))) in planets.enumerate() {
            // deflections (§4.1)
            let d_s = rbs * e_s + rbp * e_p;
            let d_r = rbr * phi_r - rbp * e_p;
            let dd_s = rbs * de_s + rbp * de_p;
            let dd_r = rbr * w_r - rbp * de_p;
            // stiffness (§4.4): angle 2π(ξ) = θ − 2πγ
            let k_s = self.k_sp * Self::stiffness_factor::<J>(&pw_s, pqs);
            let k_r = self.k_rp * Self::stiffness_factor::<J>(&pw_r, pqr);
            // backlash (§4.2) and contact-only damping (§4.5)
            let (ks, in_s) = dead_zone(d_s, self.db_s);
            let (kr, in_r) = dead_zone(d_r, self.db_r);
            let c_s = if in_s || damp_always {
                self.c_sp * dd_s
            } else {
                0.0
            };
            let c_r = if in_r || damp_always {
                self.c_rp * dd_r
            } else {
                0.0
            };
            fs[i] = k_s * ks + c_s;
            fr[i] = k_r * kr + c_r;
            ds[i] = d_s;
            dr[i] = d_r;
            kss[i] = k_s;
            krs[i] = k_r;
        }
        let mut sum_fs = 0.0;
        let mut sum_fr = 0.0;
        let mut sum_carrier = 0.0;
        for i in 0..n {
            let (f_s, f_r) = (fs[i], fr[i]);
            sum_fs += f_s;
            sum_fr += f_r;
            sum_carrier += (rbs + rbp) * f_s + (rbr - rbp) * f_r;
            // planet (§5): J_p φ̈_p = −r_bp F_s + r_bp F_r
            let acc_p = rbp * (f_r - f_s) * self.inv.planet;
            dy[nq + Layout::EP + i] = acc_p;
            if FULL {
                out.acc_planet[i] = acc_p;
                out.delta_s[i] = ds[i];
                out.delta_r[i] = dr[i];
                out.f_s[i] = f_s;
                out.f_r[i] = f_r;
                out.k_s[i] = kss[i];
                out.k_r[i] = krs[i];
            }
        }

        // vehicle side
        let v_wheel = self.vehicle.wheel_radius * w_w;
        let r_w = self.vehicle.wheel_radius;
        // body speed: the body state, the wheel (rigid set), or the outside input (coupling)
        let (omega_body, v_body, acc_body_in) = if self.coupling {
            let (v, dv) = self.body_input(run, t);
            (v / r_w, v, dv / r_w)
        } else {
            match (self.compliance, l.body) {
                (Some(_), Some(b)) => (y[b], r_w * y[b], 0.0),
                _ => (w_w, v_wheel, 0.0),
            }
        };
        let (braking, t_cmd, (t_m, dt_m), shared) =
            self.braking_and_motor_shared(run, t, t_branch, w_s, y);
        let (mut t_res, _) = self.vehicle.resistance(v_body);
        // output shaft (§5): T_sh = k_w(φ_c − i0 φ_w) + c_w(φ̇_c − i0 φ̇_w) = −i0 (k_w e_w + c_w ė_w)
        let t_sh = -self.i0 * (self.k_w * e_w + self.c_w * de_w);

        let acc_sun = (t_m - rbs * sum_fs) * self.inv.sun;
        let acc_ring = (-rbr * sum_fr - self.k_b1 * phi_r - self.c_b1 * w_r) * self.inv.ring;
        let acc_carrier = (sum_carrier - t_sh) * self.inv.carrier;

        // stick/slip of the braked DOFs (§17.1): mode s = ±1 slipping, 0 stuck
        let fr = &run.friction.mode;
        let rolling = self.vehicle.rolling_torque();
        let mut work_rate;
        let acc_wheel;
        match (self.compliance, l.body) {
            (Some(c), Some(ib)) => {
                // §15.2: φ_w is the final-drive output φ_d; e_h = φ_h − φ_d
                let eh = l.eh();
                let e_h = q[eh];
                let de_h = qd[eh];
                let w_hub = w_w + de_h;
                let u = y[ib + 1];
                let t_hs = -(c.k_hs * e_h + c.c_hs * de_h);
                // tyre (§15.2): F_x = (C_κ/σ) u
                let f_x = c.kappa_over_sigma * u;
                acc_wheel = (self.i0 * t_sh - t_hs) / c.j_fd;
                // front hub: the front hydraulic brake (§17.1)
                let load_h = t_hs - r_w * f_x;
                let (t_brake_h, acc_hub) = if fr[WHEEL] == 0 {
                    (load_h, 0.0)
                } else {
                    let tb = directed(braking.t_hyd_front, fr[WHEEL]);
                    (tb, (t_hs - r_w * f_x - tb) / c.j_hub)
                };
                // body (§15.2): rear brake and resistance; with coupling its speed is the input
                // and this is what a body of inertia J_veh would do (for the outputs a and jerk)
                let load_b = r_w * f_x;
                let (t_body, acc_body) = if self.coupling || fr[BODY] != 0 {
                    let t_rear = if self.coupling {
                        braking.t_hyd_rear
                    } else {
                        t_res = directed(self.vehicle.resistance_magnitude(v_body), fr[BODY]);
                        directed(braking.t_hyd_rear, fr[BODY])
                    };
                    (t_res + t_rear, (r_w * f_x - t_res - t_rear) / c.j_body)
                } else {
                    let cap = braking.t_hyd_rear + rolling;
                    t_res = if cap > 0.0 {
                        load_b * rolling / cap
                    } else {
                        0.0
                    };
                    (load_b, 0.0)
                };
                let du = r_w * (w_hub - omega_body) - v_body.abs() / c.sigma * u;
                dy[eh] = de_h;
                dy[l.rate(eh)] = acc_hub - acc_wheel;
                dy[ib] = if self.coupling { acc_body_in } else { acc_body };
                dy[ib + 1] = du;
                if FULL {
                    out.t_hs = t_hs;
                    out.f_x = f_x;
                    out.du = du;
                    out.acc_body = acc_body;
                    out.acc_hub = acc_hub;
                    out.t_coupling = r_w * f_x;
                    out.dt_coupling = r_w * c.c_kappa / c.sigma * du;
                    out.t_hyd_body = braking.t_hyd_rear;
                    out.friction[WHEEL] = FrictionPoint {
                        speed: w_hub,
                        load: load_h,
                        capacity: braking.t_hyd_front.max(0.0),
                        torque: -t_brake_h,
                    };
                    out.friction[BODY] = FrictionPoint {
                        speed: omega_body,
                        load: load_b,
                        capacity: (braking.t_hyd_rear + rolling).max(0.0),
                        torque: -t_body,
                    };
                }
                work_rate = t_m * w_s - t_brake_h * w_hub;
                work_rate -= if self.coupling {
                    // power into the outside body
                    r_w * f_x * omega_body
                } else {
                    t_body * omega_body
                };
            }
            _ => {
                if self.coupling {
                    // the wheel (with the body) is outside: its motion is the input, and the
                    // output shaft delivers i0 T_sh to it
                    acc_wheel = acc_body_in;
                    work_rate = t_m * w_s - self.i0 * t_sh * w_w;
                } else {
                    let load = self.i0 * t_sh;
                    let t_d = if fr[WHEEL] == 0 {
                        let cap = braking.t_hyd + rolling;
                        t_res = if cap > 0.0 { load * rolling / cap } else { 0.0 };
                        acc_wheel = 0.0;
                        load
                    } else {
                        t_res = directed(self.vehicle.resistance_magnitude(v_body), fr[WHEEL]);
                        let t_d = t_res + directed(braking.t_hyd, fr[WHEEL]);
                        acc_wheel = (self.i0 * t_sh - t_d) * self.inv.wheel;
                        t_d
                    };
                    work_rate = t_m * w_s - t_d * w_w;
                    if FULL {
                        out.friction[WHEEL] = FrictionPoint {
                            speed: w_w,
                            load,
                            capacity: (braking.t_hyd + rolling).max(0.0),
                            torque: -t_d,
                        };
                    }
                }
                if FULL {
                    out.t_coupling = self.i0 * t_sh;
                    out.t_hyd_body = braking.t_hyd;
                }
            }
        }
        if !work_rate.is_finite() {
            work_rate = f64::NAN;
        }

        // rigid reference (§8, §16.7): same commands, power cap and resistance at its own speed
        let w_ref = y[l.w_ref];
        let (b_ref, t_m_ref) = self.reference_from_shared(
            run,
            t,
            t_branch,
            w_ref,
            t_m,
            &shared.forces,
            Some(&shared),
            y,
        );
        let load_ref = self.i_tot * t_m_ref;
        let (acc_ref, t_fric_ref) = if fr[REFERENCE] == 0 {
            (0.0, load_ref)
        } else {
            let t_res_ref = directed(
                self.vehicle
                    .resistance_magnitude(self.vehicle.wheel_radius * w_ref),
                fr[REFERENCE],
            );
            let t_f = t_res_ref + directed(b_ref.t_hyd, fr[REFERENCE]);
            (
                (self.i_tot * t_m_ref - t_res_ref - directed(b_ref.t_hyd, fr[REFERENCE]))
                    * self.inv.eq,
                t_f,
            )
        };
        if FULL {
            out.friction[REFERENCE] = FrictionPoint {
                speed: w_ref,
                load: load_ref,
                capacity: (b_ref.t_hyd + rolling).max(0.0),
                torque: -t_fric_ref,
            };
        }

        // positions' rates
        dy[..nq].copy_from_slice(qd);
        // conditioned accelerations (§1 map)
        dy[nq + Layout::ES] = acc_sun - (1.0 + self.rho) * acc_carrier;
        dy[nq + Layout::PR] = acc_ring;
        dy[nq + Layout::PC] = acc_carrier;
        for d in dy[nq + Layout::EP..nq + Layout::EP + n].iter_mut() {
            *d += self.kappa_p * acc_carrier;
        }
        dy[nq + ew] = acc_wheel - acc_carrier * self.inv.i0;
        dy[l.w_ref] = acc_ref;
        dy[l.work] = work_rate;
        if let Some(il) = l.lag {
            dy[il] = dt_m;
        }
        if let Some(ib) = l.brake {
            let (dx, dfront, drear) = shared.actuator_rates;
            dy[ib] = dx[0];
            dy[ib + 1] = dfront;
            dy[ib + 2] = dx[1];
            dy[ib + 3] = drear;
        }
        if let Some(id) = l.deficit {
            dy[id] = shared.deficit_rate;
        }
        if !FULL {
            return;
        }
        out.t_m = t_m;
        out.t_cmd = t_cmd;
        out.t_dem = match (&self.driver, &run.inputs.t_m_cmd) {
            (Some(_), _) => self.driver_demand(run, t, w_s, &braking).0,
            (None, Some(r)) => r.at(t).0,
            (None, None) if t_branch < self.t0 => self.t_md,
            (None, None) => braking.t_reg,
        };
        out.dt_m = dt_m;
        out.braking = braking;
        out.t_res = t_res;
        out.t_sh = t_sh;
        out.dt_sh = -self.i0 * (self.k_w * de_w + self.c_w * dy[nq + ew]);
        if self.compliance.is_none() {
            out.dt_coupling = self.i0 * out.dt_sh;
        }
        out.acc_sun = acc_sun;
        out.acc_ring = acc_ring;
        out.acc_carrier = acc_carrier;
        out.acc_wheel = acc_wheel;
        out.acc_ref = acc_ref;
    }

    /// The signals of the shaper conditions at (t, y) (branch of the braking command from
    /// `t_branch`): coast-flank margin of the sun meshes, slip speed ω_s − i_tot ω_w, T_reg.
    pub fn shaper_signals(&self, run: &RunState, t: f64, t_branch: f64, y: &[f64]) -> Signals {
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
        let b = self
            .vehicle
            .braking(t, t_branch, w_s, run.inputs.brake_pedal.as_ref());
        // the command the shaper's conditions track: T_reg, or the driver's demand (§18.2)
        let (t_reg, dt_reg) = self.driver_demand(run, t, w_s, &b);
        Signals {
            t,
            coast_margin: dmax + self.db_s,
            slip_speed: w_s - self.i_tot * w_w,
            t_reg,
            dt_reg,
        }
    }
}

/// The model seen by the integrator on one segment between breakpoints.
pub struct Segment<'a> {
    /// The model.
    pub model: &'a Model,
    /// The runtime state in force over the segment (inputs, shaper discrete state).
    pub run: &'a RunState,
    /// Time that selects the branch of piecewise inputs (segment midpoint).
    pub t_branch: f64,
    /// Whether contact changes are events.
    pub events: bool,
}

impl OdeSystem for Segment<'_> {
    fn dim(&self) -> usize {
        self.model.layout.dim
    }
    #[inline]
    fn rhs(&self, t: f64, y: &[f64], dydt: &mut [f64]) {
        let mut out = Outputs::default();
        self.model
            .eval::<false>(self.run, t, self.t_branch, y, dydt, &mut out);
    }
    fn n_events(&self) -> usize {
        if self.events {
            4 * self.model.layout.n
        } else {
            0
        }
    }
    fn events(&self, _t: f64, y: &[f64], g: &mut [f64]) {
        let m = self.model;
        let n = m.layout.n;
        for i in 0..n {
            let e_p = y[Layout::EP + i];
            let d_s = m.r_bs * y[Layout::ES] + m.r_bp * e_p;
            let d_r = m.r_br * y[Layout::PR] - m.r_bp * e_p;
            g[4 * i] = d_s - m.db_s;
            g[4 * i + 1] = d_s + m.db_s;
            g[4 * i + 2] = d_r - m.db_r;
            g[4 * i + 3] = d_r + m.db_r;
        }
    }
}
