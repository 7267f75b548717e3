//! What a user reads: logs written to a file or a pipe carry no colour
//! escape codes (colour only on a terminal), and the summary is plain text.

use std::process::Command;

/// GIVEN the thesis' moving-landing mission
/// WHEN `tandem sim --lockstep` runs with its stderr into a pipe (as
/// `tandem run … 2> log.txt` writes a file)
/// THEN the log has its lines and not one escape character, and neither
/// has the summary on stdout.
#[test]
fn logs_into_a_pipe_carry_no_colour() {
    let out = tempdir("cli-logs");
    let result = Command::new(env!("CARGO_BIN_EXE_tandem"))
        .args(["sim", "--lockstep", "missions/thesis_4_1_2.toml", "--out"])
        .arg(&out)
        .output()
        .expect("tandem runs");
    assert!(result.status.success(), "{result:?}");
    let log = String::from_utf8_lossy(&result.stderr);
    // The log must have something to judge: the phase lines of the flight.
    assert!(
        log.lines().filter(|l| l.contains("phase")).count() >= 3,
        "no phase lines in the log:\n{log}"
    );
    assert!(!log.contains('\u{1b}'), "escape codes in the log:\n{log:?}");
    let summary = String::from_utf8_lossy(&result.stdout);
    assert!(summary.contains("completed"), "{summary}");
    assert!(!summary.contains('\u{1b}'), "{summary:?}");
}

fn tempdir(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("tandem-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}
