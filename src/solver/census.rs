//! The error census of [`Dop853`] (a diagnostic, off by default): for every trial step, the
//! state component whose term dominates the 5th-order error estimate, counted over the run, with
//! the rejected steps apart and the steps taken at the step cap. It answers "what sets the
//! step": a component that dominates nearly every step is the one whose accuracy the tolerance
//! buys; steps at the cap mean `max_step`, not the tolerance, sets them. Counting adds one pass
//! over the components per trial step; off, the integrator does exactly what it does without
//! it (the same bits either way: the census only reads the step's stages).

use super::dop853::{error_scale, weighted8, Dop853};
use super::tableau::E5;

/// Counts of the error census (see the module documentation).
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct ErrorCensus {
    /// Per state component: the trial steps whose 5th-order error estimate it dominates (the
    /// largest of the weighted squared terms, Hairer's `err5` sum).
    pub limiting: Vec<u64>,
    /// Per state component: the rejected steps among `limiting`.
    pub rejected: Vec<u64>,
    /// Trial steps counted (accepted, rejected and event retakes).
    pub trials: u64,
    /// Trial steps whose size was the step cap `max_step`.
    pub at_cap: u64,
}

impl ErrorCensus {
    /// An empty census of `n` components.
    pub fn new(n: usize) -> Self {
        ErrorCensus {
            limiting: vec![0; n],
            rejected: vec![0; n],
            trials: 0,
            at_cap: 0,
        }
    }

    /// The components in decreasing order of the trial steps they dominate, with their share
    /// of all trial steps (components that never dominate left out).
    pub fn ranked(&self) -> Vec<(usize, f64)> {
        let mut r: Vec<(usize, f64)> = self
            .limiting
            .iter()
            .enumerate()
            .filter(|(_, &c)| c > 0)
            .map(|(i, &c)| (i, c as f64 / self.trials.max(1) as f64))
            .collect();
        r.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
        r
    }
}

impl Dop853 {
    /// Switches the error census on (a new, empty one) or off.
    pub fn set_error_census(&mut self, on: bool) {
        self.census = on.then(|| ErrorCensus::new(self.n));
    }

    /// Continues counting into `census`, e.g. after the integrator was rebuilt with new options
    /// (its per-component counts cut or padded with zeros to this dimension).
    pub fn resume_error_census(&mut self, mut census: ErrorCensus) {
        census.limiting.resize(self.n, 0);
        census.rejected.resize(self.n, 0);
        self.census = Some(census);
    }

    /// The error census since it was switched on; `None` when off.
    pub fn error_census(&self) -> Option<&ErrorCensus> {
        self.census.as_ref()
    }

    /// Counts the trial step of size `h` just tested (its stages in `k`, its solution in
    /// `ynew`), `rejected` by the error test or not.
    pub(super) fn census_record(&mut self, h: f64, rejected: bool) {
        let n = self.n;
        let k = &self.k;
        let mut worst = (0usize, f64::NEG_INFINITY);
        for i in 0..n {
            let a = [
                k[0][i], k[5][i], k[6][i], k[7][i], k[8][i], k[9][i], k[10][i], k[11][i],
            ];
            let sk = error_scale(
                self.opts.atol[i],
                self.opts.rtol,
                self.yold[i],
                self.ynew[i],
            );
            let e5 = weighted8(&E5, &a) / sk;
            if e5 * e5 > worst.1 {
                worst = (i, e5 * e5);
            }
        }
        let at_cap = h >= self.opts.max_step;
        if let Some(c) = self.census.as_mut() {
            c.trials += 1;
            c.limiting[worst.0] += 1;
            if rejected {
                c.rejected[worst.0] += 1;
            }
            if at_cap {
                c.at_cap += 1;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solver::{OdeSystem, SolverOptions};

    /// A slow decay (component 0) beside a fast, lightly damped oscillator (components 1, 2):
    /// the oscillator's error sets the step, not the decay's.
    struct FastAndSlow;

    impl OdeSystem for FastAndSlow {
        fn dim(&self) -> usize {
            3
        }
        fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) {
            let w = 2.0 * std::f64::consts::PI * 1e3;
            dy[0] = -y[0];
            dy[1] = y[2];
            dy[2] = -w * w * y[1] - 0.02 * w * y[2];
        }
    }

    #[test]
    fn census_names_the_component_that_sets_the_step() {
        let opts = SolverOptions {
            max_step: 1.0,
            ..SolverOptions::with_tolerances(3, 1e-8, 1e-12)
        };
        let run = |census: bool| {
            let mut s = Dop853::new(3, opts.clone()).unwrap();
            s.set_error_census(census);
            let (mut t, mut y) = (0.0, vec![1.0, 1e-3, 0.0]);
            s.integrate(&FastAndSlow, &mut t, &mut y, 0.05, |_| {})
                .unwrap();
            (y, s.stats().clone(), s.error_census().cloned())
        };
        let (y_on, stats_on, census) = run(true);
        let (y_off, stats_off, none) = run(false);
        // a diagnostic: the same bits and statistics either way
        assert_eq!(y_on, y_off);
        assert_eq!(stats_on, stats_off);
        assert!(none.is_none());
        let c = census.unwrap();
        assert_eq!(c.trials, stats_on.accepted + stats_on.rejected);
        assert_eq!(c.limiting.iter().sum::<u64>(), c.trials);
        assert_eq!(c.rejected.iter().sum::<u64>(), stats_on.rejected);
        assert_eq!(c.at_cap, 0, "max_step 1 s is never reached");
        // the oscillator (position and rate) sets the steps, the slow decay (almost) never
        let ranked = c.ranked();
        assert!(ranked[0].0 != 0 && ranked[1].0 != 0, "{ranked:?}");
        assert!(c.limiting[0] as f64 <= 0.01 * c.trials as f64, "{c:?}");
        // capped well below what the tolerance allows: every step at the cap
        let mut capped = Dop853::new(
            3,
            SolverOptions {
                max_step: 1e-5,
                ..opts.clone()
            },
        )
        .unwrap();
        capped.set_error_census(true);
        let (mut t, mut y) = (0.0, vec![1.0, 1e-3, 0.0]);
        capped
            .integrate(&FastAndSlow, &mut t, &mut y, 0.01, |_| {})
            .unwrap();
        let c = capped.error_census().unwrap();
        assert!(c.at_cap as f64 >= 0.99 * c.trials as f64, "{c:?}");
    }
}
