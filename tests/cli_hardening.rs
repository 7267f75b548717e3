//! The `tandem` binary against a careless user and a hostile environment:
//! output piped into `head`, signals, kill -9, an unwritable
//! CSV, a CSV that fails mid-run, an existing run folder.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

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

fn signal(pid: u32, sig: &str) {
    let ok = Command::new("kill")
        .args([format!("-{sig}"), pid.to_string()])
        .status()
        .expect("kill runs")
        .success();
    assert!(ok, "kill -{sig} {pid}");
}

/// A `tandem sim` over UDP whose stderr lines arrive, timestamped, on a
/// channel (the start of the mission is the "flying" log line).
struct Flight {
    child: std::process::Child,
    lines: mpsc::Receiver<(Instant, String)>,
}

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
                let _ = tx.send((Instant::now(), line));
            }
        });
        Flight { child, lines }
    }

    /// Waits for a stderr line containing `needle`; when it came.
    fn wait_for(&self, needle: &str, timeout: Duration) -> Instant {
        let deadline = Instant::now() + timeout;
        let mut seen = Vec::new();
        while let Some(left) = deadline.checked_duration_since(Instant::now()) {
            match self.lines.recv_timeout(left) {
                Ok((at, line)) if line.contains(needle) => return at,
                Ok((_, line)) => seen.push(line),
                Err(_) => break,
            }
        }
        panic!("no {needle:?} on stderr; saw:\n{}", seen.join("\n"));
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

/// SIGHUP (and SIGTERM), sent twice, do what Ctrl-C does: the UGV in
/// HOLD, the UAV landed, a summary saying so; the second is no way to skip
/// the safe end.
#[test]
fn sighup_and_sigterm_end_the_run_safely_even_sent_twice() {
    let _one_at_a_time = common::udp_flight_lock();
    for sig in ["HUP", "TERM"] {
        let out = fresh_dir(&format!("sig{sig}"));
        let f = Flight::start(&mission("thesis_4_1_2.toml"), &out, &[]);
        f.wait_for("flying", Duration::from_secs(60));
        // 2 s of wall time is 10 s of mission time at 5x: in flight.
        std::thread::sleep(Duration::from_secs(2));
        signal(f.pid(), sig);
        std::thread::sleep(Duration::from_millis(100));
        signal(f.pid(), sig);
        let (status, stdout) = f.finish();
        assert!(!status.success(), "an interrupted mission is not a success");
        let summary: serde_json::Value = serde_json::from_str(&stdout)
            .unwrap_or_else(|e| panic!("SIG{sig}: no JSON summary ({e}):\n{stdout}"));
        let text = summary.to_string();
        assert!(text.contains("interrupted"), "SIG{sig}: {text}");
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

/// kill -9 mid-run keeps the steps up to its last moment: a buffered CSV
/// would lose up to 64 KiB of them.
#[test]
fn kill_9_keeps_the_steps_written_so_far() {
    let _one_at_a_time = common::udp_flight_lock();
    let out = fresh_dir("kill9");
    let f = Flight::start(&mission("thesis_4_1_2.toml"), &out, &[]);
    let started = f.wait_for("flying", Duration::from_secs(60));
    std::thread::sleep(Duration::from_secs(3));
    let killed = Instant::now();
    signal(f.pid(), "KILL");
    let _ = f.finish();
    let mission_s_at_kill = (killed - started).as_secs_f64() * 5.0;
    let text = std::fs::read_to_string(out.join("steps.csv")).expect("steps.csv");
    let last_t_s = text
        .lines()
        .skip(1)
        .filter_map(|l| l.split(',').next()?.parse::<f64>().ok())
        .fold(f64::NEG_INFINITY, f64::max);
    eprintln!("last row at {last_t_s:.2} s, killed at about {mission_s_at_kill:.2} s");
    // One control period (0.1 s) and some scheduling: within 0.6 s of
    // mission time (measured 0.0–0.1 s); the csv crate's own 8 KiB buffer
    // alone lost a second (10 rows), a 64 KiB one more.
    assert!(
        last_t_s > mission_s_at_kill - 0.6,
        "last row at {last_t_s:.1} s, killed at about {mission_s_at_kill:.1} s"
    );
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

/// A --csv that cannot be written fails before the flight and
/// leaves no run folder.
#[test]
fn an_unwritable_csv_fails_before_the_flight() {
    let out = fresh_dir("devfull");
    let started = Instant::now();
    let o = Command::new(BIN)
        .args(["sim", "--lockstep", "--csv", "/dev/full", "--out"])
        .arg(&out)
        .arg(mission("thesis_4_1_2.toml"))
        .output()
        .expect("tandem runs");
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
    assert!(started.elapsed() < Duration::from_secs(30));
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
    let o = Command::new(BIN)
        .args(["sim", "--lockstep", "--json", "--csv"])
        .arg(&fifo)
        .arg("--out")
        .arg(&out)
        .arg(mission("thesis_4_1_2.toml"))
        .output()
        .expect("tandem runs");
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
    let o = Command::new(BIN)
        .args(["sim", "--lockstep", "--out"])
        .arg(&out)
        .arg(mission("thesis_4_1_2.toml"))
        .output()
        .expect("tandem runs");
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
