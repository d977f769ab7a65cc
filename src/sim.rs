// ~700 lines: the Simulation type and its accurate (DOP853) advance loop; fixed-step, sampling, switches and snapshots are in sim/.
//! A running simulation: the model, the DOP853 integrator and the state, with exact stops at
//! arbitrary times, breakpoints at the input discontinuities, dense sampling on fixed grids
//! and value-based save/restore. The FMU, the CLI and the optimiser all drive this type.

pub(crate) mod grid;
mod online;
mod realtime;
mod snapshot;
mod switches;
pub use realtime::{stability_limit, FLUSH_BELOW, STABILITY_GUARD};

use crate::metrics::online::{OnlineMetrics, Sample, Triggers, GRID_DT};
use crate::model::driver::TransitionKind;
use crate::model::friction::{self, N_FRICTION};
pub use crate::model::Outputs;
use crate::model::{Layout, Model, RunState, Segment};
use crate::params::{ParamError, Params, ShaperKind};
use crate::shaper::{Condition, DiscreteState};
use crate::solver::{
    ControllerParams, DenseStep, Dop853, OdeSystem, SolverError, SolverOptions, SolverState,
    SolverStats,
};
use serde::{Deserialize, Serialize};
use std::cell::Cell;

/// Integrator settings (spec §1, reference README "Solver").
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SolverSettings {
    /// Relative tolerance.
    pub rtol: f64,
    /// Factor on the TOML's absolute tolerances.
    pub atol_scale: f64,
    /// max_step = fraction / f_mesh.
    pub max_step_mesh_fraction: f64,
    /// Locate backlash contact changes as events (step ends exactly on |δ| = Δb).
    pub locate_events: bool,
    /// The integrator (§20): DOP853 (`accurate`) or RK4 at a fixed step.
    #[serde(default)]
    pub integrator: crate::params::Integrator,
}

impl SolverSettings {
    /// The parameters' solver settings: rtol and atol as in the TOML.
    pub fn from_params(p: &Params) -> Self {
        SolverSettings {
            rtol: p.solver_rtol,
            atol_scale: 1.0,
            max_step_mesh_fraction: p.max_step_mesh_fraction,
            locate_events: true,
            integrator: p.integrator,
        }
    }

    /// Settings with relative tolerance `rtol` and absolute tolerances scaled alike
    /// (atol_scale = rtol / 1e-8, the TOML's pairing), as in the reference tolerance study.
    pub fn with_rtol(p: &Params, rtol: f64) -> Self {
        SolverSettings {
            rtol,
            atol_scale: rtol / 1e-8,
            ..Self::from_params(p)
        }
    }
}

/// Simulation failure.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// Invalid parameters.
    #[error(transparent)]
    Param(#[from] ParamError),
    /// The integrator failed (state kept at the last accepted point).
    #[error("integrator failed: {0}")]
    Solver(#[from] SolverError),
    /// A requested time is not after the current time or not finite.
    #[error("invalid target time {target} (current time {current}): {reason}")]
    BadTime {
        /// Requested time.
        target: f64,
        /// Current time.
        current: f64,
        /// Why it is refused.
        reason: String,
    },
    /// A saved state that does not fit this model.
    #[error("state does not match the model: {0}")]
    BadState(String),
    /// The work budget of one advance call ([`Simulation::set_step_budget`]) ran out before
    /// the target time; the state is kept at the last accepted point `t`.
    #[error("work budget exhausted: {steps} integrator steps (accepted + rejected) used, stopped at t = {t} s before the target {target} s")]
    WorkBudget {
        /// The budget [integrator steps].
        steps: u64,
        /// Time reached [s].
        t: f64,
        /// Target time [s].
        target: f64,
    },
}

/// Value-based snapshot of a simulation (no pointers): enough to continue bit-identically.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimState {
    /// Time [s].
    pub t: f64,
    /// State vector.
    pub y: Vec<f64>,
    /// Integrator memory.
    pub solver: SolverState,
    /// Discrete state of a stateful shaper (src/shaper.rs); `None` = none, or its initial state.
    #[serde(default)]
    pub shaper: Option<DiscreteState>,
    /// Outside inputs in force (src/inputs.rs); default none.
    #[serde(default)]
    pub inputs: crate::inputs::Inputs,
    /// Stick/slip modes of the braked DOFs (§17.1); `None` = every DOF slipping forwards.
    #[serde(default)]
    pub friction: Option<crate::model::friction::Friction>,
    /// Frequency the step cap is set for [Hz] (§17.5); `None` = the initial one.
    #[serde(default)]
    pub step_cap_hz: Option<f64>,
    /// The driver mode's reversal state (§18.2); `None` without `driver_input`.
    #[serde(default)]
    pub driver: Option<crate::model::driver::DriverState>,
    /// Online metrics (§19); `None` = switched off, or a state saved without them (they then
    /// restart at the restored time).
    #[serde(default)]
    pub online: Option<OnlineMetrics>,
}

/// Number of extra event functions of [`Watched`] besides the shaper conditions: one per
/// braked DOF (§17.1), the two edges of the step-cap band (§17.5) and the driver mode's
/// demand reversal (§18.2).
const N_WATCH: usize = N_FRICTION + 3;

/// Index (among the watched functions) of the driver mode's demand reversal (§18.2).
const WATCH_REVERSAL: usize = N_FRICTION + 2;

use crate::model::driver::REVERSAL_BAND_NM;

/// Step-cap band (§17.5): the cap max_step = fraction / f_cap is recomputed when the current
/// f_eff = max(f_mesh, f_floor) leaves [CAP_BAND_LO f_cap, CAP_BAND_HI f_cap].
const CAP_BAND_LO: f64 = 0.5;
/// Upper edge of the step-cap band (§17.5).
const CAP_BAND_HI: f64 = 1.2;

/// A segment plus extra event functions (indices after the segment's own): the stick/slip
/// switches of the braked DOFs (§17.1), the edges of the step-cap band (§17.5) and the
/// conditions of the shaper's current mode, so the integrator ends a step at their roots.
/// A friction switch or a band crossing ends the integrate call at once (`stop`).
struct Watched<'a> {
    seg: Segment<'a>,
    conds: [Condition; 2],
    nc: usize,
    base: usize,
    /// f_cap the step cap is set for [Hz].
    f_cap: f64,
    /// Floor f_floor of the step-cap frequency [Hz].
    f_floor: f64,
    /// Set by the step callback: end the integrate call after this step.
    stop: &'a Cell<bool>,
}

impl Watched<'_> {
    /// Event values of the braked DOFs (§17.1) and of the step-cap band (§17.5) at (t, y).
    fn watch_values(&self, t: f64, y: &[f64], g: &mut [f64]) {
        let m = self.seg.model;
        let run = self.seg.run;
        let modes = &run.friction.mode;
        let speeds = m.friction_speeds(y);
        let points = if (0..N_FRICTION).any(|k| modes[k] == 0 && m.friction_watched(k)) {
            Some(m.friction_points(run, t, self.seg.t_branch, y))
        } else {
            None
        };
        for k in 0..N_FRICTION {
            g[k] = if !m.friction_watched(k) {
                1.0
            } else if modes[k] == 0 {
                points.map_or(1.0, |p| friction::event_value(0, &p[k]))
            } else {
                f64::from(modes[k]) * speeds[k]
            };
        }
        let f = m.mesh_frequency_of(y).max(self.f_floor);
        g[N_FRICTION] = CAP_BAND_HI * self.f_cap - f;
        g[N_FRICTION + 1] = f - CAP_BAND_LO * self.f_cap;
        g[WATCH_REVERSAL] = m.reversal_value(run, t, self.seg.t_branch, y);
    }
}

impl OdeSystem for Watched<'_> {
    fn dim(&self) -> usize {
        self.seg.dim()
    }
    #[inline]
    fn rhs(&self, t: f64, y: &[f64], dydt: &mut [f64]) {
        self.seg.rhs(t, y, dydt)
    }
    fn n_events(&self) -> usize {
        self.base + N_WATCH + self.nc
    }
    fn events(&self, t: f64, y: &[f64], g: &mut [f64]) {
        if self.base > 0 {
            self.seg.events(t, y, &mut g[..self.base]);
        }
        self.watch_values(t, y, &mut g[self.base..self.base + N_WATCH]);
        if self.nc > 0 {
            let m = self.seg.model;
            let run = self.seg.run;
            let s = m.shaper_signals(run, t, self.seg.t_branch, y);
            for j in 0..self.nc {
                g[self.base + N_WATCH + j] =
                    m.shaper
                        .condition_value(run.shaper.as_ref(), self.conds[j], &s);
            }
        }
    }
    fn stop_requested(&self) -> bool {
        self.stop.get()
    }
}

/// A running simulation.
pub struct Simulation {
    model: Model,
    solver: Dop853,
    settings: SolverSettings,
    t: f64,
    y: Vec<f64>,
    breakpoints: Vec<f64>,
    /// Runtime state the model reads: outside inputs, the shaper's discrete state.
    run: RunState,
    /// Largest number of integrator steps one advance call may take (`None`: unbounded).
    step_budget: Option<u64>,
    /// Frequency the step cap is set for, max_step = fraction / f_cap [Hz] (§17.5).
    f_cap: f64,
    /// Floor of the step-cap frequency set by the mesh modes [Hz] (§17.5).
    f_floor: f64,
    /// The fixed-step integrator (§20); `None`: DOP853.
    fixed: Option<realtime::FixedStep>,
    /// Online metrics on the 1e-5 s grid (§19); `None` with `online_metrics = false`.
    online: Option<Box<OnlineMetrics>>,
}

impl Simulation {
    /// New simulation at t = 0 in the quasi-static initial state, with the parameters' solver settings.
    pub fn new(params: &Params) -> Result<Self, SimError> {
        Self::with_settings(params, SolverSettings::from_params(params))
    }

    /// New simulation with explicit solver settings.
    pub fn with_settings(params: &Params, settings: SolverSettings) -> Result<Self, SimError> {
        let model = Model::new(params)?;
        let f_floor = model.step_floor_frequency();
        let f_cap = model.mesh_frequency().max(f_floor);
        let opts = Self::options(&model, &settings, f_cap)?;
        let mut solver = Dop853::new(model.layout.dim, opts)?;
        solver.set_controller(Self::controller())?;
        let y = model.initial_state();
        let breakpoints = model.breakpoints();
        let run = RunState::initial(&model);
        let mut fp = model.params.clone();
        fp.integrator = settings.integrator;
        let fixed = realtime::FixedStep::from_params(&fp, model.layout.dim)?;
        let online = Self::fresh_online(&model);
        Ok(Simulation {
            fixed,
            model,
            solver,
            settings,
            t: 0.0,
            y,
            breakpoints,
            run,
            step_budget: None,
            f_cap,
            f_floor,
            online,
        })
    }

    /// Step-size controller: Hairer's DOP853 controller with Lund stabilisation beta = 0.04
    /// (the DOPRI5 default). The mesh-frequency ringing makes the plain controller oscillate
    /// between growth and rejection; beta = 0.04 cuts RHS evaluations by ~12 % at rtol 1e-8
    /// (measured with `cargo run --release --example core_speed`), results within tolerance.
    fn controller() -> ControllerParams {
        ControllerParams {
            beta: 0.04,
            ..ControllerParams::default()
        }
    }

    /// Solver options; the step cap is max_step = fraction / f_cap (§17.5).
    fn options(model: &Model, s: &SolverSettings, f_cap: f64) -> Result<SolverOptions, SimError> {
        if !(s.rtol.is_finite() && s.rtol > 0.0 && s.atol_scale.is_finite() && s.atol_scale > 0.0) {
            return Err(SimError::Solver(SolverError::InvalidOptions(format!(
                "rtol = {} and atol_scale = {} must be finite and > 0",
                s.rtol, s.atol_scale
            ))));
        }
        Ok(SolverOptions {
            rtol: s.rtol,
            atol: model.atol(s.atol_scale),
            max_step: s.max_step_mesh_fraction / f_cap,
            min_step: 1e-14,
            initial_step: None,
            max_steps_per_call: u64::MAX,
            locate_events: s.locate_events,
            flush_below: realtime::FLUSH_BELOW,
        })
    }

    /// The model.
    pub fn model(&self) -> &Model {
        &self.model
    }
    /// The solver settings.
    pub fn settings(&self) -> &SolverSettings {
        &self.settings
    }
    /// Current time [s].
    pub fn time(&self) -> f64 {
        self.t
    }
    /// Current state vector (layout: [`Layout`]).
    pub fn state_vector(&self) -> &[f64] {
        &self.y
    }
    /// Integrator statistics so far (with the fixed-step integrator: its steps as accepted
    /// steps and its right-hand-side evaluations).
    pub fn stats(&self) -> SolverStats {
        let mut s = self.solver.stats().clone();
        if let Some(fx) = &self.fixed {
            let (steps, rhs) = fx.counts();
            s.accepted += steps;
            s.rhs_evals += rhs;
        }
        s
    }

    /// Switches DOP853's error census on (empty) or off: which state component sets each trial
    /// step's error estimate, and how many steps the step cap sets (a diagnostic; the same
    /// trajectory either way; [`crate::solver::ErrorCensus`]). Not used by the fixed-step
    /// integrators; a tolerance change ([`Simulation::set_tolerance`]) keeps it.
    pub fn set_error_census(&mut self, on: bool) {
        self.solver.set_error_census(on);
    }

    /// DOP853's error census since it was switched on; `None` when off.
    pub fn error_census(&self) -> Option<&crate::solver::ErrorCensus> {
        self.solver.error_census()
    }

    /// The fixed step of the `realtime`/`vehicle` integrator [s] (§20); `None` with DOP853.
    pub fn fixed_step(&self) -> Option<f64> {
        self.fixed.as_ref().map(|f| f.h)
    }

    /// Changes the relative tolerance (absolute tolerances scaled alike) from now on.
    pub fn set_tolerance(&mut self, rtol: f64) -> Result<(), SimError> {
        let s = SolverSettings::with_rtol(&self.model.params, rtol);
        let s = SolverSettings {
            max_step_mesh_fraction: self.settings.max_step_mesh_fraction,
            locate_events: self.settings.locate_events,
            ..s
        };
        let opts = Self::options(&self.model, &s, self.f_cap)?;
        let state = self.solver.save_state();
        let census = self.solver.error_census().cloned();
        self.solver = Dop853::new(self.model.layout.dim, opts)?;
        self.solver.set_controller(Self::controller())?;
        self.solver.restore_state(&state)?;
        if let Some(c) = census {
            self.solver.resume_error_census(c);
        }
        self.settings = s;
        Ok(())
    }

    fn next_break(&self, t: f64, t_end: f64) -> f64 {
        self.breakpoints
            .iter()
            .copied()
            .find(|&b| b > t)
            .map_or(t_end, |b| b.min(t_end))
    }

    fn check_target(&self, t_end: f64) -> Result<(), SimError> {
        if !t_end.is_finite() || t_end < self.t {
            return Err(SimError::BadTime {
                target: t_end,
                current: self.t,
                reason: "must be finite and not before the current time".into(),
            });
        }
        Ok(())
    }

    /// Bounds the work of every later advance call ([`Simulation::advance_to`],
    /// [`Simulation::advance_sampled`], [`Simulation::run_sampled`]) to `budget` integrator
    /// steps (accepted + rejected; `None`: unbounded, the default). A call that needs more ends
    /// with [`SimError::WorkBudget`] at its last accepted point, from which a later call can
    /// continue: the work of one call is bounded whatever the target time or the dynamics.
    pub fn set_step_budget(&mut self, budget: Option<u64>) -> Result<(), SimError> {
        if budget == Some(0) {
            return Err(SimError::Solver(SolverError::InvalidOptions(
                "the step budget must be >= 1".into(),
            )));
        }
        if let Some(b) = budget {
            self.solver.set_max_steps_per_call(b)?;
        } else {
            self.solver.set_max_steps_per_call(u64::MAX)?;
        }
        self.step_budget = budget;
        Ok(())
    }

    /// The work budget per advance call ([`Simulation::set_step_budget`]).
    pub fn step_budget(&self) -> Option<u64> {
        self.step_budget
    }

    /// Integrator steps taken so far (accepted + rejected).
    fn steps_taken(&self) -> u64 {
        let st = self.solver.stats();
        st.accepted + st.rejected
    }

    /// Advances to exactly `t_end`, stopping and restarting the integrator at every breakpoint.
    /// On error the state stays at the last accepted step.
    pub fn advance_to(&mut self, t_end: f64) -> Result<(), SimError> {
        self.advance_sampled(t_end, None, |_| {})
    }

    /// Advances to `t_end` and calls `sink` with the outputs at every multiple of `dt` in
    /// (t, t_end] (dense output; a sample at a breakpoint is right-continuous). With `dt` =
    /// `None` no samples are produced.
    pub fn advance_sampled<F: FnMut(&Outputs)>(
        &mut self,
        t_end: f64,
        dt: Option<f64>,
        mut sink: F,
    ) -> Result<(), SimError> {
        self.check_target(t_end)?;
        if let Some(d) = dt {
            if !(d.is_finite() && d > 0.0) {
                return Err(SimError::BadTime {
                    target: t_end,
                    current: self.t,
                    reason: format!("sample interval {d} must be finite and > 0"),
                });
            }
        }
        if self.fixed.is_some() {
            return self.advance_fixed(t_end, dt, sink);
        }
        // next grid index after the current time (a point at it was taken)
        let mut k_next = dt.map(|d| grid::first_sample_after(self.t, d));
        // online metrics (§19): a grid sample at the current point not yet taken (t = 0)
        if let Some(om) = self.online.as_deref_mut() {
            om.align(self.t);
            if om.next_time() <= self.t + grid::point_tol(self.t, GRID_DT) {
                Self::online_push(om, &self.model, &self.run, self.t, &self.y);
            }
        }
        let steps0 = self.steps_taken();
        while self.t < t_end {
            if let Some(budget) = self.step_budget {
                let used = self.steps_taken() - steps0;
                if used >= budget {
                    return Err(SimError::WorkBudget {
                        steps: budget,
                        t: self.t,
                        target: t_end,
                    });
                }
                self.solver.set_max_steps_per_call(budget - used)?;
            }
            // stick/slip modes violated at the current point (§17.1), the step cap (§17.5),
            // shaper mode changes due (timed, or conditions already met)
            self.friction_transitions(None);
            self.update_step_cap()?;
            self.driver_transitions(false, false);
            self.shaper_transitions();
            let brk = self.next_break(self.t, t_end);
            let shaper_time = self
                .model
                .shaper
                .next_time_switch(self.run.shaper.as_ref())
                .filter(|&ts| ts > self.t);
            // the kinks of a re-armed transition (§18.2) are breakpoints too
            let driver_time = match (&self.model.driver, &self.run.driver) {
                (Some(d), Some(st)) => d.breakpoints_after(st, self.t),
                _ => None,
            };
            let shaper_time = match (shaper_time, driver_time) {
                (Some(a), Some(b)) => Some(a.min(b)),
                (a, b) => a.or(b),
            };
            let hard_end = shaper_time.map_or(brk, |ts| ts.min(brk));
            // while the shaper watches conditions of the state: one step per call, so that the
            // step that ends at a condition's root is the last one taken in the old mode
            let (conds, nc) = self.model.shaper.conditions(
                self.run.shaper.as_ref(),
                self.t,
                self.model.shaper_start(),
            );
            let mut seg_end = hard_end;
            if nc > 0 {
                let h = self.solver.next_step();
                let h = if h > 0.0 {
                    h
                } else {
                    self.solver.options().max_step
                };
                if self.t + h < seg_end {
                    seg_end = self.t + h;
                }
            }
            let t_branch = 0.5 * (self.t + seg_end);
            let run = self.run;
            let seg = Segment {
                model: &self.model,
                run: &run,
                t_branch,
                events: self.settings.locate_events,
            };
            let model = &self.model;
            let mut ybuf = [0.0f64; 64];
            // one outputs buffer for every grid sample of the call (no ~0.5 kB move per sample)
            let mut obuf = Outputs::default();
            let dim = model.layout.dim;
            let mut t = self.t;
            // the first accepted step end at which a condition fires: (t, y, condition index)
            let mut switch: Option<(f64, Vec<f64>, usize)> = None;
            let base = if self.settings.locate_events {
                seg.n_events()
            } else {
                0
            };
            let stop = Cell::new(false);
            let w = Watched {
                seg,
                conds,
                nc,
                base,
                f_cap: self.f_cap,
                f_floor: self.f_floor,
                stop: &stop,
            };
            let watch = &w;
            let locate = self.settings.locate_events;
            // a stick/slip switch or a step-cap band crossing at a step end: its index
            let mut watch_flag: Option<usize> = None;
            let mut online = self.online.as_deref_mut();
            let mut on_step = |dense: &DenseStep| {
                if switch.is_some() {
                    return;
                }
                // the grid points in the step: the samples of `dt` and those of the online
                // metrics (§19), in time order; a point of both grids is evaluated once
                loop {
                    // strictly inside the step, or at its end if that is not a breakpoint end
                    let due = |tk: f64| {
                        (tk < dense.t_new() || (tk <= dense.t_new() && dense.t_new() < seg_end))
                            && tk <= t_end * (1.0 + 1e-15)
                    };
                    let t_s = match (dt, k_next.as_ref()) {
                        (Some(d), Some(k)) => Some(*k as f64 * d).filter(|&tk| due(tk)),
                        _ => None,
                    };
                    let t_o = online
                        .as_deref()
                        .map(|om| om.next_time())
                        .filter(|&tk| due(tk));
                    let tk = match (t_s, t_o) {
                        (None, None) => break,
                        (Some(a), None) => a,
                        (None, Some(b)) => b,
                        (Some(a), Some(b)) => a.min(b),
                    };
                    dense.eval(tk, &mut ybuf[..dim]);
                    model.outputs_at_into(&run, tk, &ybuf[..dim], &mut obuf);
                    let o = &obuf;
                    if t_s == Some(tk) {
                        sink(o);
                        if let Some(k) = k_next.as_mut() {
                            *k += 1;
                        }
                    }
                    if let (Some(om), true) = (online.as_deref_mut(), t_o == Some(tk)) {
                        om.push(&Sample::from_outputs(
                            o,
                            model.db_s,
                            model.vehicle.wheel_radius,
                        ));
                    }
                }
                // the comfort filter at rest decays towards the subnormal range, as the state
                // does (the solver flushes that one, `flush_below`)
                if let Some(om) = online.as_deref_mut() {
                    om.flush_tiny(realtime::FLUSH_BELOW);
                }
                if nc > 0 {
                    let sig = model.shaper_signals(&run, dense.t_new(), t_branch, dense.y_new());
                    for (j, c) in conds.iter().enumerate().take(nc) {
                        let g = model.shaper.condition_value(run.shaper.as_ref(), *c, &sig);
                        if g <= 0.0 || dense.event() == Some(base + N_WATCH + j) {
                            switch = Some((dense.t_new(), dense.y_new().to_vec(), j));
                            break;
                        }
                    }
                }
                if switch.is_none() {
                    // a located root of a watched function ends the call (§17.1, §17.5); without
                    // event location, a watched function below 0 at the step end
                    match dense.event() {
                        Some(e) if e >= base && e < base + N_WATCH => {
                            watch_flag = Some(e - base);
                            watch.stop.set(true);
                        }
                        _ if !locate => {
                            let mut g = [0.0; N_WATCH];
                            watch.watch_values(dense.t_new(), dense.y_new(), &mut g);
                            if let Some(k) = g.iter().position(|&v| v < 0.0) {
                                watch_flag = Some(k);
                                watch.stop.set(true);
                            }
                        }
                        _ => {}
                    }
                }
            };
            let res = self
                .solver
                .integrate(watch, &mut t, &mut self.y, seg_end, &mut on_step);
            if let Some((ts, ys, j)) = switch {
                // mode change at the located condition: continue from there as at a breakpoint
                // (the steps taken past it in the old mode are discarded)
                self.t = ts;
                self.y.copy_from_slice(&ys);
                let sig =
                    self.model
                        .shaper_signals(&self.run, ts, ts + 1e-12 * (1.0 + ts), &self.y);
                if let Some(st) = self.run.shaper.as_mut() {
                    self.model.shaper.on_condition(st, conds[j], ts, &sig);
                }
                self.solver.reset();
            } else {
                self.t = t;
                if let (Err(SolverError::TooManySteps { .. }), Some(budget)) =
                    (&res, self.step_budget)
                {
                    return Err(SimError::WorkBudget {
                        steps: budget,
                        t: self.t,
                        target: t_end,
                    });
                }
                res?;
                let at_break = self.t >= hard_end
                    && (hard_end < t_end
                        || self.breakpoints.contains(&self.t)
                        || shaper_time == Some(self.t));
                if at_break {
                    // input discontinuity: forget step-size history and the FSAL derivative
                    self.solver.reset();
                }
                if let Some(k) = watch_flag {
                    if k < N_FRICTION {
                        self.friction_transitions(Some(k));
                    }
                }
            }
            // the command at the segment's end is a transition's start value (§18.2)
            self.driver_transitions(true, watch_flag == Some(WATCH_REVERSAL));
            self.shaper_transitions();
            // a sample exactly at the segment end (breakpoint or t_end): right-continuous value
            self.sample_at_point(dt, &mut k_next, None, &mut sink);
        }
        Ok(())
    }

    /// Outputs at the current time (right-continuous at breakpoints).
    pub fn outputs(&self) -> Outputs {
        self.model.outputs_at(&self.run, self.t, &self.y)
    }

    /// Step of the output-rate difference [s]: far below the shortest mesh period (≈ 85 µs)
    /// and far above the round-off of the outputs.
    pub const OUTPUT_RATE_STEP: f64 = 1e-7;

    /// Output samples for the right-sided time derivative of any output at the current point:
    /// the outputs at t, t + ε and t + 2ε on the tangent y + τ ẏ (ε = [`Self::OUTPUT_RATE_STEP`]);
    /// ẋ ≈ (−3 x₀ + 4 x₁ − x₂)/(2ε), second order, right-continuous at breakpoints.
    pub fn output_rate_samples(&self) -> [Outputs; 3] {
        let m = &self.model;
        let dim = m.layout.dim;
        let mut dy = vec![0.0; dim];
        let mut it = Outputs::default();
        let t = self.t;
        let t_branch = t + 1e-12 * (1.0 + t.abs());
        m.eval::<false>(&self.run, t, t_branch, &self.y, &mut dy, &mut it);
        let eps = Self::OUTPUT_RATE_STEP;
        let at = |k: f64| {
            let y: Vec<f64> = self
                .y
                .iter()
                .zip(&dy)
                .map(|(y, d)| y + k * eps * d)
                .collect();
            m.outputs_at(&self.run, t + k * eps, &y)
        };
        [self.outputs(), at(1.0), at(2.0)]
    }

    /// Runs from the current time to `t_end` sampling every `dt`, including the current
    /// point; returns the samples.
    pub fn run_sampled(&mut self, t_end: f64, dt: f64) -> Result<Vec<Outputs>, SimError> {
        let mut rec = Vec::with_capacity(((t_end - self.t) / dt) as usize + 2);
        rec.push(self.outputs());
        self.advance_sampled(t_end, Some(dt), |o| rec.push(*o))?;
        Ok(rec)
    }
}
