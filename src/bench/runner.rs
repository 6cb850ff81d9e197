//! Runs the plan: each run a separate `sfgslam run ...` process (so a crash in one
//! cannot take the others down), N at a time, with a progress bar; or writes a Slurm
//! job array that runs the same command lines on a cluster.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use indicatif::{ProgressBar, ProgressStyle};
use serde::{Deserialize, Serialize};

use super::manifest::RunSpec;
use super::{io_err, BenchError};

/// Written into each run folder when the process has finished.
pub const RUN_RECORD: &str = "run.json";
pub const RUN_LOG: &str = "log.txt";

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct RunRecord {
    pub key: String,
    pub args: Vec<String>,
    pub exit_code: Option<i32>,
    pub seconds: f64,
}

impl RunRecord {
    pub fn succeeded(&self) -> bool {
        self.exit_code == Some(0)
    }
}

/// The record of a finished run whose key matches (a rerun skips it).
pub fn finished(run: &RunSpec) -> Option<RunRecord> {
    recorded(run).filter(|rec| rec.key == run.key)
}

/// The record in the run's folder, whatever build or inputs made it (what
/// `--collect-only` tabulates).
pub fn recorded(run: &RunSpec) -> Option<RunRecord> {
    let text = std::fs::read_to_string(run.dir.join(RUN_RECORD)).ok()?;
    serde_json::from_str(&text).ok()
}

/// Identifies the build of `exe` (size and modification time), part of every run key.
pub fn build_id(exe: &Path) -> String {
    let meta = std::fs::metadata(exe).ok();
    let mtime = meta
        .as_ref()
        .and_then(|m| m.modified().ok())
        .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
        .map_or(0, |d| d.as_secs());
    format!(
        "{}-{}-{}",
        env!("CARGO_PKG_VERSION"),
        meta.map_or(0, |m| m.len()),
        mtime
    )
}

/// Runs every run not finished yet, `jobs` at a time. Returns how many ran.
pub fn run_all(
    exe: &Path,
    runs: &[RunSpec],
    jobs: usize,
    quiet: bool,
) -> Result<usize, BenchError> {
    let todo: Vec<&RunSpec> = runs.iter().filter(|r| finished(r).is_none()).collect();
    let bar = if quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(runs.len() as u64)
    };
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} runs  {elapsed_precise}  {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar.inc((runs.len() - todo.len()) as u64);
    let next = AtomicUsize::new(0);
    let first_error: Mutex<Option<BenchError>> = Mutex::new(None);
    std::thread::scope(|scope| {
        for _ in 0..jobs.max(1) {
            scope.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::SeqCst);
                let Some(run) = todo.get(i) else { break };
                bar.set_message(run.label());
                if let Err(e) = run_one(exe, run) {
                    if let Ok(mut slot) = first_error.lock() {
                        slot.get_or_insert(e);
                    }
                }
                bar.inc(1);
            });
        }
    });
    bar.finish_and_clear();
    match first_error.into_inner().ok().flatten() {
        Some(e) => Err(e),
        None => Ok(todo.len()),
    }
}

/// One process; a failing run is recorded (exit code, log), not fatal to the bench.
fn run_one(exe: &Path, run: &RunSpec) -> Result<(), BenchError> {
    std::fs::create_dir_all(&run.dir).map_err(io_err(&run.dir))?;
    let log_path = run.dir.join(RUN_LOG);
    let log = std::fs::File::create(&log_path).map_err(io_err(&log_path))?;
    let log_err = log.try_clone().map_err(io_err(&log_path))?;
    let start = std::time::Instant::now();
    let status = Command::new(exe)
        .args(&run.args)
        .stdin(Stdio::null())
        .stdout(log)
        .stderr(log_err)
        .status()
        .map_err(|e| BenchError::Run {
            run: run.label(),
            message: format!("cannot start {}: {e}", exe.display()),
        })?;
    let rec = RunRecord {
        key: run.key.clone(),
        args: run.args.clone(),
        exit_code: status.code(),
        seconds: start.elapsed().as_secs_f64(),
    };
    let path = run.dir.join(RUN_RECORD);
    let text = serde_json::to_string_pretty(&rec).map_err(|e| BenchError::Run {
        run: run.label(),
        message: e.to_string(),
    })?;
    std::fs::write(&path, text).map_err(io_err(&path))
}

/// Writes `DIR/slurm/{jobs.txt, array.sbatch, collect.sh}`: one array task per run
/// (skipping finished ones at run time is the same key check), then the collect step.
pub fn emit_slurm(
    exe: &Path,
    manifest: &Path,
    out: &Path,
    runs: &[RunSpec],
    repeats: usize,
) -> Result<PathBuf, BenchError> {
    let dir = out.join("slurm");
    std::fs::create_dir_all(&dir).map_err(io_err(&dir))?;
    let quote = |s: &str| format!("'{}'", s.replace('\'', "'\\''"));
    let mut jobs = String::new();
    for r in runs {
        let args: Vec<String> = r.args.iter().map(|a| quote(a)).collect();
        jobs.push_str(&format!(
            "mkdir -p {dir} && {exe} {args} > {dir}/{log} 2>&1; echo '{{\"key\":\"{key}\",\"args\":[],\"exit_code\":'$?',\"seconds\":0}}' > {dir}/{rec}\n",
            dir = quote(&r.dir.display().to_string()),
            exe = quote(&exe.display().to_string()),
            args = args.join(" "),
            log = RUN_LOG,
            key = r.key,
            rec = RUN_RECORD,
        ));
    }
    let jobs_path = dir.join("jobs.txt");
    std::fs::write(&jobs_path, jobs).map_err(io_err(&jobs_path))?;
    let sbatch = format!(
        "#!/bin/bash\n#SBATCH --job-name=sfgslam-bench\n#SBATCH --array=0-{last}\n#SBATCH --cpus-per-task=2\n#SBATCH --time=02:00:00\n#SBATCH --output={slurm}/task-%a.out\n\
         # One benchmark run per array task; then run collect.sh (e.g. sbatch --dependency=afterany:JOBID collect.sh).\n\
         line=$(sed -n \"$((SLURM_ARRAY_TASK_ID + 1))p\" {jobs})\nbash -c \"$line\"\n",
        last = runs.len().saturating_sub(1),
        slurm = quote(&dir.display().to_string()),
        jobs = quote(&jobs_path.display().to_string()),
    );
    let sbatch_path = dir.join("array.sbatch");
    std::fs::write(&sbatch_path, sbatch).map_err(io_err(&sbatch_path))?;
    let collect = format!(
        "#!/bin/bash\n#SBATCH --job-name=sfgslam-collect\n# Evaluates the finished runs and writes the tables and plots.\n{exe} bench {manifest} --out {out} --repeats {repeats} --collect-only\n",
        exe = quote(&exe.display().to_string()),
        manifest = quote(&manifest.display().to_string()),
        out = quote(&out.display().to_string()),
    );
    let collect_path = dir.join("collect.sh");
    std::fs::write(&collect_path, collect).map_err(io_err(&collect_path))?;
    Ok(dir)
}
