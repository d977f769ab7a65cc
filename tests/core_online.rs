//! Online metrics (spec §19) against the offline metrics of §8/§15.4/§16 on the standard
//! scenario (reference set, Conventional RBM, Ec-BD, 80 km/h): the online accumulator samples
//! the same 1e-5 s grid points of the same trajectory as `run_sampled(·, 1e-5)`, so the
//! relations of §19 hold bit for bit (peaks, RMS) or to round-off (energies, filter), whatever
//! the communication schedule; the trajectory is the same with and without them.

use pgep::metrics::online::{OnlineMetrics, GRID_DT};
use pgep::metrics::{self, butter_lowpass_sos, sosfilt, sosfilt_zi, Metrics};
use pgep::model::driver::TransitionKind;
use pgep::params::Params;
use pgep::sim::{Outputs, Simulation, SolverSettings};

const H: f64 = GRID_DT;
const T0: f64 = 0.2;

/// Runs the standard scenario to each time of `stops` in turn (one advance call each), with
/// the 1e-5 s record of the same calls; returns the record and the online metrics at each stop.
fn run(p: &Params, stops: &[f64]) -> (Simulation, Vec<Outputs>, Vec<OnlineMetrics>) {
    let mut sim = Simulation::new(p).unwrap();
    let mut rec = vec![sim.outputs()];
    let mut at = Vec::new();
    for &t in stops {
        sim.advance_sampled(t, Some(H), |o| rec.push(*o)).unwrap();
        at.push(sim.online_metrics().unwrap().clone());
    }
    (sim, rec, at)
}

/// Peak |x| over the record samples with t in [a, b] (the offline window convention).
fn peak(rec: &[Outputs], a: f64, b: f64, f: impl Fn(&Outputs) -> f64) -> f64 {
    rec.iter()
        .filter(|o| o.t >= a - 1e-6 * H && o.t <= b + 1e-6 * H)
        .fold(0.0f64, |m, o| m.max(f(o).abs()))
}

fn offline(p: &Params, rec: &[Outputs], sim: &Simulation) -> Metrics {
    metrics::compute(rec, H, p, sim.model().db_s)
}

/// One 0.5 s call, 1 ms calls and 0.1 ms calls: in each, the online metrics are bitwise those
/// of the offline computation on the 1e-5 s record of the same run (the grid is absolute and
/// its index carried across calls); across the schedules the trajectory itself differs by the
/// integrator's global error (the step ends move), and so do the metrics, within the bounds
/// printed and asserted here.
#[test]
fn online_metrics_are_the_offline_metrics_of_the_same_grid() {
    let p = Params::reference();
    let grid = |h: f64| -> Vec<f64> {
        let n = (0.5 / h).round() as usize;
        (1..=n).map(|k| k as f64 * h).collect()
    };
    let mut peaks = Vec::new();
    for (name, stops) in [
        ("one call", vec![0.5]),
        ("1 ms", grid(1e-3)),
        ("0.1 ms", grid(1e-4)),
    ] {
        let (sim, rec, at) = run(&p, &stops);
        let om = at.last().unwrap();
        assert_eq!(rec.len(), 50_001, "{name}");
        assert_eq!(om.samples(), 50_001, "{name}");
        assert!((om.last_time() - 0.5).abs() < 1e-15);
        let m = offline(&p, &rec, &sim);
        // running raw peak over [0, t] and the transition's over [t0, t] = jerk window
        assert_eq!(om.jerk_peak(), peak(&rec, 0.0, 0.5, |o| o.jerk), "{name}");
        assert_eq!(om.transition_jerk_peak(), m.jerk_peak_raw, "{name}");
        // transition a_rp RMS from t0 to 0.5 s = the long window [0.20, 0.50] s
        assert_eq!(om.transition_a_rp_rms(), m.arp_rms_long, "{name}");
        assert_eq!(om.transition_kind(), TransitionKind::DriveToRegen.code());
        assert_eq!((om.transition_count(), om.transition_start_time()), (1, T0));
        // the first lash crossing after t0: within one grid interval before t_lash
        let tl = T0 + om.transition_lash_time();
        assert!(
            tl <= m.t_lash && tl > m.t_lash - H,
            "{name}: online {tl} vs offline t_lash {}",
            m.t_lash
        );
        // the comfort filter = the forward pass of the offline filter on the same samples
        let x: Vec<f64> = rec.iter().map(|o| o.jerk).collect();
        let sos = butter_lowpass_sos(4, p.jerk_lowpass_Hz, 1.0 / H);
        let mut y = x.clone();
        let mut z: Vec<[f64; 2]> = sosfilt_zi(&sos)
            .iter()
            .map(|z| [z[0] * x[0], z[1] * x[0]])
            .collect();
        sosfilt(&sos, &mut y, &mut z);
        assert_eq!(om.jerk_comfort(), *y.last().unwrap(), "{name}");
        assert_eq!(
            om.jerk_comfort_peak(),
            y.iter().fold(0.0f64, |a, v| a.max(v.abs()))
        );
        eprintln!(
            "{name}: jerk_peak {:.6} transition {:.6} comfort_peak {:.6} (offline zero-phase \
             LP10 {:.6}) a_rp long {:.6} t_lash {:.6} (offline {:.6}) crossings {}",
            om.jerk_peak(),
            om.transition_jerk_peak(),
            om.jerk_comfort_peak(),
            m.jerk_peak_filt,
            om.transition_a_rp_rms(),
            tl,
            m.t_lash,
            om.lash_crossings()
        );
        peaks.push((om.transition_jerk_peak(), om.transition_a_rp_rms(), tl));
    }
    // across schedules: the peak jerk (at the torque step and the first impact) and the lash
    // time agree closely; the long-window a_rp RMS averages the chaotic rattle
    let (j0, r0, l0) = peaks[0];
    for &(j, r, l) in &peaks[1..] {
        assert!((j - j0).abs() <= 0.05 * j0, "jerk peak {j} vs {j0}");
        assert!((r - r0).abs() <= 0.05 * r0, "a_rp RMS {r} vs {r0}");
        assert!((l - l0).abs() <= 2.0 * H, "lash time {l} vs {l0}");
    }
}

/// At t = 0.22 s the sliding RMS (W = 0.02 s) and the transition RMS are the offline RMS of
/// the paper window [0.20, 0.22] s, bitwise; the energy relation over the speed window
/// [0.20, 0.50] s: ΔE_regen − ΔE_drive = the offline E_regen = ∫ −T_m ω_s dt (signed).
#[test]
fn windows_and_energies_match_the_offline_definitions() {
    let p = Params::reference();
    let (sim, rec, at) = run(&p, &[0.2, 0.22, 0.5]);
    let m22 = offline(&p, &rec[..22_001], &sim);
    assert_eq!(at[1].a_rp_rms_sliding(), m22.arp_rms_paper);
    assert_eq!(at[1].transition_a_rp_rms(), m22.arp_rms_paper);
    let m = offline(&p, &rec, &sim);
    assert_eq!(m.arp_rms_paper, m22.arp_rms_paper);
    let net = |om: &OnlineMetrics| om.e_regen_total() - om.e_drive_total();
    let e = net(&at[2]) - net(&at[0]);
    let want = m.e_regen_kj * 1e3;
    eprintln!(
        "E_regen online {e:.9} J, offline {want:.9} J; E_regen_total {:.6} E_drive_total {:.6} \
         E_friction_total {:.6} J at 0.5 s",
        at[2].e_regen_total(),
        at[2].e_drive_total(),
        at[2].e_friction_total()
    );
    assert!((e - want).abs() <= 1e-9 * want.abs(), "{e} vs {want}");
    // the friction brakes: ∫ (T_hyd,F |v_hub| + T_hyd,R |v|)/r_w dt, rigid set: T_hyd v / r_w
    let r_w = p.wheel_radius_m;
    let ef: f64 = rec
        .windows(2)
        .map(|w| 0.5 * (w[0].t_hyd * w[0].v + w[1].t_hyd * w[1].v) / r_w * H)
        .sum();
    assert!(
        (at[2].e_friction_total() - ef).abs() <= 1e-9 * ef,
        "{} vs {ef}",
        at[2].e_friction_total()
    );
    assert!(at[2].e_friction_total() > 0.0 && at[2].e_regen_total() > 0.0);
}

/// The samples do not touch the trajectory: with `online_metrics = false` the state at 0.3 s
/// is the same bits; the switch-off leaves no accumulator.
#[test]
fn online_metrics_do_not_change_the_trajectory() {
    let p = Params::reference();
    let mut on = Simulation::new(&p).unwrap();
    on.advance_to(0.3).unwrap();
    let mut q = p.clone();
    q.online_metrics = false;
    let mut off = Simulation::new(&q).unwrap();
    off.advance_to(0.3).unwrap();
    assert_eq!(on.state_vector(), off.state_vector());
    assert_eq!(on.time(), off.time());
    assert!(off.online_metrics().is_none());
    assert!(on.online_metrics().unwrap().samples() == 30_001);
}

/// Save at t1, run on, restore, run again: identical online metrics; a state saved without
/// them restarts them at the restored time.
#[test]
fn save_restore_round_trips_the_online_metrics() {
    let p = Params::reference();
    let mut sim = Simulation::new(&p).unwrap();
    sim.advance_to(0.21).unwrap();
    let st = sim.save_state();
    sim.advance_to(0.26).unwrap();
    let a = sim.online_metrics().unwrap().clone();
    sim.restore_state(&st).unwrap();
    sim.advance_to(0.26).unwrap();
    assert_eq!(sim.online_metrics().unwrap(), &a);
    assert!(a.lash_crossings() >= 1);
    let mut old = st.clone();
    old.online = None;
    sim.restore_state(&old).unwrap();
    sim.advance_to(0.26).unwrap();
    let b = sim.online_metrics().unwrap();
    // the grid points 0.21 s ..= 0.26 s
    assert_eq!(b.samples(), 5_001);
    assert!(b.jerk_peak() <= a.jerk_peak());
}

/// `start_transition` (the call of the driver mode) restarts the transition metrics.
#[test]
fn start_transition_restarts_the_transition_metrics() {
    let p = Params::reference();
    let mut sim = Simulation::new(&p).unwrap();
    sim.advance_to(0.3).unwrap();
    sim.start_transition(TransitionKind::RegenToDrive, 0.3);
    sim.advance_to(0.31).unwrap();
    let om = sim.online_metrics().unwrap();
    assert_eq!(om.transition_kind(), 2);
    assert_eq!(om.transition_count(), 2);
    assert_eq!(om.transition_start_time(), 0.3);
    assert!(om.transition_jerk_peak() < om.jerk_peak());
}

/// With the automatic starts switched off (a driver mode that starts every transition itself)
/// the internal t0 starts none.
#[test]
fn triggers_can_be_switched_off() {
    let p = Params::reference();
    let mut sim = Simulation::new(&p).unwrap();
    assert!(sim.online_metrics().unwrap().triggers().at_time.is_some());
    sim.set_transition_triggers(pgep::metrics::online::Triggers::default());
    sim.advance_to(0.25).unwrap();
    let om = sim.online_metrics().unwrap();
    assert_eq!((om.transition_kind(), om.transition_count()), (0, 0));
    assert!(om.lash_crossings() >= 1);
    assert_eq!(om.transition_lash_time(), -1.0);
}

/// `Simulation::offline` (the CLI's and the optimiser's runs): no online metrics, and every
/// 1e-5 s sample of a run is the same bits as with them on (both sets).
#[test]
fn offline_simulation_samples_the_same_bits() {
    for p in [Params::reference(), Params::compliant()] {
        let s = SolverSettings::from_params(&p);
        let mut on = Simulation::with_settings(&p, s).unwrap();
        let mut off = Simulation::offline(&p, s).unwrap();
        assert!(on.online_metrics().is_some() && off.online_metrics().is_none());
        let a = on.run_sampled(0.26, 1e-5).unwrap();
        let b = off.run_sampled(0.26, 1e-5).unwrap();
        assert_eq!(a.len(), b.len());
        for (x, y) in a.iter().zip(&b) {
            assert_eq!(format!("{x:?}"), format!("{y:?}"), "sample at t = {}", x.t);
        }
        assert_eq!(on.state_vector(), off.state_vector());
    }
}
