//! `sfgslam demo` (`make demo`): the main job on an embedded default, no user files.
//!
//! Renders a small dynamic sequence (`sfgslam synth tum --preset walking_xyz`), runs the
//! ORB-SLAM2 baseline and semantic flow-guided motion removal side by side on it, prints
//! the paper's figures for both and writes a plot of the trajectories. The headline row
//! is what a user's own run gets: semantic-flow with the embedded models. The run with
//! the sequence's ground-truth instances is kept as a labelled oracle row (`--no-oracle`
//! leaves it out): the gap between the two is the detector's share of the error.

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;

use super::motion_args::MotionArgs;
use crate::bench::manifest::SequenceFormat;
use crate::bench::metrics::{aligned, evaluate, Metrics, CAMERA_TRAJECTORY};
use crate::eval::plot::{plot_comparison, ComparisonSpec};
use crate::motion::Variant;
use crate::slam::run::{run_rgbd_tum, RunOptions};
use crate::synth::{render_tum, TumPreset};
use crate::trajectory::Trajectory;

#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Frames of the synthetic walking sequence (30 Hz).
    #[arg(long, default_value_t = 150)]
    pub frames: usize,
    #[arg(long, default_value_t = 7)]
    pub seed: u64,
    /// Where the sequence, the runs and the plot go.
    #[arg(long, default_value = "demo_out")]
    pub out: PathBuf,
    /// Leave out the oracle row (semantic-flow on the sequence's ground-truth instances).
    #[arg(long)]
    pub no_oracle: bool,
}

struct Column {
    name: &'static str,
    motion: MotionArgs,
}

pub fn run(args: &DemoArgs) -> anyhow::Result<()> {
    let seq_dir = args.out.join("sequence");
    println!(
        "rendering {} frames of a walking scene into {} ...",
        args.frames,
        seq_dir.display()
    );
    let synth = render_tum(TumPreset::WalkingXyz, args.frames, args.seed, &seq_dir)?;
    let instances = synth.gt_dir.join("instances");
    let mut columns = vec![
        Column {
            name: "ORB-SLAM2 (off)",
            motion: MotionArgs {
                variant: Variant::Off,
                ..MotionArgs::default()
            },
        },
        Column {
            name: "semantic-flow (embedded models)",
            motion: MotionArgs::default(),
        },
    ];
    if !args.no_oracle {
        columns.push(Column {
            name: "oracle: semantic-flow on ground-truth instances",
            motion: MotionArgs {
                variant: Variant::SemanticFlow,
                instances: Some(instances),
                ..MotionArgs::default()
            },
        });
    }
    let assoc = synth.sequence_dir.join("associations.txt");
    let mut rows: Vec<(&str, Metrics, Trajectory)> = Vec::new();
    for c in &columns {
        let out = args.out.join(crate::bench::manifest::sanitize(c.name));
        println!("running {} ...", c.name);
        let opts = RunOptions {
            deterministic: true,
            motion: c.motion.clone(),
            ..RunOptions::new(out.clone())
        };
        run_rgbd_tum(&synth.settings, &synth.sequence_dir, &assoc, &opts)
            .with_context(|| format!("run {}", c.name))?;
        let m = evaluate(SequenceFormat::Tum, false, &synth.groundtruth_file, &out)?;
        let est = Trajectory::read_tum(&out.join(CAMERA_TRAJECTORY))?;
        let (_, est) = aligned(&synth.groundtruth, &est, false)?;
        rows.push((c.name, m, est));
    }
    let fmt = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.2}"));
    // The demo runs deterministic (local mapping inside each tracking call), so its
    // median tracking time includes the mapping: it is no per-frame cost of the threaded
    // run (`sfgslam bench` measures that).
    println!(
        "\n| variant | APE RMSE (cm) | RPE (cm/frame) | RPE (deg/frame) | tracked | tracking ms (lockstep) |"
    );
    println!("|---|---:|---:|---:|---:|---:|");
    for (name, m, _) in &rows {
        println!(
            "| {name} | {} | {} | {} | {} | {} |",
            fmt(m.ape_cm),
            fmt(m.rpe_t_cm),
            fmt(m.rpe_r_deg),
            m.tracked
                .map_or("-".into(), |t| format!("{:.0}%", 100.0 * t)),
            fmt(m.median_ms)
        );
    }
    let plot = args.out.join("demo.png");
    let estimates: Vec<(&str, &Trajectory)> = rows.iter().map(|(n, _, t)| (*n, t)).collect();
    plot_comparison(
        &plot,
        &ComparisonSpec {
            reference: &synth.groundtruth,
            estimates: &estimates,
            title: "synthetic walking_xyz: ground truth vs ORB-SLAM2 and semantic-flow",
        },
    )?;
    println!("\nplot: {}", plot.display());
    Ok(())
}
