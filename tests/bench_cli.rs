//! `sfgslam bench` end to end on a tiny synthetic manifest: runs as processes, tables,
//! plots, and a rerun that keeps finished runs.

use std::process::Command;

use sfgslam::synth::{render_tum, TumPreset};

#[test]
fn bench_runs_tabulates_and_skips_finished_runs() {
    let dir = tempfile::tempdir().unwrap();
    let seq = dir.path().join("walk");
    render_tum(TumPreset::WalkingXyz, 20, 9, &seq).unwrap();
    let manifest = dir.path().join("bench.toml");
    std::fs::write(
        &manifest,
        format!(
            "variants = [\"off\", \"semantic\"]\n\n[[sequence]]\nname = \"synth/walk\"\nformat = \"tum\"\npath = \"walk\"\nsettings = \"walk/settings.yaml\"\nassociations = \"associations.txt\"\ngroundtruth = \"groundtruth.txt\"\nargs = [\"--instances\", \"{}\"]\n",
            seq.join("gt/instances").display()
        ),
    )
    .unwrap();
    let out = dir.path().join("out");
    let bench = |extra: &[&str]| {
        let o = Command::new(env!("CARGO_BIN_EXE_sfgslam"))
            .arg("bench")
            .arg(&manifest)
            .arg("--out")
            .arg(&out)
            .args(["--repeats", "1", "--jobs", "2"])
            .args(extra)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8_lossy(&o.stdout).to_string()
    };
    let first = bench(&[]);
    assert!(first.contains("2 runs executed, 0 kept"), "{first}");
    let csv = std::fs::read_to_string(out.join("results.csv")).unwrap();
    assert_eq!(csv.lines().count(), 3, "{csv}");
    assert_eq!(csv.matches(",\"ok\",").count(), 2, "{csv}");
    let table = std::fs::read_to_string(out.join("table.md")).unwrap();
    assert!(
        table.contains("| synth/walk |") && table.contains("**"),
        "{table}"
    );
    assert!(out.join("results.json").is_file());
    assert!(out.join("plots/synth_walk.png").is_file());
    let again = bench(&[]);
    assert!(again.contains("0 runs executed, 2 kept"), "{again}");
    bench(&["--emit", "slurm"]);
    let jobs = std::fs::read_to_string(out.join("slurm/jobs.txt")).unwrap();
    assert_eq!(jobs.lines().count(), 2);
    assert!(std::fs::read_to_string(out.join("slurm/array.sbatch"))
        .unwrap()
        .contains("--array=0-1"));
}
