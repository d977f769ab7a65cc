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
//!
//! Files: [`layout`] (state index map), [`rhs`] (the right-hand side), [`run_state`] (the
//! runtime state it reads), [`init`] (initial state, energy, tolerances), [`outputs`] (one output struct),
//! [`gear`] (geometry, ISO 6336 stiffness, harmonics), [`vehicle`] (resistance, braking
//! split), [`modes`] (modal analysis). A [`Model`] is immutable once built: the runtime state
//! (outside inputs, the shaper's discrete state) is owned by [`crate::sim::Simulation`].

mod command;
pub mod driver;
pub mod friction;
pub mod gear;
mod init;
pub mod layout;
pub mod modes;
pub mod outputs;
pub mod rhs;
pub mod run_state;
pub mod vehicle;

pub use layout::{Compliance, Layout};
pub use outputs::Outputs;
pub use rhs::Segment;
pub use run_state::RunState;

use crate::params::{ParamError, Params, ShaperKind};
use crate::shaper::Shaper;
use gear::GearSet;
use std::f64::consts::PI;
use vehicle::Vehicle;

/// Largest supported number of planets.
pub const MAX_PLANETS: usize = 8;
/// Largest supported number of stiffness harmonics.
pub const MAX_HARMONICS: usize = 8;

/// The model: all derived constants, computed once from [`Params`]; immutable after [`Model::new`].
#[derive(Debug, Clone)]
pub struct Model {
    /// The parameters it was built from.
    pub params: Params,
    /// Derived gear quantities.
    pub gear: GearSet,
    /// Vehicle and braking.
    pub vehicle: Vehicle,
    /// Motor-torque shaper: its design (the discrete state of a stateful shaper is runtime
    /// state, [`RunState::shaper`]).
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
    /// Brake actuator (§21.1): dead time T_d, time constant τ_b [s], rate limit R_b [N·m/s].
    pub brake_actuator: (f64, f64, f64),
    /// Initial wheel (or body) speed [rad/s].
    pub omega_wheel0: f64,
    /// Wheel-side coupling to an outside vehicle model (`vehicle_coupling`): the body is
    /// outside and its speed is the input `v_body` ([`RunState::inputs`]).
    pub coupling: bool,
    /// The driver mode (`driver_input`, §18): pedals → demand, the shaper re-armed at every
    /// reversal; `None`: the t0 scenario or the outside `T_m_cmd`.
    pub driver: Option<driver::Driver>,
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
                kappa_over_sigma: 2.0 * p.tyre_slip_stiffness_per_tyre_N
                    / p.tyre_relaxation_length_m,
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
        let brake = if p.brake_actuator {
            dim += 4;
            Some(dim - 4)
        } else {
            None
        };
        let deficit = if p.blending == crate::params::Blending::Shaped {
            dim += 1;
            Some(dim - 1)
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
            brake,
            deficit,
            dim,
        };
        let k_b1 = p.brake_B1_stiffness_Nm_per_rad;
        let omega_wheel0 = p.initial_speed_kmh / 3.6 / p.wheel_radius_m;
        // the shaper's design, before the model: the TS-RBM end conditions are the
        // regenerative command at t0 + Δt at the motor speed expected then (initial speed;
        // Ec-BD is not power-limited at 80 km/h, spec §7)
        let t_end = p.transition_time_s + p.ts_delta_t_s;
        let omega_s = omega_wheel0 * i_tot;
        let b = vehicle.braking(t_end, t_end, omega_s, None);
        // the input-shaped ramp's design mode (spec §15.5): given, or the first damped
        // driveline mode of the same parameters with the conventional step
        let zv_mode = match (p.shaper, p.zv_freq_Hz > 0.0) {
            (ShaperKind::InputShaped, false) => modes::first_driveline_mode(&p)?,
            _ => (p.zv_freq_Hz, p.zv_damping_ratio),
        };
        let shaper = Shaper::from_params(&p, &vehicle, omega_s, (b.t_reg, b.dt_reg), zv_mode);
        let driver = p
            .driver_input
            .then(|| driver::Driver::new(&p, &shaper, i_tot));
        Ok(Model {
            driver,
            gear: gear.clone(),
            vehicle,
            shaper,
            coupling: p.vehicle_coupling,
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
            brake_actuator: (
                p.brake_dead_time_s,
                p.brake_time_constant_s,
                p.brake_rate_limit_Nm_per_s,
            ),
            omega_wheel0,
            params: p,
        })
    }

    /// Mesh frequency at the initial speed f_m = z_r (ω_c − ω_r)/2π [Hz] (§9).
    pub fn mesh_frequency(&self) -> f64 {
        self.gear.z_ring * self.omega_wheel0 * self.i0 / (2.0 * PI)
    }

    /// Mesh frequency at state y, f_m = z_r |ω_c − ω_r|/2π [Hz] (§9, §17.5).
    pub fn mesh_frequency_of(&self, y: &[f64]) -> f64 {
        let l = self.layout;
        let w = y[l.rate(Layout::PC)] - y[l.rate(Layout::PR)];
        self.gear.z_ring * w.abs() / (2.0 * PI)
    }

    /// Floor of the step-cap frequency f_floor = f_p / 2 [Hz] (§17.5), f_p the planet mesh mode
    /// √(r_bp²(k̄_sp + k̄_rp)/J_p)/2π (§10): at low speed the step cap follows the mesh modes.
    pub fn step_floor_frequency(&self) -> f64 {
        0.5 * modes::planet_mode_closed_form(self)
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

    /// Times at which the inputs are not smooth (the integrator stops and restarts there).
    pub fn breakpoints(&self) -> Vec<f64> {
        let mut b = self.shaper.breakpoints(self.t0);
        b.push(self.t0 + self.params.pedal_ramp_s);
        b.sort_by(|x, y| x.total_cmp(y));
        b.dedup();
        b
    }
}

#[cfg(test)]
mod tests {
    use super::init::inverse_dead_zone;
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
            let mut out = Outputs::default();
            m.eval::<true>(&RunState::initial(&m), 0.1, 0.1, &y, &mut dy, &mut out);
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
        let mut out = Outputs::default();
        m.eval::<true>(&RunState::initial(&m), 0.0, 0.0, &y, &mut dy, &mut out);
        let alpha = out.acc_wheel;
        assert!((out.acc_carrier - m.i0 * alpha).abs() < 1e-6 * out.acc_carrier.abs());
        assert!((out.acc_sun - (1.0 + m.rho) * m.i0 * alpha).abs() < 1e-6 * out.acc_sun.abs());
        assert!(out.acc_ring.abs() < 1e-6);
        // v0 = 80 km/h, acceleration about 1.1 m/s² (§7)
        assert!((alpha * 0.289 - 1.0992).abs() < 2e-3, "{}", alpha * 0.289);
        let v = y[m.layout.rate(Layout::PC)] / m.i0 * 0.289;
        assert!((v - 80.0 / 3.6).abs() < 1e-12);
    }

    /// §18.2: the driver mode's shared left/right evaluation at a step's end has the bits of
    /// two separate evaluations, on every branch: the internal brake ramp's breakpoints t0 and
    /// t0 + ramp, a blend's start and end, an outside brake pedal, for every shaper with a
    /// blend, the rate limit and none.
    #[test]
    fn driver_command_limits_have_the_bits_of_two_evaluations() {
        use crate::inputs::Ramp;
        use crate::params::ShaperKind;
        use driver::DriverState;
        let mut checked = 0;
        for shaper in [
            ShaperKind::Tsrbm,
            ShaperKind::InputShaped,
            ShaperKind::RateLimit,
            ShaperKind::Conventional,
        ] {
            for outside_brake in [false, true] {
                let mut p = Params::reference();
                p.driver_input = true;
                p.shaper = shaper;
                let m = Model::new(&p).unwrap();
                let mut run = RunState::initial(&m);
                run.inputs.accel_pedal = Some(Ramp::constant(0.2));
                if outside_brake {
                    run.inputs.brake_pedal = Some(Ramp {
                        t_ref: 0.2,
                        value: 0.1,
                        rate: 2.0,
                    });
                }
                // a transition armed at t_a = 0.25 s from 30 N·m
                let t_arm = 0.25;
                let mut st = DriverState::initial(40.0);
                st.last_cmd = 30.0;
                st.rearm(t_arm);
                run.driver = Some(st);
                let blend_end = t_arm + m.driver.as_ref().unwrap().blend.duration();
                let (t0, ramp) = (m.vehicle.t0, m.vehicle.ramp);
                let mut y = m.initial_state();
                let mut times = vec![t0, t0 + ramp, t_arm, blend_end];
                times.extend((0..400).map(|k| 0.15 + 1e-3 * k as f64));
                for t in times {
                    let eps = 1e-12 * (1.0 + t.abs());
                    for (t, eps) in [(t, eps), (t + 0.5 * eps, eps), (t - 0.5 * eps, eps)] {
                        // a state that moves with t (the motor speed reaches the envelope's
                        // and the fade's branches)
                        y[Layout::ES] = 1e-6 * t;
                        let w = m.omega_wheel0 * (1.0 - t);
                        y[m.layout.rate(Layout::PC)] = w * m.i0;
                        let (cmd_left, dem_right) =
                            m.driver_command_limits(&run, t, t - eps, t + eps, &y);
                        let cmd_at = m.driver_command_at(&run, t, t - eps, &y).0;
                        let dem_at = m.driver_command_at(&run, t, t + eps, &y).1;
                        assert_eq!(
                            (cmd_left.to_bits(), dem_right.to_bits()),
                            (cmd_at.to_bits(), dem_at.to_bits()),
                            "{shaper:?}, outside brake {outside_brake}, t = {t}"
                        );
                        checked += 1;
                    }
                }
            }
        }
        assert_eq!(checked, 4 * 2 * 404 * 3);
    }

    /// Every state component has its own name, from the spec's symbols, on both sets.
    #[test]
    fn state_components_have_distinct_names() {
        for p in [Params::reference(), Params::compliant()] {
            let l = Model::new(&p).unwrap().layout;
            let names: Vec<String> = (0..l.dim).map(|i| l.component_name(i)).collect();
            let mut unique = names.clone();
            unique.sort();
            unique.dedup();
            assert_eq!(unique.len(), l.dim, "{names:?}");
            assert!(names.iter().all(|n| !n.starts_with("y[")), "{names:?}");
            assert_eq!(names[Layout::EP], "e_p1");
            assert_eq!(names[l.rate(Layout::EP)], "d/dt e_p1");
            assert_eq!(names[l.w_ref], "omega_ref");
        }
    }
}
