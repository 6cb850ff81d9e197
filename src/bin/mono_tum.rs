//! `mono_tum`: drop-in for ORB-SLAM2's monocular TUM example (same positional arguments),
//! plus `--motion-removal`, `--instances`, `--out`, `--deterministic`, `--realtime`.
//! Writes `KeyFrameTrajectory.txt` (TUM format; monocular scale, so evaluate with a
//! Sim(3) alignment), `CameraTrajectory.txt` (TUM) and `stats.json`.

fn main() -> std::process::ExitCode {
    let args = sfgslam::cli::run::MonoArgs::parse_as("mono_tum");
    match sfgslam::cli::run::run_mono(&args, sfgslam::cli::run::MonoFormat::Tum) {
        Ok(_) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", sfgslam::cli::error_line(&e));
            std::process::ExitCode::FAILURE
        }
    }
}
