//! Mission files: the schema, its validation and the validated [`Mission`].
//!
//! In: the TOML text of a mission file (DESIGN.md section 6; examples in
//! `missions/`). Out: a [`Mission`] whose every value has been checked, with
//! defaults filled in and the path sampled once, or a [`MissionError`] that
//! names the file, the 1-based line and the dotted key and says what to change,
//! e.g. `missions/x.toml: line 12: phases[2].formation: unknown formation
//! 'crusie' (defined: cruise, landing)`.
//!
//! Two stages (STYLE.md habit 7): `raw` mirrors the file (unknown keys are
//! refused, every value keeps its span), `validate` turns it into the types
//! below. Pure: no clocks, no I/O besides [`Mission::load`] reading the file.
//!
//! - [`limits`]: the range of every number a mission key takes, and why (the
//!   table `tandem keys` prints).
//! - [`signing`]: the key the `[signing]` table names, loaded.
//! - [`world`]: the world the mission describes, as tandem-sitl builds it.
//!
//! Conventions: SI units (the key's suffix says which), ENU mission frame,
//! angles in radians or as expression strings (`"pi/2"`; `"psi1 + pi"` only in
//! formations). Array indices in error keys count from 0 (`phases[0]` is the
//! first `[[phases]]` table).
//!
//! Known limitations: the phase-order check follows the UAV's landed/flying
//! state only; it does not check that a timed mission fits the path length of
//! an open path (a `distance_m` longer than what is left of the path simply
//! ends at the path end).

mod error;
pub mod limits;
mod raw;
pub mod signing;
mod validate;
pub mod world;

pub use error::MissionError;

use crate::core::expr::{Expr, ExprError};
use crate::core::frames::wrap_pi;
use crate::core::path::{Path, PathSpec};
use tandem_sitl::physics::motion::Motion;

/// A validated mission.
#[derive(Debug, Clone)]
pub struct Mission {
    pub name: String,
    pub description: String,
    pub ugv: UgvConfig,
    pub uav: UavConfig,
    pub path_spec: PathSpec,
    /// The path built from `path_spec` at load (sampled once).
    pub path: Path,
    pub controller: ControllerConfig,
    /// The `[formations.<name>]` tables, in name order; a phase names one
    /// by its [`FormationId`].
    pub formations: Vec<Formation>,
    /// At least one; their order is possible for the UAV (see [`PhaseKind`]).
    pub phases: Vec<Phase>,
    pub avoidance: AvoidanceConfig,
    pub world: WorldConfig,
    pub sim: SimConfig,
    pub failsafe: FailsafeConfig,
    pub perception: PerceptionConfig,
    /// MAVLink 2 signing of the vehicles' links; `None`: unsigned.
    pub signing: Option<MissionSigning>,
    /// The offset between the two vehicles' position sources (`[relative]`).
    pub relative: RelativeConfig,
    /// The operator's ground stations (`[gcs]`).
    pub gcs: GcsConfig,
    /// The TOML text as loaded (a run folder keeps it).
    pub source: String,
}

/// A planar pose in the ENU mission frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose2 {
    pub x_m: f64,
    pub y_m: f64,
    /// Counter-clockwise from east, wrapped to (−π, π].
    pub yaw_rad: f64,
}

/// The ground rover.
#[derive(Debug, Clone, PartialEq)]
pub struct UgvConfig {
    /// MAVLink connection string (`udpin:0.0.0.0:14550`, `serial:/dev/ttyUSB0:57600`, …);
    /// `None` when the mission is only simulated.
    pub connection: Option<String>,
    /// MAVLink system id, 1..=255, default [`DEFAULT_UGV_SYSTEM_ID`].
    pub system_id: u8,
    /// Distance a from the wheel axle centre to the control point h1, m, > 0 (2.4).
    pub control_point_m: f64,
    /// Top forward speed, m/s, > 0 (Pioneer 3-DX: 0.75).
    pub max_speed_mps: f64,
    /// Top turn rate, rad/s, > 0.
    pub max_turn_rate_radps: f64,
    /// Radius of a circle holding the rover's body, m, > 0.
    pub body_radius_m: f64,
    /// Start pose of the axle midpoint (what the autopilot reports). Default:
    /// the path start, heading along the path.
    pub start: Pose2,
    /// Range of the obstacle sensor, m, > 0 and ≥ `avoidance.r_det_m` when
    /// avoidance is on.
    pub sensor_range_m: f64,
}

/// Where the UAV is when the mission starts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum UavStart {
    /// Landed on the UGV's platform.
    Platform,
    /// At a point of the mission frame, m; flying when `z_m` >
    /// [`FLYING_ABOVE_M`], otherwise on the ground beside the UGV.
    At { x_m: f64, y_m: f64, z_m: f64 },
}

impl UavStart {
    /// True when the UAV starts in the air.
    pub fn is_flying(&self) -> bool {
        matches!(self, UavStart::At { z_m, .. } if *z_m > FLYING_ABOVE_M)
    }
}

/// The multicopter.
#[derive(Debug, Clone, PartialEq)]
pub struct UavConfig {
    /// MAVLink connection string; `None` when only simulated.
    pub connection: Option<String>,
    /// MAVLink system id, 1..=255, default [`DEFAULT_UAV_SYSTEM_ID`].
    pub system_id: u8,
    /// Dynamic model K1..K8 of (2.8), all > 0; default Table 1 (Bebop 2).
    pub model_k: [f64; 8],
    /// Top horizontal speed, m/s, > 0.
    pub max_speed_mps: f64,
    /// Top vertical speed, m/s, > 0.
    pub max_climb_mps: f64,
    /// Top yaw rate, rad/s, > 0.
    pub max_yaw_rate_radps: f64,
    /// Take-off height above the platform, m, > 0.
    pub takeoff_altitude_m: f64,
    /// Descent speed of the final landing, m/s, > 0.
    pub land_descent_mps: f64,
    pub start: UavStart,
    /// What the UAV is sent: `"trajectory"` (position + velocity +
    /// acceleration targets its autopilot tracks, the default: no model
    /// needed) or `"velocity"` (the thesis compensator 2.36 on `model_k`).
    pub command: crate::core::control::UavCommandMode,
    /// Bound of the acceleration feed-forward of a trajectory target, m/s², > 0.
    pub max_accel_mps2: f64,
    /// A trajectory target leads the measured UGV by this long, s, ≥ 0
    /// (telemetry age and link delay).
    pub trajectory_lead_s: f64,
    /// A trajectory target also leads by the UAV's measured horizontal lag
    /// behind it, integrated at this rate, 1/s, ≥ 0 (0: off): for landings
    /// at road speed, where latency and the autopilot's response leave a
    /// lag proportional to the speed.
    pub lag_correction_per_s: f64,
}

/// Which partial task the null-space controller serves first.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Priority {
    /// No hierarchy: ẋr = J⁻¹ q̇r (2.25).
    None,
    /// The formation shape first (2.43).
    Shape,
    /// The virtual robot's position first (2.42).
    Position,
}

/// How the shape task is expressed near β = ±π/2, where α is singular.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Singularity {
    /// As the thesis: the spherical shape error everywhere (α is chased even
    /// straight above the UGV, thesis 4.1.2).
    Thesis,
    /// Within `singular_band_rad` of the pole, control the UAV's Cartesian
    /// offset from h1 instead.
    Cartesian,
}

/// The formation controller (thesis chapter 2, gains 4.4).
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerConfig {
    /// Control period, s, in (0, [`MAX_PERIOD_S`]]; thesis 0.1.
    pub period_s: f64,
    /// Desired speed Vd, or Vmax with speed reduction, m/s, in (0, ugv.max_speed_mps].
    pub vmax_mps: f64,
    /// Slow down in sharp curves (2.37).
    pub speed_reduction: bool,
    /// |ω1| above which the reduction applies, rad/s, > 0 (2.37: 0.5).
    pub speed_reduction_threshold_radps: f64,
    /// Lc of (2.37), ≥ 0.
    pub lc: f64,
    /// Corridor half-width e_c, m, > 0: outside it Ve = 0 (2.21).
    pub corridor_m: f64,
    /// L1 of (2.22) for (xf, yf, zf, ρ, α, β), all > 0.
    pub l1: [f64; 6],
    /// L2 of (2.22), all > 0.
    pub l2: [f64; 6],
    /// L3, L4 of the UAV heading law (2.34), > 0.
    pub l3: f64,
    pub l4: f64,
    /// Ld of the UAV dynamic compensator (2.36) for (x, y, z, ψ), all > 0.
    pub ld: [f64; 4],
    pub priority: Priority,
    pub singularity: Singularity,
    /// Half-width of the band around β = ±π/2 handled by `singularity`, rad, in (0, π/2).
    pub singular_band_rad: f64,
    /// Saturation of the Cartesian offset law used in the band (x, y, z),
    /// m/s, all > 0 (the L1 of that law).
    pub cartesian_gains: [f64; 3],
    /// Slope of the Cartesian offset law inside its tanh (x, y, z), 1/m, all
    /// positive (the L2 of that law): near zero error the UAV corrects at
    /// `cartesian_gains · cartesian_l2` m/s per metre.
    pub cartesian_l2: [f64; 3],
    /// The UAV must be within this of the landing formation before the
    /// descent starts, m, > 0.
    pub landing_tolerance_m: f64,
    /// ... and stay within it this long, s, ≥ 0.
    pub landing_settle_s: f64,
}

/// One `[formations.<name>]` table.
#[derive(Debug, Clone)]
pub struct Formation {
    /// Its name in the file.
    pub name: String,
    pub spec: FormationSpec,
}

/// The formation a phase flies, resolved from its name when the mission is
/// validated: the index into [`Mission::formations`] is what the executor
/// reads ([`Mission::formation`], no lookup by name), the name is what
/// people read. Only validation makes one, so it always names a formation
/// of the mission it came from.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct FormationId {
    index: usize,
    name: String,
}

impl FormationId {
    /// The formation's name in the file.
    pub fn name(&self) -> &str {
        &self.name
    }
}

/// A formation shape (the virtual structure's ρ, α, β, 2.14–2.19).
#[derive(Debug, Clone)]
pub struct FormationSpec {
    /// Distance UGV control point → UAV, m, > 0.
    pub rho_m: f64,
    /// Azimuth of the UAV seen from h1 (ENU, rad).
    pub alpha: Angle,
    /// Elevation of the UAV seen from h1, rad, in (0, π/2].
    pub beta: Angle,
}

/// A formation angle: fixed, or an expression of the UGV heading ψ1.
#[derive(Debug, Clone)]
pub enum Angle {
    /// Radians.
    Fixed(f64),
    /// An expression in `psi1` (and `pi`), e.g. `psi1 + pi` (4.3). Boxed:
    /// a parsed expression is about 20 kB, a fixed angle 8 bytes.
    OfUgvHeading(Box<Expr>),
}

impl Angle {
    /// The angle for a UGV heading `psi1_rad`, in radians. The expression sees
    /// ψ1 wrapped to (−π, π]; load checked it is finite over that range, so
    /// an evaluation failure can only come from a singular point between the
    /// checked samples: the angle is then taken just beside it.
    pub fn at(&self, psi1_rad: f64) -> f64 {
        match self {
            Angle::Fixed(v) => *v,
            Angle::OfUgvHeading(expr) => {
                let psi1 = wrap_pi(psi1_rad);
                expr.eval(&[psi1])
                    .or_else(|_| expr.eval(&[psi1 + ANGLE_NUDGE_RAD]))
                    .unwrap_or(0.0)
            }
        }
    }

    /// Like [`Angle::at`] but reports an evaluation failure.
    pub fn try_at(&self, psi1_rad: f64) -> Result<f64, ExprError> {
        match self {
            Angle::Fixed(v) => Ok(*v),
            Angle::OfUgvHeading(expr) => expr.eval(&[wrap_pi(psi1_rad)]),
        }
    }

    /// True when the angle depends on ψ1.
    pub fn depends_on_heading(&self) -> bool {
        matches!(self, Angle::OfUgvHeading(_))
    }
}

/// What the UGV does during a take-off or landing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UgvMotion {
    /// Stands still (thesis "pouso estático").
    Stopped,
    /// Keeps following the path (thesis "pouso em movimento").
    Moving,
}

/// When a phase ends.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Until {
    /// After this long, s, > 0.
    Duration { s: f64 },
    /// After the virtual robot has travelled this far along the path, m, > 0.
    Distance { m: f64 },
    /// After this many laps of a closed path, > 0.
    Laps { n: f64 },
    /// At the end of an open path.
    PathEnd,
}

/// What a phase does. The UAV's state must allow it: take-off needs the UAV
/// landed; navigate and land need it flying; ride needs it on the platform;
/// hold works either way.
#[derive(Debug, Clone, PartialEq)]
pub enum PhaseKind {
    /// Lift off, then fly `formation`.
    TakeOff {
        ugv: UgvMotion,
        formation: FormationId,
    },
    /// Follow the path flying `formation`.
    Navigate {
        formation: FormationId,
        until: Until,
    },
    /// Align with the landing `formation`, then descend onto the platform.
    Land {
        ugv: UgvMotion,
        formation: FormationId,
    },
    /// UAV landed on the UGV, UGV follows the path.
    Ride { until: Until },
    /// UGV stopped, UAV (if flying) holds the formation; `Until::Duration` only.
    Hold { until: Until },
}

/// Which kind a phase is, without its settings (for logs, rows and plots).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PhaseTag {
    #[serde(rename = "takeoff")]
    TakeOff,
    Navigate,
    Land,
    Ride,
    Hold,
}

impl PhaseTag {
    pub const ALL: [PhaseTag; 5] = [
        PhaseTag::TakeOff,
        PhaseTag::Navigate,
        PhaseTag::Land,
        PhaseTag::Ride,
        PhaseTag::Hold,
    ];

    /// The mission file's name of the kind.
    pub fn name(self) -> &'static str {
        match self {
            PhaseTag::TakeOff => "takeoff",
            PhaseTag::Navigate => "navigate",
            PhaseTag::Land => "land",
            PhaseTag::Ride => "ride",
            PhaseTag::Hold => "hold",
        }
    }
}

impl std::fmt::Display for PhaseTag {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A phase kind written as the mission file (and a run's `steps.csv`)
/// writes it, for readers of text files; the text is read nowhere else.
impl std::str::FromStr for PhaseTag {
    type Err = UnknownPhaseTag;

    fn from_str(text: &str) -> Result<PhaseTag, UnknownPhaseTag> {
        PhaseTag::ALL
            .into_iter()
            .find(|t| t.name() == text)
            .ok_or_else(|| UnknownPhaseTag(text.to_string()))
    }
}

/// Text that names no phase kind.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("'{0}' is not a phase kind: takeoff, navigate, land, ride or hold")]
pub struct UnknownPhaseTag(pub String);

impl PhaseKind {
    pub fn tag(&self) -> PhaseTag {
        match self {
            PhaseKind::TakeOff { .. } => PhaseTag::TakeOff,
            PhaseKind::Navigate { .. } => PhaseTag::Navigate,
            PhaseKind::Land { .. } => PhaseTag::Land,
            PhaseKind::Ride { .. } => PhaseTag::Ride,
            PhaseKind::Hold { .. } => PhaseTag::Hold,
        }
    }

    /// The mission file's name of the kind.
    pub fn name(&self) -> &'static str {
        self.tag().name()
    }
}

/// As the mission file says it: `stopped`, `moving`.
impl std::fmt::Display for UgvMotion {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            UgvMotion::Stopped => "stopped",
            UgvMotion::Moving => "moving",
        })
    }
}

/// As the end condition's key says it: `for 60 s`, `for 25 m`,
/// `for 2 laps`, `until the path end`.
impl std::fmt::Display for Until {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Until::Duration { s } => write!(f, "for {s} s"),
            Until::Distance { m } => write!(f, "for {m} m"),
            Until::Laps { n } if *n == 1.0 => f.write_str("for 1 lap"),
            Until::Laps { n } => write!(f, "for {n} laps"),
            Until::PathEnd => f.write_str("until the path end"),
        }
    }
}

/// A phase as the mission file's keys say it, for people (`tandem check`):
/// `takeoff, UGV stopped, formation "cruise"`; `navigate for 60 s,
/// formation "cruise"`; `land on the moving UGV (formation "landing")`;
/// `ride for 10 s`; `hold for 5 s`.
impl std::fmt::Display for PhaseKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let kind = self.name();
        match self {
            PhaseKind::TakeOff { ugv, formation } => {
                write!(f, "{kind}, UGV {ugv}, formation \"{}\"", formation.name())
            }
            PhaseKind::Navigate { formation, until } => {
                write!(f, "{kind} {until}, formation \"{}\"", formation.name())
            }
            PhaseKind::Land { ugv, formation } => write!(
                f,
                "{kind} on the {ugv} UGV (formation \"{}\")",
                formation.name()
            ),
            PhaseKind::Ride { until } | PhaseKind::Hold { until } => write!(f, "{kind} {until}"),
        }
    }
}

/// One phase of the mission.
#[derive(Debug, Clone, PartialEq)]
pub struct Phase {
    pub kind: PhaseKind,
    /// 1-based line of the `[[phases]]` table in the file.
    pub line: usize,
}

/// A circular obstacle in the mission frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Obstacle {
    pub x_m: f64,
    pub y_m: f64,
    /// Radius of the obstacle's body, m, > 0.
    pub radius_m: f64,
    /// Its own avoidance radius, m, in (radius + ugv.body_radius, r_det);
    /// `None`: `avoidance.r_avd_m`.
    pub r_avd_m: Option<f64>,
    /// Mission time at which it is put down, s, ≥ 0 (0: there from the
    /// start). World obstacles only (`appears_after_s`).
    pub appears_after_s: f64,
    /// Mission time at which it is taken away, s, > `appears_after_s`;
    /// `None`: it stays (`disappears_after_s`). The planner keeps an obstacle
    /// it has detected after it is gone.
    pub disappears_after_s: Option<f64>,
    /// How it moves (`motion` and the keys of its kind, read by
    /// tandem-sitl's reader); (x_m, y_m) is then its start point. The
    /// simulated world's, never the controller's: it is kept as the world
    /// runs it. World obstacles only (a known obstacle is a fixed map,
    /// [`Motion::default`]: it stands).
    pub motion: Motion,
}

impl Obstacle {
    /// Whether it stands at mission time `t_s`.
    pub fn present_at(&self, t_s: f64) -> bool {
        t_s >= self.appears_after_s && self.disappears_after_s.is_none_or(|end_s| t_s < end_s)
    }
}

/// Obstacle avoidance (thesis chapter 3).
#[derive(Debug, Clone, PartialEq)]
pub struct AvoidanceConfig {
    pub enabled: bool,
    /// Detection radius around the virtual robot, m, > r_avd (thesis 1.2).
    pub r_det_m: f64,
    /// Default avoidance radius, m, in (0, r_det) (thesis 0.8).
    pub r_avd_m: f64,
    /// Obstacles known before the start (a map), avoided from the start.
    pub known_obstacles: Vec<Obstacle>,
    /// How moving obstacles are planned against in time
    /// (`moving`, `moving_horizon_s`, `moving_margin_m`).
    pub moving: crate::avoid::moving::MovingParams,
    /// Longest wait for a moving obstacle before the mission ends stopped, s.
    pub max_wait_s: f64,
    /// How a cluster of overlapping avoidance circles is gone round:
    /// `"circles"` (default, the thesis chain 3.15) or `"ellipse"` (one
    /// enclosing ellipse per cluster).
    pub cluster: crate::avoid::planner::ClusterModel,
}

/// The landing platform on the UGV.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlatformConfig {
    /// Top of the platform above the ground, m, ≥ 0 (0: on the ground, as
    /// when two separate SITLs stand in for the pair).
    pub height_m: f64,
    /// Radius of the landing surface, m, > 0.
    pub radius_m: f64,
    /// Platform centre ahead of the axle midpoint, m (negative: behind).
    pub offset_forward_m: f64,
}

/// Simulated measurement noise (standard deviations, ≥ 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NoiseConfig {
    pub position_sigma_m: f64,
    pub yaw_sigma_rad: f64,
}

/// The simulated world.
#[derive(Debug, Clone, PartialEq)]
pub struct WorldConfig {
    /// Obstacles that exist (the controller discovers them through the sensor).
    pub obstacles: Vec<Obstacle>,
    pub platform: PlatformConfig,
    pub noise: NoiseConfig,
    /// How the simulated copter flies (`[world.uav]`): tandem-sitl's own
    /// keys (`dynamics = "arducopter" | "bebop"`, `model_k`, the model's
    /// parameters), checked by tandem-sitl when the mission loads. `None`:
    /// the ArduCopter-like default.
    pub uav_model: Option<toml::Table>,
    /// How the simulated rover drives (`[world.ugv]`: `profile = "pioneer"
    /// | "car"` and its dynamics), tandem-sitl's keys, checked at load.
    /// `None`: the rover drives at the `[ugv]` limits as a Pioneer 3-DX.
    pub ugv_model: Option<toml::Table>,
    /// Each simulated vehicle's GPS error (`[world.gps.ugv]`,
    /// `[world.gps.uav]`: bias, walk, white noise, preset), tandem-sitl's
    /// keys, checked at load. `None`: exact positions.
    pub gps: Option<toml::Table>,
    /// The simulated UAV's landing-target camera (`[world.landing_target]`),
    /// tandem-sitl's keys, checked at load. `None`: no camera.
    pub landing_target: Option<toml::Table>,
    /// `[world.uav_battery]`: the simulated UAV's battery (tandem-sitl's
    /// keys, checked at load); `None`: a pack that never runs down.
    pub uav_battery: Option<toml::Table>,
}

impl WorldConfig {
    /// Whether the simulated copter flies the thesis Bebop model.
    pub fn uav_is_bebop(&self) -> bool {
        self.uav_model
            .as_ref()
            .and_then(|t| t.get("dynamics"))
            .and_then(|d| d.as_str())
            == Some("bebop")
    }
}

/// Simulation settings.
#[derive(Debug, Clone, PartialEq)]
pub struct SimConfig {
    /// Random seed (noise), ≥ 0.
    pub seed: u64,
    /// The simulated links' delay each way (ms, ≥ 0) and the fraction of
    /// datagrams lost each way ([0, 1)): a telemetry radio. `tandem sim
    /// --latency-ms / --loss` override them.
    pub latency_ms: f64,
    pub loss: f64,
    /// What a simulated operator does during the mission, in time order
    /// (`[[sim.operator]]`): lockstep and `tandem sim` play it.
    pub operator: Vec<OperatorAction>,
}

/// The operator's ground stations (`[gcs]`; `tandem run --gcs` adds more).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct GcsConfig {
    /// Connection strings, each a ground station that is forwarded both
    /// vehicles' frames and shown tandem's own.
    pub endpoints: Vec<String>,
}

/// One action of a simulated operator (`[[sim.operator]]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OperatorAction {
    /// Mission time, s, ≥ 0.
    pub at_s: f64,
    pub what: OperatorDoes,
}

/// What a simulated operator does: a command to tandem from a ground
/// station, or a mode switch of one vehicle (QGroundControl's mode menu, an
/// RC switch).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OperatorDoes {
    /// `pause`, `continue`, `recall`, `land`: a COMMAND_LONG to tandem.
    Command(crate::link::codec::OperatorCommand),
    /// `ugv_hold`, `ugv_guided`: the UGV's mode.
    UgvMode(crate::link::codec::RoverMode),
    /// `uav_rtl`, `uav_guided`: the UAV's mode.
    UavMode(crate::link::codec::CopterMode),
    /// `ugv_setpoint`: a speed setpoint to the UGV (a second pilot).
    UgvSetpoint,
}

/// The `do = "..."` spellings of [`OperatorDoes`].
pub const OPERATOR_ACTIONS: &[(&str, OperatorDoes)] = {
    use crate::link::codec::{CopterMode, OperatorCommand as C, RoverMode};
    &[
        ("pause", OperatorDoes::Command(C::Pause)),
        ("continue", OperatorDoes::Command(C::Continue)),
        ("recall", OperatorDoes::Command(C::Recall)),
        ("land", OperatorDoes::Command(C::Land)),
        ("ugv_hold", OperatorDoes::UgvMode(RoverMode::Hold)),
        ("ugv_guided", OperatorDoes::UgvMode(RoverMode::Guided)),
        ("uav_rtl", OperatorDoes::UavMode(CopterMode::Rtl)),
        ("uav_guided", OperatorDoes::UavMode(CopterMode::Guided)),
        ("ugv_setpoint", OperatorDoes::UgvSetpoint),
    ]
};

/// What a user interrupt (Ctrl-C) does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InterruptAction {
    /// Land the UAV where it is over the platform's formation.
    Land,
    /// Stop the UGV and hold the UAV in formation.
    Hold,
}

/// How tandem estimates the offset between the UAV's and the UGV's position
/// sources (two GPS receivers disagree by metres; see [`crate::core::relative`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum OffsetEstimation {
    /// The reports are taken as they are (motion capture, RTK on both).
    None,
    /// Measured before the flight, with the UAV on the platform; it drifts
    /// unseen in flight.
    Preflight,
    /// Before the flight and from every landing-target sighting
    /// (LANDING_TARGET); the descent needs the offset certain below
    /// `safe_height_m`.
    Target,
}

/// `[relative]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RelativeConfig {
    pub estimate: OffsetEstimation,
    /// The estimator's model (prior, drift, measurement noise).
    pub model: crate::core::relative::OffsetModel,
    /// The pre-flight check accepts the UAV's report this far from the
    /// platform centre (m); with an estimate, what lies beyond the platform
    /// is taken as the offset between the sources.
    pub max_preflight_offset_m: f64,
    /// With `estimate = "target"`: below this height above the platform's
    /// top the descent goes on only with the offset certain (m).
    pub safe_height_m: f64,
    /// Certain: a horizontal σ within this (m) ...
    pub landing_sigma_m: f64,
    /// ... and the target seen within this (s).
    pub target_lost_s: f64,
    /// Uncertain this long in the descent: climb back to the landing
    /// formation and align again (s).
    pub search_s: f64,
    /// Both vehicles' positions are smoothed with their velocities over
    /// this time (s; 0: as reported): GPS positions jitter every epoch,
    /// velocities hardly.
    pub smoothing_s: f64,
}

impl RelativeConfig {
    /// Whether tandem estimates the offset at all (takes it off the reports).
    pub fn estimates(&self) -> bool {
        self.estimate != OffsetEstimation::None
    }

    /// Whether landing-target sightings are used, and guard the descent.
    pub fn uses_target(&self) -> bool {
        self.estimate == OffsetEstimation::Target
    }
}

pub const DEFAULT_SAFE_HEIGHT_M: f64 = 0.4;
pub const DEFAULT_LANDING_SIGMA_M: f64 = 0.05;
pub const DEFAULT_TARGET_LOST_S: f64 = 0.5;
pub const DEFAULT_SEARCH_S: f64 = 5.0;
/// With an estimate, the pre-flight check accepts this much disagreement
/// between the two sources (m): two GPS receivers disagree by a metre or
/// two. A UAV truly this close beside the platform cannot be told from a
/// disagreement by GPS alone: the operator puts it on the platform.
pub const DEFAULT_MAX_PREFLIGHT_OFFSET_M: f64 = 2.5;
/// Without an estimate, the pre-flight check accepts the platform radius
/// plus this much (m): the GPS and EKF noise of two vehicles at rest.
pub const PREFLIGHT_PLATFORM_SLACK_M: f64 = 0.5;

/// Failsafes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FailsafeConfig {
    /// The mission's time limit, in the field as in simulation: past it the
    /// mission fails, the UGV stops and the UAV lands, s, > 0
    /// (`max_mission_s`; default [`DEFAULT_MAX_MISSION_S`]).
    pub max_mission_s: f64,
    /// Telemetry older than this is stale: stop / hold, s, > 0.
    pub telemetry_timeout_s: f64,
    /// After holding this long without telemetry recovering, land, s, ≥ 0.
    pub hold_then_land_s: f64,
    pub on_interrupt: InterruptAction,
    /// With avoidance on, a perception source silent this long is stale:
    /// the formation stops and holds as for stale telemetry, s, > 0.
    pub perception_timeout_s: f64,
    /// The UAV's battery (%) at or below which it is recalled to the UGV
    /// (`uav_battery_return_pct`; default [`DEFAULT_UAV_BATTERY_RETURN_PCT`]).
    pub uav_battery_return_pct: f64,
    /// … at or below which it lands at once (`uav_battery_land_pct`; default
    /// [`DEFAULT_UAV_BATTERY_LAND_PCT`]), below the return level.
    pub uav_battery_land_pct: f64,
    /// While the UAV flies its home follows the UGV (MAV_CMD_DO_SET_HOME),
    /// so the copter's own RTL goes to the UGV (`uav_home_follows_ugv`,
    /// default true).
    pub uav_home_follows_ugv: bool,
}

/// Default [`FailsafeConfig::uav_battery_return_pct`].
pub const DEFAULT_UAV_BATTERY_RETURN_PCT: f64 = 30.0;
/// Default [`FailsafeConfig::uav_battery_land_pct`].
pub const DEFAULT_UAV_BATTERY_LAND_PCT: f64 = 15.0;

/// Where obstacle reports come from (`[perception]`). Reports from the UGV's
/// own system id (a companion computer on the UGV shares it) are always
/// used, on whichever link carries them.
#[derive(Debug, Clone, PartialEq)]
pub struct PerceptionConfig {
    /// A connection of its own for the perception source (`tandem run
    /// --perception` overrides it); `None`: the vehicles' links only.
    pub connection: Option<String>,
    /// Reports from this system id are used too (a perception node with an
    /// id of its own); body-frame reports are relative to the UGV.
    pub system_id: Option<u8>,
    /// OBSTACLE_DISTANCE (range sectors) sees surfaces: an obstacle's centre
    /// is taken this far beyond its nearest return, m, > 0
    /// (`obstacle_radius_m`; default [`DEFAULT_SECTOR_OBSTACLE_RADIUS_M`]).
    pub obstacle_radius_m: f64,
    /// The mission needs a live perception source (its HEARTBEAT or its
    /// reports) to start and to go on; default: when avoidance is on. Set it
    /// false for a source that sends nothing while it sees nothing.
    pub required: bool,
}

/// `[signing]`: MAVLink 2 signing of the vehicles' links. The mission names
/// where the key is (`key_file` or `key_env`), never the key; it is read
/// when a flight starts or `tandem check` runs (`link::signing`).
#[derive(Debug, Clone, PartialEq)]
pub struct MissionSigning {
    /// `key_file` (relative to the mission file's folder) or `key_env`.
    pub key: crate::link::signing::KeySource,
    /// Refuse unsigned and wrongly signed frames from the vehicles
    /// (`require_signed`, default true); tandem signs what it sends either way.
    pub require_signed: bool,
    /// 1-based line of `key_file` / `key_env`.
    pub line: usize,
}

impl MissionSigning {
    /// The dotted key that says where the key is.
    pub fn key_name(&self) -> &'static str {
        match self.key {
            crate::link::signing::KeySource::File(_) => "signing.key_file",
            crate::link::signing::KeySource::Env(_) => "signing.key_env",
        }
    }
}

/// The typical radius of what a range ring sees (m): a person, a post, a cone.
pub const DEFAULT_SECTOR_OBSTACLE_RADIUS_M: f64 = 0.25;

/// Default UGV system id (ArduPilot's default SYSID_THISMAV).
pub const DEFAULT_UGV_SYSTEM_ID: u8 = 1;
/// Default UAV system id: distinct from the UGV's so one link can carry both.
pub const DEFAULT_UAV_SYSTEM_ID: u8 = 2;
/// UGV control point ahead of the axle, m (thesis, Pioneer 3-DX: a = 0.15).
pub const DEFAULT_CONTROL_POINT_M: f64 = 0.15;
/// Pioneer 3-DX top speed, m/s (thesis 4.1.1).
pub const DEFAULT_UGV_MAX_SPEED_MPS: f64 = 0.75;
/// Longest wait for a moving obstacle, s (`avoidance.max_wait_s`).
pub const DEFAULT_MAX_WAIT_S: f64 = 60.0;
pub const DEFAULT_UGV_MAX_TURN_RATE_RADPS: f64 = 1.75;
pub const DEFAULT_UGV_BODY_RADIUS_M: f64 = 0.25;
pub const DEFAULT_SENSOR_RANGE_M: f64 = 2.0;
/// Bebop 2 model identified in thesis Table 1 (K1..K8 of 2.8).
pub const DEFAULT_MODEL_K: [f64; 8] = [
    0.8417, 0.18227, 0.8354, 0.17095, 3.966, 4.001, 9.8524, 4.7295,
];
pub const DEFAULT_UAV_MAX_SPEED_MPS: f64 = 2.0;
pub const DEFAULT_UAV_MAX_CLIMB_MPS: f64 = 1.0;
pub const DEFAULT_UAV_MAX_YAW_RATE_RADPS: f64 = 1.75;
pub const DEFAULT_TAKEOFF_ALTITUDE_M: f64 = 1.0;
pub const DEFAULT_LAND_DESCENT_MPS: f64 = 0.3;
/// Acceleration feed-forward bound, m/s² (ArduCopter's WPNAV_ACCEL default
/// is 2.5 m/s²; the formation asks far less on the thesis paths).
pub const DEFAULT_UAV_MAX_ACCEL_MPS2: f64 = 3.0;
pub const DEFAULT_TRAJECTORY_LEAD_S: f64 = 0.0;
/// A UAV starting higher than this is flying (below: on the ground).
pub const FLYING_ABOVE_M: f64 = 0.05;
/// Thesis control period, s (chapter 4: 100 ms).
pub const DEFAULT_PERIOD_S: f64 = 0.1;
/// Slower than this and the setpoint stream is too coarse for the vehicles'
/// velocity loops (both firmwares expect ≥ 10 Hz; 2 Hz is the floor here).
pub const MAX_PERIOD_S: f64 = 0.5;
/// |ω1| threshold of the speed reduction (2.37), rad/s.
pub const DEFAULT_SPEED_REDUCTION_THRESHOLD_RADPS: f64 = 0.5;
/// Lc of (2.37) (thesis 4.4: 1).
pub const DEFAULT_LC: f64 = 1.0;
pub const DEFAULT_CORRIDOR_M: f64 = 0.15;
/// Thesis gains (4.4).
pub const DEFAULT_L1: [f64; 6] = [1.2, 1.2, 1.0, 3.0, 1.5, 1.5];
pub const DEFAULT_L2: [f64; 6] = [1.0; 6];
pub const DEFAULT_L3: f64 = 1.0;
pub const DEFAULT_L4: f64 = 1.0;
pub const DEFAULT_LD: [f64; 4] = [2.0, 2.0, 1.8, 5.0];
pub const DEFAULT_SINGULAR_BAND_RAD: f64 = 0.35;
pub const DEFAULT_CARTESIAN_GAINS: [f64; 3] = [1.5, 1.5, 1.5];
/// Default slope of the Cartesian law: with the default saturation, 3 m/s per
/// metre of UAV offset error — twice the thesis' β gain at ρ = 1, which keeps
/// the UAV within 8 cm of its formation at Vmax 0.65 while the velocity loop
/// (Ld = 2 rad/s) keeps about 40° of phase margin.
pub const DEFAULT_CARTESIAN_L2: [f64; 3] = [2.0, 2.0, 2.0];
pub const DEFAULT_LANDING_TOLERANCE_M: f64 = 0.05;
pub const DEFAULT_LANDING_SETTLE_S: f64 = 1.0;
/// Thesis chapter 3 test values.
pub const DEFAULT_R_DET_M: f64 = 1.2;
pub const DEFAULT_R_AVD_M: f64 = 0.8;
pub const DEFAULT_PLATFORM_HEIGHT_M: f64 = 0.3;
pub const DEFAULT_PLATFORM_RADIUS_M: f64 = 0.25;
pub const DEFAULT_SEED: u64 = 1;
pub const DEFAULT_MAX_MISSION_S: f64 = 600.0;
pub const DEFAULT_TELEMETRY_TIMEOUT_S: f64 = 0.5;
pub const DEFAULT_HOLD_THEN_LAND_S: f64 = 5.0;
/// A perception source reports at 10 Hz or more, and heartbeats at 1 Hz.
pub const DEFAULT_PERCEPTION_TIMEOUT_S: f64 = 1.5;
/// Step beside a singular point of a heading-dependent angle, rad.
const ANGLE_NUDGE_RAD: f64 = 1e-6;

impl Mission {
    /// Parses and validates a mission from its TOML text.
    pub fn from_toml_str(text: &str) -> Result<Mission, MissionError> {
        validate::mission_from_str(text)
    }

    /// Reads, parses and validates a mission file; errors name the file.
    pub fn load(path: &std::path::Path) -> Result<Mission, MissionError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| MissionError::Io {
            file: file.clone(),
            source,
        })?;
        Mission::from_toml_str(&text).map_err(|e| e.in_file(&file))
    }

    /// The formation a phase flies.
    pub fn formation(&self, id: &FormationId) -> &FormationSpec {
        &self.formations[id.index].spec
    }

    /// The id of the formation called `name`, if the mission defines one
    /// (validation resolves the phases' names with it; nothing looks a
    /// formation up by name once the mission is loaded).
    pub fn formation_id(&self, name: &str) -> Option<FormationId> {
        formation_id(&self.formations, name)
    }
}

/// The id of the formation called `name` among `formations`.
fn formation_id(formations: &[Formation], name: &str) -> Option<FormationId> {
    formations
        .iter()
        .position(|f| f.name == name)
        .map(|index| FormationId {
            index,
            name: name.to_string(),
        })
}

#[cfg(test)]
mod tests;
