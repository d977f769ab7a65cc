//! A progress bar on stderr for the optimiser runs.

/// A progress bar on stderr (hidden when stderr is not a terminal).
pub struct Progress {
    total: usize,
    label: &'static str,
    tty: bool,
    start: std::time::Instant,
}

impl Progress {
    /// A bar of `total` steps named `label`.
    pub fn new(total: usize, label: &'static str) -> Self {
        use std::io::IsTerminal;
        Progress {
            total,
            label,
            tty: std::io::stderr().is_terminal(),
            start: std::time::Instant::now(),
        }
    }
    /// Shows `done` of the steps with a message, the time so far and the estimated time left
    /// (elapsed / done × steps left).
    pub fn set(&mut self, done: usize, msg: &str) {
        if !self.tty {
            return;
        }
        let w = 30;
        let f = (done.min(self.total) * w) / self.total.max(1);
        let el = self.start.elapsed().as_secs_f64();
        let left = eta(el, done, self.total);
        eprint!(
            "\r{} [{}{}] {}/{} {:.0}s, ETA {:.0}s {msg}   ",
            self.label,
            "#".repeat(f),
            "-".repeat(w - f),
            done,
            self.total,
            el,
            left
        );
    }
    /// Ends the bar's line.
    pub fn finish(&mut self) {
        if self.tty {
            eprintln!();
        }
    }
}

/// Estimated time left [s] after `done` of `total` equal steps took `elapsed` seconds.
pub fn eta(elapsed: f64, done: usize, total: usize) -> f64 {
    if done == 0 {
        return f64::NAN;
    }
    elapsed / done as f64 * total.saturating_sub(done) as f64
}

#[cfg(test)]
mod tests {
    use super::eta;

    #[test]
    fn eta_extrapolates_the_mean_step() {
        assert_eq!(eta(10.0, 2, 6), 20.0);
        assert_eq!(eta(3.0, 3, 3), 0.0);
        assert!(eta(1.0, 0, 3).is_nan());
    }
}
