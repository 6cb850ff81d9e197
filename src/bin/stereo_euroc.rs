//! `stereo_euroc`: drop-in for ORB-SLAM2's stereo EuRoC example (same positional arguments,
//! online rectification from LEFT.* / RIGHT.*), plus the flags of `sfgslam run`.

use clap::Parser;

fn main() -> std::process::ExitCode {
    let args = sfgslam::cli::run::StereoEurocArgs::parse();
    match sfgslam::cli::run::run_euroc(&args) {
        Ok(_) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", sfgslam::cli::error_line(&e));
            std::process::ExitCode::FAILURE
        }
    }
}
