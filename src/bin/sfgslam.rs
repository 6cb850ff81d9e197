//! `sfgslam`: runs, masks, evaluation, benchmarks, synthetic data and vocabularies.

fn main() -> std::process::ExitCode {
    match sfgslam::cli::main() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", sfgslam::cli::error_line(&e));
            std::process::ExitCode::FAILURE
        }
    }
}
