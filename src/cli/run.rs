//! `sfgslam run rgbd|stereo|mono ...` and the argument sets of the drop-in binaries
//! `rgbd_tum`, `stereo_kitti`, `stereo_euroc`, `mono_tum` and `mono_kitti`: ORB-SLAM2's
//! positional arguments plus
//! the motion removal and output options. The loop itself is [`crate::slam::run`].

use std::path::{Path, PathBuf};

use clap::{Args, Parser, Subcommand, ValueEnum};

use super::motion_args::MotionArgs;
use crate::slam::run::{
    run_mono_kitti, run_mono_tum, run_rgbd_tum, run_rgbd_tum_lists, run_stereo_euroc,
    run_stereo_euroc_asl, run_stereo_kitti, RunOptions, RunSummary,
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
    /// Run without loop closing (relocalisation stays on): the drift a loop would correct.
    #[arg(long)]
    pub no_loop_closing: bool,
}

impl CommonArgs {
    fn options(&self, vocabulary: &Path) -> RunOptions {
        RunOptions {
            out: self.out.clone(),
            deterministic: self.deterministic,
            realtime: self.realtime,
            motion: self.motion.clone(),
            max_frames: self.max_frames,
            vocabulary: Some(vocabulary.to_path_buf()),
            loop_closing: !self.no_loop_closing,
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
    /// ORB vocabulary, DBoW2 text (`ORBvoc.txt`) or our binary format; `-`: the
    /// embedded one.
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

/// The on-disk layout of a stereo sequence.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ValueEnum)]
pub enum StereoFormat {
    /// KITTI odometry (times.txt, image_0/, image_1/); KITTI-format trajectory.
    #[default]
    Kitti,
    /// EuRoC MAV (mav0/cam0, mav0/cam1), rectified online; TUM-format trajectory.
    Euroc,
}

/// The on-disk layout of an RGB-D sequence.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ValueEnum)]
pub enum RgbdFormat {
    /// TUM RGB-D (rgb.txt, depth.txt or an associations file).
    #[default]
    Tum,
}

/// `stereo_kitti VOCABULARY SETTINGS SEQUENCE`.
#[derive(Debug, Clone, Parser)]
#[command(
    name = "stereo_kitti",
    about = "ORB-SLAM2 stereo on a KITTI sequence, with motion removal"
)]
pub struct StereoArgs {
    /// ORB vocabulary, DBoW2 text (`ORBvoc.txt`) or our binary format; `-`: the
    /// embedded one.
    pub vocabulary: PathBuf,
    /// ORB-SLAM2 settings YAML.
    pub settings: PathBuf,
    /// Sequence folder (KITTI: times.txt, image_0/, image_1/; EuRoC: holding mav0/).
    pub sequence: PathBuf,
    /// Layout of the sequence folder.
    #[arg(long, value_enum, default_value_t = StereoFormat::Kitti)]
    pub format: StereoFormat,
    #[command(flatten)]
    pub common: CommonArgs,
}

/// `stereo_euroc VOCABULARY SETTINGS LEFT_DIR RIGHT_DIR TIMES`.
#[derive(Debug, Clone, Parser)]
#[command(
    name = "stereo_euroc",
    about = "ORB-SLAM2 stereo on a EuRoC sequence (rectified online), with motion removal"
)]
pub struct StereoEurocArgs {
    /// ORB vocabulary, DBoW2 text (`ORBvoc.txt`) or our binary format; `-`: the
    /// embedded one.
    pub vocabulary: PathBuf,
    /// ORB-SLAM2 settings YAML with LEFT.* / RIGHT.* rectification (EuRoC.yaml).
    pub settings: PathBuf,
    /// Left image folder (mav0/cam0/data), images named `<ns>.png`.
    pub left: PathBuf,
    /// Right image folder (mav0/cam1/data).
    pub right: PathBuf,
    /// Time stamps, one integer nanosecond stamp per line (EuRoC_TimeStamps/*.txt).
    pub times: PathBuf,
    #[command(flatten)]
    pub common: CommonArgs,
}

/// The on-disk layout of a monocular sequence.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ValueEnum)]
pub enum MonoFormat {
    /// TUM (rgb.txt and the colour images).
    #[default]
    Tum,
    /// KITTI odometry (times.txt, image_0/).
    Kitti,
}

/// `mono_tum` / `mono_kitti VOCABULARY SETTINGS SEQUENCE`.
#[derive(Debug, Clone, Parser)]
#[command(about = "ORB-SLAM2 monocular on a TUM or KITTI sequence, with motion removal")]
pub struct MonoArgs {
    /// ORB vocabulary, DBoW2 text (`ORBvoc.txt`) or our binary format; `-`: the
    /// embedded one.
    pub vocabulary: PathBuf,
    /// ORB-SLAM2 settings YAML.
    pub settings: PathBuf,
    /// Sequence folder (mono_tum: rgb.txt, rgb/; mono_kitti: times.txt, image_0/).
    pub sequence: PathBuf,
    #[command(flatten)]
    pub common: CommonArgs,
}

impl MonoArgs {
    /// Parses the command line under the drop-in binary's own name (one argument set
    /// serves mono_tum and mono_kitti; the binary fixes the layout).
    pub fn parse_as(name: &'static str) -> Self {
        use clap::{CommandFactory, FromArgMatches};
        let matches = Self::command().name(name).get_matches();
        Self::from_arg_matches(&matches).unwrap_or_else(|e| e.exit())
    }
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
    /// Monocular (TUM or KITTI layout), as mono_tum / mono_kitti.
    Mono(NamedMonoArgs),
}

#[derive(Debug, Clone, Args)]
pub struct NamedMonoArgs {
    /// ORB vocabulary (DBoW2 text or our binary format; `-`: the embedded one).
    #[arg(long, default_value = "-")]
    pub vocabulary: PathBuf,
    #[arg(long)]
    pub settings: PathBuf,
    /// Sequence folder (TUM: rgb.txt, rgb/; KITTI: times.txt, image_0/).
    #[arg(long)]
    pub sequence: PathBuf,
    /// Dataset layout.
    #[arg(long, value_enum, default_value_t = MonoFormat::Tum)]
    pub format: MonoFormat,
    #[command(flatten)]
    pub common: CommonArgs,
}

#[derive(Debug, Clone, Args)]
pub struct NamedRgbdArgs {
    /// ORB vocabulary (DBoW2 text or our binary format; `-`: the embedded one).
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
    /// Dataset layout.
    #[arg(long, value_enum, default_value_t = RgbdFormat::Tum)]
    pub format: RgbdFormat,
    #[command(flatten)]
    pub common: CommonArgs,
}

#[derive(Debug, Clone, Args)]
pub struct NamedStereoArgs {
    /// ORB vocabulary (DBoW2 text or our binary format; `-`: the embedded one).
    #[arg(long, default_value = "-")]
    pub vocabulary: PathBuf,
    #[arg(long)]
    pub settings: PathBuf,
    /// Sequence folder (KITTI: times.txt, image_0/, image_1/; EuRoC: the folder
    /// holding mav0/).
    #[arg(long)]
    pub sequence: PathBuf,
    /// Dataset layout.
    #[arg(long, value_enum, default_value_t = StereoFormat::Kitti)]
    pub format: StereoFormat,
    #[command(flatten)]
    pub common: CommonArgs,
}

pub fn run_rgbd(args: &RgbdArgs) -> anyhow::Result<RunSummary> {
    let summary = run_rgbd_tum(
        &args.settings,
        &args.sequence,
        &args.associations,
        &args.common.options(&args.vocabulary),
    )?;
    println!("{}", summary.report());
    Ok(summary)
}

pub fn run_stereo(args: &StereoArgs) -> anyhow::Result<RunSummary> {
    let opts = args.common.options(&args.vocabulary);
    let summary = match args.format {
        StereoFormat::Kitti => run_stereo_kitti(&args.settings, &args.sequence, &opts)?,
        StereoFormat::Euroc => run_stereo_euroc_asl(&args.settings, &args.sequence, &opts)?,
    };
    println!("{}", summary.report());
    Ok(summary)
}

pub fn run_euroc(args: &StereoEurocArgs) -> anyhow::Result<RunSummary> {
    let summary = run_stereo_euroc(
        &args.settings,
        &args.left,
        &args.right,
        &args.times,
        &args.common.options(&args.vocabulary),
    )?;
    println!("{}", summary.report());
    Ok(summary)
}

pub fn run_mono(args: &MonoArgs, format: MonoFormat) -> anyhow::Result<RunSummary> {
    let opts = args.common.options(&args.vocabulary);
    let summary = match format {
        MonoFormat::Tum => run_mono_tum(&args.settings, &args.sequence, &opts)?,
        MonoFormat::Kitti => run_mono_kitti(&args.settings, &args.sequence, &opts)?,
    };
    println!("{}", summary.report());
    Ok(summary)
}

pub fn run(args: &RunArgs) -> anyhow::Result<()> {
    match &args.mode {
        RunMode::Rgbd(a) => match &a.associations {
            Some(assoc) => {
                run_rgbd(&RgbdArgs {
                    vocabulary: a.vocabulary.clone(),
                    settings: a.settings.clone(),
                    sequence: a.sequence.clone(),
                    associations: assoc.clone(),
                    common: a.common.clone(),
                })?;
            }
            None => {
                let summary =
                    run_rgbd_tum_lists(&a.settings, &a.sequence, &a.common.options(&a.vocabulary))?;
                println!("{}", summary.report());
            }
        },
        RunMode::Stereo(a) => {
            run_stereo(&StereoArgs {
                vocabulary: a.vocabulary.clone(),
                settings: a.settings.clone(),
                sequence: a.sequence.clone(),
                format: a.format,
                common: a.common.clone(),
            })?;
        }
        RunMode::Mono(a) => {
            run_mono(
                &MonoArgs {
                    vocabulary: a.vocabulary.clone(),
                    settings: a.settings.clone(),
                    sequence: a.sequence.clone(),
                    common: a.common.clone(),
                },
                a.format,
            )?;
        }
    }
    Ok(())
}
