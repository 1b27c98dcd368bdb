//! `rollator ate` and `rollator rpe` (being written).

#[derive(Debug, clap::Args)]
pub struct AteArgs {}

#[derive(Debug, clap::Args)]
pub struct RpeArgs {}

pub fn run_ate(_args: &AteArgs) -> anyhow::Result<()> {
    anyhow::bail!("ate is being written")
}

pub fn run_rpe(_args: &RpeArgs) -> anyhow::Result<()> {
    anyhow::bail!("rpe is being written")
}
