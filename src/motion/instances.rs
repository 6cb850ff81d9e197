//! Instance masks: a 16-bit id image plus the class of every id, the format that
//! `sfgslam synth` writes to `gt/instances/` and `--instances DIR` reads
//! (`DIR/<stem>.png` ids, `DIR/<stem>.json` `{"1": "person", ...}`); also binary mask
//! folders such as DynaSLAM's, whose connected components become instances.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::MotionError;

/// Classes that can move (the paper's set C); configurable through [`super::MaskConfig`].
/// [`BINARY_CLASS`] is in it: whoever wrote a binary mask folder (DynaSLAM's, say) marked
/// objects that can move, so `--instances DIR` masks them without `--movable object`;
/// `--movable person,...` still narrows.
pub const DEFAULT_MOVABLE: &[&str] = &[
    "person",
    "rider",
    "bicycle",
    "car",
    "motorcycle",
    "bus",
    "truck",
    BINARY_CLASS,
];

/// Class given to the connected components of a binary mask folder (no class known).
pub const BINARY_CLASS: &str = "object";

/// Per-pixel instance ids (0 = background) and the class of each id.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct InstanceMap {
    pub width: u32,
    pub height: u32,
    pub ids: Vec<u16>,
    pub classes: BTreeMap<u16, String>,
    /// Ids of low-confidence detections: masked only on their own flow evidence, never
    /// by class alone, and their tracks hold nothing until confirmed (ByteTrack's
    /// two-threshold association; see `motion::tracks`).
    pub tentative: std::collections::BTreeSet<u16>,
}

impl InstanceMap {
    pub fn empty(width: u32, height: u32) -> Self {
        Self {
            width,
            height,
            ids: vec![0; (width * height) as usize],
            classes: BTreeMap::new(),
            tentative: Default::default(),
        }
    }

    /// Adds an instance over the pixels where `pixels` is true (later instances win
    /// overlaps); returns its id.
    pub fn add(&mut self, class: &str, pixels: impl Fn(u32, u32) -> bool, bbox: [u32; 4]) -> u16 {
        let id = self
            .classes
            .keys()
            .next_back()
            .map_or(1, |k| k.saturating_add(1));
        let [x0, y0, x1, y1] = bbox;
        for y in y0..y1.min(self.height) {
            for x in x0..x1.min(self.width) {
                if pixels(x, y) {
                    self.ids[(y * self.width + x) as usize] = id;
                }
            }
        }
        self.classes.insert(id, class.to_string());
        id
    }

    /// Drops the classes (and tentative marks) of ids no pixel holds any more, after a
    /// warp or a resampling.
    pub fn retain_present(&mut self) {
        let top = self.classes.keys().next_back().copied().unwrap_or(0);
        let mut seen = vec![false; usize::from(top) + 1];
        for &id in &self.ids {
            if let Some(s) = seen.get_mut(usize::from(id)) {
                *s = true;
            }
        }
        let present = |id: &u16| seen.get(usize::from(*id)).copied().unwrap_or(false);
        self.classes.retain(|id, _| present(id));
        self.tentative.retain(present);
    }

    /// Whether two maps of one frame hold the same objects: every confident instance of
    /// either has one of the same class in the other overlapping it at IoU >= `min_iou`
    /// (tentative ones are ignored on both sides). Maps of different sizes never agree.
    pub fn agrees_with(&self, other: &InstanceMap, min_iou: f32) -> bool {
        if (self.width, self.height) != (other.width, other.height) {
            return false;
        }
        let areas_a = self.areas();
        let areas_b = other.areas();
        let mut inter: BTreeMap<(u16, u16), usize> = BTreeMap::new();
        for (&a, &b) in self.ids.iter().zip(&other.ids) {
            if a != 0 && b != 0 {
                *inter.entry((a, b)).or_insert(0) += 1;
            }
        }
        let iou = |a: u16, b: u16| {
            let n = inter.get(&(a, b)).copied().unwrap_or(0) as f32;
            let union =
                areas_a.get(&a).copied().unwrap_or(0) + areas_b.get(&b).copied().unwrap_or(0);
            n / (union as f32 - n).max(1.0)
        };
        let confident = |map: &InstanceMap, areas: &BTreeMap<u16, usize>| -> Vec<u16> {
            areas
                .keys()
                .copied()
                .filter(|id| !map.tentative.contains(id))
                .collect()
        };
        let same_class = |a: u16, b: u16| self.classes.get(&a) == other.classes.get(&b);
        let all_a = areas_a.keys().copied().collect::<Vec<_>>();
        let all_b = areas_b.keys().copied().collect::<Vec<_>>();
        confident(self, &areas_a).iter().all(|&a| {
            all_b
                .iter()
                .any(|&b| same_class(a, b) && iou(a, b) >= min_iou)
        }) && confident(other, &areas_b).iter().all(|&b| {
            all_a
                .iter()
                .any(|&a| same_class(a, b) && iou(a, b) >= min_iou)
        })
    }

    /// Pixel count of every id present in the image.
    pub fn areas(&self) -> BTreeMap<u16, usize> {
        let mut a = BTreeMap::new();
        for &id in self.ids.iter().filter(|&&id| id != 0) {
            *a.entry(id).or_insert(0) += 1;
        }
        a
    }
}

/// How a precomputed mask folder is laid out.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FolderFormat {
    /// `<stem>.png` instance ids (8 or 16 bit) + `<stem>.json` classes.
    Instances,
    /// `<stem>.png` with non-zero on moving or movable objects.
    Binary,
    /// DynaSLAM's convention: 0 on dynamic objects, non-zero elsewhere.
    DynaSlam,
}

impl FolderFormat {
    /// Instances when the folder holds any `.json`, binary otherwise.
    pub fn detect(dir: &Path) -> FolderFormat {
        let has_json = std::fs::read_dir(dir)
            .map(|d| {
                d.flatten()
                    .any(|e| e.path().extension().is_some_and(|x| x == "json"))
            })
            .unwrap_or(false);
        if has_json {
            FolderFormat::Instances
        } else {
            FolderFormat::Binary
        }
    }
}

fn file_err(path: &Path, message: impl Into<String>) -> MotionError {
    MotionError::File {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

/// Reads the masks of frame `stem` from `dir`.
pub fn read_folder(
    dir: &Path,
    stem: &str,
    format: FolderFormat,
) -> Result<InstanceMap, MotionError> {
    let png: PathBuf = dir.join(format!("{stem}.png"));
    let img = image::open(&png).map_err(|e| file_err(&png, e.to_string()))?;
    let (width, height) = (img.width(), img.height());
    let raw = img.into_luma16().into_raw();
    match format {
        FolderFormat::Instances => {
            let json = dir.join(format!("{stem}.json"));
            let text =
                std::fs::read_to_string(&json).map_err(|e| file_err(&json, e.to_string()))?;
            let map: BTreeMap<String, String> = serde_json::from_str(&text)
                .map_err(|e| file_err(&json, format!("not an id -> class object: {e}")))?;
            let mut classes = BTreeMap::new();
            for (k, v) in map {
                let id: u16 = k.parse().map_err(|_| {
                    file_err(&json, format!("instance id {k:?} is not a 16-bit number"))
                })?;
                classes.insert(id, v);
            }
            // 8-bit PNGs were scaled to 16 bits by `into_luma16`: undo it.
            let scale = if raw.iter().all(|&v| v % 257 == 0) && raw.iter().any(|&v| v > 255) {
                257
            } else {
                1
            };
            let ids: Vec<u16> = raw.iter().map(|&v| v / scale).collect();
            if let Some(&missing) = ids
                .iter()
                .find(|&&id| id != 0 && !classes.contains_key(&id))
            {
                return Err(file_err(
                    &json,
                    format!("instance id {missing} in the PNG has no class"),
                ));
            }
            Ok(InstanceMap {
                width,
                height,
                ids,
                classes,
                tentative: Default::default(),
            })
        }
        FolderFormat::Binary | FolderFormat::DynaSlam => {
            let on: Vec<bool> = raw
                .iter()
                .map(|&v| (v != 0) == (format == FolderFormat::Binary))
                .collect();
            Ok(components(width, height, &on))
        }
    }
}

/// 4-connected components of a binary image, each an instance of [`BINARY_CLASS`].
pub fn components(width: u32, height: u32, on: &[bool]) -> InstanceMap {
    let mut map = InstanceMap::empty(width, height);
    let (w, h) = (width as usize, height as usize);
    let mut next: u16 = 1;
    let mut stack = Vec::new();
    for start in 0..w * h {
        if !on[start] || map.ids[start] != 0 {
            continue;
        }
        map.ids[start] = next;
        stack.push(start);
        while let Some(i) = stack.pop() {
            let (x, y) = (i % w, i / w);
            let mut visit = |j: usize| {
                if on[j] && map.ids[j] == 0 {
                    map.ids[j] = next;
                    stack.push(j);
                }
            };
            if x > 0 {
                visit(i - 1);
            }
            if x + 1 < w {
                visit(i + 1);
            }
            if y > 0 {
                visit(i - w);
            }
            if y + 1 < h {
                visit(i + w);
            }
        }
        map.classes.insert(next, BINARY_CLASS.to_string());
        next = next.saturating_add(1);
    }
    map
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn components_label_separate_blobs() {
        let (w, h) = (10, 4);
        let mut on = vec![false; 40];
        for y in 0..4 {
            on[y * 10 + 1] = true;
            on[y * 10 + 7] = true;
            on[y * 10 + 8] = true;
        }
        let m = components(w, h, &on);
        assert_eq!(m.classes.len(), 2);
        let a = m.areas();
        assert_eq!(a.values().copied().collect::<Vec<_>>(), vec![4, 8]);
    }

    fn boxes(list: &[(&str, [u32; 4])]) -> InstanceMap {
        let mut m = InstanceMap::empty(40, 20);
        for (class, b) in list {
            m.add(class, |_, _| true, *b);
        }
        m
    }

    #[test]
    fn maps_agree_when_every_confident_object_has_its_overlapping_twin() {
        let a = boxes(&[("person", [0, 0, 10, 10]), ("car", [20, 0, 30, 10])]);
        // Shifted by 2 px (IoU 0.67), ids in another order: the same objects.
        let b = boxes(&[("car", [22, 0, 32, 10]), ("person", [2, 0, 12, 10])]);
        assert!(a.agrees_with(&b, 0.5) && b.agrees_with(&a, 0.5));
        // Shifted by 5 px (IoU 0.33): drifted.
        let far = boxes(&[("person", [5, 0, 15, 10]), ("car", [20, 0, 30, 10])]);
        assert!(!a.agrees_with(&far, 0.5));
        // Same place, another class.
        let class = boxes(&[("bicycle", [0, 0, 10, 10]), ("car", [20, 0, 30, 10])]);
        assert!(!a.agrees_with(&class, 0.5));
        // Someone new, either way round.
        let mut more = a.clone();
        let id = more.add("person", |_, _| true, [32, 10, 40, 20]);
        assert!(!a.agrees_with(&more, 0.5) && !more.agrees_with(&a, 0.5));
        // ... unless only faintly detected.
        more.tentative.insert(id);
        assert!(a.agrees_with(&more, 0.5) && more.agrees_with(&a, 0.5));
        assert!(!a.agrees_with(&InstanceMap::empty(20, 20), 0.5));
    }

    #[test]
    fn instance_folder_round_trip_and_missing_class_error() {
        let dir = tempfile::tempdir().unwrap();
        let mut img = image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::new(4, 2);
        img.put_pixel(1, 0, image::Luma([3]));
        img.put_pixel(2, 1, image::Luma([300]));
        img.save(dir.path().join("f.png")).unwrap();
        std::fs::write(
            dir.path().join("f.json"),
            r#"{"3": "person", "300": "chair"}"#,
        )
        .unwrap();
        let m = read_folder(dir.path(), "f", FolderFormat::Instances).unwrap();
        assert_eq!(m.ids[1], 3);
        assert_eq!(m.ids[6], 300);
        assert_eq!(m.classes[&300], "chair");
        std::fs::write(dir.path().join("f.json"), r#"{"3": "person"}"#).unwrap();
        let err = read_folder(dir.path(), "f", FolderFormat::Instances)
            .unwrap_err()
            .to_string();
        assert!(err.contains("f.json") && err.contains("300"), "{err}");
        let err = read_folder(dir.path(), "nope", FolderFormat::Instances)
            .unwrap_err()
            .to_string();
        assert!(err.contains("nope.png"), "{err}");
    }
}
