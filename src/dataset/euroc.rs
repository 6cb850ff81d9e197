//! EuRoC MAV sequences (ASL layout): `mav0/cam0/data.csv` and `mav0/cam1/data.csv`
//! (`#timestamp [ns],filename`, images under `camN/data/`), ground truth in
//! `mav0/state_groundtruth_estimate0/data.csv`. Stamps are integer nanoseconds; frames
//! get seconds computed as evo does (the integer as a double, divided by 1e9). The
//! images are raw: stereo runs rectify them with the settings' `LEFT.*` / `RIGHT.*`.
//!
//! [`open_stereo_folders`] reads the layout ORB-SLAM2's `stereo_euroc` example takes
//! instead: a left and a right image folder plus a file of nanosecond stamps.

use std::path::{Path, PathBuf};

use super::{read_text, require_file, stem_of, DatasetError, FrameRecord, SensorKind, Sequence};

/// EuRoC stamps are nanoseconds.
const NANOS_PER_SECOND: f64 = 1e9;

/// `dir` itself when it is the `mav0` folder, else `dir/mav0`.
pub fn mav0(dir: &Path) -> PathBuf {
    if dir.join("cam0").is_dir() {
        dir.to_path_buf()
    } else {
        dir.join("mav0")
    }
}

/// The ground-truth csv of a sequence, if the sequence has one.
pub fn ground_truth_path(dir: &Path) -> Option<PathBuf> {
    let p = mav0(dir)
        .join("state_groundtruth_estimate0")
        .join("data.csv");
    p.is_file().then_some(p)
}

/// (nanosecond stamp, image path, csv line) per row of `camN/data.csv`.
fn read_camera(cam: &Path) -> Result<Vec<(u64, PathBuf, usize)>, DatasetError> {
    let csv = cam.join("data.csv");
    let text = read_text(&csv, " (EuRoC camera index)")?;
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let t = line.trim();
        if t.is_empty() || t.starts_with('#') {
            continue;
        }
        let parse = |message: String| DatasetError::Parse {
            path: csv.clone(),
            line: i + 1,
            message,
        };
        let f: Vec<&str> = t.split(',').map(str::trim).collect();
        if f.len() != 2 {
            return Err(parse(format!(
                "expected `timestamp_ns,filename`, found {} fields",
                f.len()
            )));
        }
        let ns: u64 = f[0]
            .parse()
            .map_err(|_| parse(format!("time stamp is not integer nanoseconds: {:?}", f[0])))?;
        let image = cam.join("data").join(f[1]);
        require_file(&image, &format!(" (listed in {}:{})", csv.display(), i + 1))?;
        out.push((ns, image, i + 1));
    }
    if out.is_empty() {
        return Err(DatasetError::Invalid {
            path: csv,
            message: "lists no images".into(),
        });
    }
    Ok(out)
}

fn record(index: usize, ns: u64, image: PathBuf, right: Option<PathBuf>) -> FrameRecord {
    FrameRecord {
        index,
        stamp: ns as f64 / NANOS_PER_SECOND,
        stem: stem_of(&image),
        image,
        right,
        depth: None,
    }
}

/// A stereo sequence: cam0 left, cam1 right, paired row by row (equal counts and
/// equal stamps required: EuRoC's cameras are hardware-synchronised).
pub fn open_stereo(dir: &Path) -> Result<Sequence, DatasetError> {
    let m = mav0(dir);
    let left = read_camera(&m.join("cam0"))?;
    let right = read_camera(&m.join("cam1"))?;
    if left.len() != right.len() {
        return Err(DatasetError::UnequalStereo {
            left: m.join("cam0/data.csv"),
            n_left: left.len(),
            right: m.join("cam1/data.csv"),
            n_right: right.len(),
        });
    }
    let mut frames = Vec::with_capacity(left.len());
    for (index, ((ns_l, l, _), (ns_r, r, line_r))) in left.into_iter().zip(right).enumerate() {
        if ns_l != ns_r {
            return Err(DatasetError::Parse {
                path: m.join("cam1/data.csv"),
                line: line_r,
                message: format!(
                    "right stamp {ns_r} differs from left stamp {ns_l} of the same row"
                ),
            });
        }
        frames.push(record(index, ns_l, l, Some(r)));
    }
    Ok(Sequence {
        kind: SensorKind::Stereo,
        root: dir.to_path_buf(),
        frames,
    })
}

/// A monocular sequence from cam0.
pub fn open_mono(dir: &Path) -> Result<Sequence, DatasetError> {
    let m = mav0(dir);
    let frames = read_camera(&m.join("cam0"))?
        .into_iter()
        .enumerate()
        .map(|(index, (ns, image, _))| record(index, ns, image, None))
        .collect();
    Ok(Sequence {
        kind: SensorKind::Mono,
        root: dir.to_path_buf(),
        frames,
    })
}

/// A stereo sequence in the layout ORB-SLAM2's `stereo_euroc` reads: `times` lists one
/// integer nanosecond stamp per line (EuRoC_TimeStamps/*.txt), and frame `t` is
/// `left_dir/<t>.png` with `right_dir/<t>.png`. The folders and `times` must exist; the
/// images are not checked here: as in ORB-SLAM2, an image missing in the middle ends the
/// run at that frame (loading names the file), and the trajectory so far is kept.
pub fn open_stereo_folders(
    left_dir: &Path,
    right_dir: &Path,
    times: &Path,
) -> Result<Sequence, DatasetError> {
    for (dir, what) in [(left_dir, "left"), (right_dir, "right")] {
        if !dir.is_dir() {
            return Err(DatasetError::Missing {
                path: dir.to_path_buf(),
                hint: format!(" ({what} image folder)"),
            });
        }
    }
    let text = read_text(times, " (time stamps, one nanosecond integer per line)")?;
    let mut frames = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let t = line.trim();
        if t.is_empty() {
            continue;
        }
        let ns: u64 = t.parse().map_err(|_| DatasetError::Parse {
            path: times.to_path_buf(),
            line: i + 1,
            message: format!("time stamp is not integer nanoseconds: {t:?}"),
        })?;
        let name = format!("{ns}.png");
        let index = frames.len();
        frames.push(record(
            index,
            ns,
            left_dir.join(&name),
            Some(right_dir.join(&name)),
        ));
    }
    if frames.is_empty() {
        return Err(DatasetError::Invalid {
            path: times.to_path_buf(),
            message: "lists no time stamps".into(),
        });
    }
    Ok(Sequence {
        kind: SensorKind::Stereo,
        root: left_dir.to_path_buf(),
        frames,
    })
}
