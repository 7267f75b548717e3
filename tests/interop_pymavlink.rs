//! Interoperability: pymavlink (the MAVLink implementation behind MAVProxy
//! and ArduPilot's autotest) flies both tandem-sitl vehicles through
//! `tests/interop/pymavlink_check.py`. The SITL runs in-process on
//! 127.0.0.1 port 0; python gets the bound ports.
//!
//! Signed: with a key file both sides read (each derives the key itself),
//! pymavlink flies them signing everything; without the key it is refused.
//!
//! Needs `python3` with pymavlink: `pip install pymavlink`. Without it the
//! tests fail (they do not skip), so CI cannot pass them silently.

use std::time::Duration;

use tandem_sitl::config::SitlConfig;
use tandem_sitl::server::{ServerStats, Sitl, SitlHandle};

/// Sim time per wall time during the check.
const SPEEDUP: f64 = 5.0;
/// Wall-clock bound on the whole python run.
const SCRIPT_TIMEOUT: Duration = Duration::from_secs(120);

fn script_path() -> String {
    format!(
        "{}/tests/interop/pymavlink_check.py",
        env!("CARGO_MANIFEST_DIR")
    )
}

/// Fails (does not skip) without python3 and pymavlink.
fn require_pymavlink() {
    let probe = std::process::Command::new("python3")
        .args(["-c", "import pymavlink"])
        .output();
    match probe {
        Ok(out) if out.status.success() => {}
        Ok(out) => panic!(
            "python3 cannot import pymavlink ({}); run `pip install pymavlink`",
            String::from_utf8_lossy(&out.stderr).trim()
        ),
        Err(e) => panic!("cannot run python3 ({e}); install python3, then `pip install pymavlink`"),
    }
}

/// The SITL in-process at 5x, keyed with `key` or not.
async fn start_sitl(key: Option<tandem_sitl::signing::SecretKey>) -> SitlHandle {
    Sitl::start(SitlConfig {
        speedup: SPEEDUP,
        signing_key: key,
        ..SitlConfig::default()
    })
    .await
    .expect("SITL starts on 127.0.0.1 port 0")
}

/// Runs the check script against `sitl` with `extra` arguments; panics with
/// its output unless it exits 0. Returns the SITL's counters after it.
async fn run_check(sitl: SitlHandle, extra: &[&str]) -> ServerStats {
    let mut child = tokio::process::Command::new("python3");
    child
        .arg(script_path())
        .arg("--ugv")
        .arg(format!("udpout:{}", sitl.ugv_addr))
        .arg("--uav")
        .arg(format!("udpout:{}", sitl.uav_addr))
        .arg("--speedup")
        .arg(SPEEDUP.to_string())
        .args(extra)
        .kill_on_drop(true);
    let out = tokio::time::timeout(SCRIPT_TIMEOUT, child.output())
        .await
        .unwrap_or_else(|_| panic!("pymavlink_check.py ran over {SCRIPT_TIMEOUT:?}"))
        .expect("python3 runs the check script");
    let stats = sitl.stats();
    sitl.shutdown().await;
    assert!(
        out.status.success(),
        "pymavlink_check.py {extra:?} failed ({}):\nstdout:\n{}\nstderr:\n{}\nSITL stats: {stats:?}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    eprintln!("{}", String::from_utf8_lossy(&out.stdout));
    stats
}

/// The vehicles moved: the rover drove, the copter climbed.
fn assert_moved(stats: &ServerStats) {
    let [x, y] = stats.ugv_pos_m;
    assert!(x.hypot(y) > 0.5, "rover truth {:?}", stats.ugv_pos_m);
    assert!(
        stats.uav_pos_m[2] > 1.0,
        "copter truth {:?}",
        stats.uav_pos_m
    );
}

/// A key file holding a passphrase, for both sides to read.
fn key_file(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("tandem-interop-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join("field.key");
    std::fs::write(&path, "pymavlink interop passphrase\n").expect("write the key file");
    path
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn pymavlink_flies_both_vehicles() {
    // GIVEN python3 with pymavlink AND the SITL in-process at 5x
    require_pymavlink();
    let sitl = start_sitl(None).await;
    // WHEN pymavlink arms, takes off and drives both vehicles
    let stats = run_check(sitl, &[]).await;
    // THEN it exits 0 and both vehicles moved
    assert!(
        stats.ugv.frames_in > 0 && stats.uav.frames_in > 0,
        "{stats:?}"
    );
    assert_moved(&stats);
}

/// GIVEN both vehicles keyed from a passphrase file, WHEN pymavlink (which
/// derives the key from the same file itself) flies them signing
/// everything, THEN it passes, every frame it heard was signed with the
/// key, and the vehicles verified every frame and refused none.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn pymavlink_with_the_key_flies_them_signed() {
    require_pymavlink();
    let path = key_file("signed");
    let key = tandem_sitl::signing::SecretKey::from_file(&path).expect("the key file");
    let sitl = start_sitl(Some(key)).await;
    let path_text = path.display().to_string();
    let stats = run_check(sitl, &["--signing-key-file", &path_text]).await;
    for l in [stats.ugv, stats.uav] {
        assert!(l.frames_in > 10 && l.signed_in == l.frames_in, "{l:?}");
        assert_eq!(l.refused(), 0, "{l:?}");
        assert!(l.signed_out > 0, "{l:?}");
    }
    assert_moved(&stats);
}

/// GIVEN both vehicles keyed, WHEN pymavlink without the key sends GUIDED
/// and ARM, THEN nothing is acknowledged or done (the script checks the
/// vehicles' signed heartbeats), and every frame it sent was refused.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn pymavlink_without_the_key_is_refused() {
    require_pymavlink();
    let key = tandem_sitl::signing::SecretKey::from_text("the vehicles' key").expect("a key");
    let sitl = start_sitl(Some(key)).await;
    let stats = run_check(sitl, &["--expect-refused"]).await;
    for l in [stats.ugv, stats.uav] {
        assert_eq!(l.frames_in, 0, "{l:?}");
        assert!(l.refused_unsigned >= 3, "{l:?}");
        assert_eq!(l.refused_unsigned, l.datagrams_in, "{l:?}");
    }
    assert!(!stats.uav_armed);
    assert_eq!(stats.ugv_pos_m, [0.0, 0.0]);
}
