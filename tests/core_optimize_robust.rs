//! The shaper × blending problem under the stop's energy budget (spec §21.4,
//! src/app/robust_problem.rs): corners, worst case, the fixed-split reference, the stop's
//! energy constraint.

use pgep::app::robust_problem::{Corner, RobustProblem};
use pgep::optimize::shaper_problem::{Objectives, ShaperProblem, Var};
use pgep::optimize::Problem;
use pgep::params::{Blending, Params, ShaperKind};

fn vars() -> Vec<Var> {
    vec![
        Var {
            key: "zv_freq_Hz".into(),
            lo: 3.0,
            hi: 15.0,
        },
        Var {
            key: "zv_damping_ratio".into(),
            lo: 0.0,
            hi: 0.6,
        },
        Var {
            key: "zv_base_rate_Nm_per_s".into(),
            lo: 0.0,
            hi: 3000.0,
        },
    ]
}

/// One candidate at the nominal parameters and the four corners ×0.5/×1.5: the objective is the
/// worst corner's J, every corner's reference is the conventional step with the fixed split on
/// that corner's parameters, and the stop's energy floor holds at 95 % and fails at 150 %.
#[test]
fn robust_problem_takes_the_worst_corner_and_the_stop_budget() {
    let mut base = Params::compliant();
    base.shaper = ShaperKind::InputShaped;
    base.blending = Blending::Shaped;
    let mut corners = vec![Corner::NOMINAL];
    corners.extend(Corner::box_corners(0.5));
    assert_eq!(corners.len(), 5);
    let prob = RobustProblem::new(
        &base,
        vars(),
        1e-6,
        Objectives::Weighted,
        corners.clone(),
        Some(0.95),
    )
    .unwrap();
    // the corners change the parameters the brief names
    let q = corners[1].apply(&base);
    assert_eq!(
        q.backlash_normal_total_mm,
        0.5 * base.backlash_normal_total_mm
    );
    assert_eq!(q.iso_C_R, 0.5 * base.iso_C_R);
    // reference = the fixed split's conventional step at each corner
    for (c, p) in corners.iter().zip(&prob.problems) {
        let mut fixed = c.apply(&base);
        fixed.blending = Blending::Fixed;
        fixed.shaper = ShaperKind::Conventional;
        let r = ShaperProblem::new(&fixed, Vec::new(), 1e-6, Objectives::Weighted, None)
            .unwrap()
            .reference;
        assert_eq!(p.reference.jerk_peak_raw, r.jerk_peak_raw);
        assert_eq!(p.reference.arp_rms_long, r.arp_rms_long);
    }
    let x = [3.04, 0.098, 754.0];
    let (e, aux) = prob.evaluate(&x);
    assert_eq!(aux.corners.len(), 5);
    let worst = prob
        .problems
        .iter()
        .map(|p| p.evaluate(&x).0.f[0])
        .fold(f64::NEG_INFINITY, f64::max);
    assert_eq!(e.f[0], worst);
    assert!(e.feasible(), "{e:?}");
    let st = aux.stop.expect("the stop is evaluated");
    assert!(st.e_regen_stop_kj >= 0.95 * prob.stop_reference.e_regen_stop_kj);
    // an unreachable budget is a violation
    let mut strict = prob;
    strict.stop_energy_frac = Some(1.5);
    let per: Vec<_> = strict.problems.iter().map(|p| p.evaluate(&x).0).collect();
    assert!(strict.combine(&per, Some(&st)).violation > 0.3);
}
