//! `tandem check` says what a mission will do in the mission file's own
//! words: each phase by its kind and keys, not as Rust's debug text.

use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_tandem");
const MISSION: &str = "missions/thesis_4_1_2.toml";

/// What each `[[phases]]` table of the file says, read from the file itself
/// (not through tandem's mission types): the words its phase line must hold.
fn expected_words(text: &str) -> Vec<Vec<String>> {
    let file: toml::Table = text.parse().expect("the mission is TOML");
    let phases = file["phases"].as_array().expect("[[phases]]");
    phases
        .iter()
        .map(|p| {
            let kind = p["kind"].as_str().expect("kind").to_string();
            let mut words = vec![kind.clone()];
            if let Some(ugv) = p.get("ugv").and_then(|v| v.as_str()) {
                words.push(match kind.as_str() {
                    "land" => format!("on the {ugv} UGV"),
                    _ => format!("UGV {ugv}"),
                });
            }
            if let Some(name) = p.get("formation").and_then(|v| v.as_str()) {
                words.push(format!("formation \"{name}\""));
            }
            if let Some(s) = p.get("duration_s") {
                let s = s
                    .as_float()
                    .or_else(|| s.as_integer().map(|i| i as f64))
                    .expect("a number");
                words.push(format!("for {s} s"));
            }
            words
        })
        .collect()
}

/// GIVEN the thesis 4.1.2 mission (take off, navigate, land on the moving
/// UGV, ride, take off again, navigate, land on the stopped UGV) WHEN
/// `tandem check` reads it THEN each phase line names its kind and keys as
/// the file writes them, with no debug text (`{`, `}`, `::`).
#[test]
fn check_says_each_phase_in_the_mission_files_words() {
    let dir = env!("CARGO_MANIFEST_DIR");
    let out = Command::new(BIN)
        .args(["check", MISSION])
        .current_dir(dir)
        .output()
        .expect("tandem runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lines: Vec<&str> = stdout.lines().filter(|l| l.starts_with("phase ")).collect();
    let text = std::fs::read_to_string(std::path::Path::new(dir).join(MISSION)).expect("read");
    let expected = expected_words(&text);
    assert_eq!(lines.len(), expected.len(), "{stdout}");
    for (i, (line, words)) in lines.iter().zip(&expected).enumerate() {
        for debug in ["{", "}", "::"] {
            assert!(!line.contains(debug), "debug text {debug:?} in {line:?}");
        }
        let head = format!("phase {}: {} ", i + 1, words[0]);
        let head_comma = format!("phase {}: {},", i + 1, words[0]);
        assert!(
            line.starts_with(&head) || line.starts_with(&head_comma),
            "{line:?} does not start with the kind {:?}",
            words[0]
        );
        for w in &words[1..] {
            assert!(line.contains(w.as_str()), "{line:?} lacks {w:?}");
        }
        assert!(line.ends_with(")"), "{line:?}: its line in the file");
    }
    // The file's own words for the moving landing.
    assert!(
        lines[2].contains("land on the moving UGV (formation \"landing\")"),
        "{}",
        lines[2]
    );
}
