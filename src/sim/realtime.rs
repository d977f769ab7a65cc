//! The fixed-step path of [`Simulation`] (spec §20, integrators `realtime` and `vehicle`):
//! classic RK4 ([`crate::solver::rk4`]) on the absolute grid k h, shortened only to land on a
//! breakpoint, a timed shaper switch, a transition kink or the target, so the work of an
//! advance call is at most ⌈H/h⌉ + (breakpoints in it) + 1 steps of 4 right-hand-side
//! evaluations. No event location and no rejection: contact changes are resolved by the step
//! (the dead zone of §4.2 is continuous), and the discrete switches (stick/slip §17.1, shaper
//! conditions §15.8, driver reversals §18.2) are tested at every step's end, as a sampled
//! controller would. Deterministic: the same inputs give the same bits.
//!
//! Work per step besides its 4 evaluations, the same moving or at rest: the stick/slip test
//! (§17.1) evaluates the friction quantities once per pass for all stuck DOFs (at most
//! 4·N_FRICTION passes, one unless a mode changes), the driver reversal test (§18.2) two
//! command evaluations, the shaper test (§15.8) at most 8 passes, one output evaluation per
//! sample of `dt` inside the step, and the flush of the components below [`FLUSH_BELOW`]
//! (O(dim)), which keeps the arithmetic at rest out of the subnormal range. The online
//! metrics (§19) cost no evaluation of their own: a grid sample at a step's end comes from the
//! step's end evaluation (the next step's first stage), and with a step longer than the grid
//! (`vehicle`) the samples inside a step are interpolated between those at its ends
//! ([`Sample::interpolate`], §19.1); one more output evaluation is taken only after a
//! discontinuity (a breakpoint, a switch, the flush).

use super::{grid, SimError, Simulation};
use crate::metrics::online::Sample;
use crate::metrics::online::GRID_DT;
use crate::model::modes;
use crate::model::rhs::Segment;
use crate::model::Outputs;
use crate::params::{Integrator, ParamError, Params};
use crate::solver::rk4::{self, Rk4};
use crate::solver::OdeSystem;

/// Safety factor on the RK4 stability limit of the top mode (§20): the angle-varying mesh
/// stiffness raises the mode above its mean-stiffness value by up to ~10 % (√1.2).
pub const STABILITY_GUARD: f64 = 0.8;

/// The fixed-step integrator's state: the step, the work arrays and the derivative at the
/// current point (valid while nothing discontinuous happened since it was computed).
#[derive(Debug, Clone)]
pub(super) struct FixedStep {
    /// Step h [s].
    pub h: f64,
    rk: Rk4,
    f: Vec<f64>,
    f_valid: bool,
    /// The online-metric sample at the current point (right-continuous), kept from the last
    /// step's end evaluation for the interpolated grid samples of the next step (§19.1);
    /// `None` after anything discontinuous.
    start_sample: Option<Sample>,
}

/// The RK4 stability limit of the model's fastest damped mode (§20) [s]: the smallest
/// [`rk4::stable_step`] over the damped modes of the Jacobian at the MD state (§15.5), with the
/// meshes loaded (backlash closed, §10): a state at rest or with no torque (the teeth in the
/// lash) is replaced by the standard 80 km/h / 50 N·m state of the same parameters, because
/// the mesh modes set the limit whenever the teeth touch.
pub fn stability_limit(p: &Params) -> Result<f64, ParamError> {
    let mut q = p.clone();
    q.driver_input = false;
    if q.md_motor_torque_Nm.abs() < 1.0 || q.initial_speed_kmh < 1.0 {
        q.md_motor_torque_Nm = 50.0;
        q.initial_speed_kmh = 80.0;
    }
    let modes = modes::damped_modes(&q)?;
    Ok(modes
        .iter()
        .map(|m| rk4::stable_step(m.f_hz, m.zeta))
        .fold(f64::INFINITY, f64::min))
}

impl FixedStep {
    /// The fixed step of `p`'s integrator (`None` for `accurate`): `realtime_step_s`, refused
    /// above the guarded stability limit with the limit in the message, or the guarded limit
    /// itself (`vehicle`).
    pub(super) fn from_params(p: &Params, dim: usize) -> Result<Option<Self>, ParamError> {
        let h = match p.integrator {
            Integrator::Accurate => return Ok(None),
            Integrator::Realtime => {
                let limit = STABILITY_GUARD * stability_limit(p)?;
                if p.realtime_step_s > limit {
                    return Err(ParamError::OutOfRange {
                        key: "realtime_step_s".into(),
                        value: format!("{:e} s", p.realtime_step_s),
                        allowed: format!(
                            "<= {limit:.3e} s (0.8 x the RK4 stability limit of the model's top \
                             mode, spec §20)"
                        ),
                    });
                }
                p.realtime_step_s
            }
            Integrator::Vehicle => STABILITY_GUARD * stability_limit(p)?,
        };
        Ok(Some(FixedStep {
            h,
            rk: Rk4::new(dim),
            f: vec![0.0; dim],
            f_valid: false,
            start_sample: None,
        }))
    }

    /// Forgets the cached derivative (after a discontinuity or a state change).
    pub(super) fn invalidate(&mut self) {
        self.f_valid = false;
        self.start_sample = None;
    }

    /// Steps and right-hand-side evaluations so far.
    pub(super) fn counts(&self) -> (u64, u64) {
        (self.rk.steps, self.rk.rhs_evals)
    }
}

/// The first point k h of the step grid more than 1e-6 h after t: robust at any t
/// ([`grid::first_after`]; at t = 256 s and h = 1e-5 s the index t/h is 2.56e7, where an
/// absolute index tolerance such as 1e-9 is below the rounding of t/h and a grid point could
/// fall on or before t).
fn next_grid_point(t: f64, h: f64) -> f64 {
    grid::first_after(t, h, 1e-6 * h) as f64 * h
}

/// Magnitude below which a component of the state or of its derivative is set to zero after
/// each fixed step (SI units of each: rad, rad/s, N·m, J, m, and their rates).
///
/// At rest the vibrations left by a stop decay exponentially; after a few seconds their
/// components pass 1e-308 into the subnormal range, where every operation on them takes a
/// microcode assist (~100 cycles on x86): a step at rest then cost ~5× a moving one (measured
/// in the latency bench, driver mode, 20 s stop-and-go: 0.7 ms instead of 0.15 ms per 1 ms call
/// with the subnormal components, 0.15 ms with them set to 0). Setting a component below
/// 1e-100 to a zero of its sign is a perturbation 90 orders below the absolute tolerance of any
/// state (≥ 1e-10) and below the rounding of every component of physical size, and it keeps
/// products of up to three such components out of the subnormal range. It changes no result
/// where no component has decayed below 1e-100 (every moving run: exact zeros are left as
/// they are); at rest it changes components that were below 1e-100 to 0.
pub const FLUSH_BELOW: f64 = 1e-100;

/// Sets the components of `v` with 0 < |x| < [`FLUSH_BELOW`] to a zero of their sign;
/// whether any changed.
#[inline]
fn flush_tiny(v: &mut [f64]) -> bool {
    // a branch-free scan first (vectorised; nothing to flush on every moving step)
    let tiny = |x: f64| (x.abs() < FLUSH_BELOW) & (x != 0.0);
    if !v.iter().fold(false, |any, &x| any | tiny(x)) {
        return false;
    }
    let mut changed = false;
    for x in v.iter_mut() {
        if x.abs() < FLUSH_BELOW && *x != 0.0 {
            *x = 0.0f64.copysign(*x);
            changed = true;
        }
    }
    changed
}

/// Whether `t` is a point of the grid k·d ([`grid::at_point`]).
#[inline]
fn on_grid(t: f64, d: f64) -> bool {
    let k = grid::first_after(t, d, -grid::point_tol(t, d));
    grid::at_point(k as f64 * d, t, d)
}

impl Simulation {
    /// [`Simulation::advance_sampled`] with the fixed-step integrator.
    pub(super) fn advance_fixed<F: FnMut(&Outputs)>(
        &mut self,
        t_end: f64,
        dt: Option<f64>,
        mut sink: F,
    ) -> Result<(), SimError> {
        let Some(mut fx) = self.fixed.take() else {
            return Ok(());
        };
        let res = self.fixed_loop(&mut fx, t_end, dt, &mut sink);
        self.fixed = Some(fx);
        res
    }

    fn fixed_loop<F: FnMut(&Outputs)>(
        &mut self,
        fx: &mut FixedStep,
        t_end: f64,
        dt: Option<f64>,
        sink: &mut F,
    ) -> Result<(), SimError> {
        let h = fx.h;
        let dim = self.model.layout.dim;
        let mut k_next = dt.map(|d| grid::first_sample_after(self.t, d));
        let mut y1 = [0.0f64; 64];
        let mut f1 = [0.0f64; 64];
        let mut ys = [0.0f64; 64];
        // the outputs at the last step's end (valid while `have_end`), one buffer for the run
        let mut end_buf = Outputs::default();
        // online metrics (§19): a grid sample at the current point not yet taken (t = 0)
        if let Some(om) = self.online.as_deref_mut() {
            om.align(self.t);
            if om.next_time() <= self.t + grid::point_tol(self.t, GRID_DT) {
                Self::online_push(om, &self.model, &self.run, self.t, &self.y);
            }
        }
        // the online samples inside a step longer than the metric grid are interpolated (§19.1)
        let lerp = self.online.is_some() && h > GRID_DT * (1.0 + 1e-9);
        let mut steps = 0u64;
        let mut first = true;
        while self.t < t_end {
            if let Some(budget) = self.step_budget {
                if steps >= budget {
                    return Err(SimError::WorkBudget {
                        steps: budget,
                        t: self.t,
                        target: t_end,
                    });
                }
            }
            // the discrete switches due where the call starts (later: at every step's end)
            if first {
                first = false;
                let changed = self.friction_transitions(None)
                    | self.driver_transitions(false, false)
                    | self.shaper_transitions();
                if changed {
                    fx.invalidate();
                }
            }
            // the step: to the next grid point, shortened to land on a breakpoint, a timed
            // switch, a transition kink or the target
            let t = self.t;
            let grid = next_grid_point(t, h);
            let mut hard = self.next_break(t, t_end);
            if let Some(ts) = self
                .model
                .shaper
                .next_time_switch(self.run.shaper.as_ref())
                .filter(|&ts| ts > t)
            {
                hard = hard.min(ts);
            }
            if let (Some(d), Some(st)) = (&self.model.driver, &self.run.driver) {
                if let Some(tb) = d.breakpoints_after(st, t) {
                    hard = hard.min(tb);
                }
            }
            // a grid point within rounding of the hard end is that end (no micro step)
            let end = if grid < hard - 1e-6 * h { grid } else { hard };
            let run = self.run;
            let seg = Segment {
                model: &self.model,
                run: &run,
                t_branch: 0.5 * (t + end),
                events: false,
            };
            let (db_s, r_w) = (self.model.db_s, self.model.vehicle.wheel_radius);
            if !fx.f_valid {
                if lerp {
                    // one evaluation: the derivative and the start sample (right-continuous:
                    // the segment's branch is the one after t)
                    // (the end buffer is free until this step's end evaluation)
                    self.model.outputs_into(
                        &run,
                        t,
                        seg.t_branch,
                        &self.y,
                        &mut fx.f,
                        &mut end_buf,
                    );
                    fx.start_sample = Some(Sample::from_outputs(&end_buf, db_s, r_w));
                } else {
                    seg.rhs(t, &self.y, &mut fx.f);
                }
                fx.rk.rhs_evals += 1;
            }
            if lerp && fx.start_sample.is_none() {
                self.model.outputs_at_into(&run, t, &self.y, &mut end_buf);
                fx.start_sample = Some(Sample::from_outputs(&end_buf, db_s, r_w));
            }
            fx.rk
                .advance(&seg, t, &self.y, &fx.f, end - t, &mut y1[..dim]);
            // the derivative at the end, with the outputs there where a sample needs them (the
            // same bits as the plain evaluation): the end of the interpolated samples, or the
            // grid sample at the step's end (taken below if nothing discontinuous happens)
            let end_due = self.online.is_some() && on_grid(end, GRID_DT)
                || dt.is_some_and(|d| on_grid(end, d));
            let have_end = lerp || end_due;
            if have_end {
                self.model.outputs_into(
                    &run,
                    end,
                    seg.t_branch,
                    &y1[..dim],
                    &mut f1[..dim],
                    &mut end_buf,
                );
            } else {
                seg.rhs(end, &y1[..dim], &mut f1[..dim]);
            }
            fx.rk.rhs_evals += 1;
            steps += 1;
            if !y1[..dim].iter().all(|v| v.is_finite()) {
                return Err(SimError::BadState(format!(
                    "the fixed-step integrator diverged at t = {end} s (step {h:e} s): take a \
                     smaller realtime_step or the accurate integrator"
                )));
            }
            // (`lerp` implies `have_end`)
            let end_sample = lerp.then(|| Sample::from_outputs(&end_buf, db_s, r_w));
            // the grid points strictly inside the step (the samples of `dt` and those of the
            // online metrics, each evaluated once) from the cubic Hermite interpolant; with a
            // step longer than the metric grid the online samples are interpolated linearly
            // between the samples at the step's ends (§19.1)
            loop {
                let t_s = match (dt, k_next) {
                    (Some(d), Some(k)) => k as f64 * d,
                    _ => f64::INFINITY,
                };
                let t_o = self
                    .online
                    .as_deref()
                    .map_or(f64::INFINITY, |om| om.next_time());
                let tk = t_s.min(t_o);
                if tk >= end || tk > t_end * (1.0 + 1e-15) {
                    break;
                }
                let theta = (tk - t) / (end - t);
                // the interpolated online sample, if this step has both ends (always with
                // `lerp`: both are set above)
                let between = match (&fx.start_sample, &end_sample) {
                    (Some(a), Some(b)) if lerp => Some(Sample::interpolate(a, b, theta, end - t)),
                    _ => None,
                };
                let o = (t_s == tk || between.is_none()).then(|| {
                    rk4::hermite(
                        end - t,
                        theta,
                        &self.y,
                        &fx.f,
                        &y1[..dim],
                        &f1[..dim],
                        &mut ys[..dim],
                    );
                    self.model.outputs_at(&run, tk, &ys[..dim])
                });
                if t_s == tk {
                    if let Some(o) = &o {
                        sink(o);
                    }
                    if let Some(k) = k_next.as_mut() {
                        *k += 1;
                    }
                }
                if t_o == tk {
                    if let Some(om) = self.online.as_deref_mut() {
                        match (between, &o) {
                            (Some(sample), _) => om.push(&sample),
                            (None, Some(o)) => om.push(&Sample::from_outputs(o, db_s, r_w)),
                            (None, None) => {}
                        }
                    }
                }
            }
            self.t = end;
            self.y.copy_from_slice(&y1[..dim]);
            fx.f.copy_from_slice(&f1[..dim]);
            let flushed = flush_tiny(&mut self.y) | flush_tiny(&mut fx.f);
            if let Some(om) = self.online.as_deref_mut() {
                om.flush_tiny(FLUSH_BELOW);
            }
            // the derivative at the end belongs to this segment's branch: at a breakpoint or the
            // target (where the inputs may change) the next segment's formula may differ
            fx.f_valid = end < hard;
            // the discrete switches at the step's end
            let changed = self.friction_transitions(None)
                | self.driver_transitions(true, false)
                | self.shaper_transitions();
            if changed {
                fx.invalidate();
            }
            // the end evaluation is the sample at the new point unless something discontinuous
            // happened there (a breakpoint, a switch) or the flush moved the state
            let continuous = fx.f_valid && !flushed;
            fx.start_sample = if continuous { end_sample } else { None };
            // a grid point at the step's end: right-continuous, evaluated once for both grids
            let pre = (have_end && continuous).then_some(&end_buf);
            self.sample_at_point(dt, &mut k_next, pre, sink);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::next_grid_point;

    /// The next grid point lies after t at every scale (the bug: at t = 256 s a grid point on
    /// t itself made zero-length steps until the work budget ran out).
    #[test]
    fn next_grid_point_is_after_t_at_any_time() {
        let h = 1e-5;
        for t in [0.0, 1e-5, 0.2, 255.99, 256.0, 1000.0, 1369.0, 86400.0, 1e6] {
            let g = next_grid_point(t, h);
            assert!(
                g > t && g - t <= h * (1.0 + 1e-6) + 1e-6 * h,
                "t = {t}: {g}"
            );
        }
        // a grid point just after a time within rounding of the grid is the next one, not t
        let t = 2560.0 * 1e-1;
        assert!(next_grid_point(t, h) - t > 0.5 * h);
    }
}
