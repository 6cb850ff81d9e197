//! `sfgslam vocab`: train, convert and inspect bag-of-words vocabularies.
//!
//! ORB-SLAM2 users have `ORBvoc.txt` (DBoW2 text, slow to parse); `convert` turns it
//! into our binary format, which loads in a fraction of the time. `train` builds a
//! vocabulary from the user's own images (OpenCV ORB descriptors for now; the project's
//! ORBextractor can take over behind the same descriptor interface).

use std::path::PathBuf;
use std::time::Instant;

use crate::bridge::vocab::ffi;
use anyhow::Context;

/// ORB features per training image (ORB-SLAM2's TUM setting).
const DEFAULT_FEATURES: i32 = 1000;

#[derive(Debug, clap::Args)]
pub struct VocabArgs {
    #[command(subcommand)]
    pub command: VocabCommand,
}

#[derive(Debug, clap::Subcommand)]
pub enum VocabCommand {
    /// Train a vocabulary (hierarchical k-medians) on the ORB descriptors of images.
    Train {
        /// Branching factor.
        #[arg(long, default_value_t = 10)]
        k: i32,
        /// Depth of the tree.
        #[arg(long, default_value_t = 6)]
        levels: i32,
        /// ORB features extracted per image.
        #[arg(long, default_value_t = DEFAULT_FEATURES)]
        features: i32,
        /// Seed of the k-means++ seeding (same seed, same vocabulary).
        #[arg(long, default_value_t = 0)]
        seed: u32,
        /// Output file: `.txt` (DBoW2 text) or `.bin` (binary).
        #[arg(long)]
        out: PathBuf,
        /// Training images (each one is an idf document).
        #[arg(required = true)]
        images: Vec<PathBuf>,
    },
    /// Convert between formats, chosen by extension (`.txt` text, `.bin` binary).
    Convert { input: PathBuf, output: PathBuf },
    /// Print a vocabulary's parameters and how long it took to load.
    Info { file: PathBuf },
}

fn path_str(p: &std::path::Path) -> anyhow::Result<&str> {
    p.to_str()
        .with_context(|| format!("{}: path is not valid UTF-8", p.display()))
}

/// Runs one `vocab` subcommand.
pub fn run(args: &VocabArgs) -> anyhow::Result<()> {
    match &args.command {
        VocabCommand::Train {
            k,
            levels,
            features,
            seed,
            out,
            images,
        } => {
            let mut descriptors = Vec::new();
            let mut doc_sizes = Vec::with_capacity(images.len());
            for image in images {
                let d = ffi::orb_descriptors_from_file(path_str(image)?, *features)?;
                doc_sizes.push(u32::try_from(d.len() / 32)?);
                descriptors.extend_from_slice(&d);
            }
            let start = Instant::now();
            let voc = ffi::train_vocabulary(&descriptors, &doc_sizes, *k, *levels, *seed)?;
            let info = ffi::vocabulary_info(&voc);
            ffi::save_vocabulary(&voc, path_str(out)?)?;
            println!(
                "trained on {} descriptors from {} images in {:.2} s: {} words, {} nodes -> {}",
                descriptors.len() / 32,
                images.len(),
                start.elapsed().as_secs_f64(),
                info.words,
                info.nodes,
                out.display()
            );
        }
        VocabCommand::Convert { input, output } => {
            let voc = ffi::load_vocabulary(path_str(input)?)?;
            ffi::save_vocabulary(&voc, path_str(output)?)?;
            println!("{} -> {}", input.display(), output.display());
        }
        VocabCommand::Info { file } => {
            let start = Instant::now();
            let voc = ffi::load_vocabulary(path_str(file)?)?;
            let secs = start.elapsed().as_secs_f64();
            let i = ffi::vocabulary_info(&voc);
            println!(
                "{}: k {} levels {} scoring {} weighting {}, {} nodes, {} words (loaded in {:.3} s)",
                file.display(),
                i.k,
                i.levels,
                i.scoring,
                i.weighting,
                i.nodes,
                i.words,
                secs
            );
        }
    }
    Ok(())
}
