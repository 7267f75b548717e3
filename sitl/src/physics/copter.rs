//! The multicopter: thesis model (2.8)–(2.11) behind a velocity-setpoint
//! autopilot, with an ArduCopter-like arm / take-off / land state machine.
//!
//! In: a [`CopterCommand`] (velocity setpoint in world ENU + yaw rate,
//! take-off, land, or nothing new), `arm()` / `disarm()`, and `dt_s`.
//! Out: the [`CopterState`] (world position / velocity, yaw, yaw rate,
//! armed, MAVLink-style landed state, what it touches).
//!
//! The model, read as DESIGN.md §1 says: per body axis the normalised
//! command is u = v_sp_body·K_even/K_odd clamped to [−1, 1] (the vehicle's
//! command saturation), and the body-frame acceleration is
//! K_odd·u − K_even·v_body; the body-to-world rotation by ψ is K_b of (2.11),
//! so the world acceleration is f1·u − f2·K_bᵀ·ẋ with f1, f2 of (2.10) —
//! the drag acts on the body-frame velocity, which makes the steady-state
//! world velocity equal the world setpoint at any heading. z uses K5, K6 and
//! the yaw rate K7, K8. Disarmed, the copter has no lift and falls
//! ballistically.
//!
//! Alone, [`Copter::step`] flies over flat ground at z = 0. The
//! [`super::world::World`] uses the same pieces to add the rover's platform.
//!
//! Known limitations: within one ≤ 10 ms sub-step the heading used for the
//! body-to-world rotation is frozen (first-order splitting); no wind, no
//! battery, no attitude; the copter is a point for contact, and on a surface
//! it sticks (no sliding) until it climbs away.

use nalgebra::{Vector2, Vector3};

use super::{finite, non_negative, positive, substeps, wrap_angle_rad, PhysicsError};

/// Standard gravity, m/s²: what a disarmed copter falls with.
pub const GRAVITY_MPS2: f64 = 9.80665;

/// A take-off ends (IN_AIR) once the copter is this close to its target
/// height, m.
pub const TAKEOFF_DONE_TOLERANCE_M: f64 = 0.05;

/// Thesis Table 1: K1..K8 identified for a Bebop 2.
pub const TABLE_1_K: [f64; 8] = [
    0.8417, 0.18227, 0.8354, 0.17095, 3.966, 4.001, 9.8524, 4.7295,
];

/// Copter model and autopilot parameters.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CopterParams {
    /// K1..K8 of the model (2.10): (K1, K2) body x, (K3, K4) body y,
    /// (K5, K6) z, (K7, K8) yaw. All > 0. Default: thesis Table 1.
    pub k: [f64; 8],
    /// Climb rate of a take-off, m/s.
    pub takeoff_climb_mps: f64,
    /// Descent rate of a LAND, m/s.
    pub land_descent_mps: f64,
    /// Continuous contact with no climb demand before the landed state
    /// becomes ON_GROUND, s.
    pub land_detect_s: f64,
    /// Radius of the copter's body, m.
    pub body_radius_m: f64,
    /// Disarm after this long ON_GROUND, s; `None` = never (the MAVLink
    /// stand-in may set it to mimic ArduCopter's auto-disarm).
    pub auto_disarm_s: Option<f64>,
}

impl Default for CopterParams {
    fn default() -> Self {
        Self {
            k: TABLE_1_K,
            takeoff_climb_mps: 0.8,
            land_descent_mps: 0.4,
            land_detect_s: 0.4,
            body_radius_m: 0.2,
            auto_disarm_s: None,
        }
    }
}

const K_NAMES: [&str; 8] = [
    "copter.k[0] (K1)",
    "copter.k[1] (K2)",
    "copter.k[2] (K3)",
    "copter.k[3] (K4)",
    "copter.k[4] (K5)",
    "copter.k[5] (K6)",
    "copter.k[6] (K7)",
    "copter.k[7] (K8)",
];

impl CopterParams {
    /// Checks every field; the error names the bad one.
    pub fn validate(&self) -> Result<(), PhysicsError> {
        for (name, k) in K_NAMES.iter().zip(self.k) {
            positive(name, k)?;
        }
        positive("copter.takeoff_climb_mps", self.takeoff_climb_mps)?;
        positive("copter.land_descent_mps", self.land_descent_mps)?;
        non_negative("copter.land_detect_s", self.land_detect_s)?;
        non_negative("copter.body_radius_m", self.body_radius_m)?;
        if let Some(t) = self.auto_disarm_s {
            non_negative("copter.auto_disarm_s", t)?;
        }
        Ok(())
    }

    /// Steady-state speed per unit command on each axis (x, y, z, yaw):
    /// K_odd / K_even. A setpoint beyond this saturates |u| = 1.
    pub fn max_rates(&self) -> [f64; 4] {
        [
            self.k[0] / self.k[1],
            self.k[2] / self.k[3],
            self.k[4] / self.k[5],
            self.k[6] / self.k[7],
        ]
    }
}

/// MAVLink MAV_LANDED_STATE; the discriminants are the MAVLink values.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[repr(u8)]
pub enum LandedState {
    OnGround = 1,
    InAir = 2,
    Takeoff = 3,
    Landing = 4,
}

/// What the copter touches.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum Contact {
    Airborne,
    Ground,
    /// The landing platform on the rover: the copter is carried.
    Platform,
}

/// Copter state in the world ENU frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CopterState {
    pub pos_m: Vector3<f64>,
    pub vel_mps: Vector3<f64>,
    /// Heading, counter-clockwise from east, in (−π, π].
    pub yaw_rad: f64,
    pub yaw_rate_radps: f64,
    pub armed: bool,
    pub landed_state: LandedState,
    pub contact: Contact,
}

/// One step's input to the copter's autopilot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CopterCommand {
    /// Nothing new: keep doing what it does (climbing, landing, or holding
    /// the last velocity setpoint — zero after a take-off). The setpoint
    /// timeout is the MAVLink layer's job: it sends a zero `Velocity`.
    Idle,
    /// Track a world ENU velocity and a yaw rate (GUIDED velocity control).
    /// Ignored if any value is not finite, while disarmed, and on a surface
    /// once landed (it needs a take-off; a pending take-off is cancelled).
    Velocity {
        vel_mps: Vector3<f64>,
        yaw_rate_radps: f64,
    },
    /// Climb to `altitude_m` above the surface it rests on (NAV_TAKEOFF).
    /// Ignored unless [`Copter::check_takeoff`] accepts it.
    Takeoff { altitude_m: f64 },
    /// Descend at `land_descent_mps` with zero horizontal setpoint until
    /// touchdown.
    Land,
}

/// Why the autopilot refuses a request (the MAVLink layer turns these into
/// COMMAND_ACK results).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CopterRefusal {
    #[error("arming refused: the copter is airborne at z = {z_m:.2} m; land it first")]
    ArmWhileAirborne { z_m: f64 },
    #[error("take-off refused: the copter is disarmed; arm it first")]
    TakeoffDisarmed,
    #[error("take-off refused: the copter is already flying at z = {z_m:.2} m")]
    TakeoffWhileFlying { z_m: f64 },
    #[error("take-off refused: altitude {altitude_m} m; give a finite height above 0 m")]
    TakeoffAltitude { altitude_m: f64 },
}

/// A simulated multicopter.
#[derive(Debug, Clone, PartialEq)]
pub struct Copter {
    pub params: CopterParams,
    pub state: CopterState,
    /// Velocity setpoint being tracked, world ENU, m/s.
    setpoint_vel_mps: Vector3<f64>,
    setpoint_yaw_rate_radps: f64,
    /// Height at which the take-off in progress ends, m.
    takeoff_target_z_m: Option<f64>,
    /// Continuous contact without climb demand, s (land detector).
    contact_s: f64,
    /// Time spent armed and ON_GROUND, s (auto-disarm).
    on_ground_s: f64,
}

impl Copter {
    /// A copter from a full state; the state must be finite.
    pub fn new(params: CopterParams, state: CopterState) -> Result<Self, PhysicsError> {
        params.validate()?;
        for (name, v) in [
            ("copter.pos_m.x", state.pos_m.x),
            ("copter.pos_m.y", state.pos_m.y),
            ("copter.pos_m.z", state.pos_m.z),
            ("copter.vel_mps.x", state.vel_mps.x),
            ("copter.vel_mps.y", state.vel_mps.y),
            ("copter.vel_mps.z", state.vel_mps.z),
            ("copter.yaw_rad", state.yaw_rad),
            ("copter.yaw_rate_radps", state.yaw_rate_radps),
        ] {
            finite(name, v)?;
        }
        let state = CopterState {
            yaw_rad: wrap_angle_rad(state.yaw_rad),
            ..state
        };
        Ok(Self {
            params,
            state,
            setpoint_vel_mps: Vector3::zeros(),
            setpoint_yaw_rate_radps: 0.0,
            takeoff_target_z_m: None,
            contact_s: 0.0,
            on_ground_s: 0.0,
        })
    }

    /// A disarmed copter resting at `pos_m` on a surface of kind `contact`
    /// (Ground or Platform; Airborne is read as Ground).
    pub fn landed(
        params: CopterParams,
        pos_m: Vector3<f64>,
        yaw_rad: f64,
        contact: Contact,
    ) -> Result<Self, PhysicsError> {
        let contact = match contact {
            Contact::Airborne => Contact::Ground,
            other => other,
        };
        Self::new(
            params,
            CopterState {
                pos_m,
                vel_mps: Vector3::zeros(),
                yaw_rad,
                yaw_rate_radps: 0.0,
                armed: false,
                landed_state: LandedState::OnGround,
                contact,
            },
        )
    }

    /// An armed copter flying (IN_AIR) at `pos_m` with `vel_mps`, holding
    /// that velocity as its setpoint.
    pub fn flying(
        params: CopterParams,
        pos_m: Vector3<f64>,
        vel_mps: Vector3<f64>,
        yaw_rad: f64,
    ) -> Result<Self, PhysicsError> {
        let mut copter = Self::new(
            params,
            CopterState {
                pos_m,
                vel_mps,
                yaw_rad,
                yaw_rate_radps: 0.0,
                armed: true,
                landed_state: LandedState::InAir,
                contact: Contact::Airborne,
            },
        )?;
        copter.setpoint_vel_mps = vel_mps;
        Ok(copter)
    }

    /// The velocity setpoint (world ENU, m/s) and yaw rate being tracked.
    pub fn setpoint(&self) -> (Vector3<f64>, f64) {
        (self.setpoint_vel_mps, self.setpoint_yaw_rate_radps)
    }

    /// Arms the motors; refused while airborne. Arming an armed copter is a
    /// no-op.
    pub fn arm(&mut self) -> Result<(), CopterRefusal> {
        if self.state.contact == Contact::Airborne && !self.state.armed {
            return Err(CopterRefusal::ArmWhileAirborne {
                z_m: self.state.pos_m.z,
            });
        }
        if !self.state.armed {
            self.state.armed = true;
            self.state.landed_state = LandedState::OnGround;
            self.clear_setpoint();
            self.on_ground_s = 0.0;
        }
        Ok(())
    }

    /// Stops the motors: on a surface it stays there (ON_GROUND); in the air
    /// it falls.
    pub fn disarm(&mut self) {
        self.state.armed = false;
        self.clear_setpoint();
        if self.state.contact != Contact::Airborne {
            self.state.landed_state = LandedState::OnGround;
        }
    }

    /// Whether a take-off to `altitude_m` would be accepted now.
    pub fn check_takeoff(&self, altitude_m: f64) -> Result<(), CopterRefusal> {
        if !self.state.armed {
            return Err(CopterRefusal::TakeoffDisarmed);
        }
        if self.state.contact == Contact::Airborne {
            return Err(CopterRefusal::TakeoffWhileFlying {
                z_m: self.state.pos_m.z,
            });
        }
        if !altitude_m.is_finite() || altitude_m <= 0.0 {
            return Err(CopterRefusal::TakeoffAltitude { altitude_m });
        }
        Ok(())
    }

    /// Advances the copter by `dt_s` over flat ground at z = 0 (sub-steps
    /// ≤ 10 ms). A non-finite or non-positive `dt_s` only latches `cmd`.
    pub fn step(&mut self, cmd: CopterCommand, dt_s: f64) {
        self.apply_command(cmd);
        let (n, h_s) = substeps(dt_s);
        for _ in 0..n {
            match self.state.contact {
                Contact::Airborne => {
                    self.fly(h_s);
                    if self.state.pos_m.z <= 0.0 {
                        self.touch_down(Contact::Ground, 0.0);
                        self.rest(h_s, Vector3::zeros(), 0.0);
                    }
                }
                _ => {
                    if self.wants_to_climb() {
                        self.fly(h_s);
                    }
                    if self.state.pos_m.z > 0.0 {
                        self.state.contact = Contact::Airborne;
                    } else {
                        self.state.pos_m.z = 0.0;
                        self.rest(h_s, Vector3::zeros(), 0.0);
                    }
                }
            }
        }
    }

    /// Latches a command into the autopilot (see [`CopterCommand`]).
    pub(crate) fn apply_command(&mut self, cmd: CopterCommand) {
        match cmd {
            CopterCommand::Idle => {}
            CopterCommand::Velocity {
                vel_mps,
                yaw_rate_radps,
            } => {
                let finite = vel_mps.iter().all(|v| v.is_finite()) && yaw_rate_radps.is_finite();
                if !finite || !self.state.armed {
                    return;
                }
                let on_surface = self.state.contact != Contact::Airborne;
                match self.state.landed_state {
                    // ArduCopter needs a take-off to leave the ground, and
                    // setpoints before lift-off cancel it.
                    LandedState::OnGround | LandedState::Takeoff if on_surface => {
                        self.state.landed_state = LandedState::OnGround;
                        self.takeoff_target_z_m = None;
                        self.clear_setpoint();
                    }
                    _ => {
                        self.state.landed_state = LandedState::InAir;
                        self.takeoff_target_z_m = None;
                        self.setpoint_vel_mps = vel_mps;
                        self.setpoint_yaw_rate_radps = yaw_rate_radps;
                    }
                }
            }
            CopterCommand::Takeoff { altitude_m } => {
                if self.check_takeoff(altitude_m).is_err() {
                    return;
                }
                self.state.landed_state = LandedState::Takeoff;
                self.takeoff_target_z_m = Some(self.state.pos_m.z + altitude_m);
                self.setpoint_vel_mps = Vector3::new(0.0, 0.0, self.params.takeoff_climb_mps);
                self.setpoint_yaw_rate_radps = 0.0;
                self.contact_s = 0.0;
                self.on_ground_s = 0.0;
            }
            CopterCommand::Land => {
                if !self.state.armed || self.state.landed_state == LandedState::OnGround {
                    return;
                }
                self.state.landed_state = LandedState::Landing;
                self.takeoff_target_z_m = None;
                self.setpoint_vel_mps = Vector3::new(0.0, 0.0, -self.params.land_descent_mps);
                self.setpoint_yaw_rate_radps = 0.0;
            }
        }
    }

    /// Whether the autopilot is pushing up (the only way off a surface).
    pub(crate) fn wants_to_climb(&self) -> bool {
        self.state.armed
            && self.state.landed_state != LandedState::OnGround
            && self.setpoint_vel_mps.z > 0.0
    }

    /// One sub-step of free flight: the model (2.8) when armed, a fall
    /// without lift when not.
    pub(crate) fn fly(&mut self, h_s: f64) {
        let s = &mut self.state;
        if s.armed {
            let k = &self.params.k;
            let (sin, cos) = s.yaw_rad.sin_cos();
            // World → body (K_bᵀ of 2.11) for the horizontal axes.
            let to_body =
                |w: Vector2<f64>| Vector2::new(cos * w.x + sin * w.y, -sin * w.x + cos * w.y);
            let v_body = to_body(s.vel_mps.xy());
            let sp_body = to_body(self.setpoint_vel_mps.xy());
            let (vx, dx) = axis_step(v_body.x, sp_body.x, k[0], k[1], h_s);
            let (vy, dy) = axis_step(v_body.y, sp_body.y, k[2], k[3], h_s);
            let (vz, dz) = axis_step(s.vel_mps.z, self.setpoint_vel_mps.z, k[4], k[5], h_s);
            let (wz, dyaw) = axis_step(
                s.yaw_rate_radps,
                self.setpoint_yaw_rate_radps,
                k[6],
                k[7],
                h_s,
            );
            let to_world =
                |b: Vector2<f64>| Vector2::new(cos * b.x - sin * b.y, sin * b.x + cos * b.y);
            let v_world = to_world(Vector2::new(vx, vy));
            let d_world = to_world(Vector2::new(dx, dy));
            s.vel_mps = Vector3::new(v_world.x, v_world.y, vz);
            s.pos_m += Vector3::new(d_world.x, d_world.y, dz);
            s.yaw_rate_radps = wz;
            s.yaw_rad = wrap_angle_rad(s.yaw_rad + dyaw);
        } else {
            s.pos_m += s.vel_mps * h_s - Vector3::z() * (0.5 * GRAVITY_MPS2 * h_s * h_s);
            s.vel_mps.z -= GRAVITY_MPS2 * h_s;
            s.yaw_rad = wrap_angle_rad(s.yaw_rad + s.yaw_rate_radps * h_s);
        }
        if s.landed_state == LandedState::Takeoff {
            if let Some(target_z_m) = self.takeoff_target_z_m {
                if s.pos_m.z >= target_z_m - TAKEOFF_DONE_TOLERANCE_M {
                    s.landed_state = LandedState::InAir;
                    self.takeoff_target_z_m = None;
                    self.clear_setpoint();
                }
            }
        }
    }

    /// The copter comes down on a surface at height `surface_z_m`.
    pub(crate) fn touch_down(&mut self, contact: Contact, surface_z_m: f64) {
        self.state.contact = contact;
        self.state.pos_m.z = surface_z_m;
        self.state.vel_mps.z = 0.0;
        self.contact_s = 0.0;
    }

    /// One sub-step resting on a surface that moves with `surface_vel_mps`
    /// and turns at `surface_yaw_rate_radps`; runs the land detector and
    /// the auto-disarm timer. The caller places the position.
    pub(crate) fn rest(
        &mut self,
        h_s: f64,
        surface_vel_mps: Vector3<f64>,
        surface_yaw_rate_radps: f64,
    ) {
        self.state.vel_mps = surface_vel_mps;
        self.state.yaw_rate_radps = surface_yaw_rate_radps;
        if self.wants_to_climb() {
            self.contact_s = 0.0;
        } else {
            self.contact_s += h_s;
        }
        if self.state.landed_state != LandedState::OnGround
            && self.contact_s >= self.params.land_detect_s
        {
            self.state.landed_state = LandedState::OnGround;
            self.takeoff_target_z_m = None;
            self.clear_setpoint();
            self.on_ground_s = 0.0;
        }
        if self.state.armed && self.state.landed_state == LandedState::OnGround {
            self.on_ground_s += h_s;
            if let Some(limit_s) = self.params.auto_disarm_s {
                if self.on_ground_s >= limit_s {
                    self.disarm();
                }
            }
        }
    }

    fn clear_setpoint(&mut self) {
        self.setpoint_vel_mps = Vector3::zeros();
        self.setpoint_yaw_rate_radps = 0.0;
    }
}

/// One axis of (2.8) over `h_s` with the command held: u = sp·k_even/k_odd
/// clamped to [−1, 1], v̇ = k_odd·u − k_even·v, solved exactly (stable for
/// any K). Returns (new rate, distance covered).
fn axis_step(v: f64, setpoint: f64, k_odd: f64, k_even: f64, h_s: f64) -> (f64, f64) {
    let u = (setpoint * k_even / k_odd).clamp(-1.0, 1.0);
    let v_ss = k_odd * u / k_even;
    let decay = (-k_even * h_s).exp();
    let v_new = v_ss + (v - v_ss) * decay;
    let distance = v_ss * h_s + (v - v_ss) * (1.0 - decay) / k_even;
    (v_new, distance)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hovering(yaw_rad: f64) -> Copter {
        Copter::flying(
            CopterParams::default(),
            Vector3::new(0.0, 0.0, 50.0),
            Vector3::zeros(),
            yaw_rad,
        )
        .expect("default params")
    }

    fn velocity(x: f64, y: f64, z: f64, yaw_rate_radps: f64) -> CopterCommand {
        CopterCommand::Velocity {
            vel_mps: Vector3::new(x, y, z),
            yaw_rate_radps,
        }
    }

    #[test]
    fn steady_state_speed_equals_the_setpoint_on_each_axis() {
        // Slowest axis: 1/K2 ≈ 5.5 s; 80 s is ~15 time constants.
        for (check, wanted) in [
            [0.5, 0.0, 0.0, 0.0],
            [0.0, -0.4, 0.0, 0.0],
            [0.0, 0.0, 0.3, 0.0],
            [0.0, 0.0, 0.0, 0.7],
        ]
        .into_iter()
        .enumerate()
        {
            let mut c = hovering(0.0);
            let cmd = velocity(wanted[0], wanted[1], wanted[2], wanted[3]);
            for _ in 0..800 {
                c.step(cmd, 0.1);
            }
            let actual = [
                c.state.vel_mps.x,
                c.state.vel_mps.y,
                c.state.vel_mps.z,
                c.state.yaw_rate_radps,
            ];
            for axis in 0..4 {
                assert!(
                    (actual[axis] - wanted[axis]).abs() < 1e-4,
                    "axis {axis} of test {check}: {} vs {}",
                    actual[axis],
                    wanted[axis]
                );
            }
        }
    }

    #[test]
    fn acceleration_never_exceeds_k_odd() {
        // GIVEN a copter at rest at a skewed heading, WHEN asked for far
        // more than it can do on every axis, THEN |u| = 1 bounds the
        // body-frame acceleration by K_odd.
        let yaw_rad = 0.6;
        let mut c = hovering(yaw_rad);
        let k = c.params.k;
        let cmd = velocity(100.0, -100.0, 100.0, 0.0);
        let h_s = 0.01;
        let mut last = c.state.vel_mps;
        let mut max_seen = [0.0f64; 3];
        for _ in 0..300 {
            c.step(cmd, h_s);
            let a = (c.state.vel_mps - last) / h_s;
            last = c.state.vel_mps;
            let (sin, cos) = yaw_rad.sin_cos();
            let a_body = [cos * a.x + sin * a.y, -sin * a.x + cos * a.y, a.z];
            for axis in 0..3 {
                max_seen[axis] = max_seen[axis].max(a_body[axis].abs());
            }
        }
        assert!(
            max_seen[0] <= k[0] + 1e-9 && max_seen[0] > 0.9 * k[0],
            "{max_seen:?}"
        );
        assert!(
            max_seen[1] <= k[2] + 1e-9 && max_seen[1] > 0.9 * k[2],
            "{max_seen:?}"
        );
        assert!(
            max_seen[2] <= k[4] + 1e-9 && max_seen[2] > 0.5 * k[4],
            "{max_seen:?}"
        );
        // And the speed saturates at K_odd/K_even.
        for _ in 0..800 {
            c.step(cmd, 0.1);
        }
        assert!((c.state.vel_mps.z - k[4] / k[5]).abs() < 1e-6);
        let mut y = hovering(0.0);
        let mut last_rate = 0.0;
        for _ in 0..100 {
            y.step(velocity(0.0, 0.0, 0.0, 50.0), h_s);
            assert!((y.state.yaw_rate_radps - last_rate) / h_s <= k[6] + 1e-9);
            last_rate = y.state.yaw_rate_radps;
        }
    }

    #[test]
    fn a_world_setpoint_gives_the_same_world_velocity_at_any_heading() {
        let cmd = velocity(0.3, 0.4, -0.1, 0.0);
        let mut finals = Vec::new();
        for yaw_rad in [0.0, 1.0, -2.5, std::f64::consts::PI] {
            let mut c = hovering(yaw_rad);
            for _ in 0..800 {
                c.step(cmd, 0.1);
            }
            assert!((c.state.yaw_rad - wrap_angle_rad(yaw_rad)).abs() < 1e-12);
            finals.push(c.state.vel_mps);
        }
        for v in &finals {
            assert!((v - Vector3::new(0.3, 0.4, -0.1)).norm() < 1e-4, "{v:?}");
        }
    }

    #[test]
    fn nan_commands_are_ignored() {
        let mut c = hovering(0.0);
        c.step(velocity(0.5, 0.0, 0.0, 0.0), 1.0);
        let before = c.setpoint();
        c.step(velocity(f64::NAN, 0.0, 0.0, 0.0), 1.0);
        c.step(velocity(0.0, 0.0, 0.0, f64::INFINITY), 1.0);
        c.step(
            CopterCommand::Takeoff {
                altitude_m: f64::NAN,
            },
            1.0,
        );
        c.step(CopterCommand::Idle, f64::NAN);
        assert_eq!(c.setpoint(), before);
        let s = c.state;
        assert!(s
            .pos_m
            .iter()
            .chain(s.vel_mps.iter())
            .all(|v| v.is_finite()));
        assert!(s.yaw_rad.is_finite() && s.yaw_rate_radps.is_finite());
        assert!(c.state.vel_mps.x > 0.0);
    }

    #[test]
    fn takeoff_climbs_to_the_target_and_reports_in_air() {
        // GIVEN an armed copter on the ground
        let mut c = Copter::landed(
            CopterParams::default(),
            Vector3::new(1.0, 2.0, 0.0),
            0.0,
            Contact::Ground,
        )
        .expect("default params");
        assert!(c.check_takeoff(1.0).is_err(), "disarmed");
        c.arm().expect("on the ground");
        // WHEN a velocity setpoint arrives first, THEN it stays down
        c.step(velocity(0.0, 0.0, 1.0, 0.0), 1.0);
        assert_eq!(c.state.pos_m.z, 0.0);
        assert_eq!(c.state.landed_state, LandedState::OnGround);
        // WHEN it is told to take off to 2 m
        c.step(CopterCommand::Takeoff { altitude_m: 2.0 }, 0.1);
        assert_eq!(c.state.landed_state, LandedState::Takeoff);
        assert_eq!(c.state.contact, Contact::Airborne);
        let mut steps = 0;
        while c.state.landed_state == LandedState::Takeoff && steps < 200 {
            c.step(CopterCommand::Idle, 0.1);
            steps += 1;
        }
        // THEN it is IN_AIR within 5 cm of 2 m, having gone straight up
        assert_eq!(c.state.landed_state, LandedState::InAir);
        assert!(c.state.pos_m.z >= 1.95, "z {}", c.state.pos_m.z);
        assert!((c.state.pos_m.xy() - Vector2::new(1.0, 2.0)).norm() < 1e-9);
        assert!(c.check_takeoff(1.0).is_err(), "already flying");
    }

    #[test]
    fn land_descends_to_touchdown_and_detects_on_ground() {
        let mut c = Copter::flying(
            CopterParams::default(),
            Vector3::new(0.0, 0.0, 1.0),
            Vector3::zeros(),
            0.0,
        )
        .expect("default params");
        c.step(CopterCommand::Land, 0.1);
        assert_eq!(c.state.landed_state, LandedState::Landing);
        for _ in 0..60 {
            c.step(CopterCommand::Idle, 0.1);
        }
        assert_eq!(c.state.contact, Contact::Ground);
        assert_eq!(c.state.pos_m.z, 0.0);
        assert_eq!(c.state.landed_state, LandedState::OnGround);
        assert!(c.state.armed, "no auto-disarm by default");
    }

    #[test]
    fn auto_disarm_after_touchdown_when_configured() {
        let params = CopterParams {
            auto_disarm_s: Some(1.0),
            ..CopterParams::default()
        };
        let mut c = Copter::flying(params, Vector3::new(0.0, 0.0, 0.2), Vector3::zeros(), 0.0)
            .expect("valid");
        c.step(CopterCommand::Land, 3.0);
        assert_eq!(c.state.landed_state, LandedState::OnGround);
        assert!(!c.state.armed);
    }

    #[test]
    fn disarmed_in_the_air_it_falls() {
        // GIVEN a hovering copter at 50 m
        let mut c = hovering(0.0);
        // WHEN the motors stop
        c.disarm();
        c.step(CopterCommand::Idle, 1.0);
        // THEN it falls freely, and arming is refused on the way down
        assert!((c.state.pos_m.z - (50.0 - 0.5 * GRAVITY_MPS2)).abs() < 1e-6);
        assert!((c.state.vel_mps.z + GRAVITY_MPS2).abs() < 1e-6);
        assert!(matches!(
            c.arm(),
            Err(CopterRefusal::ArmWhileAirborne { .. })
        ));
        c.step(velocity(0.0, 0.0, 1.0, 0.0), 5.0);
        assert_eq!(c.state.contact, Contact::Ground);
        assert_eq!(c.state.pos_m.z, 0.0);
    }

    #[test]
    fn bad_params_are_refused_by_name() {
        let mut params = CopterParams::default();
        params.k[5] = 0.0;
        let err = Copter::landed(params, Vector3::zeros(), 0.0, Contact::Ground).unwrap_err();
        assert!(err.to_string().contains("K6"), "{err}");
    }

    #[test]
    fn landed_state_has_mavlink_values() {
        assert_eq!(LandedState::OnGround as u8, 1);
        assert_eq!(LandedState::InAir as u8, 2);
        assert_eq!(LandedState::Takeoff as u8, 3);
        assert_eq!(LandedState::Landing as u8, 4);
    }
}
