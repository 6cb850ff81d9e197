//! `sfgslam run rgbd|stereo ...` and the argument sets of the drop-in binaries
//! `rgbd_tum` and `stereo_kitti`: ORB-SLAM2's positional arguments plus the motion
//! removal and output options. The loop itself is [`crate::slam::run`].

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

use super::motion_args::MotionArgs;
use crate::slam::run::{
    run_rgbd_tum, run_rgbd_tum_lists, run_stereo_kitti, RunOptions, RunSummary,
};

/// Options shared by every run.
#[derive(Debug, Clone, Args)]
pub struct CommonArgs {
    #[command(flatten)]
    pub motion: MotionArgs,
    /// Output folder for CameraTrajectory.txt, KeyFrameTrajectory.txt and stats.json.
    #[arg(long, default_value = ".")]
    pub out: PathBuf,
    /// Fixed seeds and local mapping in lockstep: identical files on every run.
    #[arg(long)]
    pub deterministic: bool,
    /// Keep the sequence's frame rate (ORB-SLAM2's pacing); off by default.
    #[arg(long)]
    pub realtime: bool,
    /// Stop after this many frames.
    #[arg(long)]
    pub max_frames: Option<usize>,
}

impl CommonArgs {
    fn options(&self) -> RunOptions {
        RunOptions {
            out: self.out.clone(),
            deterministic: self.deterministic,
            realtime: self.realtime,
            motion: self.motion.clone(),
            max_frames: self.max_frames,
        }
    }
}

/// `rgbd_tum VOCABULARY SETTINGS SEQUENCE ASSOCIATIONS`.
#[derive(Debug, Clone, Parser)]
#[command(
    name = "rgbd_tum",
    about = "ORB-SLAM2 RGB-D on a TUM sequence, with motion removal"
)]
pub struct RgbdArgs {
    /// ORB vocabulary (`-`: none; not used until place recognition lands).
    pub vocabulary: PathBuf,
    /// ORB-SLAM2 settings YAML.
    pub settings: PathBuf,
    /// Sequence folder (holding rgb/ and depth/).
    pub sequence: PathBuf,
    /// Associations file (`t_rgb rgb/F.png t_depth depth/F.png` per line).
    pub associations: PathBuf,
    #[command(flatten)]
    pub common: CommonArgs,
}

/// `stereo_kitti VOCABULARY SETTINGS SEQUENCE`.
#[derive(Debug, Clone, Parser)]
#[command(
    name = "stereo_kitti",
    about = "ORB-SLAM2 stereo on a KITTI sequence, with motion removal"
)]
pub struct StereoArgs {
    /// ORB vocabulary (`-`: none; not used until place recognition lands).
    pub vocabulary: PathBuf,
    /// ORB-SLAM2 settings YAML.
    pub settings: PathBuf,
    /// Sequence folder (times.txt, image_0/, image_1/).
    pub sequence: PathBuf,
    #[command(flatten)]
    pub common: CommonArgs,
}

#[derive(Debug, Args)]
pub struct RunArgs {
    #[command(subcommand)]
    pub mode: RunMode,
}

/// `sfgslam run rgbd|stereo`: the drop-in binaries' inputs as named options.
#[derive(Debug, Subcommand)]
pub enum RunMode {
    /// RGB-D (TUM layout), as rgbd_tum.
    Rgbd(NamedRgbdArgs),
    /// Stereo (KITTI layout), as stereo_kitti.
    Stereo(NamedStereoArgs),
}

#[derive(Debug, Clone, Args)]
pub struct NamedRgbdArgs {
    /// ORB vocabulary (`-`: the shipped default).
    #[arg(long, default_value = "-")]
    pub vocabulary: PathBuf,
    #[arg(long)]
    pub settings: PathBuf,
    /// Sequence folder (rgb/, depth/).
    #[arg(long)]
    pub sequence: PathBuf,
    /// Associations file; default: associate rgb.txt and depth.txt as TUM's
    /// associate.py does.
    #[arg(long)]
    pub associations: Option<PathBuf>,
    /// Dataset layout (only `tum` for RGB-D).
    #[arg(long, default_value = "tum")]
    pub format: String,
    #[command(flatten)]
    pub common: CommonArgs,
}

#[derive(Debug, Clone, Args)]
pub struct NamedStereoArgs {
    /// ORB vocabulary (`-`: the shipped default).
    #[arg(long, default_value = "-")]
    pub vocabulary: PathBuf,
    #[arg(long)]
    pub settings: PathBuf,
    /// Sequence folder (times.txt, image_0/, image_1/).
    #[arg(long)]
    pub sequence: PathBuf,
    /// Dataset layout.
    #[arg(long, default_value = "kitti")]
    pub format: String,
    #[command(flatten)]
    pub common: CommonArgs,
}

fn check_format(format: &str, supported: &[&str]) -> anyhow::Result<()> {
    anyhow::ensure!(
        supported.contains(&format),
        "--format {format:?} is not supported here (supported: {})",
        supported.join(", ")
    );
    Ok(())
}

pub fn run_rgbd(args: &RgbdArgs) -> anyhow::Result<RunSummary> {
    let summary = run_rgbd_tum(
        &args.settings,
        &args.sequence,
        &args.associations,
        &args.common.options(),
    )?;
    println!("{}", summary.report());
    Ok(summary)
}

pub fn run_stereo(args: &StereoArgs) -> anyhow::Result<RunSummary> {
    let summary = run_stereo_kitti(&args.settings, &args.sequence, &args.common.options())?;
    println!("{}", summary.report());
    Ok(summary)
}

pub fn run(args: &RunArgs) -> anyhow::Result<()> {
    match &args.mode {
        RunMode::Rgbd(a) => {
            check_format(&a.format, &["tum"])?;
            let summary = match &a.associations {
                Some(assoc) => run_rgbd_tum(&a.settings, &a.sequence, assoc, &a.common.options())?,
                None => run_rgbd_tum_lists(&a.settings, &a.sequence, &a.common.options())?,
            };
            println!("{}", summary.report());
        }
        RunMode::Stereo(a) => {
            check_format(&a.format, &["kitti"])?;
            let summary = run_stereo_kitti(&a.settings, &a.sequence, &a.common.options())?;
            println!("{}", summary.report());
        }
    }
    Ok(())
}
