//! `sfgslam synth {tum,kitti}`: render a synthetic sequence with ground truth.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context as _;

use crate::synth::{self, KittiPreset, KittiScene, SynthSummary, TumPreset, TumScene};

#[derive(Debug, clap::Args)]
pub struct SynthArgs {
    #[command(subcommand)]
    pub family: Family,
}

#[derive(Debug, clap::Subcommand)]
pub enum Family {
    /// An indoor RGB-D sequence in the TUM layout (640x480, 30 Hz, depth factor 5000).
    Tum(TumArgs),
    /// A stereo street sequence in the KITTI odometry layout (1241x376 grey, 10 Hz).
    Kitti(KittiArgs),
}

#[derive(Debug, clap::Args)]
pub struct TumArgs {
    #[arg(long, value_enum, default_value_t = TumPreset::WalkingXyz)]
    pub preset: TumPreset,
    #[arg(long, default_value_t = 300)]
    pub frames: usize,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output directory (created if needed).
    #[arg(long)]
    pub out: PathBuf,
    /// Also write a PNG of the middle frame beside its colourised instance mask.
    #[arg(long)]
    pub preview: Option<PathBuf>,
    /// Leave out the objects that move (same room, camera path and noise): the static
    /// reference of a dynamic run.
    #[arg(long)]
    pub no_movers: bool,
}

#[derive(Debug, clap::Args)]
pub struct KittiArgs {
    #[arg(long, value_enum, default_value_t = KittiPreset::Street)]
    pub preset: KittiPreset,
    #[arg(long, default_value_t = 200)]
    pub frames: usize,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output directory (created if needed).
    #[arg(long)]
    pub out: PathBuf,
    /// Also write a PNG of the middle left frame beside its colourised instance mask.
    #[arg(long)]
    pub preview: Option<PathBuf>,
}

fn report(summary: &SynthSummary, started: Instant) {
    let moving = summary.objects.iter().filter(|o| o.moving).count();
    println!(
        "wrote {} frames to {} in {:.1} s ({} objects, {} moving); settings: {}",
        summary.frames,
        summary.sequence_dir.display(),
        started.elapsed().as_secs_f64(),
        summary.objects.len(),
        moving,
        summary.settings.display()
    );
}

pub fn run(args: &SynthArgs) -> anyhow::Result<()> {
    let started = Instant::now();
    match &args.family {
        Family::Tum(a) => {
            let mut scene = TumScene::new(a.preset, a.frames, a.seed)?;
            if a.no_movers {
                scene = scene.without_movers();
            }
            let summary = synth::render_tum_scene(&scene, &a.out)?;
            report(&summary, started);
            if let Some(path) = &a.preview {
                let f = scene.render(a.frames / 2)?;
                let k = scene.intrinsics();
                synth::preview(&f.rgb, 3, &f.instances, k.width, k.height)
                    .save(path)
                    .with_context(|| format!("{}: cannot write the preview", path.display()))?;
            }
        }
        Family::Kitti(a) => {
            let summary = synth::render_kitti(a.preset, a.frames, a.seed, &a.out)?;
            report(&summary, started);
            if let Some(path) = &a.preview {
                let scene = KittiScene::new(a.preset, a.frames, a.seed)?;
                let f = scene.render(a.frames / 2)?;
                let k = scene.intrinsics();
                synth::preview(&f.left, 1, &f.instances, k.width, k.height)
                    .save(path)
                    .with_context(|| format!("{}: cannot write the preview", path.display()))?;
            }
        }
    }
    Ok(())
}
