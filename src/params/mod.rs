//! Model parameters (spec §3–§7, §11, §15.3).
//!
//! [`Params`] holds the *primary* quantities of `pgep-reference.toml` under the TOML's own key
//! names (units in the names). Its [`Default`] is that file, compiled into the crate, so the FMU
//! needs no file at run time. Derived quantities (radii, contact ratios, stiffness, harmonics,
//! damping, inertias) are never stored here: [`crate::model::gear::GearSet`] and
//! [`crate::model::Model`] compute them. The `derived_*` keys of a TOML file are kept aside in
//! [`ParamFile::derived`] so tests can check the computed values against them.
//!
//! * [`enums`]: the enums and their FMI codes, each defined once;
//! * [`validate`]: the range table (the FMU parameters' ranges are generated from
//!   `modelDescription/variables.toml`) and the cross-field rules;
//! * [`file`]: TOML files, set-by-key for the CLI and TOML overrides, near-key hints.

use serde::{Deserialize, Serialize};
use std::fmt;
use std::sync::OnceLock;

pub mod enums;
pub mod file;
pub mod validate;

pub use enums::{
    Blending, CubicForm, Distribution, IntCode, Integrator, LashDetection, ShaperKind,
    StiffnessModel,
};
pub use file::ParamFile;
pub use validate::Range;

/// The paper's parameter set, completed (`pgep-reference.toml`, spec §11).
pub const REFERENCE_TOML: &str = include_str!("../data/pgep-reference.toml");
/// The compliant-driveline set (`pgep-compliant.toml`, spec §15).
pub const COMPLIANT_TOML: &str = include_str!("../data/pgep-compliant.toml");

/// Error in a parameter: names the key, the offending value and the allowed range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamError {
    /// A value outside its allowed range (or non-finite).
    #[error("parameter `{key}` = {value} is out of range: allowed {allowed}")]
    OutOfRange {
        /// TOML key of the parameter.
        key: String,
        /// Offending value, formatted.
        value: String,
        /// Human-readable allowed range.
        allowed: String,
    },
    /// A key that is not a parameter.
    #[error("unknown parameter `{key}`{}", near_hint(.near))]
    UnknownKey {
        /// The unknown key.
        key: String,
        /// Known keys that look alike.
        near: Vec<String>,
    },
    /// A value of the wrong type.
    #[error("parameter `{key}`: {message}")]
    BadValue {
        /// TOML key of the parameter.
        key: String,
        /// What was wrong.
        message: String,
    },
    /// The TOML text itself could not be parsed.
    #[error("TOML parse error: {0}")]
    Toml(String),
}

fn near_hint(near: &[String]) -> String {
    if near.is_empty() {
        String::new()
    } else {
        format!("; did you mean {}?", near.join(", "))
    }
}

/// All primary parameters, named exactly as the keys of `pgep-reference.toml` (units in names).
#[allow(non_snake_case, missing_docs)]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Params {
    // ---- gear set (§3)
    /// Number of planets N (1..8).
    pub n_planets: u32,
    /// Sun tooth number z_s.
    pub z_sun: u32,
    /// Planet tooth number z_p.
    pub z_planet: u32,
    /// Ring tooth number z_r.
    pub z_ring: u32,
    /// Normal module m_n [mm].
    pub normal_module_mm: f64,
    /// Helix angle β [deg].
    pub helix_angle_deg: f64,
    /// Face width b [mm].
    pub face_width_mm: f64,
    /// Normal pressure angle α_n [deg].
    pub normal_pressure_angle_deg: f64,
    /// Addendum coefficient h_a* [-].
    pub addendum_coeff: f64,
    /// Dedendum coefficient h_f* [-].
    pub dedendum_coeff: f64,
    /// Profile shift coefficients x [-].
    pub profile_shift_sun: f64,
    pub profile_shift_planet: f64,
    pub profile_shift_ring: f64,
    /// Optional explicit planet angles ψ_n [deg] (§4.4); `None` = equally spaced.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub planet_angles_deg: Option<Vec<f64>>,
    // ---- mesh stiffness (§4.3–4.4)
    pub iso_C_M: f64,
    pub iso_C_R: f64,
    pub iso_C_B: f64,
    /// Number of stiffness harmonics J kept (0..8).
    pub mesh_harmonics: u32,
    pub mesh_stiffness_model: StiffnessModel,
    /// Scales the fluctuating part of both mesh stiffnesses [-].
    pub mesh_stiffness_scale: f64,
    /// γ_rs, ring-to-sun mesh phase of one planet [cycles].
    pub ring_sun_phase_cycles: f64,
    // ---- damping, backlash (§4.2, §4.5)
    pub mesh_damping_ratio: f64,
    pub mesh_damping_contact_only: bool,
    /// Total normal backlash j_bn [mm]; half backlash on the transverse LOA is j_bn/(2 cos β_b).
    pub backlash_normal_total_mm: f64,
    /// Optional override of the half backlash of the sun meshes on the LOA [m] (FMU `backlash_sun`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub backlash_sun_half_loa_m: Option<f64>,
    /// Optional override of the half backlash of the ring meshes on the LOA [m] (FMU `backlash_ring`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub backlash_ring_half_loa_m: Option<f64>,
    // ---- inertias
    pub steel_density_kg_per_m3: f64,
    pub motor_rotor_inertia_kg_m2: f64,
    pub sun_bore_radius_mm: f64,
    pub planet_bore_radius_mm: f64,
    pub ring_outer_radius_mm: f64,
    pub carrier_inertia_kg_m2: f64,
    // ---- brake, shaft, final drive (§6)
    pub brake_B1_stiffness_Nm_per_rad: f64,
    pub brake_B1_damping_ratio: f64,
    pub output_shaft_stiffness_Nm_per_rad: f64,
    pub output_shaft_damping_Nms_per_rad: f64,
    pub final_drive_ratio: f64,
    // ---- motor
    pub motor_max_power_W: f64,
    pub motor_max_speed_rpm: f64,
    pub motor_peak_torque_Nm: f64,
    pub motor_peak_regen_torque_Nm: f64,
    pub motor_torque_lag_s: f64,
    // ---- vehicle
    pub vehicle_mass_kg: f64,
    pub frontal_area_m2: f64,
    pub drag_coefficient: f64,
    pub rolling_resistance_coeff: f64,
    pub wheel_radius_m: f64,
    pub cg_height_m: f64,
    pub cg_to_front_axle_m: f64,
    pub cg_to_rear_axle_m: f64,
    pub rotating_mass_coeff: f64,
    pub road_adhesion_coeff: f64,
    pub gravity_m_per_s2: f64,
    #[serde(default)]
    pub air_density_note: String,
    // ---- scenario (§7)
    pub initial_speed_kmh: f64,
    pub md_motor_torque_Nm: f64,
    pub transition_time_s: f64,
    pub pedal_final: f64,
    pub pedal_ramp_s: f64,
    pub braking_severity_final: f64,
    pub sim_end_s: f64,
    pub electric_share_Hd_BD: f64,
    pub electric_share_Eq_BD: f64,
    pub electric_share_Ec_BD: f64,
    pub distribution_case: Distribution,
    // ---- TS-RBM (§7)
    #[serde(default = "default_shaper")]
    pub shaper: ShaperKind,
    #[serde(default = "default_cubic_form")]
    pub ts_form: CubicForm,
    pub ts_delta_t_s: f64,
    /// Hermite start-slope factor u0 (f'(0) = u0 ΔT/Δt) [-].
    #[serde(default)]
    pub ts_u0: f64,
    /// Hermite end-slope factor u1 (f'(Δt) = u1 ΔT/Δt) [-].
    #[serde(default = "one")]
    pub ts_u1: f64,
    /// Eq. 19 coefficients c1 [N·m/s³], c2 [N·m/s²], c3 [N·m/s], c4 [N·m] (form `coefficients`).
    #[serde(default)]
    pub ts_c1: f64,
    #[serde(default)]
    pub ts_c2: f64,
    #[serde(default)]
    pub ts_c3: f64,
    #[serde(default = "fifty")]
    pub ts_c4: f64,
    pub kappa_jerk: f64,
    pub kappa_arp: f64,
    pub metric_arp_window_s: [f64; 2],
    pub metric_arp_window_long_s: [f64; 2],
    pub metric_jerk_window_s: [f64; 2],
    pub metric_speed_window_s: [f64; 2],
    pub jerk_lowpass_Hz: f64,
    // ---- solver
    #[serde(default)]
    pub solver_method: String,
    pub solver_rtol: f64,
    pub solver_atol_angle_rad: f64,
    pub solver_atol_rate_rad_per_s: f64,
    /// Work budget of one FMI call that integrates [integrator steps, accepted + rejected]
    /// (`max_solver_steps_per_call`; the library's own runs are unbounded unless
    /// [`crate::sim::Simulation::set_step_budget`] is called).
    #[serde(default = "d_max_steps_per_call")]
    pub solver_max_steps_per_call: u32,
    pub max_step_mesh_fraction: f64,
    // ---- wheel-side compliance (§15.3)
    #[serde(default)]
    pub driveline_compliance: bool,
    #[serde(default = "d_fd")]
    pub fd_output_inertia_kg_m2: f64,
    #[serde(default = "d_hub")]
    pub front_hub_inertia_kg_m2: f64,
    #[serde(default = "d_khs")]
    pub halfshaft_stiffness_per_side_Nm_per_rad: f64,
    #[serde(default = "d_chs")]
    pub halfshaft_damping_per_side_Nms_per_rad: f64,
    #[serde(default = "d_ckappa")]
    pub tyre_slip_stiffness_per_tyre_N: f64,
    #[serde(default = "d_sigma")]
    pub tyre_relaxation_length_m: f64,
    // ---- further shapers (§7, §15.8; src/shaper.rs)
    /// Torque-gradient limit of shaper `rate_limit` [N·m/s].
    #[serde(default = "d_rate")]
    pub rate_limit_Nm_per_s: f64,
    /// Two-stage shaper: the small torque held while the lash is crossed [N·m].
    #[serde(default = "d_hold_torque")]
    pub lash_hold_torque_Nm: f64,
    /// Two-stage shaper: rate of the first ramp, T_md → hold torque [N·m/s].
    #[serde(default = "d_rate")]
    pub lash_rate1_Nm_per_s: f64,
    /// Two-stage shaper: rate of the second ramp, hold torque → T_reg [N·m/s].
    #[serde(default = "d_rate")]
    pub lash_rate2_Nm_per_s: f64,
    /// Two-stage shaper: delay after the detected crossing before the second ramp [s].
    #[serde(default = "d_lash_delay")]
    pub lash_delay_s: f64,
    /// Two-stage shaper: how the crossing is detected.
    #[serde(default = "d_lash_detection")]
    pub lash_detection: LashDetection,
    /// Two-stage shaper, detection `time`: hold duration [s].
    #[serde(default = "d_lash_hold_time")]
    pub lash_hold_time_s: f64,
    /// Two-stage shaper: longest hold (controller time-out) before the second ramp starts anyway [s].
    #[serde(default = "d_lash_hold_max")]
    pub lash_hold_max_s: f64,
    /// Two-stage shaper, detection `speed`: threshold on the motor-side slip speed
    /// ω_s − i_tot ω_w [rad/s].
    #[serde(default = "d_lash_speed")]
    pub lash_speed_threshold_rad_per_s: f64,
    /// Input-shaped ramp: 1 = zero-vibration (ZV, 2 impulses), 2 = ZVD (3 impulses).
    #[serde(default = "one_u32")]
    pub zv_order: u32,
    /// Input-shaped ramp: rate of the base ramp T_md → T_reg [N·m/s]; 0 = the conventional step.
    #[serde(default)]
    pub zv_base_rate_Nm_per_s: f64,
    /// Input-shaped ramp: mode frequency [Hz]; 0 = the first driveline mode of the modal analysis.
    #[serde(default)]
    pub zv_freq_Hz: f64,
    /// Input-shaped ramp: mode damping ratio [-], used when `zv_freq_Hz` > 0.
    #[serde(default)]
    pub zv_damping_ratio: f64,
    /// Input-shaped ramp: shape the whole base command (true), or only the removal of the MD
    /// torque while T_reg passes unshaped (false: T_m = T_reg + Σ A_i s(t − t_i), s = T_md → 0).
    #[serde(default = "yes")]
    pub zv_shape_regen: bool,
    /// Hydraulic fill: the front hydraulic brake makes up the regenerative braking demand that the
    /// shaped motor torque does not deliver, i_tot (min(T_m, 0) − T_reg) ≥ 0 from t0 on.
    #[serde(default)]
    pub hydraulic_fill: bool,
    /// With `hydraulic_fill`: also brake against a positive (driving) shaped motor torque,
    /// i.e. fill i_tot (T_m − T_reg) ≥ 0 (the literal form).
    #[serde(default)]
    pub hydraulic_fill_drive: bool,
    /// Brake pedal from outside (FMU input `brake_pedal`, src/inputs.rs) instead of the internal
    /// ramp: z = braking_severity_final · pedal / pedal_final.
    #[serde(default)]
    pub brake_pedal_input: bool,
    /// Wheel-side coupling to an outside vehicle model (FMU input `v_body`, src/inputs.rs): the
    /// body (J_body, resistance, the hydraulic torque on the body) moves outside; the model takes
    /// the body speed as an input and returns the torque it puts on the body through its last
    /// compliance (the §15 tyre with `driveline_compliance`, else the output shaft k_w, c_w).
    #[serde(default)]
    pub vehicle_coupling: bool,
    /// Regenerative-braking fade (spec §17.2): upper speed of the linear fade; at and above it
    /// the full regenerative command applies [km/h].
    #[serde(default = "d_regen_fade_high")]
    pub regen_fade_high_kmh: f64,
    /// Regenerative-braking fade (spec §17.2): lower speed of the linear fade; at and below it
    /// (and backwards) no regenerative torque, the hydraulic brake takes the whole demand [km/h].
    #[serde(default = "d_regen_fade_low")]
    pub regen_fade_low_kmh: f64,
    /// Driver mode (spec §18, FMU inputs `accel_pedal`, `brake_pedal`): the pedals set the
    /// motor-torque demand and the shaper is re-armed at every reversal of the demand, instead
    /// of the internal t0 scenario or the outside `T_m_cmd`.
    #[serde(default)]
    pub driver_input: bool,
    /// Driver mode (§18.1, Eq. 18.2): lift-off (coast) regenerative deceleration with both
    /// pedals released, a_coast [m/s²] (faded at low speed like the braking regeneration).
    #[serde(default = "d_coast_regen")]
    pub coast_regen_decel_mps2: f64,
    /// Integrator (spec §20): `accurate` (DOP853, events located), `realtime` (RK4 at
    /// `realtime_step_s`) or `vehicle` (RK4 at the largest guarded step).
    #[serde(default = "d_integrator")]
    pub integrator: Integrator,
    /// Fixed step of the `realtime` integrator [s] (§20; at most 0.8 × the RK4 stability limit
    /// of the model's top mode).
    #[serde(default = "d_realtime_step")]
    pub realtime_step_s: f64,
    /// Hydraulic brake actuator dynamics on both axles (spec §21.1): the friction torques
    /// follow their commands through a dead time (as a first-order lag), a first-order lag and
    /// a rate limit; false: instantaneous (the paper).
    #[serde(default)]
    pub brake_actuator: bool,
    /// Actuator dead time T_d [s] (§21.1, approximated by a first-order lag of T_d).
    #[serde(default = "d_brake_dead")]
    pub brake_dead_time_s: f64,
    /// Actuator pressure build-up time constant τ_b [s] (§21.1).
    #[serde(default = "d_brake_tau")]
    pub brake_time_constant_s: f64,
    /// Actuator rate limit of each axle's friction torque at the wheels R_b [N·m/s] (§21.1).
    #[serde(default = "d_brake_rate")]
    pub brake_rate_limit_Nm_per_s: f64,
    /// Brake blending strategy (§21.2): `fixed` (the paper's split), `series` or `shaped`.
    #[serde(default)]
    pub blending: Blending,
    /// Shaping-aware blending (§21.2, Eq. 21.5): time after t0 at which the recovery of the
    /// onset's energy deficit starts [s].
    #[serde(default = "d_blend_recovery_start")]
    pub blend_recovery_start_s: f64,
    /// Shaping-aware blending (§21.2, Eq. 21.5): recovery time constant τ_r [s] (the
    /// recovery's smooth ramp-in lasts τ_r; the deficit then decays as e^{−t/τ_r} while the
    /// motor envelope and the front friction leave room).
    #[serde(default = "d_blend_recovery_time")]
    pub blend_recovery_time_s: f64,
    /// Online metrics (spec §19): accumulate the metric outputs of the FMU on the 1e-5 s grid
    /// of §16.1 from the integrator's dense output (false: no sampling cost, outputs frozen).
    #[serde(default = "yes")]
    pub online_metrics: bool,
    /// Online metrics (spec §19): length of the sliding window of the a_rp RMS [s]; default
    /// 0.02 s, the length of the paper window [0.20, 0.22] s of §8.
    #[serde(default = "d_a_rp_window_sliding")]
    pub a_rp_window_sliding_s: f64,
}

fn default_shaper() -> ShaperKind {
    ShaperKind::Conventional
}
fn default_cubic_form() -> CubicForm {
    CubicForm::Smooth
}
fn one() -> f64 {
    1.0
}
fn fifty() -> f64 {
    50.0
}
fn d_fd() -> f64 {
    0.15
}
fn d_hub() -> f64 {
    2.3
}
fn d_khs() -> f64 {
    8000.0
}
fn d_chs() -> f64 {
    15.0
}
fn d_ckappa() -> f64 {
    9.0e4
}
fn d_sigma() -> f64 {
    0.25
}
fn d_rate() -> f64 {
    1000.0
}
fn d_hold_torque() -> f64 {
    -3.0
}
fn d_lash_delay() -> f64 {
    0.010
}
fn d_regen_fade_high() -> f64 {
    10.0
}
fn d_regen_fade_low() -> f64 {
    5.0
}
fn d_coast_regen() -> f64 {
    0.5
}
fn d_integrator() -> Integrator {
    Integrator::Accurate
}
fn d_realtime_step() -> f64 {
    1e-5
}
fn d_brake_dead() -> f64 {
    0.01
}
fn d_brake_tau() -> f64 {
    0.04
}
fn d_blend_recovery_start() -> f64 {
    0.3
}

fn d_blend_recovery_time() -> f64 {
    1.0
}

fn d_brake_rate() -> f64 {
    40_000.0
}
fn d_max_steps_per_call() -> u32 {
    200_000
}
fn d_lash_detection() -> LashDetection {
    LashDetection::Model
}
fn d_lash_hold_time() -> f64 {
    0.05
}
fn d_lash_hold_max() -> f64 {
    0.3
}
fn d_lash_speed() -> f64 {
    0.25
}
fn one_u32() -> u32 {
    1
}
fn yes() -> bool {
    true
}
fn d_a_rp_window_sliding() -> f64 {
    0.02
}

impl Default for Params {
    /// The reference set (`pgep-reference.toml`), parsed once.
    fn default() -> Self {
        Params::reference()
    }
}

impl Params {
    /// The reference set (`pgep-reference.toml`), the paper's data completed (parsed once).
    pub fn reference() -> Self {
        static REF: OnceLock<Params> = OnceLock::new();
        REF.get_or_init(|| {
            ParamFile::parse(REFERENCE_TOML)
                .expect("embedded pgep-reference.toml is valid")
                .params
        })
        .clone()
    }

    /// The compliant-driveline set (`pgep-compliant.toml`, spec §15).
    pub fn compliant() -> Self {
        ParamFile::parse(COMPLIANT_TOML)
            .expect("embedded pgep-compliant.toml is valid")
            .params
    }

    /// Every parameter key, in declaration order (computed once from the serialised reference
    /// set, plus the optional keys it leaves out).
    pub fn keys() -> &'static [String] {
        static KEYS: OnceLock<Vec<String>> = OnceLock::new();
        KEYS.get_or_init(|| {
            let reference = file::parse_unchecked(REFERENCE_TOML)
                .expect("embedded pgep-reference.toml is valid");
            let mut keys: Vec<String> = match toml::Value::try_from(reference) {
                Ok(toml::Value::Table(t)) => t.keys().cloned().collect(),
                _ => Vec::new(),
            };
            for extra in [
                "planet_angles_deg",
                "backlash_sun_half_loa_m",
                "backlash_ring_half_loa_m",
            ] {
                if !keys.iter().any(|k| k == extra) {
                    keys.push(extra.to_string());
                }
            }
            keys
        })
    }

    /// Electric share of the front-axle braking torque for the chosen distribution (§7).
    pub fn electric_share(&self) -> f64 {
        match self.distribution_case {
            Distribution::HdBd => self.electric_share_Hd_BD,
            Distribution::EqBd => self.electric_share_Eq_BD,
            Distribution::EcBd => self.electric_share_Ec_BD,
        }
    }
}

impl fmt::Display for Params {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match toml::to_string(self) {
            Ok(s) => f.write_str(&s),
            Err(_) => Err(fmt::Error),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reference_and_compliant_parse() {
        let p = Params::reference();
        assert_eq!(p.n_planets, 4);
        assert_eq!(p.distribution_case, Distribution::EcBd);
        assert!(!p.driveline_compliance);
        let c = Params::compliant();
        assert!(c.driveline_compliance);
        assert_eq!(c.metric_jerk_window_s, [0.2, 0.7]);
        let f = ParamFile::parse(REFERENCE_TOML).unwrap();
        assert!(f.derived.contains_key("derived_k_mean_sp_N_per_m"));
    }

    /// The cached key list names every field of the struct (the compliant set serialises the
    /// options the reference set leaves out).
    #[test]
    fn key_list_is_the_struct_field_list() {
        let keys = Params::keys();
        let mut c = Params::compliant();
        c.planet_angles_deg = Some(vec![0.0; c.n_planets as usize]);
        c.backlash_sun_half_loa_m = Some(1e-5);
        c.backlash_ring_half_loa_m = Some(1e-5);
        let toml::Value::Table(t) = toml::Value::try_from(c).unwrap() else {
            panic!("a table")
        };
        let mut a: Vec<&String> = t.keys().collect();
        let mut b: Vec<&String> = keys.iter().collect();
        a.sort();
        b.sort();
        assert_eq!(a, b);
        // 125 + blend_recovery_start_s, blend_recovery_time_s (§21.2, Eq. 21.5)
        assert_eq!(keys.len(), 127);
    }

    #[test]
    fn roundtrip_serde() {
        let p = Params::compliant();
        let s = toml::to_string(&p).unwrap();
        let q: Params = toml::from_str(&s).unwrap();
        assert_eq!(p, q);
    }
}
