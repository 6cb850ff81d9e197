//! Collects finished runs into `results.csv`, `results.json` and `table.md`: one
//! Markdown table per metric, sequences as rows and variants as columns like the
//! paper's tables, each cell the median over repeats, the best of each row in bold.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::Serialize;

use super::manifest::{sanitize, Manifest, RunSpec, SequenceFormat};
use super::metrics::{aligned, evaluate, trajectory_file, Metrics, CAMERA_TRAJECTORY};
use super::runner::recorded;
use super::{io_err, BenchError};
use crate::eval::plot::{plot_comparison, ComparisonSpec};
use crate::eval::{align, Alignment};
use crate::trajectory::Trajectory;

#[derive(Debug, Clone, Serialize)]
pub struct RunResult {
    pub sequence: String,
    pub variant: String,
    pub repeat: usize,
    /// "ok", or why there are no figures.
    pub status: String,
    #[serde(flatten)]
    pub metrics: Metrics,
}

/// A metric column: its name, unit, and how to read it from [`Metrics`].
struct MetricDef {
    title: &'static str,
    get: fn(&Metrics) -> Option<f64>,
}

/// Time, next to accuracy in every table family: a change to the pipeline is judged on
/// both.
const TIME_METRICS: [MetricDef; 2] = [
    MetricDef {
        title: "wall time per frame (ms)",
        get: |m| m.wall_ms_per_frame,
    },
    MetricDef {
        title: "median tracking time (ms)",
        get: |m| m.median_ms,
    },
];

const TUM_METRICS: [MetricDef; 3] = [
    MetricDef {
        title: "APE RMSE (cm)",
        get: |m| m.ape_cm,
    },
    MetricDef {
        title: "RPE translation RMSE (cm/frame)",
        get: |m| m.rpe_t_cm,
    },
    MetricDef {
        title: "RPE rotation RMSE (deg/frame)",
        get: |m| m.rpe_r_deg,
    },
];

const KITTI_METRICS: [MetricDef; 3] = [
    MetricDef {
        title: "t_rel (%)",
        get: |m| m.t_rel_percent,
    },
    MetricDef {
        title: "r_rel (deg/100 m)",
        get: |m| m.r_rel_deg_per_100m,
    },
    MetricDef {
        title: "t_abs (m)",
        get: |m| m.t_abs_m,
    },
];

/// Evaluates every run of the plan (finished or not; by the record in its folder).
pub fn collect(runs: &[RunSpec]) -> Vec<RunResult> {
    runs.iter()
        .map(|r| {
            let (status, metrics) = match recorded(r) {
                None => ("not run".to_string(), Metrics::default()),
                Some(rec) if !rec.succeeded() && !r.dir.join(CAMERA_TRAJECTORY).exists() => (
                    format!("failed (exit {:?}, see log.txt)", rec.exit_code),
                    Metrics::default(),
                ),
                Some(rec) => {
                    let mono = r.sequence.sensor() == "mono";
                    let timed = |mut m: Metrics| {
                        m.set_wall(rec.seconds);
                        m
                    };
                    match evaluate(r.sequence.format, mono, &r.sequence.groundtruth, &r.dir) {
                        Ok(m) if rec.succeeded() => ("ok".to_string(), timed(m)),
                        Ok(m) => (format!("partial (exit {:?})", rec.exit_code), timed(m)),
                        Err(e) => (format!("not evaluated: {e}"), Metrics::default()),
                    }
                }
            };
            RunResult {
                sequence: r.sequence.name.clone(),
                variant: r.variant.name.clone(),
                repeat: r.repeat,
                status,
                metrics,
            }
        })
        .collect()
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    })
}

/// Median of a metric over the repeats of (sequence, variant).
pub fn medians(
    results: &[RunResult],
    get: fn(&Metrics) -> Option<f64>,
) -> BTreeMap<(String, String), f64> {
    let mut groups: BTreeMap<(String, String), Vec<f64>> = BTreeMap::new();
    for r in results {
        if let Some(v) = get(&r.metrics) {
            groups
                .entry((r.sequence.clone(), r.variant.clone()))
                .or_default()
                .push(v);
        }
    }
    groups
        .into_iter()
        .filter_map(|(k, v)| median(v).map(|m| (k, m)))
        .collect()
}

/// The Markdown tables.
pub fn markdown(manifest: &Manifest, results: &[RunResult]) -> String {
    let mut out = String::new();
    let variants: Vec<&str> = manifest.variants.iter().map(|v| v.name.as_str()).collect();
    for (family, defs) in [("TUM / EuRoC", &TUM_METRICS), ("KITTI", &KITTI_METRICS)] {
        let seqs: Vec<&str> = manifest
            .sequences
            .iter()
            .filter(|s| (s.format == SequenceFormat::Kitti) == (family == "KITTI"))
            .map(|s| s.name.as_str())
            .collect();
        if seqs.is_empty() {
            continue;
        }
        for def in defs.iter().chain(TIME_METRICS.iter()) {
            let med = medians(results, def.get);
            let _ = writeln!(
                out,
                "### {family}: {} (median over repeats; best in bold)\n",
                def.title
            );
            let _ = writeln!(out, "| sequence | {} |", variants.join(" | "));
            let _ = writeln!(out, "|---|{}", "---:|".repeat(variants.len()));
            for s in &seqs {
                let cells: Vec<Option<f64>> = variants
                    .iter()
                    .map(|v| med.get(&(s.to_string(), v.to_string())).copied())
                    .collect();
                let best = cells
                    .iter()
                    .flatten()
                    .copied()
                    .fold(f64::INFINITY, f64::min);
                let row: Vec<String> = cells
                    .iter()
                    .map(|c| match c {
                        Some(v) if *v == best => format!("**{v:.3}**"),
                        Some(v) => format!("{v:.3}"),
                        None => "fail".to_string(),
                    })
                    .collect();
                let _ = writeln!(out, "| {s} | {} |", row.join(" | "));
            }
            out.push('\n');
        }
    }
    out
}

fn csv_field(v: Option<f64>) -> String {
    v.map(|x| format!("{x:.6}")).unwrap_or_default()
}

/// Writes `results.csv`, `results.json` and `table.md` into `out`; returns the table.
pub fn write_reports(
    out: &Path,
    manifest: &Manifest,
    results: &[RunResult],
) -> Result<String, BenchError> {
    let mut csv = String::from("sequence,variant,repeat,status,ape_cm,rpe_t_cm,rpe_r_deg,t_rel_percent,r_rel_deg_per_100m,t_abs_m,tracked,median_ms,wall_s,wall_ms_per_frame\n");
    for r in results {
        let m = &r.metrics;
        let _ = writeln!(
            csv,
            "\"{}\",\"{}\",{},\"{}\",{},{},{},{},{},{},{},{},{},{}",
            r.sequence.replace('"', "'"),
            r.variant.replace('"', "'"),
            r.repeat,
            r.status.replace('"', "'"),
            csv_field(m.ape_cm),
            csv_field(m.rpe_t_cm),
            csv_field(m.rpe_r_deg),
            csv_field(m.t_rel_percent),
            csv_field(m.r_rel_deg_per_100m),
            csv_field(m.t_abs_m),
            csv_field(m.tracked),
            csv_field(m.median_ms),
            csv_field(m.wall_s),
            csv_field(m.wall_ms_per_frame),
        );
    }
    let write = |name: &str, text: &str| -> Result<(), BenchError> {
        let p = out.join(name);
        std::fs::write(&p, text).map_err(io_err(&p))
    };
    write("results.csv", &csv)?;
    let json = serde_json::to_string_pretty(results).map_err(|e| BenchError::Run {
        run: "results.json".into(),
        message: e.to_string(),
    })?;
    write("results.json", &json)?;
    let table = markdown(manifest, results);
    write("table.md", &table)?;
    Ok(table)
}

/// One plot per sequence, `DIR/plots/<sequence>.png`: the ground truth and, for each
/// variant, its first finished repeat, aligned as it is evaluated.
pub fn write_plots(
    out: &Path,
    manifest: &Manifest,
    runs: &[RunSpec],
) -> Result<Vec<PathBuf>, BenchError> {
    let dir = out.join("plots");
    std::fs::create_dir_all(&dir).map_err(io_err(&dir))?;
    let mut written = Vec::new();
    for s in &manifest.sequences {
        let gt = match s.format {
            SequenceFormat::Kitti => Trajectory::read_kitti(&s.groundtruth),
            SequenceFormat::Tum => Trajectory::read_tum(&s.groundtruth),
            SequenceFormat::Euroc => Trajectory::read_euroc_csv(&s.groundtruth),
        };
        let Ok(gt) = gt else { continue };
        let mut series: Vec<(String, Trajectory)> = Vec::new();
        for v in &manifest.variants {
            let run = runs.iter().find(|r| {
                r.sequence.name == s.name
                    && r.variant.name == v.name
                    && recorded(r).is_some()
                    && r.dir.join(CAMERA_TRAJECTORY).is_file()
            });
            let Some(run) = run else { continue };
            let est_path = run.dir.join(trajectory_file(s.sensor() == "mono"));
            let est = match s.format {
                SequenceFormat::Kitti => {
                    Trajectory::read_kitti(&est_path).ok().and_then(|mut e| {
                        align::align_trajectory(&mut e, &gt, Alignment::Se3)
                            .ok()
                            .map(|_| e)
                    })
                }
                _ => Trajectory::read_tum(&est_path)
                    .ok()
                    .and_then(|e| aligned(&gt, &e, s.sensor() == "mono").ok().map(|(_, e)| e)),
            };
            if let Some(est) = est {
                series.push((v.name.clone(), est));
            }
        }
        if series.is_empty() {
            continue;
        }
        let estimates: Vec<(&str, &Trajectory)> =
            series.iter().map(|(n, t)| (n.as_str(), t)).collect();
        let path = dir.join(format!("{}.png", sanitize(&s.name)));
        plot_comparison(
            &path,
            &ComparisonSpec {
                reference: &gt,
                estimates: &estimates,
                title: &s.name,
            },
        )?;
        written.push(path);
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn result(seq: &str, var: &str, rep: usize, ape: Option<f64>) -> RunResult {
        RunResult {
            sequence: seq.into(),
            variant: var.into(),
            repeat: rep,
            status: "ok".into(),
            metrics: Metrics {
                ape_cm: ape,
                ..Metrics::default()
            },
        }
    }

    #[test]
    fn table_takes_medians_and_bolds_the_best() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("m.toml");
        std::fs::write(
            &p,
            "variants = [\"off\", \"semantic-flow\"]\n[[sequence]]\nname = \"w\"\nformat = \"tum\"\npath = \"s\"\nsettings = \"s.yaml\"\nassociations = \"a.txt\"\ngroundtruth = \"g.txt\"\n",
        )
        .unwrap();
        let m = Manifest::load(&p).unwrap();
        let results = vec![
            result("w", "off", 0, Some(30.0)),
            result("w", "off", 1, Some(10.0)),
            result("w", "off", 2, Some(20.0)),
            result("w", "semantic-flow", 0, Some(2.0)),
            result("w", "semantic-flow", 1, None),
            result("w", "semantic-flow", 2, Some(4.0)),
        ];
        let t = markdown(&m, &results);
        assert!(t.contains("| w | 20.000 | **3.000** |"), "{t}");
    }
}
