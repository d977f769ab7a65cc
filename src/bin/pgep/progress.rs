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
    /// Shows `done` of the steps with a message.
    pub fn set(&mut self, done: usize, msg: &str) {
        if !self.tty {
            return;
        }
        let w = 30;
        let f = (done.min(self.total) * w) / self.total.max(1);
        eprint!(
            "\r{} [{}{}] {}/{} {:.0}s {msg}   ",
            self.label,
            "#".repeat(f),
            "-".repeat(w - f),
            done,
            self.total,
            self.start.elapsed().as_secs_f64()
        );
    }
    /// Ends the bar's line.
    pub fn finish(&mut self) {
        if self.tty {
            eprintln!();
        }
    }
}
