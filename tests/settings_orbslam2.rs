//! ORB-SLAM2 settings files: the layouts of the shipped TUM, KITTI and EuRoC files
//! (with their quirks), derived values, a lossless write/read round trip, and errors
//! that name the file and the key.

use std::path::Path;

use sfgslam::dataset::SensorKind;
use sfgslam::settings::{CameraSettings, Settings, SettingsError};

const TUM1: &str = "%YAML:1.0

#--------------------------------------------------------------------------------------------
# Camera Parameters. Adjust them!
#--------------------------------------------------------------------------------------------

# Camera calibration and distortion parameters (OpenCV)
Camera.fx: 517.306408
Camera.fy: 516.469215
Camera.cx: 318.643040
Camera.cy: 255.313989

Camera.k1: 0.262383
Camera.k2: -0.953104
Camera.p1: -0.005358
Camera.p2: 0.002628
Camera.k3: 1.163314

Camera.width: 640
Camera.height: 480

# Camera frames per second
Camera.fps: 30.0

# IR projector baseline times fx (aprox.)
Camera.bf: 40.0

# Color order of the images (0: BGR, 1: RGB. It is ignored if images are grayscale)
Camera.RGB: 1

# Close/Far threshold. Baseline times.
ThDepth: 40.0

# Deptmap values factor
DepthMapFactor: 5000.0

ORBextractor.nFeatures: 1000
ORBextractor.scaleFactor: 1.2
ORBextractor.nLevels: 8
ORBextractor.iniThFAST: 20
ORBextractor.minThFAST: 7

Viewer.KeyFrameSize: 0.05
Viewer.KeyFrameLineWidth: 1
Viewer.GraphLineWidth: 0.9
Viewer.PointSize:2
Viewer.CameraSize: 0.08
Viewer.CameraLineWidth: 3
Viewer.ViewpointX: 0
Viewer.ViewpointY: -0.7
Viewer.ViewpointZ: -1.8
Viewer.ViewpointF: 500
";

/// EuRoC layout: rectification matrices, `data:[` without a space, a data list over
/// two lines, a double space before the tag, no DepthMapFactor.
const EUROC: &str = "%YAML:1.0
Camera.fx: 435.2046959714599
Camera.fy: 435.2046959714599
Camera.cx: 367.4517211914062
Camera.cy: 252.2008514404297
Camera.k1: 0.0
Camera.k2: 0.0
Camera.p1: 0.0
Camera.p2: 0.0
Camera.width: 752
Camera.height: 480
Camera.fps: 20.0
Camera.bf: 47.90639384423901
Camera.RGB: 1
ThDepth: 35

LEFT.height: 480
LEFT.width: 752
LEFT.D: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data:[-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05, 0.0]
LEFT.K: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [458.654, 0.0, 367.215,
          0.0, 457.296, 248.375, 0.0, 0.0, 1.0]
LEFT.R:  !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [0.999966347530033, -0.001422739138722922, 0.008079580483432283, 0.001365741834644127, 0.9999741760894847, 0.007055629199258132, -0.008089410156878961, -0.007044357138835809, 0.9999424675829176]
LEFT.P:  !!opencv-matrix
   rows: 3
   cols: 4
   dt: d
   data: [435.2046959714599, 0, 367.4517211914062, 0,  0, 435.2046959714599, 252.2008514404297, 0,  0, 0, 1, 0]

RIGHT.height: 480
RIGHT.width: 752
RIGHT.D: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data:[-0.28368365, 0.07451284, -0.00010473, -3.555907e-05, 0.0]
RIGHT.K: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [457.587, 0.0, 379.999, 0.0, 456.134, 255.238, 0.0, 0.0, 1]
RIGHT.R:  !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [0.9999633526194376, -0.003625811871560086, 0.007755443660172947, 0.003680398547259526, 0.9999684752771629, -0.007035845251224894, -0.007729688520722713, 0.007064130529506649, 0.999945173484644]
RIGHT.P:  !!opencv-matrix
   rows: 3
   cols: 4
   dt: d
   data: [435.2046959714599, 0, 367.4517211914062, -47.90639384423901, 0, 435.2046959714599, 252.2008514404297, 0, 0, 0, 1, 0]

ORBextractor.nFeatures: 1200
ORBextractor.scaleFactor: 1.2
ORBextractor.nLevels: 8
ORBextractor.iniThFAST: 20
ORBextractor.minThFAST: 7
";

fn parse(text: &str) -> Result<Settings, SettingsError> {
    Settings::from_yaml_str(text, Path::new("cam.yaml"))
}

#[test]
fn tum_file_reads_every_key() {
    let s = parse(TUM1).unwrap();
    assert_eq!(s.camera.fx, 517.306408);
    assert_eq!(s.camera.cy, 255.313989);
    assert_eq!(s.camera.k3, 1.163314);
    assert_eq!((s.camera.width, s.camera.height), (640, 480));
    assert!(s.camera.rgb);
    assert_eq!(s.depth_map_factor, 5000.0);
    assert_eq!(s.orb.n_features, 1000);
    assert_eq!(s.orb.n_levels, 8);
    assert_eq!((s.orb.ini_th_fast, s.orb.min_th_fast), (20, 7));
    // `Viewer.PointSize:2` has no space after the colon in ORB-SLAM2's own files.
    assert_eq!(s.viewer.point_size, 2.0);
    assert!(s.rectification.is_none());
    // ORB-SLAM2's close/far threshold: bf * ThDepth / fx.
    assert!((s.depth_threshold_m() - 40.0 * 40.0 / 517.306408).abs() < 1e-12);
    assert!((s.baseline() - 40.0 / 517.306408).abs() < 1e-15);
    s.validate_for(SensorKind::Rgbd, Path::new("cam.yaml"))
        .unwrap();
}

#[test]
fn euroc_rectification_matrices() {
    let s = parse(EUROC).unwrap();
    let r = s.rectification.unwrap();
    assert_eq!(r.left.d[3], 1.76187114e-05);
    assert_eq!(r.left.k[4], 457.296);
    assert_eq!(r.left.k[5], 248.375);
    assert_eq!(r.right.p[3], -47.90639384423901);
    assert_eq!((r.left.width, r.left.height), (752, 480));
    assert_eq!(s.th_depth, 35.0);
    assert_eq!(s.depth_map_factor, 0.0);
    s.validate_for(SensorKind::Stereo, Path::new("cam.yaml"))
        .unwrap();
    // No DepthMapFactor: not usable for RGB-D, and the error says which key.
    let msg = s
        .validate_for(SensorKind::Rgbd, Path::new("cam.yaml"))
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("cam.yaml") && msg.contains("DepthMapFactor"),
        "{msg}"
    );
}

#[test]
fn written_file_reads_back_identically() {
    for text in [TUM1, EUROC] {
        let s = parse(text).unwrap();
        let written = s.to_yaml_string();
        assert!(written.starts_with("%YAML:1.0\n"));
        assert_eq!(parse(&written).unwrap(), s, "{written}");
    }
}

#[test]
fn file_on_disk_and_missing_file() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("TUM1.yaml");
    std::fs::write(&p, TUM1).unwrap();
    assert_eq!(Settings::load(&p).unwrap(), parse(TUM1).unwrap());
    let msg = Settings::load(&dir.path().join("nope.yaml"))
        .unwrap_err()
        .to_string();
    assert!(msg.contains("nope.yaml"), "{msg}");
}

fn error_of(text: &str) -> String {
    parse(text).unwrap_err().to_string()
}

#[test]
fn errors_name_file_and_key() {
    let no_fx = TUM1.replace("Camera.fx: 517.306408\n", "");
    let msg = error_of(&no_fx);
    assert!(
        msg.contains("cam.yaml") && msg.contains("missing key Camera.fx"),
        "{msg}"
    );

    let bad_number = TUM1.replace("Camera.fps: 30.0", "Camera.fps: fast");
    let msg = error_of(&bad_number);
    assert!(
        msg.contains("cam.yaml:23") && msg.contains("Camera.fps"),
        "{msg}"
    );

    let fractional = TUM1.replace("ORBextractor.nLevels: 8", "ORBextractor.nLevels: 8.5");
    assert!(error_of(&fractional).contains("ORBextractor.nLevels"));

    let scale = TUM1.replace(
        "ORBextractor.scaleFactor: 1.2",
        "ORBextractor.scaleFactor: 0.8",
    );
    assert!(error_of(&scale).contains("ORBextractor.scaleFactor"));

    let fast = TUM1.replace("ORBextractor.minThFAST: 7", "ORBextractor.minThFAST: 30");
    assert!(error_of(&fast).contains("ORBextractor.minThFAST"));

    let rgb = TUM1.replace("Camera.RGB: 1", "Camera.RGB: 2");
    assert!(error_of(&rgb).contains("Camera.RGB"));

    let short = EUROC.replace("data: [458.654, 0.0, 367.215,", "data: [458.654, 367.215,");
    let msg = error_of(&short);
    assert!(
        msg.contains("LEFT.K") && msg.contains("3x3 matrix with 8"),
        "{msg}"
    );

    let no_right_p = EUROC.replace("RIGHT.P:", "RIGHT.Q:");
    let msg = error_of(&no_right_p);
    assert!(msg.contains("RIGHT.P"), "{msg}");

    let dup = format!("{TUM1}Camera.fx: 1.0\n");
    assert!(error_of(&dup).contains("duplicate key Camera.fx"));

    let mono = TUM1
        .replace("Camera.bf: 40.0\n", "")
        .replace("ThDepth: 40.0\n", "");
    let s = parse(&mono).unwrap();
    s.validate_for(SensorKind::Mono, Path::new("cam.yaml"))
        .unwrap();
    let msg = s
        .validate_for(SensorKind::Stereo, Path::new("cam.yaml"))
        .unwrap_err()
        .to_string();
    assert!(msg.contains("Camera.bf"), "{msg}");
}

#[test]
fn programmatic_settings_write_a_loadable_rgbd_file() {
    let mut s = Settings::new(CameraSettings::pinhole(
        525.0, 525.0, 319.5, 239.5, 640, 480, 30.0,
    ));
    s.camera.bf = 40.0;
    s.th_depth = 40.0;
    s.depth_map_factor = 5000.0;
    let back = parse(&s.to_yaml_string()).unwrap();
    assert_eq!(back, s);
    back.validate_for(SensorKind::Rgbd, Path::new("cam.yaml"))
        .unwrap();
    assert!((back.depth_threshold_m() - 40.0 * 40.0 / 525.0).abs() < 1e-12);
    // Without the depth keys the file still loads, but not for RGB-D.
    let mono = parse(&Settings::new(s.camera).to_yaml_string()).unwrap();
    assert!(mono
        .validate_for(SensorKind::Rgbd, Path::new("cam.yaml"))
        .is_err());
}
