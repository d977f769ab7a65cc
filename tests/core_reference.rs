//! The model against the independent reference implementation (`tests/data/`, from the
//! spec's `shared/reference/`), with the acceptance its README recommends:
//! Conventional within 2 % on every metric; TS-RBM within 2 % on the converged metrics and
//! 15 % on raw jerk and long-window a_rp (post-impact rattle is only statistically
//! reproducible); band checks on vehicle-level signals over the whole record and on gear
//! signals up to the first backlash impact; and convergence under a 10x tighter tolerance.

mod core_support;

use core_support::{band_violations, json, rel, Csv};
use pgep::metrics::{self, Metrics};
use pgep::params::{Params, ShaperKind};
use pgep::sim::{Outputs, Simulation, SolverSettings};
use std::sync::OnceLock;

const FINE: f64 = 1e-5;
const T_END: f64 = 0.6;

struct Run {
    rec: Vec<Outputs>,
    m: Metrics,
}

fn run(shaper: ShaperKind, rtol: f64) -> Run {
    let mut p = Params::reference();
    p.shaper = shaper;
    let mut sim = Simulation::with_settings(&p, SolverSettings::with_rtol(&p, rtol)).unwrap();
    let rec = sim.run_sampled(T_END, FINE).unwrap();
    let m = metrics::compute(&rec, FINE, &p, sim.model().db_s);
    Run { rec, m }
}

fn conventional() -> &'static Run {
    static R: OnceLock<Run> = OnceLock::new();
    R.get_or_init(|| run(ShaperKind::Conventional, 1e-9))
}
fn tsrbm() -> &'static Run {
    static R: OnceLock<Run> = OnceLock::new();
    R.get_or_init(|| run(ShaperKind::Tsrbm, 1e-9))
}

fn reference_metrics(profile: &str) -> serde_json::Value {
    json("metrics.json")["profiles"][profile]["metrics_dt1e5"].clone()
}

fn check_metric(name: &str, ours: f64, reference: f64, tol: f64, failures: &mut Vec<String>) {
    let r = rel(ours, reference);
    eprintln!("{name:<24} ours {ours:>14.6}  ref {reference:>14.6}  rel {r:.4}  (tol {tol})");
    if !(r <= tol) {
        failures.push(format!(
            "{name}: ours {ours} vs reference {reference} (rel {r:.4} > {tol})"
        ));
    }
}

fn metric_pairs(m: &Metrics) -> Vec<(&'static str, f64)> {
    vec![
        ("jerk_peak_raw", m.jerk_peak_raw),
        ("jerk_peak_filt", m.jerk_peak_filt),
        ("arp_rms_paper", m.arp_rms_paper),
        ("arp_rms_long", m.arp_rms_long),
        ("arp_planet_rms_long", m.arp_planet_rms_long),
        ("arp_planet_rms_paper", m.arp_planet_rms_paper),
        ("speed_fluct_kmh", m.speed_fluct_kmh),
        ("speed_dev_max_kmh", m.speed_dev_max_kmh),
        ("acc_min", m.acc_min),
        ("t_Tm_zero", m.t_tm_zero),
    ]
}

#[test]
fn conventional_metrics_within_2_percent() {
    let r = reference_metrics("conventional");
    let mut failures = Vec::new();
    for (name, ours) in metric_pairs(&conventional().m) {
        check_metric(name, ours, r[name].as_f64().unwrap(), 0.02, &mut failures);
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

#[test]
fn tsrbm_metrics_converged_2_percent_rattle_15_percent() {
    let r = reference_metrics("tsrbm_dt090");
    let mut failures = Vec::new();
    for (name, ours) in metric_pairs(&tsrbm().m) {
        // post-impact rattle metrics are only statistically reproducible (reference README)
        let tol = match name {
            "jerk_peak_raw" | "arp_rms_long" => 0.15,
            // long-window per-planet RMS of the rattle: step-pattern perturbations move it by
            // ±1.4 % (max_step 0.08..0.1/f_m: 96.7..98.7 m/s², reference 96.87), so 5 %
            "arp_planet_rms_long" => 0.05,
            _ => 0.02,
        };
        check_metric(name, ours, r[name].as_f64().unwrap(), tol, &mut failures);
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

/// Samples of our 1e-5 s record at the reference CSV's 1e-4 s times.
fn decimate(rec: &[Outputs], f: impl Fn(&Outputs) -> f64) -> Vec<f64> {
    rec.iter().step_by(10).map(f).collect()
}

fn band_check(run: &Run, csv: &str, first_impact: f64) {
    let c = Csv::read(csv);
    let t = c.col("time");
    assert_eq!(decimate(&run.rec, |o| o.t).len(), t.len());
    for (i, o) in run.rec.iter().step_by(10).enumerate() {
        assert!((o.t - t[i]).abs() < 1e-9);
    }
    let n = t.len();
    let impact = t.iter().position(|&x| x >= first_impact).unwrap();
    let vehicle: [(&str, fn(&Outputs) -> f64); 7] = [
        ("v", |o| o.v),
        ("a", |o| o.a),
        ("T_m", |o| o.t_m),
        ("T_hyd", |o| o.t_hyd),
        ("w_sun", |o| o.w_sun),
        ("w_carrier", |o| o.w_carrier),
        ("v_ref", |o| o.v_ref),
    ];
    let mut failures = Vec::new();
    for (name, f) in vehicle {
        let bad = band_violations(c.col(name), &decimate(&run.rec, f), 10, 0.10, 0..n);
        if !bad.is_empty() {
            failures.push(format!(
                "{name}: {} samples outside the band, first at t = {}",
                bad.len(),
                t[bad[0]]
            ));
        }
    }
    let gear: [(&str, fn(&Outputs) -> f64); 6] = [
        ("delta_s1", |o| o.delta_s[0]),
        ("delta_r1", |o| o.delta_r[0]),
        ("F_s1", |o| o.f_s[0]),
        ("F_r2", |o| o.f_r[1]),
        ("a_rp", |o| o.a_rp),
        ("w_ring", |o| o.w_ring),
    ];
    for (name, f) in gear {
        let bad = band_violations(c.col(name), &decimate(&run.rec, f), 10, 0.10, 0..impact);
        if !bad.is_empty() {
            failures.push(format!(
                "{name}: {} samples outside the band before the first impact, first at t = {}",
                bad.len(),
                t[bad[0]]
            ));
        }
    }
    // jerk_lp10 (filtered on our fine grid over the whole record, then decimated)
    let a: Vec<f64> = run.rec.iter().map(|o| o.a).collect();
    let lp = metrics::lowpass_jerk(&a, FINE, 10.0);
    let lp_dec: Vec<f64> = lp.iter().step_by(10).cloned().collect();
    let bad = band_violations(c.col("jerk_lp10"), &lp_dec, 10, 0.10, 0..n);
    if !bad.is_empty() {
        failures.push(format!("jerk_lp10: {} samples outside the band", bad.len()));
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

#[test]
fn conventional_band_checks() {
    let s = &json("metrics.json")["sensitivity"]["conventional"];
    band_check(
        conventional(),
        "paper_ecbd_conventional.csv",
        s["first_impact_sun_mesh1_s"].as_f64().unwrap(),
    );
}

#[test]
fn tsrbm_band_checks() {
    let s = &json("metrics.json")["sensitivity"]["tsrbm_dt090"];
    band_check(
        tsrbm(),
        "paper_ecbd_tsrbm_dt090.csv",
        s["first_impact_sun_mesh1_s"].as_f64().unwrap(),
    );
}

/// Tightening rtol (and atol) 10x changes no converged metric by more than 0.5 %.
#[test]
fn converged_under_tolerance_refinement() {
    let tight_c = run(ShaperKind::Conventional, 1e-10);
    let mut failures = Vec::new();
    for ((name, a), (_, b)) in metric_pairs(&conventional().m)
        .into_iter()
        .zip(metric_pairs(&tight_c.m))
    {
        check_metric(&format!("conv {name}"), a, b, 0.005, &mut failures);
    }
    let tight_t = run(ShaperKind::Tsrbm, 1e-10);
    let (a, b) = (&tsrbm().m, &tight_t.m);
    for (name, x, y) in [
        ("jerk_peak_filt", a.jerk_peak_filt, b.jerk_peak_filt),
        ("speed_fluct_kmh", a.speed_fluct_kmh, b.speed_fluct_kmh),
        ("arp_rms_paper", a.arp_rms_paper, b.arp_rms_paper),
    ] {
        check_metric(&format!("tsrbm {name}"), x, y, 0.005, &mut failures);
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

/// The reference cubic's coefficients (reference README: c1 = 1.64960e5, c2 = −2.36249e4).
#[test]
fn reference_cubic_coefficients() {
    let mut p = Params::reference();
    p.shaper = ShaperKind::Tsrbm;
    let m = pgep::model::Model::new(&p).unwrap();
    let c = m.shaper.cubic().unwrap().c;
    let want = json("metrics.json")["profiles"]["tsrbm_dt090"]["cubic_coeffs_c1_c2_c3_c4"].clone();
    for i in 0..4 {
        let w = want[i].as_f64().unwrap();
        assert!(
            (c[i] - w).abs() <= 1e-6 * w.abs().max(1.0),
            "c{}: {} vs {}",
            i + 1,
            c[i],
            w
        );
    }
}
