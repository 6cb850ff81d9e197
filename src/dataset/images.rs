//! A plain folder of images (PNG or JPEG) played in file-name order at a fixed frame
//! rate: frame i has stamp i / fps. For footage that comes without an index file.

use std::path::Path;

use super::{stem_of, DatasetError, FrameRecord, SensorKind, Sequence};

/// File extensions the `image` crate is built to read here.
const EXTENSIONS: [&str; 3] = ["png", "jpg", "jpeg"];

/// A monocular sequence of every PNG / JPEG in `dir`, sorted by file name.
pub fn open(dir: &Path, fps: f64) -> Result<Sequence, DatasetError> {
    if !(fps.is_finite() && fps > 0.0) {
        return Err(DatasetError::Invalid {
            path: dir.to_path_buf(),
            message: format!("fps must be > 0, got {fps}"),
        });
    }
    let rd = std::fs::read_dir(dir).map_err(|source| DatasetError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut paths: Vec<_> = rd
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| {
            p.is_file()
                && p.extension()
                    .and_then(|x| x.to_str())
                    .is_some_and(|x| EXTENSIONS.contains(&x.to_ascii_lowercase().as_str()))
        })
        .collect();
    paths.sort_by(|a, b| a.file_name().cmp(&b.file_name()));
    if paths.is_empty() {
        return Err(DatasetError::Invalid {
            path: dir.to_path_buf(),
            message: "no .png or .jpg images".into(),
        });
    }
    let frames = paths
        .into_iter()
        .enumerate()
        .map(|(index, image)| FrameRecord {
            index,
            stamp: index as f64 / fps,
            stem: stem_of(&image),
            image,
            right: None,
            depth: None,
        })
        .collect();
    Ok(Sequence {
        kind: SensorKind::Mono,
        root: dir.to_path_buf(),
        frames,
    })
}
