//! Shared helpers of the physics integration tests: reference data in `tests/data/` (copied
//! from the independent reference implementation, see `tests/data/README.md`).
#![allow(dead_code)]

use std::collections::HashMap;
use std::path::PathBuf;

/// Path of a file in tests/data.
pub fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests")
        .join("data")
        .join(name)
}

/// A CSV file as named columns.
pub struct Csv {
    pub cols: HashMap<String, Vec<f64>>,
}

impl Csv {
    pub fn read(name: &str) -> Csv {
        let text = std::fs::read_to_string(data(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
        let mut lines = text.lines();
        let head: Vec<String> = lines
            .next()
            .unwrap()
            .split(',')
            .map(|s| s.trim().to_string())
            .collect();
        let mut cols: Vec<Vec<f64>> = vec![Vec::new(); head.len()];
        for l in lines {
            if l.trim().is_empty() {
                continue;
            }
            for (i, v) in l.split(',').enumerate() {
                cols[i].push(v.trim().parse().unwrap());
            }
        }
        Csv {
            cols: head.into_iter().zip(cols).collect(),
        }
    }
    pub fn col(&self, name: &str) -> &[f64] {
        self.cols
            .get(name)
            .unwrap_or_else(|| panic!("column {name}"))
    }
}

/// Parsed JSON file of tests/data.
pub fn json(name: &str) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(data(name)).unwrap()).unwrap()
}

/// fmpy-style band check (reference README): every sample of `ours` (same grid as `reference`)
/// lies inside the reference's min/max over ±`half` samples, widened by `frac` of the reference
/// signal's range. Returns the indices that fail.
pub fn band_violations(
    reference: &[f64],
    ours: &[f64],
    half: usize,
    frac: f64,
    range: std::ops::Range<usize>,
) -> Vec<usize> {
    let lo_all = reference[range.clone()]
        .iter()
        .cloned()
        .fold(f64::INFINITY, f64::min);
    let hi_all = reference[range.clone()]
        .iter()
        .cloned()
        .fold(f64::NEG_INFINITY, f64::max);
    let tol = frac * (hi_all - lo_all).max(1e-300);
    let mut bad = Vec::new();
    for i in range.clone() {
        let a = i.saturating_sub(half).max(range.start);
        let b = (i + half + 1).min(range.end);
        let lo = reference[a..b]
            .iter()
            .cloned()
            .fold(f64::INFINITY, f64::min)
            - tol;
        let hi = reference[a..b]
            .iter()
            .cloned()
            .fold(f64::NEG_INFINITY, f64::max)
            + tol;
        if !(ours[i] >= lo && ours[i] <= hi) {
            bad.push(i);
        }
    }
    bad
}

/// Relative difference.
pub fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}
