//! The `sfgslam` command line: one file per subcommand.

pub mod bench;
pub mod demo;
pub mod eval;
pub mod features;
pub mod masks;
pub mod motion_args;
pub mod run;
pub mod synth;
pub mod vocab;

use clap::{Parser, Subcommand};

#[derive(Debug, Parser)]
#[command(
    name = "sfgslam",
    version,
    about = "ORB-SLAM2 with semantic flow-guided motion removal"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run the built-in example: no user files needed.
    Demo(demo::DemoArgs),
    /// Evaluate a trajectory against ground truth (APE, RPE, KITTI metric).
    Eval(eval::EvalArgs),
    /// Run sequences x variants x repeats and tabulate them like the paper.
    Bench(bench::BenchArgs),
    /// The ORB keypoints and descriptors of one image, as the core extracts them.
    Features(features::FeaturesArgs),
    /// Write the motion masks of a sequence (and overlays).
    Masks(masks::MasksArgs),
    /// Render synthetic dynamic-scene sequences with full ground truth.
    Synth(synth::SynthArgs),
    /// Track a sequence: `run rgbd` (TUM layout) or `run stereo` (KITTI layout).
    Run(run::RunArgs),
    /// Train, convert (text <-> binary) and inspect bag-of-words vocabularies.
    Vocab(vocab::VocabArgs),
}

/// Parses the process arguments and runs the chosen subcommand.
pub fn main() -> anyhow::Result<()> {
    match Cli::parse().command {
        Command::Demo(args) => demo::run(&args),
        Command::Eval(args) => eval::run(&args),
        Command::Synth(args) => synth::run(&args),
        Command::Masks(args) => masks::run(&args),
        Command::Features(args) => features::run(&args),
        Command::Bench(args) => bench::run(&args),
        Command::Run(args) => run::run(&args),
        Command::Vocab(args) => vocab::run(&args),
    }
}

/// An error and its causes on one line, as `{:#}` prints them but without repeats: many
/// of our errors already hold their cause's text ("{path}: {source}"), and `{:#}` would
/// print it a second time.
pub fn error_line(e: &anyhow::Error) -> String {
    let mut line = e.to_string();
    for cause in e.chain().skip(1) {
        let text = cause.to_string();
        if !line.contains(&text) {
            line.push_str(": ");
            line.push_str(&text);
        }
    }
    line
}

#[cfg(test)]
mod tests {
    #[derive(Debug, thiserror::Error)]
    #[error("{path}: {source}")]
    struct Wrapped {
        path: String,
        source: std::io::Error,
    }

    #[test]
    fn error_line_names_each_cause_once() {
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "no such file");
        let e = anyhow::Error::new(Wrapped {
            path: "a/b.png".into(),
            source: io,
        })
        .context("frame 3");
        assert_eq!(super::error_line(&e), "frame 3: a/b.png: no such file");
        assert_eq!(
            format!("{e:#}"),
            "frame 3: a/b.png: no such file: no such file"
        );
    }
}
