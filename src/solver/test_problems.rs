//! Small ODE problems with analytic solutions (or analytic invariants and event times), shared
//! by the solver's unit tests and the benchmarks in `tests/bench` (as diffsol shares its
//! `exponential_decay_problem`). They know nothing about the gear model.
//!
//! * [`Oscillator`]: x'' = −ω² x, exact solution x = cos ωt from (x, v) = (1, 0);
//! * [`DeadZone`]: an oscillator with a backlash-like dead zone |x| ≤ b and contact-only
//!   damping, with two event functions x ∓ b and analytic contact-change times.

use super::{OdeSystem, SolverOptions};
use std::f64::consts::PI;

/// Harmonic oscillator x'' = −ω² x as y = [x, v]; from y(0) = [1, 0] the solution is
/// x = cos ωt, v = −ω sin ωt.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Oscillator {
    /// Angular frequency ω (rad/s).
    pub w: f64,
}

impl OdeSystem for Oscillator {
    fn dim(&self) -> usize {
        2
    }
    fn rhs(&self, _t: f64, y: &[f64], d: &mut [f64]) {
        d[0] = y[1];
        d[1] = -self.w * self.w * y[0];
    }
}

impl Oscillator {
    /// The initial state y(0) = [1, 0] of the analytic solution.
    pub const Y0: [f64; 2] = [1.0, 0.0];

    /// Error of the state `y` at `t` against x = cos ωt: max(|Δx|, |Δv|/ω).
    pub fn error(&self, t: f64, y: &[f64]) -> f64 {
        let w = self.w;
        (y[0] - (w * t).cos())
            .abs()
            .max((y[1] + w * (w * t).sin()).abs() / w)
    }

    /// Solver options at relative tolerance `rtol` (atol = [rtol, rtol·ω], so that both
    /// components are weighted alike), `max_step` = 1 s, automatic first step, no events.
    pub fn options(&self, rtol: f64) -> SolverOptions {
        SolverOptions {
            rtol,
            atol: vec![rtol, rtol * self.w],
            max_step: 1.0,
            min_step: 0.0,
            initial_step: None,
            max_steps_per_call: 10_000_000,
            locate_events: false,
            flush_below: 0.0,
        }
    }
}

/// Oscillator with a dead zone: x'' = −ω² κ(x) − c·v·[|x| > b], κ(x) = x ∓ b outside the gap
/// |x| ≤ b and 0 inside it (a backlash analogue; f has kinks at |x| = b, and jumps there when
/// c > 0). Event functions g = [x − b, x + b]. Started at x = 0 with v = v0 > 0, the contact
/// changes happen at the times given by [`crossings`](Self::crossings), and with c = 0 the
/// [`energy`](Self::energy) is conserved.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DeadZone {
    /// Angular frequency in contact ω (rad/s).
    pub w: f64,
    /// Half gap b (m).
    pub b: f64,
    /// Contact damping c (1/s).
    pub c: f64,
}

impl OdeSystem for DeadZone {
    fn dim(&self) -> usize {
        2
    }
    fn rhs(&self, _t: f64, y: &[f64], d: &mut [f64]) {
        let x = y[0];
        let (kap, contact) = if x > self.b {
            (x - self.b, true)
        } else if x < -self.b {
            (x + self.b, true)
        } else {
            (0.0, false)
        };
        d[0] = y[1];
        d[1] = -self.w * self.w * kap - if contact { self.c * y[1] } else { 0.0 };
    }
    fn n_events(&self) -> usize {
        2
    }
    fn events(&self, _t: f64, y: &[f64], g: &mut [f64]) {
        g[0] = y[0] - self.b;
        g[1] = y[0] + self.b;
    }
}

impl DeadZone {
    /// Energy per unit mass v²/2 + ω² κ(x)²/2 (conserved when c = 0).
    pub fn energy(&self, y: &[f64]) -> f64 {
        let x = y[0];
        let kap = if x > self.b {
            x - self.b
        } else if x < -self.b {
            x + self.b
        } else {
            0.0
        };
        0.5 * y[1] * y[1] + 0.5 * self.w * self.w * kap * kap
    }

    /// Analytic crossing times of |x| = b up to `tend`, starting at x = 0 with v0 > 0.
    pub fn crossings(&self, v0: f64, tend: f64) -> Vec<f64> {
        let zeta = self.c / (2.0 * self.w);
        let wd = self.w * (1.0 - zeta * zeta).sqrt();
        let r = (-zeta * self.w * PI / wd).exp();
        let mut v = v0;
        let mut t = self.b / v0;
        let mut out = Vec::new();
        while t < tend {
            out.push(t);
            t += PI / wd; // contact arc
            v *= r;
            if t < tend {
                out.push(t);
            }
            t += 2.0 * self.b / v; // flight across the gap
        }
        out
    }

    /// Solver options at relative tolerance `rtol` (atol = [1e-4·rtol, 0.1·rtol]),
    /// `max_step` = 50 µs (below the shortest flight across the gap of the unit tests),
    /// with event location on or off.
    pub fn options(rtol: f64, events: bool) -> SolverOptions {
        SolverOptions {
            rtol,
            atol: vec![rtol * 1e-4, rtol * 0.1],
            max_step: 5e-5,
            min_step: 0.0,
            initial_step: None,
            max_steps_per_call: 1_000_000,
            locate_events: events,
            flush_below: 0.0,
        }
    }
}
