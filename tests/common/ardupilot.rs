//! Real ArduPilot SITL for the firmware tests: ArduCopter and ArduRover
//! started from `$TANDEM_ARDUPILOT_DIR` (the folder of `../shared/ardupilot`:
//! `bin/`, `params/`) with the arguments of its `start.sh`, cold, on free
//! ports, at a speed-up, and killed when the handle drops.

use std::net::UdpSocket;
use std::path::PathBuf;
use std::process::Command;

/// What the tests start the firmware from, inside `$TANDEM_ARDUPILOT_DIR`
/// (the binaries and the parameter files of `start.sh`).
pub const FIRMWARE_FILES: [&str; 5] = [
    "bin/arducopter",
    "bin/ardurover",
    "params/copter.parm",
    "params/rover.parm",
    "params/rover-skid.parm",
];

/// Where the firmware is: `Ok(None)` when `TANDEM_ARDUPILOT_DIR` is not set
/// (the tests skip, saying so), the folder when it holds the firmware, and
/// an error naming what is missing when it does not: a folder given that
/// cannot be flown is a broken set-up, not a reason to pass.
pub fn firmware_dir() -> Result<Option<PathBuf>, String> {
    match std::env::var_os("TANDEM_ARDUPILOT_DIR") {
        None => Ok(None),
        Some(dir) => firmware_in(&PathBuf::from(dir)).map(Some),
    }
}

/// `dir` if it holds every one of [`FIRMWARE_FILES`] (the binaries
/// executable), else every one that is missing, named.
pub fn firmware_in(dir: &std::path::Path) -> Result<PathBuf, String> {
    use std::os::unix::fs::PermissionsExt;
    let missing: Vec<String> = FIRMWARE_FILES
        .iter()
        .filter_map(|f| {
            let meta = std::fs::metadata(dir.join(f));
            let usable = match &meta {
                Ok(m) if f.starts_with("bin/") => {
                    m.is_file() && m.permissions().mode() & 0o111 != 0
                }
                Ok(m) => m.is_file(),
                Err(_) => false,
            };
            (!usable).then(|| match meta {
                Ok(_) => format!("{f} (not an executable file)"),
                Err(_) => f.to_string(),
            })
        })
        .collect();
    if missing.is_empty() {
        Ok(dir.to_path_buf())
    } else {
        Err(format!(
            "TANDEM_ARDUPILOT_DIR={} does not hold the firmware: missing {} (point it at a folder like ../shared/ardupilot, or unset it to skip the firmware tests)",
            dir.display(),
            missing.join(", ")
        ))
    }
}

/// A free UDP port on loopback (the SITL sends to it; we listen there).
pub fn free_port() -> u16 {
    UdpSocket::bind("127.0.0.1:0")
        .and_then(|s| s.local_addr())
        .map(|a| a.port())
        .expect("a free UDP port")
}

/// An instance number I whose SITL TCP ports 5760 + 10·I … + 3 are free.
fn free_instance() -> u32 {
    (0..50)
        .find(|i| {
            (0..4).all(|k| {
                std::net::TcpListener::bind(("0.0.0.0", 5760 + 10 * *i as u16 + k)).is_ok()
            })
        })
        .expect("a free SITL instance number")
}

/// One firmware pair at a time per test binary: two tests probing for free
/// instance numbers at once would pick the same, and two pairs sped up on
/// two cores starve each other's telemetry.
pub fn one_at_a_time() -> super::OneAtATime {
    static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    super::OneAtATime(LOCK.lock().unwrap_or_else(|poisoned| poisoned.into_inner()))
}

/// What a test adds to the firmware's start.
#[derive(Debug, Clone, Default)]
pub struct Extras {
    /// (name, value) set on both vehicles (a name one lacks is ignored by it).
    pub params: Vec<(String, f64)>,
    /// SERIAL1 of each vehicle to a port of its own.
    pub telemetry: bool,
}

/// A running copter + rover pair.
pub struct Firmware {
    pub ugv_port: u16,
    pub uav_port: u16,
    /// Each vehicle's SERIAL1, when started with telemetry (else 0).
    pub ugv_telemetry_port: u16,
    pub uav_telemetry_port: u16,
    children: Vec<std::process::Child>,
    run_dir: PathBuf,
}

impl Firmware {
    /// Starts both SITLs at `speedup` with the same home (the copter starts
    /// where the rover is, as on its platform), as `start.sh` does, but with
    /// instance numbers whose TCP ports (5760 + 10·I …) are free, so two
    /// pairs (two tests, or a developer's own pair) never collide.
    pub fn start(dir: &std::path::Path, speedup: f64) -> Firmware {
        Firmware::start_with(dir, speedup, &Extras::default())
    }

    /// [`Firmware::start`] with `extras`: parameters on both vehicles (a
    /// parameter file after the autotest ones) and, with `telemetry`, each
    /// vehicle's SERIAL1 to a port of its own (an operator's second radio).
    pub fn start_with(dir: &std::path::Path, speedup: f64, extras: &Extras) -> Firmware {
        let (ugv_port, uav_port) = (free_port(), free_port());
        let run_dir = run_dir(ugv_port);
        std::fs::create_dir_all(&run_dir).expect("SITL folder");
        let extra_parm = run_dir.join("extra.parm");
        let lines: String = extras
            .params
            .iter()
            .map(|(name, value)| format!("{name} {value}\n"))
            .collect();
        std::fs::write(&extra_parm, lines).expect("parameter file");
        let rover = format!(
            "{0}/params/rover.parm,{0}/params/rover-skid.parm,{1}",
            dir.display(),
            extra_parm.display()
        );
        let copter_defaults = format!(
            "{}/params/copter.parm,{}",
            dir.display(),
            extra_parm.display()
        );
        let telemetry = if extras.telemetry {
            (free_port(), free_port())
        } else {
            (0, 0)
        };
        let ports = |main: u16, tele: u16| -> Vec<u16> {
            if extras.telemetry {
                vec![main, tele]
            } else {
                vec![main]
            }
        };
        let children = vec![
            spawn(
                dir,
                &run_dir,
                "uav",
                "arducopter",
                "+",
                "2",
                &copter_defaults,
                &ports(uav_port, telemetry.1),
                speedup,
            ),
            spawn(
                dir,
                &run_dir,
                "ugv",
                "ardurover",
                "rover-skid",
                "1",
                &rover,
                &ports(ugv_port, telemetry.0),
                speedup,
            ),
        ];
        Firmware {
            ugv_port,
            uav_port,
            ugv_telemetry_port: telemetry.0,
            uav_telemetry_port: telemetry.1,
            children,
            run_dir,
        }
    }

    /// ArduCopter alone (system id 2), SERIAL0 to `uav_port` and SERIAL1 (a
    /// telemetry port) to the returned port.
    pub fn start_copter_with_telemetry(dir: &std::path::Path, speedup: f64) -> (Firmware, u16) {
        let (uav_port, telemetry_port) = (free_port(), free_port());
        let run_dir = run_dir(uav_port);
        let child = copter(dir, &run_dir, &[uav_port, telemetry_port], speedup);
        let fw = Firmware {
            ugv_port: 0,
            uav_port,
            ugv_telemetry_port: 0,
            uav_telemetry_port: telemetry_port,
            children: vec![child],
            run_dir,
        };
        (fw, telemetry_port)
    }

    pub fn ugv_endpoint(&self) -> tandem::link::Endpoint {
        format!("udpin:127.0.0.1:{}", self.ugv_port)
            .parse()
            .expect("endpoint")
    }

    pub fn uav_endpoint(&self) -> tandem::link::Endpoint {
        format!("udpin:127.0.0.1:{}", self.uav_port)
            .parse()
            .expect("endpoint")
    }
}

fn run_dir(port: u16) -> PathBuf {
    let run_dir =
        std::env::temp_dir().join(format!("tandem-ardupilot-{}-{port}", std::process::id()));
    let _ = std::fs::remove_dir_all(&run_dir);
    run_dir
}

/// ArduCopter as `start.sh` starts it (system id 2, the autotest defaults).
fn copter(
    dir: &std::path::Path,
    run_dir: &std::path::Path,
    serial_ports: &[u16],
    speedup: f64,
) -> std::process::Child {
    let defaults = format!("{}/params/copter.parm", dir.display());
    spawn(
        dir,
        run_dir,
        "uav",
        "arducopter",
        "+",
        "2",
        &defaults,
        serial_ports,
        speedup,
    )
}

/// One SITL, cold, as `start.sh` starts it (same home for every vehicle: the
/// copter starts where the rover is), SERIALn to `serial_ports[n]`, with an
/// instance number whose TCP ports (5760 + 10·I …) are free.
#[allow(clippy::too_many_arguments)] // the start.sh arguments, one each
fn spawn(
    dir: &std::path::Path,
    run_dir: &std::path::Path,
    name: &str,
    binary: &str,
    model: &str,
    sysid: &str,
    defaults: &str,
    serial_ports: &[u16],
    speedup: f64,
) -> std::process::Child {
    let home = "-20.2764,-40.2914,0,53";
    let instance = free_instance();
    let cwd = run_dir.join(name);
    std::fs::create_dir_all(&cwd).expect("SITL working folder");
    let out = std::fs::File::create(cwd.join("out.txt")).expect("SITL log");
    let mut command = Command::new(dir.join("bin").join(binary));
    command
        .current_dir(&cwd)
        .args(["-w", &format!("-I{instance}"), "--model", model])
        .args(["--speedup", &format!("{speedup}"), "--sysid", sysid])
        .args(["--defaults", defaults, "--home", home]);
    for (n, port) in serial_ports.iter().enumerate() {
        command.args([
            format!("--serial{n}"),
            format!("udpclient:127.0.0.1:{port}"),
        ]);
    }
    let child = command
        .stdin(std::process::Stdio::null())
        .stdout(out.try_clone().expect("log"))
        .stderr(out)
        .spawn()
        .unwrap_or_else(|e| panic!("cannot start {binary}: {e}"));
    // The next one looks for a free instance again: wait until this one
    // holds its TCP ports (the serial ports not given as UDP listen there
    // from its start), so two never pick the same.
    let ports: Vec<u16> = (0..4).map(|k| 5760 + 10 * instance as u16 + k).collect();
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(30);
    while ports
        .iter()
        .all(|p| std::net::TcpListener::bind(("0.0.0.0", *p)).is_ok())
    {
        assert!(
            std::time::Instant::now() < deadline,
            "{binary} took none of TCP ports {ports:?} within 30 s (see {})",
            cwd.join("out.txt").display()
        );
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child
}

impl Drop for Firmware {
    fn drop(&mut self) {
        // A SITL ends only with SIGKILL once it had a client (Child::kill
        // sends it); waiting reaps it.
        for child in &mut self.children {
            let _ = child.kill();
            let _ = child.wait();
        }
        let _ = std::fs::remove_dir_all(&self.run_dir);
    }
}
