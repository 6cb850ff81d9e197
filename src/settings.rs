//! ORB-SLAM2 settings files: OpenCV FileStorage YAML (`%YAML:1.0`).
//!
//! Users already have one of these for their camera (`TUM1.yaml`, `KITTI00-02.yaml`,
//! `EuRoC.yaml`), so [`Settings::load`] reads exactly that format, and
//! [`Settings::to_yaml_string`] writes a file ORB-SLAM2 itself would accept.
//!
//! The FileStorage dialect is not plain YAML (the `%YAML:1.0` directive, `!!opencv-matrix`
//! tags, `key:value` without a space as in ORB-SLAM2's own `Viewer.PointSize:2`), and
//! general YAML crates reject or misread it, so this module parses the subset those
//! files use: top-level `key: scalar` lines, `#` comments, and matrices
//! (`!!opencv-matrix` followed by indented `rows`, `cols`, `dt`, `data: [..]`, the data
//! list possibly spread over several lines).
//!
//! Keys (see the ORB-SLAM2 notes): `Camera.fx fy cx cy k1 k2 p1 p2 [k3] width height fps
//! [bf] RGB`, `[ThDepth]`, `[DepthMapFactor]`, `ORBextractor.nFeatures scaleFactor
//! nLevels iniThFAST minThFAST`, `[Viewer.*]`, and for EuRoC's online rectification
//! `LEFT.height LEFT.width LEFT.K LEFT.D LEFT.R LEFT.P` and the same for `RIGHT`
//! (all or none). Bracketed keys may be missing: `bf` and `ThDepth` are needed for
//! stereo and RGB-D, `DepthMapFactor` for RGB-D ([`Settings::validate_for`]); a missing
//! one is stored as 0. Every error names the file and the key (and the line for a
//! syntax error). All fields are plain numbers so the C++ core can receive them through
//! a bridge struct unchanged.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::dataset::SensorKind;

#[derive(Debug, thiserror::Error)]
pub enum SettingsError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}:{line}: {message}")]
    Syntax {
        path: PathBuf,
        line: usize,
        message: String,
    },
    #[error("{path}: missing key {key}")]
    Missing { path: PathBuf, key: String },
    #[error("{path}:{line}: key {key}: {message}")]
    Invalid {
        path: PathBuf,
        line: usize,
        key: String,
        message: String,
    },
    #[error("{path}: key {key}: {message}")]
    Unusable {
        path: PathBuf,
        key: String,
        message: String,
    },
}

/// Pinhole intrinsics, distortion and stereo baseline (`Camera.*`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraSettings {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    pub k1: f64,
    pub k2: f64,
    pub p1: f64,
    pub p2: f64,
    /// 0 when the file has no `Camera.k3`.
    pub k3: f64,
    pub width: u32,
    pub height: u32,
    pub fps: f64,
    /// Stereo baseline times fx (pixels x metres); 0 when absent (monocular).
    pub bf: f64,
    /// Colour order of colour images: true = RGB, false = BGR (`Camera.RGB`).
    pub rgb: bool,
}

/// `ORBextractor.*`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrbSettings {
    pub n_features: u32,
    pub scale_factor: f64,
    pub n_levels: u32,
    pub ini_th_fast: u32,
    pub min_th_fast: u32,
}

impl Default for OrbSettings {
    /// ORB-SLAM2's TUM values: 1000 features, scale 1.2, 8 levels, FAST 20 / 7.
    fn default() -> Self {
        OrbSettings {
            n_features: 1000,
            scale_factor: 1.2,
            n_levels: 8,
            ini_th_fast: 20,
            min_th_fast: 7,
        }
    }
}

impl CameraSettings {
    /// An undistorted pinhole camera with RGB colour order and no stereo baseline
    /// (set `bf` for stereo / RGB-D).
    pub fn pinhole(fx: f64, fy: f64, cx: f64, cy: f64, width: u32, height: u32, fps: f64) -> Self {
        CameraSettings {
            fx,
            fy,
            cx,
            cy,
            k1: 0.0,
            k2: 0.0,
            p1: 0.0,
            p2: 0.0,
            k3: 0.0,
            width,
            height,
            fps,
            bf: 0.0,
            rgb: true,
        }
    }
}

/// `Viewer.*`: unused without a viewer, but part of a valid file.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViewerSettings {
    pub key_frame_size: f64,
    pub key_frame_line_width: f64,
    pub graph_line_width: f64,
    pub point_size: f64,
    pub camera_size: f64,
    pub camera_line_width: f64,
    pub viewpoint_x: f64,
    pub viewpoint_y: f64,
    pub viewpoint_z: f64,
    pub viewpoint_f: f64,
}

impl Default for ViewerSettings {
    /// The values of ORB-SLAM2's shipped TUM1.yaml.
    fn default() -> Self {
        ViewerSettings {
            key_frame_size: 0.05,
            key_frame_line_width: 1.0,
            graph_line_width: 0.9,
            point_size: 2.0,
            camera_size: 0.08,
            camera_line_width: 3.0,
            viewpoint_x: 0.0,
            viewpoint_y: -0.7,
            viewpoint_z: -1.8,
            viewpoint_f: 500.0,
        }
    }
}

/// One camera of an online stereo rectification (`LEFT.*` or `RIGHT.*`), the inputs of
/// OpenCV's `initUndistortRectifyMap(K, D, R, P, size)`. Matrices are row-major.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RectifyCamera {
    pub k: [f64; 9],
    /// k1 k2 p1 p2 k3 (k3 = 0 when the file gives four).
    pub d: [f64; 5],
    pub r: [f64; 9],
    pub p: [f64; 12],
    pub width: u32,
    pub height: u32,
}

/// EuRoC-style rectification of both cameras.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rectification {
    pub left: RectifyCamera,
    pub right: RectifyCamera,
}

/// Everything an ORB-SLAM2 settings file says.
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    pub camera: CameraSettings,
    /// Close/far threshold in baselines (`ThDepth`); 0 when absent.
    pub th_depth: f64,
    /// Depth image value per metre (`DepthMapFactor`, TUM 5000); 0 when absent.
    pub depth_map_factor: f64,
    pub orb: OrbSettings,
    pub viewer: ViewerSettings,
    pub rectification: Option<Rectification>,
}

/// A parsed FileStorage value.
#[derive(Debug, Clone, PartialEq)]
enum Value {
    Scalar(String),
    Matrix {
        rows: usize,
        cols: usize,
        data: Vec<f64>,
    },
}

#[derive(Debug, Clone)]
struct Entry {
    value: Value,
    line: usize,
}

const MATRIX_TAG: &str = "!!opencv-matrix";
/// Distortion coefficients OpenCV takes in ORB-SLAM2's files: k1 k2 p1 p2 [k3].
const DISTORTION_LEN: [usize; 2] = [4, 5];

/// Parses the FileStorage subset into key -> value (with line numbers).
fn parse(text: &str, path: &Path) -> Result<BTreeMap<String, Entry>, SettingsError> {
    let syntax = |line: usize, message: String| SettingsError::Syntax {
        path: path.to_path_buf(),
        line,
        message,
    };
    let mut map = BTreeMap::new();
    let lines: Vec<&str> = text.lines().collect();
    let mut i = 0;
    while i < lines.len() {
        let no = i + 1;
        let raw = strip_comment(lines[i]);
        i += 1;
        let trimmed = raw.trim();
        if trimmed.is_empty() || trimmed == "---" || trimmed == "..." {
            continue;
        }
        if trimmed.starts_with('%') {
            if !trimmed.starts_with("%YAML") {
                return Err(syntax(no, format!("unknown directive {trimmed:?}")));
            }
            continue;
        }
        if raw.starts_with(char::is_whitespace) {
            return Err(syntax(
                no,
                format!("unexpected indented line {trimmed:?} (nested maps are not supported)"),
            ));
        }
        let Some((key, value)) = trimmed.split_once(':') else {
            return Err(syntax(
                no,
                format!("expected `key: value`, found {trimmed:?}"),
            ));
        };
        let key = key.trim().to_string();
        let value = value.trim();
        if key.is_empty() {
            return Err(syntax(no, "empty key".into()));
        }
        let parsed = if value == MATRIX_TAG || value.starts_with(MATRIX_TAG) {
            let (m, next) = parse_matrix(&lines, i, &key, path)?;
            i = next;
            m
        } else if value.is_empty() {
            return Err(syntax(no, format!("key {key} has no value")));
        } else {
            Value::Scalar(unquote(value).to_string())
        };
        if map
            .insert(
                key.clone(),
                Entry {
                    value: parsed,
                    line: no,
                },
            )
            .is_some()
        {
            return Err(syntax(no, format!("duplicate key {key}")));
        }
    }
    Ok(map)
}

fn strip_comment(line: &str) -> &str {
    // `#` inside a quoted string is not a comment.
    let mut quoted = false;
    for (k, c) in line.char_indices() {
        match c {
            '"' => quoted = !quoted,
            '#' if !quoted => return &line[..k],
            _ => {}
        }
    }
    line
}

fn unquote(v: &str) -> &str {
    v.strip_prefix('"')
        .and_then(|s| s.strip_suffix('"'))
        .unwrap_or(v)
}

/// Reads the indented body of a matrix starting at line index `start`; returns the
/// matrix and the index of the first line after it.
fn parse_matrix(
    lines: &[&str],
    start: usize,
    key: &str,
    path: &Path,
) -> Result<(Value, usize), SettingsError> {
    let invalid = |line: usize, message: String| SettingsError::Invalid {
        path: path.to_path_buf(),
        line,
        key: key.to_string(),
        message,
    };
    let mut rows = None;
    let mut cols = None;
    let mut data: Option<Vec<f64>> = None;
    let mut i = start;
    let header_line = start; // the tag line, 1-based = start
    while i < lines.len() {
        let raw = strip_comment(lines[i]);
        if raw.trim().is_empty() {
            i += 1;
            continue;
        }
        if !raw.starts_with(char::is_whitespace) {
            break;
        }
        let no = i + 1;
        let t = raw.trim();
        let Some((field, rest)) = t.split_once(':') else {
            return Err(invalid(
                no,
                format!("expected `field: value` in matrix, found {t:?}"),
            ));
        };
        let rest = rest.trim();
        i += 1;
        match field.trim() {
            "rows" | "cols" => {
                let n: usize = rest
                    .parse()
                    .map_err(|_| invalid(no, format!("{field} must be a count, found {rest:?}")))?;
                if field.trim() == "rows" {
                    rows = Some(n);
                } else {
                    cols = Some(n);
                }
            }
            "dt" => {
                if !["d", "f", "i", "u", "s", "c", "w"].contains(&unquote(rest)) {
                    return Err(invalid(no, format!("unknown element type dt: {rest:?}")));
                }
            }
            "data" => {
                let mut list = rest.to_string();
                while !list.contains(']') && i < lines.len() {
                    list.push(' ');
                    list.push_str(strip_comment(lines[i]).trim());
                    i += 1;
                }
                let inner = list
                    .trim()
                    .strip_prefix('[')
                    .and_then(|s| s.trim_end().strip_suffix(']'))
                    .ok_or_else(|| invalid(no, "data must be a list `[a, b, ...]`".into()))?;
                let values = inner
                    .split(',')
                    .map(str::trim)
                    .filter(|s| !s.is_empty())
                    .map(|s| {
                        s.parse::<f64>()
                            .map_err(|_| invalid(no, format!("not a number in data: {s:?}")))
                    })
                    .collect::<Result<Vec<_>, _>>()?;
                data = Some(values);
            }
            other => return Err(invalid(no, format!("unknown matrix field {other:?}"))),
        }
    }
    let (Some(rows), Some(cols), Some(data)) = (rows, cols, data) else {
        return Err(invalid(
            header_line,
            "a matrix needs rows, cols, dt and data".into(),
        ));
    };
    if rows * cols != data.len() {
        return Err(invalid(
            header_line,
            format!("{rows}x{cols} matrix with {} data values", data.len()),
        ));
    }
    Ok((Value::Matrix { rows, cols, data }, i))
}

/// Typed access to the parsed map with errors naming file, key and line.
struct Reader<'a> {
    map: &'a BTreeMap<String, Entry>,
    path: &'a Path,
}

impl Reader<'_> {
    fn invalid(&self, key: &str, line: usize, message: String) -> SettingsError {
        SettingsError::Invalid {
            path: self.path.to_path_buf(),
            line,
            key: key.to_string(),
            message,
        }
    }

    fn opt_f64(&self, key: &str) -> Result<Option<f64>, SettingsError> {
        let Some(e) = self.map.get(key) else {
            return Ok(None);
        };
        match &e.value {
            Value::Scalar(s) => match s.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(Some(v)),
                _ => Err(self.invalid(key, e.line, format!("expected a number, found {s:?}"))),
            },
            Value::Matrix { .. } => {
                Err(self.invalid(key, e.line, "expected a number, found a matrix".into()))
            }
        }
    }

    fn f64(&self, key: &str) -> Result<f64, SettingsError> {
        self.opt_f64(key)?.ok_or_else(|| SettingsError::Missing {
            path: self.path.to_path_buf(),
            key: key.to_string(),
        })
    }

    fn line(&self, key: &str) -> usize {
        self.map.get(key).map_or(0, |e| e.line)
    }

    /// A whole number in `min..=u32::MAX`.
    fn count(&self, key: &str, min: u32) -> Result<u32, SettingsError> {
        let v = self.f64(key)?;
        if v.fract() != 0.0 || v < f64::from(min) || v > f64::from(u32::MAX) {
            return Err(self.invalid(
                key,
                self.line(key),
                format!("expected a whole number >= {min}, found {v}"),
            ));
        }
        Ok(v as u32)
    }

    fn positive(&self, key: &str) -> Result<f64, SettingsError> {
        let v = self.f64(key)?;
        if v <= 0.0 {
            return Err(self.invalid(key, self.line(key), format!("must be > 0, found {v}")));
        }
        Ok(v)
    }

    fn non_negative_opt(&self, key: &str) -> Result<f64, SettingsError> {
        let v = self.opt_f64(key)?.unwrap_or(0.0);
        if v < 0.0 {
            return Err(self.invalid(key, self.line(key), format!("must be >= 0, found {v}")));
        }
        Ok(v)
    }

    fn matrix<const N: usize>(
        &self,
        key: &str,
        rows: usize,
        cols: usize,
    ) -> Result<[f64; N], SettingsError> {
        let e = self.map.get(key).ok_or_else(|| SettingsError::Missing {
            path: self.path.to_path_buf(),
            key: key.to_string(),
        })?;
        match &e.value {
            Value::Matrix {
                rows: r,
                cols: c,
                data,
            } if *r == rows && *c == cols => {
                let mut out = [0.0; N];
                out.copy_from_slice(data);
                Ok(out)
            }
            Value::Matrix {
                rows: r, cols: c, ..
            } => Err(self.invalid(
                key,
                e.line,
                format!("expected a {rows}x{cols} matrix, found {r}x{c}"),
            )),
            Value::Scalar(_) => Err(self.invalid(
                key,
                e.line,
                format!("expected a {rows}x{cols} {MATRIX_TAG}"),
            )),
        }
    }

    fn distortion(&self, key: &str) -> Result<[f64; 5], SettingsError> {
        let e = self.map.get(key).ok_or_else(|| SettingsError::Missing {
            path: self.path.to_path_buf(),
            key: key.to_string(),
        })?;
        match &e.value {
            Value::Matrix { rows, cols, data }
                if (*rows == 1 || *cols == 1) && DISTORTION_LEN.contains(&data.len()) =>
            {
                let mut d = [0.0; 5];
                d[..data.len()].copy_from_slice(data);
                Ok(d)
            }
            _ => Err(self.invalid(
                key,
                e.line,
                "expected a 1x4 or 1x5 matrix of distortion coefficients".into(),
            )),
        }
    }

    fn rectify_camera(&self, side: &str) -> Result<RectifyCamera, SettingsError> {
        Ok(RectifyCamera {
            k: self.matrix(&format!("{side}.K"), 3, 3)?,
            d: self.distortion(&format!("{side}.D"))?,
            r: self.matrix(&format!("{side}.R"), 3, 3)?,
            p: self.matrix(&format!("{side}.P"), 3, 4)?,
            width: self.count(&format!("{side}.width"), 1)?,
            height: self.count(&format!("{side}.height"), 1)?,
        })
    }
}

impl Settings {
    /// Settings for `camera` with ORB-SLAM2's default extractor and viewer values and
    /// no depth keys (set `th_depth`, `depth_map_factor` and `camera.bf` as needed).
    pub fn new(camera: CameraSettings) -> Settings {
        Settings {
            camera,
            th_depth: 0.0,
            depth_map_factor: 0.0,
            orb: OrbSettings::default(),
            viewer: ViewerSettings::default(),
            rectification: None,
        }
    }

    /// Reads and validates an ORB-SLAM2 settings file.
    pub fn load(path: &Path) -> Result<Settings, SettingsError> {
        let text = std::fs::read_to_string(path).map_err(|source| SettingsError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Settings::from_yaml_str(&text, path)
    }

    /// Parses settings text; `path` is only used in error messages.
    pub fn from_yaml_str(text: &str, path: &Path) -> Result<Settings, SettingsError> {
        let map = parse(text, path)?;
        let r = Reader { map: &map, path };
        let rgb = r.f64("Camera.RGB")?;
        if rgb != 0.0 && rgb != 1.0 {
            return Err(r.invalid(
                "Camera.RGB",
                r.line("Camera.RGB"),
                format!("must be 0 (BGR) or 1 (RGB), found {rgb}"),
            ));
        }
        let camera = CameraSettings {
            fx: r.positive("Camera.fx")?,
            fy: r.positive("Camera.fy")?,
            cx: r.f64("Camera.cx")?,
            cy: r.f64("Camera.cy")?,
            k1: r.f64("Camera.k1")?,
            k2: r.f64("Camera.k2")?,
            p1: r.f64("Camera.p1")?,
            p2: r.f64("Camera.p2")?,
            k3: r.opt_f64("Camera.k3")?.unwrap_or(0.0),
            width: r.count("Camera.width", 1)?,
            height: r.count("Camera.height", 1)?,
            fps: r.positive("Camera.fps")?,
            bf: r.non_negative_opt("Camera.bf")?,
            rgb: rgb == 1.0,
        };
        let orb = OrbSettings {
            n_features: r.count("ORBextractor.nFeatures", 1)?,
            scale_factor: r.f64("ORBextractor.scaleFactor")?,
            n_levels: r.count("ORBextractor.nLevels", 1)?,
            ini_th_fast: r.count("ORBextractor.iniThFAST", 1)?,
            min_th_fast: r.count("ORBextractor.minThFAST", 1)?,
        };
        if orb.scale_factor <= 1.0 {
            return Err(r.invalid(
                "ORBextractor.scaleFactor",
                r.line("ORBextractor.scaleFactor"),
                format!("must be > 1, found {}", orb.scale_factor),
            ));
        }
        if orb.min_th_fast > orb.ini_th_fast {
            return Err(r.invalid(
                "ORBextractor.minThFAST",
                r.line("ORBextractor.minThFAST"),
                format!(
                    "must not exceed ORBextractor.iniThFAST ({} > {})",
                    orb.min_th_fast, orb.ini_th_fast
                ),
            ));
        }
        let d = ViewerSettings::default();
        let viewer_key = |name: &str, default: f64| -> Result<f64, SettingsError> {
            Ok(r.opt_f64(&format!("Viewer.{name}"))?.unwrap_or(default))
        };
        let viewer = ViewerSettings {
            key_frame_size: viewer_key("KeyFrameSize", d.key_frame_size)?,
            key_frame_line_width: viewer_key("KeyFrameLineWidth", d.key_frame_line_width)?,
            graph_line_width: viewer_key("GraphLineWidth", d.graph_line_width)?,
            point_size: viewer_key("PointSize", d.point_size)?,
            camera_size: viewer_key("CameraSize", d.camera_size)?,
            camera_line_width: viewer_key("CameraLineWidth", d.camera_line_width)?,
            viewpoint_x: viewer_key("ViewpointX", d.viewpoint_x)?,
            viewpoint_y: viewer_key("ViewpointY", d.viewpoint_y)?,
            viewpoint_z: viewer_key("ViewpointZ", d.viewpoint_z)?,
            viewpoint_f: viewer_key("ViewpointF", d.viewpoint_f)?,
        };
        let has_rect = map
            .keys()
            .any(|k| k.starts_with("LEFT.") || k.starts_with("RIGHT."));
        let rectification = if has_rect {
            Some(Rectification {
                left: r.rectify_camera("LEFT")?,
                right: r.rectify_camera("RIGHT")?,
            })
        } else {
            None
        };
        Ok(Settings {
            camera,
            th_depth: r.non_negative_opt("ThDepth")?,
            depth_map_factor: r.non_negative_opt("DepthMapFactor")?,
            orb,
            viewer,
            rectification,
        })
    }

    /// Checks the keys a sensor needs that a file may omit: `Camera.bf` and `ThDepth`
    /// for stereo and RGB-D, `DepthMapFactor` for RGB-D. `path` names the file in errors.
    pub fn validate_for(&self, sensor: SensorKind, path: &Path) -> Result<(), SettingsError> {
        let need = |key: &str, v: f64| {
            if v > 0.0 {
                Ok(())
            } else {
                Err(SettingsError::Unusable {
                    path: path.to_path_buf(),
                    key: key.to_string(),
                    message: format!(
                        "a {sensor:?} run needs it (> 0); the file lacks it or gives 0"
                    ),
                })
            }
        };
        if sensor != SensorKind::Mono {
            need("Camera.bf", self.camera.bf)?;
            need("ThDepth", self.th_depth)?;
        }
        if sensor == SensorKind::Rgbd {
            need("DepthMapFactor", self.depth_map_factor)?;
        }
        Ok(())
    }

    /// Stereo baseline in metres (`bf / fx`); 0 for a monocular file.
    pub fn baseline(&self) -> f64 {
        self.camera.bf / self.camera.fx
    }

    /// ORB-SLAM2's close/far depth threshold in metres: `bf * ThDepth / fx`.
    pub fn depth_threshold_m(&self) -> f64 {
        self.camera.bf * self.th_depth / self.camera.fx
    }

    /// A file in ORB-SLAM2's layout that [`Settings::from_yaml_str`] (and ORB-SLAM2)
    /// reads back to the same values. Keys given as 0 because they were absent
    /// (`bf`, `ThDepth`, `DepthMapFactor`) are left out.
    pub fn to_yaml_string(&self) -> String {
        let c = &self.camera;
        let mut s =
            String::from("%YAML:1.0\n\n# Camera calibration and distortion parameters (OpenCV)\n");
        for (k, v) in [
            ("fx", c.fx),
            ("fy", c.fy),
            ("cx", c.cx),
            ("cy", c.cy),
            ("k1", c.k1),
            ("k2", c.k2),
            ("p1", c.p1),
            ("p2", c.p2),
            ("k3", c.k3),
        ] {
            let _ = writeln!(s, "Camera.{k}: {}", real(v));
        }
        let _ = writeln!(
            s,
            "\nCamera.width: {}\nCamera.height: {}",
            c.width, c.height
        );
        let _ = writeln!(
            s,
            "\n# Camera frames per second\nCamera.fps: {}",
            real(c.fps)
        );
        if c.bf > 0.0 {
            let _ = writeln!(s, "\n# stereo baseline times fx\nCamera.bf: {}", real(c.bf));
        }
        let _ = writeln!(
            s,
            "\n# Color order of the images (0: BGR, 1: RGB)\nCamera.RGB: {}",
            u8::from(c.rgb)
        );
        if self.th_depth > 0.0 {
            let _ = writeln!(
                s,
                "\n# Close/Far threshold. Baseline times.\nThDepth: {}",
                real(self.th_depth)
            );
        }
        if self.depth_map_factor > 0.0 {
            let _ = writeln!(
                s,
                "\n# Depth map values factor\nDepthMapFactor: {}",
                real(self.depth_map_factor)
            );
        }
        if let Some(rect) = &self.rectification {
            s.push_str("\n# Stereo rectification\n");
            for (side, cam) in [("LEFT", &rect.left), ("RIGHT", &rect.right)] {
                let _ = writeln!(
                    s,
                    "{side}.height: {}\n{side}.width: {}",
                    cam.height, cam.width
                );
                write_matrix(&mut s, &format!("{side}.D"), 1, 5, &cam.d);
                write_matrix(&mut s, &format!("{side}.K"), 3, 3, &cam.k);
                write_matrix(&mut s, &format!("{side}.R"), 3, 3, &cam.r);
                write_matrix(&mut s, &format!("{side}.P"), 3, 4, &cam.p);
                s.push('\n');
            }
        }
        let o = &self.orb;
        let _ = writeln!(
            s,
            "\n# ORB Parameters\nORBextractor.nFeatures: {}\nORBextractor.scaleFactor: {}\n\
             ORBextractor.nLevels: {}\nORBextractor.iniThFAST: {}\nORBextractor.minThFAST: {}",
            o.n_features,
            real(o.scale_factor),
            o.n_levels,
            o.ini_th_fast,
            o.min_th_fast
        );
        let v = &self.viewer;
        s.push_str("\n# Viewer Parameters\n");
        for (k, x) in [
            ("KeyFrameSize", v.key_frame_size),
            ("KeyFrameLineWidth", v.key_frame_line_width),
            ("GraphLineWidth", v.graph_line_width),
            ("PointSize", v.point_size),
            ("CameraSize", v.camera_size),
            ("CameraLineWidth", v.camera_line_width),
            ("ViewpointX", v.viewpoint_x),
            ("ViewpointY", v.viewpoint_y),
            ("ViewpointZ", v.viewpoint_z),
            ("ViewpointF", v.viewpoint_f),
        ] {
            let _ = writeln!(s, "Viewer.{k}: {}", real(x));
        }
        s
    }
}

/// A real number that reads back exactly and that OpenCV parses as a real (a decimal
/// point even for whole values).
fn real(v: f64) -> String {
    let s = format!("{v:?}");
    if s.contains(['.', 'e', 'E']) {
        s
    } else {
        format!("{s}.0")
    }
}

fn write_matrix(s: &mut String, key: &str, rows: usize, cols: usize, data: &[f64]) {
    let values: Vec<String> = data.iter().map(|&v| real(v)).collect();
    let _ = writeln!(
        s,
        "{key}: {MATRIX_TAG}\n   rows: {rows}\n   cols: {cols}\n   dt: d\n   data: [{}]",
        values.join(", ")
    );
}
