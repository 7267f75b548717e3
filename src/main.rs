//! The `tandem` command line: parse, set up logging, call the library.

use anyhow::Context;
use clap::{Parser, Subcommand};
use std::path::PathBuf;
use tandem::mission::Mission;
use tandem::sim::{Row, SimOptions};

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
        /// The run folder to write (mission.toml, steps.csv, telemetry.tlog,
        /// summary.json, arcs.json, plots/*.svg). Default:
        /// runs/<mission-file-stem>-<YYYYmmdd-HHMMSS> (UTC).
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
            out,
        } => sim_command(&mission, json, csv.as_deref(), seed, out),
        Command::Report { runs, json } => report_command(&runs, json),
        Command::Batch {
            mission,
            runs,
            seed,
            jobs,
            out,
        } => batch_command(&mission, runs, seed, jobs, out),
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

/// Seconds since the UNIX epoch from the wall clock: only for folder names.
fn wall_clock_unix_s() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs())
}

/// `tandem sim`: fly in lockstep, write the run folder, print the summary.
fn sim_command(
    mission: &std::path::Path,
    json: bool,
    csv: Option<&std::path::Path>,
    seed: Option<u64>,
    out: Option<PathBuf>,
) -> anyhow::Result<std::process::ExitCode> {
    let m = Mission::load(mission)?;
    let dir = out.unwrap_or_else(|| tandem::runlog::default_run_dir(mission, wall_clock_unix_s()));
    let mut writer = match csv {
        Some(path) => Some(
            csv::Writer::from_path(path)
                .with_context(|| format!("cannot write the CSV file '{}'", path.display()))?,
        ),
        None => None,
    };
    let bar = progress_bar(m.sim.max_duration_s);
    let mut csv_error = None;
    let run = tandem::runlog::sim_to_folder(&m, &SimOptions { seed }, &dir, &mut |row: &Row| {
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
        // stdout stays one JSON object; the folder goes to stderr.
        eprintln!("run folder: {}", dir.display());
    } else {
        println!("{}", summary.human());
        println!("run folder: {}", dir.display());
    }
    Ok(if summary.completed {
        std::process::ExitCode::SUCCESS
    } else {
        std::process::ExitCode::from(1)
    })
}

/// `tandem report RUN_DIR [RUN_DIR]`.
fn report_command(runs: &[PathBuf], json: bool) -> anyhow::Result<std::process::ExitCode> {
    use tandem::runlog;
    match runs {
        [dir] => {
            let plots = tandem::plots::render_run_folder(dir)?;
            let summary = runlog::read_summary(dir)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&summary)?);
            } else {
                println!("{}", runlog::human_summary(&summary));
                for p in plots {
                    println!("plot: {}", p.display());
                }
            }
        }
        [a, b] => {
            anyhow::ensure!(!json, "--json prints one summary: give one run folder");
            let (sa, sb) = (runlog::read_summary(a)?, runlog::read_summary(b)?);
            println!(
                "{}",
                runlog::compare_summaries(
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
) -> anyhow::Result<std::process::ExitCode> {
    use tandem::batch;
    let m = Mission::load(mission)?;
    let dir = out.unwrap_or_else(|| {
        let stem = mission.file_stem().map_or_else(
            || "mission".to_string(),
            |s| s.to_string_lossy().into_owned(),
        );
        PathBuf::from(tandem::runlog::DEFAULT_RUNS_DIR).join(format!(
            "{stem}-batch-{}",
            tandem::runlog::utc_stamp(wall_clock_unix_s())
        ))
    });
    let bar = indicatif::ProgressBar::with_draw_target(
        Some(runs as u64),
        indicatif::ProgressDrawTarget::stderr(),
    );
    if let Ok(style) = indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} runs  {msg}") {
        bar.set_style(style);
    }
    let report = batch::run_batch(
        &m,
        runs,
        seed,
        jobs.unwrap_or_else(batch::default_jobs),
        &|row: &batch::BatchRow| {
            bar.inc(1);
            if !row.completed {
                bar.set_message(format!("seed {} did not complete", row.seed));
            }
        },
    )?;
    bar.finish_and_clear();
    batch::write_batch(&dir, &report)?;
    println!("{}", report.aggregate.table());
    println!("batch folder: {}", dir.display());
    Ok(std::process::ExitCode::SUCCESS)
}
