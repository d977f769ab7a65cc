//! Shaping-aware blending (`blending = 2`, spec §21.2 Eq. 21.5): the deceleration follows the
//! pedal through a shaped onset, and the onset's regenerative energy deficit comes back later
//! in the stop; the energy balance closes as for the other blendings (tests/core_blending.rs).

use pgep::app::stop::stop;
use pgep::params::{Blending, Params, ShaperKind};
use pgep::sim::Simulation;

/// The compliant set with a slow input-shaped onset (the published GA optimum's parameters,
/// scripts/results/ga_compliant_input_shaped.json: a large deficit, about 10 kJ).
fn shaped_onset() -> Params {
    let mut p = Params::compliant();
    p.shaper = ShaperKind::InputShaped;
    p.zv_freq_Hz = 3.04;
    p.zv_damping_ratio = 0.0979772868725577;
    p.zv_base_rate_Nm_per_s = 753.6365246586084;
    p
}

/// The pedal's braking torque at the wheels F_b r_w = z m g r_w [N·m].
fn demand(p: &Params, z: f64) -> f64 {
    z * p.vehicle_mass_kg * p.gravity_m_per_s2 * p.wheel_radius_m
}

/// Eq. 21.5: the motor's torque at the wheels plus the friction commands is the pedal's demand
/// at every instant from t0 on (instantaneous brakes: the friction that acts is the command);
/// with the actuator (§21.1) the command still is, and the torque that acts follows it within
/// the actuator's dynamics (once the shaped onset is over, 0.6 s after t0, within 2 % of the
/// demand: the 10 + 40 ms lags of §21.1 behind the motor's ramp leave up to 5 % before). The deceleration
/// after the onset is the fixed split's conventional run's.
#[test]
fn shaped_blending_follows_the_pedal() {
    for actuator in [false, true] {
        let mut p = shaped_onset();
        p.blending = Blending::Shaped;
        p.brake_actuator = actuator;
        let mut sim = Simulation::new(&p).unwrap();
        let i_tot = sim.model().i_tot;
        let rec = sim.run_sampled(2.0, 1e-3).unwrap();
        let t0 = p.transition_time_s;
        let mut worst_after = 0.0f64;
        for o in rec.iter().filter(|o| o.t > t0 + 1e-9) {
            let b = o.braking;
            let want = demand(&p, b.z);
            let cmd = -i_tot * o.t_m + b.cmd_front + b.cmd_rear;
            // friction never negative, the rear never above its ideal share
            assert!(b.cmd_front >= 0.0 && b.cmd_rear >= 0.0, "t = {}", o.t);
            assert!(
                b.cmd_rear <= b.f_rear * p.wheel_radius_m * (1.0 + 1e-12) + 1e-9,
                "actuator {actuator}, t = {}: rear {} above its ideal share",
                o.t,
                b.cmd_rear
            );
            assert!(
                (cmd - want).abs() <= 1e-9 * want.max(1.0),
                "actuator {actuator}, t = {}: command {cmd} vs pedal {want}",
                o.t
            );
            let acting = -i_tot * o.t_m + o.t_hyd;
            if !actuator {
                assert!((acting - want).abs() <= 1e-9 * want.max(1.0), "t = {}", o.t);
            } else if o.t > t0 + 0.6 {
                worst_after = worst_after.max((acting - want).abs() / want);
            }
        }
        assert!(worst_after < 0.02, "actuator: {worst_after}");
        // after the onset the car decelerates as with the conventional step (fixed split)
        let mut c = Params::compliant();
        c.brake_actuator = actuator;
        let conv = Simulation::new(&c).unwrap().run_sampled(2.0, 1e-3).unwrap();
        let mean_a = |r: &[pgep::sim::Outputs]| {
            let w: Vec<f64> = r
                .iter()
                .filter(|o| o.t >= 1.0 && o.t <= 2.0)
                .map(|o| o.a)
                .collect();
            w.iter().sum::<f64>() / w.len() as f64
        };
        let (a_s, a_c) = (mean_a(&rec), mean_a(&conv));
        assert!(
            (a_s - a_c).abs() < 0.005 * a_c.abs(),
            "actuator {actuator}: {a_s} vs {a_c}"
        );
    }
}

/// Eq. 21.5 over a whole stop (§21.3): the fixed split without fill lets the car brake less
/// through the onset; the hydraulic fill makes the deceleration follow the pedal but burns the
/// deficit in the friction brakes; the shaping-aware blending follows the pedal and regenerates
/// the deficit back (E_regen,stop within 0.5 % of the conventional step's, and at least 90 % of
/// what the fill loses recovered), its deficit state is spent by the end of the stop, the
/// vehicle integrator's stop energy is within 0.5 % of the accurate one's, and the energy
/// balance closes as for the other blendings.
#[test]
fn shaped_blending_recovers_the_onset_energy() {
    let conv = stop(&Params::compliant()).unwrap();
    let mut p = shaped_onset();
    p.hydraulic_fill = true;
    p.hydraulic_fill_drive = true;
    let fill = stop(&p).unwrap();
    p.hydraulic_fill = false;
    p.hydraulic_fill_drive = false;
    p.blending = Blending::Shaped;
    let shaped = stop(&p).unwrap();
    println!("conventional {conv:?}\nfill {fill:?}\nshaped {shaped:?}");
    let lost = conv.e_regen_stop_kj - fill.e_regen_stop_kj;
    assert!(
        lost > 2.0,
        "the onset must cost energy with the fill: {lost} kJ"
    );
    assert!(
        shaped.e_regen_stop_kj - fill.e_regen_stop_kj >= 0.9 * lost,
        "recovered {} of {lost} kJ",
        shaped.e_regen_stop_kj - fill.e_regen_stop_kj
    );
    assert!(
        (shaped.e_regen_stop_kj - conv.e_regen_stop_kj).abs() < 0.005 * conv.e_regen_stop_kj,
        "{} vs {}",
        shaped.e_regen_stop_kj,
        conv.e_regen_stop_kj
    );
    // the same pedal, followed: the same stop within 0.5 %
    assert!(
        (shaped.distance_m - conv.distance_m).abs() < 0.005 * conv.distance_m,
        "{} vs {}",
        shaped.distance_m,
        conv.distance_m
    );
    // the optimiser's screening of the stop (§21.4): the vehicle integrator (§20) within 0.5 %
    let mut v = p.clone();
    v.integrator = pgep::params::Integrator::Vehicle;
    let veh = stop(&v).unwrap();
    assert!(
        (veh.e_regen_stop_kj - shaped.e_regen_stop_kj).abs() < 0.005 * shaped.e_regen_stop_kj,
        "vehicle {} vs accurate {}",
        veh.e_regen_stop_kj,
        shaped.e_regen_stop_kj
    );
    // energy balance: kinetic energy at t0 = regeneration + friction + resistance (+ < 2 %)
    let mut s = Simulation::new(&p).unwrap();
    let rec = s
        .run_sampled(p.transition_time_s + shaped.t_stop_s, 1e-3)
        .unwrap();
    let r_w = p.wheel_radius_m;
    let e_res: f64 = rec
        .windows(2)
        .filter(|w| w[0].t >= p.transition_time_s - 1e-9)
        .map(|w| 0.5 * (w[0].t_res * w[0].v + w[1].t_res * w[1].v) / r_w * (w[1].t - w[0].t))
        .sum::<f64>()
        / 1e3;
    let out = shaped.e_regen_stop_kj + shaped.e_friction_stop_kj + e_res;
    assert!(
        (out - shaped.e_kinetic_kj).abs() < 0.02 * shaped.e_kinetic_kj,
        "{out} vs {}",
        shaped.e_kinetic_kj
    );
    // the deficit state: grew through the onset, spent by the end (E_def/τ_r recovery)
    let id = s
        .model()
        .layout
        .deficit
        .expect("blending = 2 has the deficit state");
    let e_end = s.state_vector()[id];
    assert!(e_end.abs() < 0.05 * lost * 1e3, "E_def at rest {e_end} J");
}

/// With the conventional step there is no deficit: the shaping-aware blending is the fixed
/// split (same metrics to the tolerance; the extra state stays 0).
#[test]
fn shaped_blending_without_a_shaper_is_the_fixed_split() {
    let p = Params::compliant();
    let fixed = Simulation::new(&p).unwrap().run_sampled(0.8, 1e-3).unwrap();
    let mut q = p.clone();
    q.blending = Blending::Shaped;
    let mut sim = Simulation::new(&q).unwrap();
    let shaped = sim.run_sampled(0.8, 1e-3).unwrap();
    let id = sim.model().layout.deficit.unwrap();
    assert_eq!(sim.state_vector()[id], 0.0);
    for (f, s) in fixed.iter().zip(&shaped) {
        assert!((f.v - s.v).abs() < 1e-6, "t = {}", f.t);
        assert!((f.t_hyd - s.t_hyd).abs() < 1e-3, "t = {}", f.t);
    }
}

/// Parameter checks: the code range (0..2), the recovery keys' ranges, and the combinations
/// it does not define (its own fill; the driver mode).
#[test]
fn shaped_blending_parameters_are_checked() {
    let mut p = Params::compliant();
    assert!(p.set_from_str("blending", "shaped").is_ok());
    assert_eq!(p.blending, Blending::Shaped);
    assert!(p.validate().is_ok());
    let e = Params::compliant()
        .set_from_str("blending", "3")
        .unwrap_err();
    assert!(e.to_string().contains("blending"), "{e}");
    for (k, v) in [
        ("blend_recovery_time_s", 0.0),
        ("blend_recovery_start_s", -1.0),
    ] {
        let e = p.clone().set_from_str(k, &v.to_string()).unwrap_err();
        assert!(e.to_string().contains(k), "{e}");
        let mut q = p.clone();
        if k == "blend_recovery_time_s" {
            q.blend_recovery_time_s = v;
        } else {
            q.blend_recovery_start_s = v;
        }
        let e = q.validate().unwrap_err().to_string();
        assert!(e.contains(k), "{e}");
    }
    let mut q = p.clone();
    q.hydraulic_fill = true;
    let e = q.validate().unwrap_err().to_string();
    assert!(e.contains("hydraulic_fill"), "{e}");
    let mut q = p.clone();
    q.driver_input = true;
    let e = q.validate().unwrap_err().to_string();
    assert!(e.contains("blending"), "{e}");
}
