//! Interoperability: pymavlink (the MAVLink implementation behind MAVProxy
//! and ArduPilot's autotest) flies both tandem-sitl vehicles through
//! `tests/interop/pymavlink_check.py`. The SITL runs in-process on
//! 127.0.0.1 port 0; python gets the bound ports.
//!
//! Needs `python3` with pymavlink: `pip install pymavlink`. Without it the
//! test fails (it does not skip), so CI cannot pass it silently.

use std::time::Duration;

use tandem_sitl::config::SitlConfig;
use tandem_sitl::server::Sitl;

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

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn pymavlink_flies_both_vehicles() {
    // GIVEN python3 with pymavlink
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
    // AND the SITL in-process at 5x
    let sitl = Sitl::start(SitlConfig {
        speedup: SPEEDUP,
        ..SitlConfig::default()
    })
    .await
    .expect("SITL starts on 127.0.0.1 port 0");
    // WHEN pymavlink arms, takes off and drives both vehicles
    let mut child = tokio::process::Command::new("python3");
    child
        .arg(script_path())
        .arg("--ugv")
        .arg(format!("udpout:{}", sitl.ugv_addr))
        .arg("--uav")
        .arg(format!("udpout:{}", sitl.uav_addr))
        .arg("--speedup")
        .arg(SPEEDUP.to_string())
        .kill_on_drop(true);
    let out = tokio::time::timeout(SCRIPT_TIMEOUT, child.output())
        .await
        .unwrap_or_else(|_| panic!("pymavlink_check.py ran over {SCRIPT_TIMEOUT:?}"))
        .expect("python3 runs the check script");
    let stats = sitl.stats();
    sitl.shutdown().await;
    // THEN it exits 0 and both vehicles moved
    assert!(
        out.status.success(),
        "pymavlink_check.py failed ({}):\nstdout:\n{}\nstderr:\n{}\nSITL stats: {stats:?}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stats.ugv.frames_in > 0 && stats.uav.frames_in > 0,
        "{stats:?}"
    );
    let [x, y] = stats.ugv_pos_m;
    assert!(x.hypot(y) > 0.5, "rover truth {:?}", stats.ugv_pos_m);
    assert!(
        stats.uav_pos_m[2] > 1.0,
        "copter truth {:?}",
        stats.uav_pos_m
    );
}
