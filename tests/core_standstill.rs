//! Standstill, low speed and launch (spec §17): the friction brakes and the rolling resistance
//! hold the car at rest exactly (stick/slip), the regenerative torque fades out at low speed
//! with the hydraulic brake taking over, launch from rest, and the cost of low-speed running.

use pgep::params::Params;
use pgep::sim::Simulation;

use pgep::model::friction::{BODY, REFERENCE, WHEEL};
use pgep::params::StiffnessModel;

/// Runs `sim` in 1 ms steps to `t_end`, calling `check` after each.
fn walk(sim: &mut Simulation, t_end: f64, mut check: impl FnMut(&Simulation)) {
    let mut k = (sim.time() / 1e-3).round() as u64;
    while sim.time() < t_end - 1e-12 {
        k += 1;
        sim.advance_to((k as f64 * 1e-3).min(t_end)).unwrap();
        check(sim);
    }
}

/// Braked DOFs with a stick/slip state in this model.
fn watched(sim: &Simulation) -> Vec<usize> {
    [WHEEL, BODY, REFERENCE]
        .into_iter()
        .filter(|&k| sim.model().friction_watched(k))
        .collect()
}

/// Every stuck DOF holds with a torque within its capacity (the commanded hydraulic torque +
/// rolling resistance), §17.1 Eq. 17.2.
fn assert_hold_within_capacity(sim: &Simulation) {
    let o = sim.outputs();
    let fr = sim.friction();
    for k in watched(sim) {
        if fr.mode[k] == 0 {
            let p = o.friction[k];
            assert!(
                p.torque.abs() <= p.capacity * (1.0 + 1e-12),
                "t = {}: DOF {k} holds {} N·m, capacity {} N·m",
                sim.time(),
                p.torque,
                p.capacity
            );
            assert!(
                p.speed.abs() <= 1e-12,
                "t = {}: stuck DOF {k} moves at {}",
                sim.time(),
                p.speed
            );
        }
    }
}

/// §17.1/§17.2: from 7.2 km/h the car brakes to a stop, the motor torque fades out (never
/// negative at or below v_fade,lo = 5 km/h), and the car stays at rest for 5 s: v within
/// 1e-6 m/s of 0, the hold torque within the commanded torque. Rigid set: no reversal at any
/// time.
#[test]
fn brake_to_a_stop_and_stay_there_5_s() {
    for (name, base) in [
        ("rigid", Params::reference()),
        ("compliant", Params::compliant()),
    ] {
        let mut p = base;
        p.initial_speed_kmh = 7.2;
        let mut sim = Simulation::new(&p).unwrap();
        let mut t_stop = None;
        let mut v_min = f64::INFINITY;
        walk(&mut sim, 8.0, |s| {
            let o = s.outputs();
            v_min = v_min.min(o.v);
            assert_hold_within_capacity(s);
            let v_motor = o.w_sun * 0.289 / s.model().i_tot;
            if v_motor * 3.6 <= 5.0 && o.z > 0.0 {
                assert!(o.t_m >= 0.0, "{name} t = {}: T_m = {}", s.time(), o.t_m);
            }
            let all_stuck = watched(s).iter().all(|&k| s.friction().mode[k] == 0);
            if t_stop.is_none() && all_stuck {
                t_stop = Some(s.time());
            }
        });
        let t_stop = t_stop.unwrap_or_else(|| panic!("{name}: the car did not stop"));
        // z = 0.35 from 2 m/s: about 0.6 s of braking after t0 + ramp
        assert!(t_stop < 2.0, "{name}: stopped at {t_stop} s");
        let mut sim2 = Simulation::new(&p).unwrap();
        sim2.advance_to(t_stop).unwrap();
        let rhs0 = sim2.stats().rhs_evals;
        walk(&mut sim2, t_stop + 5.0, |s| {
            let o = s.outputs();
            assert!(o.v.abs() <= 1e-6, "{name} t = {}: v = {}", s.time(), o.v);
            // the braked hub (§15; the rigid set's wheel); the final-drive output behind the
            // half-shafts is not braked and rings out
            assert!(
                o.v_hub.abs() <= 1e-6,
                "{name} t = {}: v_hub = {}",
                s.time(),
                o.v_hub
            );
            assert!(
                o.v_ref.abs() <= 1e-6,
                "{name} t = {}: v_ref = {}",
                s.time(),
                o.v_ref
            );
            assert!(
                o.t_m.abs() <= 1e-9,
                "{name} t = {}: T_m = {}",
                s.time(),
                o.t_m
            );
            assert_hold_within_capacity(s);
        });
        let rhs_hold = sim2.stats().rhs_evals - rhs0;
        if name == "rigid" {
            assert!(v_min >= -1e-9, "{name}: reversal, v_min = {v_min}");
        } else {
            // §17.1 note: the wound-up tyre rocks the body back a little at the stop
            assert!(v_min >= -0.1, "{name}: v_min = {v_min}");
        }
        println!("{name}: stop at {t_stop:.3} s, v_min {v_min:e}, {rhs_hold} RHS for 5 s at rest");
    }
}

/// §17.1 energy balance through a stop: with every internal damper off (mean stiffness), the
/// mechanical energy E changes only by the external work W (motor, friction brakes and
/// rolling resistance): E − W stays E0 through the braking, the stop and 2 s of hold.
#[test]
fn energy_balance_through_a_stop() {
    let mut p = Params::reference();
    p.initial_speed_kmh = 3.6;
    p.mesh_stiffness_model = StiffnessModel::None;
    p.mesh_damping_ratio = 0.0;
    p.brake_B1_damping_ratio = 0.0;
    p.output_shaft_damping_Nms_per_rad = 0.0;
    let mut sim = Simulation::new(&p).unwrap();
    let m = sim.model().clone();
    let l = m.layout;
    let e0 = m.energy(sim.state_vector());
    let mut worst: f64 = 0.0;
    let mut stopped = false;
    walk(&mut sim, 3.0, |s| {
        let y = s.state_vector();
        let bal = m.energy(y) - y[l.work] - e0;
        worst = worst.max(bal.abs() / e0);
        stopped |= s.friction().mode[WHEEL] == 0;
    });
    assert!(stopped, "the car must stop");
    assert!(sim.outputs().v.abs() <= 1e-6);
    assert!(
        worst <= 1e-6,
        "energy balance error {worst:e} (E0 = {e0} J)"
    );
}

/// §17.4: launch from rest (v0 = 0) to 50 km/h under the motor torque, without reversal; the
/// braked DOFs start stuck and slip forwards at once.
#[test]
fn launch_from_rest_to_50_kmh() {
    for (name, base) in [
        ("rigid", Params::reference()),
        ("compliant", Params::compliant()),
    ] {
        let mut p = base;
        p.initial_speed_kmh = 0.0;
        p.md_motor_torque_Nm = 200.0;
        p.transition_time_s = 100.0;
        let mut sim = Simulation::new(&p).unwrap();
        assert_eq!(sim.outputs().v, 0.0);
        let mut v_min = f64::INFINITY;
        let mut t50 = None;
        let mut k = 0u64;
        while t50.is_none() && sim.time() < 6.0 {
            k += 1;
            sim.advance_to(k as f64 * 1e-2).unwrap();
            let o = sim.outputs();
            v_min = v_min.min(o.v);
            if o.v * 3.6 >= 50.0 {
                t50 = Some(sim.time());
            }
        }
        let t50 = t50.unwrap_or_else(|| panic!("{name}: 50 km/h not reached by 6 s"));
        assert!(v_min >= -1e-9, "{name}: v_min = {v_min}");
        assert!(watched(&sim).iter().all(|&k| sim.friction().mode[k] == 1));
        // about 5 m/s² up to the power limit: 50 km/h in about 3 s
        assert!(t50 > 1.5 && t50 < 5.0, "{name}: 50 km/h at {t50} s");
    }
}

/// §17.4 held start: a drive torque the rolling resistance can hold (i_tot T_md < r_w m g f_r)
/// leaves the car at rest exactly, with the holding torque equal to the drive.
#[test]
fn a_small_drive_torque_is_held_at_rest() {
    let mut p = Params::reference();
    p.initial_speed_kmh = 0.0;
    p.md_motor_torque_Nm = 4.0;
    p.transition_time_s = 100.0;
    let mut sim = Simulation::new(&p).unwrap();
    walk(&mut sim, 0.5, |s| {
        assert!(
            s.outputs().v.abs() <= 1e-12,
            "t = {}: {}",
            s.time(),
            s.outputs().v
        );
        assert_hold_within_capacity(s);
    });
    let o = sim.outputs();
    let i_tot = sim.model().i_tot;
    // the hold torque carries the drive i_tot T_md once the train has settled
    assert!(
        (o.friction[REFERENCE].torque.abs() - i_tot * 4.0).abs() < 1e-9,
        "{:?}",
        o.friction[REFERENCE]
    );
}

/// §17.2: the electric share fades linearly between 10 and 5 km/h (motor speed referred to the
/// road) and the hydraulic part rises by the same torque: the total braking torque, i.e. z,
/// still follows the pedal.
#[test]
fn regenerative_fade_hands_over_to_the_hydraulic_brake() {
    let p = Params::reference();
    let sim = Simulation::new(&p).unwrap();
    let m = sim.model();
    let veh = &m.vehicle;
    let omega_s = |v_kmh: f64| v_kmh / 3.6 / veh.wheel_radius * m.i_tot;
    let full = veh.braking(0.6, 0.6, omega_s(20.0), None);
    for (v, lam) in [
        (20.0, 1.0),
        (10.0, 1.0),
        (7.5, 0.5),
        (6.0, 0.2),
        (5.0, 0.0),
        (1.0, 0.0),
        (-1.0, 0.0),
    ] {
        let b = veh.braking(0.6, 0.6, omega_s(v), None);
        assert!(
            (b.t_reg - lam * full.t_reg).abs() < 1e-9,
            "{v} km/h: {} vs {}",
            b.t_reg,
            lam * full.t_reg
        );
        assert!((b.t_hyd + b.electric_wheel - full.t_hyd - full.electric_wheel).abs() < 1e-9);
        assert!((b.z - full.z).abs() == 0.0);
    }
}

/// §17.5: a second at 1 km/h, or at rest, costs no more RHS evaluations than a second at
/// 80 km/h (the default scenario, both parameter sets).
#[test]
fn low_speed_costs_no_more_than_80_kmh() {
    for (name, base) in [
        ("rigid", Params::reference()),
        ("compliant", Params::compliant()),
    ] {
        let cost = |v_kmh: f64, t_md: f64| {
            let mut p = base.clone();
            p.initial_speed_kmh = v_kmh;
            p.md_motor_torque_Nm = t_md;
            let mut sim = Simulation::new(&p).unwrap();
            sim.advance_to(1.0).unwrap();
            sim.stats().rhs_evals
        };
        let c80 = cost(80.0, 50.0);
        let c1 = cost(1.0, 50.0);
        let c0 = cost(0.0, 0.0);
        println!("{name}: RHS per simulated second: 80 km/h {c80}, 1 km/h {c1}, at rest {c0}");
        assert!(c1 <= c80, "{name}: 1 km/h {c1} > 80 km/h {c80}");
        assert!(c0 <= c80, "{name}: at rest {c0} > 80 km/h {c80}");
    }
}

/// §17.1: the stick/slip modes are part of the saved state: a run continued from a snapshot
/// taken while the car stops and is held gives the same bits as the uninterrupted run.
#[test]
fn save_and_restore_through_a_stop_is_bit_identical() {
    for base in [Params::reference(), Params::compliant()] {
        let mut p = base;
        p.initial_speed_kmh = 7.2;
        let mut a = Simulation::new(&p).unwrap();
        a.advance_to(1.0).unwrap();
        let snap = a.save_state();
        a.advance_to(1.5).unwrap();
        assert!(a.friction().mode.contains(&0), "the car is held by 1.5 s");
        let mut b = Simulation::new(&p).unwrap();
        b.restore_state(&snap).unwrap();
        b.advance_to(1.5).unwrap();
        assert_eq!(a.friction(), b.friction());
        let bits = |s: &Simulation| {
            s.state_vector()
                .iter()
                .map(|x| x.to_bits())
                .collect::<Vec<_>>()
        };
        assert_eq!(bits(&a), bits(&b));
        // a snapshot with an invalid mode is refused
        let mut bad = snap.clone();
        bad.friction = Some(pgep::model::friction::Friction { mode: [2, 0, 0] });
        assert!(b.restore_state(&bad).is_err());
    }
}

/// §17.2/§8: in the fade band the analytic jerk includes the rate of the fading electric share
/// (the hydraulic torque rises as the motor slows): it matches the central difference of the
/// acceleration output; a held car has zero jerk.
#[test]
fn jerk_in_the_fade_band_and_at_rest() {
    let mut p = Params::reference();
    p.initial_speed_kmh = 9.0;
    p.mesh_stiffness_model = StiffnessModel::None;
    let mut sim = Simulation::new(&p).unwrap();
    let h = 1e-5;
    let mut checked = 0;
    let mut k = 0u64;
    while sim.time() < 2.0 {
        k += 1;
        let t = k as f64 * 0.05;
        sim.advance_to(t).unwrap();
        let o = sim.outputs();
        let v_kmh = o.w_sun * 0.289 / sim.model().i_tot * 3.6;
        if sim.friction().mode[WHEEL] == 0 {
            assert_eq!(o.jerk, 0.0, "t = {t}: held car with jerk {}", o.jerk);
            continue;
        }
        if !(t > 0.6 && v_kmh > 5.2 && v_kmh < 9.8) {
            continue;
        }
        let s0 = sim.save_state();
        let a = |dt: f64| {
            let mut s = Simulation::new(&p).unwrap();
            s.restore_state(&s0).unwrap();
            s.advance_to(t + dt).unwrap();
            s.outputs().a
        };
        let (a1, a2, a3, a4) = (a(h), a(2.0 * h), a(3.0 * h), a(4.0 * h));
        // one-sided 4-point difference on the right (the state is smooth after t)
        let a0 = o.a;
        let fd = (-25.0 * a0 + 48.0 * a1 - 36.0 * a2 + 16.0 * a3 - 3.0 * a4) / (12.0 * h);
        assert!(
            (fd - o.jerk).abs() < 0.02 * o.jerk.abs().max(1.0),
            "t = {t}, {v_kmh} km/h: jerk {} vs {fd}",
            o.jerk
        );
        checked += 1;
    }
    assert!(checked >= 2, "{checked} points in the fade band");
}
