//! A random vocabulary in the DBoW2 text format, written the way DBoW2 writes it
//! (breadth-first ids, a space after every descriptor byte, weights with 6 significant
//! digits), for format and speed tests.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::io::Write;
use std::path::Path;

/// Writes a full tree of branching `k` and depth `levels` (k^levels words) to `path`;
/// returns the number of nodes, root included.
pub fn write_random_text_vocabulary(path: &Path, k: usize, levels: u32, seed: u64) -> usize {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    let mut out = std::io::BufWriter::with_capacity(1 << 20, std::fs::File::create(path).unwrap());
    writeln!(out, "{k} {levels}  0 0").unwrap();
    let mut nodes = 1usize;
    let mut level_start = 0usize; // first id of the parents' level
    let mut level_len = 1usize;
    for level in 1..=levels {
        let leaf = level == levels;
        for parent in level_start..level_start + level_len {
            for _ in 0..k {
                let mut line = format!("{parent} {} ", u8::from(leaf));
                for _ in 0..32 {
                    line.push_str(&r.gen::<u8>().to_string());
                    line.push(' ');
                }
                if leaf {
                    // like C++'s default ostream precision: 6 significant digits
                    let w: f64 = r.gen_range(0.5..9.5);
                    line.push_str(&format!(" {:.5}\n", w));
                } else {
                    line.push_str(" 0\n");
                }
                out.write_all(line.as_bytes()).unwrap();
                nodes += 1;
            }
        }
        level_start += level_len;
        level_len *= k;
    }
    out.flush().unwrap();
    nodes
}
