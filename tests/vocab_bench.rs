//! Loading speed on a vocabulary of ORBvoc.txt's size (k = 10, L = 6: 10^6 words,
//! ~1.1 M lines, ~150 MB), generated into a temporary directory at run time:
//! `cargo test --release --test vocab_bench -- --ignored --nocapture`.
//! Timings are reported, never asserted.

mod vocab_synth;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sfgslam::bridge::vocab::ffi::{load_vocabulary, save_vocabulary, transform, vocabulary_info};
use std::time::Instant;

/// CPU time of the whole process (all threads), from /proc/self/stat (utime + stime, in
/// the kernel's 100 Hz USER_HZ ticks): on a shared machine wall time alone says more
/// about the neighbours than about the code.
fn cpu_seconds() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap();
    let after_name = &stat[stat.rfind(')').unwrap() + 2..];
    let f: Vec<&str> = after_name.split_whitespace().collect();
    // Fields 14 and 15 of stat(5); after the name they are at 11 and 12.
    (f[11].parse::<f64>().unwrap() + f[12].parse::<f64>().unwrap()) / 100.0
}

/// Best wall time of `runs` calls, and the mean CPU time per call.
fn best_of<T>(runs: usize, mut f: impl FnMut() -> T) -> (f64, f64) {
    let cpu0 = cpu_seconds();
    let best = (0..runs)
        .map(|_| {
            let t = Instant::now();
            std::hint::black_box(f());
            t.elapsed().as_secs_f64()
        })
        .fold(f64::MAX, f64::min);
    (best, (cpu_seconds() - cpu0) / runs as f64)
}

#[test]
#[ignore]
fn bench_orbvoc_sized_text_and_binary_load() {
    let dir = tempfile::tempdir_in("/tmp").unwrap();
    let txt = dir.path().join("orbvoc_random.txt");
    let bin = dir.path().join("orbvoc_random.bin");
    let t = Instant::now();
    let nodes = vocab_synth::write_random_text_vocabulary(&txt, 10, 6, 1);
    let mb = std::fs::metadata(&txt).unwrap().len() as f64 / 1e6;
    println!(
        "generated {nodes} nodes, {mb:.0} MB in {:.1} s",
        t.elapsed().as_secs_f64()
    );
    let (txt_s, bin_s) = (txt.to_str().unwrap(), bin.to_str().unwrap());

    let voc = load_vocabulary(txt_s).unwrap();
    assert_eq!(vocabulary_info(&voc).words, 1_000_000);
    save_vocabulary(&voc, bin_s).unwrap();
    let bin_mb = std::fs::metadata(&bin).unwrap().len() as f64 / 1e6;
    let (text, text_cpu) = best_of(5, || load_vocabulary(txt_s).unwrap());
    let (binary, binary_cpu) = best_of(20, || load_vocabulary(bin_s).unwrap());
    let t = Instant::now();
    save_vocabulary(&voc, dir.path().join("back.txt").to_str().unwrap()).unwrap();
    let save_text = t.elapsed().as_secs_f64();
    println!("text load   {text:.3} s wall, {text_cpu:.3} s CPU ({mb:.0} MB, best of 5)");
    println!(
        "binary load {binary:.4} s wall, {binary_cpu:.4} s CPU ({bin_mb:.0} MB, best of 20): {:.0}x faster",
        text / binary
    );
    println!("text save   {save_text:.3} s");
    // One frame's worth of descriptors (ORB-SLAM2 TUM: 1000) into BoW + feature vectors.
    let mut r = ChaCha8Rng::seed_from_u64(2);
    let frame: Vec<u8> = (0..1000 * 32).map(|_| r.gen()).collect();
    let (bow, _) = best_of(50, || transform(&voc, &frame, 4).unwrap());
    println!(
        "transform   {:.3} ms per 1000-descriptor frame (10^6 words)",
        bow * 1e3
    );
}
