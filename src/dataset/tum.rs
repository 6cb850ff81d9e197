//! TUM RGB-D sequences.
//!
//! A sequence folder holds `rgb.txt` and `depth.txt` (`stamp path` per line, `#`
//! comments) and the images they name. ORB-SLAM2's `rgbd_tum` instead reads an
//! associations file (`t_rgb rgb/F.png t_depth depth/F.png`) made by TUM's
//! `associate.py`; [`open_associations`] reads such a file, [`open_rgbd`] does the
//! association itself the way `associate.py` does (see [`associate`]) and
//! [`open_mono`] uses `rgb.txt` alone. Frame stamps are the colour image stamps.

use std::path::{Path, PathBuf};

use super::{
    parse_f64, read_text, require_file, stem_of, DatasetError, FrameRecord, SensorKind, Sequence,
};

/// `associate.py`'s default `--max_difference`, seconds.
pub const MAX_ASSOCIATION_DIFF: f64 = 0.02;

/// One line of `rgb.txt` / `depth.txt`.
#[derive(Debug, Clone, PartialEq)]
pub struct ListEntry {
    pub stamp: f64,
    pub file: String,
    pub line: usize,
}

/// Reads a TUM list file (`stamp path`; `#` comments and blank lines skipped).
pub fn read_list(path: &Path) -> Result<Vec<ListEntry>, DatasetError> {
    let text = read_text(path, "")?;
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = line
            .split([' ', '\t', ','])
            .filter(|s| !s.is_empty())
            .collect();
        if fields.len() != 2 {
            return Err(DatasetError::Parse {
                path: path.to_path_buf(),
                line: i + 1,
                message: format!(
                    "expected `timestamp filename`, found {} fields",
                    fields.len()
                ),
            });
        }
        out.push(ListEntry {
            stamp: parse_f64(path, i + 1, fields[0], "time stamp")?,
            file: fields[1].to_string(),
            line: i + 1,
        });
    }
    Ok(out)
}

/// TUM `associate.py`: every pair with |a - (b + offset)| < max_diff is a candidate;
/// candidates are taken greedily by increasing difference (ties by a, then b), each
/// stamp used at most once; the result is sorted by `first`'s index.
pub fn associate(first: &[f64], second: &[f64], offset: f64, max_diff: f64) -> Vec<(usize, usize)> {
    // Second stamps sorted, so each first stamp only looks at a window.
    let mut order: Vec<usize> = (0..second.len()).collect();
    order.sort_by(|&i, &j| second[i].total_cmp(&second[j]));
    let sorted: Vec<f64> = order.iter().map(|&i| second[i] + offset).collect();
    let mut candidates = Vec::new();
    for (a, &ta) in first.iter().enumerate() {
        let lo = sorted.partition_point(|&t| t <= ta - max_diff);
        for k in lo..sorted.len() {
            if sorted[k] >= ta + max_diff {
                break;
            }
            let d = (ta - sorted[k]).abs();
            if d < max_diff {
                candidates.push((d, a, order[k]));
            }
        }
    }
    candidates.sort_by(|x, y| {
        x.0.total_cmp(&y.0)
            .then(first[x.1].total_cmp(&first[y.1]))
            .then(second[x.2].total_cmp(&second[y.2]))
    });
    let mut used_a = vec![false; first.len()];
    let mut used_b = vec![false; second.len()];
    let mut out = Vec::new();
    for (_, a, b) in candidates {
        if !used_a[a] && !used_b[b] {
            used_a[a] = true;
            used_b[b] = true;
            out.push((a, b));
        }
    }
    out.sort_unstable();
    out
}

fn frame(index: usize, stamp: f64, image: PathBuf, depth: Option<PathBuf>) -> FrameRecord {
    FrameRecord {
        index,
        stamp,
        stem: stem_of(&image),
        image,
        right: None,
        depth,
    }
}

fn checked(dir: &Path, file: &str, listed_in: &Path, line: usize) -> Result<PathBuf, DatasetError> {
    let p = dir.join(file);
    require_file(&p, &format!(" (listed in {}:{line})", listed_in.display()))?;
    Ok(p)
}

/// An RGB-D sequence from an associations file (`t_rgb rgb t_depth depth` per line),
/// paths relative to `dir`, as `rgbd_tum SEQUENCE ASSOCIATIONS` reads it.
pub fn open_associations(dir: &Path, associations: &Path) -> Result<Sequence, DatasetError> {
    let text = read_text(associations, " (the associations file)")?;
    let mut frames = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let f: Vec<&str> = line.split_whitespace().collect();
        if f.len() != 4 {
            return Err(DatasetError::Parse {
                path: associations.to_path_buf(),
                line: i + 1,
                message: format!(
                    "expected `t_rgb rgb_file t_depth depth_file`, found {} fields",
                    f.len()
                ),
            });
        }
        let stamp = parse_f64(associations, i + 1, f[0], "rgb time stamp")?;
        parse_f64(associations, i + 1, f[2], "depth time stamp")?;
        let rgb = checked(dir, f[1], associations, i + 1)?;
        let depth = checked(dir, f[3], associations, i + 1)?;
        frames.push(frame(frames.len(), stamp, rgb, Some(depth)));
    }
    non_empty(
        associations,
        Sequence {
            kind: SensorKind::Rgbd,
            root: dir.to_path_buf(),
            frames,
        },
    )
}

/// An RGB-D sequence from `dir/rgb.txt` and `dir/depth.txt`, associated like
/// `associate.py` with [`MAX_ASSOCIATION_DIFF`]; unmatched images are dropped.
pub fn open_rgbd(dir: &Path) -> Result<Sequence, DatasetError> {
    let rgb_txt = dir.join("rgb.txt");
    let depth_txt = dir.join("depth.txt");
    let rgb = read_list(&rgb_txt)?;
    let depth = read_list(&depth_txt)?;
    let pairs = associate(
        &rgb.iter().map(|e| e.stamp).collect::<Vec<_>>(),
        &depth.iter().map(|e| e.stamp).collect::<Vec<_>>(),
        0.0,
        MAX_ASSOCIATION_DIFF,
    );
    let mut frames = Vec::with_capacity(pairs.len());
    for (a, b) in pairs {
        let image = checked(dir, &rgb[a].file, &rgb_txt, rgb[a].line)?;
        let d = checked(dir, &depth[b].file, &depth_txt, depth[b].line)?;
        frames.push(frame(frames.len(), rgb[a].stamp, image, Some(d)));
    }
    if frames.is_empty() {
        return Err(DatasetError::Invalid {
            path: dir.to_path_buf(),
            message: format!(
                "no rgb.txt stamp has a depth.txt stamp within {MAX_ASSOCIATION_DIFF} s"
            ),
        });
    }
    Ok(Sequence {
        kind: SensorKind::Rgbd,
        root: dir.to_path_buf(),
        frames,
    })
}

/// A monocular sequence from `dir/rgb.txt`, as `mono_tum` reads it.
pub fn open_mono(dir: &Path) -> Result<Sequence, DatasetError> {
    let rgb_txt = dir.join("rgb.txt");
    let mut frames = Vec::new();
    for e in read_list(&rgb_txt)? {
        let image = checked(dir, &e.file, &rgb_txt, e.line)?;
        frames.push(frame(frames.len(), e.stamp, image, None));
    }
    non_empty(
        &rgb_txt,
        Sequence {
            kind: SensorKind::Mono,
            root: dir.to_path_buf(),
            frames,
        },
    )
}

fn non_empty(path: &Path, seq: Sequence) -> Result<Sequence, DatasetError> {
    if seq.is_empty() {
        Err(DatasetError::Invalid {
            path: path.to_path_buf(),
            message: "lists no frames".into(),
        })
    } else {
        Ok(seq)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn greedy_unique_smallest_difference_first() {
        // 1.00 is close to both 1.005 and 1.012: it takes 1.005; 1.01 then takes 1.012.
        let a = [1.00, 1.01, 2.0];
        let b = [1.012, 1.005, 2.05];
        assert_eq!(associate(&a, &b, 0.0, 0.02), vec![(0, 1), (1, 0)]);
        // Offset shifts the second list.
        assert_eq!(associate(&[5.0], &[4.0], 1.0, 0.02), vec![(0, 0)]);
    }
}
