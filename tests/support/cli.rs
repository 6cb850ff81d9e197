//! Shared by the command-line tests: runs a command to the end and keeps what it said.

use std::process::Command;

/// Whether `cmd` succeeded, and its stdout followed by its stderr.
pub fn outcome(cmd: &mut Command) -> (bool, String) {
    let out = cmd.output().unwrap();
    let text =
        String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    (out.status.success(), text)
}
