//! Parameter files and set-by-key: the TOML path of the CLI (`--params`, `--set KEY=VALUE`) and of
//! TOML override files. The FMU does not come here: it writes the fields through the accessors
//! that `build.rs` generates (`fmi2/vars.rs`).

use super::{ParamError, Params};
use std::collections::BTreeMap;

/// A parsed TOML parameter file: the parameters plus the `derived_*` check values it carries.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamFile {
    /// The parameters.
    pub params: Params,
    /// The file's `derived_*` keys (values to check the computed ones against).
    pub derived: BTreeMap<String, f64>,
}

impl ParamFile {
    /// Parses a complete parameter file; `derived_*` keys are collected, not treated as
    /// parameters. Unknown keys are refused with the near keys named; the result is validated.
    pub fn parse(text: &str) -> Result<Self, ParamError> {
        let (table, derived) = split_derived(text)?;
        let known = Params::keys();
        if let Some(k) = table.keys().find(|k| !known.contains(k)) {
            return Err(unknown_key(k));
        }
        let params = from_table(table)?;
        params.validate()?;
        Ok(ParamFile { params, derived })
    }
}

/// The parameters of a complete file, neither key-checked nor validated (for the key list).
pub(super) fn parse_unchecked(text: &str) -> Result<Params, ParamError> {
    from_table(split_derived(text)?.0)
}

fn from_table(table: toml::Table) -> Result<Params, ParamError> {
    toml::Value::Table(table)
        .try_into()
        .map_err(|e: toml::de::Error| ParamError::Toml(e.to_string()))
}

/// The TOML table of `text` without its `derived_*` keys, and those keys' values.
fn split_derived(text: &str) -> Result<(toml::Table, BTreeMap<String, f64>), ParamError> {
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
    Ok((table, derived))
}

fn unknown_key(key: &str) -> ParamError {
    ParamError::UnknownKey {
        key: key.to_string(),
        near: near_keys(key, Params::keys()),
    }
}

/// What a value of the type of `current` looks like, in plain words.
fn expected(current: Option<&toml::Value>) -> &'static str {
    match current {
        Some(toml::Value::Float(_)) | None => "a number",
        Some(toml::Value::Integer(_)) => "a whole number >= 0",
        Some(toml::Value::Boolean(_)) => "true or false",
        Some(toml::Value::Array(_)) => "an array of numbers such as [0.2, 0.5]",
        Some(_) => "a string",
    }
}

/// A TOML value as the user wrote it (a string without quotes).
fn shown(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        v => v.to_string(),
    }
}

impl Params {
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

    /// Sets one parameter by its TOML key (the CLI and TOML path). A value of the wrong type is
    /// refused with the key and what it takes named. The result is validated as a whole; on an
    /// error `self` is unchanged.
    pub fn set(&mut self, key: &str, value: toml::Value) -> Result<(), ParamError> {
        if !Params::keys().iter().any(|k| k == key) {
            return Err(unknown_key(key));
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
        let shown = shown(&value);
        let value = match (table.get(key), value) {
            (Some(toml::Value::Float(_)) | None, v @ toml::Value::Integer(_)) => to_float(v),
            (Some(toml::Value::Array(_)) | None, toml::Value::Array(a)) => {
                toml::Value::Array(a.into_iter().map(to_float).collect())
            }
            (_, v) => v,
        };
        let what = expected(table.get(key));
        table.insert(key.to_string(), value);
        let p: Params = toml::Value::Table(table)
            .try_into()
            .map_err(|e: toml::de::Error| {
                let m = e.message();
                ParamError::BadValue {
                    key: key.to_string(),
                    // the enums' own messages are plain words; serde's type errors are not
                    message: if m.contains("allowed") {
                        m.to_string()
                    } else {
                        format!("{shown:?} is not {what}")
                    },
                }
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

#[cfg(test)]
mod tests {
    use super::super::*;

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

    #[test]
    fn wrong_types_are_refused_in_plain_words() {
        let mut p = Params::reference();
        for (k, v, want) in [
            ("n_planets", "abc", "\"abc\" is not a whole number"),
            ("vehicle_mass_kg", "heavy", "\"heavy\" is not a number"),
            ("hydraulic_fill", "3", "\"3\" is not true or false"),
            ("shaper", "fast", "allowed 0 = conventional, 1 = tsrbm"),
            ("distribution_case", "7", "allowed 1 = Hd_BD"),
        ] {
            let e = p.set_from_str(k, v).unwrap_err().to_string();
            assert!(e.contains(k) && e.contains(want), "{k}={v}: {e}");
            assert!(!e.contains("invalid type") && !e.contains("variant"), "{e}");
        }
        p.set_from_str("shaper", "1").unwrap();
        assert_eq!(p.shaper, ShaperKind::Tsrbm);
        p.set_from_str("distribution_case", "hd-bd").unwrap();
        assert_eq!(p.distribution_case, Distribution::HdBd);
        p.set_from_str("distribution_case", "Eq-BD").unwrap();
        assert_eq!(p.distribution_case, Distribution::EqBd);
    }
}
