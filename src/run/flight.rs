//! A flight into its run folder, whatever flies it: `tandem sim` (lockstep,
//! or tandem-sitl over UDP) and `tandem run` (real vehicles) are one call.
//!
//! In: a [`FlightRequest`] (the mission file, what flies it, the signing key
//! file, the folder), a shutdown channel, and a callback for every control
//! step (progress). Out: the run, its folder, and whether the folder could be
//! written to the end ([`Flown`]). The mission file is read, its signing key
//! loaded and the vehicles' connections taken from the request or the
//! mission here, once, for every mode.

use super::folder::{FlightFolder, RunLogError};
use super::lockstep::{self, SimError, SimOptions};
use super::udp::{self, RunError, RunOptions, Shutdown, SitlRunOptions};
use crate::link::connection::{Endpoint, EndpointError};
use crate::mission::signing::{flight_signing, SigningError};
use crate::mission::{Mission, MissionError};
use crate::report::record::{Row, SimRun};
use std::path::{Path, PathBuf};

/// What flies the mission.
#[derive(Debug, Clone)]
pub enum Vehicles {
    /// tandem-sitl in lockstep with the supervisor (no sockets).
    Lockstep(SimOptions),
    /// tandem-sitl in-process, over real UDP sockets.
    Sitl(SitlRunOptions),
    /// Real vehicles (or a firmware SITL) at these connections.
    Real(RealLinks),
}

/// How to reach real vehicles: each connection string overrides the
/// mission's (`ugv.connection`, `uav.connection`, `perception.connection`).
#[derive(Debug, Clone)]
pub struct RealLinks {
    pub ugv: Option<String>,
    pub uav: Option<String>,
    pub perception: Option<String>,
    /// Ground stations (`--gcs`), beside the mission's `[gcs] endpoints`.
    pub gcs: Vec<String>,
    /// Our MAVLink system id.
    pub our_system_id: u8,
    /// How long the vehicles may take to be ready (vehicle s).
    pub startup_timeout_s: f64,
}

/// One flight.
#[derive(Debug, Clone)]
pub struct FlightRequest {
    pub mission_file: PathBuf,
    pub vehicles: Vehicles,
    /// Overrides the mission's `sim.seed`.
    pub seed: Option<u64>,
    /// MAVLink 2 signing key file; overrides the mission's `[signing]` key.
    pub signing_key_file: Option<PathBuf>,
    /// The run folder (it is created).
    pub out: PathBuf,
    /// Also write the steps here.
    pub csv: Option<PathBuf>,
}

/// Why a flight did not fly.
#[derive(Debug, thiserror::Error)]
pub enum FlightError {
    #[error(transparent)]
    Mission(#[from] MissionError),
    #[error(transparent)]
    Signing(#[from] SigningError),
    #[error("--signing-key-file signs real MAVLink frames: lockstep carries decoded messages; drop --lockstep (or the key)")]
    SigningInLockstep,
    #[error("no connection for the {0}: give --{0} or set {0}.connection in the mission")]
    NoConnection(&'static str),
    #[error("{link} connection '{text}': {source}")]
    Connection {
        link: &'static str,
        text: String,
        #[source]
        source: EndpointError,
    },
    #[error(transparent)]
    Folder(#[from] RunLogError),
    #[error(transparent)]
    Sim(#[from] SimError),
    #[error(transparent)]
    Run(#[from] RunError),
}

/// A flight that flew.
#[derive(Debug)]
pub struct Flown {
    pub run: SimRun,
    pub dir: PathBuf,
    /// The folder could not be written to the end (a full disk): the run
    /// is still the run, and this says what is missing.
    pub folder_error: Option<RunLogError>,
}

/// Flies the request's mission into its run folder; `on_row` sees every
/// control step.
pub async fn fly(
    request: &FlightRequest,
    shutdown: Shutdown,
    on_row: &mut (dyn FnMut(&Row) + Send),
) -> Result<Flown, FlightError> {
    let mut mission = Mission::load(&request.mission_file)?;
    if let Some(seed) = request.seed {
        mission.sim.seed = seed;
    }
    let mut folder = FlightFolder::create_with_csv(&request.out, &mission, request.csv.as_deref())?;
    let tlog = Some(folder.tlog_path());
    let mut on_step = |row: &Row| {
        folder.row(row);
        on_row(row);
    };
    let run = match &request.vehicles {
        Vehicles::Lockstep(options) => {
            if request.signing_key_file.is_some() {
                return Err(FlightError::SigningInLockstep);
            }
            if !mission.gcs.endpoints.is_empty() {
                tracing::warn!("lockstep has no sockets: the mission's [gcs] endpoints are not used (its [[sim.operator]] is)");
            }
            let options = SimOptions {
                seed: request.seed.or(options.seed),
                tlog,
                ..options.clone()
            };
            lockstep::run_lockstep(&mission, &options, &mut on_step)?
        }
        Vehicles::Sitl(options) => {
            let mut options = options.clone();
            options.sim.tlog = tlog;
            options.sim.seed = request.seed.or(options.sim.seed);
            options.signing = signing(&mission, request)?;
            options.gcs = gcs_endpoints(&mission, &options.gcs_extra)?;
            udp::fly_on_sitl(&mission, &options, shutdown, &mut on_step)
                .await?
                .0
        }
        Vehicles::Real(links) => {
            let mut options = real_options(&mission, links)?;
            options.tlog = tlog;
            options.signing = signing(&mission, request)?;
            udp::fly(&mission, &options, shutdown, &mut on_step)
                .await?
                .0
        }
    };
    let folder_error = folder.finish(&run).err();
    Ok(Flown {
        run,
        dir: request.out.clone(),
        folder_error,
    })
}

fn signing(
    mission: &Mission,
    request: &FlightRequest,
) -> Result<Option<crate::link::signing::SigningSetup>, FlightError> {
    let s = flight_signing(
        mission,
        &request.mission_file,
        request.signing_key_file.as_deref(),
    )?;
    if let Some(s) = &s {
        tracing::info!("signing with key fingerprint {}", s.key.fingerprint());
    }
    Ok(s)
}

/// The links to real vehicles: the request's connections, else the
/// mission's.
fn real_options(mission: &Mission, links: &RealLinks) -> Result<RunOptions, FlightError> {
    let ugv = endpoint(
        "ugv",
        links.ugv.as_ref().or(mission.ugv.connection.as_ref()),
    )?;
    let uav = endpoint(
        "uav",
        links.uav.as_ref().or(mission.uav.connection.as_ref()),
    )?;
    let mut options = RunOptions::new(ugv, uav);
    options.perception = match links
        .perception
        .as_ref()
        .or(mission.perception.connection.as_ref())
    {
        Some(text) => Some(endpoint("perception", Some(text))?),
        None => None,
    };
    options.supervisor.our_system_id = links.our_system_id;
    options.supervisor.startup_timeout_s = links.startup_timeout_s;
    options.gcs = gcs_endpoints(mission, &links.gcs)?;
    Ok(options)
}

/// The ground stations: the mission's `[gcs] endpoints`, then `extra`
/// (`--gcs`).
fn gcs_endpoints(mission: &Mission, extra: &[String]) -> Result<Vec<Endpoint>, FlightError> {
    mission
        .gcs
        .endpoints
        .iter()
        .chain(extra)
        .map(|text| endpoint("gcs", Some(text)))
        .collect()
}

/// A connection string, parsed.
pub fn endpoint(link: &'static str, text: Option<&String>) -> Result<Endpoint, FlightError> {
    let text = text.ok_or(FlightError::NoConnection(link))?;
    text.parse::<Endpoint>()
        .map_err(|source| FlightError::Connection {
            link,
            text: text.clone(),
            source,
        })
}

/// `runs/<mission-file-stem>-<kind>-<YYYYmmdd-HHMMSS>` (UTC), or without
/// `-<kind>` for a flight, for something started at `unix_time_s`.
pub fn default_dir(mission_file: &Path, kind: Option<&str>, unix_time_s: u64) -> PathBuf {
    let stem = mission_file
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "mission".to_string());
    let stamp = super::folder::utc_stamp(unix_time_s);
    let name = match kind {
        Some(k) => format!("{stem}-{k}-{stamp}"),
        None => format!("{stem}-{stamp}"),
    };
    PathBuf::from(super::folder::DEFAULT_RUNS_DIR).join(name)
}
