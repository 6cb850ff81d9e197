//! Motion masks against per-object ground truth: how often each mover is covered, how
//! long the runs of misses are, and how often static objects are flagged.
//!
//! Why per object and per frame rather than a pixel IoU: what breaks a map is a walker
//! left unmasked for a run of frames (its points enter the map), or a static person
//! masked for a long time (their points are lost); an IoU averaged over pixels hides a
//! second, smaller walker behind a large one.
//!
//! Definitions (those of the masks issue's acceptance):
//! - an object is *visible* in a frame with at least [`MIN_VISIBLE_PX`] pixels;
//! - a mover is *covered* when at least [`COVERED_SHARE`] of its visible pixels are
//!   masked; a static object is *flagged* by the same rule;
//! - a static object is judged on its pixels farther than [`STATIC_MARGIN_PX`] from
//!   every mover: the mask is dilated on purpose, and a sliver of a seated person seen
//!   between a walker's legs is covered by the walker's mask, not flagged on its own;
//! - movers are the objects marked moving, within their `moving_from` / `moving_until`
//!   interval when they have one (a box before it is pushed is neither mover nor static).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::motion::fusion::dilate;

/// Fewest visible pixels for an object to count in a frame.
pub const MIN_VISIBLE_PX: usize = 1500;
/// Share of an object's visible pixels that must be masked for it to count as masked.
pub const COVERED_SHARE: f64 = 0.5;
/// Static pixels this close to a mover are not judged (the default dilation, 3 px, and
/// DIS's halo around a mover's silhouette).
pub const STATIC_MARGIN_PX: u32 = 8;

#[derive(Debug, thiserror::Error)]
pub enum MaskEvalError {
    #[error("{path}: {message}")]
    File { path: PathBuf, message: String },
    #[error("{0}: no ground-truth instance masks")]
    Empty(PathBuf),
}

fn file_err(path: &Path, message: impl ToString) -> MaskEvalError {
    MaskEvalError::File {
        path: path.to_path_buf(),
        message: message.to_string(),
    }
}

/// One object of `gt/objects.json`, as `sfgslam synth` writes it.
pub use crate::synth::ObjectInfo as ObjectTruth;

/// One object's record.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct ObjectScore {
    pub id: u16,
    pub class: String,
    /// "mover" or "static".
    pub kind: &'static str,
    /// Frames in which it was visible (and, for a mover, moving).
    pub frames: usize,
    /// Of those, frames masked (covered movers, flagged statics).
    pub masked: usize,
    /// Longest run of consecutive visible frames not masked (movers).
    pub longest_miss_run: usize,
    #[serde(skip)]
    run: usize,
}

impl ObjectScore {
    pub fn share(&self) -> f64 {
        if self.frames == 0 {
            0.0
        } else {
            self.masked as f64 / self.frames as f64
        }
    }
}

/// Accumulates [`ObjectScore`]s frame by frame.
#[derive(Debug, Clone)]
pub struct MaskScorer {
    objects: Vec<ObjectTruth>,
    scores: BTreeMap<u16, ObjectScore>,
}

/// The whole record.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct MaskReport {
    pub objects: Vec<ObjectScore>,
    /// Lowest coverage of a mover, longest miss run of any mover, highest flag share of a
    /// static object (0 when there are none).
    pub min_mover_share: f64,
    pub max_miss_run: usize,
    pub max_static_share: f64,
}

impl MaskScorer {
    pub fn new(objects: Vec<ObjectTruth>) -> Self {
        Self {
            objects,
            scores: BTreeMap::new(),
        }
    }

    /// One frame at time `t`: ground-truth ids per pixel (rows of `width`) and our mask.
    pub fn add(&mut self, t: f64, width: u32, ids: &[u16], mask: &[bool]) {
        let movers: Vec<u16> = self
            .objects
            .iter()
            .filter(|o| o.moving_at(t))
            .map(|o| o.id)
            .collect();
        let mover_px: Vec<bool> = ids.iter().map(|id| movers.contains(id)).collect();
        let height = (ids.len() / width.max(1) as usize) as u32;
        let near_mover = dilate(&mover_px, width, height, STATIC_MARGIN_PX);
        let mut area: BTreeMap<u16, (usize, usize)> = BTreeMap::new();
        for ((&id, &m), &near) in ids.iter().zip(mask).zip(&near_mover) {
            if id != 0 && (movers.contains(&id) || !near) {
                let e = area.entry(id).or_insert((0, 0));
                e.0 += 1;
                e.1 += usize::from(m);
            }
        }
        for o in &self.objects {
            let kind = if o.moving_at(t) {
                "mover"
            } else if !o.moving {
                "static"
            } else {
                continue;
            };
            let Some(&(px, masked)) = area.get(&o.id) else {
                continue;
            };
            if px < MIN_VISIBLE_PX {
                continue;
            }
            let s = self.scores.entry(o.id).or_insert_with(|| ObjectScore {
                id: o.id,
                class: o.class.clone(),
                kind,
                ..ObjectScore::default()
            });
            s.kind = kind;
            s.frames += 1;
            let hit = masked as f64 >= COVERED_SHARE * px as f64;
            s.masked += usize::from(hit);
            if kind == "mover" {
                s.run = if hit { 0 } else { s.run + 1 };
                s.longest_miss_run = s.longest_miss_run.max(s.run);
            }
        }
    }

    pub fn report(&self) -> MaskReport {
        let objects: Vec<ObjectScore> = self.scores.values().cloned().collect();
        let movers = objects.iter().filter(|s| s.kind == "mover");
        let statics = objects.iter().filter(|s| s.kind == "static");
        MaskReport {
            min_mover_share: movers.clone().map(ObjectScore::share).fold(1.0, f64::min),
            max_miss_run: movers.map(|s| s.longest_miss_run).max().unwrap_or(0),
            max_static_share: statics.map(ObjectScore::share).fold(0.0, f64::max),
            objects,
        }
    }
}

/// Reads `gt/objects.json`.
pub fn read_objects(gt_dir: &Path) -> Result<Vec<ObjectTruth>, MaskEvalError> {
    #[derive(serde::Deserialize)]
    struct Objects {
        objects: Vec<ObjectTruth>,
    }
    let path = gt_dir.join("objects.json");
    let text = std::fs::read_to_string(&path).map_err(|e| file_err(&path, e))?;
    let o: Objects = serde_json::from_str(&text).map_err(|e| file_err(&path, e))?;
    Ok(o.objects)
}

/// Scores a folder of masks (`<stem>.png`, non-zero = masked, as `sfgslam masks` writes)
/// against a synthetic sequence's `gt/` folder. Frames are the ground truth's, in stem
/// order; their time is the stem's stamp relative to the first. The first `skip` frames
/// are left out (the first has no flow partner).
pub fn score_folder(gt_dir: &Path, masks: &Path, skip: usize) -> Result<MaskReport, MaskEvalError> {
    let mut scorer = MaskScorer::new(read_objects(gt_dir)?);
    let inst_dir = gt_dir.join("instances");
    let mut stems: Vec<String> = std::fs::read_dir(&inst_dir)
        .map_err(|e| file_err(&inst_dir, e))?
        .flatten()
        .filter_map(|e| {
            let p = e.path();
            (p.extension()? == "png").then(|| p.file_stem()?.to_str().map(String::from))?
        })
        .collect();
    stems.sort();
    let t0 = stems
        .first()
        .ok_or_else(|| MaskEvalError::Empty(inst_dir.clone()))?
        .parse::<f64>()
        .unwrap_or(0.0);
    for (i, stem) in stems.iter().enumerate().skip(skip) {
        let gt_png = inst_dir.join(format!("{stem}.png"));
        let ids = image::open(&gt_png)
            .map_err(|e| file_err(&gt_png, e))?
            .into_luma16();
        let ours_png = masks.join(format!("{stem}.png"));
        let ours = image::open(&ours_png)
            .map_err(|e| file_err(&ours_png, e))?
            .into_luma8();
        if ours.dimensions() != ids.dimensions() {
            return Err(file_err(&ours_png, "not the size of the ground truth"));
        }
        let mask: Vec<bool> = ours.as_raw().iter().map(|&v| v != 0).collect();
        let t = stem.parse::<f64>().map_or(i as f64, |s| s - t0);
        scorer.add(t, ids.width(), ids.as_raw(), &mask);
    }
    Ok(scorer.report())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn obj(id: u16, moving: bool) -> ObjectTruth {
        ObjectTruth {
            id,
            class: "person".into(),
            moving,
            moving_from: None,
            moving_until: None,
        }
    }

    #[test]
    fn coverage_runs_and_flags() {
        let mut s = MaskScorer::new(vec![obj(1, true), obj(2, false)]);
        // 100x60: object 1 on rows 0-19, object 2 on rows 30-59 (2000 and 3000 px).
        let ids: Vec<u16> = (0..6000)
            .map(|i| match i / 100 {
                0..=19 => 1,
                30.. => 2,
                _ => 0,
            })
            .collect();
        let covered: Vec<bool> = (0..6000).map(|i| i < 1000).collect();
        let missed: Vec<bool> = (0..6000).map(|i| i < 999).collect();
        let flagged: Vec<bool> = (0..6000).map(|i| i >= 3000).collect();
        for (t, m) in [&covered, &missed, &missed, &covered, &flagged]
            .into_iter()
            .enumerate()
        {
            s.add(t as f64, 100, &ids, m);
        }
        let r = s.report();
        assert_eq!(r.objects[0].frames, 5);
        assert_eq!(
            r.objects[0].masked, 2,
            "exactly half counts, one pixel less not"
        );
        assert_eq!(r.max_miss_run, 2);
        assert!((r.max_static_share - 0.2).abs() < 1e-9);
        // Static pixels next to a mover are not judged: a 1600 px object right under
        // object 1 has only 800 px beyond the margin, too few to count.
        let mut s = MaskScorer::new(vec![obj(1, true), obj(2, false)]);
        let ids: Vec<u16> = (0..3600).map(|i| if i < 2000 { 1 } else { 2 }).collect();
        s.add(0.0, 100, &ids, &vec![true; 3600]);
        assert!(s.report().objects.iter().all(|o| o.kind == "mover"));
    }

    #[test]
    fn moving_interval_and_small_objects() {
        let mut box_ = obj(1, true);
        box_.class = "box".into();
        box_.moving_from = Some(1.0);
        let mut s = MaskScorer::new(vec![box_]);
        let ids = vec![1u16; 2000];
        let none = vec![false; 2000];
        s.add(0.5, 100, &ids, &none); // before the push: not counted
        s.add(1.5, 100, &ids, &none);
        s.add(2.0, 100, &ids[..1000], &none[..1000]); // too small to count
        let r = s.report();
        assert_eq!(r.objects[0].frames, 1);
        assert_eq!(r.max_miss_run, 1);
    }
}
