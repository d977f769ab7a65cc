//! The outputs at a point of the trajectory (spec §8, §15.4): one struct for the samples, the
//! FMU outputs and the metrics, filled by the right-hand side and completed here.

use super::friction::{FrictionPoint, BODY, N_FRICTION, WHEEL};
use super::layout::Layout;
use super::run_state::RunState;
use super::vehicle::Braking;
use super::{Model, MAX_PLANETS};

/// One output sample (spec §8, §15.4, reference README columns) and everything the right-hand
/// side computes at that point: [`Model::eval`] with `FULL` fills the right-hand-side fields,
/// [`Model::outputs_at`] completes the vehicle-level ones. SI units.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Outputs {
    /// Time t [s].
    pub t: f64,
    /// Vehicle (body) speed v [m/s].
    pub v: f64,
    /// Vehicle acceleration a [m/s²].
    pub a: f64,
    /// Analytic jerk [m/s³] (§8, §15.4).
    pub jerk: f64,
    /// Planet-mean ring–planet LOA acceleration a_rp [m/s²] (§8).
    pub a_rp: f64,
    /// Per-planet RMS √(mean_n δ̈_rn²) [m/s²] (§8).
    pub a_rp_planet_rms: f64,
    /// Applied motor torque T_m [N·m].
    pub t_m: f64,
    /// Regenerative command T_reg [N·m].
    pub t_reg: f64,
    /// Total hydraulic torque at the wheels [N·m].
    pub t_hyd: f64,
    /// Driving resistance [N·m].
    pub t_res: f64,
    /// Output-shaft torque T_sh [N·m].
    pub t_sh: f64,
    /// Braking severity z [-].
    pub z: f64,
    /// Absolute sun, carrier, ring speeds [rad/s].
    pub w_sun: f64,
    /// Carrier speed [rad/s].
    pub w_carrier: f64,
    /// Ring speed [rad/s].
    pub w_ring: f64,
    /// Rigid-reference speed v_ref [m/s] (§8).
    pub v_ref: f64,
    /// Final-drive output speed r_w φ̇_w [m/s] (= v without compliance).
    pub v_fd: f64,
    /// Hub speed [m/s] (= v without compliance).
    pub v_hub: f64,
    /// Half-shaft torque [N·m] (§15; 0 without compliance).
    pub t_hs: f64,
    /// Tyre force F_x [N] (§15; 0 without compliance).
    pub f_x: f64,
    /// Number of planets.
    pub n: usize,
    /// Sun-mesh deflections δ_sn [m].
    pub delta_s: [f64; MAX_PLANETS],
    /// Ring-mesh deflections δ_rn [m].
    pub delta_r: [f64; MAX_PLANETS],
    /// Sun-mesh forces [N].
    pub f_s: [f64; MAX_PLANETS],
    /// Ring-mesh forces [N].
    pub f_r: [f64; MAX_PLANETS],
    /// External work W [J].
    pub work: f64,
    /// Torque the driveline puts on the body through its last compliance [N·m] (r_w F_x with
    /// §15, i0 T_sh on the rigid set): the coupling output of `vehicle_coupling`.
    pub t_coupling: f64,
    /// dT_coupling/dt [N·m/s] (analytic).
    pub dt_coupling: f64,
    /// Hydraulic torque on the body [N·m] (T_hyd,R with §15, T_hyd on the rigid set).
    pub t_hyd_body: f64,
    /// Inertia of that body, angle-equivalent at the wheel [kg·m²] (`Model::j_body`).
    pub j_body: f64,
    // ---- right-hand-side internals (Model::eval with FULL)
    /// Motor torque command before lag [N·m].
    pub t_cmd: f64,
    /// Motor-torque demand before the shaper and the envelope [N·m]: the driver's (§18.1), the
    /// outside T_m_cmd, or the t0 scenario's step (T_md, then T_reg).
    pub t_dem: f64,
    /// dT_m/dt [N·m/s].
    pub dt_m: f64,
    /// Braking quantities.
    pub braking: Braking,
    /// dT_sh/dt [N·m/s].
    pub dt_sh: f64,
    /// Sun-mesh stiffness k_sn [N/m].
    pub k_s: [f64; MAX_PLANETS],
    /// Ring-mesh stiffness k_rn [N/m].
    pub k_r: [f64; MAX_PLANETS],
    /// Absolute accelerations φ̈_s, φ̈_r, φ̈_c, φ̈_w [rad/s²].
    pub acc_sun: f64,
    /// φ̈_r.
    pub acc_ring: f64,
    /// φ̈_c.
    pub acc_carrier: f64,
    /// φ̈_w (final-drive output).
    pub acc_wheel: f64,
    /// Planet accelerations φ̈_pn.
    pub acc_planet: [f64; MAX_PLANETS],
    /// du/dt [m/s] (§15).
    pub du: f64,
    /// Body angular acceleration ω̇_v [rad/s²] (§15).
    pub acc_body: f64,
    /// Hub acceleration φ̈_h (§15).
    pub acc_hub: f64,
    /// Rigid-reference wheel acceleration [rad/s²].
    pub acc_ref: f64,
    /// Stick/slip quantities of the braked DOFs (§17.1): wheel or hub, body, rigid reference.
    pub friction: [FrictionPoint; N_FRICTION],
}

impl Model {
    /// Outputs at (t, y) under the runtime state `run`, with right-continuous inputs.
    pub fn outputs_at(&self, run: &RunState, t: f64, y: &[f64]) -> Outputs {
        let mut o = Outputs::default();
        self.outputs_at_into(run, t, y, &mut o);
        o
    }

    /// [`Model::outputs_at`] written into `o` (the same contents), for a sampling loop that
    /// keeps one buffer.
    #[inline]
    pub fn outputs_at_into(&self, run: &RunState, t: f64, y: &[f64], o: &mut Outputs) {
        let mut dy = [0.0f64; 64];
        // right-continuous branch: a time just after t selects the post-breakpoint formula
        let t_branch = t + 1e-12 * (1.0 + t.abs());
        self.outputs_into(run, t, t_branch, y, &mut dy[..self.layout.dim], o);
    }

    /// Outputs at (t, y) under `run` with the piecewise inputs' branch of `t_branch` (as
    /// [`Model::eval`]) written into `o` (reset first), and the right-hand side f(t, y) into
    /// `dy` (the same bits as an evaluation without the outputs): one evaluation serves an
    /// integrator's derivative and a sample at the same point, and a caller keeps one buffer
    /// instead of moving the ~0.5 kB struct every step.
    #[inline]
    pub fn outputs_into(
        &self,
        run: &RunState,
        t: f64,
        t_branch: f64,
        y: &[f64],
        dy: &mut [f64],
        o: &mut Outputs,
    ) {
        let l = self.layout;
        *o = Outputs::default();
        self.eval::<true>(run, t, t_branch, y, dy, o);
        let nq = l.nq;
        let n = l.n;
        let r_w = self.vehicle.wheel_radius;
        let w_c = y[nq + Layout::PC];
        let w_s = y[nq + Layout::ES] + (1.0 + self.rho) * w_c;
        let w_w = y[nq + l.ew()] + w_c / self.i0;
        // a_rp (§8): δ̈_rn = r_br φ̈_r − r_bp φ̈_pn − (r_br − r_bp) φ̈_c
        let mut sum = 0.0;
        let mut sum2 = 0.0;
        for i in 0..n {
            let d = self.r_br * o.acc_ring
                - self.r_bp * o.acc_planet[i]
                - (self.r_br - self.r_bp) * o.acc_carrier;
            sum += d;
            sum2 += d * d;
        }
        let b = o.braking;
        // dT_hyd/dt including the power cap's speed dependence
        let mut dt_hyd = b.dt_hyd;
        let acc_sun = o.acc_sun;
        let actuator = self.layout.brake.is_some();
        if !actuator
            && b.motor_limited
            && self.vehicle.motor_power / w_s.abs().max(1e-9) < self.vehicle.motor_regen_torque
        {
            dt_hyd += -self.i_tot * self.vehicle.motor_power * acc_sun / (w_s * w_s);
        }
        // ... and the regenerative fade's (§17.2): dλ/dt = (r_w ω̇_s / i_tot)/(v_hi − v_lo)
        let veh = &self.vehicle;
        let v_m = r_w * w_s / self.i_tot;
        if !actuator && !b.motor_limited && v_m > veh.fade_low && v_m < veh.fade_high {
            let dlam = r_w * acc_sun / self.i_tot / (veh.fade_high - veh.fade_low);
            dt_hyd -= veh.electric_share * b.f_front * r_w * dlam;
        }
        let (v, a, jerk, v_hub, t_hs, f_x) = match (self.compliance, l.body) {
            (Some(c), Some(ib)) => {
                let v = r_w * y[ib];
                let a = r_w * o.acc_body;
                let (_, dres) = self.vehicle.resistance(v);
                // the rear friction torque's rate: the command's, or the actuator state's (§21.1)
                let dt_hyd_rear = match l.brake {
                    Some(ib) => dy[ib + 3],
                    None => b.dt_hyd_rear,
                };
                // dT_res/dt = dres · dv/dt, with the body's actual rate (the input's when coupled)
                let dv = r_w * dy[ib];
                let jerk =
                    r_w * (r_w * c.c_kappa / c.sigma * o.du - (dres * dv + dt_hyd_rear)) / c.j_body;
                let w_hub = w_w + y[nq + l.eh()];
                (v, a, jerk, r_w * w_hub, o.t_hs, o.f_x)
            }
            _ => {
                // with vehicle_coupling the wheel follows the input; a is then what a body of
                // inertia J_v under T_res(v) and T_hyd would do (the rigid set's own formula)
                let a = if self.coupling {
                    r_w * (self.i0 * o.t_sh - o.t_res - b.t_hyd) * self.inv_wheel()
                } else {
                    r_w * o.acc_wheel
                };
                let (_, dres) = self.vehicle.resistance(r_w * w_w);
                let dt_d = dres * r_w * o.acc_wheel + dt_hyd;
                let jerk = r_w * (self.i0 * o.dt_sh - dt_d) / self.j_wheel;
                (r_w * w_w, a, jerk, r_w * w_w, 0.0, 0.0)
            }
        };
        // the right-hand side filled `o` (torques, deflections, forces, accelerations, and the
        // §15 / coupling quantities); complete the vehicle-level outputs
        // a body held at rest (§17.1) has no jerk
        let held = match l.body {
            Some(_) => run.friction.mode[BODY] == 0,
            None => run.friction.mode[WHEEL] == 0,
        };
        // with vehicle_coupling the body's stick state is outside: a body at rest (input speed
        // 0, not moving off) whose friction brakes and rolling resistance hold the torque it
        // gets is held there too (§17.1), so the predicted a and jerk are 0, not the free
        // body's
        let coupled_held = self.coupling && {
            let (v_in, dv_in) = match &run.inputs.v_body {
                Some(r) => r.at(t),
                None => (v, 0.0),
            };
            let (load, cap) = match l.body {
                Some(_) => (o.t_coupling, b.t_hyd_rear + self.vehicle.rolling_torque()),
                None => (o.t_coupling, b.t_hyd + self.vehicle.rolling_torque()),
            };
            v_in == 0.0 && dv_in == 0.0 && load.abs() <= cap
        };
        let (a, jerk) = if coupled_held {
            (0.0, 0.0)
        } else if held && !self.coupling {
            (a, 0.0)
        } else {
            (a, jerk)
        };
        o.t = t;
        o.v = v;
        o.a = a;
        o.jerk = jerk;
        o.a_rp = sum / n as f64;
        o.a_rp_planet_rms = (sum2 / n as f64).sqrt();
        o.t_reg = b.t_reg;
        o.t_hyd = b.t_hyd;
        o.z = b.z;
        o.w_sun = w_s;
        o.w_carrier = w_c;
        o.w_ring = y[nq + Layout::PR];
        o.v_ref = r_w * y[l.w_ref];
        o.v_fd = r_w * w_w;
        o.v_hub = v_hub;
        o.t_hs = t_hs;
        o.f_x = f_x;
        o.n = n;
        o.work = y[l.work];
        o.j_body = self.j_body();
    }
}
