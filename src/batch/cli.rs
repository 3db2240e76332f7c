//! `pendubot basin`.

use anyhow::Result;
use clap::Args;

use crate::cli::ScenarioArgs;

#[derive(Debug, Args)]
pub struct BasinArgs {
    #[command(flatten)]
    pub scenario: ScenarioArgs,
}

pub fn run(_args: BasinArgs) -> Result<i32> {
    anyhow::bail!("basin maps are not built yet")
}
