//! Energy over a whole stop (spec §21.3, `pgep stop`): the standard scenario run from t0 until
//! the car is held at rest, with the regenerated energy over the stop (the headline energy
//! metric of a shaper or a blending strategy), the friction-brake energy beside it, the kinetic
//! energy at t0 they share, the time to rest and the stopping distance. The fixed-window
//! E_regen of §8 counts only [t0, t_end]; without the fill, the regeneration a shaped onset
//! misses there is kinetic energy still in the car, regenerated later in the stop.

use crate::app::table::{Cell, Table};
use crate::model::friction::{BODY, WHEEL};
use crate::params::{Blending, Params, ShaperKind};
use crate::sim::{SimError, Simulation};
use serde::Serialize;

/// The energy and kinematics of one stop (§21.3).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, serde::Deserialize)]
pub struct StopMetrics {
    /// Time from t0 to rest [s].
    pub t_stop_s: f64,
    /// Distance travelled from t0 to rest [m].
    pub distance_m: f64,
    /// Regenerated energy from t0 to rest, ∫ −T_m ω_s dt (net of any drive energy) [kJ].
    pub e_regen_stop_kj: f64,
    /// Friction-brake energy from t0 to rest [kJ].
    pub e_friction_stop_kj: f64,
    /// Kinetic energy of the vehicle at t0, ½ J_eq ω_w² (rigid equivalent inertia) [kJ].
    pub e_kinetic_kj: f64,
}

/// Longest stop followed [s] after t0 (an unreachable rest is an error, not a hang).
pub const MAX_STOP_S: f64 = 120.0;

/// Runs `p`'s scenario from t = 0 to rest (v ≤ 1e-6 m/s with the braked wheel or body held,
/// §17.1) and returns the stop's metrics, from the online energy accumulators on the 1e-5 s grid
/// (§19.6) and the speed at 1 ms.
pub fn stop(p: &Params) -> Result<StopMetrics, SimError> {
    let mut q = p.clone();
    q.online_metrics = true;
    let mut sim = Simulation::new(&q)?;
    let t0 = q.transition_time_s;
    sim.advance_to(t0)?;
    let om = |s: &Simulation| {
        let m = s.online_metrics().expect("online metrics switched on");
        (m.e_regen_total() - m.e_drive_total(), m.e_friction_total())
    };
    let (r0, f0) = om(&sim);
    let v0 = sim.outputs().v;
    let j_eq = sim.model().j_eq;
    let r_w = sim.model().vehicle.wheel_radius;
    let e_kin = 0.5 * j_eq * (v0 / r_w) * (v0 / r_w);
    let (mut distance, mut v_prev, mut k) = (0.0, v0, 0u64);
    loop {
        k += 1;
        let t = t0 + k as f64 * 1e-3;
        sim.advance_to(t)?;
        let o = sim.outputs();
        distance += 0.5 * (v_prev + o.v) * 1e-3;
        v_prev = o.v;
        // the body (compliant set) or the wheel (rigid set) stuck (§17.1)
        let dof = if sim.model().layout.body.is_some() {
            BODY
        } else {
            WHEEL
        };
        let held = sim.friction().mode[dof] == 0;
        if o.v.abs() <= 1e-6 && held {
            let (r1, f1) = om(&sim);
            return Ok(StopMetrics {
                t_stop_s: t - t0,
                distance_m: distance,
                e_regen_stop_kj: (r1 - r0) / 1e3,
                e_friction_stop_kj: (f1 - f0) / 1e3,
                e_kinetic_kj: e_kin / 1e3,
            });
        }
        if t - t0 > MAX_STOP_S {
            return Err(SimError::BadTime {
                target: t,
                current: t,
                reason: format!(
                    "the car is not at rest {MAX_STOP_S} s after t0 (v = {} m/s)",
                    o.v
                ),
            });
        }
    }
}

/// Marker before the generated stop table in README.md.
pub const BEGIN: &str = "<!-- BEGIN STOP -->";
/// Marker after the generated stop table in README.md.
pub const END: &str = "<!-- END STOP -->";

/// The stop table (§21.3) on the compliant set: conventional step and TS-RBM cubic, with the
/// fixed split, series and shaping-aware blending, with and without the actuator dynamics; energies over the
/// whole stop and the change of E_regen,stop against the conventional fixed-split run.
pub fn table() -> Result<String, SimError> {
    let base = Params::compliant();
    let mut rows = Vec::new();
    for (blend, bname) in [
        (Blending::Fixed, "fixed (Ec-BD)"),
        (Blending::Series, "series"),
        (Blending::Shaped, "shaping-aware"),
    ] {
        for actuator in [false, true] {
            for (shaper, sname) in [
                (ShaperKind::Conventional, "conventional step"),
                (ShaperKind::Tsrbm, "TS-RBM cubic"),
            ] {
                let mut p = base.clone();
                p.blending = blend;
                p.brake_actuator = actuator;
                p.shaper = shaper;
                rows.push((bname, actuator, sname, stop(&p)?));
            }
        }
    }
    let reference = rows[0].3.e_regen_stop_kj;
    let mut t = Table::with_headers(&[
        "blending",
        "actuator",
        "shaper",
        "E_regen over the stop [kJ]",
        "change [%]",
        "friction brakes [kJ]",
        "t_stop [s]",
        "distance [m]",
    ]);
    for (b, a, s, m) in &rows {
        let d = 100.0 * (m.e_regen_stop_kj - reference) / reference;
        t.row(vec![
            Cell::text(*b),
            Cell::text(if *a { "yes" } else { "no" }),
            Cell::text(*s),
            Cell::num(m.e_regen_stop_kj, format!("{:.2}", m.e_regen_stop_kj)),
            Cell::num(d, format!("{d:+.2}")),
            Cell::num(m.e_friction_stop_kj, format!("{:.2}", m.e_friction_stop_kj)),
            Cell::num(m.t_stop_s, format!("{:.3}", m.t_stop_s)),
            Cell::num(m.distance_m, format!("{:.2}", m.distance_m)),
        ]);
    }
    Ok(format!(
        "Command: `pgep stop --table` (compliant set, Ec-BD distribution for the fixed split, \
         80 km/h, the standard pedal from t0 = 0.2 s to rest, accurate integrator at rtol 1e-8; \
         kinetic energy at t0 {:.2} kJ). Change of E_regen over the stop vs the conventional \
         step with the fixed split (positive = more energy back).\n\n{}",
        rows[0].3.e_kinetic_kj,
        t.markdown()
    ))
}
