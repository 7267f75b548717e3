//! The `tandem` binary against a careless user and a hostile environment:
//! output piped into `head`, signals, kill -9, an unwritable CSV, a CSV
//! that fails mid-run, an existing run folder. The flights over UDP are
//! followed through tandem's own log lines (phases, events), never timed
//! by the wall clock.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

mod common;

const BIN: &str = env!("CARGO_BIN_EXE_tandem");

fn mission(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("missions")
        .join(name)
}

fn fresh_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("tandem-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// `tandem sim --lockstep EXTRA --out OUT` of 4.1.2, to its end.
fn sim_in_lockstep(extra: &[&std::ffi::OsStr], out: &Path) -> std::process::Output {
    Command::new(BIN)
        .args(["sim", "--lockstep"])
        .args(extra)
        .arg("--out")
        .arg(out)
        .arg(mission("thesis_4_1_2.toml"))
        .output()
        .expect("tandem runs")
}

fn signal(pid: u32, sig: &str) {
    let ok = Command::new("kill")
        .args([format!("-{sig}"), pid.to_string()])
        .status()
        .expect("kill runs")
        .success();
    assert!(ok, "kill -{sig} {pid}");
}

/// A `tandem sim` over UDP whose stderr lines arrive on a channel (its
/// phases are `t = 45.0 s: phase 5 (takeoff)`, its events as they happen).
struct Flight {
    child: std::process::Child,
    lines: mpsc::Receiver<String>,
}

/// Waits this long for a log line: the whole of 4.1.2 at 5x, start-up
/// included, with room for a loaded machine.
const LINE_TIMEOUT: Duration = Duration::from_secs(120);

impl Flight {
    fn start(mission_file: &Path, out: &Path, extra: &[&str]) -> Flight {
        let mut child = Command::new(BIN)
            .args(["sim", mission_file.to_str().expect("utf-8")])
            .args(["--speedup", "5", "--json", "--out"])
            .arg(out)
            .args(extra)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("tandem starts");
        let stderr = child.stderr.take().expect("stderr");
        let (tx, lines) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                let _ = tx.send(line);
            }
        });
        Flight { child, lines }
    }

    /// Waits (at most `LINE_TIMEOUT`) for a stderr line containing
    /// `needle`, and returns it.
    fn wait_for(&self, needle: &str) -> String {
        let deadline = std::time::Instant::now() + LINE_TIMEOUT;
        let mut seen = Vec::new();
        while let Some(left) = deadline.checked_duration_since(std::time::Instant::now()) {
            match self.lines.recv_timeout(left) {
                Ok(line) if line.contains(needle) => return line,
                Ok(line) => seen.push(line),
                Err(_) => break,
            }
        }
        panic!("no {needle:?} on stderr; saw:\n{}", seen.join("\n"));
    }

    /// Waits for the start of phase `n` (1-based); its mission time, s.
    fn wait_for_phase(&self, n: usize) -> f64 {
        let line = self.wait_for(&format!(": phase {n} ("));
        let t = line
            .split("t = ")
            .nth(1)
            .and_then(|rest| rest.split(" s: phase").next())
            .and_then(|t| t.trim().parse().ok());
        t.unwrap_or_else(|| panic!("no mission time in {line:?}"))
    }

    fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Waits for the end; (exit status, stdout).
    fn finish(self) -> (std::process::ExitStatus, String) {
        let out = self.child.wait_with_output().expect("tandem ends");
        (
            out.status,
            String::from_utf8_lossy(&out.stdout).into_owned(),
        )
    }
}

/// GIVEN 4.1.2 flying over UDP WHEN SIGHUP (then SIGTERM) is sent in
/// flight, and again once the first is taken THEN each does what Ctrl-C
/// does: the UGV in HOLD, the UAV landed, a summary saying so (judged by
/// the world), and the second is no way to skip the safe end.
#[test]
fn sighup_and_sigterm_end_the_run_safely_even_sent_twice() {
    let _one_at_a_time = common::udp_flight_lock();
    for sig in ["HUP", "TERM"] {
        let out = fresh_dir(&format!("sig{sig}"));
        let f = Flight::start(&mission("thesis_4_1_2.toml"), &out, &[]);
        // In flight: the first navigate phase has begun.
        f.wait_for_phase(2);
        signal(f.pid(), sig);
        // Taken: the safe end has begun (the UAV's landing takes seconds).
        f.wait_for("interrupted by the operator");
        signal(f.pid(), sig);
        let (status, stdout) = f.finish();
        assert!(!status.success(), "an interrupted mission is not a success");
        let summary: serde_json::Value = serde_json::from_str(&stdout)
            .unwrap_or_else(|e| panic!("SIG{sig}: no JSON summary ({e}):\n{stdout}"));
        let text = summary.to_string();
        let signal_name = match sig {
            "HUP" => "hangup",
            _ => "terminate",
        };
        assert_eq!(summary["outcome"]["outcome"], "stopped", "SIG{sig}: {text}");
        assert_eq!(
            summary["outcome"]["reason"]["kind"], "interrupted",
            "SIG{sig}: {text}"
        );
        assert_eq!(
            summary["outcome"]["reason"]["signal"], signal_name,
            "SIG{sig}: {text}"
        );
        assert_eq!(summary["source"], "world", "SIG{sig}: {text}");
        let events = summary["events"].as_array().expect("events");
        let safe = |vehicle: &str, action: &str| {
            events.iter().any(|e| {
                e["kind"] == "safe_state"
                    && e["vehicle"] == vehicle
                    && e["action"] == action
                    && e["done"] == true
            })
        };
        assert!(safe("ugv", "hold"), "SIG{sig}: UGV not in HOLD: {text}");
        assert!(safe("uav", "land"), "SIG{sig}: UAV not landed: {text}");
        assert!(
            events.iter().any(|e| e["kind"] == "signal_during_safe_end"),
            "SIG{sig}: the second signal was not seen as ignored: {text}"
        );
        assert!(out.join("summary.json").is_file());
        let _ = std::fs::remove_dir_all(&out);
    }
}

/// GIVEN 4.1.2 flying over UDP into a run folder WHEN it is killed with
/// SIGKILL as its log says phase 6 has begun (47.6 s) THEN steps.csv holds
/// whole rows, in order, to at least the start of phase 5 (45.0 s): the
/// rows reach the file as they come. The 26 rows between the
/// two phase lines are 22 KB, more than a write buffer holds (the csv
/// crate's own 8 KiB lost 10 rows, a 64 KiB one more).
#[test]
fn kill_9_keeps_the_steps_written_so_far() {
    let _one_at_a_time = common::udp_flight_lock();
    let out = fresh_dir("kill9");
    let f = Flight::start(&mission("thesis_4_1_2.toml"), &out, &[]);
    let phase_5_s = f.wait_for_phase(5);
    f.wait_for_phase(6);
    signal(f.pid(), "KILL");
    let _ = f.finish();
    let text = std::fs::read_to_string(out.join("steps.csv")).expect("steps.csv");
    let mut lines = text.lines();
    let columns = lines.next().expect("a header").split(',').count();
    let t_s: Vec<f64> = lines
        .map(|l| {
            assert_eq!(l.split(',').count(), columns, "a row cut short: {l:?}");
            l.split(',')
                .next()
                .and_then(|t| t.parse().ok())
                .expect("a time")
        })
        .collect();
    let last_t_s = t_s.last().copied().expect("rows");
    eprintln!(
        "{} rows, the last at {last_t_s:.2} s; phase 5 began at {phase_5_s:.1} s",
        t_s.len()
    );
    assert!(
        last_t_s >= phase_5_s,
        "last row at {last_t_s:.1} s, before phase 5 began at {phase_5_s:.1} s"
    );
    assert!(t_s.windows(2).all(|w| w[1] > w[0]), "rows out of order");
    let _ = std::fs::remove_dir_all(&out);
}

/// Output into a closed pipe ends quietly, not with a panic.
#[test]
fn output_into_a_closed_pipe_is_not_a_crash() {
    for args in [vec!["check", "missions/thesis_4_3_2.toml"], vec!["--help"]] {
        let mut child = Command::new(BIN)
            .args(&args)
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("tandem starts");
        // Close the reading end at once, as `| head -c 0` would.
        drop(child.stdout.take());
        let out = child.wait_with_output().expect("ends");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
    }
}

/// A --csv that cannot be written fails before the flight (no vehicle was
/// waited for) and leaves no run folder.
#[test]
fn an_unwritable_csv_fails_before_the_flight() {
    let out = fresh_dir("devfull");
    let o = sim_in_lockstep(&["--csv".as_ref(), "/dev/full".as_ref()], &out);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        stderr.contains("/dev/full") && stderr.contains("No space left"),
        "{stderr}"
    );
    assert!(
        !out.exists(),
        "a folder was left for a flight that never flew"
    );
    assert!(
        !stderr.contains("waiting for") && !stderr.contains("mission started"),
        "the start-up began: {stderr}"
    );
}

/// A CSV that fails in the middle of the run (a reader that goes
/// away) still gives the summary on stdout and in the run folder, and says
/// the folder is incomplete.
#[test]
fn a_csv_failing_mid_run_still_gives_the_summary() {
    let out = fresh_dir("fifo");
    let dir = fresh_dir("fifo-pipe");
    std::fs::create_dir_all(&dir).expect("dir");
    let fifo = dir.join("steps.fifo");
    assert!(Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .expect("mkfifo")
        .success());
    // A reader that takes the header and a few rows, then goes away.
    let reader = {
        let fifo = fifo.clone();
        std::thread::spawn(move || {
            use std::io::Read;
            let mut f = std::fs::File::open(&fifo).expect("open fifo");
            let mut buf = vec![0u8; 4096];
            let _ = f.read(&mut buf);
        })
    };
    let o = sim_in_lockstep(
        &["--json".as_ref(), "--csv".as_ref(), fifo.as_os_str()],
        &out,
    );
    reader.join().expect("reader");
    let stdout = String::from_utf8_lossy(&o.stdout);
    let stderr = String::from_utf8_lossy(&o.stderr);
    let summary: serde_json::Value = serde_json::from_str(&stdout)
        .unwrap_or_else(|e| panic!("no summary ({e}): {stdout}\n{stderr}"));
    assert_eq!(summary["completed"], true, "{stdout}");
    assert!(stderr.contains("incomplete"), "{stderr}");
    assert!(
        !o.status.success(),
        "the incomplete folder is an error after the summary"
    );
    assert!(out.join("summary.json").is_file());
    let _ = std::fs::remove_dir_all(&out);
    let _ = std::fs::remove_dir_all(&dir);
}

/// `--out` over an earlier run's folder is refused, not overwritten.
#[test]
fn an_existing_run_folder_is_not_overwritten() {
    let out = fresh_dir("exists");
    std::fs::create_dir_all(&out).expect("dir");
    std::fs::write(out.join("summary.json"), "{\"earlier\": true}").expect("write");
    let o = sim_in_lockstep(&[], &out);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(stderr.contains("already exists"), "{stderr}");
    assert_eq!(
        std::fs::read_to_string(out.join("summary.json")).expect("still there"),
        "{\"earlier\": true}"
    );
    let _ = std::fs::remove_dir_all(&out);
}

/// Found by the mission fuzz target: a key with an escape
/// sequence in it is quoted by the parse error; the terminal must get it
/// without the escape.
#[test]
fn an_error_quoting_the_file_carries_no_escape_sequence() {
    let dir = fresh_dir("escape");
    std::fs::create_dir_all(&dir).expect("a folder");
    let file = dir.join("escape.toml");
    std::fs::write(&file, "name = \"x\"\n\"bad\\u001b[2Jkey\" = 1\n").expect("write");
    let out = Command::new(BIN)
        .arg("check")
        .arg(&file)
        .output()
        .expect("tandem runs");
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("unknown field"), "{stderr}");
    assert!(stderr.contains("bad\u{FFFD}[2Jkey"), "{stderr}");
    assert!(!stderr.contains('\u{1b}'), "{stderr:?}");
    let _ = std::fs::remove_dir_all(&dir);
}
