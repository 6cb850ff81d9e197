//! Every parser of user files, fed mutated copies of valid inputs: it must return a
//! value or an error, never panic, crash (the vocabulary is read in C++) or hang. A
//! seeded mutation fuzzer (byte flips, cuts, insertions, repeated slices, numbers
//! replaced by extremes, lines dropped), so a failure names the seed and iteration that
//! reproduce it. For a long run, `FUZZ_ITERS=N` multiplies the iterations and
//! `FUZZ_SECONDS=S` keeps each test (one parser family) going for at least S seconds,
//! shared among its inputs.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use sfgslam::bridge::vocab::ffi::{load_vocabulary, save_vocabulary, train_vocabulary};
use sfgslam::dataset::SensorKind;
use sfgslam::motion::instances::{read_folder, FolderFormat};
use sfgslam::settings::Settings;
use sfgslam::synth::{render_tum, TumPreset};
use sfgslam::trajectory::Trajectory;

/// Numbers a mutation may put in place of one: zero, negatives, overflow, NaN.
const EXTREMES: [&str; 9] = [
    "0",
    "-1",
    "1e308",
    "-1e308",
    "nan",
    "inf",
    "4294967296",
    "99999999999",
    "0.0000001",
];

/// How long one fuzzed input runs: at least `iters` mutations, and at least its share of
/// `FUZZ_SECONDS` when a test fuzzes `inputs` inputs.
struct Budget {
    iters: usize,
    time: Duration,
}

fn env_number(key: &str) -> Option<u64> {
    std::env::var(key).ok().and_then(|v| v.parse::<u64>().ok())
}

fn iterations(base: usize, inputs: u32) -> Budget {
    let scale = env_number("FUZZ_ITERS").unwrap_or(1).max(1) as usize;
    let seconds = env_number("FUZZ_SECONDS").unwrap_or(0);
    Budget {
        iters: base * scale,
        time: Duration::from_secs(seconds) / inputs.max(1),
    }
}

/// One random mutation of `input`.
fn mutate(input: &[u8], r: &mut ChaCha8Rng) -> Vec<u8> {
    let mut v = input.to_vec();
    let n = v.len().max(1);
    match r.gen_range(0..6) {
        0 => {
            for _ in 0..r.gen_range(1..8) {
                let i = r.gen_range(0..n);
                if let Some(b) = v.get_mut(i) {
                    *b ^= 1 << r.gen_range(0..8);
                }
            }
        }
        1 => v.truncate(r.gen_range(0..n)),
        2 => {
            let at = r.gen_range(0..=v.len());
            let junk: Vec<u8> = (0..r.gen_range(1..32)).map(|_| r.gen()).collect();
            v.splice(at..at, junk);
        }
        3 => {
            let a = r.gen_range(0..n);
            let b = (a + r.gen_range(1..256)).min(v.len());
            let slice = v.get(a..b).unwrap_or_default().to_vec();
            let at = r.gen_range(0..=v.len());
            v.splice(at..at, slice);
        }
        4 => {
            // A run of digits becomes an extreme number.
            let starts: Vec<usize> = (0..v.len())
                .filter(|&i| v[i].is_ascii_digit() && (i == 0 || !v[i - 1].is_ascii_digit()))
                .collect();
            if !starts.is_empty() {
                let s = starts[r.gen_range(0..starts.len())];
                let e = (s..v.len())
                    .find(|&i| !v[i].is_ascii_digit())
                    .unwrap_or(v.len());
                let x = EXTREMES[r.gen_range(0..EXTREMES.len())];
                v.splice(s..e, x.bytes());
            }
        }
        _ => {
            let lines: Vec<&[u8]> = input.split(|&b| b == b'\n').collect();
            let drop = r.gen_range(0..lines.len());
            v = lines
                .iter()
                .enumerate()
                .filter(|&(i, _)| i != drop)
                .flat_map(|(_, l)| l.iter().copied().chain(std::iter::once(b'\n')))
                .collect();
        }
    }
    v
}

/// Runs `parse` on `iters` mutations of `seed_input`; panics name the reproducer.
fn fuzz(name: &str, seed_input: &[u8], budget: Budget, mut parse: impl FnMut(&[u8])) {
    let mut r = ChaCha8Rng::seed_from_u64(0x5eed);
    let mut input = seed_input.to_vec();
    let start = Instant::now();
    let mut i = 0usize;
    while i < budget.iters || start.elapsed() < budget.time {
        // Mostly one mutation of the valid input, sometimes a stack of them.
        if r.gen_bool(0.7) {
            input = seed_input.to_vec();
        }
        input = mutate(&input, &mut r);
        let outcome = catch_unwind(AssertUnwindSafe(|| parse(&input)));
        assert!(
            outcome.is_ok(),
            "{name}: iteration {i} (seed 0x5eed) panicked on {} bytes: {:?}",
            input.len(),
            String::from_utf8_lossy(&input[..input.len().min(400)])
        );
        i += 1;
    }
    eprintln!(
        "{name}: {i} inputs in {:.0} s",
        start.elapsed().as_secs_f64()
    );
}

fn write(path: &Path, bytes: &[u8]) {
    std::fs::write(path, bytes).unwrap();
}

#[test]
fn settings_never_panic() {
    let dir = tempfile::tempdir().unwrap();
    let s = render_tum(TumPreset::Static, 2, 1, &dir.path().join("seq")).unwrap();
    let yaml = std::fs::read(&s.settings).unwrap();
    let path = dir.path().join("s.yaml");
    fuzz("settings", &yaml, iterations(4000, 1), |bytes| {
        let text = String::from_utf8_lossy(bytes);
        if let Ok(settings) = Settings::from_yaml_str(&text, &path) {
            for kind in [SensorKind::Rgbd, SensorKind::Stereo, SensorKind::Mono] {
                let _ = settings.validate_for(kind, &path);
            }
            let _ = settings.baseline();
            let _ = settings.depth_threshold_m();
        }
    });
}

#[test]
fn trajectories_never_panic() {
    let dir = tempfile::tempdir().unwrap();
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data");
    let head = |name: &str, lines: usize| -> Vec<u8> {
        let text = std::fs::read_to_string(data.join(name)).unwrap();
        text.lines()
            .take(lines)
            .flat_map(|l| l.bytes().chain(std::iter::once(b'\n')))
            .collect()
    };
    let path = dir.path().join("t.txt");
    for (name, read) in [
        ("fr2_desk_ORB.txt", Trajectory::read_tum as fn(&Path) -> _),
        ("KITTI_00_ORB.txt", Trajectory::read_kitti),
        ("V102_groundtruth.csv", Trajectory::read_euroc_csv),
    ] {
        fuzz(name, &head(name, 40), iterations(1500, 3), |bytes| {
            write(&path, bytes);
            let _ = read(&path);
        });
    }
}

#[test]
fn associations_and_image_lists_never_panic() {
    let dir = tempfile::tempdir().unwrap();
    let seq = dir.path().join("seq");
    render_tum(TumPreset::Static, 3, 2, &seq).unwrap();
    let assoc = std::fs::read(seq.join("associations.txt")).unwrap();
    let rgb = std::fs::read(seq.join("rgb.txt")).unwrap();
    let (a_path, l_path) = (seq.join("fuzz_assoc.txt"), seq.join("fuzz_rgb.txt"));
    fuzz("associations", &assoc, iterations(1500, 2), |bytes| {
        write(&a_path, bytes);
        if let Ok(s) = sfgslam::dataset::tum::open_associations(&seq, &a_path) {
            let _ = s.stamp_warnings(usize::MAX);
        }
    });
    fuzz("rgb.txt", &rgb, iterations(1500, 2), |bytes| {
        write(&l_path, bytes);
        let _ = sfgslam::dataset::tum::read_list(&l_path);
    });
}

#[test]
fn vocabularies_never_crash() {
    let dir = tempfile::tempdir().unwrap();
    let mut r = ChaCha8Rng::seed_from_u64(7);
    let descriptors: Vec<u8> = (0..4 * 60 * 32).map(|_| r.gen()).collect();
    let voc = train_vocabulary(&descriptors, &[60; 4], 3, 2, 0).unwrap();
    for ext in ["txt", "bin"] {
        let valid = dir.path().join(format!("valid.{ext}"));
        save_vocabulary(&voc, valid.to_str().unwrap()).unwrap();
        let bytes = std::fs::read(&valid).unwrap();
        let path = dir.path().join(format!("fuzz.{ext}"));
        fuzz(ext, &bytes, iterations(1000, 2), |b| {
            write(&path, b);
            let _ = load_vocabulary(path.to_str().unwrap());
        });
    }
}

#[test]
fn instance_folders_never_panic() {
    let dir = tempfile::tempdir().unwrap();
    let seq = dir.path().join("seq");
    render_tum(TumPreset::WalkingXyz, 2, 3, &seq).unwrap();
    let gt = seq.join("gt/instances");
    let stem = std::fs::read_dir(&gt)
        .unwrap()
        .flatten()
        .filter_map(|e| {
            let p = e.path();
            (p.extension()? == "json").then(|| p.file_stem().unwrap().to_string_lossy().to_string())
        })
        .next()
        .unwrap();
    let json = std::fs::read(gt.join(format!("{stem}.json"))).unwrap();
    let png = std::fs::read(gt.join(format!("{stem}.png"))).unwrap();
    let work = dir.path().join("fuzz");
    std::fs::create_dir_all(&work).unwrap();
    write(&work.join(format!("{stem}.png")), &png);
    fuzz("instance json", &json, iterations(1500, 2), |b| {
        write(&work.join(format!("{stem}.json")), b);
        let _ = read_folder(&work, &stem, FolderFormat::Instances);
    });
    write(&work.join(format!("{stem}.json")), &json);
    fuzz("instance png", &png, iterations(300, 2), |b| {
        write(&work.join(format!("{stem}.png")), b);
        for format in [
            FolderFormat::Instances,
            FolderFormat::Binary,
            FolderFormat::DynaSlam,
        ] {
            let _ = read_folder(&work, &stem, format);
        }
    });
}
