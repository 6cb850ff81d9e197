//! Dataset readers on small sequences written at run time in each layout, and the
//! EuRoC ground-truth conversion on the real V1_02 file against evo's own conversion.

use std::path::{Path, PathBuf};

use image::{GrayImage, ImageBuffer, Luma, RgbImage};
use sfgslam::dataset::{self, euroc, images, kitti, tum, Layout, SensorKind};
use sfgslam::trajectory::Trajectory;

fn gray(path: &Path, value: u8) {
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    GrayImage::from_pixel(8, 6, Luma([value]))
        .save(path)
        .unwrap();
}

fn write(path: &Path, text: &str) {
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    std::fs::write(path, text).unwrap();
}

/// A TUM folder: 4 colour frames, 3 depth frames with jittered stamps.
fn tum_folder() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let rgb_stamps = [10.000, 10.033, 10.066, 10.100];
    let depth_stamps = [10.004, 10.030, 10.109];
    let mut rgb_txt = String::from("# color images\n# timestamp filename\n");
    for (i, t) in rgb_stamps.iter().enumerate() {
        let name = format!("rgb/{t:.6}.png");
        RgbImage::from_pixel(8, 6, image::Rgb([200, 10 * i as u8, 0]))
            .save({
                std::fs::create_dir_all(d.join("rgb")).unwrap();
                d.join(&name)
            })
            .unwrap();
        rgb_txt += &format!("{t:.6} {name}\n");
    }
    let mut depth_txt = String::from("# depth maps\n");
    for (i, t) in depth_stamps.iter().enumerate() {
        let name = format!("depth/{t:.6}.png");
        std::fs::create_dir_all(d.join("depth")).unwrap();
        // Left half: no measurement; right half: 5000 * (i + 1) = (i + 1) metres.
        let img: ImageBuffer<Luma<u16>, Vec<u16>> = ImageBuffer::from_fn(8, 6, |x, _| {
            Luma([if x < 4 { 0 } else { 5000 * (i as u16 + 1) }])
        });
        img.save(d.join(&name)).unwrap();
        depth_txt += &format!("{t:.6} {name}\n");
    }
    write(&d.join("rgb.txt"), &rgb_txt);
    write(&d.join("depth.txt"), &depth_txt);
    dir
}

#[test]
fn tum_rgb_and_depth_lists_associate_like_associate_py() {
    let dir = tum_folder();
    let seq = tum::open_rgbd(dir.path()).unwrap();
    assert_eq!(seq.kind, SensorKind::Rgbd);
    // 10.000-10.004 (0.004), 10.033-10.030 (0.003), 10.100-10.109 (0.009); 10.066 has no
    // depth within 0.02 s and is dropped.
    let stamps: Vec<f64> = seq.frames.iter().map(|f| f.stamp).collect();
    assert_eq!(stamps, vec![10.000, 10.033, 10.100]);
    let f = &seq.frames[2];
    assert_eq!(f.index, 2);
    assert_eq!(f.stem, "10.100000");
    assert!(f.depth.as_ref().unwrap().ends_with("depth/10.109000.png"));
    let depth = f.load_depth_m(5000.0).unwrap();
    assert_eq!(depth.get_pixel(0, 0)[0], 0.0);
    assert_eq!(depth.get_pixel(7, 5)[0], 3.0);
    let rgb = f.load_rgb().unwrap();
    assert_eq!(rgb.get_pixel(0, 0).0, [200, 30, 0]);
    assert_eq!(f.load_gray().unwrap().dimensions(), (8, 6));
    // Monocular from rgb.txt alone keeps all four.
    assert_eq!(tum::open_mono(dir.path()).unwrap().len(), 4);
}

#[test]
fn tum_associations_file() {
    let dir = tum_folder();
    let assoc = dir.path().join("associations.txt");
    write(
        &assoc,
        "10.000000 rgb/10.000000.png 10.004000 depth/10.004000.png\n\
         10.033000 rgb/10.033000.png 10.030000 depth/10.030000.png\n",
    );
    let seq = tum::open_associations(dir.path(), &assoc).unwrap();
    assert_eq!(seq.len(), 2);
    assert_eq!(seq.frames[1].stamp, 10.033);

    write(
        &assoc,
        "10.000000 rgb/10.000000.png 10.004000 depth/10.004000.png\n\
         \n\
         10.033000 rgb/10.033000.png 10.030000\n",
    );
    let msg = tum::open_associations(dir.path(), &assoc)
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("associations.txt:3") && msg.contains("found 3 fields"),
        "{msg}"
    );

    write(&assoc, "10.0 rgb/missing.png 10.0 depth/10.004000.png\n");
    let msg = tum::open_associations(dir.path(), &assoc)
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("rgb/missing.png")
            && msg.contains("missing file")
            && msg.contains("associations.txt:1"),
        "{msg}"
    );

    write(
        &dir.path().join("rgb.txt"),
        "# header\n10.0 rgb/10.000000.png\nten rgb/x.png\n",
    );
    let msg = tum::open_mono(dir.path()).unwrap_err().to_string();
    assert!(
        msg.contains("rgb.txt:3") && msg.contains("not a number"),
        "{msg}"
    );
}

fn kitti_folder(n_left: usize, n_right: usize) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let times: String = (0..n_left)
        .map(|i| format!("{:e}\n", 0.1 * i as f64))
        .collect();
    write(&d.join("times.txt"), &times);
    for i in 0..n_left {
        gray(&d.join(format!("image_0/{i:06}.png")), i as u8);
    }
    for i in 0..n_right {
        gray(&d.join(format!("image_1/{i:06}.png")), 100 + i as u8);
    }
    write(
        &d.join("calib.txt"),
        "P0: 7.188560e+02 0 6.071928e+02 0 0 7.188560e+02 1.852157e+02 0 0 0 1 0\n\
         P1: 7.188560e+02 0 6.071928e+02 -3.861448e+02 0 7.188560e+02 1.852157e+02 0 0 0 1 0\n",
    );
    dir
}

#[test]
fn kitti_stereo_sequence_and_calibration() {
    let dir = kitti_folder(5, 5);
    let seq = kitti::open_stereo(dir.path()).unwrap();
    assert_eq!(seq.kind, SensorKind::Stereo);
    assert_eq!(seq.len(), 5);
    let f = &seq.frames[3];
    assert_eq!(f.stem, "000003");
    assert!((f.stamp - 0.3).abs() < 1e-12);
    assert_eq!(f.load_gray().unwrap().get_pixel(0, 0)[0], 3);
    assert_eq!(f.load_right_gray().unwrap().get_pixel(0, 0)[0], 103);
    let calib = kitti::KittiCalib::read(&dir.path().join("calib.txt")).unwrap();
    // ORB-SLAM2's KITTI00-02.yaml: Camera.bf 386.1448, fx 718.856.
    assert!((calib.bf() - 386.1448).abs() < 1e-9);
    assert_eq!(calib.intrinsics().0, 718.856);
    assert!((calib.baseline_m() - 386.1448 / 718.856).abs() < 1e-12);
}

#[test]
fn kitti_errors() {
    let dir = kitti_folder(5, 4);
    let msg = kitti::open_stereo(dir.path()).unwrap_err().to_string();
    assert!(
        msg.contains("unequal left/right counts") && msg.contains("5") && msg.contains("4"),
        "{msg}"
    );
    // Monocular does not need image_1.
    assert_eq!(kitti::open_mono(dir.path()).unwrap().len(), 5);
    std::fs::remove_file(dir.path().join("times.txt")).unwrap();
    let msg = kitti::open_mono(dir.path()).unwrap_err().to_string();
    assert!(
        msg.contains("times.txt") && msg.contains("missing file"),
        "{msg}"
    );
    let dir = kitti_folder(3, 3);
    write(&dir.path().join("times.txt"), "0.0\n0.1\n0.2\n0.3\n");
    let msg = kitti::open_stereo(dir.path()).unwrap_err().to_string();
    assert!(
        msg.contains("image_0/000003.png") && msg.contains("missing file"),
        "{msg}"
    );
    write(&dir.path().join("calib.txt"), "P0: 1 2 3\n");
    let msg = kitti::KittiCalib::read(&dir.path().join("calib.txt"))
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("calib.txt:1") && msg.contains("expected 12"),
        "{msg}"
    );
}

fn euroc_folder(n_left: usize, n_right: usize) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let mav0 = dir.path().join("mav0");
    for (cam, n) in [("cam0", n_left), ("cam1", n_right)] {
        let mut csv = String::from("#timestamp [ns],filename\n");
        for i in 0..n {
            let ns = 1_403_715_273_262_142_976u64 + 50_000_000 * i as u64;
            csv += &format!("{ns},{ns}.png\n");
            gray(
                &mav0.join(cam).join("data").join(format!("{ns}.png")),
                i as u8,
            );
        }
        write(&mav0.join(cam).join("data.csv"), &csv);
    }
    (dir, mav0)
}

#[test]
fn euroc_stereo_sequence() {
    let (dir, mav0) = euroc_folder(4, 4);
    for root in [dir.path(), mav0.as_path()] {
        let seq = euroc::open_stereo(root).unwrap();
        assert_eq!(seq.len(), 4);
        let f = &seq.frames[1];
        assert_eq!(f.stem, "1403715273312142976");
        assert!((f.stamp - 1_403_715_273.312_143).abs() < 1e-6);
        assert!(f.right.as_ref().unwrap().to_string_lossy().contains("cam1"));
    }
    assert!(euroc::ground_truth_path(dir.path()).is_none());
    assert_eq!(euroc::open_mono(dir.path()).unwrap().kind, SensorKind::Mono);
}

#[test]
fn euroc_errors() {
    let (dir, mav0) = euroc_folder(4, 3);
    let msg = euroc::open_stereo(dir.path()).unwrap_err().to_string();
    assert!(
        msg.contains("unequal left/right counts") && msg.contains("cam1/data.csv"),
        "{msg}"
    );
    let csv = mav0.join("cam0/data.csv");
    let mut text = std::fs::read_to_string(&csv).unwrap();
    text += "12345;oops.png\n";
    write(&csv, &text);
    let msg = euroc::open_mono(dir.path()).unwrap_err().to_string();
    assert!(
        msg.contains("cam0/data.csv:6") && msg.contains("fields"),
        "{msg}"
    );
    let msg = euroc::open_mono(&dir.path().join("nowhere"))
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("missing file") && msg.contains("data.csv"),
        "{msg}"
    );
}

#[test]
fn image_folder_in_name_order() {
    let dir = tempfile::tempdir().unwrap();
    for (name, v) in [("b_002.png", 2u8), ("a_001.png", 1), ("c_003.jpg", 3)] {
        let p = dir.path().join(name);
        if name.ends_with("jpg") {
            RgbImage::from_pixel(8, 6, image::Rgb([v, v, v]))
                .save(&p)
                .unwrap();
        } else {
            gray(&p, v);
        }
    }
    write(&dir.path().join("notes.txt"), "not an image");
    let seq = images::open(dir.path(), 20.0).unwrap();
    let stems: Vec<&str> = seq.frames.iter().map(|f| f.stem.as_str()).collect();
    assert_eq!(stems, ["a_001", "b_002", "c_003"]);
    assert_eq!(seq.frames[2].stamp, 0.1);
    assert_eq!(seq.frames[1].load_gray().unwrap().get_pixel(0, 0)[0], 2);
    assert!(images::open(dir.path(), 0.0).is_err());
    let empty = tempfile::tempdir().unwrap();
    assert!(images::open(empty.path(), 30.0)
        .unwrap_err()
        .to_string()
        .contains("no .png"));
}

/// evo 1.38.1: `evo_traj euroc V102_groundtruth.csv --save_as_tum` wrote 16702 poses;
/// its first line is
/// `1.403715524907143116e+09 5.153560000000000363e-01 1.996772999999999909e+00
/// 9.711039999999999672e-01 7.899850000000000483e-01 -2.053760000000000030e-01
/// 5.545280000000000209e-01 1.619960000000000011e-01` and line 1000
/// `1.403715529902143002e+09 7.536669999999999758e-01 2.111168999999999851e+00
/// 1.309509000000000034e+00 8.132110000000000172e-01 -1.270060000000000078e-01
/// 5.591450000000000031e-01 9.957299999999999485e-02`.
#[test]
fn euroc_ground_truth_to_tum_matches_evo() {
    let csv = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/V102_groundtruth.csv");
    let traj = Trajectory::read_euroc_csv(&csv).unwrap();
    assert_eq!(traj.len(), 16702);
    let dir = tempfile::tempdir().unwrap();
    let tum_path = dir.path().join("gt.tum");
    traj.write_tum(&tum_path).unwrap();
    let back = Trajectory::read_tum(&tum_path).unwrap();
    let evo_lines: [(usize, [f64; 8]); 2] = [
        (
            0,
            [
                1403715524.907143,
                0.515356,
                1.996773,
                0.971104,
                0.789985,
                -0.205376,
                0.554528,
                0.161996,
            ],
        ),
        (
            999,
            [
                1403715529.902143,
                0.753667,
                2.111169,
                1.309509,
                0.813211,
                -0.127006,
                0.559145,
                0.099573,
            ],
        ),
    ];
    for (i, e) in evo_lines {
        assert!((back.stamps[i] - e[0]).abs() < 1e-6, "stamp {i}");
        let p = back.poses[i];
        let t = p.translation.vector;
        assert!((t - nalgebra::Vector3::new(e[1], e[2], e[3])).norm() < 1e-9);
        let q = p.rotation.quaternion();
        // The csv's quaternions carry 6 decimals: equal up to normalisation.
        for (got, want) in [(q.i, e[4]), (q.j, e[5]), (q.k, e[6]), (q.w, e[7])] {
            assert!((got - want).abs() < 1e-5, "quaternion {i}: {got} vs {want}");
        }
    }
}

#[test]
fn open_detects_the_layout() {
    let t = tum_folder();
    let k = kitti_folder(3, 3);
    let (e, _) = euroc_folder(2, 2);
    assert_eq!(dataset::detect_layout(t.path()), Some(Layout::Tum));
    assert_eq!(dataset::detect_layout(k.path()), Some(Layout::Kitti));
    assert_eq!(dataset::detect_layout(e.path()), Some(Layout::Euroc));
    assert_eq!(dataset::open(t.path(), SensorKind::Rgbd).unwrap().len(), 3);
    assert_eq!(
        dataset::open(k.path(), SensorKind::Stereo).unwrap().len(),
        3
    );
    assert_eq!(dataset::open(e.path(), SensorKind::Mono).unwrap().len(), 2);
    let msg = dataset::open(t.path(), SensorKind::Stereo)
        .unwrap_err()
        .to_string();
    assert!(msg.contains("Tum sequence has no Stereo"), "{msg}");
    let empty = tempfile::tempdir().unwrap();
    assert!(dataset::open(empty.path(), SensorKind::Mono).is_err());
}
