//! The `tandem` command line: parse, set up logging, call the library.

use anyhow::Context;
use clap::{Parser, Subcommand};
use std::path::PathBuf;
use tandem::mission::Mission;
use tandem::sim::{self, Row, SimOptions};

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
    /// Runs in-process in lockstep: deterministic for a given seed, as fast
    /// as the machine allows.
    Sim {
        /// The mission file (TOML, see missions/).
        mission: PathBuf,
        /// Print the run summary as one JSON object on stdout.
        #[arg(long)]
        json: bool,
        /// Write one CSV row per control step to this file.
        #[arg(long, value_name = "FILE")]
        csv: Option<PathBuf>,
        /// Override the mission's simulation seed (noise).
        #[arg(long)]
        seed: Option<u64>,
    },
    /// Check a mission file and print what it will do.
    Check {
        /// The mission file (TOML).
        mission: PathBuf,
    },
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    init_tracing(cli.verbose);
    match run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::from(2)
        }
    }
}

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
        .with_target(false)
        .init();
}

fn run(cli: Cli) -> anyhow::Result<std::process::ExitCode> {
    match cli.command {
        Command::Sim {
            mission,
            json,
            csv,
            seed,
        } => {
            let m = Mission::load(&mission)?;
            let mut writer =
                match &csv {
                    Some(path) => Some(csv::Writer::from_path(path).with_context(|| {
                        format!("cannot write the CSV file '{}'", path.display())
                    })?),
                    None => None,
                };
            let bar = progress_bar(m.sim.max_duration_s);
            let mut csv_error = None;
            let run = sim::run_lockstep(&m, &SimOptions { seed }, &mut |row: &Row| {
                if let Some(w) = writer.as_mut() {
                    if let Err(e) = w.serialize(row) {
                        csv_error.get_or_insert(e);
                    }
                }
                bar.set_position(row.t_s as u64);
                bar.set_message(format!(
                    "phase {} {} ({:?})",
                    row.phase_index + 1,
                    row.phase,
                    row.stage
                ));
            })?;
            bar.finish_and_clear();
            let summary = run.summary;
            if let Some(e) = csv_error {
                return Err(e).context("writing the CSV failed");
            }
            if let Some(mut w) = writer {
                w.flush().context("writing the CSV failed")?;
            }
            if json {
                println!("{}", serde_json::to_string_pretty(&summary)?);
            } else {
                println!("{}", summary.human());
            }
            Ok(if summary.completed {
                std::process::ExitCode::SUCCESS
            } else {
                std::process::ExitCode::from(1)
            })
        }
        Command::Check { mission } => {
            let m = Mission::load(&mission)?;
            println!("{}: {}", m.name, m.description.trim());
            println!(
                "path: {:.2} m, {}",
                m.path.length_m(),
                if m.path.is_closed() { "closed" } else { "open" }
            );
            for (i, p) in m.phases.iter().enumerate() {
                println!("phase {}: {:?} (line {})", i + 1, p.kind, p.line);
            }
            Ok(std::process::ExitCode::SUCCESS)
        }
    }
}

/// A progress bar over mission time, hidden when stderr is not a terminal.
fn progress_bar(max_s: f64) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::with_draw_target(
        Some(max_s.max(1.0) as u64),
        indicatif::ProgressDrawTarget::stderr(),
    );
    if let Ok(style) =
        indicatif::ProgressStyle::with_template("{spinner} mission time {pos} s  {msg}")
    {
        bar.set_style(style);
    }
    bar
}
