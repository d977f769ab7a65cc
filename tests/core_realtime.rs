//! The fixed-step integrators (spec §20, `integrator = realtime | vehicle`): RK4 at a fixed
//! step, deterministic, with the same bounded work every communication step, refused above
//! the guarded RK4 stability limit of the model's top mode, and within 2 % of the accurate
//! integrator (rtol 1e-9) on the converged metrics of §8/§15.4 (the bound; the
//! rattle-sensitive a_rp windows are reported in README's table, `pgep integrators`).

use pgep::app::integrators::{run, Config, CONFIGS};
use pgep::params::{Integrator, Params};
use pgep::sim::{stability_limit, Simulation, STABILITY_GUARD};

fn rt(mut p: Params, integrator: Integrator, h: f64) -> Simulation {
    p.integrator = integrator;
    p.realtime_step_s = h;
    Simulation::new(&p).unwrap()
}

/// Same inputs, same bits; and every 1 ms call between breakpoints costs exactly 100 steps of
/// 4 right-hand-side evaluations at h = 10 µs (one more step where a breakpoint splits one).
#[test]
fn deterministic_with_fixed_work_per_call() {
    let run_to = |t_end: f64| {
        let mut s = rt(Params::reference(), Integrator::Realtime, 1e-5);
        let mut work = Vec::new();
        let mut k = 0;
        while s.time() < t_end - 1e-12 {
            k += 1;
            let before = s.stats();
            s.advance_to(k as f64 * 1e-3).unwrap();
            let after = s.stats();
            work.push((
                after.accepted - before.accepted,
                after.rhs_evals - before.rhs_evals,
            ));
        }
        (s.state_vector().to_vec(), work)
    };
    let (a, wa) = run_to(0.4);
    let (b, _) = run_to(0.4);
    assert_eq!(
        a.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
        b.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
    );
    let bp = Params::reference();
    let breaks = [bp.transition_time_s, bp.transition_time_s + bp.pedal_ramp_s];
    for (i, &(steps, rhs)) in wa.iter().enumerate().skip(1) {
        let (t0, t1) = (i as f64 * 1e-3, (i + 1) as f64 * 1e-3);
        let split = breaks
            .iter()
            .filter(|&&b| b > t0 + 1e-12 && b < t1 - 1e-12)
            .count() as u64;
        assert!(
            steps >= 100 && steps <= 100 + split,
            "call {i}: {steps} steps"
        );
        assert!(
            rhs <= 4 * steps + 1 + split,
            "call {i}: {rhs} RHS for {steps} steps"
        );
    }
    assert!(wa.iter().filter(|w| w.0 == 100).count() >= 395, "{wa:?}");
}

/// The step limit comes from the model's eigenvalues: the top mode's RK4 limit, guarded by
/// 0.8; a step above the guard is refused naming `realtime_step_s` and the limit; `vehicle`
/// takes the guarded limit itself.
#[test]
fn step_limit_from_the_top_mode() {
    for base in [Params::reference(), Params::compliant()] {
        let lim = stability_limit(&base).unwrap();
        // the top mode is the mesh mode near 11.8 kHz: a limit of about 2.8/ω
        assert!(lim > 30e-6 && lim < 45e-6, "{lim}");
        let s = rt(base.clone(), Integrator::Vehicle, 1e-5);
        assert_eq!(s.fixed_step(), Some(STABILITY_GUARD * lim));
        let mut p = base.clone();
        p.integrator = Integrator::Realtime;
        p.realtime_step_s = 1.01 * STABILITY_GUARD * lim;
        let e = Simulation::new(&p).err().expect("refused").to_string();
        assert!(
            e.contains("realtime_step_s") && e.contains("stability limit"),
            "{e}"
        );
        // at rest with no torque the limit is the loaded mesh's (the teeth touch later)
        let mut q = base.clone();
        q.initial_speed_kmh = 0.0;
        q.md_motor_torque_Nm = 0.0;
        assert_eq!(stability_limit(&q).unwrap(), lim);
    }
}

/// Accuracy against the accurate integrator at rtol 1e-9, both sets, metrics on the 1e-5 s
/// grid: at h = 10 µs and with the `vehicle` step the vehicle-level metrics (10 Hz and 2 Hz
/// jerk, speed fluctuation, E_regen, t_lash) within 2 %; at 10 µs on the compliant set the
/// paper-window a_rp too (on the paper set that window is the post-impact rattle).
#[test]
fn converged_metrics_within_two_percent_of_the_accurate_integrator() {
    let by =
        |label: &str| -> &Config { CONFIGS.iter().find(|c| c.label.starts_with(label)).unwrap() };
    for (name, base) in [
        ("paper", Params::reference()),
        ("compliant", Params::compliant()),
    ] {
        let r = run(&base, by("accurate, rtol 1e-9")).unwrap().metrics;
        for label in ["realtime, h = 10", "vehicle"] {
            let m = run(&base, by(label)).unwrap().metrics;
            let mut pairs = vec![
                ("jerk_peak_lp10", m.jerk_peak_filt, r.jerk_peak_filt),
                ("jerk_peak_lp2", m.jerk_peak_lp2, r.jerk_peak_lp2),
                ("speed_fluct", m.speed_fluct_kmh, r.speed_fluct_kmh),
                ("E_regen", m.e_regen_kj, r.e_regen_kj),
                ("t_lash", m.t_lash, r.t_lash),
            ];
            if name == "compliant" && label.starts_with("realtime") {
                pairs.push(("arp_rms_paper", m.arp_rms_paper, r.arp_rms_paper));
            }
            for (k, x, x0) in pairs {
                let d = (x - x0).abs() / x0.abs();
                assert!(
                    d < 0.02,
                    "{name} {label}: {k} {x} vs {x0} ({:.2} %)",
                    100.0 * d
                );
            }
        }
    }
}

/// The online metrics (§19) ride on the fixed-step path too: the running peak |jerk| equals
/// the peak of the 1e-5 s record of the same run, bit for bit, and the transition starts at t0.
#[test]
fn online_metrics_on_the_fixed_step_path() {
    let mut s = rt(Params::reference(), Integrator::Realtime, 1e-5);
    let rec = s.run_sampled(0.4, 1e-5).unwrap();
    let peak = rec.iter().map(|o| o.jerk.abs()).fold(0.0, f64::max);
    let om = s.online_metrics().unwrap();
    assert_eq!(om.jerk_peak().to_bits(), peak.to_bits());
    assert_eq!(om.transition_count(), 1);
    assert_eq!(
        om.transition_start_time(),
        Params::reference().transition_time_s
    );
}

/// The vehicle setting's online metrics (§19.1: its step is about 3 grid intervals, and the
/// grid samples inside a step are interpolated from the step's ends, the jerk as the
/// derivative of the acceleration's cubic Hermite interpolant) keep the vehicle-level metrics
/// within 2 % of the accurate integrator's online metrics, the setting's bound (§20): the
/// 10 Hz comfort peak, the energies and the first lash crossing, on both sets, conventional
/// and TS-RBM, through 1 ms calls. (A linear interpolation of the jerk between the step ends
/// puts the paper set's conventional comfort peak 4.3 % high: the impacts' µs-scale jerk
/// spikes.)
#[test]
fn vehicle_online_metrics_keep_the_vehicle_level_metrics() {
    use pgep::params::ShaperKind;
    for (set, base) in [
        ("paper", Params::reference()),
        ("compliant", Params::compliant()),
    ] {
        for shaper in [ShaperKind::Conventional, ShaperKind::Tsrbm] {
            let metrics = |integrator: Integrator| {
                let mut p = base.clone();
                p.shaper = shaper;
                let mut s = rt(p.clone(), integrator, 1e-5);
                let mut k = 0;
                while s.time() < p.sim_end_s - 1e-12 {
                    k += 1;
                    s.advance_to(k as f64 * 1e-3).unwrap();
                }
                let om = s.online_metrics().unwrap();
                [
                    om.jerk_comfort_peak(),
                    om.e_regen_total(),
                    om.e_drive_total(),
                    om.e_friction_total(),
                    om.lash_crossing_last_time(),
                ]
            };
            let (acc, veh) = (metrics(Integrator::Accurate), metrics(Integrator::Vehicle));
            let names = [
                "comfort peak",
                "E_regen",
                "E_drive",
                "E_friction",
                "lash crossing",
            ];
            for ((name, a), v) in names.iter().zip(acc).zip(veh) {
                assert!(
                    (v - a).abs() <= 0.02 * a.abs(),
                    "{set} {shaper:?} {name}: vehicle {v} against accurate {a}"
                );
            }
        }
    }
}

/// At rest after a stop the decaying vibrations never reach the subnormal range (< 2.2e-308,
/// where each operation takes a microcode assist and a step cost ~5x a moving one): the
/// fixed-step path and the accurate integrator (DOP853's `flush_below`) set components below
/// 1e-100 to zero (spec §20), of the state and of the online metrics' comfort filter, every
/// integrator, held on the brake after a launch until t = 40 s (the filter passes 1e-308
/// after about 30 s at rest).
#[test]
fn no_subnormal_state_at_rest() {
    use pgep::inputs::Ramp;
    use pgep::params::ShaperKind;
    for integrator in [
        Integrator::Realtime,
        Integrator::Vehicle,
        Integrator::Accurate,
    ] {
        let mut p = Params::reference();
        p.driver_input = true;
        p.initial_speed_kmh = 0.0;
        p.md_motor_torque_Nm = 0.0;
        p.shaper = ShaperKind::Tsrbm;
        let mut s = rt(p, integrator, 1e-5);
        let mut at_rest = 0;
        for k in 0..40_000 {
            let t = k as f64 * 1e-3;
            let (a, b) = if t < 2.0 { (0.3, 0.0) } else { (0.0, 0.2) };
            let mut u = s.inputs();
            u.accel_pedal = Some(Ramp::constant(a));
            u.brake_pedal = Some(Ramp::constant(b));
            s.set_inputs(u).unwrap();
            s.advance_to(t + 1e-3).unwrap();
            if s.friction().mode == [0, 0, 0] {
                at_rest += 1;
            }
            let y = s.state_vector();
            assert!(
                y.iter().all(|v| !v.is_subnormal()),
                "{integrator:?}, t = {}: {y:?}",
                t + 1e-3
            );
            // the online metrics' comfort filter (§19) too
            let jc = s.online_metrics().map_or(0.0, |om| om.jerk_comfort());
            assert!(
                !jc.is_subnormal(),
                "{integrator:?}, t = {}: {jc:e}",
                t + 1e-3
            );
        }
        assert!(at_rest > 34_000, "{integrator:?}: {at_rest} ms at rest");
    }
}
