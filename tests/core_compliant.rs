//! The compliant-driveline set (spec §15, `pgep-compliant.toml`) against the reference
//! implementation (`tests/data/compliant_*`), with its README's acceptance: metrics within
//! 2 % (a_rp RMS on the fine grid), t_lash within ±1 ms, band checks on every vehicle-side
//! column over the whole record; plus the §15.5 modes (shuffle 6.98 Hz, ζ = 0.27).

mod core_support;

use core_support::{band_violations, json, rel, Csv};
use pgep::metrics::{self, Metrics};
use pgep::params::{Params, ShaperKind};
use pgep::sim::{Outputs, Simulation, SolverSettings};

const FINE: f64 = 1e-5;

fn run(shaper: ShaperKind) -> (Vec<Outputs>, Metrics) {
    let mut p = Params::compliant();
    p.shaper = shaper;
    let mut sim = Simulation::with_settings(&p, SolverSettings::with_rtol(&p, 1e-9)).unwrap();
    let rec = sim.run_sampled(p.sim_end_s, FINE).unwrap();
    let m = metrics::compute(&rec, FINE, &p, sim.model().db_s);
    (rec, m)
}

fn check(profile: &str, shaper: ShaperKind, csv: &str) {
    let (rec, m) = run(shaper);
    let r = &json("compliant_metrics.json")["profiles"][profile]["metrics_dt1e5"];
    let pairs = [
        ("jerk_peak_raw", m.jerk_peak_raw),
        ("jerk_peak_lp10", m.jerk_peak_filt),
        ("jerk_peak_lp2", m.jerk_peak_lp2),
        ("arp_rms_paper", m.arp_rms_paper),
        ("arp_rms_long", m.arp_rms_long),
        ("arp_planet_rms_long", m.arp_planet_rms_long),
        ("speed_fluct_v_kmh", m.speed_fluct_kmh),
        ("speed_fluct_v_fd_kmh", m.speed_fluct_fd_kmh),
        ("speed_fluct_v_hub_kmh", m.speed_fluct_hub_kmh),
        ("speed_fluct_v_motor_kmh", m.speed_fluct_motor_kmh),
        (
            "speed_fluct_v_fd_slipcorr_kmh",
            m.speed_fluct_fd_slipcorr_kmh,
        ),
        (
            "speed_fluct_v_hub_slipcorr_kmh",
            m.speed_fluct_hub_slipcorr_kmh,
        ),
        ("E_regen_kJ", m.e_regen_kj),
        ("acc_min", m.acc_min),
    ];
    let mut bad = Vec::new();
    for (k, ours) in pairs {
        let want = r[k].as_f64().unwrap();
        eprintln!(
            "{profile} {k:<32} ours {ours:>12.6} ref {want:>12.6} rel {:.4}",
            rel(ours, want)
        );
        if !(rel(ours, want) <= 0.02) {
            bad.push(format!("{k}: {ours} vs {want}"));
        }
    }
    let t_lash = r["t_lash_crossed_s"].as_f64().unwrap();
    if !((m.t_lash - t_lash).abs() <= 1e-3) {
        bad.push(format!("t_lash {} vs {t_lash}", m.t_lash));
    }
    let t_track = r["t_track_s"].as_f64().unwrap();
    if !((m.t_track - t_track).abs() <= 2e-5) {
        bad.push(format!("t_track {} vs {t_track}", m.t_track));
    }
    // band checks on every vehicle-side column, whole record (1e-4 s CSV)
    let c = Csv::read(csv);
    let n = c.col("time").len();
    let cols: [(&str, fn(&Outputs) -> f64); 11] = [
        ("v", |o| o.v),
        ("a", |o| o.a),
        ("jerk", |o| o.jerk),
        ("T_m", |o| o.t_m),
        ("T_hyd", |o| o.t_hyd),
        ("v_fd", |o| o.v_fd),
        ("v_hub", |o| o.v_hub),
        ("T_hs", |o| o.t_hs),
        ("F_x", |o| o.f_x),
        ("w_sun", |o| o.w_sun),
        ("v_ref", |o| o.v_ref),
    ];
    for (name, f) in cols {
        let ours: Vec<f64> = rec.iter().step_by(10).map(f).collect();
        assert_eq!(ours.len(), n);
        let v = band_violations(c.col(name), &ours, 10, 0.10, 0..n);
        if !v.is_empty() {
            bad.push(format!("{name}: {} samples outside the band", v.len()));
        }
    }
    assert!(bad.is_empty(), "{profile}: {bad:#?}");
}

#[test]
fn compliant_conventional_matches_reference() {
    check(
        "conventional",
        ShaperKind::Conventional,
        "compliant_ecbd_conventional.csv",
    );
}

#[test]
fn compliant_tsrbm_matches_reference() {
    check(
        "tsrbm_dt090",
        ShaperKind::Tsrbm,
        "compliant_ecbd_tsrbm_dt090.csv",
    );
}

/// §15.5: shuffle 6.975 Hz (ζ 0.266), hub 29.16 Hz (ζ 0.226), ring/carrier 465.9 Hz, planet
/// modes 10805 Hz ×3 (reference `compliant_modes.json`), within 0.5 % / 0.01 in ζ.
#[test]
fn compliant_modes_match_reference() {
    let modes = pgep::model::modes::damped_modes(&Params::compliant()).unwrap();
    for (f, zeta, mult) in [
        (6.975, 0.266, 1),
        (29.16, 0.226, 1),
        (465.9, 0.041, 1),
        (10805.0, 0.068, 3),
    ] {
        let m = modes
            .iter()
            .find(|m| rel(m.f_hz, f) < 5e-3)
            .unwrap_or_else(|| panic!("no mode near {f} Hz in {modes:?}"));
        assert!(
            (m.zeta - zeta).abs() < 0.01,
            "{f} Hz: zeta {} vs {zeta}",
            m.zeta
        );
        assert_eq!(m.multiplicity, mult, "{f} Hz");
    }
}
