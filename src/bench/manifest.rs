//! The benchmark manifest and its expansion into runs.
//!
//! ```toml
//! vocabulary = "-"                       # default for every sequence ("-": shipped)
//! variants = ["off", "semantic", "flow", "semantic-flow"]
//!
//! [[variant]]                            # optional extra variants with their own flags
//! name = "sf-mth0.3"
//! args = ["--motion-removal", "semantic-flow", "--m-th", "0.3"]
//!
//! [[sequence]]
//! name = "fr3/walking_xyz"
//! format = "tum"                         # tum | kitti | euroc
//! path = "/data/tum/rgbd_dataset_freiburg3_walking_xyz"
//! settings = "/data/tum/TUM3.yaml"
//! associations = "associations.txt"      # tum: relative to path
//! groundtruth = "groundtruth.txt"        # relative to path unless absolute
//! args = []                              # extra flags for this sequence's runs
//! ```
//! Relative paths are resolved against the manifest's folder (sequence paths) or the
//! sequence folder (associations, ground truth, EuRoC's mav0 layout).

use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::BenchError;

/// The paper's four columns, used when a manifest names no variants.
pub const DEFAULT_VARIANTS: [&str; 4] = ["off", "semantic", "flow", "semantic-flow"];

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum SequenceFormat {
    Tum,
    Kitti,
    Euroc,
}

impl SequenceFormat {
    /// `sfgslam run` mode for the format's usual sensor.
    pub fn default_sensor(self) -> &'static str {
        match self {
            SequenceFormat::Tum => "rgbd",
            SequenceFormat::Kitti | SequenceFormat::Euroc => "stereo",
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            SequenceFormat::Tum => "tum",
            SequenceFormat::Kitti => "kitti",
            SequenceFormat::Euroc => "euroc",
        }
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SequenceSpec {
    pub name: String,
    pub format: SequenceFormat,
    pub path: PathBuf,
    pub settings: PathBuf,
    #[serde(default)]
    pub associations: Option<PathBuf>,
    pub groundtruth: PathBuf,
    /// rgbd | stereo | mono (default by format; mono: TUM layout only).
    #[serde(default)]
    pub sensor: Option<String>,
    #[serde(default)]
    pub vocabulary: Option<String>,
    #[serde(default)]
    pub args: Vec<String>,
}

impl SequenceSpec {
    pub fn sensor(&self) -> &str {
        self.sensor
            .as_deref()
            .unwrap_or(self.format.default_sensor())
    }
}

#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct VariantSpec {
    pub name: String,
    pub args: Vec<String>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct ManifestFile {
    #[serde(default)]
    vocabulary: Option<String>,
    #[serde(default)]
    variants: Option<Vec<String>>,
    #[serde(default)]
    variant: Vec<VariantSpec>,
    #[serde(default)]
    deterministic: bool,
    sequence: Vec<SequenceSpec>,
}

#[derive(Debug, Clone)]
pub struct Manifest {
    pub path: PathBuf,
    pub vocabulary: String,
    pub deterministic: bool,
    pub sequences: Vec<SequenceSpec>,
    pub variants: Vec<VariantSpec>,
}

impl Manifest {
    pub fn load(path: &Path) -> Result<Self, BenchError> {
        let err = |message: String| BenchError::Manifest {
            path: path.to_path_buf(),
            message,
        };
        let text = std::fs::read_to_string(path).map_err(|e| err(e.to_string()))?;
        let file: ManifestFile = toml::from_str(&text).map_err(|e| err(e.to_string()))?;
        if file.sequence.is_empty() {
            return Err(err("no [[sequence]] entries".into()));
        }
        let base = path.parent().unwrap_or(Path::new("."));
        let mut sequences = file.sequence;
        for s in &mut sequences {
            if s.path.is_relative() {
                s.path = base.join(&s.path);
            }
            if s.settings.is_relative() {
                s.settings = base.join(&s.settings);
            }
            if s.groundtruth.is_relative() {
                s.groundtruth = s.path.join(&s.groundtruth);
            }
            if let Some(a) = &mut s.associations {
                if a.is_relative() {
                    *a = s.path.join(&*a);
                }
            }
            if !matches!(s.sensor(), "rgbd" | "stereo" | "mono") {
                return Err(err(format!(
                    "sequence {:?}: sensor must be rgbd, stereo or mono",
                    s.name
                )));
            }
            // Monocular runs are scored on the keyframe trajectory (TUM, Sim(3)): the
            // KITTI devkit needs one pose per frame, EuRoC would need raw-camera settings.
            if s.sensor() == "mono" && s.format != SequenceFormat::Tum {
                return Err(err(format!(
                    "sequence {:?}: sensor mono needs format tum, not {}",
                    s.name,
                    s.format.name()
                )));
            }
        }
        let mut names: Vec<&String> = sequences.iter().map(|s| &s.name).collect();
        names.sort();
        if let Some(w) = names.windows(2).find(|w| w[0] == w[1]) {
            return Err(err(format!("sequence name {:?} appears twice", w[0])));
        }
        let mut variants: Vec<VariantSpec> = file
            .variants
            .unwrap_or_else(|| {
                if file.variant.is_empty() {
                    DEFAULT_VARIANTS.iter().map(|s| s.to_string()).collect()
                } else {
                    Vec::new()
                }
            })
            .into_iter()
            .map(|v| -> Result<VariantSpec, BenchError> {
                v.parse::<crate::motion::Variant>()
                    .map_err(|e| err(e.to_string()))?;
                Ok(VariantSpec {
                    args: vec!["--motion-removal".into(), v.clone()],
                    name: v,
                })
            })
            .collect::<Result<_, _>>()?;
        variants.extend(file.variant);
        Ok(Manifest {
            path: path.to_path_buf(),
            vocabulary: file.vocabulary.unwrap_or_else(|| "-".into()),
            deterministic: file.deterministic,
            sequences,
            variants,
        })
    }
}

/// One process to run.
#[derive(Debug, Clone)]
pub struct RunSpec {
    pub sequence: SequenceSpec,
    pub variant: VariantSpec,
    pub repeat: usize,
    pub dir: PathBuf,
    pub args: Vec<String>,
    /// Hash of the inputs, the variant and the build: a finished run with the same key
    /// is kept.
    pub key: String,
}

impl RunSpec {
    pub fn label(&self) -> String {
        format!(
            "{} / {} / #{}",
            self.sequence.name, self.variant.name, self.repeat
        )
    }
}

/// 64-bit FNV-1a: stable across Rust versions (std's hasher is not).
pub fn fnv1a(bytes: &[u8], mut h: u64) -> u64 {
    const PRIME: u64 = 0x0100_0000_01b3;
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(PRIME);
    }
    h
}
pub const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;

/// Size and modification time of a file or folder: cheap change detection for the
/// run key (hashing whole image sequences would cost more than some runs).
fn stamp_of(path: &Path) -> String {
    match std::fs::metadata(path) {
        Ok(m) => {
            let mtime = m
                .modified()
                .ok()
                .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
                .map_or(0, |d| d.as_nanos());
            format!("{}:{}:{mtime}", path.display(), m.len())
        }
        Err(_) => format!("{}:missing", path.display()),
    }
}

/// Expands the manifest into runs under `out`, `build` identifying the binary. Repeats
/// are the outer loop: one at a time (`--jobs 1`, for timings), the variants of a repeat
/// run back to back, so a drift in the machine's load between the first and the last
/// run falls on every variant alike instead of on whichever ran last.
pub fn plan(manifest: &Manifest, repeats: usize, out: &Path, build: &str) -> Vec<RunSpec> {
    let mut runs = Vec::new();
    for repeat in 0..repeats {
        for s in &manifest.sequences {
            for v in &manifest.variants {
                let vocabulary = s
                    .vocabulary
                    .clone()
                    .unwrap_or_else(|| manifest.vocabulary.clone());
                let mut args = vec![
                    "run".to_string(),
                    s.sensor().to_string(),
                    "--format".into(),
                    s.format.name().into(),
                    "--vocabulary".into(),
                    vocabulary.clone(),
                    "--settings".into(),
                    s.settings.display().to_string(),
                    "--sequence".into(),
                    s.path.display().to_string(),
                ];
                // Monocular TUM reads rgb.txt alone.
                if let Some(a) = s.associations.as_ref().filter(|_| s.sensor() != "mono") {
                    args.extend(["--associations".into(), a.display().to_string()]);
                }
                if manifest.deterministic {
                    args.push("--deterministic".into());
                }
                args.extend(v.args.iter().cloned());
                args.extend(s.args.iter().cloned());
                let mut h = FNV_OFFSET;
                for part in [
                    stamp_of(&s.path),
                    stamp_of(&s.settings),
                    stamp_of(&s.groundtruth),
                    s.associations.as_deref().map(stamp_of).unwrap_or_default(),
                    vocabulary,
                    args.join("\u{1f}"),
                    build.to_string(),
                    repeat.to_string(),
                ] {
                    h = fnv1a(part.as_bytes(), h);
                    h = fnv1a(&[0], h);
                }
                let dir = out
                    .join("runs")
                    .join(sanitize(&s.name))
                    .join(sanitize(&v.name))
                    .join(format!("{repeat}"));
                args.extend(["--out".into(), dir.display().to_string()]);
                runs.push(RunSpec {
                    sequence: s.clone(),
                    variant: v.clone(),
                    repeat,
                    dir,
                    args,
                    key: format!("{h:016x}"),
                });
            }
        }
    }
    runs
}

/// A file-name-safe version of a sequence or variant name.
pub fn sanitize(name: &str) -> String {
    name.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' || c == '.' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(dir: &Path, text: &str) -> PathBuf {
        let p = dir.join("bench.toml");
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn expands_sequences_variants_repeats_with_stable_keys() {
        let dir = tempfile::tempdir().unwrap();
        let p = write(
            dir.path(),
            r#"
[[sequence]]
name = "fr3/walking_xyz"
format = "tum"
path = "seq"
settings = "TUM3.yaml"
associations = "associations.txt"
groundtruth = "groundtruth.txt"

[[variant]]
name = "sf-fixed"
args = ["--motion-removal", "semantic-flow", "--m-th", "0.3"]
"#,
        );
        let m = Manifest::load(&p).unwrap();
        // Only the custom variant: naming variants explicitly replaces the defaults.
        assert_eq!(m.variants.len(), 1);
        let runs = plan(&m, 3, Path::new("/out"), "build-1");
        assert_eq!(runs.len(), 3);
        assert!(runs[0].dir.ends_with("fr3_walking_xyz/sf-fixed/0"));
        assert!(runs[0]
            .args
            .windows(2)
            .any(|w| w[0] == "--m-th" && w[1] == "0.3"));
        assert!(runs[0]
            .sequence
            .groundtruth
            .ends_with("seq/groundtruth.txt"));
        let again = plan(&m, 3, Path::new("/out"), "build-1");
        assert_eq!(runs[1].key, again[1].key);
        assert_ne!(runs[0].key, runs[1].key);
        let rebuilt = plan(&m, 3, Path::new("/out"), "build-2");
        assert_ne!(runs[0].key, rebuilt[0].key);
    }

    #[test]
    fn default_variants_and_errors() {
        let dir = tempfile::tempdir().unwrap();
        let p = write(
            dir.path(),
            "[[sequence]]\nname = \"00\"\nformat = \"kitti\"\npath = \"k\"\nsettings = \"s.yaml\"\ngroundtruth = \"/gt/00.txt\"\n",
        );
        let m = Manifest::load(&p).unwrap();
        assert_eq!(
            m.variants
                .iter()
                .map(|v| v.name.as_str())
                .collect::<Vec<_>>(),
            DEFAULT_VARIANTS
        );
        assert_eq!(m.sequences[0].sensor(), "stereo");
        // Interleaved: every variant's first repeat before any second one.
        let runs = plan(&m, 2, Path::new("/out"), "b");
        let n = DEFAULT_VARIANTS.len();
        assert!(runs[..n].iter().all(|r| r.repeat == 0));
        assert!(runs[n..].iter().all(|r| r.repeat == 1));
        assert_eq!(runs[0].variant.name, runs[n].variant.name);
        let p = write(
            dir.path(),
            "[[sequence]]\nname = \"w\"\nformat = \"tum\"\nsensor = \"mono\"\npath = \"k\"\nsettings = \"s\"\ngroundtruth = \"g\"\n",
        );
        let m = Manifest::load(&p).unwrap();
        assert_eq!(m.sequences[0].sensor(), "mono");
        let p = write(
            dir.path(),
            "[[sequence]]\nname = \"w\"\nformat = \"kitti\"\nsensor = \"mono\"\npath = \"k\"\nsettings = \"s\"\ngroundtruth = \"g\"\n",
        );
        let e = Manifest::load(&p).unwrap_err().to_string();
        assert!(
            e.contains("bench.toml") && e.contains("mono needs format tum"),
            "{e}"
        );
        let p = write(
            dir.path(),
            "[[sequence]]\nname = \"w\"\nformat = \"tum\"\nsensor = \"lidar\"\npath = \"k\"\nsettings = \"s\"\ngroundtruth = \"g\"\n",
        );
        let e = Manifest::load(&p).unwrap_err().to_string();
        assert!(e.contains("bench.toml") && e.contains("sensor"), "{e}");
        let p = write(dir.path(), "variants = [\"fast\"]\n[[sequence]]\nname = \"a\"\nformat = \"kitti\"\npath = \"k\"\nsettings = \"s\"\ngroundtruth = \"g\"\n");
        let e = Manifest::load(&p).unwrap_err().to_string();
        assert!(e.contains("fast"), "{e}");
    }
}
