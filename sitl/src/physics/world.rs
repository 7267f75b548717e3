//! The simulated world: one rover carrying a landing platform, one copter,
//! round obstacles, and the contacts between them.
//!
//! In: a [`WorldConfig`] once, then per step a [`RoverCommand`], a
//! [`CopterCommand`] and `dt_s`. Out: the new states (through
//! [`World::rover`], [`World::copter`]) and the [`StepEvents`] of the step:
//! touchdowns (on the platform or a missed landing on the ground), lift-offs,
//! rover–obstacle overlaps and the minimum clearance seen. The rover's
//! obstacle sensor is [`World::obstacles_in_range`].
//!
//! Obstacles live in mission time: the world's mission clock
//! ([`World::start_mission_clock`]) records the world time at which the
//! controller's mission starts, and an obstacle's window
//! ([`Obstacle::present_at`]) and motion ([`super::motion`]) are functions
//! of world time − that start. Before the clock is started every obstacle
//! stands at its start point and its window is read at mission time 0.
//! Outside its window the sensor, the clearance and the collisions ignore
//! an obstacle; inside it they all use where it is at that instant
//! ([`World::obstacles_now`]).
//!
//! Contact: the platform is a disc of `radius_m` at `height_m`, centred at
//! the rover's axle midpoint + `offset_m` (rover body frame). A copter coming
//! down through the platform top within the radius lands on it and is then
//! carried rigidly (position, velocity and yaw follow the rover); anywhere
//! else it comes down on the ground (z = 0) and stays put. A copter lifting
//! off the platform starts with the platform point's velocity.
//!
//! Known limitations: the copter is a point for contact and is only caught
//! by the platform from above (one sliding in sideways below the top passes
//! through it); bodies never push each other (overlaps are measured and
//! reported, the rover drives on); the sensor sees through obstacles.

use nalgebra::{Vector2, Vector3};
use rand::rngs::SmallRng;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};

use super::copter::{Contact, Copter, CopterCommand, CopterParams, CopterRefusal};
use super::motion::{Motion, Track};
use super::noise::normal;
use super::rover::{Rover, RoverCommand, RoverParams, RoverState};
use super::{finite, non_negative, positive, substeps, wrap_angle_rad, PhysicsError};

/// The landing platform on the rover.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Platform {
    /// Height of the platform top above the ground, m.
    pub height_m: f64,
    /// Radius of the landing disc, m.
    pub radius_m: f64,
    /// Disc centre relative to the rover's axle midpoint, rover body frame
    /// (forward, left), m. Default (0, 0): a behind the control point, where
    /// the thesis landing formation puts the UAV.
    pub offset_m: Vector2<f64>,
}

impl Default for Platform {
    fn default() -> Self {
        Self {
            height_m: 0.3,
            radius_m: 0.25,
            offset_m: Vector2::zeros(),
        }
    }
}

/// An obstacle that gives way stands while the rover's body is closer than
/// this to its own, ahead of it, m: a person keeps about this far from a
/// robot they see.
pub const GIVE_WAY_M: f64 = 0.6;
/// ... and after standing this long it steps sideways, away from the rover,
/// until its way passes [`GIVE_WAY_M`] clear of the rover, then walks on
/// (a person walks round a robot that waits for them), s.
pub const GIVE_WAY_STAND_S: f64 = 2.0;
/// A person stepping round the rover goes at most this far aside, m.
pub const GIVE_WAY_ASIDE_MAX_M: f64 = 2.0;
/// Speed of a step aside of an obstacle that stood (its track is still), m/s.
const GIVE_WAY_ASIDE_MPS: f64 = 0.3;
/// How far ahead on its track an obstacle that gives way looks for its
/// heading, s.
const GIVE_WAY_LOOK_S: f64 = 0.2;
/// Trail sample period of the world's truth, s (mission time).
pub const TRAIL_SAMPLE_S: f64 = 0.1;
/// Most trail samples kept per obstacle (over 8 minutes at 10 Hz).
pub const MAX_TRAIL_SAMPLES: usize = 5_000;

/// A round obstacle body (no safety margin: that is the avoider's business).
///
/// It exists only during its window `[appears_s, disappears_s)` of mission
/// time (someone puts a box down between laps and takes it away later):
/// outside it the sensor does not see it and the rover drives through its
/// place freely. It may move ([`Motion`]): `centre_m` is then where it
/// starts, and [`Obstacle::track`] says where it is at any mission time.
#[derive(Debug, Clone, PartialEq)]
pub struct Obstacle {
    /// Centre, world ENU, m; a moving obstacle's start point.
    pub centre_m: Vector2<f64>,
    pub radius_m: f64,
    /// Mission time at which it appears, s (0: there from the start).
    pub appears_s: f64,
    /// Mission time at which it disappears, s, after `appears_s`; `None`: never.
    pub disappears_s: Option<f64>,
    /// How it moves (default: it stands).
    pub motion: Motion,
}

impl Obstacle {
    /// An obstacle that stands for the whole run.
    pub fn permanent(centre_m: Vector2<f64>, radius_m: f64) -> Self {
        Self {
            centre_m,
            radius_m,
            appears_s: 0.0,
            disappears_s: None,
            motion: Motion::default(),
        }
    }

    /// Whether it exists at mission time `t_s`.
    pub fn present_at(&self, t_s: f64) -> bool {
        t_s >= self.appears_s && self.disappears_s.is_none_or(|end_s| t_s < end_s)
    }

    /// Its motion made concrete: [`Track::centre_at`] is its centre at a
    /// mission time (the pure function the world uses). `run_seed` and
    /// `index` (its place in the world's list) pick the walk and the start
    /// jitter unless its motion has a seed of its own.
    pub fn track(&self, run_seed: u64, index: usize) -> Result<Track, PhysicsError> {
        Track::new(self.centre_m, &self.motion, run_seed, index)
    }
}

/// One obstacle as it is now (the world's truth, not a sensor's view).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObstacleNow {
    /// Index into the configured obstacles.
    pub index: usize,
    /// Its centre now, world ENU, m.
    pub centre_m: Vector2<f64>,
    pub radius_m: f64,
    /// Whether it stands now (inside its time window).
    pub present: bool,
}

/// Where the copter starts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CopterStart {
    /// Resting on the platform centre, facing the rover's heading.
    OnPlatform { armed: bool },
    /// Resting on the ground.
    OnGround {
        pos_m: Vector2<f64>,
        yaw_rad: f64,
        armed: bool,
    },
    /// Armed and flying (IN_AIR), holding `vel_mps`.
    InAir {
        pos_m: Vector3<f64>,
        vel_mps: Vector3<f64>,
        yaw_rad: f64,
    },
}

/// Seeded Gaussian noise on the distances the rover's sensor reports.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorNoise {
    pub seed: u64,
    /// Standard deviation of the reported distance, m (≥ 0).
    pub distance_sigma_m: f64,
}

/// Everything a [`World`] starts from.
#[derive(Debug, Clone, PartialEq)]
pub struct WorldConfig {
    pub rover_params: RoverParams,
    pub rover_start: RoverState,
    pub copter_params: CopterParams,
    pub copter_start: CopterStart,
    pub platform: Platform,
    pub obstacles: Vec<Obstacle>,
    /// The run's seed: moving obstacles without a seed of their own draw
    /// their walk and start jitter from it ([`super::motion::obstacle_seed`]).
    pub obstacle_seed: u64,
    pub sensor_noise: Option<SensorNoise>,
}

impl Default for WorldConfig {
    fn default() -> Self {
        Self {
            rover_params: RoverParams::default(),
            rover_start: RoverState::default(),
            copter_params: CopterParams::default(),
            copter_start: CopterStart::OnPlatform { armed: false },
            platform: Platform::default(),
            obstacles: Vec::new(),
            obstacle_seed: 0,
            sensor_noise: None,
        }
    }
}

/// The copter came down on a surface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Touchdown {
    pub t_s: f64,
    /// On the platform (false: a missed landing, on the ground).
    pub on_platform: bool,
    /// Horizontal distance from the copter to the platform centre, m.
    pub offset_m: f64,
    /// Rover forward speed at that instant (negative in reverse), m/s.
    pub rover_speed_mps: f64,
}

/// The copter left a surface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LiftOff {
    pub t_s: f64,
    pub from_platform: bool,
    /// Copter velocity at lift-off (world ENU), m/s.
    pub vel_mps: Vector3<f64>,
}

/// The rover's body overlapped an obstacle's body during the step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Collision {
    /// First overlapping sub-step of this step, s.
    pub t_s: f64,
    /// Index into the configured obstacles.
    pub obstacle_index: usize,
    /// Smallest clearance to this obstacle during the step (negative =
    /// penetration depth), m.
    pub min_clearance_m: f64,
    /// True if the overlap began in this step (count these to count
    /// collisions, not steps spent overlapping).
    pub started: bool,
}

/// What happened during one [`World::step`].
#[derive(Debug, Clone, PartialEq)]
pub struct StepEvents {
    pub touchdowns: Vec<Touchdown>,
    pub lift_offs: Vec<LiftOff>,
    pub collisions: Vec<Collision>,
    /// Where the moving obstacles stood, when the step passed a trail
    /// sample time: (index, [mission t_s, x_m, y_m]).
    pub obstacle_samples: Vec<(usize, [f64; 3])>,
    /// Smallest rover-body to obstacle-body clearance over the step's
    /// sub-steps, m (+inf without obstacles).
    pub min_clearance_m: f64,
}

/// What really happened in the world over a run: the referee's record
/// that a simulated run is judged by (not the controller's view).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Truth {
    /// Every touchdown of the copter (world time).
    pub touchdowns: Vec<Touchdown>,
    /// Smallest rover-body to obstacle-body clearance, m (`None` without obstacles).
    pub min_clearance_m: Option<f64>,
    /// Overlaps that began.
    pub collisions: usize,
    /// Each moving obstacle's centre over mission time, `[t_s, x_m, y_m]`
    /// every [`TRAIL_SAMPLE_S`] (by index; empty for a static one).
    pub obstacle_trails: Vec<Vec<[f64; 3]>>,
}

impl Truth {
    /// Adds one step's events.
    pub fn record(&mut self, events: &StepEvents) {
        self.touchdowns.extend_from_slice(&events.touchdowns);
        if events.min_clearance_m.is_finite() {
            self.min_clearance_m = Some(
                self.min_clearance_m
                    .map_or(events.min_clearance_m, |c| c.min(events.min_clearance_m)),
            );
        }
        self.collisions += events.collisions.iter().filter(|c| c.started).count();
        for (i, sample) in &events.obstacle_samples {
            if self.obstacle_trails.len() <= *i {
                self.obstacle_trails.resize(i + 1, Vec::new());
            }
            if self.obstacle_trails[*i].len() < MAX_TRAIL_SAMPLES {
                self.obstacle_trails[*i].push(*sample);
            }
        }
    }
}

/// One obstacle as the rover's sensor reports it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObstacleReading {
    /// Index into the configured obstacles.
    pub obstacle_index: usize,
    /// True centre now, world frame, m.
    pub centre_m: Vector2<f64>,
    pub radius_m: f64,
    /// Measured distance from the rover's axle midpoint to the obstacle's
    /// surface (noisy if configured, never negative), m.
    pub distance_m: f64,
    /// Centre as measured: along the true line of sight at the measured
    /// distance + radius, world frame, m.
    pub measured_centre_m: Vector2<f64>,
}

/// The copter on the platform, in the rover body frame.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Carried {
    offset_m: Vector2<f64>,
    yaw_rad: f64,
}

/// The simulated world.
#[derive(Debug, Clone)]
pub struct World {
    rover: Rover,
    copter: Copter,
    platform: Platform,
    obstacles: Vec<Obstacle>,
    /// Each obstacle's centre over mission time, in index order.
    tracks: Vec<Track>,
    /// Per obstacle: how far its track's clock is behind mission time from
    /// giving way to the rover (standing or stepping aside), s.
    given_way_s: Vec<f64>,
    /// Per obstacle: how long it has been blocked by the rover without a break, s.
    blocked_for_s: Vec<f64>,
    /// Per obstacle: the way it is stepping aside round the rover (unit),
    /// and how far it has stepped so far (m), if it is.
    aside_dir: Vec<Option<(Vector2<f64>, f64)>>,
    /// Per obstacle: how far off its track its steps aside have taken it (m).
    aside_m: Vec<Vector2<f64>>,
    /// Mission time at the last sub-step, s.
    last_mission_t_s: f64,
    /// Mission time of the next trail sample, s.
    next_trail_t_s: f64,
    t_s: f64,
    /// World time at which the mission started (the mission clock's zero).
    mission_start_s: Option<f64>,
    /// Steps taken: with the seed it picks the sensor noise of a step.
    step_index: u64,
    sensor_noise: Option<(u64, Normal<f64>)>,
    carried: Option<Carried>,
    /// Whether the rover overlapped each obstacle at the last sub-step.
    overlapping: Vec<bool>,
}

impl World {
    /// Builds the world; the error names the bad parameter.
    pub fn new(config: WorldConfig) -> Result<Self, PhysicsError> {
        let rover = Rover::new(config.rover_params, config.rover_start)?;
        let platform = config.platform;
        non_negative("platform.height_m", platform.height_m)?;
        non_negative("platform.radius_m", platform.radius_m)?;
        finite("platform.offset_m.x", platform.offset_m.x)?;
        finite("platform.offset_m.y", platform.offset_m.y)?;
        let mut tracks = Vec::with_capacity(config.obstacles.len());
        for (i, obstacle) in config.obstacles.iter().enumerate() {
            tracks.push(obstacle.track(config.obstacle_seed, i)?);
            finite("obstacle.centre_m.x", obstacle.centre_m.x)?;
            finite("obstacle.centre_m.y", obstacle.centre_m.y)?;
            non_negative("obstacle.radius_m", obstacle.radius_m)?;
            finite("obstacle.appears_s", obstacle.appears_s)?;
            if let Some(end_s) = obstacle.disappears_s {
                finite("obstacle.disappears_s", end_s)?;
                // An empty window is almost surely a typo, not an intent.
                positive(
                    "obstacle.disappears_s - obstacle.appears_s",
                    end_s - obstacle.appears_s,
                )?;
            }
        }
        let sensor_noise = match config.sensor_noise {
            None => None,
            Some(n) => normal("sensor_noise.distance_sigma_m", n.distance_sigma_m)?
                .map(|dist| (n.seed, dist)),
        };
        let params = config.copter_params;
        let (copter, carried) = match config.copter_start {
            CopterStart::OnPlatform { armed } => {
                let centre = rover.point(platform.offset_m);
                let pos_m = Vector3::new(centre.x, centre.y, platform.height_m);
                let mut copter =
                    Copter::landed(params, pos_m, rover.state.yaw_rad, Contact::Platform)?;
                copter.state.vel_mps = lift(rover.point_velocity(platform.offset_m));
                copter.state.yaw_rate_radps = rover.state.turn_rate_radps;
                copter.state.armed = armed;
                let carried = Carried {
                    offset_m: platform.offset_m,
                    yaw_rad: 0.0,
                };
                (copter, Some(carried))
            }
            CopterStart::OnGround {
                pos_m,
                yaw_rad,
                armed,
            } => {
                let mut copter = Copter::landed(
                    params,
                    Vector3::new(pos_m.x, pos_m.y, 0.0),
                    yaw_rad,
                    Contact::Ground,
                )?;
                copter.state.armed = armed;
                (copter, None)
            }
            CopterStart::InAir {
                pos_m,
                vel_mps,
                yaw_rad,
            } => {
                non_negative("copter_start.pos_m.z", pos_m.z)?;
                (Copter::flying(params, pos_m, vel_mps, yaw_rad)?, None)
            }
        };
        let mut world = Self {
            rover,
            copter,
            platform,
            overlapping: vec![false; config.obstacles.len()],
            obstacles: config.obstacles,
            given_way_s: vec![0.0; tracks.len()],
            blocked_for_s: vec![0.0; tracks.len()],
            aside_dir: vec![None; tracks.len()],
            aside_m: vec![Vector2::zeros(); tracks.len()],
            tracks,
            last_mission_t_s: 0.0,
            next_trail_t_s: 0.0,
            t_s: 0.0,
            mission_start_s: None,
            step_index: 0,
            sensor_noise,
            carried,
        };
        world.overlapping = world.clearances().map(|c| c < 0.0).collect();
        Ok(world)
    }

    pub fn rover(&self) -> &Rover {
        &self.rover
    }

    pub fn copter(&self) -> &Copter {
        &self.copter
    }

    pub fn platform(&self) -> &Platform {
        &self.platform
    }

    pub fn obstacles(&self) -> &[Obstacle] {
        &self.obstacles
    }

    /// Simulated time since the start, s.
    pub fn t_s(&self) -> f64 {
        self.t_s
    }

    /// Starts the mission clock now: obstacle windows and motions run from
    /// this instant on.
    pub fn start_mission_clock(&mut self) {
        self.start_mission_clock_at(self.t_s);
    }

    /// Starts the mission clock at world time `world_t_s` (a controller that
    /// learns of its own start a moment late says when it was; a
    /// non-finite time is ignored). Calling it again moves the zero.
    pub fn start_mission_clock_at(&mut self, world_t_s: f64) {
        if world_t_s.is_finite() {
            self.mission_start_s = Some(world_t_s);
        }
    }

    /// World time at which the mission clock was started, s; `None`: not yet.
    pub fn mission_clock_start_s(&self) -> Option<f64> {
        self.mission_start_s
    }

    /// Mission time now, s: world time − the mission clock's start, never
    /// negative; 0 until the clock is started.
    pub fn mission_t_s(&self) -> f64 {
        self.mission_start_s
            .map_or(0.0, |start_s| (self.t_s - start_s).max(0.0))
    }

    /// Every configured obstacle as it is now: where its centre is and
    /// whether it stands, in index order.
    pub fn obstacles_now(&self) -> impl Iterator<Item = ObstacleNow> + '_ {
        let t_s = self.mission_t_s();
        self.obstacles
            .iter()
            .zip(&self.tracks)
            .enumerate()
            .map(move |(index, (o, track))| ObstacleNow {
                index,
                centre_m: track.centre_at(self.track_time_s(index, t_s)) + self.aside_m[index],
                radius_m: o.radius_m,
                present: o.present_at(t_s),
            })
    }

    /// The time on obstacle `index`'s own track: mission time, less the
    /// time it has stood giving way to the rover.
    fn track_time_s(&self, index: usize, mission_t_s: f64) -> f64 {
        match self.given_way_s.get(index) {
            Some(&waited_s) if self.obstacles[index].motion.gives_way => {
                (mission_t_s - waited_s).max(0.0)
            }
            _ => mission_t_s,
        }
    }

    /// An obstacle that gives way stands while the rover's body is within
    /// [`GIVE_WAY_M`] of its own, ahead of where it walks: its track's
    /// clock stops for the sub-step (a person who sees a robot in the way
    /// waits for it to pass). After [`GIVE_WAY_STAND_S`] it steps sideways,
    /// away from the rover, until its way passes [`GIVE_WAY_M`] clear of
    /// the rover's body, and walks on from there, its track shifted by the
    /// step (a person walks round a robot that waits for them; one who
    /// stepped back and came again would meet it again for ever).
    fn advance_obstacle_clocks(&mut self) {
        let now_s = self.mission_t_s();
        let h_s = (now_s - self.last_mission_t_s).max(0.0);
        self.last_mission_t_s = now_s;
        if h_s <= 0.0 {
            return;
        }
        let rover_m = self.rover.state.pos_m;
        let rover_r = self.rover.params.body_radius_m;
        for i in 0..self.obstacles.len() {
            let o = &self.obstacles[i];
            if !o.motion.gives_way {
                continue;
            }
            let track = &self.tracks[i];
            let tau = self.track_time_s(i, now_s - h_s);
            let on_track = track.centre_at(tau);
            let heading = track.centre_at(tau + GIVE_WAY_LOOK_S) - on_track;
            let here = on_track + self.aside_m[i];
            let to_rover = rover_m - here;
            let clearance_m = to_rover.norm() - rover_r - o.radius_m;
            let ahead = heading.dot(&to_rover) > 0.0;
            let Some(forward) = heading.try_normalize(1e-12) else {
                // Standing on its track (not yet set off, or at rest): it
                // walks into nothing.
                self.blocked_for_s[i] = 0.0;
                self.aside_dir[i] = None;
                continue;
            };
            if let Some((dir, stepped_m)) = self.aside_dir[i] {
                self.given_way_s[i] = (self.given_way_s[i] + h_s).min(now_s);
                let step_m = GIVE_WAY_ASIDE_MPS * h_s;
                self.aside_m[i] += dir * step_m;
                let stepped_m = stepped_m + step_m;
                self.aside_dir[i] = Some((dir, stepped_m));
                // Its way (the line ahead) passes the rover this far off.
                let lateral_m = (forward.x * to_rover.y - forward.y * to_rover.x).abs();
                let clear_way = lateral_m >= rover_r + o.radius_m + GIVE_WAY_M;
                if clear_way || !ahead || stepped_m >= GIVE_WAY_ASIDE_MAX_M {
                    self.aside_dir[i] = None;
                    self.blocked_for_s[i] = 0.0;
                }
            } else if clearance_m < GIVE_WAY_M && ahead {
                self.blocked_for_s[i] += h_s;
                self.given_way_s[i] = (self.given_way_s[i] + h_s).min(now_s);
                if self.blocked_for_s[i] >= GIVE_WAY_STAND_S {
                    // Aside, on the side of its way the rover is not on.
                    let left = Vector2::new(-forward.y, forward.x);
                    let away = if left.dot(&to_rover) > 0.0 {
                        -left
                    } else {
                        left
                    };
                    self.aside_dir[i] = Some((away, 0.0));
                }
            } else {
                self.blocked_for_s[i] = 0.0;
            }
        }
    }

    /// Samples the moving obstacles' centres every [`TRAIL_SAMPLE_S`] of
    /// mission time, for the run's truth.
    fn sample_trails(&mut self, events: &mut StepEvents) {
        if self.mission_start_s.is_none() || self.mission_t_s() < self.next_trail_t_s {
            return;
        }
        let t_s = self.mission_t_s();
        self.next_trail_t_s = t_s + TRAIL_SAMPLE_S - 1e-9;
        let moving: Vec<(usize, Vector2<f64>)> = self
            .obstacles_now()
            .filter(|o| !self.obstacles[o.index].motion.is_static())
            .map(|o| (o.index, o.centre_m))
            .collect();
        for (i, c) in moving {
            events.obstacle_samples.push((i, [t_s, c.x, c.y]));
        }
    }

    /// Arms the copter (refused while airborne).
    pub fn arm_copter(&mut self) -> Result<(), CopterRefusal> {
        self.copter.arm()
    }

    /// Stops the copter's motors: on a surface it stays, in the air it falls.
    pub fn disarm_copter(&mut self) {
        self.copter.disarm();
    }

    /// World position of the platform centre (its top is at `height_m`).
    pub fn platform_centre_m(&self) -> Vector2<f64> {
        self.rover.point(self.platform.offset_m)
    }

    /// World velocity of the platform centre.
    pub fn platform_velocity_mps(&self) -> Vector2<f64> {
        self.rover.point_velocity(self.platform.offset_m)
    }

    /// Rover body to nearest present obstacle body, m (+inf without any).
    pub fn min_clearance_m(&self) -> f64 {
        self.clearances().fold(f64::INFINITY, f64::min)
    }

    /// Advances both vehicles by `dt_s` (sub-steps ≤ 10 ms) and resolves
    /// contacts. A non-finite or non-positive `dt_s` only latches the
    /// copter command.
    pub fn step(
        &mut self,
        rover_cmd: RoverCommand,
        copter_cmd: CopterCommand,
        dt_s: f64,
    ) -> StepEvents {
        self.copter.apply_command(copter_cmd);
        let mut events = StepEvents {
            touchdowns: Vec::new(),
            lift_offs: Vec::new(),
            collisions: Vec::new(),
            obstacle_samples: Vec::new(),
            min_clearance_m: f64::INFINITY,
        };
        let (n, h_s) = substeps(dt_s);
        let t_start_s = self.t_s;
        for i in 1..=n {
            self.rover.substep(rover_cmd, h_s);
            // From the step's start, so rounding does not pile up per sub-step.
            self.t_s = t_start_s + i as f64 * h_s;
            self.advance_obstacle_clocks();
            self.copter_substep(h_s, &mut events);
            self.record_clearances(&mut events);
            self.sample_trails(&mut events);
        }
        if n > 0 {
            self.step_index += 1;
        } else {
            events.min_clearance_m = self.min_clearance_m();
        }
        events
    }

    /// What the rover's obstacle sensor (at its axle midpoint) sees: every
    /// present obstacle whose body is within `range_m`, nearest first. With
    /// [`SensorNoise`] the distances carry seeded noise that changes from
    /// step to step but not between calls within one step.
    pub fn obstacles_in_range(&self, range_m: f64) -> Vec<ObstacleReading> {
        let sensor_m = self.rover.state.pos_m;
        let mut readings: Vec<ObstacleReading> = self
            .obstacles_now()
            .filter(|o| o.present)
            .filter_map(|o| {
                let i = o.index;
                let line_of_sight = o.centre_m - sensor_m;
                let true_distance_m = (line_of_sight.norm() - o.radius_m).max(0.0);
                if range_m.is_nan() || true_distance_m > range_m {
                    return None;
                }
                let distance_m = match &self.sensor_noise {
                    None => true_distance_m,
                    Some((seed, dist)) => {
                        let mut rng = SmallRng::seed_from_u64(mix(*seed, self.step_index, i));
                        (true_distance_m + dist.sample(&mut rng)).max(0.0)
                    }
                };
                let direction = line_of_sight
                    .try_normalize(f64::EPSILON)
                    .unwrap_or_else(|| self.rover.heading());
                Some(ObstacleReading {
                    obstacle_index: i,
                    centre_m: o.centre_m,
                    radius_m: o.radius_m,
                    distance_m,
                    measured_centre_m: sensor_m + direction * (distance_m + o.radius_m),
                })
            })
            .collect();
        readings.sort_by(|a, b| a.distance_m.total_cmp(&b.distance_m));
        readings
    }

    fn copter_substep(&mut self, h_s: f64, events: &mut StepEvents) {
        self.copter.begin_substep(h_s);
        let top_m = self.platform.height_m;
        match self.copter.state.contact {
            Contact::Airborne => {
                let z_before_m = self.copter.state.pos_m.z;
                self.copter.fly(h_s);
                let z_m = self.copter.state.pos_m.z;
                let offset_m = (self.copter.state.pos_m.xy() - self.platform_centre_m()).norm();
                let through_top = z_before_m >= top_m && z_m <= top_m;
                if through_top && offset_m <= self.platform.radius_m {
                    self.copter.touch_down(Contact::Platform, top_m);
                    let rel_m = self.copter.state.pos_m.xy() - self.rover.state.pos_m;
                    self.carried = Some(Carried {
                        offset_m: rotate(rel_m, -self.rover.state.yaw_rad),
                        yaw_rad: self.copter.state.yaw_rad - self.rover.state.yaw_rad,
                    });
                    self.carry(h_s);
                } else if z_m <= 0.0 {
                    self.copter.touch_down(Contact::Ground, 0.0);
                    self.copter.rest(h_s, Vector3::zeros(), 0.0);
                } else {
                    return;
                }
                events.touchdowns.push(Touchdown {
                    t_s: self.t_s,
                    on_platform: self.copter.state.contact == Contact::Platform,
                    offset_m,
                    rover_speed_mps: self.rover.state.speed_mps,
                });
            }
            Contact::Platform => {
                // The copter state is the platform point's at the start of
                // the sub-step, so a climb starts with its velocity.
                if self.copter.wants_to_climb() {
                    self.copter.fly(h_s);
                    if self.copter.state.pos_m.z > top_m {
                        self.copter.state.contact = Contact::Airborne;
                        self.carried = None;
                        events.lift_offs.push(LiftOff {
                            t_s: self.t_s,
                            from_platform: true,
                            vel_mps: self.copter.state.vel_mps,
                        });
                        return;
                    }
                }
                self.carry(h_s);
            }
            Contact::Ground => {
                if self.copter.wants_to_climb() {
                    self.copter.fly(h_s);
                    if self.copter.state.pos_m.z > 0.0 {
                        self.copter.state.contact = Contact::Airborne;
                        events.lift_offs.push(LiftOff {
                            t_s: self.t_s,
                            from_platform: false,
                            vel_mps: self.copter.state.vel_mps,
                        });
                        return;
                    }
                    self.copter.state.pos_m.z = 0.0;
                }
                self.copter.rest(h_s, Vector3::zeros(), 0.0);
            }
        }
    }

    /// Puts the carried copter where the platform has taken it.
    fn carry(&mut self, h_s: f64) {
        // Always set on touchdown; the fallback (copter found on the platform
        // without it) takes the copter as resting where it is.
        let carried = *self.carried.get_or_insert_with(|| Carried {
            offset_m: rotate(
                self.copter.state.pos_m.xy() - self.rover.state.pos_m,
                -self.rover.state.yaw_rad,
            ),
            yaw_rad: self.copter.state.yaw_rad - self.rover.state.yaw_rad,
        });
        let xy = self.rover.point(carried.offset_m);
        let s = &mut self.copter.state;
        s.pos_m = Vector3::new(xy.x, xy.y, self.platform.height_m);
        s.yaw_rad = wrap_angle_rad(self.rover.state.yaw_rad + carried.yaw_rad);
        let vel = lift(self.rover.point_velocity(carried.offset_m));
        let yaw_rate = self.rover.state.turn_rate_radps;
        self.copter.rest(h_s, vel, yaw_rate);
    }

    /// Clearance to each configured obstacle where it is now, in index
    /// order; +inf for one outside its time window (it is not there to hit).
    fn clearances(&self) -> impl Iterator<Item = f64> + '_ {
        let p = self.rover.state.pos_m;
        let r = self.rover.params.body_radius_m;
        self.obstacles_now().map(move |o| {
            if o.present {
                (o.centre_m - p).norm() - r - o.radius_m
            } else {
                f64::INFINITY
            }
        })
    }

    fn record_clearances(&mut self, events: &mut StepEvents) {
        let clearances: Vec<f64> = self.clearances().collect();
        for (i, clearance_m) in clearances.into_iter().enumerate() {
            events.min_clearance_m = events.min_clearance_m.min(clearance_m);
            let overlap = clearance_m < 0.0;
            if overlap {
                match events.collisions.iter_mut().find(|c| c.obstacle_index == i) {
                    Some(c) => c.min_clearance_m = c.min_clearance_m.min(clearance_m),
                    None => events.collisions.push(Collision {
                        t_s: self.t_s,
                        obstacle_index: i,
                        min_clearance_m: clearance_m,
                        started: !self.overlapping.get(i).copied().unwrap_or(false),
                    }),
                }
            }
            if let Some(flag) = self.overlapping.get_mut(i) {
                *flag = overlap;
            }
        }
    }
}

/// A planar velocity as a 3D one with zero climb.
fn lift(v: Vector2<f64>) -> Vector3<f64> {
    Vector3::new(v.x, v.y, 0.0)
}

/// Rotates `v` counter-clockwise by `angle_rad`.
fn rotate(v: Vector2<f64>, angle_rad: f64) -> Vector2<f64> {
    let (s, c) = angle_rad.sin_cos();
    Vector2::new(c * v.x - s * v.y, s * v.x + c * v.y)
}

/// A per-(seed, step, obstacle) seed (SplitMix64 finaliser), so readings
/// are repeatable without the sensor needing `&mut self`.
fn mix(seed: u64, step_index: u64, obstacle_index: usize) -> u64 {
    let mut z = seed
        ^ step_index.wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (obstacle_index as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::copter::{CopterDynamics, LandedState, TABLE_1_K};

    /// The thesis Bebop model, for the tests written around its lags.
    fn bebop() -> CopterParams {
        CopterParams::bebop(TABLE_1_K)
    }

    const DT_S: f64 = 0.1;

    fn drive(speed_mps: f64, turn_rate_radps: f64) -> RoverCommand {
        RoverCommand {
            speed_mps,
            turn_rate_radps,
        }
    }

    fn velocity(v: Vector3<f64>) -> CopterCommand {
        CopterCommand::Velocity {
            vel_mps: v,
            yaw_rate_radps: 0.0,
        }
    }

    fn rover_moving(speed_mps: f64, turn_rate_radps: f64) -> RoverState {
        RoverState {
            pos_m: Vector2::zeros(),
            yaw_rad: 0.0,
            speed_mps,
            turn_rate_radps,
        }
    }

    /// A test pilot that puts the copter over the platform while it
    /// descends: desired velocity = platform velocity + P on the offset,
    /// turned into a setpoint through the inverse of the model's lag
    /// (like the thesis compensator 2.36), body frame = world at yaw 0.
    fn descend_onto_platform(world: &World) -> CopterCommand {
        let c = world.copter();
        let CopterDynamics::Bebop { k } = c.params.dynamics else {
            panic!("this pilot inverts the Bebop model");
        };
        let error_m = world.platform_centre_m() - c.state.pos_m.xy();
        let wanted = world.platform_velocity_mps() + error_m * 1.5;
        let accel = (wanted - c.state.vel_mps.xy()) * 3.0;
        velocity(Vector3::new(
            c.state.vel_mps.x + accel.x / k[1],
            c.state.vel_mps.y + accel.y / k[3],
            -0.4,
        ))
    }

    #[test]
    fn takeoff_from_the_moving_rover_keeps_its_velocity() {
        // GIVEN an armed (Bebop) copter on the platform of a rover at 0.5 m/s
        let mut world = World::new(WorldConfig {
            copter_params: bebop(),
            rover_start: rover_moving(0.5, 0.0),
            copter_start: CopterStart::OnPlatform { armed: true },
            ..WorldConfig::default()
        })
        .expect("valid world");
        let cruise = drive(0.5, 0.0);
        for _ in 0..20 {
            world.step(cruise, CopterCommand::Idle, DT_S);
        }
        assert!((world.copter().state.vel_mps.x - 0.5).abs() < 1e-9);
        let mut states = vec![world.copter().state.landed_state];
        // WHEN it takes off to 1 m above the platform
        let mut lift_offs = Vec::new();
        let mut cmd = CopterCommand::Takeoff { altitude_m: 1.0 };
        for _ in 0..100 {
            let events = world.step(cruise, cmd, DT_S);
            cmd = CopterCommand::Idle;
            lift_offs.extend(events.lift_offs);
            let state = world.copter().state.landed_state;
            if states.last() != Some(&state) {
                states.push(state);
            }
        }
        // THEN it left with the rover's velocity, climbed to 1.3 m and the
        // landed state ran ON_GROUND → TAKEOFF → IN_AIR
        assert_eq!(lift_offs.len(), 1, "{lift_offs:?}");
        let lift_off = lift_offs[0];
        assert!(lift_off.from_platform);
        assert!((lift_off.vel_mps.xy() - Vector2::new(0.5, 0.0)).norm() < 1e-3);
        assert!(world.copter().state.pos_m.z >= 1.25);
        assert_eq!(
            states,
            vec![
                LandedState::OnGround,
                LandedState::Takeoff,
                LandedState::InAir
            ]
        );
        // With zero horizontal setpoint it brakes through the lag, not at once.
        let vx = world.copter().state.vel_mps.x;
        assert!(vx > 0.05 && vx < 0.5, "vx {vx}");
    }

    #[test]
    fn landing_inside_the_platform_is_carried_by_the_turning_rover() {
        // GIVEN a (Bebop) copter 1.5 m above the platform of a rover
        // driving a curve
        let mut world = World::new(WorldConfig {
            copter_params: bebop(),
            rover_start: rover_moving(0.5, 0.2),
            copter_start: CopterStart::InAir {
                pos_m: Vector3::new(0.0, 0.0, 1.5),
                vel_mps: Vector3::new(0.5, 0.0, 0.0),
                yaw_rad: 0.0,
            },
            ..WorldConfig::default()
        })
        .expect("valid world");
        let curve = drive(0.5, 0.2);
        // WHEN it descends tracking the platform
        let mut touchdowns = Vec::new();
        for _ in 0..100 {
            let cmd = descend_onto_platform(&world);
            touchdowns.extend(world.step(curve, cmd, DT_S).touchdowns);
            if !touchdowns.is_empty() {
                break;
            }
        }
        // THEN it touches down on the platform, inside the radius
        assert_eq!(touchdowns.len(), 1, "{touchdowns:?}");
        let touchdown = touchdowns[0];
        assert!(touchdown.on_platform);
        assert!(touchdown.offset_m <= world.platform().radius_m);
        assert!((touchdown.rover_speed_mps - 0.5).abs() < 1e-9);
        let rover = world.rover();
        let on_rover_m = rotate(
            world.copter().state.pos_m.xy() - rover.state.pos_m,
            -rover.state.yaw_rad,
        );
        // AND for 10 s it rides the same platform point (within 1 mm)
        for _ in 0..100 {
            let cmd = descend_onto_platform(&world);
            let events = world.step(curve, cmd, DT_S);
            assert!(events.touchdowns.is_empty() && events.lift_offs.is_empty());
            let c = world.copter().state;
            let rover = world.rover();
            assert!((c.pos_m.xy() - rover.point(on_rover_m)).norm() < 1e-3);
            assert_eq!(c.pos_m.z, world.platform().height_m);
            assert!((c.vel_mps.xy() - rover.point_velocity(on_rover_m)).norm() < 1e-9);
            assert_eq!(c.contact, Contact::Platform);
        }
        assert_eq!(world.copter().state.landed_state, LandedState::OnGround);
        assert!(world.rover().state.yaw_rad > 1.5, "the rover has turned");
    }

    #[test]
    fn landing_outside_the_platform_lands_on_the_ground() {
        for pos_m in [Vector3::new(3.0, 3.0, 1.0), Vector3::new(0.0, 0.3, 1.0)] {
            // GIVEN a copter beside a parked rover (0.3 m is just off the disc)
            let mut world = World::new(WorldConfig {
                copter_start: CopterStart::InAir {
                    pos_m,
                    vel_mps: Vector3::zeros(),
                    yaw_rad: 0.0,
                },
                ..WorldConfig::default()
            })
            .expect("valid world");
            // WHEN it lands
            let mut touchdowns = Vec::new();
            for _ in 0..50 {
                let events = world.step(RoverCommand::STOP, CopterCommand::Land, DT_S);
                touchdowns.extend(events.touchdowns);
            }
            // THEN it is a missed landing on the ground
            assert_eq!(touchdowns.len(), 1);
            assert!(!touchdowns[0].on_platform);
            let expected_offset_m = pos_m.xy().norm();
            assert!((touchdowns[0].offset_m - expected_offset_m).abs() < 1e-9);
            assert_eq!(world.copter().state.contact, Contact::Ground);
            assert_eq!(world.copter().state.pos_m.z, 0.0);
            // AND it is not carried when the rover leaves
            let landed_at = world.copter().state.pos_m;
            for _ in 0..50 {
                world.step(drive(0.5, 0.5), CopterCommand::Idle, DT_S);
            }
            assert_eq!(world.copter().state.pos_m, landed_at);
            assert_eq!(world.copter().state.landed_state, LandedState::OnGround);
        }
    }

    #[test]
    fn disarmed_in_the_air_it_falls_on_to_the_platform() {
        // GIVEN a copter hovering 2 m above the platform
        let mut world = World::new(WorldConfig {
            copter_start: CopterStart::InAir {
                pos_m: Vector3::new(0.0, 0.0, 2.3),
                vel_mps: Vector3::zeros(),
                yaw_rad: 0.0,
            },
            ..WorldConfig::default()
        })
        .expect("valid world");
        // WHEN the motors stop
        world.disarm_copter();
        world.step(RoverCommand::STOP, CopterCommand::Idle, 0.3);
        // THEN it falls freely
        let fallen_m = 2.3 - world.copter().state.pos_m.z;
        assert!((fallen_m - 0.5 * 9.80665 * 0.09).abs() < 1e-6, "{fallen_m}");
        let mut touchdowns = Vec::new();
        for _ in 0..10 {
            touchdowns.extend(
                world
                    .step(RoverCommand::STOP, CopterCommand::Idle, DT_S)
                    .touchdowns,
            );
        }
        // AND stops on the platform below it
        assert_eq!(touchdowns.len(), 1);
        assert!(touchdowns[0].on_platform);
        assert_eq!(world.copter().state.pos_m.z, 0.3);
        assert!(world.arm_copter().is_ok(), "arming on a surface is allowed");
    }

    #[test]
    fn rover_obstacle_collision_is_reported_once_with_its_clearance() {
        // GIVEN an obstacle of radius 0.3 m 2 m ahead of the rover (radius 0.25)
        let obstacle = Obstacle::permanent(Vector2::new(2.0, 0.0), 0.3);
        let mut world = World::new(WorldConfig {
            obstacles: vec![obstacle.clone()],
            ..WorldConfig::default()
        })
        .expect("valid world");
        assert!((world.min_clearance_m() - 1.45).abs() < 1e-12);
        // WHEN the rover drives through it at 0.5 m/s for 8 s
        let mut collisions = Vec::new();
        let mut min_seen_m = f64::INFINITY;
        for _ in 0..80 {
            let events = world.step(drive(0.5, 0.0), CopterCommand::Idle, DT_S);
            min_seen_m = min_seen_m.min(events.min_clearance_m);
            collisions.extend(events.collisions);
        }
        // THEN one collision started, and the deepest overlap is the sum of
        // the radii (the rover drove through the centre)
        assert_eq!(collisions.iter().filter(|c| c.started).count(), 1);
        assert!(collisions.len() > 1, "overlap lasts several steps");
        let deepest_m = collisions
            .iter()
            .map(|c| c.min_clearance_m)
            .fold(f64::INFINITY, f64::min);
        assert!((deepest_m + 0.55).abs() < 0.01, "{deepest_m}");
        assert_eq!(deepest_m, min_seen_m);
        // The rover ends at x ≈ 3.9 m, 1.9 m past the centre.
        let expected_m = (world.rover().state.pos_m - obstacle.centre_m).norm() - 0.55;
        assert!((world.min_clearance_m() - expected_m).abs() < 1e-12);
        assert!(world.min_clearance_m() > 0.0);
    }

    #[test]
    fn no_obstacles_means_infinite_clearance() {
        let mut world = World::new(WorldConfig::default()).expect("valid world");
        assert_eq!(world.min_clearance_m(), f64::INFINITY);
        let events = world.step(drive(0.3, 0.0), CopterCommand::Idle, DT_S);
        assert_eq!(events.min_clearance_m, f64::INFINITY);
        assert!(events.collisions.is_empty());
    }

    #[test]
    fn the_sensor_sees_obstacles_within_range() {
        let config = WorldConfig {
            obstacles: vec![
                Obstacle::permanent(Vector2::new(3.0, 0.0), 0.5),
                Obstacle::permanent(Vector2::new(0.0, 1.5), 0.5),
            ],
            ..WorldConfig::default()
        };
        let world = World::new(config.clone()).expect("valid world");
        let seen = world.obstacles_in_range(2.0);
        assert_eq!(seen.len(), 1);
        assert_eq!(seen[0].obstacle_index, 1);
        assert!((seen[0].distance_m - 1.0).abs() < 1e-12);
        assert!((seen[0].measured_centre_m - Vector2::new(0.0, 1.5)).norm() < 1e-12);
        let both = world.obstacles_in_range(2.5);
        assert_eq!(
            both.iter().map(|r| r.obstacle_index).collect::<Vec<_>>(),
            vec![1, 0]
        );
        assert!(world.obstacles_in_range(f64::NAN).is_empty());

        // With noise: repeatable per seed and step, different across steps.
        let noisy = |seed| {
            World::new(WorldConfig {
                sensor_noise: Some(SensorNoise {
                    seed,
                    distance_sigma_m: 0.05,
                }),
                ..config.clone()
            })
            .expect("valid world")
        };
        let (mut a, mut b) = (noisy(9), noisy(9));
        let first = a.obstacles_in_range(10.0);
        assert_eq!(first, a.obstacles_in_range(10.0));
        assert_eq!(first, b.obstacles_in_range(10.0));
        assert_ne!(first[0].distance_m, 1.0);
        a.step(RoverCommand::STOP, CopterCommand::Idle, DT_S);
        b.step(RoverCommand::STOP, CopterCommand::Idle, DT_S);
        let second = a.obstacles_in_range(10.0);
        assert_eq!(second, b.obstacles_in_range(10.0));
        assert_ne!(first[0].distance_m, second[0].distance_m);
    }

    #[test]
    fn an_obstacle_exists_only_in_its_time_window() {
        // GIVEN an obstacle 0.5 m ahead of the parked rover's body that is put
        // down at 1 s and taken away at 2 s, and a permanent one far away
        let window = Obstacle {
            appears_s: 1.0,
            disappears_s: Some(2.0),
            ..Obstacle::permanent(Vector2::new(1.0, 0.0), 0.25)
        };
        let far = Obstacle::permanent(Vector2::new(20.0, 0.0), 0.5);
        let mut world = World::new(WorldConfig {
            obstacles: vec![window.clone(), far],
            ..WorldConfig::default()
        })
        .expect("valid world");
        // The mission starts with the world.
        world.start_mission_clock();
        let far_clearance_m = 20.0 - 0.25 - 0.5;
        let seen_ids = |w: &World| -> Vec<usize> {
            w.obstacles_in_range(5.0)
                .iter()
                .map(|r| r.obstacle_index)
                .collect()
        };
        // THEN before 1 s the sensor and the clearance ignore it
        assert!(!window.present_at(0.999) && window.present_at(1.0));
        assert!(window.present_at(1.999) && !window.present_at(2.0));
        assert!(seen_ids(&world).is_empty());
        assert!((world.min_clearance_m() - far_clearance_m).abs() < 1e-12);
        let mut minima_m = Vec::new();
        // WHEN time runs to 3 s, in steps of 0.1 s
        for _ in 0..30 {
            let events = world.step(RoverCommand::STOP, CopterCommand::Idle, DT_S);
            let t_s = world.t_s();
            minima_m.push((t_s, events.min_clearance_m, seen_ids(&world)));
            if (1.05..1.95).contains(&t_s) {
                // THEN in the window it is seen (the far one out of range)
                // and is the nearest body, 0.5 m away
                assert_eq!(seen_ids(&world), vec![0], "at {t_s} s");
                assert!((world.min_clearance_m() - 0.5).abs() < 1e-12);
            } else if !(0.95..2.05).contains(&t_s) {
                // AND outside it, it is gone again
                assert!(seen_ids(&world).is_empty(), "at {t_s} s");
                assert!((world.min_clearance_m() - far_clearance_m).abs() < 1e-12);
            }
        }
        let in_window = minima_m.iter().filter(|(_, c, _)| (*c - 0.5).abs() < 1e-12);
        assert_eq!(in_window.count(), 10, "{minima_m:?}");
    }

    #[test]
    fn an_obstacle_put_down_on_the_rover_is_a_collision_only_while_it_stands() {
        // GIVEN the rover driving through where an obstacle will stand for 1 s
        let mut world = World::new(WorldConfig {
            obstacles: vec![Obstacle {
                appears_s: 2.0,
                disappears_s: Some(3.0),
                ..Obstacle::permanent(Vector2::new(1.25, 0.0), 0.3)
            }],
            ..WorldConfig::default()
        })
        .expect("valid world");
        world.start_mission_clock();
        // WHEN it drives at 0.5 m/s for 8 s (it is over the spot at 2-3 s)
        let mut collisions = Vec::new();
        for _ in 0..80 {
            collisions.extend(
                world
                    .step(drive(0.5, 0.0), CopterCommand::Idle, DT_S)
                    .collisions,
            );
        }
        // THEN the overlap starts when the obstacle appears, once, and no
        // overlap is reported outside the window
        assert!(!collisions.is_empty());
        assert_eq!(collisions.iter().filter(|c| c.started).count(), 1);
        assert!(
            collisions
                .iter()
                .all(|c| (2.0..3.0 + 1e-9).contains(&c.t_s)),
            "{collisions:?}"
        );
        assert!((collisions[0].t_s - 2.0).abs() < 0.011, "{collisions:?}");
        // AND a window driven through while the obstacle is away is harmless
        let mut early = World::new(WorldConfig {
            obstacles: vec![Obstacle {
                appears_s: 20.0,
                disappears_s: None,
                ..Obstacle::permanent(Vector2::new(1.25, 0.0), 0.3)
            }],
            ..WorldConfig::default()
        })
        .expect("valid world");
        early.start_mission_clock();
        for _ in 0..80 {
            let events = early.step(drive(0.5, 0.0), CopterCommand::Idle, DT_S);
            assert!(events.collisions.is_empty());
            assert_eq!(events.min_clearance_m, f64::INFINITY);
        }
    }

    #[test]
    fn windows_run_on_the_mission_clock_not_on_world_time() {
        // GIVEN an obstacle 0.5 m ahead of the parked rover that appears at
        // mission time 1 s, in a world whose mission starts at world time 3 s
        let mut world = World::new(WorldConfig {
            obstacles: vec![Obstacle {
                appears_s: 1.0,
                ..Obstacle::permanent(Vector2::new(1.0, 0.0), 0.25)
            }],
            ..WorldConfig::default()
        })
        .expect("valid world");
        let seen = |w: &World| !w.obstacles_in_range(5.0).is_empty();
        // WHEN world time passes the window's start before the mission
        for _ in 0..30 {
            world.step(RoverCommand::STOP, CopterCommand::Idle, DT_S);
            // THEN it is not there: mission time is still 0
            assert!(!seen(&world), "at world {} s", world.t_s());
            assert_eq!(world.mission_t_s(), 0.0);
        }
        world.start_mission_clock();
        assert_eq!(world.mission_clock_start_s(), Some(world.t_s()));
        let mut first_seen_s = None;
        for _ in 0..30 {
            world.step(RoverCommand::STOP, CopterCommand::Idle, DT_S);
            if seen(&world) && first_seen_s.is_none() {
                first_seen_s = Some(world.mission_t_s());
            }
        }
        // AND it appears 1 s of mission time after the start
        let first = first_seen_s.expect("seen");
        assert!((first - 1.0).abs() < 1e-9, "{first}");
        assert!((world.min_clearance_m() - 0.5).abs() < 1e-12);
    }

    #[test]
    fn one_who_gives_way_stops_short_of_a_parked_rover_then_walks_round_it() {
        use crate::physics::motion::MotionKind;
        // GIVEN a parked rover at the origin and a person (0.25 m) walking
        // at it along x from 4 m at 0.5 m/s, giving way; and a blind one
        let walker = |gives_way: bool| Obstacle {
            motion: Motion {
                kind: MotionKind::Line {
                    velocity_mps: Vector2::new(-0.5, 0.0),
                },
                gives_way,
                ..Motion::default()
            },
            ..Obstacle::permanent(Vector2::new(4.0, 0.0), 0.25)
        };
        let run = |gives_way: bool| {
            let mut world = World::new(WorldConfig {
                obstacles: vec![walker(gives_way)],
                ..WorldConfig::default()
            })
            .expect("valid world");
            world.start_mission_clock();
            let mut truth = Truth::default();
            let mut closest_m = f64::INFINITY;
            let mut stood_s = 0.0;
            let mut last = Vector2::new(4.0, 0.0);
            for _ in 0..300 {
                truth.record(&world.step(RoverCommand::STOP, CopterCommand::Idle, DT_S));
                let c = world.obstacles_now().next().unwrap().centre_m;
                closest_m = closest_m.min(c.norm() - 0.25 - 0.25);
                if (c - last).norm() < 1e-9 {
                    stood_s += DT_S;
                }
                last = c;
            }
            (truth, closest_m, stood_s, last)
        };
        // WHEN 30 s pass
        let (truth, closest_m, stood_s, end) = run(true);
        // THEN it never comes within GIVE_WAY_M (less a sub-step), stands
        // for GIVE_WAY_STAND_S, steps aside until its way clears the rover
        // by GIVE_WAY_M, and walks on past it; its trail is the world's
        assert_eq!(truth.collisions, 0);
        assert!(closest_m > GIVE_WAY_M - 0.01, "{closest_m}");
        assert!(
            (stood_s - GIVE_WAY_STAND_S).abs() < 0.15,
            "stood {stood_s} s"
        );
        let way_clear_m = 0.25 + 0.25 + GIVE_WAY_M;
        assert!(
            end.y.abs() >= way_clear_m - 0.01 && end.y.abs() < way_clear_m + 0.05,
            "{end:?}"
        );
        assert!(end.x < -2.0, "walked on to {end:?}");
        let trail = &truth.obstacle_trails[0];
        assert!(trail.len() >= 290, "{}", trail.len());
        assert!(
            trail.iter().any(|p| p[2].abs() > 1.0),
            "the trail is the world's, aside included"
        );
        // AND a blind one walks into the rover
        let (blind, _, _, _) = run(false);
        assert_eq!(blind.collisions, 1);
    }

    #[test]
    fn a_moving_obstacle_is_sensed_measured_and_hit_where_it_is_now() {
        use crate::physics::motion::MotionKind;
        // GIVEN a parked rover at the origin (body 0.25 m) and a 0.25 m
        // obstacle walking towards it along x from 4 m at 0.5 m/s, from
        // mission time 1 s
        let obstacle = Obstacle {
            motion: Motion {
                kind: MotionKind::Line {
                    velocity_mps: Vector2::new(-0.5, 0.0),
                },
                start_after_s: 1.0,
                ..Motion::default()
            },
            ..Obstacle::permanent(Vector2::new(4.0, 0.0), 0.25)
        };
        let track = obstacle.track(0, 0).expect("valid");
        let mut world = World::new(WorldConfig {
            obstacles: vec![obstacle],
            ..WorldConfig::default()
        })
        .expect("valid world");
        // Before the mission clock it stands at its start point.
        for _ in 0..20 {
            world.step(RoverCommand::STOP, CopterCommand::Idle, DT_S);
        }
        let now: Vec<ObstacleNow> = world.obstacles_now().collect();
        assert_eq!(now[0].centre_m, Vector2::new(4.0, 0.0));
        assert!(now[0].present);
        world.start_mission_clock();
        // WHEN 5 s of mission pass
        let mut collisions = Vec::new();
        for _ in 0..50 {
            collisions.extend(
                world
                    .step(RoverCommand::STOP, CopterCommand::Idle, DT_S)
                    .collisions,
            );
        }
        // THEN it has walked 2 m (4 s of motion): centre at 2 m, the
        // sensor's reading, its measured centre and the clearance agree
        let t_s = world.mission_t_s();
        assert!((t_s - 5.0).abs() < 1e-9);
        let want = Vector2::new(2.0, 0.0);
        assert!((track.centre_at(t_s) - want).norm() < 1e-9);
        let reading = world.obstacles_in_range(5.0)[0];
        assert!((reading.centre_m - want).norm() < 1e-9);
        assert!((reading.measured_centre_m - want).norm() < 1e-9);
        assert!((reading.distance_m - 1.75).abs() < 1e-9);
        assert!((world.min_clearance_m() - 1.5).abs() < 1e-9);
        assert!(collisions.is_empty());
        // AND when it reaches the rover, it collides (once)
        for _ in 0..40 {
            collisions.extend(
                world
                    .step(RoverCommand::STOP, CopterCommand::Idle, DT_S)
                    .collisions,
            );
        }
        assert_eq!(collisions.iter().filter(|c| c.started).count(), 1);
        // Contact when the centre is 0.5 m away: 7 s of motion, mission 8 s.
        let start_s = world.mission_clock_start_s().expect("started");
        let contact_s = collisions[0].t_s - start_s;
        assert!((contact_s - 8.0).abs() < 0.011, "{contact_s}");
    }

    #[test]
    fn bad_world_config_is_refused_by_name() {
        let err = World::new(WorldConfig {
            platform: Platform {
                radius_m: -0.1,
                ..Platform::default()
            },
            ..WorldConfig::default()
        })
        .unwrap_err();
        assert!(err.to_string().contains("platform.radius_m"), "{err}");
        let err = World::new(WorldConfig {
            obstacles: vec![Obstacle::permanent(Vector2::new(f64::NAN, 0.0), 1.0)],
            ..WorldConfig::default()
        })
        .unwrap_err();
        assert!(err.to_string().contains("obstacle.centre_m.x"), "{err}");
        let err = World::new(WorldConfig {
            obstacles: vec![Obstacle {
                appears_s: 5.0,
                disappears_s: Some(5.0),
                ..Obstacle::permanent(Vector2::new(1.0, 0.0), 1.0)
            }],
            ..WorldConfig::default()
        })
        .unwrap_err();
        assert!(err.to_string().contains("obstacle.disappears_s"), "{err}");
        let err = World::new(WorldConfig {
            obstacles: vec![Obstacle {
                appears_s: f64::INFINITY,
                ..Obstacle::permanent(Vector2::new(1.0, 0.0), 1.0)
            }],
            ..WorldConfig::default()
        })
        .unwrap_err();
        assert!(err.to_string().contains("obstacle.appears_s"), "{err}");
    }
}
