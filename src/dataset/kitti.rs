//! KITTI odometry sequences: `times.txt` (one stamp in seconds per line),
//! `image_0/%06d.png` (left gray), `image_1/%06d.png` (right gray) and `calib.txt`
//! (`P0: ..` .. `P3: ..` projection matrices, 12 numbers each, row-major), as
//! `stereo_kitti` and `mono_kitti` read them.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::{parse_f64, read_text, require_file, DatasetError, FrameRecord, SensorKind, Sequence};

/// Numbers in a 3x4 projection matrix.
const PROJECTION_LEN: usize = 12;

fn read_times(dir: &Path) -> Result<Vec<f64>, DatasetError> {
    let path = dir.join("times.txt");
    let text = read_text(&path, " (KITTI sequences need times.txt)")?;
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let t = line.trim();
        if t.is_empty() {
            continue;
        }
        if t.split_whitespace().count() != 1 {
            return Err(DatasetError::Parse {
                path: path.clone(),
                line: i + 1,
                message: "expected one time stamp per line".into(),
            });
        }
        out.push(parse_f64(&path, i + 1, t, "time stamp")?);
    }
    if out.is_empty() {
        return Err(DatasetError::Invalid {
            path,
            message: "no time stamps".into(),
        });
    }
    Ok(out)
}

fn count_png(dir: &Path) -> Result<usize, DatasetError> {
    let rd = std::fs::read_dir(dir).map_err(|source| DatasetError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    Ok(rd
        .filter_map(Result::ok)
        .filter(|e| e.path().extension().is_some_and(|x| x == "png"))
        .count())
}

fn image_path(dir: &Path, side: &str, index: usize) -> PathBuf {
    dir.join(side).join(format!("{index:06}.png"))
}

fn open(dir: &Path, stereo: bool) -> Result<Sequence, DatasetError> {
    let times = read_times(dir)?;
    let left_dir = dir.join("image_0");
    let right_dir = dir.join("image_1");
    if stereo {
        let (nl, nr) = (count_png(&left_dir)?, count_png(&right_dir)?);
        if nl != nr {
            return Err(DatasetError::UnequalStereo {
                left: left_dir,
                n_left: nl,
                right: right_dir,
                n_right: nr,
            });
        }
    }
    let hint = format!(
        " ({} lists {} frames)",
        dir.join("times.txt").display(),
        times.len()
    );
    let mut frames = Vec::with_capacity(times.len());
    for (index, &stamp) in times.iter().enumerate() {
        let image = image_path(dir, "image_0", index);
        require_file(&image, &hint)?;
        let right = if stereo {
            let r = image_path(dir, "image_1", index);
            require_file(&r, &hint)?;
            Some(r)
        } else {
            None
        };
        frames.push(FrameRecord {
            index,
            stamp,
            stem: format!("{index:06}"),
            image,
            right,
            depth: None,
        });
    }
    Ok(Sequence {
        kind: if stereo {
            SensorKind::Stereo
        } else {
            SensorKind::Mono
        },
        root: dir.to_path_buf(),
        frames,
    })
}

/// A stereo sequence (`image_0` left, `image_1` right); the two folders must hold
/// equally many images.
pub fn open_stereo(dir: &Path) -> Result<Sequence, DatasetError> {
    open(dir, true)
}

/// A monocular sequence from `image_0`.
pub fn open_mono(dir: &Path) -> Result<Sequence, DatasetError> {
    open(dir, false)
}

/// The projection matrices of `calib.txt`, by name (`P0`..`P3`, `Tr` where present).
#[derive(Debug, Clone, PartialEq)]
pub struct KittiCalib {
    pub matrices: BTreeMap<String, [f64; PROJECTION_LEN]>,
}

impl KittiCalib {
    /// Reads `calib.txt`.
    pub fn read(path: &Path) -> Result<KittiCalib, DatasetError> {
        let text = read_text(path, "")?;
        let mut matrices = BTreeMap::new();
        for (i, line) in text.lines().enumerate() {
            let t = line.trim();
            if t.is_empty() {
                continue;
            }
            let Some((name, rest)) = t.split_once(':') else {
                return Err(DatasetError::Parse {
                    path: path.to_path_buf(),
                    line: i + 1,
                    message: "expected `NAME: 12 numbers`".into(),
                });
            };
            let v = rest
                .split_whitespace()
                .map(|s| parse_f64(path, i + 1, s, "matrix entry"))
                .collect::<Result<Vec<_>, _>>()?;
            let m: [f64; PROJECTION_LEN] =
                v.as_slice().try_into().map_err(|_| DatasetError::Parse {
                    path: path.to_path_buf(),
                    line: i + 1,
                    message: format!(
                        "{name}: expected {PROJECTION_LEN} numbers, found {}",
                        v.len()
                    ),
                })?;
            matrices.insert(name.trim().to_string(), m);
        }
        for need in ["P0", "P1"] {
            if !matrices.contains_key(need) {
                return Err(DatasetError::Invalid {
                    path: path.to_path_buf(),
                    message: format!("no {need} line"),
                });
            }
        }
        Ok(KittiCalib { matrices })
    }

    fn p(&self, name: &str) -> [f64; PROJECTION_LEN] {
        self.matrices
            .get(name)
            .copied()
            .unwrap_or([0.0; PROJECTION_LEN])
    }

    /// Left camera focal length and principal point (`P0`): (fx, fy, cx, cy).
    pub fn intrinsics(&self) -> (f64, f64, f64, f64) {
        let p = self.p("P0");
        (p[0], p[5], p[2], p[6])
    }

    /// `Camera.bf` of ORB-SLAM2: baseline x fx = -P1[0][3].
    pub fn bf(&self) -> f64 {
        -self.p("P1")[3]
    }

    /// Stereo baseline, metres.
    pub fn baseline_m(&self) -> f64 {
        self.bf() / self.p("P1")[0]
    }
}
