//! APE and RPE against evo 1.38.1 on the real trajectories in tests/data.
//!
//! Every constant below was produced by running evo (`pip install evo` into a throwaway
//! venv, version 1.38.1) in tests/data with the command in the comment, default
//! `--t_max_diff 0.01`, reading `stats.json` of `--save_results` (full double precision)
//! and the length of `error_array.npy` for `n`. `sfgslam eval ... --json` must agree to
//! 1e-6 relative for rmse, mean, median, std and max, and exactly for the pair count.

use std::path::PathBuf;
use std::process::Command;

/// Relative agreement required with evo.
const REL_TOL: f64 = 1e-6;

struct EvoFigures {
    rmse: f64,
    mean: f64,
    median: f64,
    std: f64,
    max: f64,
    n: u64,
}

fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(name)
}

fn sfgslam_json(args: &[&str]) -> serde_json::Value {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_sfgslam"));
    cmd.arg("eval");
    for (i, a) in args.iter().enumerate() {
        // Positional 2 and 3 are the files.
        if i == 2 || i == 3 {
            cmd.arg(data(a));
        } else {
            cmd.arg(a);
        }
    }
    let out = cmd.arg("--json").output().unwrap();
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

fn check(args: &[&str], evo: EvoFigures) {
    let v = sfgslam_json(args);
    let keys: Vec<&str> = v.as_object().unwrap().keys().map(|k| k.as_str()).collect();
    let mut sorted = keys.clone();
    sorted.sort();
    assert_eq!(
        sorted,
        ["max", "mean", "median", "min", "n", "rmse", "sse", "std"]
    );
    assert_eq!(v["n"].as_u64().unwrap(), evo.n, "{args:?}: pair count");
    for (key, want) in [
        ("rmse", evo.rmse),
        ("mean", evo.mean),
        ("median", evo.median),
        ("std", evo.std),
        ("max", evo.max),
    ] {
        let got = v[key].as_f64().unwrap();
        assert!(
            ((got - want) / want).abs() < REL_TOL,
            "{args:?}: {key} {got} vs evo {want}"
        );
    }
}

#[test]
fn fr2_desk_ape_se3() {
    // evo_ape tum fr2_desk_groundtruth.txt fr2_desk_ORB.txt --align
    check(
        &[
            "ape",
            "tum",
            "fr2_desk_groundtruth.txt",
            "fr2_desk_ORB.txt",
            "--align",
        ],
        EvoFigures {
            rmse: 0.008118977562045396,
            mean: 0.007491776870216619,
            median: 0.0074146298293173854,
            std: 0.0031290695070394156,
            max: 0.024299593694385224,
            n: 2174,
        },
    );
}

#[test]
fn fr2_desk_ape_sim3() {
    // evo_ape tum fr2_desk_groundtruth.txt fr2_desk_ORB.txt --align --correct_scale
    check(
        &[
            "ape",
            "tum",
            "fr2_desk_groundtruth.txt",
            "fr2_desk_ORB.txt",
            "--align",
            "--correct-scale",
        ],
        EvoFigures {
            rmse: 0.006123163030157291,
            mean: 0.005586197318706158,
            median: 0.005305225075852879,
            std: 0.0025074937707530087,
            max: 0.021476785562787627,
            n: 2174,
        },
    );
}

#[test]
fn fr2_desk_rpe_1_frame() {
    // evo_rpe tum fr2_desk_groundtruth.txt fr2_desk_ORB.txt --delta 1 --delta_unit f
    check(
        &[
            "rpe",
            "tum",
            "fr2_desk_groundtruth.txt",
            "fr2_desk_ORB.txt",
            "--delta",
            "1",
            "--delta-unit",
            "f",
        ],
        EvoFigures {
            rmse: 0.0034903213747872943,
            mean: 0.003038087417500967,
            median: 0.002750288386204023,
            std: 0.0017182456584898947,
            max: 0.01948467892016712,
            n: 2173,
        },
    );
}

#[test]
fn fr2_desk_rpe_1_metre() {
    // evo_rpe tum fr2_desk_groundtruth.txt fr2_desk_ORB.txt --delta 1 --delta_unit m
    check(
        &[
            "rpe",
            "tum",
            "fr2_desk_groundtruth.txt",
            "fr2_desk_ORB.txt",
            "--delta",
            "1",
            "--delta-unit",
            "m",
        ],
        EvoFigures {
            rmse: 0.011671538090785628,
            mean: 0.010632208676522944,
            median: 0.009943713388479766,
            std: 0.004814658873017902,
            max: 0.02193402236823489,
            n: 19,
        },
    );
}

#[test]
fn fr2_desk_rpe_angle() {
    // evo_rpe tum fr2_desk_groundtruth.txt fr2_desk_ORB.txt --delta 1 --delta_unit f --pose_relation angle_deg
    check(
        &[
            "rpe",
            "tum",
            "fr2_desk_groundtruth.txt",
            "fr2_desk_ORB.txt",
            "--pose-relation",
            "angle",
        ],
        EvoFigures {
            rmse: 0.28051922626732667,
            mean: 0.2295561195809192,
            median: 0.18781845711906164,
            std: 0.16122972513953607,
            max: 1.259403502708011,
            n: 2173,
        },
    );
}

#[test]
fn fr2_desk_mono_ape_sim3() {
    // evo_ape tum fr2_desk_groundtruth.txt fr2_desk_ORB_kf_mono.txt --align --correct_scale
    check(
        &[
            "ape",
            "tum",
            "fr2_desk_groundtruth.txt",
            "fr2_desk_ORB_kf_mono.txt",
            "--align",
            "--correct-scale",
        ],
        EvoFigures {
            rmse: 0.007729264783424151,
            mean: 0.007103615951625692,
            median: 0.007099822211334254,
            std: 0.0030463378840978545,
            max: 0.015688557595242313,
            n: 118,
        },
    );
}

#[test]
fn fr2_desk_mono_ape_scale_only() {
    // evo_ape tum fr2_desk_groundtruth.txt fr2_desk_ORB_kf_mono.txt --correct_scale
    check(
        &[
            "ape",
            "tum",
            "fr2_desk_groundtruth.txt",
            "fr2_desk_ORB_kf_mono.txt",
            "--correct-scale",
        ],
        EvoFigures {
            rmse: 2.8918152547010796,
            mean: 2.731270292350811,
            median: 2.7086142523525467,
            std: 0.9501358099996997,
            max: 4.45298326520735,
            n: 118,
        },
    );
}

#[test]
fn fr1_xyz_ape_se3() {
    // evo_ape tum freiburg1_xyz-groundtruth.txt freiburg1_xyz-rgbdslam.txt --align
    check(
        &[
            "ape",
            "tum",
            "freiburg1_xyz-groundtruth.txt",
            "freiburg1_xyz-rgbdslam.txt",
            "--align",
        ],
        EvoFigures {
            rmse: 0.013470088849733695,
            mean: 0.012024498709110232,
            median: 0.011183186775061079,
            std: 0.006070809205890624,
            max: 0.03475954589500904,
            n: 785,
        },
    );
}

#[test]
fn fr1_xyz_ape_sim3() {
    // evo_ape tum freiburg1_xyz-groundtruth.txt freiburg1_xyz-rgbdslam.txt --align --correct_scale
    check(
        &[
            "ape",
            "tum",
            "freiburg1_xyz-groundtruth.txt",
            "freiburg1_xyz-rgbdslam.txt",
            "--align",
            "--correct-scale",
        ],
        EvoFigures {
            rmse: 0.013389384904168217,
            mean: 0.011986889624888907,
            median: 0.011133899090810867,
            std: 0.005965744315062322,
            max: 0.03484614485226119,
            n: 785,
        },
    );
}

#[test]
fn fr1_xyz_rpe_1_frame() {
    // evo_rpe tum freiburg1_xyz-groundtruth.txt freiburg1_xyz-rgbdslam.txt --delta 1 --delta_unit f
    check(
        &[
            "rpe",
            "tum",
            "freiburg1_xyz-groundtruth.txt",
            "freiburg1_xyz-rgbdslam.txt",
            "--delta",
            "1",
            "--delta-unit",
            "f",
        ],
        EvoFigures {
            rmse: 0.0057643708489283196,
            mean: 0.004815609470203964,
            median: 0.004138857799364448,
            std: 0.0031682608343468967,
            max: 0.020865814532329833,
            n: 784,
        },
    );
}

#[test]
fn fr1_xyz_rpe_1_metre() {
    // evo_rpe tum freiburg1_xyz-groundtruth.txt freiburg1_xyz-rgbdslam.txt --delta 1 --delta_unit m
    check(
        &[
            "rpe",
            "tum",
            "freiburg1_xyz-groundtruth.txt",
            "freiburg1_xyz-rgbdslam.txt",
            "--delta",
            "1",
            "--delta-unit",
            "m",
        ],
        EvoFigures {
            rmse: 0.02256257958901984,
            mean: 0.021965234805441988,
            median: 0.021461608847760896,
            std: 0.0051573692569617784,
            max: 0.032010210063776454,
            n: 8,
        },
    );
}

#[test]
fn fr1_xyz_ape_full() {
    // evo_ape tum freiburg1_xyz-groundtruth.txt freiburg1_xyz-rgbdslam.txt --align --pose_relation full
    check(
        &[
            "ape",
            "tum",
            "freiburg1_xyz-groundtruth.txt",
            "freiburg1_xyz-rgbdslam.txt",
            "--align",
            "--pose-relation",
            "full",
        ],
        EvoFigures {
            rmse: 0.05254243861636172,
            mean: 0.05171885926285883,
            median: 0.05068752143313253,
            std: 0.009266469246845932,
            max: 0.09438236325187191,
            n: 785,
        },
    );
}

#[test]
fn fr1_xyz_ape_rot() {
    // evo_ape tum freiburg1_xyz-groundtruth.txt freiburg1_xyz-rgbdslam.txt --align --pose_relation rot_part
    check(
        &[
            "ape",
            "tum",
            "freiburg1_xyz-groundtruth.txt",
            "freiburg1_xyz-rgbdslam.txt",
            "--align",
            "--pose-relation",
            "rot",
        ],
        EvoFigures {
            rmse: 0.05078646042139991,
            mean: 0.049972057089807204,
            median: 0.0493836168723123,
            std: 0.009058591079603382,
            max: 0.0898197634089132,
            n: 785,
        },
    );
}

#[test]
fn fr1_xyz_mono_ape_sim3() {
    // evo_ape tum freiburg1_xyz-groundtruth.txt freiburg1_xyz-ORB_kf_mono.txt --align --correct_scale
    check(
        &[
            "ape",
            "tum",
            "freiburg1_xyz-groundtruth.txt",
            "freiburg1_xyz-ORB_kf_mono.txt",
            "--align",
            "--correct-scale",
        ],
        EvoFigures {
            rmse: 0.00975458189868511,
            mean: 0.008218698588816617,
            median: 0.007909070259951356,
            std: 0.005254032881924038,
            max: 0.027924001734076016,
            n: 32,
        },
    );
}

#[test]
fn fr1_xyz_mono_rpe_metre_sim3() {
    // evo_rpe tum freiburg1_xyz-groundtruth.txt freiburg1_xyz-ORB_kf_mono.txt --delta 1 --delta_unit m --align --correct_scale
    check(
        &[
            "rpe",
            "tum",
            "freiburg1_xyz-groundtruth.txt",
            "freiburg1_xyz-ORB_kf_mono.txt",
            "--delta",
            "1",
            "--delta-unit",
            "m",
            "--align",
            "--correct-scale",
        ],
        EvoFigures {
            rmse: 0.02278041635671403,
            mean: 0.02064810267316122,
            median: 0.01982541335483646,
            std: 0.009623056966673156,
            max: 0.03282368231764631,
            n: 3,
        },
    );
}

#[test]
fn fr1_xyz_rpe_all_pairs() {
    // evo_rpe tum freiburg1_xyz-groundtruth.txt freiburg1_xyz-rgbdslam.txt --delta 10 --delta_unit f --all_pairs
    check(
        &[
            "rpe",
            "tum",
            "freiburg1_xyz-groundtruth.txt",
            "freiburg1_xyz-rgbdslam.txt",
            "--delta",
            "10",
            "--delta-unit",
            "f",
            "--all-pairs",
        ],
        EvoFigures {
            rmse: 0.014040675998645391,
            mean: 0.012023417812303877,
            median: 0.010939370434006718,
            std: 0.007251069342497739,
            max: 0.048023289418413516,
            n: 775,
        },
    );
}

#[test]
fn v102_euroc_ape_se3() {
    // evo_ape euroc V102_groundtruth.csv V102.txt --align
    check(
        &[
            "ape",
            "euroc",
            "V102_groundtruth.csv",
            "V102.txt",
            "--align",
        ],
        EvoFigures {
            rmse: 0.09172711520685733,
            mean: 0.08152162194619834,
            median: 0.07791194901949527,
            std: 0.042048648247395404,
            max: 0.25581673381397085,
            n: 798,
        },
    );
}

#[test]
fn v102_euroc_rpe_1_frame() {
    // evo_rpe euroc V102_groundtruth.csv V102.txt --delta 1 --delta_unit f
    check(
        &["rpe", "euroc", "V102_groundtruth.csv", "V102.txt"],
        EvoFigures {
            rmse: 0.015076710159641325,
            mean: 0.006106922465380456,
            median: 0.004183939336058311,
            std: 0.01378450895896054,
            max: 0.21740892442745757,
            n: 797,
        },
    );
}

#[test]
fn kitti_00_ape_se3() {
    // evo_ape kitti KITTI_00_gt.txt KITTI_00_ORB.txt --align
    check(
        &[
            "ape",
            "kitti",
            "KITTI_00_gt.txt",
            "KITTI_00_ORB.txt",
            "--align",
        ],
        EvoFigures {
            rmse: 1.303449714565045,
            mean: 1.1569971285389946,
            median: 1.0656247695558074,
            std: 0.6002822693968386,
            max: 3.587949120678975,
            n: 4541,
        },
    );
}

#[test]
fn fr1_xyz_rpe_5_degrees() {
    // evo_rpe tum freiburg1_xyz-groundtruth.txt freiburg1_xyz-rgbdslam.txt --delta 5 --delta_unit d
    check(
        &[
            "rpe",
            "tum",
            "freiburg1_xyz-groundtruth.txt",
            "freiburg1_xyz-rgbdslam.txt",
            "--delta",
            "5",
            "--delta-unit",
            "d",
        ],
        EvoFigures {
            rmse: 0.014840949419839928,
            mean: 0.013028229255710353,
            median: 0.011871293025706714,
            std: 0.007107673469068477,
            max: 0.030428834790192563,
            n: 85,
        },
    );
}

#[test]
fn fr1_xyz_rpe_metres_all_pairs() {
    // evo_rpe tum freiburg1_xyz-groundtruth.txt freiburg1_xyz-rgbdslam.txt --delta 0.2 --delta_unit m --all_pairs
    check(
        &[
            "rpe",
            "tum",
            "freiburg1_xyz-groundtruth.txt",
            "freiburg1_xyz-rgbdslam.txt",
            "--delta",
            "0.2",
            "--delta-unit",
            "m",
            "--all-pairs",
        ],
        EvoFigures {
            rmse: 0.017580813331727823,
            mean: 0.015964225765491193,
            median: 0.015101413577336988,
            std: 0.007363999804011797,
            max: 0.04978581557708059,
            n: 720,
        },
    );
}

#[test]
fn fr1_xyz_rpe_degrees_all_pairs() {
    // evo_rpe tum freiburg1_xyz-groundtruth.txt freiburg1_xyz-rgbdslam.txt --delta 5 --delta_unit d --all_pairs
    check(
        &[
            "rpe",
            "tum",
            "freiburg1_xyz-groundtruth.txt",
            "freiburg1_xyz-rgbdslam.txt",
            "--delta",
            "5",
            "--delta-unit",
            "d",
            "--all-pairs",
        ],
        EvoFigures {
            rmse: 0.016532521423585623,
            mean: 0.014719830018388775,
            median: 0.013657518502578455,
            std: 0.007526677145398118,
            max: 0.0506464847127152,
            n: 25196,
        },
    );
}
