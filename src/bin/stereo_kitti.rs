//! `stereo_kitti`: drop-in for ORB-SLAM2's stereo KITTI example (same positional arguments), plus
//! `--motion-removal`, `--instances`, `--out`, `--deterministic`, `--realtime`.

use clap::Parser;

fn main() -> std::process::ExitCode {
    let args = sfgslam::cli::run::StereoArgs::parse();
    match sfgslam::cli::run::run_stereo(&args) {
        Ok(_) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", sfgslam::cli::error_line(&e));
            std::process::ExitCode::FAILURE
        }
    }
}
