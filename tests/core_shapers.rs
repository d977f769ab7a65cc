//! Each shaper meets its definition (spec §7, §15.8; src/shaper.rs): the rate limit is never
//! exceeded and T_m tracks T_reg once it meets it; the two-stage shaper holds its torque until the
//! lash is crossed (+ the delay) for each detection; mode switches do not depend on the
//! communication step; a candidate continued from an MD snapshot is bit-identical; the ZV ramp
//! uses the modal analysis and ends on T_reg; the hydraulic fill makes up the regenerative demand.

use pgep::model::{Model, RunState};
use pgep::params::{LashDetection, Params, ShaperKind};
use pgep::shaper::{InputShaped, Mode, Shaper};
use pgep::sim::{Outputs, Simulation, SolverSettings};

const DT: f64 = 1e-5;

fn run(p: &Params, t_end: f64, rtol: f64) -> (Vec<Outputs>, Simulation) {
    let mut sim = Simulation::with_settings(p, SolverSettings::with_rtol(p, rtol)).unwrap();
    let rec = sim.run_sampled(t_end, DT).unwrap();
    (rec, sim)
}

fn after(rec: &[Outputs], t: f64) -> impl Iterator<Item = &Outputs> {
    rec.iter().filter(move |o| o.t >= t - 1e-12)
}

/// |dT_m/dt| ≤ R on every 1e-5 s interval from t0 on, T_m(t0) = T_md (continuity), T_m never
/// below the demand T_reg, and T_m = T_reg at the end. R = 260 N·m/s lies inside the range of
/// |dT_reg/dt| (225 … 288 N·m/s for Ec-BD, z h_g term of §7), so a limiter that tracks T_reg
/// has to fall back onto the limited line when T_reg speeds up: that needs the discrete state.
#[test]
fn rate_limit_slope_never_exceeded() {
    for (rate, t_md) in [(1000.0, 50.0), (260.0, 0.0)] {
        let mut p = Params::reference();
        p.shaper = ShaperKind::RateLimit;
        p.rate_limit_Nm_per_s = rate;
        // with T_md = 0 the limiter meets T_reg at once (T_reg(t0) = 0) and tracks it until
        // |dT_reg/dt| exceeds 260 N·m/s
        p.md_motor_torque_Nm = t_md;
        p.sim_end_s = 0.55;
        let (rec, _) = run(&p, 0.55, 1e-7);
        let t0 = p.transition_time_s;
        let post: Vec<&Outputs> = after(&rec, t0).collect();
        assert!((post[0].t - t0).abs() < 1e-12);
        assert!(
            (post[0].t_m - t_md).abs() < 1e-9,
            "continuity at t0: {}",
            post[0].t_m
        );
        let mut max_rate: f64 = 0.0;
        for w in post.windows(2) {
            max_rate = max_rate.max((w[1].t_m - w[0].t_m).abs() / (w[1].t - w[0].t));
        }
        assert!(
            max_rate <= rate * (1.0 + 1e-6),
            "R = {rate}: max slope {max_rate}"
        );
        assert!(max_rate >= 0.99 * rate, "the limit is used: {max_rate}");
        assert!(
            post.iter().all(|o| o.t_m >= o.t_reg - 1e-6),
            "never more regeneration than demanded"
        );
        let last = rec.last().unwrap();
        assert!(
            (last.t_m - last.t_reg).abs() < 1e-9,
            "tracks T_reg at the end"
        );
        // first meeting, then (R = 260 only) a fall-back onto the limited line
        let meet = post
            .iter()
            .position(|o| (o.t_m - o.t_reg).abs() < 1e-9)
            .unwrap();
        let lag_after = post[meet..]
            .iter()
            .map(|o| o.t_m - o.t_reg)
            .fold(0.0, f64::max);
        if rate < 288.0 {
            assert!(
                lag_after > 0.05,
                "R = {rate}: limited again after meeting T_reg ({lag_after})"
            );
        } else {
            assert!(
                lag_after < 1e-6,
                "R = {rate}: tracks after meeting ({lag_after})"
            );
        }
    }
}

/// End of the hold: the first sample after the hold began with T_m below the hold torque.
fn hold_interval(rec: &[Outputs], hold: f64, t0: f64) -> (f64, f64) {
    let start = after(rec, t0)
        .find(|o| (o.t_m - hold).abs() < 1e-9)
        .unwrap()
        .t;
    let end = after(rec, start).find(|o| o.t_m < hold - 1e-9).unwrap().t;
    (start, end)
}

/// Two-stage (§15.8): ramp at 1000 N·m/s to −3 N·m (reached at t0 + 53 ms), hold until the
/// crossing, + 10 ms, then ramp. `model` detection releases exactly t_lash + delay after the
/// first coast contact of every sun mesh (t_lash on the 1e-5 s grid is at most one sample
/// late); `speed` releases after the crossing (the rule fires at the impact, within 10 ms);
/// `time` holds exactly `lash_hold_time_s`.
#[test]
fn two_stage_holds_until_the_crossing() {
    for set in ["paper", "compliant"] {
        for det in [
            LashDetection::Model,
            LashDetection::Speed,
            LashDetection::Time,
        ] {
            let mut p = if set == "paper" {
                Params::reference()
            } else {
                Params::compliant()
            };
            p.shaper = ShaperKind::TwoStage;
            p.lash_detection = det;
            p.sim_end_s = 0.36;
            let (rec, sim) = run(&p, 0.36, 1e-7);
            let t0 = p.transition_time_s;
            let first = after(&rec, t0).next().unwrap();
            assert!((first.t_m - 50.0).abs() < 1e-9, "continuity at t0");
            let (hs, he) = hold_interval(&rec, -3.0, t0);
            assert!(
                (hs - (t0 + 0.053)).abs() <= DT + 1e-12,
                "{set} {det:?}: hold starts at {hs}"
            );
            let db = sim.model().db_s;
            let t_lash = after(&rec, t0)
                .find(|o| (0..o.n).all(|k| o.delta_s[k] < -db))
                .unwrap()
                .t;
            let delay = p.lash_delay_s;
            match det {
                LashDetection::Model => {
                    assert!(
                        he >= t_lash + delay - DT - 1e-12 && he <= t_lash + delay + DT + 1e-12,
                        "{set}: release {he}, t_lash {t_lash}"
                    );
                }
                LashDetection::Speed => {
                    assert!(
                        he >= t_lash + delay - DT,
                        "{set}: speed rule released at {he} before the crossing {t_lash}"
                    );
                    assert!(
                        he <= t_lash + delay + 0.010,
                        "{set}: speed rule released late: {he} vs {t_lash}"
                    );
                }
                LashDetection::Time => {
                    assert!(
                        (he - (hs + p.lash_hold_time_s)).abs() <= DT + 1e-12,
                        "{set}: timed release {he}"
                    );
                }
            }
            // the final mode is reached and tracks T_reg
            let d = *sim.shaper_state().unwrap();
            assert_eq!(d.mode, Mode::Tracking, "{set} {det:?}");
            let last = rec.last().unwrap();
            assert!((last.t_m - last.t_reg).abs() < 1e-9);
        }
    }
}

/// The switching time is located as an event: advancing in 1 ms or 0.1 ms communication steps
/// gives the same detection time as one call (to 1e-9 s) and the same state to tolerance.
#[test]
fn mode_switch_independent_of_communication_step() {
    let mut p = Params::compliant();
    p.shaper = ShaperKind::TwoStage;
    p.lash_detection = LashDetection::Speed;
    let s = SolverSettings::with_rtol(&p, 1e-7);
    let t_end = 0.33;
    let mut one = Simulation::with_settings(&p, s).unwrap();
    one.advance_to(t_end).unwrap();
    let d_one = one.save_state().shaper.unwrap();
    for h in [1e-3, 1e-4] {
        let mut sim = Simulation::with_settings(&p, s).unwrap();
        let n = (t_end / h).round() as usize;
        for k in 1..=n {
            sim.advance_to(k as f64 * h).unwrap();
        }
        let d = sim.save_state().shaper.unwrap();
        let (a, b) = (d.t_detect.unwrap(), d_one.t_detect.unwrap());
        assert!((a - b).abs() < 1e-9, "h = {h}: detection at {a} vs {b}");
        assert_eq!(d.mode, d_one.mode);
        let (va, vb) = (sim.outputs(), one.outputs());
        assert!(
            (va.v - vb.v).abs() < 1e-6 && (va.t_m - vb.t_m).abs() < 1e-6,
            "h = {h}"
        );
    }
}

/// A candidate continued from the conventional run's MD snapshot at t0 (the optimiser's
/// shortcut) is bit-identical to the candidate simulated from t = 0.
#[test]
fn md_snapshot_continuation_is_bit_identical() {
    let base = Params::compliant();
    let s = SolverSettings::with_rtol(&base, 1e-7);
    let mut conv = Simulation::with_settings(&base, s).unwrap();
    conv.advance_to(base.transition_time_s).unwrap();
    let snap = conv.save_state();
    for kind in [
        ShaperKind::TwoStage,
        ShaperKind::Tsrbm,
        ShaperKind::RateLimit,
    ] {
        let mut p = base.clone();
        p.shaper = kind;
        let mut a = Simulation::with_settings(&p, s).unwrap();
        assert_eq!(a.model().layout, conv.model().layout);
        a.restore_state(&snap).unwrap();
        a.advance_to(0.30).unwrap();
        let mut b = Simulation::with_settings(&p, s).unwrap();
        b.advance_to(0.30).unwrap();
        assert_eq!(a.state_vector(), b.state_vector(), "{kind:?}");
        assert_eq!(a.save_state().shaper, b.save_state().shaper);
    }
}

/// ZV ramp: designed at the first mode of the modal analysis (compliant: the 6.98 Hz, ζ = 0.27
/// shuffle of §15.5); at t0 the step base drops T_m to A2 T_md (the delayed impulse still
/// carries T_md), and T_m = T_reg once the last impulse has passed the pedal ramp.
#[test]
fn input_shaped_ramp_uses_the_modal_analysis() {
    let mut p = Params::compliant();
    p.shaper = ShaperKind::InputShaped;
    let m = Model::new(&p).unwrap();
    let Shaper::InputShaped(z) = &m.shaper else {
        panic!("not input-shaped")
    };
    assert!(
        (z.f_hz - 6.98).abs() < 0.05 && (z.zeta - 0.27).abs() < 0.01,
        "{} Hz, {}",
        z.f_hz,
        z.zeta
    );
    assert!(InputShaped::residual(&z.amplitudes, &z.times, z.f_hz, z.zeta) < 1e-12);
    let t0 = p.transition_time_s;
    let omega = m.omega_wheel0 * m.i_tot;
    let cmd = |t: f64| {
        let b = m.vehicle.braking(t, t, omega, None);
        m.shaper_torque(&RunState::initial(&m), t, t, omega, &b)
    };
    assert_eq!(cmd(t0 - 1e-6).0, 50.0);
    assert!(
        (cmd(t0).0 - z.amplitudes[1] * 50.0).abs() < 1e-9,
        "{}",
        cmd(t0).0
    );
    let t_end = t0 + p.pedal_ramp_s + z.times[1] + 1e-3;
    let b = m.vehicle.braking(t_end, t_end, omega, None);
    assert!((cmd(t_end).0 - b.t_reg).abs() < 1e-9);
    // with a base ramp the shaped command is continuous at t0
    p.zv_base_rate_Nm_per_s = 1000.0;
    let m = Model::new(&p).unwrap();
    let b = m.vehicle.braking(t0, t0, omega, None);
    assert!((m.shaper_torque(&RunState::initial(&m), t0, t0, omega, &b).0 - 50.0).abs() < 1e-9);
    // the paper set's first mode is the 174 Hz driveline mode of §10 (damped: |λ|/2π with the
    // output-shaft damping c_w, 1.6 % above the undamped 174.1 Hz)
    let mut q = Params::reference();
    q.shaper = ShaperKind::InputShaped;
    let Shaper::InputShaped(z) = Model::new(&q).unwrap().shaper else {
        panic!()
    };
    assert!((z.f_hz - 174.1).abs() < 0.03 * 174.1, "{}", z.f_hz);
}

/// Hydraulic fill (front brake): T_hyd grows by exactly i_tot max(0, min(T_m, 0) − T_reg) after
/// t0 (with `hydraulic_fill_drive`: i_tot max(0, T_m − T_reg)), and the body follows the
/// conventional deceleration more closely than without fill — closest when the remaining drive
/// torque is braked too.
#[test]
fn hydraulic_fill_makes_up_the_demand() {
    let mut p = Params::compliant();
    p.shaper = ShaperKind::Tsrbm;
    p.ts_delta_t_s = 0.12;
    p.sim_end_s = 0.45;
    let mut conv = p.clone();
    conv.shaper = ShaperKind::Conventional;
    let (rc, _) = run(&conv, 0.45, 1e-7);
    let (r0, _) = run(&p, 0.45, 1e-7);
    let dev = |r: &[Outputs]| {
        r.iter()
            .zip(&rc)
            .map(|(a, b)| (a.v - b.v).abs())
            .fold(0.0, f64::max)
    };
    let mut devs = Vec::new();
    for drive in [false, true] {
        let mut q = p.clone();
        q.hydraulic_fill = true;
        q.hydraulic_fill_drive = drive;
        let (rf, sim) = run(&q, 0.45, 1e-7);
        let m = sim.model();
        let t0 = q.transition_time_s;
        for o in rf.iter().filter(|o| o.t >= t0).step_by(97) {
            let planned = m.vehicle.braking(o.t, o.t + 1e-12, o.w_sun, None).t_hyd;
            let tm = if drive { o.t_m } else { o.t_m.min(0.0) };
            let fill = m.i_tot * (tm - o.t_reg).max(0.0);
            assert!(
                (o.t_hyd - planned - fill).abs() < 1e-6 * (1.0 + fill),
                "t = {}: {} vs {}",
                o.t,
                o.t_hyd - planned,
                fill
            );
        }
        devs.push(dev(&rf));
    }
    let d0 = dev(&r0);
    assert!(
        devs[0] < 0.9 * d0 && devs[1] < 0.5 * devs[0],
        "speed deviation from Conventional: no fill {d0}, fill {devs:?}"
    );
}
