//! The run summary (DESIGN.md section 7): the contract that tests and tools
//! read, accumulated step by step from what the controller observed.
//!
//! In: each step's observation and decision, plus touchdowns and obstacle
//! clearances. Out: a [`RunSummary`] (serialised as JSON by `tandem sim --json`).
//! Pure.
//!
//! Definitions (where DESIGN.md leaves room):
//! - `path_error_*`: distance ñ from the virtual robot to the path being
//!   followed (mission path or avoidance arc), every step from the first entry
//!   into the corridor on.
//! - `uav_formation_error_*`: |h2 − desired h2| in navigate phases while the
//!   UAV flies, excluding 5 s after each take-off.
//! - `ugv_mean_speed_mps`: the mean of the UGV's measured |speed| over the
//!   steps of navigate phases (where the formation travels).
//! - `landings`: one per touchdown of the UAV; `offset_m` is the horizontal
//!   distance from the UAV to the platform centre at touchdown and
//!   `on_platform` says whether that is within the platform radius.
//! - `min_obstacle_clearance_m`: UGV body to obstacle body (null without
//!   obstacles); `collisions`: how many times the bodies started to overlap.
//!
//! A figure computed over samples (the rms and max errors, the mean speed)
//! is a [`Figure`]: over no sample it is none, `null` in the JSON, and it
//! meets no bound. DESIGN.md section 7 says that a figure that is not
//! finite is a failed run; a figure that was never measured is not a
//! small one: a run that never navigated must not pass `rms <= 0.02`.

use crate::core::control::LandedState;
use crate::executor::{Observation, Outcome, Step};
use crate::mission::PhaseTag;
use crate::supervisor::events::Event;
use serde::Serialize;

/// A figure computed over samples (an rms, a maximum, a mean): its value,
/// or none when there was no sample to compute it from.
///
/// It serialises as the number or as `null`, prints as the number or
/// `none`, and offers no order: a bound is checked with [`Figure::at_most`]
/// or [`Figure::at_least`], which a missing figure never meets (an
/// `Option<f64>` would not do: `None <= Some(x)` is true in Rust).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Figure(Option<f64>);

impl Figure {
    /// Nothing was measured.
    pub const NONE: Figure = Figure(None);

    /// A measured value.
    pub fn measured(value: f64) -> Figure {
        Figure(Some(value))
    }

    /// The root mean square of samples whose squares sum to `sum_sq`.
    pub fn rms(sum_sq: f64, n: usize) -> Figure {
        Figure((n > 0).then(|| (sum_sq / n as f64).sqrt()))
    }

    /// The mean of `n` samples summing to `sum`.
    pub fn mean(sum: f64, n: usize) -> Figure {
        Figure((n > 0).then(|| sum / n as f64))
    }

    /// The value, when there is one.
    pub fn value(self) -> Option<f64> {
        self.0
    }

    pub fn is_measured(self) -> bool {
        self.0.is_some()
    }

    /// Measured, and at most `bound`: a missing figure meets no bound.
    pub fn at_most(self, bound: f64) -> bool {
        matches!(self.0, Some(v) if v <= bound)
    }

    /// Measured, and at least `bound`: a missing figure meets no bound.
    pub fn at_least(self, bound: f64) -> bool {
        matches!(self.0, Some(v) if v >= bound)
    }

    /// The larger of the two (a maximum over more samples): none only when
    /// both are none.
    pub fn max(self, other: Figure) -> Figure {
        match (self.0, other.0) {
            (Some(a), Some(b)) => Figure(Some(a.max(b))),
            (a, b) => Figure(a.or(b)),
        }
    }
}

impl Serialize for Figure {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        self.0.serialize(serializer)
    }
}

impl std::fmt::Display for Figure {
    /// The value with the precision asked for (`{:.4}`), or `none`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match (self.0, f.precision()) {
            (Some(v), Some(p)) => write!(f, "{v:.p$}"),
            (Some(v), None) => write!(f, "{v}"),
            (None, _) => f.pad("none"),
        }
    }
}

/// One touchdown of the UAV.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Landing {
    pub t_s: f64,
    pub ugv_speed_mps: f64,
    pub offset_m: f64,
    pub on_platform: bool,
    /// What the controller saw at that touchdown, when the figures above
    /// are the simulated world's truth (`None` on real vehicles, where the
    /// controller's view is all there is).
    pub estimated: Option<LandingEstimate>,
}

/// The controller's view of a touchdown.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LandingEstimate {
    pub offset_m: f64,
    pub on_platform: bool,
}

/// Where a summary's figures come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FigureSource {
    /// The simulated world's ground truth (landings, clearance, collisions).
    World,
    /// The controller's view of the vehicles' telemetry (real vehicles).
    Telemetry,
}

/// The run summary.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunSummary {
    pub mission: String,
    /// Where the landing, clearance and collision figures come from.
    pub source: FigureSource,
    pub completed: bool,
    pub outcome: Outcome,
    pub duration_s: f64,
    pub path_error_rms_m: Figure,
    pub path_error_max_m: Figure,
    pub uav_formation_error_rms_m: Figure,
    pub uav_formation_error_max_m: Figure,
    pub ugv_mean_speed_mps: Figure,
    pub landings: Vec<Landing>,
    pub takeoffs: usize,
    pub min_obstacle_clearance_m: Option<f64>,
    pub collisions: usize,
    /// Steps spent following an avoidance arc.
    pub avoidance_steps: usize,
    /// Control steps run.
    pub steps: usize,
    /// Seed of the simulation (None for real vehicles).
    pub seed: Option<u64>,
    /// Messages sent / received / dropped, filled by the MAVLink runner.
    pub link: Option<LinkCounts>,
    /// What the failsafes did, in order.
    pub events: Vec<Event>,
}

/// MAVLink traffic counts of a run over the wire.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct LinkCounts {
    pub sent: u64,
    pub received: u64,
    pub dropped: u64,
    /// With MAVLink 2 signing on: what was signed and refused.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub signing: Option<SigningCounts>,
    /// With ground stations attached: what tandem showed them and what it
    /// forwarded.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gcs: Option<GcsCounts>,
}

/// The ground stations' traffic of a run (`link.gcs`).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct GcsCounts {
    /// Ground stations attached (a simulated operator counts as one).
    pub endpoints: u64,
    /// tandem's own frames to them, by kind.
    pub heartbeat: u64,
    pub statustext: u64,
    pub named_value_float: u64,
    pub command_ack: u64,
    /// Frames from them (all of them, whoever they address).
    pub received: u64,
    /// Vehicle and perception frames forwarded to them (each ground station
    /// counts once per frame).
    pub forwarded_to_gcs: u64,
    /// Their frames forwarded to a vehicle.
    pub forwarded_to_vehicles: u64,
    /// Frames not forwarded because a ground station's queue was full (a
    /// slow or absent ground station): never a late setpoint.
    pub dropped: u64,
    /// Their stream-rate requests, not forwarded (tandem owns the rates).
    pub filtered: u64,
    /// Vehicle frame in → ground-station frame out, over UDP (ms); `None`
    /// in lockstep or when nothing was forwarded.
    pub latency_p50_ms: Option<f64>,
    pub latency_p99_ms: Option<f64>,
}
/// Signing figures of a run (the frames in `sent` / `received` that were
/// signed, and the frames refused, which are in neither).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct SigningCounts {
    /// Frames sent signed.
    pub signed_sent: u64,
    /// Frames received whose signature our key verified.
    pub signed_received: u64,
    /// Frames refused, per link.
    pub refused: RefusedByLink,
}

/// Frames refused by signing on each link.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct RefusedByLink {
    pub ugv: Refused,
    pub uav: Refused,
    pub perception: Refused,
}

/// Frames refused by signing, by reason.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct Refused {
    /// Unsigned, or MAVLink 1.
    pub unsigned: u64,
    /// Signed with another key.
    pub bad_signature: u64,
    /// An old signing timestamp (replayed or reordered).
    pub replayed: u64,
}

impl Refused {
    pub fn total(&self) -> u64 {
        self.unsigned + self.bad_signature + self.replayed
    }

    /// Counts one refusal.
    pub fn count(&mut self, refusal: crate::link::signing::Refusal) {
        use crate::link::signing::Refusal;
        match refusal {
            Refusal::Unsigned => self.unsigned += 1,
            Refusal::BadSignature => self.bad_signature += 1,
            Refusal::Replayed => self.replayed += 1,
        }
    }
}

/// A world touchdown and the controller's are the same landing when this
/// close in time (s).
pub const ESTIMATE_MATCH_S: f64 = 3.0;

/// Accumulates a [`RunSummary`].
#[derive(Debug, Clone, Default)]
pub struct Recorder {
    entered_corridor: bool,
    path_sq_sum: f64,
    path_n: usize,
    path_max: Figure,
    uav_sq_sum: f64,
    uav_n: usize,
    uav_max: Figure,
    speed_sum: f64,
    speed_n: usize,
    landings: Vec<Landing>,
    takeoffs: usize,
    last_landed: Option<LandedState>,
    /// A touchdown was recorded since the last take-off.
    contact_since_takeoff: bool,
    min_clearance: Option<f64>,
    collisions: usize,
    in_collision: bool,
    avoidance_steps: usize,
    steps: usize,
    first_t_s: Option<f64>,
    last_t_s: f64,
    events: Vec<Event>,
    /// The first figure that was not a finite number: the run cannot be
    /// called completed on the finite ones alone.
    non_finite: Option<&'static str>,
}

impl Recorder {
    pub fn new() -> Recorder {
        Recorder::default()
    }

    /// Records one control step. `platform_centre` and `platform_radius_m`
    /// place the platform for the touchdown offset.
    pub fn record(
        &mut self,
        obs: &Observation,
        step: &Step,
        corridor_m: f64,
        platform_centre: nalgebra::Vector2<f64>,
        platform_radius_m: f64,
    ) {
        self.steps += 1;
        self.first_t_s.get_or_insert(obs.t_s);
        self.last_t_s = obs.t_s;
        let figures = [
            ("path_error_m", step.path_error_m),
            (
                "uav_formation_error_m",
                step.uav_formation_error_m.unwrap_or(0.0),
            ),
            ("ugv_speed_mps", obs.ugv.speed_mps),
            ("ugv_position_m", obs.ugv.position.0.sum()),
            ("uav_position_m", obs.uav.state.position.0.sum()),
        ];
        if let Some((figure, _)) = figures.iter().find(|(_, v)| !v.is_finite()) {
            self.non_finite.get_or_insert(figure);
            return;
        }
        if step.path_error_m <= corridor_m {
            self.entered_corridor = true;
        }
        if self.entered_corridor {
            self.path_sq_sum += step.path_error_m.powi(2);
            self.path_n += 1;
            self.path_max = self.path_max.max(Figure::measured(step.path_error_m));
        }
        if let Some(e) = step.uav_formation_error_m {
            self.uav_sq_sum += e * e;
            self.uav_n += 1;
            self.uav_max = self.uav_max.max(Figure::measured(e));
        }
        if step.phase == PhaseTag::Navigate {
            self.speed_sum += obs.ugv.speed_mps.abs();
            self.speed_n += 1;
        }
        if step.on_arc {
            self.avoidance_steps += 1;
        }
        let landed = obs.uav.landed;
        // The touchdown is the contact the executor saw; a landing without
        // one (a UAV that reports ON_GROUND at once) counts at ON_GROUND.
        let landed_now = matches!(
            (self.last_landed, landed),
            (
                Some(LandedState::InAir | LandedState::Landing),
                LandedState::OnGround
            )
        );
        if step.contact || (landed_now && !self.contact_since_takeoff) {
            if !self.contact_since_takeoff {
                let offset = (obs.uav.state.position.xy() - platform_centre).norm();
                self.landings.push(Landing {
                    t_s: obs.t_s,
                    ugv_speed_mps: obs.ugv.speed_mps.abs(),
                    offset_m: offset,
                    on_platform: offset <= platform_radius_m,
                    estimated: None,
                });
            }
            self.contact_since_takeoff = true;
        }
        if let (Some(LandedState::OnGround), LandedState::Takeoff | LandedState::InAir) =
            (self.last_landed, landed)
        {
            self.takeoffs += 1;
            self.contact_since_takeoff = false;
        }
        self.last_landed = Some(landed);
    }

    /// Records the UGV-body to obstacle-body clearance (m) seen this step.
    pub fn record_clearance(&mut self, clearance_m: f64) {
        if !clearance_m.is_finite() {
            return;
        }
        self.min_clearance = Some(
            self.min_clearance
                .map_or(clearance_m, |c| c.min(clearance_m)),
        );
        let overlapping = clearance_m < 0.0;
        if overlapping && !self.in_collision {
            self.collisions += 1;
        }
        self.in_collision = overlapping;
    }

    /// Mission time of the last step recorded (0 before the first).
    pub fn last_t_s(&self) -> f64 {
        self.last_t_s
    }

    /// Notes something a failsafe or the runner did.
    pub fn event(&mut self, event: Event) {
        self.events.push(event);
    }

    pub fn finish(
        self,
        mission: &str,
        outcome: Outcome,
        seed: Option<u64>,
        link: Option<LinkCounts>,
    ) -> RunSummary {
        let outcome = match (self.non_finite, outcome) {
            (Some(figure), o) if !matches!(o, Outcome::Failed(_)) => {
                Outcome::Failed(crate::executor::outcome::FailReason::NonFinite {
                    figure: figure.to_string(),
                })
            }
            (_, o) => o,
        };
        RunSummary {
            mission: mission.to_string(),
            source: FigureSource::Telemetry,
            completed: outcome.is_completed(),
            outcome,
            duration_s: self.last_t_s - self.first_t_s.unwrap_or(self.last_t_s),
            path_error_rms_m: Figure::rms(self.path_sq_sum, self.path_n),
            path_error_max_m: self.path_max,
            uav_formation_error_rms_m: Figure::rms(self.uav_sq_sum, self.uav_n),
            uav_formation_error_max_m: self.uav_max,
            ugv_mean_speed_mps: Figure::mean(self.speed_sum, self.speed_n),
            landings: self.landings,
            takeoffs: self.takeoffs,
            min_obstacle_clearance_m: self.min_clearance,
            collisions: self.collisions,
            avoidance_steps: self.avoidance_steps,
            steps: self.steps,
            seed,
            link,
            events: self.events,
        }
    }
}

/// `0.0074 m`, or `none` for a figure that was not measured.
fn with_unit(f: Figure, precision: usize, unit: &str) -> String {
    match f.value() {
        Some(v) => format!("{v:.precision$} {unit}"),
        None => "none".to_string(),
    }
}

/// What really happened in a simulated world, in mission time.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct WorldTruth {
    pub touchdowns: Vec<WorldTouchdown>,
    /// UGV body to obstacle body (m), `None` without obstacles.
    pub min_clearance_m: Option<f64>,
    pub collisions: usize,
}

/// A touchdown in the world.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WorldTouchdown {
    /// Mission time (s).
    pub t_s: f64,
    pub ugv_speed_mps: f64,
    /// Horizontal distance from the UAV to the platform centre (m).
    pub offset_m: f64,
    pub on_platform: bool,
}

impl RunSummary {
    /// Makes the world the judge of a simulated run: the landings become
    /// the world's touchdowns (each with the controller's view of the
    /// nearest one it saw beside it, as `estimated`), and the clearance and
    /// collisions the world's. A landing the controller judged on the
    /// platform that the world saw outside it counts as missed.
    pub fn judge_by_world(&mut self, truth: &WorldTruth) {
        let seen = std::mem::take(&mut self.landings);
        self.landings = truth
            .touchdowns
            .iter()
            .map(|w| Landing {
                t_s: w.t_s,
                ugv_speed_mps: w.ugv_speed_mps.abs(),
                offset_m: w.offset_m,
                on_platform: w.on_platform,
                // The controller's touchdown nearest in time (its landed
                // state comes a moment after the contact).
                estimated: seen
                    .iter()
                    .filter(|e| (e.t_s - w.t_s).abs() <= ESTIMATE_MATCH_S)
                    .min_by(|a, b| (a.t_s - w.t_s).abs().total_cmp(&(b.t_s - w.t_s).abs()))
                    .map(|e| LandingEstimate {
                        offset_m: e.offset_m,
                        on_platform: e.on_platform,
                    }),
            })
            .collect();
        self.min_obstacle_clearance_m = truth.min_clearance_m;
        self.collisions = truth.collisions;
        self.source = FigureSource::World;
    }

    /// A few human lines for the terminal.
    pub fn human(&self) -> String {
        let mut s = format!(
            "mission {}: {}\n  duration {:.1} s, {} steps\n  path error rms {}, max {}\n  UAV formation error rms {}, max {}\n  UGV mean speed {}\n  take-offs {}, landings {}",
            self.mission,
            match &self.outcome {
                Outcome::Failed(r) => format!("FAILED: {r}"),
                other => other.to_string(),
            },
            self.duration_s,
            self.steps,
            with_unit(self.path_error_rms_m, 4, "m"),
            with_unit(self.path_error_max_m, 4, "m"),
            with_unit(self.uav_formation_error_rms_m, 4, "m"),
            with_unit(self.uav_formation_error_max_m, 4, "m"),
            with_unit(self.ugv_mean_speed_mps, 3, "m/s"),
            self.takeoffs,
            self.landings.len()
        );
        for l in &self.landings {
            s += &format!(
                "\n    landing at {:.1} s: UGV {:.2} m/s, offset {:.3} m, {}",
                l.t_s,
                l.ugv_speed_mps,
                l.offset_m,
                if l.on_platform {
                    "on the platform"
                } else {
                    "MISSED the platform"
                }
            );
        }
        if let Some(c) = self.min_obstacle_clearance_m {
            s += &format!(
                "\n  min obstacle clearance {:.3} m, collisions {}",
                c, self.collisions
            );
        }
        if let Some(g) = self.link.and_then(|l| l.signing) {
            s += &format!(
                "\n  signing: {} frames sent signed, {} received verified; refused: ugv {}, uav {}, perception {}",
                g.signed_sent,
                g.signed_received,
                g.refused.ugv.total(),
                g.refused.uav.total(),
                g.refused.perception.total()
            );
        }
        for e in &self.events {
            s += &format!("\n  event {e}");
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::control::{UavState, UgvState};
    use crate::core::frames::Enu;
    use crate::executor::{Executor, Observation, UavReport};

    fn first_step() -> (Observation, crate::executor::Step) {
        let m = crate::mission::Mission::load(std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/missions/thesis_4_1_1_vmax065.toml"
        )))
        .expect("mission");
        let start = m.ugv.start;
        let obs = Observation {
            t_s: 0.0,
            ugv: UgvState {
                position: Enu::new(start.x_m, start.y_m, 0.0),
                yaw_rad: start.yaw_rad,
                speed_mps: 0.0,
                turn_rate_radps: 0.0,
            },
            uav: UavReport {
                state: UavState {
                    position: Enu::new(start.x_m, start.y_m, 0.3),
                    velocity: Enu::new(0.0, 0.0, 0.0),
                    yaw_rad: start.yaw_rad,
                    yaw_rate_radps: 0.0,
                },
                armed: false,
                landed: LandedState::OnGround,
            },
            obstacles_seen: Vec::new(),
            offset: Default::default(),
        };
        let step = Executor::new(m).step(&obs);
        (obs, step)
    }

    /// GIVEN a recorder that saw steps but no navigate step, no corridor
    /// entry and no UAV in formation WHEN the summary is made THEN its
    /// figures over samples are none: `null` in the JSON, "none" for people,
    /// and no bound is met by them (a run that never navigated is not a
    /// run with no error).
    #[test]
    fn a_figure_over_no_sample_is_none_and_meets_no_bound() {
        let (obs, mut step) = first_step();
        let centre = nalgebra::Vector2::new(0.0, 0.0);
        step.phase = PhaseTag::TakeOff;
        step.path_error_m = 5.0;
        step.uav_formation_error_m = None;
        let mut r = Recorder::new();
        for _ in 0..3 {
            r.record(&obs, &step, 0.15, centre, 0.25);
        }
        let s = r.finish("m", Outcome::Completed, None, None);
        assert_eq!(s.steps, 3);
        for (name, f) in [
            ("path_error_rms_m", s.path_error_rms_m),
            ("path_error_max_m", s.path_error_max_m),
            ("uav_formation_error_rms_m", s.uav_formation_error_rms_m),
            ("uav_formation_error_max_m", s.uav_formation_error_max_m),
            ("ugv_mean_speed_mps", s.ugv_mean_speed_mps),
        ] {
            assert_eq!(f, Figure::NONE, "{name}");
            assert!(!f.at_most(0.02) && !f.at_most(f64::INFINITY), "{name}");
            assert!(!f.at_least(0.0) && !f.at_least(f64::NEG_INFINITY), "{name}");
        }
        let json = serde_json::to_value(&s).expect("serialises");
        assert!(json["path_error_rms_m"].is_null(), "{json}");
        assert!(json["ugv_mean_speed_mps"].is_null(), "{json}");
        assert!(
            s.human().contains("path error rms none, max none"),
            "{}",
            s.human()
        );
        // A measured zero is a number, and meets the bounds it should.
        let zero = Figure::measured(0.0);
        assert!(zero.at_most(0.02) && zero.at_least(0.0) && zero.is_measured());
        assert_eq!(
            serde_json::to_value(zero).expect("json"),
            serde_json::json!(0.0)
        );
        assert_eq!(format!("{:.3}", zero), "0.000");
        assert_eq!(Figure::NONE.max(zero), zero);
        assert_eq!(Figure::rms(8.0, 2), Figure::measured(2.0));
        assert_eq!(Figure::mean(3.0, 0), Figure::NONE);
    }

    /// A run whose figures went infinite is not
    /// "completed" on the finite ones (path error 0.0000 m with inf in the
    /// CSV); it fails, naming the figure.
    #[test]
    fn a_non_finite_figure_fails_the_run() {
        let (obs, step) = first_step();
        let centre = nalgebra::Vector2::new(0.0, 0.0);
        let mut clean = Recorder::new();
        clean.record(&obs, &step, 0.15, centre, 0.25);
        let s = clean.finish("m", Outcome::Completed, None, None);
        assert!(s.completed, "{:?}", s.outcome);

        let mut bad = Recorder::new();
        bad.record(&obs, &step, 0.15, centre, 0.25);
        let mut inf = step.clone();
        inf.path_error_m = f64::INFINITY;
        bad.record(&obs, &inf, 0.15, centre, 0.25);
        let s = bad.finish("m", Outcome::Completed, None, None);
        assert!(!s.completed);
        assert!(
            matches!(&s.outcome, Outcome::Failed(crate::executor::outcome::FailReason::NonFinite { figure }) if figure == "path_error_m"),
            "{:?}",
            s.outcome
        );
    }
}
