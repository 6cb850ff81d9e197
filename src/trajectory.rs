//! Trajectory files: TUM (`t tx ty tz qx qy qz qw`, camera-to-world), KITTI
//! (12 numbers, row-major 3x4 `[R | t]`, camera-to-world, one line per frame) and the
//! EuRoC ground-truth csv (`t_ns, px, py, pz, qw, qx, qy, qz, ...`, body-to-world).
//!
//! The readers follow what evo reads, so that a file evo accepts gives the same poses
//! here: `#` lines are comments, quaternions are normalised, EuRoC stamps are the
//! nanosecond integer as a double divided by 1e9 (the same rounding evo gets). Every
//! error names the file and, for a bad line, its line number.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Matrix3, Quaternion, Translation3, UnitQuaternion};

/// A camera-to-world pose.
pub type Pose = Isometry3<f64>;

#[derive(Debug, thiserror::Error)]
pub enum TrajectoryError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}:{line}: {message}")]
    Parse {
        path: PathBuf,
        line: usize,
        message: String,
    },
    #[error("{path}: no poses (empty file or only comments)")]
    Empty { path: PathBuf },
}

/// The trajectory file formats `sfgslam eval` takes (evo's sub-command names).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// TUM text: stamps and quaternions.
    Tum,
    /// KITTI poses: no stamps, poses pair by line number.
    Kitti,
    /// EuRoC ground-truth csv as reference, TUM text as estimate (as `evo_ape euroc`).
    Euroc,
}

/// Columns of an EuRoC `state_groundtruth_estimate0/data.csv` row that hold the pose:
/// stamp, position (3) and quaternion w x y z (4); velocity and biases follow.
const EUROC_POSE_COLUMNS: usize = 8;
/// EuRoC stamps are integer nanoseconds.
const NANOS_PER_SECOND: f64 = 1e9;

/// Poses with time stamps in seconds (KITTI files carry none: the caller supplies
/// them, or they are the frame indices).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Trajectory {
    pub stamps: Vec<f64>,
    pub poses: Vec<Pose>,
}

impl Trajectory {
    pub fn len(&self) -> usize {
        self.poses.len()
    }

    pub fn is_empty(&self) -> bool {
        self.poses.is_empty()
    }

    pub fn push(&mut self, stamp: f64, pose: Pose) {
        self.stamps.push(stamp);
        self.poses.push(pose);
    }

    /// TUM text, with ORB-SLAM2's precision (6 decimals for stamps, 9 for values).
    pub fn to_tum_string(&self) -> String {
        let mut s = String::new();
        for (t, p) in self.stamps.iter().zip(&self.poses) {
            let q = p.rotation.quaternion();
            let v = p.translation.vector;
            let _ = writeln!(
                s,
                "{t:.6} {:.9} {:.9} {:.9} {:.9} {:.9} {:.9} {:.9}",
                v.x, v.y, v.z, q.i, q.j, q.k, q.w
            );
        }
        s
    }

    /// KITTI text: one row-major 3x4 matrix per line, as ORB-SLAM2 writes it.
    pub fn to_kitti_string(&self) -> String {
        let mut s = String::new();
        for p in &self.poses {
            let r = p.rotation.to_rotation_matrix();
            let t = p.translation.vector;
            let m = r.matrix();
            let row = |i: usize| {
                format!(
                    "{:.9} {:.9} {:.9} {:.9}",
                    m[(i, 0)],
                    m[(i, 1)],
                    m[(i, 2)],
                    t[i]
                )
            };
            let _ = writeln!(s, "{} {} {}", row(0), row(1), row(2));
        }
        s
    }

    pub fn write_tum(&self, path: &Path) -> Result<(), TrajectoryError> {
        write(path, &self.to_tum_string())
    }

    pub fn write_kitti(&self, path: &Path) -> Result<(), TrajectoryError> {
        write(path, &self.to_kitti_string())
    }

    /// Reads a TUM file; `#` comments and blank lines are skipped.
    pub fn read_tum(path: &Path) -> Result<Self, TrajectoryError> {
        let text = read(path)?;
        let mut traj = Trajectory::default();
        for (i, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let v = numbers(path, i + 1, line, 8)?;
            let q = unit_quaternion(path, i + 1, Quaternion::new(v[7], v[4], v[5], v[6]))?;
            traj.push(
                v[0],
                Isometry3::from_parts(Translation3::new(v[1], v[2], v[3]), q),
            );
        }
        non_empty(path, traj)
    }

    /// Reads a KITTI file; stamps are the frame indices until the caller sets them.
    pub fn read_kitti(path: &Path) -> Result<Self, TrajectoryError> {
        let text = read(path)?;
        let mut traj = Trajectory::default();
        for (i, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() {
                continue;
            }
            let v = numbers(path, i + 1, line, 12)?;
            let r = Matrix3::new(v[0], v[1], v[2], v[4], v[5], v[6], v[8], v[9], v[10]);
            let rot = rotation_block(path, i + 1, &r)?;
            let stamp = traj.len() as f64;
            traj.push(
                stamp,
                Isometry3::from_parts(Translation3::new(v[3], v[7], v[11]), rot),
            );
        }
        non_empty(path, traj)
    }
}

impl Trajectory {
    /// Reads an EuRoC ground-truth csv (ASL format): nanosecond stamps become seconds,
    /// columns after the quaternion (velocity, biases) are ignored.
    pub fn read_euroc_csv(path: &Path) -> Result<Self, TrajectoryError> {
        let text = read(path)?;
        let mut traj = Trajectory::default();
        for (i, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let err = |message: String| TrajectoryError::Parse {
                path: path.to_path_buf(),
                line: i + 1,
                message,
            };
            if !line.contains(',') {
                return Err(err(
                    "no commas: an EuRoC csv is comma-separated (a TUM file is format `tum`)"
                        .into(),
                ));
            }
            let v: Vec<f64> = line
                .split(',')
                .map(|t| parse_finite(t.trim()).map_err(err))
                .collect::<Result<_, _>>()?;
            if v.len() < EUROC_POSE_COLUMNS {
                return Err(err(format!(
                    "expected at least {EUROC_POSE_COLUMNS} comma-separated columns, found {}",
                    v.len()
                )));
            }
            let q = unit_quaternion(path, i + 1, Quaternion::new(v[4], v[5], v[6], v[7]))?;
            traj.push(
                v[0] / NANOS_PER_SECOND,
                Isometry3::from_parts(Translation3::new(v[1], v[2], v[3]), q),
            );
        }
        non_empty(path, traj)
    }

    /// Reads a reference trajectory of `format` (EuRoC: the ground-truth csv).
    pub fn read_reference(format: Format, path: &Path) -> Result<Self, TrajectoryError> {
        match format {
            Format::Tum => Self::read_tum(path),
            Format::Kitti => Self::read_kitti(path),
            Format::Euroc => Self::read_euroc_csv(path),
        }
    }

    /// Reads an estimated trajectory of `format` (EuRoC estimates are TUM text, as
    /// ORB-SLAM2's `stereo_euroc` writes them).
    pub fn read_estimate(format: Format, path: &Path) -> Result<Self, TrajectoryError> {
        match format {
            Format::Kitti => Self::read_kitti(path),
            Format::Tum | Format::Euroc => Self::read_tum(path),
        }
    }

    /// Keeps the poses at `ids`, in that order (ids may repeat).
    pub fn select(&self, ids: &[usize]) -> Trajectory {
        Trajectory {
            stamps: ids.iter().map(|&i| self.stamps[i]).collect(),
            poses: ids.iter().map(|&i| self.poses[i]).collect(),
        }
    }

    /// Camera positions, in order.
    pub fn positions(&self) -> Vec<nalgebra::Vector3<f64>> {
        self.poses.iter().map(|p| p.translation.vector).collect()
    }
}

fn read(path: &Path) -> Result<String, TrajectoryError> {
    std::fs::read_to_string(path).map_err(|source| TrajectoryError::Io {
        path: path.to_path_buf(),
        source,
    })
}

fn write(path: &Path, text: &str) -> Result<(), TrajectoryError> {
    std::fs::write(path, text).map_err(|source| TrajectoryError::Io {
        path: path.to_path_buf(),
        source,
    })
}

fn non_empty(path: &Path, traj: Trajectory) -> Result<Trajectory, TrajectoryError> {
    if traj.is_empty() {
        Err(TrajectoryError::Empty {
            path: path.to_path_buf(),
        })
    } else {
        Ok(traj)
    }
}

fn numbers(
    path: &Path,
    line: usize,
    text: &str,
    expected: usize,
) -> Result<Vec<f64>, TrajectoryError> {
    let err = |message: String| TrajectoryError::Parse {
        path: path.to_path_buf(),
        line,
        message,
    };
    if text.contains(',') {
        return Err(err(
            "found commas: TUM and KITTI files are space-separated (an EuRoC csv is format `euroc`)"
                .into(),
        ));
    }
    let v: Vec<f64> = text
        .split_whitespace()
        .map(|t| parse_finite(t).map_err(err))
        .collect::<Result<_, _>>()?;
    if v.len() != expected {
        return Err(err(format!(
            "expected {expected} columns, found {}",
            v.len()
        )));
    }
    Ok(v)
}

/// A number that is finite: NaN or infinity in a pose would poison every metric.
fn parse_finite(t: &str) -> Result<f64, String> {
    match t.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err(format!("not a finite number: {t:?}")),
        Err(_) => Err(format!("not a number: {t:?}")),
    }
}

/// Shortest quaternion taken as an orientation (written ones are unit to ~1e-9).
const MIN_QUATERNION_NORM: f64 = 1e-6;
/// Largest |R^T R - I| entry taken as a rotation: files written with 6-9 digits are
/// orthonormal to ~1e-6; a matrix off by more is not a pose.
const ROTATION_TOLERANCE: f64 = 1e-3;

fn unit_quaternion(
    path: &Path,
    line: usize,
    q: Quaternion<f64>,
) -> Result<UnitQuaternion<f64>, TrajectoryError> {
    if q.norm() < MIN_QUATERNION_NORM {
        return Err(TrajectoryError::Parse {
            path: path.to_path_buf(),
            line,
            message: "the quaternion is zero".into(),
        });
    }
    Ok(UnitQuaternion::from_quaternion(q))
}

fn rotation_block(
    path: &Path,
    line: usize,
    r: &Matrix3<f64>,
) -> Result<UnitQuaternion<f64>, TrajectoryError> {
    let off = (r.transpose() * r - Matrix3::identity()).abs().max();
    if off.is_nan() || off > ROTATION_TOLERANCE || r.determinant() <= 0.0 {
        return Err(TrajectoryError::Parse {
            path: path.to_path_buf(),
            line,
            message: format!("the 3x3 block is not a rotation (|R^T R - I| = {off:.3e})"),
        });
    }
    Ok(quaternion_from_matrix(r))
}

/// The rotation nearest to `r`, with a bounded number of iterations: nalgebra's
/// `from_matrix` iterates until it converges, which a matrix holding NaN never does.
pub fn quaternion_from_matrix(r: &Matrix3<f64>) -> UnitQuaternion<f64> {
    const MAX_ITERATIONS: usize = 100;
    UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_eps(
        r,
        f64::EPSILON,
        MAX_ITERATIONS,
        nalgebra::Rotation3::identity(),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn malformed_poses_are_errors_naming_the_line() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.txt");
        let kitti = "1 0 0 0 0 1 0 0 0 0 1 0\n1 0 0 0 0 1 0 0 0 0.1e308 1 0\n";
        std::fs::write(&path, kitti).unwrap();
        let e = Trajectory::read_kitti(&path).unwrap_err().to_string();
        assert!(e.contains("t.txt:2") && e.contains("not a rotation"), "{e}");
        std::fs::write(&path, "0 1 2 3 nan 0 0 1\n").unwrap();
        let e = Trajectory::read_tum(&path).unwrap_err().to_string();
        assert!(
            e.contains("t.txt:1") && e.contains("not a finite number"),
            "{e}"
        );
        std::fs::write(&path, "0 1 2 3 0 0 0 0\n").unwrap();
        let e = Trajectory::read_tum(&path).unwrap_err().to_string();
        assert!(e.contains("quaternion is zero"), "{e}");
        // A NaN matrix gives a (meaningless) rotation instead of an endless loop.
        let q = quaternion_from_matrix(&Matrix3::from_element(f64::NAN));
        assert!(q.coords.iter().all(|c| c.is_finite() || c.is_nan()));
    }

    #[test]
    fn tum_and_kitti_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let mut traj = Trajectory::default();
        for i in 0..5 {
            let rot = UnitQuaternion::from_euler_angles(0.1 * i as f64, -0.05 * i as f64, 0.02);
            traj.push(
                i as f64 * 0.1,
                Isometry3::from_parts(Translation3::new(i as f64, 0.5, -2.0), rot),
            );
        }
        let tum = dir.path().join("t.txt");
        traj.write_tum(&tum).unwrap();
        let back = Trajectory::read_tum(&tum).unwrap();
        let kitti = dir.path().join("k.txt");
        traj.write_kitti(&kitti).unwrap();
        let back_k = Trajectory::read_kitti(&kitti).unwrap();
        for i in 0..5 {
            assert!(
                (back.poses[i].inverse() * traj.poses[i])
                    .translation
                    .vector
                    .norm()
                    < 1e-8
            );
            assert!(back.poses[i].rotation.angle_to(&traj.poses[i].rotation) < 1e-8);
            assert!(back_k.poses[i].rotation.angle_to(&traj.poses[i].rotation) < 1e-8);
        }
    }

    #[test]
    fn euroc_csv_converts_stamps_and_quaternion_order() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("data.csv");
        std::fs::write(
            &p,
            "#timestamp, p_x, p_y, p_z, q_w, q_x, q_y, q_z, v_x\n\
             1403715524907143168,0.5,2.0,0.9,0.0,1.0,0.0,0.0,0.1\n",
        )
        .unwrap();
        let t = Trajectory::read_euroc_csv(&p).unwrap();
        assert_eq!(t.len(), 1);
        assert!((t.stamps[0] - 1_403_715_524.907_143).abs() < 1e-6);
        // q = (w 0, x 1): a half turn about x.
        let r = t.poses[0].rotation.to_rotation_matrix();
        assert!((r[(1, 1)] + 1.0).abs() < 1e-12 && (r[(0, 0)] - 1.0).abs() < 1e-12);
        std::fs::write(&p, "1,2,3\n").unwrap();
        let msg = Trajectory::read_euroc_csv(&p).unwrap_err().to_string();
        assert!(
            msg.contains("data.csv:1") && msg.contains("at least 8"),
            "{msg}"
        );
    }

    #[test]
    fn wrong_column_count_names_file_and_line() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("bad.txt");
        std::fs::write(&p, "# header\n0 1 2 3 0 0 0 1\n1 2 3\n").unwrap();
        let msg = Trajectory::read_tum(&p).unwrap_err().to_string();
        assert!(
            msg.contains("bad.txt:3") && msg.contains("expected 8"),
            "{msg}"
        );
    }
}
