//! The parameter enums and their codes, each defined once by `codes!`: the FMI integer code, the
//! TOML/CLI name and the documentation line of every variant. The FMU (`fmi2/vars.rs`, through
//! [`IntCode`]), the TOML files (serde), the CLI (`--shaper`, `--set shaper=…`) and the generated
//! docs all read these tables.

use serde::{Deserialize, Serialize};
use std::fmt;

/// Normalised spelling for name matching: lower case, `-` read as `_` (`Hd-BD` = `hd_bd`).
fn norm(s: &str) -> String {
    s.trim().to_ascii_lowercase().replace('-', "_")
}

/// An integer-coded FMU parameter: an enum of `codes!` or a plain count (`u32`).
pub trait IntCode: Sized {
    /// The FMU integer of the value.
    fn to_code(&self) -> i32;
    /// The value of an FMU integer, or the allowed values in plain words.
    fn from_fmi(code: i32) -> Result<Self, String>;
}

impl IntCode for u32 {
    fn to_code(&self) -> i32 {
        i32::try_from(*self).unwrap_or(i32::MAX)
    }
    fn from_fmi(code: i32) -> Result<Self, String> {
        u32::try_from(code).map_err(|_| format!("{code} is negative: allowed a count >= 0"))
    }
}

/// Defines a parameter enum from one table `Variant = code, "name", "doc";` and gives it
/// `code`, `from_code`, `name`, `parse`, `allowed`, `ALL`, [`IntCode`], `Display` and a serde
/// form (serialised as the name; read from the name in any of its spellings or from the code).
macro_rules! codes {
    (
        $(#[$m:meta])*
        pub enum $name:ident ($what:literal) {
            $( $(#[$vm:meta])* $var:ident = $code:literal, $toml:literal; )+
        }
    ) => {
        $(#[$m])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        pub enum $name {
            $( $(#[$vm])* $var, )+
        }

        impl $name {
            /// Every variant, in code order.
            pub const ALL: [$name; [$($code),+].len()] = [$($name::$var),+];
            /// FMI integer code (the contract of `fmu-interface.md`; see [`Self::allowed`]).
            pub fn code(self) -> i32 {
                match self { $( $name::$var => $code, )+ }
            }
            /// Inverse of [`Self::code`].
            pub fn from_code(code: i32) -> Option<Self> {
                match code { $( $code => Some($name::$var), )+ _ => None }
            }
            /// Name as used in the TOML files and on the command line.
            pub fn name(self) -> &'static str {
                match self { $( $name::$var => $toml, )+ }
            }
            /// The variant named `s` (any case, `-` or `_`), or with the integer code `s`.
            pub fn parse(s: &str) -> Option<Self> {
                if let Ok(c) = s.trim().parse::<i32>() {
                    return Self::from_code(c);
                }
                let n = norm(s);
                Self::ALL.into_iter().find(|v| norm(v.name()) == n)
            }
            /// The allowed values in plain words: `0 = conventional, 1 = tsrbm, …`.
            pub fn allowed() -> String {
                let all: Vec<String> =
                    Self::ALL.iter().map(|v| format!("{} = {}", v.code(), v.name())).collect();
                all.join(", ")
            }
            /// Error text for a value that is none of the variants.
            fn unknown(v: &dyn fmt::Display) -> String {
                format!("unknown {} {v}: allowed {}", $what, Self::allowed())
            }
        }

        impl IntCode for $name {
            fn to_code(&self) -> i32 {
                self.code()
            }
            fn from_fmi(code: i32) -> Result<Self, String> {
                Self::from_code(code).ok_or_else(|| Self::unknown(&code))
            }
        }

        impl fmt::Display for $name {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(self.name())
            }
        }

        impl Serialize for $name {
            fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
                s.serialize_str(self.name())
            }
        }

        impl<'de> Deserialize<'de> for $name {
            fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
                struct V;
                impl serde::de::Visitor<'_> for V {
                    type Value = $name;
                    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                        write!(f, "one of {}", $name::allowed())
                    }
                    fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<$name, E> {
                        $name::parse(v).ok_or_else(|| E::custom($name::unknown(&format!("{v:?}"))))
                    }
                    fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<$name, E> {
                        i32::try_from(v)
                            .ok()
                            .and_then($name::from_code)
                            .ok_or_else(|| E::custom($name::unknown(&v)))
                    }
                    fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<$name, E> {
                        self.visit_i64(i64::try_from(v).unwrap_or(i64::MAX))
                    }
                    fn visit_f64<E: serde::de::Error>(self, v: f64) -> Result<$name, E> {
                        Err(E::custom($name::unknown(&v)))
                    }
                    fn visit_bool<E: serde::de::Error>(self, v: bool) -> Result<$name, E> {
                        Err(E::custom($name::unknown(&v)))
                    }
                }
                d.deserialize_any(V)
            }
        }
    };
}

codes! {
    /// Braking-torque distribution between hydraulic and electric brake (spec §7).
    pub enum Distribution ("distribution") {
        /// Hydraulic-dominant: electric share 0.2 of the front braking.
        HdBd = 1, "Hd_BD";
        /// Equal: electric share 0.5.
        EqBd = 2, "Eq_BD";
        /// Electric-dominant: electric share 1.0.
        EcBd = 3, "Ec_BD";
    }
}

codes! {
    /// Motor-torque transition shaper (spec §7); codes 0 and 1 are fixed by `fmu-interface.md`.
    pub enum ShaperKind ("shaper") {
        /// Conventional RBM: instantaneous step T_md → 0 at t0, then the regenerative command.
        Conventional = 0, "conventional";
        /// TS-RBM cubic of [W21] Eq. 19 on [t0, t0 + Δt].
        Tsrbm = 1, "tsrbm";
        /// Torque-gradient limit `rate_limit_Nm_per_s` (§15.8).
        RateLimit = 2, "rate_limit";
        /// Two-stage backlash traversal (§15.8): ramp, hold until the lash is crossed, ramp.
        TwoStage = 3, "two_stage";
        /// Zero-vibration (ZV/ZVD) input-shaped ramp at the first driveline mode (§10, §15.5).
        InputShaped = 4, "input_shaped";
        /// External: the motor-torque command comes from outside (FMU input `T_m_cmd`,
        /// src/inputs.rs); the motor envelope still applies. Until an input is set (core use) it
        /// acts as `Conventional`.
        External = 5, "external";
    }
}

codes! {
    /// How the two-stage backlash-traversal shaper detects that the lash has been crossed
    /// (spec §15.8; [`crate::shaper::TwoStage`]).
    pub enum LashDetection ("lash detection") {
        /// Model-internal: every sun mesh in coast-flank contact, δ_sn < −Δb (what the reference used).
        Model = 0, "model";
        /// Controller-observable: the motor-to-wheel slip speed ω_s − i_tot ω_w (§15.4 signals).
        Speed = 1, "speed";
        /// Open loop: hold for a fixed time `lash_hold_time_s`.
        Time = 2, "time";
    }
}

codes! {
    /// How the TS-RBM cubic is specified (spec §7).
    pub enum CubicForm ("TS-RBM form") {
        /// Reference smooth cubic: f'(0) = 0, f'(Δt) = Ṫ_reg(t0 + Δt) (C¹ at both ends).
        Smooth = 0, "smooth";
        /// Hermite form: end slopes u0·ΔT/Δt and u1·ΔT/Δt (`ts_u0`, `ts_u1`).
        Hermite = 1, "hermite";
        /// The paper's Eq. 19 coefficients `ts_c1..ts_c4` given directly.
        Coefficients = 2, "coefficients";
    }
}

codes! {
    /// Mesh-stiffness model (spec §4.4).
    pub enum StiffnessModel ("mesh stiffness model") {
        /// Contact-line-length harmonics (helical gears).
        ContactLine = 0, "contact_line";
        /// Mean stiffness only.
        None = 1, "none";
    }
}

codes! {
    /// Integrator of the simulation (spec §20): the error-controlled DOP853 with event
    /// location, or classic RK4 at a fixed step for bounded, equal work per step.
    pub enum Integrator ("integrator") {
        /// DOP853 at `solver_rtol`, every contact change located (the reference path).
        Accurate = 0, "accurate";
        /// RK4 at the fixed step `realtime_step_s`, no event location, no rejection.
        Realtime = 1, "realtime";
        /// RK4 at the largest fixed step the model's top mode allows (guarded: 0.8 × the RK4
        /// stability limit), for vehicle-level metrics over long drive cycles.
        Vehicle = 2, "vehicle";
    }
}

codes! {
    /// Brake blending: how the braking demand is split between the motor and the friction
    /// brakes (spec §21.2).
    pub enum Blending ("blending") {
        /// The paper's fixed split: the distribution's electric share of the front axle's
        /// ideal braking force ([W21] Eqs. 14–17, §7).
        Fixed = 0, "fixed";
        /// Series blending: regeneration first, up to the motor envelope and the front
        /// adhesion; the friction brakes fill the rest, the rear never above its ideal share.
        Series = 1, "series";
        /// Shaping-aware blending (§21.2, Eq. 21.5): the fixed split's regeneration target,
        /// the front friction brake making up whatever the applied motor torque does not deliver
        /// from t0 on (so the deceleration follows the pedal through a shaped onset), and after
        /// the onset extra regeneration by the energy deficit accumulated against the fixed
        /// split, the front friction reduced by the same torque.
        Shaped = 2, "shaped";
    }
}

impl Default for Blending {
    fn default() -> Self {
        Blending::Fixed
    }
}

impl Default for Integrator {
    fn default() -> Self {
        Integrator::Accurate
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_names_and_spellings() {
        for k in ShaperKind::ALL {
            assert_eq!(ShaperKind::from_code(k.code()), Some(k));
            assert_eq!(ShaperKind::parse(k.name()), Some(k));
        }
        assert_eq!(ShaperKind::ALL.len(), 6);
        assert_eq!(ShaperKind::External.code(), 5);
        for s in ["Hd_BD", "hd-bd", "Hd-BD", "HD_BD", "1"] {
            assert_eq!(Distribution::parse(s), Some(Distribution::HdBd), "{s}");
        }
        assert_eq!(ShaperKind::parse("rate-limit"), Some(ShaperKind::RateLimit));
        assert_eq!(ShaperKind::parse("7"), None);
        assert_eq!(CubicForm::from_code(2), Some(CubicForm::Coefficients));
        assert_eq!(Distribution::allowed(), "1 = Hd_BD, 2 = Eq_BD, 3 = Ec_BD");
        let e = ShaperKind::from_fmi(6).unwrap_err();
        assert!(e.contains("5 = external"), "{e}");
    }

    #[test]
    fn serde_reads_names_and_codes_in_plain_words() {
        #[derive(Debug, Deserialize, Serialize)]
        struct T {
            s: ShaperKind,
        }
        let t: T = toml::from_str("s = 1").unwrap();
        assert_eq!(t.s, ShaperKind::Tsrbm);
        let t: T = toml::from_str("s = \"two-stage\"").unwrap();
        assert_eq!(t.s, ShaperKind::TwoStage);
        assert_eq!(toml::to_string(&t).unwrap().trim(), "s = \"two_stage\"");
        let e = toml::from_str::<T>("s = \"bogus\"")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("allowed 0 = conventional") && !e.contains("variant"),
            "{e}"
        );
    }
}
