//! A running simulation: the model, the DOP853 integrator and the state, with exact stops at
//! arbitrary times, breakpoints at the input discontinuities, dense sampling on fixed grids
//! and value-based save/restore. The FMU, the CLI and the optimiser all drive this type.

use crate::model::{Internals, Layout, Model, MAX_PLANETS};
use crate::params::{ParamError, Params};
use crate::solver::{Dop853, SolverError, SolverOptions, SolverState, SolverStats};
use serde::{Deserialize, Serialize};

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
}

impl SolverSettings {
    /// The parameters' solver settings: rtol and atol as in the TOML.
    pub fn from_params(p: &Params) -> Self {
        SolverSettings {
            rtol: p.solver_rtol,
            atol_scale: 1.0,
            max_step_mesh_fraction: p.max_step_mesh_fraction,
            locate_events: true,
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
}

/// One output sample (spec §8, §15.4, reference README columns). SI units.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Outputs {
    /// Time t [s].
    pub t: f64,
    /// Vehicle (body) speed v [m/s].
    pub v: f64,
    /// Vehicle acceleration a [m/s²].
    pub a: f64,
    /// Analytic jerk [m/s³] (§8, §15.4).
    pub jerk: f64,
    /// Planet-mean ring–planet LOA acceleration a_rp [m/s²] (§8).
    pub a_rp: f64,
    /// Per-planet RMS √(mean_n δ̈_rn²) [m/s²] (§8).
    pub a_rp_planet_rms: f64,
    /// Applied motor torque T_m [N·m].
    pub t_m: f64,
    /// Regenerative command T_reg [N·m].
    pub t_reg: f64,
    /// Total hydraulic torque at the wheels [N·m].
    pub t_hyd: f64,
    /// Driving resistance [N·m].
    pub t_res: f64,
    /// Output-shaft torque T_sh [N·m].
    pub t_sh: f64,
    /// Braking severity z [-].
    pub z: f64,
    /// Absolute sun, carrier, ring speeds [rad/s].
    pub w_sun: f64,
    /// Carrier speed [rad/s].
    pub w_carrier: f64,
    /// Ring speed [rad/s].
    pub w_ring: f64,
    /// Rigid-reference speed v_ref [m/s] (§8).
    pub v_ref: f64,
    /// Final-drive output speed r_w φ̇_w [m/s] (= v without compliance).
    pub v_fd: f64,
    /// Hub speed [m/s] (= v without compliance).
    pub v_hub: f64,
    /// Half-shaft torque [N·m] (§15; 0 without compliance).
    pub t_hs: f64,
    /// Tyre force F_x [N] (§15; 0 without compliance).
    pub f_x: f64,
    /// Number of planets.
    pub n: usize,
    /// Sun-mesh deflections δ_sn [m].
    pub delta_s: [f64; MAX_PLANETS],
    /// Ring-mesh deflections δ_rn [m].
    pub delta_r: [f64; MAX_PLANETS],
    /// Sun-mesh forces [N].
    pub f_s: [f64; MAX_PLANETS],
    /// Ring-mesh forces [N].
    pub f_r: [f64; MAX_PLANETS],
    /// External work W [J].
    pub work: f64,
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
}

/// A running simulation.
pub struct Simulation {
    model: Model,
    solver: Dop853,
    settings: SolverSettings,
    t: f64,
    y: Vec<f64>,
    breakpoints: Vec<f64>,
}

impl Simulation {
    /// New simulation at t = 0 in the quasi-static initial state, with the parameters' solver settings.
    pub fn new(params: &Params) -> Result<Self, SimError> {
        Self::with_settings(params, SolverSettings::from_params(params))
    }

    /// New simulation with explicit solver settings.
    pub fn with_settings(params: &Params, settings: SolverSettings) -> Result<Self, SimError> {
        let model = Model::new(params)?;
        let opts = Self::options(&model, &settings)?;
        let solver = Dop853::new(model.layout.dim, opts)?;
        let y = model.initial_state();
        let breakpoints = model.breakpoints();
        Ok(Simulation {
            model,
            solver,
            settings,
            t: 0.0,
            y,
            breakpoints,
        })
    }

    fn options(model: &Model, s: &SolverSettings) -> Result<SolverOptions, SimError> {
        if !(s.rtol.is_finite() && s.rtol > 0.0 && s.atol_scale.is_finite() && s.atol_scale > 0.0) {
            return Err(SimError::Solver(SolverError::InvalidOptions(format!(
                "rtol = {} and atol_scale = {} must be finite and > 0",
                s.rtol, s.atol_scale
            ))));
        }
        let f_mesh = model.mesh_frequency().max(1.0);
        Ok(SolverOptions {
            rtol: s.rtol,
            atol: model.atol(s.atol_scale),
            max_step: s.max_step_mesh_fraction / f_mesh,
            min_step: 1e-14,
            initial_step: None,
            max_steps_per_call: u64::MAX,
            locate_events: s.locate_events,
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
    /// Integrator statistics so far.
    pub fn stats(&self) -> SolverStats {
        self.solver.stats().clone()
    }

    /// Changes the relative tolerance (absolute tolerances scaled alike) from now on.
    pub fn set_tolerance(&mut self, rtol: f64) -> Result<(), SimError> {
        let s = SolverSettings::with_rtol(&self.model.params, rtol);
        let s = SolverSettings {
            max_step_mesh_fraction: self.settings.max_step_mesh_fraction,
            locate_events: self.settings.locate_events,
            ..s
        };
        let opts = Self::options(&self.model, &s)?;
        let state = self.solver.save_state();
        self.solver = Dop853::new(self.model.layout.dim, opts)?;
        self.solver.restore_state(&state)?;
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

    /// Advances to exactly `t_end`, stopping and restarting the integrator at every breakpoint.
    /// On error the state stays at the last accepted step.
    pub fn advance_to(&mut self, t_end: f64) -> Result<(), SimError> {
        self.advance_sampled(t_end, None, |_| {})
    }

    /// Advances to `t_end` and calls `sink` with the outputs at every multiple of `dt` in
    /// (t, t_end] (dense output; a sample at a breakpoint is right-continuous). With `dt` =
    /// `None` no samples are produced.
    pub fn advance_sampled<F: FnMut(&Outputs)>(&mut self, t_end: f64, dt: Option<f64>, mut sink: F) -> Result<(), SimError> {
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
        // next grid index strictly after the current time
        let mut k_next = dt.map(|d| (self.t / d + 1e-9).floor() as u64 + 1);
        while self.t < t_end {
            let seg_end = self.next_break(self.t, t_end);
            let t_branch = 0.5 * (self.t + seg_end);
            let seg = crate::model::Segment {
                model: &self.model,
                t_branch,
                events: self.settings.locate_events,
            };
            let model = &self.model;
            let mut ybuf = [0.0f64; 64];
            let dim = model.layout.dim;
            let mut t = self.t;
            let res = self.solver.integrate(&seg, &mut t, &mut self.y, seg_end, |dense| {
                if let (Some(d), Some(k)) = (dt, k_next.as_mut()) {
                    loop {
                        let tk = *k as f64 * d;
                        // samples strictly inside the step, or at its end if that is not a breakpoint end
                        let inside = tk < dense.t_new() || (tk <= dense.t_new() && dense.t_new() < seg_end);
                        if !inside || tk > t_end * (1.0 + 1e-15) {
                            break;
                        }
                        dense.eval(tk, &mut ybuf[..dim]);
                        sink(&model.outputs_at(tk, &ybuf[..dim]));
                        *k += 1;
                    }
                }
            });
            self.t = t;
            res?;
            if self.t >= seg_end && seg_end < t_end || self.breakpoints.contains(&self.t) {
                // input discontinuity: forget step-size history and the FSAL derivative
                self.solver.reset();
            }
            // a sample exactly at the segment end (breakpoint or t_end): right-continuous value
            if let (Some(d), Some(k)) = (dt, k_next.as_mut()) {
                let tk = *k as f64 * d;
                if (tk - self.t).abs() <= 1e-12 * (1.0 + self.t) {
                    sink(&self.model.outputs_at(self.t, &self.y));
                    *k += 1;
                }
            }
        }
        Ok(())
    }

    /// Outputs at the current time (right-continuous at breakpoints).
    pub fn outputs(&self) -> Outputs {
        self.model.outputs_at(self.t, &self.y)
    }

    /// Runs from the current time to `t_end` sampling every `dt`, including the current
    /// point; returns the samples.
    pub fn run_sampled(&mut self, t_end: f64, dt: f64) -> Result<Vec<Outputs>, SimError> {
        let mut rec = Vec::with_capacity(((t_end - self.t) / dt) as usize + 2);
        rec.push(self.outputs());
        self.advance_sampled(t_end, Some(dt), |o| rec.push(*o))?;
        Ok(rec)
    }

    /// Replaces the state vector (e.g. a custom initial condition) and restarts the
    /// integrator's step-size history.
    pub fn set_state_vector(&mut self, y: &[f64]) -> Result<(), SimError> {
        if y.len() != self.y.len() || y.iter().any(|v| !v.is_finite()) {
            return Err(SimError::BadState(format!(
                "state vector must have {} finite components",
                self.y.len()
            )));
        }
        self.y.copy_from_slice(y);
        self.solver.reset();
        Ok(())
    }

    /// Value-based snapshot.
    pub fn save_state(&self) -> SimState {
        SimState {
            t: self.t,
            y: self.y.clone(),
            solver: self.solver.save_state(),
        }
    }

    /// Restores a snapshot taken from a simulation of the same model.
    pub fn restore_state(&mut self, s: &SimState) -> Result<(), SimError> {
        if s.y.len() != self.model.layout.dim {
            return Err(SimError::BadState(format!(
                "state has {} components, the model needs {}",
                s.y.len(),
                self.model.layout.dim
            )));
        }
        if !s.t.is_finite() || s.t < 0.0 || s.y.iter().any(|x| !x.is_finite()) {
            return Err(SimError::BadState("non-finite time or state value".into()));
        }
        self.solver.restore_state(&s.solver)?;
        self.t = s.t;
        self.y.copy_from_slice(&s.y);
        Ok(())
    }
}

impl Model {
    /// Outputs at (t, y) with right-continuous inputs.
    pub fn outputs_at(&self, t: f64, y: &[f64]) -> Outputs {
        let l = self.layout;
        let mut dy = [0.0f64; 64];
        let mut it = Internals::default();
        // right-continuous branch: a time just after t selects the post-breakpoint formula
        let t_branch = t + 1e-12 * (1.0 + t.abs());
        self.eval(t, t_branch, y, &mut dy[..l.dim], &mut it);
        let nq = l.nq;
        let n = l.n;
        let r_w = self.vehicle.wheel_radius;
        let w_c = y[nq + Layout::PC];
        let w_s = y[nq + Layout::ES] + (1.0 + self.rho) * w_c;
        let w_w = y[nq + l.ew()] + w_c / self.i0;
        // a_rp (§8): δ̈_rn = r_br φ̈_r − r_bp φ̈_pn − (r_br − r_bp) φ̈_c
        let mut sum = 0.0;
        let mut sum2 = 0.0;
        for i in 0..n {
            let d = self.r_br * it.acc_ring - self.r_bp * it.acc_planet[i] - (self.r_br - self.r_bp) * it.acc_carrier;
            sum += d;
            sum2 += d * d;
        }
        let b = &it.braking;
        // dT_hyd/dt including the power cap's speed dependence
        let mut dt_hyd = b.dt_hyd;
        let acc_sun = it.acc_sun;
        if b.motor_limited && self.vehicle.motor_power / w_s.abs().max(1e-9) < self.vehicle.motor_regen_torque {
            dt_hyd += -self.i_tot * self.vehicle.motor_power * acc_sun / (w_s * w_s);
        }
        let (v, a, jerk, v_hub, t_hs, f_x) = match (self.compliance, l.body) {
            (Some(c), Some(ib)) => {
                let v = r_w * y[ib];
                let a = r_w * it.acc_body;
                let (_, dres) = self.vehicle.resistance(v);
                let dt_hyd_rear = r_w * (b.dz * self.vehicle.mass * self.vehicle.gravity) - r_w * b.df_front;
                let jerk = r_w * (r_w * c.c_kappa / c.sigma * it.du - (dres * a + dt_hyd_rear)) / c.j_body;
                let w_hub = w_w + y[nq + l.eh()];
                (v, a, jerk, r_w * w_hub, it.t_hs, it.f_x)
            }
            _ => {
                let a = r_w * it.acc_wheel;
                let (_, dres) = self.vehicle.resistance(r_w * w_w);
                let dt_d = dres * a + dt_hyd;
                let jerk = r_w * (self.i0 * it.dt_sh - dt_d) / self.j_wheel;
                (r_w * w_w, a, jerk, r_w * w_w, 0.0, 0.0)
            }
        };
        let mut o = Outputs {
            t,
            v,
            a,
            jerk,
            a_rp: sum / n as f64,
            a_rp_planet_rms: (sum2 / n as f64).sqrt(),
            t_m: it.t_m,
            t_reg: b.t_reg,
            t_hyd: b.t_hyd,
            t_res: it.t_res,
            t_sh: it.t_sh,
            z: b.z,
            w_sun: w_s,
            w_carrier: w_c,
            w_ring: y[nq + Layout::PR],
            v_ref: r_w * y[l.w_ref],
            v_fd: r_w * w_w,
            v_hub,
            t_hs,
            f_x,
            n,
            work: y[l.work],
            ..Default::default()
        };
        o.delta_s[..n].copy_from_slice(&it.delta_s[..n]);
        o.delta_r[..n].copy_from_slice(&it.delta_r[..n]);
        o.f_s[..n].copy_from_slice(&it.f_s[..n]);
        o.f_r[..n].copy_from_slice(&it.f_r[..n]);
        o
    }
}
