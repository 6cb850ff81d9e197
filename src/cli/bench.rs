//! `sfgslam bench MANIFEST.toml --out DIR [--jobs N] [--repeats R]`.

use std::path::PathBuf;

use anyhow::Context;
use clap::{Args, ValueEnum};

use crate::bench::manifest::{plan, Manifest};
use crate::bench::{report, runner};

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Emit {
    /// A Slurm job array plus the collect step, instead of running here.
    Slurm,
}

#[derive(Debug, Args)]
pub struct BenchArgs {
    pub manifest: PathBuf,
    #[arg(long)]
    pub out: PathBuf,
    /// Runs at a time (default: half the cores, at least 1: each run uses two threads).
    #[arg(long)]
    pub jobs: Option<usize>,
    #[arg(long, default_value_t = 3)]
    pub repeats: usize,
    #[arg(long, value_enum)]
    pub emit: Option<Emit>,
    /// Only evaluate finished runs and write the tables.
    #[arg(long)]
    pub collect_only: bool,
}

pub fn run(args: &BenchArgs) -> anyhow::Result<()> {
    let manifest = Manifest::load(&args.manifest)?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("{}: cannot create", args.out.display()))?;
    let exe = std::env::current_exe().context("cannot find the sfgslam executable")?;
    let runs = plan(
        &manifest,
        args.repeats.max(1),
        &args.out,
        &runner::build_id(&exe),
    );
    if args.emit == Some(Emit::Slurm) {
        let dir = runner::emit_slurm(&exe, &args.manifest, &args.out, &runs, args.repeats)?;
        println!(
            "{} runs: sbatch {}/array.sbatch, then {}/collect.sh",
            runs.len(),
            dir.display(),
            dir.display()
        );
        return Ok(());
    }
    if !args.collect_only {
        let cores = std::thread::available_parallelism().map_or(2, |n| n.get());
        let jobs = args.jobs.unwrap_or((cores / 2).max(1));
        let ran = runner::run_all(&exe, &runs, jobs, false)?;
        println!(
            "{ran} runs executed, {} kept from earlier",
            runs.len() - ran
        );
    }
    let results = report::collect(&runs);
    let table = report::write_reports(&args.out, &manifest, &results)?;
    println!("{table}");
    for p in report::write_plots(&args.out, &manifest, &runs)? {
        println!("plot: {}", p.display());
    }
    let failed = results.iter().filter(|r| r.status != "ok").count();
    if failed > 0 {
        println!(
            "{failed} of {} runs have no complete result (see results.csv)",
            results.len()
        );
    }
    Ok(())
}
