//! `sfgslam eval`: APE, RPE (evo's semantics) and the KITTI devkit metric.
//!
//! `eval ape FORMAT GT EST` and `eval rpe FORMAT GT EST` take evo's options with the
//! same defaults (`--t-max-diff 0.01`, `--pose-relation trans`, `--delta 1
//! --delta-unit f`); `eval kitti GT EST` prints t_rel, r_rel and t_abs. `--json` prints
//! one JSON object in metres / degrees; without it a short table in the units papers
//! use (TUM and EuRoC: cm, cm/frame, deg/frame; KITTI: m, %, deg/100 m).

use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::{Args, Subcommand};

use crate::eval::align::{align_trajectory, Alignment};
use crate::eval::ape::ape_errors;
use crate::eval::assoc::{associate, DEFAULT_T_MAX_DIFF};
use crate::eval::kitti::{kitti_metric, LENGTHS_M, STEP_FRAMES};
use crate::eval::plot::{plot_trajectories, PlotSpec};
use crate::eval::rpe::{rpe_errors, DeltaUnit, RpeOptions, DEFAULT_REL_TOL};
use crate::eval::stats::Stats;
use crate::eval::{EvalError, PoseRelation};
use crate::trajectory::{Format, Trajectory};

/// Centimetres per metre, for the TUM / EuRoC tables.
const CM_PER_M: f64 = 100.0;

#[derive(Debug, Args)]
pub struct EvalArgs {
    #[command(subcommand)]
    pub command: EvalCommand,
}

#[derive(Debug, Subcommand)]
pub enum EvalCommand {
    /// Absolute pose error (as `evo_ape`).
    Ape(ApeArgs),
    /// Relative pose error (as `evo_rpe`).
    Rpe(RpeArgs),
    /// KITTI odometry devkit metric (t_rel, r_rel) and SE(3)-aligned t_abs.
    Kitti(KittiArgs),
    /// Motion masks against a synthetic sequence's per-object ground truth: movers
    /// covered, runs of misses, static objects flagged.
    Masks(MasksEvalArgs),
}

#[derive(Debug, Args)]
pub struct MasksEvalArgs {
    /// The ground-truth folder `sfgslam synth` writes (`gt/`: instances/, objects.json).
    pub gt: PathBuf,
    /// Masks, `<stem>.png` with non-zero on masked pixels (what `sfgslam masks` writes).
    pub masks: PathBuf,
    /// Frames left out at the start (the first has no flow partner).
    #[arg(long, default_value_t = 1)]
    pub skip: usize,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct ApeArgs {
    /// File format: tum, kitti, or euroc (ground truth csv + TUM estimate).
    #[arg(value_enum)]
    pub format: Format,
    /// Ground-truth (reference) trajectory.
    pub gt: PathBuf,
    /// Estimated trajectory.
    pub est: PathBuf,
    /// Maximum time difference when associating stamps, seconds.
    #[arg(long, default_value_t = DEFAULT_T_MAX_DIFF)]
    pub t_max_diff: f64,
    /// Time offset added to the estimate's stamps for association, seconds.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub t_offset: f64,
    /// Umeyama SE(3) alignment of the estimate onto the ground truth.
    #[arg(short = 'a', long)]
    pub align: bool,
    /// With --align: Sim(3); alone: scale only.
    #[arg(short = 's', long)]
    pub correct_scale: bool,
    /// Which part of the pose error to measure.
    #[arg(short = 'r', long, value_enum, default_value_t = PoseRelation::Trans)]
    pub pose_relation: PoseRelation,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Write a PNG of both trajectories, coloured by error.
    #[arg(long, value_name = "FILE.png")]
    pub plot: Option<PathBuf>,
}

#[derive(Debug, Args)]
pub struct RpeArgs {
    #[command(flatten)]
    pub common: ApeArgs,
    /// Distance between the poses of a pair, in --delta-unit.
    #[arg(short = 'd', long, default_value_t = 1.0)]
    pub delta: f64,
    /// Unit of --delta: f (frames), m (metres), s (seconds), d (degrees), r (radians).
    #[arg(short = 'u', long, value_enum, default_value_t = DeltaUnit::Frames)]
    pub delta_unit: DeltaUnit,
    /// Use every pair at distance delta, not consecutive pairs.
    #[arg(long)]
    pub all_pairs: bool,
    /// Relative tolerance of delta in --all-pairs mode.
    #[arg(short = 't', long, default_value_t = DEFAULT_REL_TOL)]
    pub delta_tol: f64,
}

#[derive(Debug, Args)]
pub struct KittiArgs {
    /// Ground-truth poses (KITTI format).
    pub gt: PathBuf,
    /// Estimated poses (KITTI format, one per ground-truth line).
    pub est: PathBuf,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Write a PNG of both trajectories, coloured by the aligned position error.
    #[arg(long, value_name = "FILE.png")]
    pub plot: Option<PathBuf>,
}

pub fn run(args: &EvalArgs) -> anyhow::Result<()> {
    match &args.command {
        EvalCommand::Ape(a) => run_ape(a),
        EvalCommand::Rpe(a) => run_rpe(a),
        EvalCommand::Kitti(a) => run_kitti(a),
        EvalCommand::Masks(a) => run_masks(a),
    }
}

fn run_masks(a: &MasksEvalArgs) -> anyhow::Result<()> {
    let r = crate::eval::masks::score_folder(&a.gt, &a.masks, a.skip)?;
    if a.json {
        return print_json(&r);
    }
    println!("| object | class | kind | frames | masked | share | longest miss run |");
    println!("|---:|---|---|---:|---:|---:|---:|");
    for o in &r.objects {
        println!(
            "| {} | {} | {} | {} | {} | {:.3} | {} |",
            o.id,
            o.class,
            o.kind,
            o.frames,
            o.masked,
            o.share(),
            o.longest_miss_run
        );
    }
    println!(
        "movers: lowest coverage {:.3}, longest miss run {}; statics: highest flag share {:.3}",
        r.min_mover_share, r.max_miss_run, r.max_static_share
    );
    Ok(())
}

/// The pairs of the inputs after loading, association (or count check) and alignment.
struct Prepared {
    reference: Trajectory,
    estimate: Trajectory,
    n_reference: usize,
    n_estimate: usize,
}

fn prepare(a: &ApeArgs) -> anyhow::Result<Prepared> {
    let reference = Trajectory::read_reference(a.format, &a.gt)?;
    let estimate = Trajectory::read_estimate(a.format, &a.est)?;
    let (n_reference, n_estimate) = (reference.len(), estimate.len());
    let context = || format!("{} vs {}", a.gt.display(), a.est.display());
    let (reference, mut estimate) = if a.format == Format::Kitti {
        if n_reference != n_estimate {
            return Err(EvalError::CountMismatch {
                reference: n_reference,
                estimate: n_estimate,
            })
            .with_context(context);
        }
        (reference, estimate)
    } else {
        associate(&reference, &estimate, a.t_max_diff, a.t_offset).with_context(context)?
    };
    align_trajectory(
        &mut estimate,
        &reference,
        Alignment::from_flags(a.align, a.correct_scale),
    )
    .with_context(context)?;
    Ok(Prepared {
        reference,
        estimate,
        n_reference,
        n_estimate,
    })
}

fn alignment_name(a: &ApeArgs) -> &'static str {
    match Alignment::from_flags(a.align, a.correct_scale) {
        Alignment::None => "not aligned",
        Alignment::Se3 => "SE(3) Umeyama alignment",
        Alignment::Sim3 => "Sim(3) Umeyama alignment",
        Alignment::Scale => "scale corrected",
    }
}

/// Factor and unit for the table: cm for TUM / EuRoC translations, m for KITTI.
fn display_unit(format: Format, relation: PoseRelation) -> (f64, &'static str) {
    match (relation, format) {
        (PoseRelation::Trans, Format::Kitti) => (1.0, "m"),
        (PoseRelation::Trans, _) => (CM_PER_M, "cm"),
        (PoseRelation::Angle, _) => (1.0, "deg"),
        _ => (1.0, ""),
    }
}

fn relation_name(r: PoseRelation) -> &'static str {
    match r {
        PoseRelation::Trans => "translation part",
        PoseRelation::Rot => "rotation part",
        PoseRelation::Angle => "rotation angle",
        PoseRelation::Full => "full transformation",
    }
}

fn print_stats(heading: &str, p: &Prepared, a: &ApeArgs, stats: &Stats, factor: f64, unit: &str) {
    println!("{heading}");
    println!(
        "reference {} ({} poses), estimate {} ({} poses), {}",
        a.gt.display(),
        p.n_reference,
        a.est.display(),
        p.n_estimate,
        alignment_name(a)
    );
    let s = stats.scaled(factor);
    for (name, v) in [
        ("rmse", s.rmse),
        ("mean", s.mean),
        ("median", s.median),
        ("std", s.std),
        ("min", s.min),
        ("max", s.max),
        ("sse", s.sse),
    ] {
        let unit = match (name, unit.is_empty()) {
            ("sse", false) => format!("({unit})^2"),
            _ => unit.to_string(),
        };
        println!("  {name:<7}{v:>12.6} {unit}");
    }
    println!("  {:<7}{:>12}", "n", s.n);
}

fn print_json<T: serde::Serialize>(value: &T) -> anyhow::Result<()> {
    println!("{}", serde_json::to_string(value)?);
    Ok(())
}

fn plot(
    path: &Path,
    reference: &Trajectory,
    estimate: &Trajectory,
    errors: &[f64],
    unit: &str,
    title: &str,
) -> anyhow::Result<()> {
    let spec = PlotSpec {
        reference,
        estimate,
        errors,
        error_unit: unit,
        title,
    };
    plot_trajectories(path, &spec)?;
    Ok(())
}

fn run_ape(a: &ApeArgs) -> anyhow::Result<()> {
    let p = prepare(a)?;
    let errors = ape_errors(&p.reference, &p.estimate, a.pose_relation)?;
    let stats = Stats::from_errors(&errors)?;
    let (factor, unit) = display_unit(a.format, a.pose_relation);
    let heading = format!("APE w.r.t. {}", relation_name(a.pose_relation));
    if a.json {
        print_json(&stats)?;
    } else {
        print_stats(&heading, &p, a, &stats, factor, unit);
    }
    if let Some(path) = &a.plot {
        let shown: Vec<f64> = errors.iter().map(|e| e * factor).collect();
        plot(path, &p.reference, &p.estimate, &shown, unit, &heading)?;
    }
    Ok(())
}

fn run_rpe(r: &RpeArgs) -> anyhow::Result<()> {
    let a = &r.common;
    let p = prepare(a)?;
    let opts = RpeOptions {
        delta: r.delta,
        unit: r.delta_unit,
        all_pairs: r.all_pairs,
        rel_tol: r.delta_tol,
    };
    let (errors, pairs) = rpe_errors(&p.reference, &p.estimate, a.pose_relation, &opts)
        .with_context(|| format!("{} vs {}", a.gt.display(), a.est.display()))?;
    let stats = Stats::from_errors(&errors)?;
    let (factor, unit) = display_unit(a.format, a.pose_relation);
    let per = if r.delta == 1.0 {
        format!("/{}", r.delta_unit.short())
    } else {
        format!(" per {} {}", r.delta, r.delta_unit.short())
    };
    let unit = format!("{unit}{per}");
    let heading = format!(
        "RPE w.r.t. {}, delta {} {}, {} pairs",
        relation_name(a.pose_relation),
        r.delta,
        r.delta_unit.short(),
        if r.all_pairs { "all" } else { "consecutive" }
    );
    if a.json {
        print_json(&stats)?;
    } else {
        print_stats(&heading, &p, a, &stats, factor, &unit);
    }
    if let Some(path) = &a.plot {
        let mut shown = vec![f64::NAN; p.estimate.len()];
        for (&(_, j), e) in pairs.iter().zip(&errors) {
            shown[j] = e * factor;
        }
        plot(path, &p.reference, &p.estimate, &shown, &unit, &heading)?;
    }
    Ok(())
}

fn run_kitti(k: &KittiArgs) -> anyhow::Result<()> {
    let gt = Trajectory::read_kitti(&k.gt)?;
    let est = Trajectory::read_kitti(&k.est)?;
    let context = || format!("{} vs {}", k.gt.display(), k.est.display());
    let result = kitti_metric(&gt, &est).with_context(context)?;
    if k.json {
        print_json(&result)?;
    } else {
        println!(
            "KITTI odometry metric: {} poses, {} segments of {}..{} m every {} frames",
            gt.len(),
            result.segments,
            LENGTHS_M[0],
            LENGTHS_M[LENGTHS_M.len() - 1],
            STEP_FRAMES
        );
        println!("  t_rel {:.2} %", result.t_rel_percent);
        println!("  r_rel {:.2} deg/100 m", result.r_rel_deg_per_100m);
        println!(
            "  t_abs {:.2} m (SE(3)-aligned translation RMSE)",
            result.t_abs_rmse_m
        );
    }
    if let Some(path) = &k.plot {
        let mut aligned = est.clone();
        align_trajectory(&mut aligned, &gt, Alignment::Se3).with_context(context)?;
        let errors = ape_errors(&gt, &aligned, PoseRelation::Trans)?;
        plot(
            path,
            &gt,
            &aligned,
            &errors,
            "m",
            "KITTI: SE(3)-aligned estimate",
        )?;
    }
    Ok(())
}
