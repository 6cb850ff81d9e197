//! `sfgslam eval` (to be written).

#[derive(Debug, clap::Args)]
pub struct EvalArgs {}

pub fn run(_args: &EvalArgs) -> anyhow::Result<()> {
    anyhow::bail!("`sfgslam eval` is not implemented yet")
}
