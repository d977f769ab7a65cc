//! The discrete switches of a [`Simulation`] at the current point (spec §15.8, §17.1, §17.5,
//! §18.2): the stick/slip modes of the braked DOFs, the step cap, the driver mode's reversals,
//! the shaper's mode changes, and the samples at a segment's end. Shared by the accurate
//! (DOP853) and the fixed-step path.

use super::*;
use crate::metrics::online::GRID_DT;

impl Simulation {
    /// The grid points at the current time (a sample of `dt` with index `k_next`, and the next
    /// online-metric sample, §19): the right-continuous outputs there, evaluated once for both.
    pub(super) fn sample_at_point<F: FnMut(&Outputs)>(
        &mut self,
        dt: Option<f64>,
        k_next: &mut Option<u64>,
        pre: Option<&Outputs>,
        sink: &mut F,
    ) {
        let t = self.t;
        let s_due =
            matches!((dt, *k_next), (Some(d), Some(k)) if grid::at_point(k as f64 * d, t, d));
        let o_due = self
            .online
            .as_deref()
            .is_some_and(|om| grid::at_point(om.next_time(), t, GRID_DT));
        if s_due || o_due {
            let fresh;
            let o = match pre {
                Some(o) => o,
                None => {
                    fresh = self.model.outputs_at(&self.run, self.t, &self.y);
                    &fresh
                }
            };
            if s_due {
                sink(o);
                if let Some(k) = k_next.as_mut() {
                    *k += 1;
                }
            }
            if let (Some(om), true) = (self.online.as_deref_mut(), o_due) {
                om.push(&Sample::from_outputs(
                    o,
                    self.model.db_s,
                    self.model.vehicle.wheel_radius,
                ));
            }
        }
    }

    /// Applies the stick/slip switches of the braked DOFs due at the current point (§17.1):
    /// a slipping DOF whose speed has reached 0 (or the located root `flag`) stops, sticks if
    /// its load does not exceed the capacity and slips in the direction of the load otherwise;
    /// a stuck DOF whose load exceeds the capacity (or `flag`) slips in the load's direction.
    /// Restarts the integrator after a change. Returns whether a mode changed.
    pub(super) fn friction_transitions(&mut self, flag: Option<usize>) -> bool {
        let mut changed = false;
        for _ in 0..4 * N_FRICTION {
            let tb = self.t + 1e-12 * (1.0 + self.t.abs());
            let m = &self.model;
            let speeds = m.friction_speeds(&self.y);
            let mut step = None;
            // the friction quantities of every DOF at this point, evaluated once for all the
            // stuck DOFs (their loads and capacities, §17.1: a braking and a motor command for
            // the model and for the reference each)
            let mut points = None;
            for k in (0..N_FRICTION).filter(|&k| m.friction_watched(k)) {
                let s = self.run.friction.mode[k];
                let flagged = flag == Some(k) && !changed;
                if s != 0 && (f64::from(s) * speeds[k] < 0.0 || flagged) {
                    step = Some((k, true));
                    break;
                }
                if s == 0 {
                    let p = points
                        .get_or_insert_with(|| m.friction_points(&self.run, self.t, tb, &self.y))
                        [k];
                    let g = friction::event_value(0, &p);
                    if g < 0.0 || (flagged && p.load != 0.0) {
                        step = Some((k, false));
                        break;
                    }
                }
            }
            let Some((k, stops)) = step else {
                break;
            };
            if stops {
                // the DOF comes to rest: speed exactly 0, then stick or slip on
                m.friction_hold(&mut self.y, k);
                let p = m.friction_points(&self.run, self.t, tb, &self.y)[k];
                self.run.friction.mode[k] = friction::mode_at_switch(&p);
            } else {
                let p = m.friction_points(&self.run, self.t, tb, &self.y)[k];
                self.run.friction.mode[k] = if p.load > 0.0 { 1 } else { -1 };
            }
            changed = true;
        }
        if changed {
            self.solver.reset();
        }
        changed
    }

    /// The driver mode's reversals (§18.2) at the current point: after an integrate call
    /// (`at_end`) the command there (left limit) becomes the start value of a transition; a
    /// demand on the other side of the band (or the located root, `flagged`), after a jump of
    /// the inputs at a communication point too, re-arms the shaper; the rate limit leaves
    /// tracking where the demand jumped. Restarts the integrator after a change.
    pub(super) fn driver_transitions(&mut self, at_end: bool, flagged: bool) -> bool {
        let (Some(d), Some(mut st)) = (&self.model.driver, self.run.driver) else {
            return false;
        };
        let t = self.t;
        let eps = 1e-12 * (1.0 + t.abs());
        // the demand's right limit; at a segment's end also the command's left limit (the
        // segment just integrated), both from one evaluation where the branches agree
        let dem = if at_end {
            let (cmd_left, dem) =
                self.model
                    .driver_command_limits(&self.run, t, t - eps, t + eps, &self.y);
            st.last_cmd = cmd_left;
            dem
        } else {
            self.model
                .driver_command_at(&self.run, t, t + eps, &self.y)
                .1
        };
        let mut changed = false;
        if st.reversal_value(dem) < 0.0 || flagged && st.side * dem <= REVERSAL_BAND_NM {
            st.rearm(t);
            if let Some(om) = self.online.as_deref_mut() {
                om.start_transition(st.kind, t);
            }
            changed = true;
        }
        if matches!(d.blend, crate::model::driver::Blend::RateLimit) {
            if let (Some(sh), crate::shaper::Shaper::RateLimit(r)) =
                (self.run.shaper.as_mut(), &self.model.shaper)
            {
                let gap = dem - st.last_cmd;
                if sh.mode == crate::shaper::Mode::Tracking && gap.abs() > 1e-9 * (1.0 + dem.abs())
                {
                    // a jump of the demand: the limiter ramps from the torque it had
                    sh.mode = crate::shaper::Mode::Limited;
                    sh.t_anchor = t;
                    sh.torque_anchor = st.last_cmd;
                    sh.dir = gap.signum();
                    let _ = r;
                    changed = true;
                }
            }
        }
        self.run.driver = Some(st);
        if changed {
            self.solver.reset();
        }
        changed
    }

    /// Sets the step cap for the current mesh frequency (§17.5): f_eff = max(f_mesh, f_floor);
    /// max_step = fraction / f_eff when f_eff has left the band around the frequency in force.
    pub(super) fn update_step_cap(&mut self) -> Result<(), SimError> {
        let f = self.model.mesh_frequency_of(&self.y).max(self.f_floor);
        if f > CAP_BAND_HI * self.f_cap || f < CAP_BAND_LO * self.f_cap {
            self.f_cap = f;
            self.solver
                .set_max_step(self.settings.max_step_mesh_fraction / f)?;
        }
        Ok(())
    }

    /// The frequency the step cap is set for (max_step = fraction / f_cap) [Hz] (§17.5).
    pub fn step_cap_frequency(&self) -> f64 {
        self.f_cap
    }

    /// The driver mode's reversal state (§18.2): side, start and kind of the last transition,
    /// their count (`None` without `driver_input`).
    pub fn driver_state(&self) -> Option<crate::model::driver::DriverState> {
        self.run.driver
    }

    /// Stick/slip modes of the braked DOFs (§17.1).
    pub fn friction(&self) -> crate::model::friction::Friction {
        self.run.friction
    }

    /// Applies the shaper mode changes due at the current point: a timed change whose time has
    /// come, or a condition already met (g < 0) on entering a mode. Restarts the integrator
    /// after a change. Returns whether the mode changed.
    pub(super) fn shaper_transitions(&mut self) -> bool {
        let mut changed = false;
        for _ in 0..8 {
            let tb = self.t + 1e-12 * (1.0 + self.t.abs());
            let Some(mut st) = self.run.shaper else {
                break;
            };
            let sig = self.model.shaper_signals(&self.run, self.t, tb, &self.y);
            let sh = &self.model.shaper;
            let mut fired = false;
            if let Some(ts) = sh.next_time_switch(Some(&st)) {
                if ts <= self.t {
                    sh.on_time(&mut st, self.t, &sig);
                    fired = true;
                }
            }
            if !fired {
                let (c, n) = sh.conditions(Some(&st), self.t, self.model.shaper_start());
                if let Some(j) = (0..n).find(|&j| sh.condition_value(Some(&st), c[j], &sig) < 0.0) {
                    sh.on_condition(&mut st, c[j], self.t, &sig);
                    fired = true;
                }
            }
            if !fired {
                break;
            }
            self.run.shaper = Some(st);
            changed = true;
        }
        if changed {
            self.solver.reset();
        }
        changed
    }
}
