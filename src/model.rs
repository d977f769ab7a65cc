//! The PGEP equations of motion (spec §1–§7, §15): mesh deflections, backlash dead zone,
//! angle-varying stiffness, contact-only mesh damping, brake B1, output shaft, final drive,
//! vehicle (rigid or with the compliant half-shaft/tyre driveline of §15), motor command,
//! rigid reference speed and external work.
//!
//! **Coordinates (§1).** Absolute angles with one positive sense, integrated in the exactly
//! equivalent conditioned set φ_s = e_s + (1+ρ)φ_c, φ_pn = e_pn − κ_p φ_c, φ_w = e_w + φ_c/i0
//! (ρ = z_r/z_s, κ_p = (r_br − r_bp)/r_bp), so δ_sn = r_bs e_s + r_bp e_pn and
//! δ_rn = r_br φ_r − r_bp e_pn identically and the large carrier angle cancels.
//!
//! State vector y: positions q = [e_s, φ_r, φ_c, e_p1..e_pN, e_w, (e_h)], their rates q̇, then
//! the rigid-reference wheel speed ω_ref, the external work W, (the lagged motor torque when
//! `motor_torque_lag_s` > 0), and for §15 the body speed ω_v and the tyre deflection u.

use crate::gear::{sin_cos_cycles, GearSet};
use crate::params::{ParamError, Params};
use crate::shaper::Shaper;
use crate::solver::OdeSystem;
use crate::vehicle::{Braking, Vehicle};
use std::f64::consts::PI;

/// Largest supported number of planets.
pub const MAX_PLANETS: usize = 8;
/// Largest supported number of stiffness harmonics.
pub const MAX_HARMONICS: usize = 8;

/// Index map of the state vector.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layout {
    /// Number of planets N.
    pub n: usize,
    /// Number of position coordinates (4 + N, + 1 with compliance).
    pub nq: usize,
    /// Index of ω_ref (rigid reference wheel speed).
    pub w_ref: usize,
    /// Index of the external work W.
    pub work: usize,
    /// Index of the lagged motor torque, if any.
    pub lag: Option<usize>,
    /// Index of ω_v (body speed / r_w), with compliance.
    pub body: Option<usize>,
    /// Total dimension.
    pub dim: usize,
}

impl Layout {
    /// e_s.
    pub const ES: usize = 0;
    /// φ_r.
    pub const PR: usize = 1;
    /// φ_c.
    pub const PC: usize = 2;
    /// e_p1 (planets follow).
    pub const EP: usize = 3;
    /// e_w (final-drive output / wheel).
    pub fn ew(&self) -> usize {
        3 + self.n
    }
    /// e_h = φ_h − φ_d (compliance only).
    pub fn eh(&self) -> usize {
        4 + self.n
    }
    /// Rate of position coordinate i.
    pub fn rate(&self, i: usize) -> usize {
        self.nq + i
    }
}

/// Constants of the compliant driveline (§15.2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Compliance {
    /// Final-drive output inertia J_fd [kg·m²].
    pub j_fd: f64,
    /// Front hub inertia J_h [kg·m²].
    pub j_hub: f64,
    /// Body inertia J_veh = J_v − J_fd − J_h [kg·m²].
    pub j_body: f64,
    /// Half-shaft stiffness, both sides, k_hs [N·m/rad].
    pub k_hs: f64,
    /// Half-shaft damping, both sides, c_hs [N·m·s/rad].
    pub c_hs: f64,
    /// Axle slip stiffness C_κ (two tyres) [N].
    pub c_kappa: f64,
    /// Relaxation length σ [m].
    pub sigma: f64,
}

/// Everything the right-hand side computes at one point, for outputs and metrics.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Internals {
    /// Applied motor torque T_m [N·m].
    pub t_m: f64,
    /// Motor torque command before lag [N·m].
    pub t_cmd: f64,
    /// dT_m/dt [N·m/s].
    pub dt_m: f64,
    /// Braking quantities.
    pub braking: Braking,
    /// Driving resistance T_res [N·m].
    pub t_res: f64,
    /// Output-shaft torque T_sh [N·m].
    pub t_sh: f64,
    /// dT_sh/dt [N·m/s].
    pub dt_sh: f64,
    /// Sun-mesh deflections δ_sn [m].
    pub delta_s: [f64; MAX_PLANETS],
    /// Ring-mesh deflections δ_rn [m].
    pub delta_r: [f64; MAX_PLANETS],
    /// Sun-mesh forces F_sn [N].
    pub f_s: [f64; MAX_PLANETS],
    /// Ring-mesh forces F_rn [N].
    pub f_r: [f64; MAX_PLANETS],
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
    /// Half-shaft torque T_hs [N·m] (§15).
    pub t_hs: f64,
    /// Tyre force F_x [N] (§15).
    pub f_x: f64,
    /// du/dt [m/s] (§15).
    pub du: f64,
    /// Body angular acceleration ω̇_v [rad/s²] (§15).
    pub acc_body: f64,
    /// Hub acceleration φ̈_h (§15).
    pub acc_hub: f64,
    /// Rigid-reference wheel acceleration [rad/s²].
    pub acc_ref: f64,
    /// Torque the driveline puts on the body through its last compliance [N·m]: r_w F_x (§15)
    /// or i0 T_sh (rigid set, where wheel and body are one DOF). The coupling output of
    /// `vehicle_coupling`.
    pub t_coupling: f64,
    /// dT_coupling/dt [N·m/s] (analytic).
    pub dt_coupling: f64,
    /// Hydraulic torque that acts on the body [N·m]: T_hyd,R (§15) or T_hyd (rigid set).
    pub t_hyd_body: f64,
}

/// The model: all derived constants, computed once from [`Params`].
#[derive(Debug, Clone)]
pub struct Model {
    /// The parameters it was built from.
    pub params: Params,
    /// Derived gear quantities.
    pub gear: GearSet,
    /// Vehicle and braking.
    pub vehicle: Vehicle,
    /// Motor-torque shaper.
    pub shaper: Shaper,
    /// State layout.
    pub layout: Layout,
    /// Compliant driveline constants (§15), if enabled.
    pub compliance: Option<Compliance>,
    /// J_s = J_motor + J_sun [kg·m²].
    pub j_sun: f64,
    /// J_r [kg·m²].
    pub j_ring: f64,
    /// J_c + N m_p r_c² [kg·m²].
    pub j_carrier: f64,
    /// J_p [kg·m²].
    pub j_planet: f64,
    /// Inertia of the wheel DOF: J_v (rigid) or J_fd (§15) [kg·m²].
    pub j_wheel: f64,
    /// J_v = δ m r_w² [kg·m²].
    pub j_vehicle: f64,
    /// Rigid-driveline inertia at the wheel J_eq [kg·m²] (§8).
    pub j_eq: f64,
    /// Base radii [m].
    pub r_bs: f64,
    /// Planet base radius [m].
    pub r_bp: f64,
    /// Ring base radius [m].
    pub r_br: f64,
    /// ρ = z_r / z_s.
    pub rho: f64,
    /// κ_p = (r_br − r_bp)/r_bp.
    pub kappa_p: f64,
    /// Final drive ratio i0.
    pub i0: f64,
    /// Overall ratio i0 (1 + ρ).
    pub i_tot: f64,
    /// Mean stiffness k̄_sp, k̄_rp [N/m].
    pub k_sp: f64,
    /// k̄_rp [N/m].
    pub k_rp: f64,
    /// Mesh damping c_sp, c_rp [N·s/m] (§4.5).
    pub c_sp: f64,
    /// c_rp [N·s/m].
    pub c_rp: f64,
    /// Half backlash Δb (sun, ring) [m].
    pub db_s: f64,
    /// Ring half backlash [m].
    pub db_r: f64,
    /// Damping only in contact (§4.5).
    pub contact_only: bool,
    /// Number of harmonics used.
    pub n_harm: usize,
    /// Scaled harmonics (A_j, B_j), sun mesh.
    pub harm_s: [(f64, f64); MAX_HARMONICS],
    /// Scaled harmonics, ring mesh.
    pub harm_r: [(f64, f64); MAX_HARMONICS],
    /// Per-planet harmonic coefficients of the sun mesh: k_sn/k̄ = 1 + Σ_j (P_nj cos jθ_s + Q_nj sin jθ_s)
    /// with θ_s = z_s(φ_s − φ_c), i.e. (A_j, B_j) rotated by the phase 2πjγ_sn (§4.4).
    pub pq_s: [[(f64, f64); MAX_HARMONICS]; MAX_PLANETS],
    /// Same for the ring mesh with θ_r = z_r(φ_c − φ_r) and phase 2πj(γ_rn + γ_rs).
    pub pq_r: [[(f64, f64); MAX_HARMONICS]; MAX_PLANETS],
    /// 1/J_s, 1/J_r, 1/J_c, 1/J_p, 1/J_w, 1/J_eq, 1/i0 (hot-path reciprocals).
    inv: Inverses,
    /// Brake B1 stiffness and damping.
    pub k_b1: f64,
    /// c_B1 = 2 ζ √(k_B1 J_r).
    pub c_b1: f64,
    /// Output shaft stiffness k_w and damping c_w.
    pub k_w: f64,
    /// c_w.
    pub c_w: f64,
    /// t0 [s].
    pub t0: f64,
    /// T_md [N·m].
    pub t_md: f64,
    /// Motor lag time constant [s].
    pub lag: f64,
    /// Initial wheel (or body) speed [rad/s].
    pub omega_wheel0: f64,
    /// Outside motor-torque command [N·m] replacing the shaper (`shaper = external`), set by
    /// [`crate::sim::Simulation::set_inputs`] (src/inputs.rs).
    pub t_m_input: Option<crate::inputs::Ramp>,
    /// Wheel-side coupling to an outside vehicle model (`vehicle_coupling`): the body is
    /// outside and its speed is [`Model::v_body_input`].
    pub coupling: bool,
    /// Outside body speed v [m/s] (`vehicle_coupling`); `None` = held at the initial speed.
    pub v_body_input: Option<crate::inputs::Ramp>,
}

/// Reciprocals used on the hot path.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Inverses {
    sun: f64,
    ring: f64,
    carrier: f64,
    planet: f64,
    wheel: f64,
    eq: f64,
    i0: f64,
}

/// Dead zone κ(δ) of §4.2 and whether the mesh is in contact.
#[inline(always)]
fn dead_zone(d: f64, db: f64) -> (f64, bool) {
    if d > db {
        (d - db, true)
    } else if d < -db {
        (d + db, true)
    } else {
        (0.0, false)
    }
}

/// Inverse dead zone for a static force: δ such that k κ(δ) = F.
fn inverse_dead_zone(force: f64, k: f64, db: f64) -> f64 {
    if force > 0.0 {
        force / k + db
    } else if force < 0.0 {
        force / k - db
    } else {
        0.0
    }
}

impl Model {
    /// Builds the model; validates the parameters first.
    pub fn new(params: &Params) -> Result<Self, ParamError> {
        params.validate()?;
        let p = params.clone();
        let gear = GearSet::new(&p);
        let n = gear.n_planets;
        let rho = gear.z_ring / gear.z_sun;
        let i0 = p.final_drive_ratio;
        let i_tot = i0 * (1.0 + rho);
        let vehicle = Vehicle::new(&p, i_tot);
        let (r_bs, r_bp, r_br) = (
            gear.base_radius_sun,
            gear.base_radius_planet,
            gear.base_radius_ring,
        );
        let kappa_p = (r_br - r_bp) / r_bp;
        let j_sun = p.motor_rotor_inertia_kg_m2 + gear.sun_gear_inertia;
        let j_ring = gear.ring_inertia;
        let j_planet = gear.planet_inertia;
        let j_carrier =
            p.carrier_inertia_kg_m2 + n as f64 * gear.planet_mass * gear.carrier_radius.powi(2);
        let j_vehicle = p.rotating_mass_coeff * p.vehicle_mass_kg * p.wheel_radius_m.powi(2);
        let j_eq = j_vehicle
            + i0 * i0
                * (j_carrier
                    + (1.0 + rho).powi(2) * j_sun
                    + n as f64 * kappa_p * kappa_p * j_planet);
        let compliance = if p.driveline_compliance {
            let j_fd = p.fd_output_inertia_kg_m2;
            let j_hub = p.front_hub_inertia_kg_m2;
            let j_body = j_vehicle - j_fd - j_hub;
            if j_body <= 0.0 {
                return Err(ParamError::OutOfRange {
                    key: "front_hub_inertia_kg_m2".into(),
                    value: format!("{j_hub}"),
                    allowed: format!(
                        "J_fd + J_h < J_v = {j_vehicle:.3} kg·m² (body inertia must stay > 0)"
                    ),
                });
            }
            Some(Compliance {
                j_fd,
                j_hub,
                j_body,
                k_hs: 2.0 * p.halfshaft_stiffness_per_side_Nm_per_rad,
                c_hs: 2.0 * p.halfshaft_damping_per_side_Nms_per_rad,
                c_kappa: 2.0 * p.tyre_slip_stiffness_per_tyre_N,
                sigma: p.tyre_relaxation_length_m,
            })
        } else {
            None
        };
        let j_wheel = compliance.map_or(j_vehicle, |c| c.j_fd);
        // mesh damping (§4.5, pairing corrected)
        let zeta = p.mesh_damping_ratio;
        let c_sp = 2.0
            * zeta
            * (gear.k_mean_sp * j_sun * j_planet / (j_sun * r_bp * r_bp + j_planet * r_bs * r_bs))
                .sqrt();
        let c_rp = 2.0
            * zeta
            * (gear.k_mean_rp * j_ring * j_planet
                / (j_ring * r_bp * r_bp + j_planet * r_br * r_br))
                .sqrt();
        let n_harm = gear.harmonics_sp.a.len().min(MAX_HARMONICS);
        let mut harm_s = [(0.0, 0.0); MAX_HARMONICS];
        let mut harm_r = [(0.0, 0.0); MAX_HARMONICS];
        let sc = p.mesh_stiffness_scale;
        for j in 0..n_harm {
            harm_s[j] = (sc * gear.harmonics_sp.a[j], sc * gear.harmonics_sp.b[j]);
            harm_r[j] = (sc * gear.harmonics_rp.a[j], sc * gear.harmonics_rp.b[j]);
        }
        // term A cos j(θ − φ) + B sin j(θ − φ) = (A cos jφ − B sin jφ) cos jθ + (A sin jφ + B cos jφ) sin jθ
        let rotate = |h: &[(f64, f64); MAX_HARMONICS], phase: f64| {
            let mut pq = [(0.0, 0.0); MAX_HARMONICS];
            for j in 0..n_harm {
                let (sj, cj) = (2.0 * PI * (j + 1) as f64 * phase).sin_cos();
                let (a, b) = h[j];
                pq[j] = (a * cj - b * sj, a * sj + b * cj);
            }
            pq
        };
        let mut pq_s = [[(0.0, 0.0); MAX_HARMONICS]; MAX_PLANETS];
        let mut pq_r = [[(0.0, 0.0); MAX_HARMONICS]; MAX_PLANETS];
        for i in 0..n {
            pq_s[i] = rotate(&harm_s, gear.phase_sun[i]);
            pq_r[i] = rotate(&harm_r, gear.phase_ring[i] + gear.phase_ring_sun);
        }
        let inv = Inverses {
            sun: 1.0 / j_sun,
            ring: 1.0 / j_ring,
            carrier: 1.0 / j_carrier,
            planet: 1.0 / j_planet,
            wheel: 1.0 / j_wheel,
            eq: 1.0 / j_eq,
            i0: 1.0 / i0,
        };
        let nq = 4 + n + usize::from(compliance.is_some());
        let mut dim = 2 * nq + 2;
        let lag = if p.motor_torque_lag_s > 0.0 {
            dim += 1;
            Some(dim - 1)
        } else {
            None
        };
        let body = if compliance.is_some() {
            dim += 2;
            Some(dim - 2)
        } else {
            None
        };
        let layout = Layout {
            n,
            nq,
            w_ref: 2 * nq,
            work: 2 * nq + 1,
            lag,
            body,
            dim,
        };
        let k_b1 = p.brake_B1_stiffness_Nm_per_rad;
        let omega_wheel0 = p.initial_speed_kmh / 3.6 / p.wheel_radius_m;
        let mut model = Model {
            gear: gear.clone(),
            vehicle,
            shaper: Shaper::Conventional,
            t_m_input: None,
            coupling: p.vehicle_coupling,
            v_body_input: None,
            layout,
            compliance,
            j_sun,
            j_ring,
            j_carrier,
            j_planet,
            j_wheel,
            j_vehicle,
            j_eq,
            r_bs,
            r_bp,
            r_br,
            rho,
            kappa_p,
            i0,
            i_tot,
            k_sp: gear.k_mean_sp,
            k_rp: gear.k_mean_rp,
            c_sp,
            c_rp,
            db_s: gear.half_backlash_sun,
            db_r: gear.half_backlash_ring,
            contact_only: p.mesh_damping_contact_only,
            n_harm,
            harm_s,
            harm_r,
            pq_s,
            pq_r,
            inv,
            k_b1,
            c_b1: 2.0 * p.brake_B1_damping_ratio * (k_b1 * j_ring).sqrt(),
            k_w: p.output_shaft_stiffness_Nm_per_rad,
            c_w: p.output_shaft_damping_Nms_per_rad,
            t0: p.transition_time_s,
            t_md: p.md_motor_torque_Nm,
            lag: p.motor_torque_lag_s,
            omega_wheel0,
            params: p,
        };
        // TS-RBM end conditions: the regenerative command at t0 + Δt, at the motor speed
        // expected then (initial speed; Ec-BD is not power-limited at 80 km/h, spec §7)
        let t_end = model.t0 + model.params.ts_delta_t_s;
        let omega_s = model.omega_wheel0 * i_tot;
        let b = model.vehicle.braking(t_end, t_end, omega_s);
        model.shaper = Shaper::from_params(&model.params, b.t_reg, b.dt_reg);
        Ok(model)
    }

    /// Mesh frequency at the initial speed f_m = z_r (ω_c − ω_r)/2π [Hz] (§9).
    pub fn mesh_frequency(&self) -> f64 {
        self.gear.z_ring * self.omega_wheel0 * self.i0 / (2.0 * PI)
    }

    /// Inertia of the body that the coupling torque drives [kg·m²]: J_veh = J_v − J_fd − J_h
    /// (§15.2) or J_v (rigid set, wheel and body one DOF). With `vehicle_coupling` this inertia
    /// belongs to the outside vehicle model.
    pub fn j_body(&self) -> f64 {
        self.compliance.map_or(self.j_vehicle, |c| c.j_body)
    }

    /// 1/J of the wheel DOF [1/(kg·m²)].
    pub fn inv_wheel(&self) -> f64 {
        self.inv.wheel
    }

    /// Outside body speed and its rate (v [m/s], v̇ [m/s²]) at t with `vehicle_coupling`.
    #[inline(always)]
    fn body_input(&self, t: f64) -> (f64, f64) {
        match &self.v_body_input {
            Some(r) => r.at(t),
            None => (self.vehicle.wheel_radius * self.omega_wheel0, 0.0),
        }
    }

    /// Times at which the inputs are not smooth (the integrator stops and restarts there).
    pub fn breakpoints(&self) -> Vec<f64> {
        let mut b = self.shaper.breakpoints(self.t0);
        b.push(self.t0 + self.params.pedal_ramp_s);
        b.sort_by(|x, y| x.total_cmp(y));
        b.dedup();
        b
    }

    /// Motor torque command (shaper, then the motor envelope) and its rate.
    #[inline(always)]
    fn motor_command(&self, t: f64, t_branch: f64, omega_sun: f64, b: &Braking) -> (f64, f64) {
        let (cmd, dcmd) = match &self.t_m_input {
            Some(r) => r.at(t),
            None => self.shaper_torque(t, t_branch, omega_sun, b),
        };
        let lo = -self.vehicle.regen_limit(omega_sun);
        let hi = self.vehicle.drive_limit(omega_sun);
        if cmd < lo {
            (lo, 0.0)
        } else if cmd > hi {
            (hi, 0.0)
        } else {
            (cmd, dcmd)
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
    /// `t_branch` (equal to t except at breakpoints). Fills `out` with the internals.
    #[inline(always)]
    pub fn eval<const FULL: bool>(
        &self,
        t: f64,
        t_branch: f64,
        y: &[f64],
        dy: &mut [f64],
        out: &mut Internals,
    ) {
        // the number of stiffness harmonics is a compile-time constant of the hot loop
        match self.n_harm {
            0 => self.eval_j::<FULL, 0>(t, t_branch, y, dy, out),
            1 => self.eval_j::<FULL, 1>(t, t_branch, y, dy, out),
            2 => self.eval_j::<FULL, 2>(t, t_branch, y, dy, out),
            3 => self.eval_j::<FULL, 3>(t, t_branch, y, dy, out),
            4 => self.eval_j::<FULL, 4>(t, t_branch, y, dy, out),
            5 => self.eval_j::<FULL, 5>(t, t_branch, y, dy, out),
            6 => self.eval_j::<FULL, 6>(t, t_branch, y, dy, out),
            7 => self.eval_j::<FULL, 7>(t, t_branch, y, dy, out),
            _ => self.eval_j::<FULL, MAX_HARMONICS>(t, t_branch, y, dy, out),
        }
    }

    #[inline(always)]
    fn eval_j<const FULL: bool, const J: usize>(
        &self,
        t: f64,
        t_branch: f64,
        y: &[f64],
        dy: &mut [f64],
        out: &mut Internals,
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
        let (ss, cs) =
            sin_cos_cycles((self.gear.z_sun * e_s + self.gear.z_ring * phi_c) * (0.5 / PI));
        let (sr, cr) = sin_cos_cycles(self.gear.z_ring * (phi_c - phi_r) * (0.5 / PI));
        let pw_s = Self::powers::<J>(cs, ss);
        let pw_r = Self::powers::<J>(cr, sr);

        let mut sum_fs = 0.0;
        let mut sum_fr = 0.0;
        let mut sum_carrier = 0.0;
        let (rbs, rbp, rbr) = (self.r_bs, self.r_bp, self.r_br);
        for i in 0..n {
            let e_p = q[Layout::EP + i];
            let de_p = qd[Layout::EP + i];
            // deflections (§4.1)
            let d_s = rbs * e_s + rbp * e_p;
            let d_r = rbr * phi_r - rbp * e_p;
            let dd_s = rbs * de_s + rbp * de_p;
            let dd_r = rbr * w_r - rbp * de_p;
            // stiffness (§4.4): angle 2π(ξ) = θ − 2πγ
            let k_s = self.k_sp * Self::stiffness_factor::<J>(&pw_s, &self.pq_s[i]);
            let k_r = self.k_rp * Self::stiffness_factor::<J>(&pw_r, &self.pq_r[i]);
            // backlash (§4.2) and contact-only damping (§4.5)
            let (ks, in_s) = dead_zone(d_s, self.db_s);
            let (kr, in_r) = dead_zone(d_r, self.db_r);
            let f_s = k_s * ks
                + if in_s || !self.contact_only {
                    self.c_sp * dd_s
                } else {
                    0.0
                };
            let f_r = k_r * kr
                + if in_r || !self.contact_only {
                    self.c_rp * dd_r
                } else {
                    0.0
                };
            sum_fs += f_s;
            sum_fr += f_r;
            sum_carrier += (rbs + rbp) * f_s + (rbr - rbp) * f_r;
            // planet (§5): J_p φ̈_p = −r_bp F_s + r_bp F_r
            let acc_p = rbp * (f_r - f_s) * self.inv.planet;
            dy[nq + Layout::EP + i] = acc_p;
            if FULL {
                out.acc_planet[i] = acc_p;
                out.delta_s[i] = d_s;
                out.delta_r[i] = d_r;
                out.f_s[i] = f_s;
                out.f_r[i] = f_r;
                out.k_s[i] = k_s;
                out.k_r[i] = k_r;
            }
        }

        // vehicle side
        let v_wheel = self.vehicle.wheel_radius * w_w;
        let r_w = self.vehicle.wheel_radius;
        // body speed: the body state, the wheel (rigid set), or the outside input (coupling)
        let (omega_body, v_body, acc_body_in) = if self.coupling {
            let (v, dv) = self.body_input(t);
            (v / r_w, v, dv / r_w)
        } else {
            match (self.compliance, l.body) {
                (Some(_), Some(b)) => (y[b], r_w * y[b], 0.0),
                _ => (w_w, v_wheel, 0.0),
            }
        };
        let mut braking = self.vehicle.braking(t, t_branch, w_s);
        let (t_cmd, dt_cmd) = self.motor_command(t, t_branch, w_s, &braking);
        let (t_m, dt_m) = match l.lag {
            Some(il) => (y[il], (t_cmd - y[il]) / self.lag),
            None => (t_cmd, dt_cmd),
        };
        // hydraulic fill of the shaped torque (src/shaper.rs)
        self.apply_hydraulic_fill(t_branch, &mut braking, t_m, dt_m);
        let (t_res, _) = self.vehicle.resistance(v_body);
        // output shaft (§5): T_sh = k_w(φ_c − i0 φ_w) + c_w(φ̇_c − i0 φ̇_w) = −i0 (k_w e_w + c_w ė_w)
        let t_sh = -self.i0 * (self.k_w * e_w + self.c_w * de_w);

        let acc_sun = (t_m - rbs * sum_fs) * self.inv.sun;
        let acc_ring = (-rbr * sum_fr - self.k_b1 * phi_r - self.c_b1 * w_r) * self.inv.ring;
        let acc_carrier = (sum_carrier - t_sh) * self.inv.carrier;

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
                let f_x = c.c_kappa / c.sigma * u;
                acc_wheel = (self.i0 * t_sh - t_hs) / c.j_fd;
                let acc_hub = (t_hs - r_w * f_x - braking.t_hyd_front) / c.j_hub;
                // body (§15.2); with coupling its speed is the input and this is what a body of
                // inertia J_veh under T_res(v) would do (for the outputs a and jerk)
                let acc_body = (r_w * f_x - t_res - braking.t_hyd_rear) / c.j_body;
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
                }
                work_rate = t_m * w_s - braking.t_hyd_front * w_hub;
                work_rate -= if self.coupling {
                    // power into the outside body
                    r_w * f_x * omega_body
                } else {
                    (t_res + braking.t_hyd_rear) * omega_body
                };
            }
            _ => {
                let t_d = t_res + braking.t_hyd;
                if self.coupling {
                    // the wheel (with the body) is outside: its motion is the input, and the
                    // output shaft delivers i0 T_sh to it
                    acc_wheel = acc_body_in;
                    work_rate = t_m * w_s - self.i0 * t_sh * w_w;
                } else {
                    acc_wheel = (self.i0 * t_sh - t_d) * self.inv.wheel;
                    work_rate = t_m * w_s - t_d * w_w;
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
        let w_s_ref = w_ref * self.i_tot;
        let mut b_ref = self.vehicle.braking(t, t_branch, w_s_ref);
        let (t_m_ref, dt_m_ref) = match l.lag {
            Some(_) => (t_m, 0.0),
            None => self.motor_command(t, t_branch, w_s_ref, &b_ref),
        };
        self.apply_hydraulic_fill(t_branch, &mut b_ref, t_m_ref, dt_m_ref);
        let (t_res_ref, _) = self.vehicle.resistance(self.vehicle.wheel_radius * w_ref);
        let acc_ref = (self.i_tot * t_m_ref - t_res_ref - b_ref.t_hyd) * self.inv.eq;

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
        if !FULL {
            return;
        }
        out.t_m = t_m;
        out.t_cmd = t_cmd;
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
        let (t_res, _) = self.vehicle.resistance(r_w * omega_body);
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
        if let Some(ib) = l.body {
            a[ib] = 1e2 * rate;
            a[ib + 1] = 1e3 * angle;
            a[l.eh()] = 1e2 * angle;
            a[l.rate(l.eh())] = rate;
        }
        a
    }
}

/// The model seen by the integrator on one segment between breakpoints.
pub struct Segment<'a> {
    /// The model.
    pub model: &'a Model,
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
        let mut out = Internals::default();
        self.model
            .eval::<false>(t, self.t_branch, y, dydt, &mut out);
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

#[cfg(test)]
mod tests {
    use super::*;

    /// §5 static check: with mean stiffness and a balanced wheel load, F_sn = F_rn = T_m/(N r_bs),
    /// T_sh/T_m = 1 + z_r/z_s and the ring rotates by −N r_br F/k_B1 (N = 3, 4, 5).
    #[test]
    fn static_load_split() {
        for n in [3u32, 4, 5] {
            let mut p = Params::reference();
            p.n_planets = n;
            p.mesh_stiffness_model = crate::params::StiffnessModel::None;
            let m = Model::new(&p).unwrap();
            let f = 50.0 / (n as f64 * m.r_bs);
            // balanced static state: no acceleration (wheel load = i_tot T_m)
            let d_s = inverse_dead_zone(f, m.k_sp, m.db_s);
            let d_r = inverse_dead_zone(f, m.k_rp, m.db_r);
            let phi_r = -m.r_br * n as f64 * f / m.k_b1;
            let e_p = (m.r_br * phi_r - d_r) / m.r_bp;
            let e_s = (d_s - m.r_bp * e_p) / m.r_bs;
            let mut y = vec![0.0; m.layout.dim];
            y[Layout::ES] = e_s;
            y[Layout::PR] = phi_r;
            for i in 0..n as usize {
                y[Layout::EP + i] = e_p;
            }
            let t_sh = 50.0 * (1.0 + m.rho);
            y[m.layout.ew()] = -t_sh / (m.i0 * m.k_w);
            let mut dy = vec![0.0; m.layout.dim];
            let mut out = Internals::default();
            m.eval::<true>(0.1, 0.1, &y, &mut dy, &mut out);
            for i in 0..n as usize {
                assert!(
                    (out.f_s[i] - f).abs() < 1e-9 * f,
                    "F_s {} vs {}",
                    out.f_s[i],
                    f
                );
                assert!((out.f_r[i] - f).abs() < 1e-9 * f);
            }
            if n == 4 {
                assert!((f - 211.08).abs() < 0.01, "{f}");
            }
            assert!((out.t_sh / 50.0 - 2.819672131147541).abs() < 1e-9);
            assert!((phi_r + 165.42e-6).abs() < 0.05e-6, "{phi_r}");
            // every gear residual vanishes (wheel side carries the resistance imbalance only)
            for i in [Layout::ES, Layout::PR, Layout::PC] {
                assert!(
                    dy[m.layout.rate(i)].abs() < 3e-7,
                    "residual {i}: {}",
                    dy[m.layout.rate(i)]
                );
            }
            for i in 0..n as usize {
                assert!(dy[m.layout.rate(Layout::EP + i)].abs() < 3e-7);
            }
        }
    }

    /// The initial state carries the rigid-body acceleration: every body accelerates at the
    /// kinematic rate and the mesh deflection rates stay zero.
    #[test]
    fn initial_state_is_quasi_static() {
        let mut p = Params::reference();
        p.mesh_stiffness_model = crate::params::StiffnessModel::None;
        let m = Model::new(&p).unwrap();
        let y = m.initial_state();
        let mut dy = vec![0.0; m.layout.dim];
        let mut out = Internals::default();
        m.eval::<true>(0.0, 0.0, &y, &mut dy, &mut out);
        let alpha = out.acc_wheel;
        assert!((out.acc_carrier - m.i0 * alpha).abs() < 1e-6 * out.acc_carrier.abs());
        assert!((out.acc_sun - (1.0 + m.rho) * m.i0 * alpha).abs() < 1e-6 * out.acc_sun.abs());
        assert!(out.acc_ring.abs() < 1e-6);
        // v0 = 80 km/h, acceleration about 1.1 m/s² (§7)
        assert!((alpha * 0.289 - 1.0992).abs() < 2e-3, "{}", alpha * 0.289);
        let v = y[m.layout.rate(Layout::PC)] / m.i0 * 0.289;
        assert!((v - 80.0 / 3.6).abs() < 1e-12);
    }
}
