//! The arguments of `pgep compare`, mapped to the library's [`CompareOptions`].

use pgep::app::compare::CompareOptions;
use std::path::PathBuf;

/// Options of `pgep compare`.
#[derive(Debug, Clone, clap::Args)]
pub struct CompareArgs {
    /// Output directory for the Markdown report and the CSV data files.
    #[arg(long, default_value = "out")]
    pub out_dir: PathBuf,
    /// Quick mode (tests/CI): rtol 1e-7, a tiny GA, fewer sweep and robustness points.
    #[arg(long)]
    pub quick: bool,
    /// Relative tolerance of the table runs (default 1e-8; 1e-7 with --quick).
    #[arg(long)]
    pub rtol: Option<f64>,
    /// Population of the GA run per parameter set (cubic, spec §15.7).
    #[arg(long, default_value_t = 16)]
    pub pop: usize,
    /// Generations of that GA.
    #[arg(long, default_value_t = 8)]
    pub gens: usize,
    /// GA seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Worker threads (default: available parallelism).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Optimiser results (`pgep optimize` JSON) to add as rows; each applies to its base set.
    #[arg(long = "optimum")]
    pub optima: Vec<PathBuf>,
    /// Skip the built-in GA runs (use only --optimum results).
    #[arg(long)]
    pub skip_ga: bool,
    /// Parameter sets to compare: paper, compliant (comma separated).
    #[arg(long, default_value = "paper,compliant")]
    pub sets: String,
}

impl From<CompareArgs> for CompareOptions {
    fn from(a: CompareArgs) -> Self {
        CompareOptions {
            out_dir: a.out_dir,
            quick: a.quick,
            rtol: a.rtol,
            pop: a.pop,
            gens: a.gens,
            seed: a.seed,
            jobs: a.jobs,
            optima: a.optima,
            skip_ga: a.skip_ga,
            sets: a.sets,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct T {
        #[command(flatten)]
        a: CompareArgs,
    }

    /// The CLI's defaults are the library's.
    #[test]
    fn defaults_match_the_library() {
        let o: CompareOptions = T::parse_from(["t"]).a.into();
        assert_eq!(o, CompareOptions::default());
    }
}
