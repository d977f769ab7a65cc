//! Physics properties with answers from theory: modal frequencies against the reference
//! (0.1 %), planet modes of multiplicity N − 1 at the closed form, static load sharing for
//! N = 3, 4, 5, energy balance with backlash impacts, determinism and exact stops.

mod core_support;

use core_support::{json, rel};
use pgep::model::modes;
use pgep::model::{Layout, Model};
use pgep::params::{Params, StiffnessModel};
use pgep::sim::{Simulation, SolverSettings};

#[test]
fn natural_frequencies_match_reference_n3_n4_n5() {
    let j = json("modes.json");
    for n in [3u32, 4, 5] {
        let case = &j["cases"][format!("N{n}")];
        let mut p = Params::reference();
        p.n_planets = n;
        let m = Model::new(&p).unwrap();
        assert!(rel(m.j_carrier, case["J_c_eff_kg_m2"].as_f64().unwrap()) < 1e-4);
        let ours = modes::natural_modes(&m);
        let want = case["modes"].as_array().unwrap();
        assert_eq!(ours.len(), want.len(), "N = {n}: {ours:?}");
        for (o, w) in ours.iter().zip(want) {
            let f = w["f_Hz"].as_f64().unwrap();
            assert_eq!(
                o.multiplicity as u64,
                w["multiplicity"].as_u64().unwrap(),
                "N = {n}, f = {f}"
            );
            if f > 1.0 {
                assert!(rel(o.f_hz, f) < 1e-3, "N = {n}: {} vs {f}", o.f_hz);
            } else {
                assert!(o.f_hz < 1e-2, "rigid mode {}", o.f_hz);
            }
            if w["type"] == "planet" {
                assert_eq!(o.kind, "planet");
                assert_eq!(o.multiplicity, n as usize - 1);
                assert!(rel(o.f_hz, modes::planet_mode_closed_form(&m)) < 1e-9);
                // planet modes: the planet amplitudes sum to zero
                let s: f64 = (0..n as usize).map(|i| o.shape[3 + i]).sum();
                let mx = (0..n as usize)
                    .map(|i| o.shape[3 + i].abs())
                    .fold(0.0, f64::max);
                assert!(s.abs() < 1e-6 * mx);
            }
        }
    }
}

/// Static load (§5) for N = 3, 4, 5 against modes.json: F = T_m/(N r_bs), T_sh/T_m = 1 + z_r/z_s,
/// ring rotation on the brake, deflections beyond backlash.
#[test]
fn static_load_matches_reference() {
    let j = json("modes.json");
    for n in [3u32, 4, 5] {
        let s = &j["cases"][format!("N{n}")]["static_T_m_50"];
        let mut p = Params::reference();
        p.n_planets = n;
        p.mesh_stiffness_model = StiffnessModel::None;
        let m = Model::new(&p).unwrap();
        let f = 50.0 / (n as f64 * m.r_bs);
        assert!(rel(f, s["F_sun_mesh_per_planet_N"].as_f64().unwrap()) < 1e-6);
        assert!(
            rel(
                1.0 + m.rho,
                s["shaft_torque_ratio_T_sh_over_T_m"].as_f64().unwrap()
            ) < 1e-12
        );
        let phi_r = -m.r_br * n as f64 * f / m.k_b1;
        assert!(rel(phi_r, s["ring_rotation_phi_r_rad"].as_f64().unwrap()) < 1e-4);
        assert!(
            rel(
                f / m.k_sp,
                s["mesh_deflection_beyond_backlash_sun_m"].as_f64().unwrap()
            ) < 1e-3
        );
        assert!(
            rel(
                f / m.k_rp,
                s["mesh_deflection_beyond_backlash_ring_m"]
                    .as_f64()
                    .unwrap()
            ) < 1e-3
        );
        assert!(rel(m.db_s, s["half_backlash_m"].as_f64().unwrap()) < 1e-6);
    }
}

/// Energy balance (§10): no damping, constant stiffness, no external load; velocity kicks open
/// the backlash so the run contains many impacts. max |E − E0| / E0 ≤ 1e-6.
#[test]
fn energy_is_conserved_through_backlash_impacts() {
    let mut p = Params::reference();
    p.mesh_stiffness_model = StiffnessModel::None;
    p.mesh_damping_ratio = 0.0;
    p.brake_B1_damping_ratio = 0.0;
    p.output_shaft_damping_Nms_per_rad = 0.0;
    p.md_motor_torque_Nm = 0.0;
    p.braking_severity_final = 0.0;
    p.rolling_resistance_coeff = 0.0;
    p.drag_coefficient = 0.0;
    p.transition_time_s = 10.0;
    let mut sim = Simulation::with_settings(&p, SolverSettings::with_rtol(&p, 1e-10)).unwrap();
    let m = sim.model().clone();
    let l = m.layout;
    let mut y = vec![0.0; l.dim];
    // mesh pre-compression and velocity kicks on sun and planets
    y[Layout::ES] = 1.2 * m.db_s / m.r_bs;
    for i in 0..l.n {
        y[l.rate(Layout::EP + i)] = 1.5 * (i as f64 + 1.0) * if i % 2 == 0 { 1.0 } else { -1.0 };
    }
    y[l.rate(Layout::ES)] = 0.8;
    y[l.rate(Layout::PR)] = -0.3;
    sim.set_state_vector(&y).unwrap();
    let e0 = m.energy(&y);
    let mut worst: f64 = 0.0;
    let mut impacts = 0usize;
    let mut last_contact = true;
    let mut t = 0.0;
    while t < 0.02 - 1e-12 {
        t += 1e-4;
        sim.advance_to(t).unwrap();
        let e = m.energy(sim.state_vector());
        worst = worst.max((e - e0).abs() / e0);
        let o = sim.outputs();
        let contact = o.delta_s[0].abs() > m.db_s;
        if contact && !last_contact {
            impacts += 1;
        }
        last_contact = contact;
    }
    assert!(
        impacts >= 2,
        "the kicks must open and close the backlash ({impacts} impacts)"
    );
    assert!(worst <= 1e-6, "energy error {worst:e}");
}

/// Same inputs → same bits; stopping at arbitrary times does not change the answer beyond
/// the integrator tolerance; save/restore continues bit-identically.
#[test]
fn deterministic_exact_stops_and_restore() {
    let p = Params::reference();
    let mut a = Simulation::new(&p).unwrap();
    let mut b = Simulation::new(&p).unwrap();
    a.advance_to(0.123456789).unwrap();
    b.advance_to(0.123456789).unwrap();
    assert_eq!(a.time(), 0.123456789);
    assert_eq!(a.state_vector(), b.state_vector());
    let snap = a.save_state();
    a.advance_to(0.21).unwrap();
    let ya = a.state_vector().to_vec();
    b.restore_state(&snap).unwrap();
    b.advance_to(0.21).unwrap();
    assert_eq!(ya, b.state_vector());
    // many small stops vs one: same to integrator tolerance (before the first impact)
    let mut c = Simulation::new(&p).unwrap();
    let mut t = 0.0;
    while t < 0.2049 {
        t = (t + 1e-3f64).min(0.205);
        c.advance_to(t).unwrap();
    }
    let mut d = Simulation::new(&p).unwrap();
    d.advance_to(0.205).unwrap();
    let (oc, od) = (c.outputs(), d.outputs());
    assert!((oc.v - od.v).abs() < 1e-7 * od.v.abs());
    assert!(
        (oc.delta_s[0] - od.delta_s[0]).abs() < 1e-3 * d.model().db_s,
        "{} {}",
        oc.delta_s[0],
        od.delta_s[0]
    );
    assert!((oc.t_m - od.t_m).abs() < 1e-9);
}

#[test]
fn invalid_parameters_are_refused_with_the_key() {
    let mut p = Params::reference();
    for (k, v) in [
        ("n_planets", "0"),
        ("n_planets", "9"),
        ("backlash_normal_total_mm", "-1"),
        ("brake_B1_stiffness_Nm_per_rad", "0"),
        ("carrier_inertia_kg_m2", "-1"),
        ("wheel_radius_m", "nan"),
        ("mesh_damping_ratio", "inf"),
    ] {
        let e = p.set_from_str(k, v).unwrap_err().to_string();
        assert!(e.contains(k), "{k}={v}: {e}");
    }
    let mut bad = Params::reference();
    bad.vehicle_mass_kg = f64::NAN;
    let e = Simulation::new(&bad).err().unwrap().to_string();
    assert!(e.contains("vehicle_mass_kg"), "{e}");
}
