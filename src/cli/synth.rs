//! `sfgslam synth` (to be written).

#[derive(Debug, clap::Args)]
pub struct SynthArgs {}

pub fn run(_args: &SynthArgs) -> anyhow::Result<()> {
    anyhow::bail!("`sfgslam synth` is not implemented yet")
}
