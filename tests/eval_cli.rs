//! `sfgslam eval` through the built binary: the KITTI table row of the seed paper, the
//! JSON keys, the plot, and each bad input as a clear error with a non-zero exit.

use std::path::PathBuf;
use std::process::{Command, Output};

fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

fn sfgslam(args: &[&std::ffi::OsStr]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_sfgslam"))
        .arg("eval")
        .args(args)
        .output()
        .unwrap()
}

fn os<S: AsRef<std::ffi::OsStr> + ?Sized>(s: &S) -> &std::ffi::OsStr {
    s.as_ref()
}

fn fails_with(out: &Output, needles: &[&str]) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success(),
        "expected failure, got success: {err}"
    );
    assert!(
        !err.contains("panicked"),
        "a bad input must not panic: {err}"
    );
    for n in needles {
        assert!(err.contains(n), "stderr lacks {n:?}: {err}");
    }
}

#[test]
fn kitti_00_orb_slam2_row_of_the_paper() {
    let (gt, est) = (data("KITTI_00_gt.txt"), data("KITTI_00_ORB.txt"));
    let out = sfgslam(&[os("kitti"), os(&gt), os(&est)]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("t_rel 0.70 %"), "{text}");
    assert!(text.contains("r_rel 0.25 deg/100 m"), "{text}");
    assert!(text.contains("t_abs 1.30 m"), "{text}");

    let out = sfgslam(&[os("kitti"), os(&gt), os(&est), os("--json")]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let mut keys: Vec<&String> = v.as_object().unwrap().keys().collect();
    keys.sort();
    assert_eq!(
        keys,
        [
            "r_rel_deg_per_100m",
            "segments",
            "t_abs_rmse_m",
            "t_rel_percent"
        ]
    );
    assert!((v["t_rel_percent"].as_f64().unwrap() - 0.70).abs() < 0.005);
    assert!((v["r_rel_deg_per_100m"].as_f64().unwrap() - 0.25).abs() < 0.005);
    assert!((v["t_abs_rmse_m"].as_f64().unwrap() - 1.30).abs() < 0.005);
    // 4541 poses, a start every 10 frames, 8 lengths, minus those running past the end.
    let segments = v["segments"].as_u64().unwrap();
    assert!(segments > 3000 && segments <= 455 * 8, "{segments}");
}

#[test]
fn table_is_in_centimetres_for_tum() {
    let out = sfgslam(&[
        os("ape"),
        os("tum"),
        os(&data("fr2_desk_groundtruth.txt")),
        os(&data("fr2_desk_ORB.txt")),
        os("--align"),
    ]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    // evo: rmse 0.008118977562045396 m.
    let rmse_line = text
        .lines()
        .find(|l| l.trim_start().starts_with("rmse"))
        .unwrap();
    assert!(rmse_line.contains("0.811898 cm"), "{text}");
    let out = sfgslam(&[
        os("rpe"),
        os("tum"),
        os(&data("fr2_desk_groundtruth.txt")),
        os(&data("fr2_desk_ORB.txt")),
        os("--pose-relation"),
        os("angle"),
    ]);
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("deg/frame"), "{text}");
}

#[test]
fn plot_writes_a_png_of_both_trajectories() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("ape.png");
    let out = sfgslam(&[
        os("ape"),
        os("tum"),
        os(&data("freiburg1_xyz-groundtruth.txt")),
        os(&data("freiburg1_xyz-rgbdslam.txt")),
        os("--align"),
        os("--plot"),
        os(&png),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let img = image::open(&png).unwrap().to_rgb8();
    assert_eq!(img.dimensions(), (1000, 860));
    // The dashed ground truth is black, the estimate coloured: both must be present.
    let black = img.pixels().filter(|p| p.0 == [0, 0, 0]).count();
    let coloured = img
        .pixels()
        .filter(|p| {
            let [r, g, b] = p.0.map(i32::from);
            (r - g).abs() > 80 || (g - b).abs() > 80 || (r - b).abs() > 80
        })
        .count();
    assert!(black > 2000, "{black} black pixels");
    assert!(coloured > 2000, "{coloured} coloured pixels");
}

#[test]
fn empty_file_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let empty = dir.path().join("empty.txt");
    std::fs::write(&empty, "# only a comment\n").unwrap();
    let out = sfgslam(&[
        os("ape"),
        os("tum"),
        os(&data("fr2_desk_groundtruth.txt")),
        os(&empty),
    ]);
    fails_with(&out, &["empty.txt", "no poses"]);
}

#[test]
fn wrong_column_count_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.txt");
    std::fs::write(&bad, "1.0 0 0 0 0 0 0 1\n2.0 0 0 0 0 0 1\n").unwrap();
    let out = sfgslam(&[
        os("ape"),
        os("tum"),
        os(&data("fr2_desk_groundtruth.txt")),
        os(&bad),
    ]);
    fails_with(&out, &["bad.txt:2", "expected 8 columns, found 7"]);
    let out = sfgslam(&[os("kitti"), os(&bad), os(&bad)]);
    fails_with(&out, &["bad.txt:1", "expected 12 columns"]);
}

#[test]
fn no_overlapping_stamps_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let shifted = dir.path().join("shifted.txt");
    // The fr1/xyz estimate moved one hour later: no stamp within 0.01 s.
    let text = std::fs::read_to_string(data("freiburg1_xyz-rgbdslam.txt")).unwrap();
    let moved: String = text
        .lines()
        .filter(|l| !l.starts_with('#'))
        .map(|l| {
            let (t, rest) = l.split_once(' ').unwrap();
            format!("{:.6} {rest}\n", t.parse::<f64>().unwrap() + 3600.0)
        })
        .collect();
    std::fs::write(&shifted, moved).unwrap();
    let gt = data("freiburg1_xyz-groundtruth.txt");
    let out = sfgslam(&[os("ape"), os("tum"), os(&gt), os(&shifted)]);
    fails_with(&out, &["shifted.txt", "no overlapping time stamps"]);
    // The same file with the offset given back associates again.
    let out = sfgslam(&[
        os("ape"),
        os("tum"),
        os(&gt),
        os(&shifted),
        os("--t-offset"),
        os("-3600"),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn kitti_pose_count_mismatch_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let short = dir.path().join("short.txt");
    let text = std::fs::read_to_string(data("KITTI_00_ORB.txt")).unwrap();
    let head: String = text.lines().take(4000).map(|l| format!("{l}\n")).collect();
    std::fs::write(&short, head).unwrap();
    let gt = data("KITTI_00_gt.txt");
    let out = sfgslam(&[os("kitti"), os(&gt), os(&short)]);
    fails_with(&out, &["short.txt", "pose count mismatch", "4541", "4000"]);
    let out = sfgslam(&[os("ape"), os("kitti"), os(&gt), os(&short)]);
    fails_with(&out, &["pose count mismatch"]);
}

#[test]
fn missing_file_is_an_error() {
    let out = sfgslam(&[
        os("rpe"),
        os("tum"),
        os("/nonexistent/gt.txt"),
        os("/nonexistent/est.txt"),
    ]);
    fails_with(&out, &["/nonexistent/gt.txt"]);
}

#[test]
fn command_line_definition_is_consistent() {
    // clap checks flag clashes (short names of the flattened APE options and the RPE
    // options) only when asked.
    use clap::CommandFactory;
    sfgslam::cli::Cli::command().debug_assert();
}
