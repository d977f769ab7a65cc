//! The paper's comparison (`pgep compare`).

/// Options of `pgep compare`.
#[derive(Debug, Clone, clap::Args)]
pub struct CompareArgs {
    /// Output directory.
    #[arg(long, default_value = "out")]
    pub out_dir: std::path::PathBuf,
}

/// Runs the comparison.
pub fn run(_o: &CompareArgs, _w: &mut dyn std::io::Write) -> Result<(), String> {
    Ok(())
}
