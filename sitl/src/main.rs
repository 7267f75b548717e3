//! `tandem-sitl`: an ArduRover + ArduCopter stand-in speaking MAVLink over
//! UDP, for tandem and any ground station. Parses the command line, sets up
//! logging, then runs [`tandem_sitl::server::Sitl::run`] until ctrl-c.

use std::net::{IpAddr, SocketAddr};
use std::path::PathBuf;

use anyhow::Context;
use clap::Parser;
use tandem_sitl::config::{
    load_world_file, GcsFailsafeAction, LinkCut, SitlConfig, DEFAULT_EKF_DELAY_S,
    DEFAULT_GCS_SYSTEM_ID, DEFAULT_UAV_PORT, DEFAULT_UGV_PORT,
};
use tandem_sitl::server::Sitl;

/// ArduPilot-like SITL for a rover (UGV) and a multicopter (UAV).
///
/// Each vehicle listens on its own UDP port and answers the first address
/// that sent it a valid MAVLink frame (another takes over after 3 s of
/// silence, as ArduPilot's UDP server does), so connect with e.g.
/// `mavproxy.py --master udpout:127.0.0.1:14551` or tandem's
/// `connection = "udpout:127.0.0.1:14552"`. Like the real
/// firmware it sends only HEARTBEAT until telemetry is requested
/// (MAV_CMD_SET_MESSAGE_INTERVAL or REQUEST_DATA_STREAM), refuses to arm
/// until its EKF has an origin (--ekf-delay-s), and runs every timer in
/// simulated time (--speedup).
#[derive(Debug, Parser)]
#[command(name = "tandem-sitl", version, about, long_about)]
struct Args {
    /// A tandem mission file: only its [world] (the copter's model in
    /// [world.uav]: dynamics = "arducopter" (default) or "bebop"; the
    /// rover's in [world.ugv]: profile = "pioneer" (default) or "car"; each
    /// vehicle's GPS error in [world.gps.ugv] / [world.gps.uav]; the UAV's
    /// landing-target camera in [world.landing_target]), [ugv]
    /// start/system_id and [uav] start/system_id are read. Obstacles may
    /// move (motion = "line" | "loop" | "walk"); their windows and motions
    /// run in mission time, whose clock starts here when the first vehicle
    /// arms (tandem arms the UGV last in its start-up and starts its
    /// mission when the UGV's HEARTBEAT shows it armed: up to about 1 s
    /// plus the link latency later).
    #[arg(long, value_name = "FILE")]
    world: Option<PathBuf>,
    /// Sim time per wall-clock time (e.g. 5 runs five times faster).
    #[arg(long, default_value_t = 1.0)]
    speedup: f64,
    /// Address to bind both UDP sockets to.
    #[arg(long, default_value = "127.0.0.1")]
    bind: IpAddr,
    /// UDP port of the rover (0: any free port, printed at start).
    #[arg(long, default_value_t = DEFAULT_UGV_PORT)]
    ugv_port: u16,
    /// UDP port of the copter.
    #[arg(long, default_value_t = DEFAULT_UAV_PORT)]
    uav_port: u16,
    /// Also send the rover's traffic to this fixed address (udpout).
    #[arg(long, value_name = "ADDR:PORT")]
    ugv_out: Option<SocketAddr>,
    /// Also send the copter's traffic to this fixed address (udpout).
    #[arg(long, value_name = "ADDR:PORT")]
    uav_out: Option<SocketAddr>,
    /// MAVLink system id of the rover (overrides the world file).
    #[arg(long)]
    ugv_sysid: Option<u8>,
    /// MAVLink system id of the copter (overrides the world file).
    #[arg(long)]
    uav_sysid: Option<u8>,
    /// Standard deviation of the position noise on reported positions, m.
    #[arg(long)]
    noise_m: Option<f64>,
    /// One-way latency of each direction, ms of sim time.
    #[arg(long, default_value_t = 0.0)]
    latency_ms: f64,
    /// Fraction of datagrams lost in each direction, 0..1.
    #[arg(long, default_value_t = 0.0)]
    loss: f64,
    /// Seed of noise, losses and moving obstacles' walks and start jitter.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Link cut-out VEHICLE:START_S:DURATION_S in sim time (ugv or uav);
    /// repeat for more.
    #[arg(long, value_name = "VEHICLE:START_S:DURATION_S")]
    cut: Vec<LinkCut>,
    /// Sim time before the EKF origin exists (arming refused until then), s.
    #[arg(long, default_value_t = DEFAULT_EKF_DELAY_S)]
    ekf_delay_s: f64,
    /// MAVLink 2 signing key already on both vehicles: a file holding 64
    /// hex digits or a passphrase (its SHA-256 is the key, as MAVProxy's
    /// `signing setup` makes it). Unsigned, wrongly signed and replayed
    /// frames are then refused and everything sent is signed. Without it a
    /// vehicle is keyed by a SETUP_SIGNING message, as ArduPilot is.
    #[arg(long, value_name = "FILE")]
    signing_key_file: Option<PathBuf>,
    /// The ground station's system id (ArduPilot SYSID_MYGCS / MAV_GCS_SYSID).
    #[arg(long, default_value_t = DEFAULT_GCS_SYSTEM_ID)]
    gcs_sysid: u8,
    /// Obey only the ground station's system id (and the vehicle's own, and
    /// radios), as ArduPilot with SYSID_ENFORCE = 1 (MAV_OPTIONS bit 0).
    #[arg(long)]
    enforce_gcs_sysid: bool,
    /// GCS failsafe: after a HEARTBEAT from --gcs-sysid, none for this long
    /// (s; ArduPilot's FS_GCS_TIMEOUT default is 5) makes the rover HOLD and
    /// the flying copter do --fs-gcs-action. Off without it.
    #[arg(long, value_name = "S")]
    fs_gcs_timeout_s: Option<f64>,
    /// What the flying copter does on a GCS failsafe: rtl or land.
    #[arg(long, default_value = "rtl")]
    fs_gcs_action: GcsFailsafeAction,
    /// Capacity of the copter's battery, mAh (BATT_CAPACITY); without it
    /// the pack never runs down.
    #[arg(long, value_name = "MAH")]
    battery_mah: Option<f64>,
    /// More logging (-v debug, -vv trace); RUST_LOG overrides.
    #[arg(short, long, action = clap::ArgAction::Count)]
    verbose: u8,
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    let level = match args.verbose {
        0 => "info",
        1 => "debug",
        _ => "trace",
    };
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(level));
    tracing_subscriber::fmt().with_env_filter(filter).init();

    let mut config = SitlConfig::default();
    if let Some(path) = &args.world {
        load_world_file(path, &mut config.sim)
            .with_context(|| format!("reading --world {}", path.display()))?;
    }
    if let Some(id) = args.ugv_sysid {
        config.sim.ugv.system_id = id;
    }
    if let Some(id) = args.uav_sysid {
        config.sim.uav.system_id = id;
    }
    if let Some(sigma) = args.noise_m {
        config.sim.noise.position_sigma_m = sigma;
    }
    config.sim.noise_seed = args.seed;
    config.sim.world.obstacle_seed = args.seed;
    config.sim.ekf_delay_s = args.ekf_delay_s;
    config.sim.gcs_system_id = args.gcs_sysid;
    config.sim.enforce_gcs_system_id = args.enforce_gcs_sysid;
    config.sim.fs_gcs_timeout_s = args.fs_gcs_timeout_s;
    config.sim.fs_gcs_action = args.fs_gcs_action;
    config.sim.uav_battery.capacity_mah = args.battery_mah;
    if let Some(path) = &args.signing_key_file {
        config.signing_key = Some(
            tandem_sitl::signing::SecretKey::from_file(path)
                .context("reading --signing-key-file")?,
        );
    }
    config.link.uplink_latency_ms = args.latency_ms;
    config.link.downlink_latency_ms = args.latency_ms;
    config.link.loss = args.loss;
    config.link.seed = args.seed;
    config.link.cuts = args.cut;
    config.speedup = args.speedup;
    config.bind_ip = args.bind;
    config.ugv_port = args.ugv_port;
    config.uav_port = args.uav_port;
    config.ugv_udpout = args.ugv_out;
    config.uav_udpout = args.uav_out;

    let runtime = tokio::runtime::Runtime::new().context("starting the tokio runtime")?;
    runtime
        .block_on(Sitl::run(config, async {
            let _ = tokio::signal::ctrl_c().await;
        }))
        .context("running the SITL")?;
    Ok(())
}
