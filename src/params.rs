//! Model parameters (spec §3–§7, §11, §15.3).
//!
//! [`Params`] holds the *primary* quantities of `pgep-reference.toml` under the TOML's own key
//! names (units in the names). Its [`Default`] is that file, compiled into the crate, so the FMU
//! needs no file at run time. Derived quantities (radii, contact ratios, stiffness, harmonics,
//! damping, inertias) are never stored here: [`crate::model::gear::GearSet`] and
//! [`crate::model::Model`] compute them. The `derived_*` keys of a TOML file are kept aside in
//! [`ParamFile::derived`] so tests can check the computed values against them.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt;

/// The paper's parameter set, completed (`pgep-reference.toml`, spec §11).
pub const REFERENCE_TOML: &str = include_str!("data/pgep-reference.toml");
/// The compliant-driveline set (`pgep-compliant.toml`, spec §15).
pub const COMPLIANT_TOML: &str = include_str!("data/pgep-compliant.toml");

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

/// Braking-torque distribution between hydraulic and electric brake (spec §7).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Distribution {
    /// Hydraulic-dominant: electric share 0.2 of the front braking.
    #[serde(rename = "Hd_BD")]
    HdBd,
    /// Equal: electric share 0.5.
    #[serde(rename = "Eq_BD")]
    EqBd,
    /// Electric-dominant: electric share 1.0.
    #[serde(rename = "Ec_BD")]
    EcBd,
}

impl Distribution {
    /// FMI integer code (1 = Hd-BD, 2 = Eq-BD, 3 = Ec-BD), the contract of `fmu-interface.md`.
    pub fn code(self) -> i32 {
        match self {
            Distribution::HdBd => 1,
            Distribution::EqBd => 2,
            Distribution::EcBd => 3,
        }
    }
    /// Inverse of [`Distribution::code`].
    pub fn from_code(code: i32) -> Option<Self> {
        match code {
            1 => Some(Distribution::HdBd),
            2 => Some(Distribution::EqBd),
            3 => Some(Distribution::EcBd),
            _ => None,
        }
    }
    /// Name as used in the TOML (`Hd_BD`, ...).
    pub fn name(self) -> &'static str {
        match self {
            Distribution::HdBd => "Hd_BD",
            Distribution::EqBd => "Eq_BD",
            Distribution::EcBd => "Ec_BD",
        }
    }
}

/// Motor-torque transition shaper (spec §7).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ShaperKind {
    /// Conventional RBM: instantaneous step T_md → 0 at t0, then the regenerative command.
    Conventional,
    /// TS-RBM cubic of [W21] Eq. 19 on [t0, t0 + Δt].
    Tsrbm,
    /// Torque-gradient limit `rate_limit_Nm_per_s` (§15.8).
    RateLimit,
    /// Two-stage backlash traversal (§15.8): ramp, hold until the lash is crossed, ramp.
    TwoStage,
    /// Zero-vibration (ZV/ZVD) input-shaped ramp at the first driveline mode (§10, §15.5).
    InputShaped,
    /// External: the motor-torque command comes from outside (FMU input `T_m_cmd`, src/inputs.rs);
    /// the motor envelope still applies. Until an input is set (core use) it acts as `Conventional`.
    External,
}

impl ShaperKind {
    /// FMI integer code (0 = conventional, 1 = TS-RBM, 2 = rate limit, 3 = two-stage,
    /// 4 = input-shaped), the contract of `fmu-interface.md` (0 and 1 fixed).
    pub fn code(self) -> i32 {
        match self {
            ShaperKind::Conventional => 0,
            ShaperKind::Tsrbm => 1,
            ShaperKind::RateLimit => 2,
            ShaperKind::TwoStage => 3,
            ShaperKind::InputShaped => 4,
            ShaperKind::External => 5,
        }
    }
    /// Inverse of [`ShaperKind::code`].
    pub fn from_code(code: i32) -> Option<Self> {
        match code {
            0 => Some(ShaperKind::Conventional),
            1 => Some(ShaperKind::Tsrbm),
            2 => Some(ShaperKind::RateLimit),
            3 => Some(ShaperKind::TwoStage),
            4 => Some(ShaperKind::InputShaped),
            5 => Some(ShaperKind::External),
            _ => None,
        }
    }
    /// Name as used in the TOML (`conventional`, `tsrbm`, `rate_limit`, `two_stage`, `input_shaped`).
    pub fn name(self) -> &'static str {
        match self {
            ShaperKind::Conventional => "conventional",
            ShaperKind::Tsrbm => "tsrbm",
            ShaperKind::RateLimit => "rate_limit",
            ShaperKind::TwoStage => "two_stage",
            ShaperKind::InputShaped => "input_shaped",
            ShaperKind::External => "external",
        }
    }
    /// Every shaper, in code order.
    pub const ALL: [ShaperKind; 5] = [
        ShaperKind::Conventional,
        ShaperKind::Tsrbm,
        ShaperKind::RateLimit,
        ShaperKind::TwoStage,
        ShaperKind::InputShaped,
    ];
}

/// How the two-stage backlash-traversal shaper detects that the lash has been crossed
/// (spec §15.8; [`crate::shaper::TwoStage`]). In a TOML file a name (`"model"`, `"speed"`,
/// `"time"`) or the FMI integer code (0, 1, 2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum LashDetection {
    /// Model-internal: every sun mesh in coast-flank contact, δ_sn < −Δb (what the reference used).
    Model,
    /// Controller-observable: the motor-to-wheel slip speed ω_s − i_tot ω_w (§15.4 signals).
    Speed,
    /// Open loop: hold for a fixed time `lash_hold_time_s`.
    Time,
}

impl<'de> Deserialize<'de> for LashDetection {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl serde::de::Visitor<'_> for V {
            type Value = LashDetection;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("\"model\", \"speed\", \"time\" or the code 0, 1, 2")
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<LashDetection, E> {
                match v {
                    "model" => Ok(LashDetection::Model),
                    "speed" => Ok(LashDetection::Speed),
                    "time" => Ok(LashDetection::Time),
                    _ => Err(E::custom(format!(
                        "unknown lash detection {v:?}: allowed \"model\", \"speed\", \"time\""
                    ))),
                }
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<LashDetection, E> {
                i32::try_from(v)
                    .ok()
                    .and_then(LashDetection::from_code)
                    .ok_or_else(|| {
                        E::custom(format!(
                            "lash detection code {v}: allowed 0 = model, 1 = speed, 2 = time"
                        ))
                    })
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<LashDetection, E> {
                self.visit_i64(i64::try_from(v).unwrap_or(i64::MAX))
            }
        }
        d.deserialize_any(V)
    }
}

impl LashDetection {
    /// FMI integer code (0 = model, 1 = speed, 2 = time).
    pub fn code(self) -> i32 {
        match self {
            LashDetection::Model => 0,
            LashDetection::Speed => 1,
            LashDetection::Time => 2,
        }
    }
    /// Inverse of [`LashDetection::code`].
    pub fn from_code(code: i32) -> Option<Self> {
        match code {
            0 => Some(LashDetection::Model),
            1 => Some(LashDetection::Speed),
            2 => Some(LashDetection::Time),
            _ => None,
        }
    }
    /// Name as used in the TOML.
    pub fn name(self) -> &'static str {
        match self {
            LashDetection::Model => "model",
            LashDetection::Speed => "speed",
            LashDetection::Time => "time",
        }
    }
}

/// How the TS-RBM cubic is specified (spec §7).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CubicForm {
    /// Reference smooth cubic: f'(0) = 0, f'(Δt) = Ṫ_reg(t0 + Δt) (C¹ at both ends).
    Smooth,
    /// Hermite form: end slopes u0·ΔT/Δt and u1·ΔT/Δt (`ts_u0`, `ts_u1`).
    Hermite,
    /// The paper's Eq. 19 coefficients `ts_c1..ts_c4` given directly.
    Coefficients,
}

/// Mesh-stiffness model (spec §4.4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StiffnessModel {
    /// Contact-line-length harmonics (helical gears).
    ContactLine,
    /// Mean stiffness only.
    None,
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
fn d_regen_fade_high() -> f64 {
    10.0
}
fn d_regen_fade_low() -> f64 {
    5.0
}
fn one_u32() -> u32 {
    1
}
fn yes() -> bool {
    true
}

/// A parsed TOML parameter file: the parameters plus the `derived_*` check values it carries.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamFile {
    /// The parameters.
    pub params: Params,
    /// The file's `derived_*` keys (values to check the computed ones against).
    pub derived: BTreeMap<String, f64>,
}

impl Default for Params {
    fn default() -> Self {
        Params::reference()
    }
}

impl Params {
    /// The reference set (`pgep-reference.toml`), the paper's data completed.
    pub fn reference() -> Self {
        ParamFile::parse(REFERENCE_TOML)
            .expect("embedded pgep-reference.toml is valid")
            .params
    }

    /// The compliant-driveline set (`pgep-compliant.toml`, spec §15).
    pub fn compliant() -> Self {
        ParamFile::parse(COMPLIANT_TOML)
            .expect("embedded pgep-compliant.toml is valid")
            .params
    }

    /// Parses a complete TOML file (every key of the reference set present).
    pub fn from_toml_str(text: &str) -> Result<Self, ParamError> {
        Ok(ParamFile::parse(text)?.params)
    }

    /// Applies a TOML file of overrides (any subset of keys) on top of `self`.
    pub fn apply_toml_overrides(&mut self, text: &str) -> Result<(), ParamError> {
        let table: toml::Table = text
            .parse()
            .map_err(|e: toml::de::Error| ParamError::Toml(e.to_string()))?;
        for (k, v) in table {
            if k.starts_with("derived_") {
                continue;
            }
            self.set(&k, v)?;
        }
        Ok(())
    }

    /// Every parameter key, in declaration order.
    pub fn keys() -> Vec<String> {
        match toml::Value::try_from(Params::reference()) {
            Ok(toml::Value::Table(t)) => {
                let mut keys: Vec<String> = t.keys().cloned().collect();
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
            }
            _ => Vec::new(),
        }
    }

    /// Sets one parameter by its TOML key. A string value that is not valid for a numeric key is
    /// refused with the key named. The result is validated as a whole.
    pub fn set(&mut self, key: &str, value: toml::Value) -> Result<(), ParamError> {
        let keys = Params::keys();
        if !keys.iter().any(|k| k == key) {
            return Err(ParamError::UnknownKey {
                key: key.to_string(),
                near: near_keys(key, &keys),
            });
        }
        let mut table = match toml::Value::try_from(self.clone()) {
            Ok(toml::Value::Table(t)) => t,
            _ => return Err(ParamError::Toml("cannot serialize parameters".into())),
        };
        // Integers are accepted where floats are expected (scalars and array elements; an
        // absent key is an optional float or float array).
        fn to_float(x: toml::Value) -> toml::Value {
            match x {
                toml::Value::Integer(i) => toml::Value::Float(i as f64),
                o => o,
            }
        }
        let value = match (table.get(key), value) {
            (Some(toml::Value::Float(_)) | None, v @ toml::Value::Integer(_)) => to_float(v),
            (Some(toml::Value::Array(_)) | None, toml::Value::Array(a)) => {
                toml::Value::Array(a.into_iter().map(to_float).collect())
            }
            (_, v) => v,
        };
        table.insert(key.to_string(), value);
        let p: Params = toml::Value::Table(table)
            .try_into()
            .map_err(|e: toml::de::Error| ParamError::BadValue {
                key: key.to_string(),
                message: e.message().to_string(),
            })?;
        p.validate()?;
        *self = p;
        Ok(())
    }

    /// Parses `VALUE` of a command line `KEY=VALUE` as TOML, or as a plain string where it is not TOML.
    pub fn set_from_str(&mut self, key: &str, value: &str) -> Result<(), ParamError> {
        let parsed: toml::Value = match format!("x = {value}").parse::<toml::Table>() {
            Ok(mut t) => t
                .remove("x")
                .unwrap_or(toml::Value::String(value.to_string())),
            Err(_) => toml::Value::String(value.to_string()),
        };
        self.set(key, parsed)
    }

    /// Electric share of the front-axle braking torque for the chosen distribution (§7).
    pub fn electric_share(&self) -> f64 {
        match self.distribution_case {
            Distribution::HdBd => self.electric_share_Hd_BD,
            Distribution::EqBd => self.electric_share_Eq_BD,
            Distribution::EcBd => self.electric_share_Ec_BD,
        }
    }

    /// Checks every value; the error names the key and the allowed range.
    pub fn validate(&self) -> Result<(), ParamError> {
        fn rng(
            key: &str,
            v: f64,
            lo: f64,
            hi: f64,
            lo_open: bool,
            allowed: &str,
        ) -> Result<(), ParamError> {
            let ok = v.is_finite() && (if lo_open { v > lo } else { v >= lo }) && v <= hi;
            if ok {
                Ok(())
            } else {
                Err(ParamError::OutOfRange {
                    key: key.to_string(),
                    value: format!("{v}"),
                    allowed: allowed.to_string(),
                })
            }
        }
        let inf = f64::INFINITY;
        let pos = |k: &str, v: f64| rng(k, v, 0.0, inf, true, "finite, > 0");
        let nonneg = |k: &str, v: f64| rng(k, v, 0.0, inf, false, "finite, >= 0");
        let fin = |k: &str, v: f64| rng(k, v, -inf, inf, false, "finite");
        let int = |k: &str, v: u32, lo: u32, hi: u32| {
            if v >= lo && v <= hi {
                Ok(())
            } else {
                Err(ParamError::OutOfRange {
                    key: k.to_string(),
                    value: v.to_string(),
                    allowed: format!("integer {lo}..{hi}"),
                })
            }
        };
        int("n_planets", self.n_planets, 1, 8)?;
        int("z_sun", self.z_sun, 8, 400)?;
        int("z_planet", self.z_planet, 8, 400)?;
        int("z_ring", self.z_ring, 20, 1000)?;
        if self.z_ring <= self.z_sun + self.z_planet {
            return Err(ParamError::OutOfRange {
                key: "z_ring".into(),
                value: self.z_ring.to_string(),
                allowed: format!("> z_sun + z_planet = {}", self.z_sun + self.z_planet),
            });
        }
        pos("normal_module_mm", self.normal_module_mm)?;
        rng(
            "helix_angle_deg",
            self.helix_angle_deg,
            0.0,
            45.0,
            false,
            "0..45 deg",
        )?;
        pos("face_width_mm", self.face_width_mm)?;
        rng(
            "normal_pressure_angle_deg",
            self.normal_pressure_angle_deg,
            10.0,
            30.0,
            false,
            "10..30 deg",
        )?;
        rng(
            "addendum_coeff",
            self.addendum_coeff,
            0.0,
            2.0,
            true,
            "0 < h_a* <= 2",
        )?;
        rng(
            "dedendum_coeff",
            self.dedendum_coeff,
            0.0,
            2.5,
            true,
            "0 < h_f* <= 2.5",
        )?;
        rng(
            "profile_shift_sun",
            self.profile_shift_sun,
            -1.0,
            1.0,
            false,
            "-1..1",
        )?;
        rng(
            "profile_shift_planet",
            self.profile_shift_planet,
            -1.0,
            1.0,
            false,
            "-1..1",
        )?;
        rng(
            "profile_shift_ring",
            self.profile_shift_ring,
            -1.0,
            1.0,
            false,
            "-1..1",
        )?;
        if let Some(a) = &self.planet_angles_deg {
            if a.len() != self.n_planets as usize {
                return Err(ParamError::OutOfRange {
                    key: "planet_angles_deg".into(),
                    value: format!("{a:?}"),
                    allowed: format!(
                        "exactly n_planets = {} finite angles in degrees",
                        self.n_planets
                    ),
                });
            }
            for &x in a {
                fin("planet_angles_deg", x)?;
            }
        }
        pos("iso_C_M", self.iso_C_M)?;
        pos("iso_C_R", self.iso_C_R)?;
        pos("iso_C_B", self.iso_C_B)?;
        int("mesh_harmonics", self.mesh_harmonics, 0, 8)?;
        rng(
            "mesh_stiffness_scale",
            self.mesh_stiffness_scale,
            0.0,
            20.0,
            false,
            "0..20",
        )?;
        fin("ring_sun_phase_cycles", self.ring_sun_phase_cycles)?;
        rng(
            "mesh_damping_ratio",
            self.mesh_damping_ratio,
            0.0,
            1.0,
            false,
            "0..1",
        )?;
        rng(
            "backlash_normal_total_mm",
            self.backlash_normal_total_mm,
            0.0,
            2.0,
            false,
            "0..2 mm",
        )?;
        if let Some(b) = self.backlash_sun_half_loa_m {
            rng("backlash_sun_half_loa_m", b, 0.0, 1e-3, false, "0..1e-3 m")?;
        }
        if let Some(b) = self.backlash_ring_half_loa_m {
            rng("backlash_ring_half_loa_m", b, 0.0, 1e-3, false, "0..1e-3 m")?;
        }
        pos("steel_density_kg_per_m3", self.steel_density_kg_per_m3)?;
        nonneg("motor_rotor_inertia_kg_m2", self.motor_rotor_inertia_kg_m2)?;
        nonneg("sun_bore_radius_mm", self.sun_bore_radius_mm)?;
        nonneg("planet_bore_radius_mm", self.planet_bore_radius_mm)?;
        pos("ring_outer_radius_mm", self.ring_outer_radius_mm)?;
        nonneg("carrier_inertia_kg_m2", self.carrier_inertia_kg_m2)?;
        pos(
            "brake_B1_stiffness_Nm_per_rad",
            self.brake_B1_stiffness_Nm_per_rad,
        )?;
        rng(
            "brake_B1_damping_ratio",
            self.brake_B1_damping_ratio,
            0.0,
            2.0,
            false,
            "0..2",
        )?;
        pos(
            "output_shaft_stiffness_Nm_per_rad",
            self.output_shaft_stiffness_Nm_per_rad,
        )?;
        nonneg(
            "output_shaft_damping_Nms_per_rad",
            self.output_shaft_damping_Nms_per_rad,
        )?;
        pos("final_drive_ratio", self.final_drive_ratio)?;
        pos("motor_max_power_W", self.motor_max_power_W)?;
        pos("motor_max_speed_rpm", self.motor_max_speed_rpm)?;
        pos("motor_peak_torque_Nm", self.motor_peak_torque_Nm)?;
        rng(
            "motor_peak_regen_torque_Nm",
            self.motor_peak_regen_torque_Nm,
            -inf,
            0.0,
            false,
            "finite, <= 0",
        )?;
        nonneg("motor_torque_lag_s", self.motor_torque_lag_s)?;
        pos("vehicle_mass_kg", self.vehicle_mass_kg)?;
        nonneg("frontal_area_m2", self.frontal_area_m2)?;
        nonneg("drag_coefficient", self.drag_coefficient)?;
        nonneg("rolling_resistance_coeff", self.rolling_resistance_coeff)?;
        pos("wheel_radius_m", self.wheel_radius_m)?;
        nonneg("cg_height_m", self.cg_height_m)?;
        pos("cg_to_front_axle_m", self.cg_to_front_axle_m)?;
        pos("cg_to_rear_axle_m", self.cg_to_rear_axle_m)?;
        rng(
            "rotating_mass_coeff",
            self.rotating_mass_coeff,
            1.0,
            2.0,
            false,
            "1..2",
        )?;
        pos("road_adhesion_coeff", self.road_adhesion_coeff)?;
        pos("gravity_m_per_s2", self.gravity_m_per_s2)?;
        rng(
            "initial_speed_kmh",
            self.initial_speed_kmh,
            0.0,
            300.0,
            false,
            "0 <= v0 <= 300 km/h (0: launch from rest, spec §17.4)",
        )?;
        rng(
            "regen_fade_high_kmh",
            self.regen_fade_high_kmh,
            0.0,
            300.0,
            false,
            "0..300 km/h",
        )?;
        rng(
            "regen_fade_low_kmh",
            self.regen_fade_low_kmh,
            0.0,
            self.regen_fade_high_kmh,
            false,
            &format!("0..regen_fade_high_kmh = {} km/h", self.regen_fade_high_kmh),
        )?;
        rng(
            "md_motor_torque_Nm",
            self.md_motor_torque_Nm,
            self.motor_peak_regen_torque_Nm,
            self.motor_peak_torque_Nm,
            false,
            &format!(
                "{}..{} N·m (motor envelope)",
                self.motor_peak_regen_torque_Nm, self.motor_peak_torque_Nm
            ),
        )?;
        rng(
            "transition_time_s",
            self.transition_time_s,
            0.0,
            100.0,
            false,
            "0..100 s",
        )?;
        rng("pedal_final", self.pedal_final, 0.0, 1.0, false, "0..1")?;
        pos("pedal_ramp_s", self.pedal_ramp_s)?;
        rng(
            "braking_severity_final",
            self.braking_severity_final,
            0.0,
            1.2,
            false,
            "0..1.2",
        )?;
        pos("sim_end_s", self.sim_end_s)?;
        rng(
            "electric_share_Hd_BD",
            self.electric_share_Hd_BD,
            0.0,
            1.0,
            false,
            "0..1",
        )?;
        rng(
            "electric_share_Eq_BD",
            self.electric_share_Eq_BD,
            0.0,
            1.0,
            false,
            "0..1",
        )?;
        rng(
            "electric_share_Ec_BD",
            self.electric_share_Ec_BD,
            0.0,
            1.0,
            false,
            "0..1",
        )?;
        rng(
            "ts_delta_t_s",
            self.ts_delta_t_s,
            0.0,
            5.0,
            true,
            "0 < Δt <= 5 s",
        )?;
        rng(
            "ts_u0",
            self.ts_u0,
            0.0,
            3.0,
            false,
            "0..3 (monotone cubic)",
        )?;
        rng(
            "ts_u1",
            self.ts_u1,
            0.0,
            3.0,
            false,
            "0..3 (monotone cubic)",
        )?;
        fin("ts_c1", self.ts_c1)?;
        fin("ts_c2", self.ts_c2)?;
        fin("ts_c3", self.ts_c3)?;
        fin("ts_c4", self.ts_c4)?;
        nonneg("kappa_jerk", self.kappa_jerk)?;
        nonneg("kappa_arp", self.kappa_arp)?;
        for (k, w) in [
            ("metric_arp_window_s", self.metric_arp_window_s),
            ("metric_arp_window_long_s", self.metric_arp_window_long_s),
            ("metric_jerk_window_s", self.metric_jerk_window_s),
            ("metric_speed_window_s", self.metric_speed_window_s),
        ] {
            if !(w[0].is_finite() && w[1].is_finite() && w[0] >= 0.0 && w[1] > w[0]) {
                return Err(ParamError::OutOfRange {
                    key: k.into(),
                    value: format!("{w:?}"),
                    allowed: "[t_start, t_end] with 0 <= t_start < t_end".into(),
                });
            }
        }
        pos("jerk_lowpass_Hz", self.jerk_lowpass_Hz)?;
        rng(
            "solver_rtol",
            self.solver_rtol,
            1e-14,
            1e-2,
            false,
            "1e-14..1e-2",
        )?;
        pos("solver_atol_angle_rad", self.solver_atol_angle_rad)?;
        pos(
            "solver_atol_rate_rad_per_s",
            self.solver_atol_rate_rad_per_s,
        )?;
        rng(
            "max_step_mesh_fraction",
            self.max_step_mesh_fraction,
            0.0,
            10.0,
            true,
            "0 < f <= 10",
        )?;
        pos("fd_output_inertia_kg_m2", self.fd_output_inertia_kg_m2)?;
        pos("front_hub_inertia_kg_m2", self.front_hub_inertia_kg_m2)?;
        pos(
            "halfshaft_stiffness_per_side_Nm_per_rad",
            self.halfshaft_stiffness_per_side_Nm_per_rad,
        )?;
        nonneg(
            "halfshaft_damping_per_side_Nms_per_rad",
            self.halfshaft_damping_per_side_Nms_per_rad,
        )?;
        pos(
            "tyre_slip_stiffness_per_tyre_N",
            self.tyre_slip_stiffness_per_tyre_N,
        )?;
        pos("tyre_relaxation_length_m", self.tyre_relaxation_length_m)?;
        rng(
            "rate_limit_Nm_per_s",
            self.rate_limit_Nm_per_s,
            0.0,
            1e7,
            true,
            "0 < rate <= 1e7 N·m/s",
        )?;
        rng(
            "lash_hold_torque_Nm",
            self.lash_hold_torque_Nm,
            self.motor_peak_regen_torque_Nm,
            self.motor_peak_torque_Nm,
            false,
            "inside the motor envelope",
        )?;
        rng(
            "lash_rate1_Nm_per_s",
            self.lash_rate1_Nm_per_s,
            0.0,
            1e7,
            true,
            "0 < rate <= 1e7 N·m/s",
        )?;
        rng(
            "lash_rate2_Nm_per_s",
            self.lash_rate2_Nm_per_s,
            0.0,
            1e7,
            true,
            "0 < rate <= 1e7 N·m/s",
        )?;
        rng(
            "lash_delay_s",
            self.lash_delay_s,
            0.0,
            10.0,
            false,
            "0..10 s",
        )?;
        rng(
            "lash_hold_time_s",
            self.lash_hold_time_s,
            0.0,
            10.0,
            false,
            "0..10 s",
        )?;
        rng(
            "lash_hold_max_s",
            self.lash_hold_max_s,
            0.0,
            10.0,
            false,
            "0..10 s",
        )?;
        pos(
            "lash_speed_threshold_rad_per_s",
            self.lash_speed_threshold_rad_per_s,
        )?;
        int("zv_order", self.zv_order, 1, 2)?;
        rng(
            "zv_base_rate_Nm_per_s",
            self.zv_base_rate_Nm_per_s,
            0.0,
            1e7,
            false,
            "0 (step) or a rate <= 1e7 N·m/s",
        )?;
        rng(
            "zv_freq_Hz",
            self.zv_freq_Hz,
            0.0,
            1e5,
            false,
            "0 (modal analysis) or 0 < f <= 1e5 Hz",
        )?;
        rng(
            "zv_damping_ratio",
            self.zv_damping_ratio,
            0.0,
            0.99,
            false,
            "0..0.99",
        )?;
        Ok(())
    }
}

impl ParamFile {
    /// Parses a complete parameter file; `derived_*` keys are collected, not treated as parameters.
    pub fn parse(text: &str) -> Result<Self, ParamError> {
        let mut table: toml::Table = text
            .parse()
            .map_err(|e: toml::de::Error| ParamError::Toml(e.to_string()))?;
        let mut derived = BTreeMap::new();
        let derived_keys: Vec<String> = table
            .keys()
            .filter(|k| k.starts_with("derived_"))
            .cloned()
            .collect();
        for k in derived_keys {
            if let Some(v) = table.remove(&k) {
                let x = match v {
                    toml::Value::Float(f) => f,
                    toml::Value::Integer(i) => i as f64,
                    _ => {
                        return Err(ParamError::BadValue {
                            key: k,
                            message: "derived values must be numbers".into(),
                        })
                    }
                };
                derived.insert(k, x);
            }
        }
        let known = Params::keys_static();
        for k in table.keys() {
            if !known.contains(&k.as_str()) {
                return Err(ParamError::UnknownKey {
                    key: k.clone(),
                    near: near_keys(k, &known.iter().map(|s| s.to_string()).collect::<Vec<_>>()),
                });
            }
        }
        let params: Params = toml::Value::Table(table)
            .try_into()
            .map_err(|e: toml::de::Error| ParamError::Toml(e.to_string()))?;
        params.validate()?;
        Ok(ParamFile { params, derived })
    }
}

impl Params {
    /// Static list of all keys (used before a `Params` exists).
    fn keys_static() -> &'static [&'static str] {
        &[
            "n_planets",
            "z_sun",
            "z_planet",
            "z_ring",
            "normal_module_mm",
            "helix_angle_deg",
            "face_width_mm",
            "normal_pressure_angle_deg",
            "addendum_coeff",
            "dedendum_coeff",
            "profile_shift_sun",
            "profile_shift_planet",
            "profile_shift_ring",
            "planet_angles_deg",
            "iso_C_M",
            "iso_C_R",
            "iso_C_B",
            "mesh_harmonics",
            "mesh_stiffness_model",
            "mesh_stiffness_scale",
            "ring_sun_phase_cycles",
            "mesh_damping_ratio",
            "mesh_damping_contact_only",
            "backlash_normal_total_mm",
            "backlash_sun_half_loa_m",
            "backlash_ring_half_loa_m",
            "steel_density_kg_per_m3",
            "motor_rotor_inertia_kg_m2",
            "sun_bore_radius_mm",
            "planet_bore_radius_mm",
            "ring_outer_radius_mm",
            "carrier_inertia_kg_m2",
            "brake_B1_stiffness_Nm_per_rad",
            "brake_B1_damping_ratio",
            "output_shaft_stiffness_Nm_per_rad",
            "output_shaft_damping_Nms_per_rad",
            "final_drive_ratio",
            "motor_max_power_W",
            "motor_max_speed_rpm",
            "motor_peak_torque_Nm",
            "motor_peak_regen_torque_Nm",
            "motor_torque_lag_s",
            "vehicle_mass_kg",
            "frontal_area_m2",
            "drag_coefficient",
            "rolling_resistance_coeff",
            "wheel_radius_m",
            "cg_height_m",
            "cg_to_front_axle_m",
            "cg_to_rear_axle_m",
            "rotating_mass_coeff",
            "road_adhesion_coeff",
            "gravity_m_per_s2",
            "air_density_note",
            "initial_speed_kmh",
            "regen_fade_high_kmh",
            "regen_fade_low_kmh",
            "md_motor_torque_Nm",
            "transition_time_s",
            "pedal_final",
            "pedal_ramp_s",
            "braking_severity_final",
            "sim_end_s",
            "electric_share_Hd_BD",
            "electric_share_Eq_BD",
            "electric_share_Ec_BD",
            "distribution_case",
            "shaper",
            "ts_form",
            "ts_delta_t_s",
            "ts_u0",
            "ts_u1",
            "ts_c1",
            "ts_c2",
            "ts_c3",
            "ts_c4",
            "kappa_jerk",
            "kappa_arp",
            "metric_arp_window_s",
            "metric_arp_window_long_s",
            "metric_jerk_window_s",
            "metric_speed_window_s",
            "jerk_lowpass_Hz",
            "solver_method",
            "solver_rtol",
            "solver_atol_angle_rad",
            "solver_atol_rate_rad_per_s",
            "max_step_mesh_fraction",
            "driveline_compliance",
            "fd_output_inertia_kg_m2",
            "front_hub_inertia_kg_m2",
            "halfshaft_stiffness_per_side_Nm_per_rad",
            "halfshaft_damping_per_side_Nms_per_rad",
            "tyre_slip_stiffness_per_tyre_N",
            "tyre_relaxation_length_m",
            "rate_limit_Nm_per_s",
            "lash_hold_torque_Nm",
            "lash_rate1_Nm_per_s",
            "lash_rate2_Nm_per_s",
            "lash_delay_s",
            "lash_detection",
            "lash_hold_time_s",
            "lash_hold_max_s",
            "lash_speed_threshold_rad_per_s",
            "zv_order",
            "zv_base_rate_Nm_per_s",
            "zv_freq_Hz",
            "zv_damping_ratio",
            "zv_shape_regen",
            "hydraulic_fill",
            "hydraulic_fill_drive",
            "brake_pedal_input",
            "vehicle_coupling",
        ]
    }
}

/// Keys within a small edit distance of `key` (or sharing a prefix), best first.
fn near_keys(key: &str, keys: &[String]) -> Vec<String> {
    let mut scored: Vec<(usize, &String)> = keys
        .iter()
        .map(|k| (levenshtein(key, k), k))
        .filter(|(d, k)| *d <= 3.max(key.len() / 3) || k.contains(key) || key.contains(k.as_str()))
        .collect();
    scored.sort();
    scored.into_iter().take(4).map(|(_, k)| k.clone()).collect()
}

fn levenshtein(a: &str, b: &str) -> usize {
    let a: Vec<char> = a.chars().collect();
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for i in 1..=a.len() {
        let mut cur = vec![i; b.len() + 1];
        for j in 1..=b.len() {
            let cost = usize::from(a[i - 1] != b[j - 1]);
            cur[j] = (prev[j] + 1).min(cur[j - 1] + 1).min(prev[j - 1] + cost);
        }
        prev = cur;
    }
    prev[b.len()]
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

    #[test]
    fn set_by_key_and_errors_name_the_key() {
        let mut p = Params::reference();
        p.set_from_str("n_planets", "3").unwrap();
        assert_eq!(p.n_planets, 3);
        p.set_from_str("initial_speed_kmh", "60").unwrap();
        assert_eq!(p.initial_speed_kmh, 60.0);
        p.set_from_str("planet_angles_deg", "[0,119.3,240.7]")
            .unwrap();
        assert_eq!(
            p.planet_angles_deg.as_deref(),
            Some(&[0.0, 119.3, 240.7][..])
        );
        p.set_from_str("distribution_case", "Hd_BD").unwrap();
        assert_eq!(p.distribution_case, Distribution::HdBd);
        p.set_from_str("shaper", "tsrbm").unwrap();
        assert_eq!(p.shaper, ShaperKind::Tsrbm);
        p.set_from_str("shaper", "two_stage").unwrap();
        assert_eq!(p.shaper, ShaperKind::TwoStage);
        p.set_from_str("lash_detection", "speed").unwrap();
        assert_eq!(p.lash_detection, LashDetection::Speed);
        p.set("lash_detection", toml::Value::Integer(2)).unwrap();
        assert_eq!(p.lash_detection, LashDetection::Time);
        assert!(p.set("lash_detection", toml::Value::Integer(3)).is_err());
        p.set_from_str("zv_order", "2").unwrap();
        assert!(p.set_from_str("zv_order", "3").is_err());
        p.set_from_str("hydraulic_fill", "true").unwrap();
        assert!(p.hydraulic_fill);
        for k in ShaperKind::ALL {
            assert_eq!(ShaperKind::from_code(k.code()), Some(k));
        }

        let e = p.set_from_str("n_planets", "9").unwrap_err();
        assert!(
            e.to_string().contains("n_planets") && e.to_string().contains("1..8"),
            "{e}"
        );
        let e = p.set_from_str("n_planets", "0").unwrap_err();
        assert!(e.to_string().contains("n_planets"), "{e}");
        let e = p
            .set_from_str("backlash_normal_total_mm", "-0.1")
            .unwrap_err();
        assert!(e.to_string().contains("backlash_normal_total_mm"), "{e}");
        let e = p
            .set_from_str("output_shaft_stiffness_Nm_per_rad", "-5")
            .unwrap_err();
        assert!(
            e.to_string().contains("output_shaft_stiffness_Nm_per_rad"),
            "{e}"
        );
        let e = p
            .set_from_str("motor_rotor_inertia_kg_m2", "nan")
            .unwrap_err();
        assert!(e.to_string().contains("motor_rotor_inertia_kg_m2"), "{e}");
        let e = p.set_from_str("vehicle_mass_kg", "inf").unwrap_err();
        assert!(e.to_string().contains("vehicle_mass_kg"), "{e}");
        let e = p.set_from_str("n_planet", "3").unwrap_err();
        assert!(e.to_string().contains("n_planets"), "near key listed: {e}");
        let e = p.set_from_str("distribution_case", "XX").unwrap_err();
        assert!(e.to_string().contains("distribution_case"), "{e}");
        // a failed set leaves the parameters unchanged
        assert_eq!(p.n_planets, 3);
    }

    #[test]
    fn overrides_file() {
        let mut p = Params::reference();
        p.apply_toml_overrides("n_planets = 5\ninitial_speed_kmh = 50\n")
            .unwrap();
        assert_eq!((p.n_planets, p.initial_speed_kmh), (5, 50.0));
        assert!(p.apply_toml_overrides("bogus_key = 1").is_err());
    }

    /// `keys_static` (needed before a `Params` exists) is a hand-kept list: it must name every
    /// field of the struct, no more, no less.
    #[test]
    fn static_key_list_is_the_struct_field_list() {
        let mut serialized = Params::keys();
        serialized.sort();
        let mut listed: Vec<String> = Params::keys_static()
            .iter()
            .map(|s| s.to_string())
            .collect();
        listed.sort();
        assert_eq!(listed, serialized);
    }

    #[test]
    fn roundtrip_serde() {
        let p = Params::compliant();
        let s = toml::to_string(&p).unwrap();
        let q: Params = toml::from_str(&s).unwrap();
        assert_eq!(p, q);
    }
}
