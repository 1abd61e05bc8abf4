//! `beadscope watch`. (Being written.)

use std::path::PathBuf;

/// Arguments of `beadscope watch`.
#[derive(clap::Args, Debug)]
pub struct WatchArgs {
    /// The folder the camera software writes frames into.
    #[arg(value_name = "DIR")]
    pub dir: PathBuf,
    /// Config file (TOML).
    #[arg(long, short)]
    pub config: PathBuf,
    /// Output folder: width.csv grows here, row by row.
    #[arg(long, short)]
    pub out: PathBuf,
}

/// Follows the folder until it is idle or interrupted.
pub fn run(args: &WatchArgs) -> anyhow::Result<()> {
    anyhow::bail!("watch {}: not available in this build", args.dir.display())
}
