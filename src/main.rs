//! The `tandem` command line: parse, set up logging, call the library.

use anyhow::Context;
use clap::{Parser, Subcommand};
use std::io::IsTerminal;
use std::path::PathBuf;
use tandem::mission::Mission;
use tandem::run::flight::{self, FlightRequest, RealLinks, Vehicles};
use tandem::run::lockstep::{Row, SimOptions};

/// `println!` that returns the write error instead of panicking: output
/// piped into `head` closes early, and that is not a crash (see `main`).
macro_rules! out {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        writeln!(std::io::stdout().lock(), $($arg)*)?;
    }};
}

#[derive(Parser)]
#[command(
    name = "tandem",
    version,
    about = "Drive a ground rover (UGV) and a multicopter (UAV) as one formation over MAVLink",
    long_about = "tandem flies a mission file: the formation follows the mission path, the UAV \
takes off from the UGV and lands back on it (stopped or moving), and the formation steers \
around the obstacles it discovers.\n\nStart with `tandem sim missions/thesis_4_1_2.toml` to fly \
the thesis' moving-landing experiment on the built-in simulator."
)]
struct Cli {
    /// More log output (-v: debug, -vv: trace). RUST_LOG overrides it.
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    verbose: u8,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Fly a mission on the built-in simulator and print its run summary.
    ///
    /// By default starts the tandem-sitl rover and copter in-process on
    /// loopback and flies over real MAVLink/UDP sockets through the same
    /// runner as `tandem run`, at --speedup times real time. --lockstep runs
    /// controller and physics in one loop instead: deterministic for a seed,
    /// as fast as the machine allows (for batch runs and tests).
    Sim {
        /// The mission file (TOML, see missions/).
        mission: PathBuf,
        /// In-process lockstep instead of MAVLink over UDP.
        #[arg(long)]
        lockstep: bool,
        /// Simulated seconds per wall second (UDP mode). Use 1 to watch with a
        /// ground station.
        #[arg(long, default_value_t = tandem::run::udp::DEFAULT_SITL_SPEEDUP)]
        speedup: f64,
        /// One-way link latency in milliseconds (UDP mode).
        #[arg(long, default_value_t = 0.0)]
        latency_ms: f64,
        /// Fraction of datagrams lost each way, 0..1 (UDP mode).
        #[arg(long, default_value_t = 0.0)]
        loss: f64,
        /// Cut a vehicle's link: VEHICLE:START_S:DURATION_S in simulated time,
        /// e.g. uav:20:2 (repeatable; UDP mode).
        #[arg(long, value_name = "VEHICLE:START_S:DURATION_S")]
        cut: Vec<String>,
        /// A ground station to show the simulated vehicles to (repeatable;
        /// UDP mode), e.g. udpout:127.0.0.1:14550 for QGroundControl here;
        /// added to the mission's [gcs] endpoints.
        #[arg(long, value_name = "ENDPOINT")]
        gcs: Vec<String>,
        /// Print the run summary as one JSON object on stdout.
        #[arg(long)]
        json: bool,
        /// Write one CSV row per control step to this file.
        #[arg(long, value_name = "FILE")]
        csv: Option<PathBuf>,
        /// Override the mission's simulation seed (noise).
        #[arg(long)]
        seed: Option<u64>,
        /// MAVLink 2 signing key file (64 hex digits or a passphrase; see
        /// the README), put on both simulated vehicles and used by tandem;
        /// overrides the mission's [signing] key (UDP mode).
        #[arg(long, value_name = "FILE")]
        signing_key_file: Option<PathBuf>,
        /// The run folder to write (mission.toml, steps.csv, telemetry.tlog,
        /// summary.json, arcs.json, plots/*.svg). Default:
        /// runs/<mission-file-stem>-<YYYYmmdd-HHMMSS> (UTC).
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
    },
    /// Fly a mission against real MAVLink vehicles (ArduRover + ArduCopter in
    /// GUIDED), showing the phase and the errors live.
    ///
    /// Connections come from the mission file (ugv.connection,
    /// uav.connection) unless given here: udpin:HOST:PORT, udpout:HOST:PORT,
    /// tcpout:HOST:PORT or serial:/dev/ttyUSB0:57600. Ctrl-C stops the UGV
    /// and lands or holds the UAV (failsafe.on_interrupt).
    Run {
        /// The mission file (TOML).
        mission: PathBuf,
        /// The UGV's connection string (overrides ugv.connection).
        #[arg(long)]
        ugv: Option<String>,
        /// The UAV's connection string (overrides uav.connection).
        #[arg(long)]
        uav: Option<String>,
        /// A perception source (companion computer) sending
        /// OBSTACLE_DISTANCE_3D on its own connection (overrides
        /// perception.connection). Obstacle reports on the vehicles' links are
        /// used too.
        #[arg(long)]
        perception: Option<String>,
        /// A ground station to forward both vehicles' frames to and take the
        /// operator's commands from (repeatable; same forms as --ugv, e.g.
        /// udpout:127.0.0.1:14550 for QGroundControl on this computer).
        /// Added to the mission's [gcs] endpoints. README: "Flying with a
        /// ground station".
        #[arg(long, value_name = "ENDPOINT")]
        gcs: Vec<String>,
        /// Our MAVLink system id (ArduPilot's GCS failsafe listens to SYSID_MYGCS).
        #[arg(long, default_value_t = 255)]
        sysid: u8,
        /// How long the vehicles may take to be ready (valid position, pre-arm
        /// checks passing), in seconds of vehicle time. A cold ArduCopter
        /// needs about 40 s for its position and up to a minute more.
        #[arg(long, default_value_t = tandem::supervisor::DEFAULT_STARTUP_TIMEOUT_S, value_name = "S")]
        startup_timeout_s: f64,
        /// MAVLink 2 signing key file (64 hex digits or a passphrase; see
        /// the README): overrides the mission's [signing] key.
        #[arg(long, value_name = "FILE")]
        signing_key_file: Option<PathBuf>,
        /// Print the run summary as one JSON object on stdout.
        #[arg(long)]
        json: bool,
        /// The run folder to write. Default: runs/<mission-file-stem>-<YYYYmmdd-HHMMSS> (UTC).
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
    },
    /// Identify the UAV's response: fly velocity steps in GUIDED at a safe
    /// height, fit each axis, print the mission lines to paste.
    ///
    /// Uses the mission's [uav] (connection, system id, limits) and
    /// [failsafe]; the UGV is not used. The UAV must be on the ground in a
    /// clear area of at least --max-distance-m around it: it arms, takes off
    /// to --altitude-m, flies +a, 0, −a, 0 on its body x and y axes for each
    /// amplitude, then up/down and a yaw-rate step, and lands (LAND). The same
    /// start-up checks and failsafes as `tandem run` apply (stale telemetry
    /// holds, then lands; Ctrl-C lands). With --sim it flies tandem-sitl's
    /// copter instead (as the mission's [world.uav] describes it).
    Identify {
        /// The mission file (TOML) whose [uav] is the vehicle.
        mission: PathBuf,
        /// The UAV's connection string (overrides uav.connection).
        #[arg(long)]
        uav: Option<String>,
        /// Fly tandem-sitl's copter in-process instead of a real vehicle.
        #[arg(long)]
        sim: bool,
        /// Horizontal step amplitudes, m/s (each flown + and −).
        #[arg(long, value_delimiter = ',', default_values_t = tandem::executor::identify::DEFAULT_AMPLITUDES_MPS)]
        amplitudes_mps: Vec<f64>,
        /// How long each level is held, s.
        #[arg(long, default_value_t = tandem::executor::identify::DEFAULT_HOLD_S)]
        hold_s: f64,
        /// Height of the steps above the take-off point, m.
        #[arg(long, default_value_t = tandem::executor::identify::DEFAULT_ALTITUDE_M)]
        altitude_m: f64,
        /// Vertical step, m/s.
        #[arg(long, default_value_t = tandem::executor::identify::DEFAULT_VERTICAL_MPS)]
        vertical_mps: f64,
        /// Yaw-rate step, rad/s.
        #[arg(long, default_value_t = tandem::executor::identify::DEFAULT_YAW_RATE_RADPS)]
        yaw_rate_radps: f64,
        /// Stop the steps (and land) if the UAV gets further than this from where they began, m.
        #[arg(long, default_value_t = tandem::executor::identify::DEFAULT_MAX_DISTANCE_M)]
        max_distance_m: f64,
        /// Our MAVLink system id.
        #[arg(long, default_value_t = 255)]
        sysid: u8,
        /// How long the UAV may take to be ready, s of vehicle time.
        #[arg(long, default_value_t = tandem::supervisor::DEFAULT_STARTUP_TIMEOUT_S, value_name = "S")]
        startup_timeout_s: f64,
        /// Print the fit as one JSON object on stdout.
        #[arg(long)]
        json: bool,
        /// The folder to write (records.csv, fit.json, mission_lines.toml, the
        /// mission with those lines in it as mission.toml, telemetry.tlog).
        /// Default: runs/<mission-file-stem>-identify-<UTC>.
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
    },
    /// Redraw the plots of a run folder and print its summary; with two
    /// folders, compare their summaries side by side.
    Report {
        /// One run folder (written by `tandem sim`), or two to compare (A B).
        #[arg(required = true, num_args = 1..=2, value_name = "RUN_DIR")]
        runs: Vec<PathBuf>,
        /// Print the summary as JSON (one folder only).
        #[arg(long)]
        json: bool,
    },
    /// Fly N seeded variations of a mission in parallel (start poses, noise,
    /// obstacle positions) and print the success rate and error percentiles.
    ///
    /// Run i uses seed S + i. Writes batch.csv (one row per run) and
    /// aggregate.json into the output folder.
    Batch {
        /// The mission file (TOML).
        mission: PathBuf,
        /// How many runs.
        #[arg(long, default_value_t = 100)]
        runs: usize,
        /// Base seed S.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Worker threads (default: every available core).
        #[arg(long)]
        jobs: Option<usize>,
        /// Output folder. Default: runs/<mission-file-stem>-batch-<YYYYmmdd-HHMMSS> (UTC).
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
        /// Also keep every run's run folder (steps, telemetry, plots, as
        /// `tandem sim` writes) in the output folder as seed-<N>/. To look
        /// at one run of a batch: --seed N --runs 1 --keep-runs.
        #[arg(long)]
        keep_runs: bool,
    },
    /// Check a mission file and print what it will do.
    Check {
        /// The mission file (TOML).
        mission: PathBuf,
    },
    /// Print every limited mission key with its plausible range and why
    /// (Markdown; missions/KEYS.md is this output).
    Keys,
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    init_tracing(cli.verbose);
    match run(cli) {
        Ok(code) => code,
        // The reader went away (`tandem check M | head`): stop quietly.
        Err(e) if is_broken_pipe(&e) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            // An error may quote the user's file (an unknown key, a value):
            // its escape sequences must not reach the terminal.
            let text: String = format!("{e:#}")
                .chars()
                .map(|c| {
                    if c.is_control() && c != '\n' && c != '\t' {
                        '\u{FFFD}'
                    } else {
                        c
                    }
                })
                .collect();
            eprintln!("error: {text}");
            std::process::ExitCode::from(2)
        }
    }
}

fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|cause| {
        cause
            .downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}

/// Logs go to stderr, coloured only when it is a terminal: a log written to
/// a file or a pipe (`tandem run … 2> log.txt`) carries no escape codes.
fn init_tracing(verbose: u8) {
    let default = match verbose {
        0 => "warn,tandem=info",
        1 => "debug",
        _ => "trace",
    };
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(default));
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .with_target(false)
        .init();
}

fn run(cli: Cli) -> anyhow::Result<std::process::ExitCode> {
    match cli.command {
        Command::Sim {
            mission,
            lockstep,
            speedup,
            latency_ms,
            loss,
            cut,
            gcs,
            json,
            csv,
            seed,
            signing_key_file,
            out,
        } => {
            let sim = SimOptions {
                link: tandem_sitl::config::LinkConfig {
                    uplink_latency_ms: latency_ms,
                    downlink_latency_ms: latency_ms,
                    loss,
                    cuts: cut
                        .iter()
                        .map(|c| c.parse().map_err(|e| anyhow::anyhow!("--cut '{c}': {e}")))
                        .collect::<anyhow::Result<_>>()?,
                    // The radio's draws follow the run's seed (set from
                    // --seed when the SITL is configured), so a lockstep run
                    // without --seed is the one `tandem sim` always flew.
                    ..tandem_sitl::config::LinkConfig::default()
                },
                seed,
                ..SimOptions::default()
            };
            if lockstep && !gcs.is_empty() {
                anyhow::bail!("--gcs needs MAVLink sockets: drop --lockstep (lockstep plays the mission's [[sim.operator]] instead)");
            }
            let vehicles = if lockstep {
                Vehicles::Lockstep(sim)
            } else {
                Vehicles::Sitl(tandem::run::udp::SitlRunOptions {
                    speedup,
                    sim,
                    gcs_extra: gcs,
                    ..tandem::run::udp::SitlRunOptions::default()
                })
            };
            fly_command(&mission, vehicles, seed, signing_key_file, out, csv, json)
        }
        Command::Run {
            mission,
            ugv,
            uav,
            perception,
            gcs,
            sysid,
            startup_timeout_s,
            signing_key_file,
            json,
            out,
        } => {
            let links = RealLinks {
                ugv,
                uav,
                perception,
                gcs,
                our_system_id: sysid,
                startup_timeout_s,
            };
            fly_command(
                &mission,
                Vehicles::Real(links),
                None,
                signing_key_file,
                out,
                None,
                json,
            )
        }
        Command::Identify {
            mission,
            uav,
            sim,
            amplitudes_mps,
            hold_s,
            altitude_m,
            vertical_mps,
            yaw_rate_radps,
            max_distance_m,
            sysid,
            startup_timeout_s,
            json,
            out,
        } => {
            let plan = tandem::executor::identify::Plan {
                altitude_m,
                amplitudes_mps,
                vertical_mps,
                yaw_rate_radps,
                hold_s,
                max_distance_m,
                ..tandem::executor::identify::Plan::default()
            };
            let links = (!sim).then_some(RealLinks {
                ugv: None,
                uav,
                perception: None,
                gcs: Vec::new(),
                our_system_id: sysid,
                startup_timeout_s,
            });
            let dir = out.unwrap_or_else(|| {
                flight::default_dir(&mission, Some("identify"), wall_clock_unix_s())
            });
            identify_command(&mission, plan, links, &dir, json)
        }
        Command::Report { runs, json } => report_command(&runs, json),
        Command::Batch {
            mission,
            runs,
            seed,
            jobs,
            out,
            keep_runs,
        } => batch_command(&mission, runs, seed, jobs, out, keep_runs),
        Command::Keys => {
            out!("{}", tandem::mission::limits::markdown().trim_end());
            Ok(std::process::ExitCode::SUCCESS)
        }
        Command::Check { mission } => {
            let m = Mission::load(&mission)?;
            let signing = tandem::mission::signing::mission_signing(&m, &mission)?;
            out!("{}: {}", m.name, m.description.trim());
            out!(
                "path: {:.2} m, {}",
                m.path.length_m(),
                if m.path.is_closed() { "closed" } else { "open" }
            );
            for (i, p) in m.phases.iter().enumerate() {
                out!("phase {}: {} (line {})", i + 1, p.kind, p.line);
            }
            if let (Some(s), Some(setup)) = (&m.signing, &signing) {
                out!(
                    "signing: key from {} (fingerprint {}), {}",
                    s.key,
                    setup.key.fingerprint(),
                    if setup.require_signed {
                        "unsigned frames refused"
                    } else {
                        "unsigned frames accepted"
                    }
                );
            }
            Ok(std::process::ExitCode::SUCCESS)
        }
    }
}

/// A spinner over mission time, hidden when stderr is not a terminal.
fn progress_bar() -> indicatif::ProgressBar {
    let bar =
        indicatif::ProgressBar::with_draw_target(None, indicatif::ProgressDrawTarget::stderr());
    if let Ok(style) =
        indicatif::ProgressStyle::with_template("{spinner} mission time {pos} s  {msg}")
    {
        bar.set_style(style);
    }
    bar
}

/// Seconds since the UNIX epoch from the wall clock: only for folder names.
fn wall_clock_unix_s() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs())
}

/// A tokio runtime for the commands that speak MAVLink.
fn runtime() -> anyhow::Result<tokio::runtime::Runtime> {
    tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .context("cannot start the async runtime")
}

/// `tandem sim` and `tandem run`: one flight into its run folder, the phase
/// and the errors live, then the summary. A folder that could not be
/// written (a full disk) never hides the summary: its error follows it.
fn fly_command(
    mission: &std::path::Path,
    vehicles: Vehicles,
    seed: Option<u64>,
    signing_key_file: Option<PathBuf>,
    out: Option<PathBuf>,
    csv: Option<PathBuf>,
    json: bool,
) -> anyhow::Result<std::process::ExitCode> {
    let request = FlightRequest {
        mission_file: mission.to_path_buf(),
        vehicles,
        seed,
        signing_key_file,
        out: out.unwrap_or_else(|| flight::default_dir(mission, None, wall_clock_unix_s())),
        csv,
    };
    let bar = progress_bar();
    let mut last_phase = None;
    let mut on_row = |row: &Row| {
        if last_phase != Some(row.phase_index) {
            last_phase = Some(row.phase_index);
            bar.suspend(|| {
                tracing::info!(
                    "t = {:.1} s: phase {} ({})",
                    row.t_s,
                    row.phase_index + 1,
                    row.phase
                )
            });
        }
        bar.set_position(row.t_s as u64);
        bar.set_message(format!(
            "phase {} {} ({:?})  path error {:.3} m  UAV error {:.3} m",
            row.phase_index + 1,
            row.phase,
            row.stage,
            row.path_error_m,
            row.uav_error_m
        ));
    };
    let flown = runtime()?.block_on(async {
        let shutdown = signals()?;
        Ok::<_, anyhow::Error>(flight::fly(&request, shutdown, &mut on_row).await?)
    });
    bar.finish_and_clear();
    let flown = flown?;
    let code = print_summary(&flown.run.summary, &flown.dir, json)?;
    if let Some(e) = flown.folder_error {
        return Err(anyhow::Error::new(e).context(format!(
            "the run folder {} is incomplete",
            flown.dir.display()
        )));
    }
    Ok(code)
}

/// Ctrl-C, SIGTERM and SIGHUP all stop a run the same way: the supervisor
/// makes both vehicles safe. Once these handlers exist, a second signal no
/// longer kills the process, so it cannot skip the safe end.
fn signals() -> anyhow::Result<tandem::run::udp::Shutdown> {
    use tandem::executor::outcome::Signal;
    use tokio::signal::unix::{signal, SignalKind};
    let (tx, shutdown) = tandem::run::udp::Shutdown::channel();
    for (kind, which) in [
        (SignalKind::interrupt(), Signal::Interrupt),
        (SignalKind::terminate(), Signal::Terminate),
        (SignalKind::hangup(), Signal::Hangup),
    ] {
        let mut stream = signal(kind).context("cannot install the signal handlers")?;
        let tx = tx.clone();
        tokio::spawn(async move {
            while stream.recv().await.is_some() {
                if tx.send(which).is_err() {
                    break;
                }
            }
        });
    }
    Ok(shutdown)
}

/// Prints the run summary (JSON or human) and the run folder; the exit code
/// says whether the mission completed.
fn print_summary(
    summary: &tandem::report::summary::RunSummary,
    dir: &std::path::Path,
    json: bool,
) -> anyhow::Result<std::process::ExitCode> {
    if json {
        out!("{}", serde_json::to_string_pretty(summary)?);
        // stdout stays one JSON object; the folder goes to stderr.
        eprintln!("run folder: {}", dir.display());
    } else {
        out!("{}", summary.human());
        out!("run folder: {}", dir.display());
    }
    Ok(if summary.completed {
        std::process::ExitCode::SUCCESS
    } else {
        std::process::ExitCode::from(1)
    })
}

/// `tandem identify`: fly the steps, print the fit and the lines to paste.
fn identify_command(
    mission: &std::path::Path,
    plan: tandem::executor::identify::Plan,
    uav: Option<RealLinks>,
    dir: &std::path::Path,
    json: bool,
) -> anyhow::Result<std::process::ExitCode> {
    use tandem::executor::identify::Axis;
    let done = runtime()?.block_on(async {
        let shutdown = signals()?;
        Ok::<_, anyhow::Error>(
            tandem::run::identify::identify(mission, plan, uav, dir, shutdown).await?,
        )
    })?;
    let report = &done.report;
    if json {
        out!("{}", serde_json::to_string_pretty(report)?);
    } else {
        out!(
            "identification of {}: {}",
            done.mission.name,
            done.run.summary.outcome
        );
        for a in &report.axes {
            let m = &a.arducopter;
            out!(
                "  {:<16} thesis K_odd {:.4}{} K_even {:.4} (fit {:.1} %); ArduCopter-like: accel {:.2}, {} {:.3}, delay {:.3} s, lag {:.3} s (fit {:.1} %)",
                a.axis.name(),
                a.k_odd,
                if a.k_odd_identified { "" } else { " (from the limit)" },
                a.k_even,
                100.0 * a.nrmse_first_order,
                m.accel_max,
                if a.axis == Axis::Yaw { "input tc" } else { "jerk" },
                m.jerk_max,
                m.delay_s,
                m.lag_s,
                100.0 * a.nrmse_arducopter
            );
            for (step, t) in &a.rise_63_s {
                out!("      step {step:+.2}: 63 % in {t:.2} s");
            }
        }
        out!("\nmission lines to paste:\n{}", done.mission_lines);
        out!("folder: {}", dir.display());
    }
    if report.axes.len() < Axis::ALL.len() {
        anyhow::bail!(
            "only {} of 4 axes were flown ({}): nothing to paste for the others",
            report.axes.len(),
            done.run.summary.outcome
        );
    }
    Ok(std::process::ExitCode::SUCCESS)
}

/// `tandem report RUN_DIR [RUN_DIR]`.
fn report_command(runs: &[PathBuf], json: bool) -> anyhow::Result<std::process::ExitCode> {
    use tandem::run::folder;
    match runs {
        [dir] => {
            let plots = tandem::report::plots::render_run_folder(dir)?;
            let summary = folder::read_summary(dir)?;
            if json {
                out!("{}", serde_json::to_string_pretty(&summary)?);
            } else {
                out!("{}", folder::human_summary(&summary));
                for p in plots {
                    out!("plot: {}", p.display());
                }
            }
        }
        [a, b] => {
            anyhow::ensure!(!json, "--json prints one summary: give one run folder");
            let (sa, sb) = (folder::read_summary(a)?, folder::read_summary(b)?);
            out!(
                "{}",
                folder::compare_summaries(
                    &a.display().to_string(),
                    &sa,
                    &b.display().to_string(),
                    &sb
                )
            );
        }
        _ => anyhow::bail!("give one run folder, or two to compare"),
    }
    Ok(std::process::ExitCode::SUCCESS)
}

/// `tandem batch MISSION --runs N --seed S`.
fn batch_command(
    mission: &std::path::Path,
    runs: usize,
    seed: u64,
    jobs: Option<usize>,
    out: Option<PathBuf>,
    keep_runs: bool,
) -> anyhow::Result<std::process::ExitCode> {
    use tandem::run::batch;
    let m = Mission::load(mission)?;
    let dir =
        out.unwrap_or_else(|| flight::default_dir(mission, Some("batch"), wall_clock_unix_s()));
    let bar = indicatif::ProgressBar::with_draw_target(
        Some(runs as u64),
        indicatif::ProgressDrawTarget::stderr(),
    );
    if let Ok(style) = indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} runs  {msg}") {
        bar.set_style(style);
    }
    let report = batch::run_batch_keeping(
        &m,
        runs,
        seed,
        jobs.unwrap_or_else(batch::default_jobs),
        keep_runs.then_some(dir.as_path()),
        &|row: &batch::BatchRow| {
            bar.inc(1);
            if !row.completed {
                bar.set_message(format!("seed {} did not complete", row.seed));
            }
        },
    )?;
    bar.finish_and_clear();
    batch::write_batch(&dir, &report)?;
    out!("{}", report.aggregate.table());
    out!("batch folder: {}", dir.display());
    if keep_runs {
        out!(
            "run folders: {} (… seed-{})",
            batch::kept_run_dir(&dir, seed).display(),
            seed.wrapping_add(runs as u64 - 1)
        );
    } else if let Some(row) = report
        .rows
        .iter()
        .find(|r| !r.completed || r.collisions > 0)
    {
        // The first run worth a look, and how to get its run folder.
        out!(
            "seed {} {}: to see its run folder, run `tandem batch {} --seed {} --runs 1 --keep-runs`",
            row.seed,
            if row.collisions > 0 { "collided" } else { "did not complete" },
            mission.display(),
            row.seed
        );
    }
    Ok(std::process::ExitCode::SUCCESS)
}
