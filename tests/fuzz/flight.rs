//! A flight in lockstep that hostile frames can be fed into: the mission's
//! supervisor against tandem-sitl's sans-IO vehicles, one physics step at a
//! time, every frame delivered at once (no link model). Every frame the
//! supervisor sends is checked on its way out: finite, within the link's
//! limits ([`check_sent`]).
//!
//! `Flight` is `Clone`: a flight is started once and each fuzz case goes on
//! from a copy of it.

use mavlink::dialects::ardupilotmega as apm;
use mavlink::error::MessageReadError;
use mavlink::{MavHeader, MavlinkReader, Message};
use tandem::executor::outcome::Vehicle;
use tandem::link::codec::{SetpointLimits, MAX_LOCAL_POSITION_M};
use tandem::mission::Mission;
use tandem::supervisor::{
    link_limits, Action, Input, LinkId, RunEnd, Supervisor, SupervisorConfig,
};
use tandem_sitl::config::{VehicleId, PHYSICS_STEP_S};
use tandem_sitl::vehicle::companion::COMPANION_COMPONENT_ID;
use tandem_sitl::vehicle::{Sim, COMPONENT_ID};

/// Relative slack on the limits: the encoder checks in f64 and sends f32.
const F32_SLACK: f64 = 1e-5;

fn sitl_id(v: Vehicle) -> VehicleId {
    match v {
        Vehicle::Ugv => VehicleId::Ugv,
        Vehicle::Uav => VehicleId::Uav,
    }
}

#[derive(Debug, Clone)]
pub struct Flight {
    pub sup: Supervisor,
    pub sim: Sim,
    /// The link limits of the UGV and the UAV.
    limits: [SetpointLimits; 2],
    ids: [u8; 2],
    /// How the run ended, once it has.
    pub end: Option<RunEnd>,
    /// Frames the supervisor sent (all checked).
    pub sent: u64,
}

fn over(value: f64, limit: f64) -> bool {
    value.is_nan() || value.abs() > limit * (1.0 + F32_SLACK)
}

/// Whether a frame the supervisor sends on `link` is finite and within the
/// limits of the vehicle it is for.
pub fn check_sent(
    link: LinkId,
    msg: &apm::MavMessage,
    limits: &[SetpointLimits; 2],
    ids: [u8; 2],
) -> Result<(), String> {
    let name = msg.message_name();
    let bad = |what: String| Err(format!("sent {name} on {link:?} with {what}: {msg:?}"));
    let vehicle = link.vehicle();
    match msg {
        apm::MavMessage::HEARTBEAT(_) => Ok(()),
        apm::MavMessage::COMMAND_LONG(c) => {
            let p = [
                c.param1, c.param2, c.param3, c.param4, c.param5, c.param6, c.param7,
            ];
            if let Some(i) = p.iter().position(|x| !x.is_finite()) {
                return bad(format!("param{} = {}", i + 1, p[i]));
            }
            if let Some(v) = vehicle {
                let i = usize::from(v == Vehicle::Uav);
                if c.target_system != ids[i] {
                    return bad(format!(
                        "target system {} (the {v} is {})",
                        c.target_system, ids[i]
                    ));
                }
                if c.command == apm::MavCmd::MAV_CMD_NAV_TAKEOFF
                    && !(c.param7 > 0.0 && f64::from(c.param7) <= limits[i].max_altitude_m)
                {
                    return bad(format!("take-off altitude {}", c.param7));
                }
            }
            Ok(())
        }
        apm::MavMessage::SET_POSITION_TARGET_LOCAL_NED(sp) => {
            let fields = [
                ("x", sp.x),
                ("y", sp.y),
                ("z", sp.z),
                ("vx", sp.vx),
                ("vy", sp.vy),
                ("vz", sp.vz),
                ("afx", sp.afx),
                ("afy", sp.afy),
                ("afz", sp.afz),
                ("yaw", sp.yaw),
                ("yaw_rate", sp.yaw_rate),
            ];
            if let Some((f, v)) = fields.iter().find(|(_, v)| !v.is_finite()) {
                return bad(format!("{f} = {v}"));
            }
            let Some(v) = vehicle else {
                return bad("a setpoint on the perception link".to_string());
            };
            let i = usize::from(v == Vehicle::Uav);
            let l = &limits[i];
            if sp.target_system != ids[i] {
                return bad(format!(
                    "target system {} (the {v} is {})",
                    sp.target_system, ids[i]
                ));
            }
            let (vx, vy, vz) = (f64::from(sp.vx), f64::from(sp.vy), f64::from(sp.vz));
            if over(vx.hypot(vy), l.max_speed_mps) {
                return bad(format!("speed {} over {}", vx.hypot(vy), l.max_speed_mps));
            }
            if over(f64::from(sp.yaw_rate), l.max_turn_rate_radps) {
                return bad(format!("yaw rate over {}", l.max_turn_rate_radps));
            }
            if v == Vehicle::Uav {
                let vertical = if vz < 0.0 {
                    l.max_climb_mps
                } else {
                    l.max_descent_mps
                };
                if over(vz, vertical) {
                    return bad(format!("vertical speed over {vertical}"));
                }
                let a = (f64::from(sp.afx).powi(2)
                    + f64::from(sp.afy).powi(2)
                    + f64::from(sp.afz).powi(2))
                .sqrt();
                if over(a, l.max_accel_mps2) {
                    return bad(format!("acceleration {a} over {}", l.max_accel_mps2));
                }
                if over(f64::from(sp.x), MAX_LOCAL_POSITION_M)
                    || over(f64::from(sp.y), MAX_LOCAL_POSITION_M)
                {
                    return bad("a position beyond MAX_LOCAL_POSITION_M".to_string());
                }
                if -f64::from(sp.z) > l.max_altitude_m * (1.0 + F32_SLACK) {
                    return bad(format!("altitude over {}", l.max_altitude_m));
                }
            } else if vz != 0.0 || vy != 0.0 {
                return bad("a sideways or vertical UGV velocity".to_string());
            }
            Ok(())
        }
        // The UAV's home moved to the platform: only to the UAV, a real
        // place, a finite altitude.
        apm::MavMessage::COMMAND_INT(c) if c.command == apm::MavCmd::MAV_CMD_DO_SET_HOME => {
            if vehicle != Some(Vehicle::Uav) || c.target_system != ids[1] {
                return bad(format!("DO_SET_HOME to system {}", c.target_system));
            }
            if c.x.unsigned_abs() > 900_000_000 || c.y.unsigned_abs() > 1_800_000_000 {
                return bad(format!("home at {} / {} degE7", c.x, c.y));
            }
            if !c.z.is_finite() || c.frame != apm::MavFrame::MAV_FRAME_GLOBAL {
                return bad(format!("home altitude {} in {:?}", c.z, c.frame));
            }
            Ok(())
        }
        // The start-up reads the GCS-failsafe parameters: only of the two
        // vehicles, by name, a name from the README's table (4.7 or older),
        // FS_ACTION of the rover alone.
        apm::MavMessage::PARAM_REQUEST_READ(r) => {
            const KNOWN: [&str; 7] = [
                "MAV_GCS_SYSID",
                "SYSID_MYGCS",
                "MAV_OPTIONS",
                "SYSID_ENFORCE",
                "FS_GCS_ENABLE",
                "FS_GCS_TIMEOUT",
                "FS_ACTION",
            ];
            let Some(v) = vehicle else {
                return bad("a parameter read off the vehicles' links".to_string());
            };
            let i = usize::from(v == Vehicle::Uav);
            if r.target_system != ids[i] || r.target_component != 1 {
                return bad(format!(
                    "target {}/{} (the {v} is {}/1)",
                    r.target_system, r.target_component, ids[i]
                ));
            }
            let name = r.param_id.to_str().unwrap_or("");
            if r.param_index != -1 || !KNOWN.contains(&name) {
                return bad(format!("parameter {name:?} index {}", r.param_index));
            }
            if name == "FS_ACTION" && v != Vehicle::Ugv {
                return bad("FS_ACTION (ArduRover's) asked of the copter".to_string());
            }
            Ok(())
        }
        _ => bad("a message this check does not know: add its limits here".to_string()),
    }
}

impl Flight {
    /// The mission's supervisor and simulated vehicles; `Err` when the
    /// simulator cannot build the mission's world.
    pub fn new(m: &Mission) -> Result<Flight, String> {
        let config = tandem::run::lockstep::sitl_config_for(
            m,
            &tandem::run::lockstep::SimOptions::default(),
        );
        let sim = Sim::new(&config.sim).map_err(|e| e.to_string())?;
        let mut sup = Supervisor::new(m.clone(), SupervisorConfig::default());
        sup.handle(0.0, Input::Tick);
        let (ugv, uav) = link_limits(m);
        Ok(Flight {
            sup,
            sim,
            limits: [ugv, uav],
            ids: [m.ugv.system_id, m.uav.system_id],
            end: None,
            sent: 0,
        })
    }

    /// Hands the supervisor's actions out: frames are checked, then go to
    /// the vehicles at once.
    fn carry_out(&mut self) -> Result<(), String> {
        let ours = MavHeader {
            system_id: u32::from(SupervisorConfig::default().our_system_id),
            component_id: SupervisorConfig::default().our_component_id,
            sequence: 0,
        };
        while let Some(action) = self.sup.poll_action() {
            match action {
                Action::Send { link, msg } => {
                    check_sent(link, &msg, &self.limits, self.ids)?;
                    self.sent += 1;
                    if let Some(v) = link.vehicle() {
                        self.sim.receive(sitl_id(v), &ours, &msg);
                    }
                }
                Action::Finished(end) => self.end = Some(end),
                Action::Step(_) | Action::Event(_) => {}
            }
        }
        Ok(())
    }

    /// One physics step: the supervisor's frames out, physics, the
    /// vehicles' frames in, a tick when it is due.
    pub fn step(&mut self) -> Result<(), String> {
        self.carry_out()?;
        self.sim.step(PHYSICS_STEP_S);
        let t = self.sim.t_s();
        for v in Vehicle::BOTH {
            let id = sitl_id(v);
            let companion = match v {
                Vehicle::Ugv => self.sim.drain_companion(),
                Vehicle::Uav => Vec::new(),
            };
            let from_vehicle = self.sim.drain(id).into_iter().map(|m| (COMPONENT_ID, m));
            let from_companion = companion.into_iter().map(|m| (COMPANION_COMPONENT_ID, m));
            for (component_id, msg) in from_vehicle.chain(from_companion) {
                let header = MavHeader {
                    system_id: u32::from(self.sim.system_id(id)),
                    component_id,
                    sequence: 0,
                };
                self.sup.handle(
                    t,
                    Input::Frame {
                        link: v.into(),
                        header: &header,
                        msg: &msg,
                    },
                );
            }
        }
        if t >= self.sup.next_deadline_s() {
            self.sup.handle(t, Input::Tick);
        }
        self.carry_out()
    }

    /// Steps until `done` or `max_s` of sim time have passed; true if done.
    pub fn run_until(
        &mut self,
        max_s: f64,
        done: impl Fn(&Flight) -> bool,
    ) -> Result<bool, String> {
        let until_s = self.sim.t_s() + max_s;
        while self.sim.t_s() < until_s {
            if done(self) {
                return Ok(true);
            }
            self.step()?;
        }
        Ok(done(self))
    }

    /// Feeds the frames of `bytes` to the supervisor as arriving on `link`.
    pub fn feed(&mut self, link: LinkId, bytes: &[u8]) -> usize {
        let t = self.sim.t_s();
        let mut reader = MavlinkReader::new(bytes);
        let mut frames = 0;
        loop {
            match reader.read_any_message::<apm::MavMessage>() {
                Ok((header, msg)) => {
                    frames += 1;
                    self.sup.handle(
                        t,
                        Input::Frame {
                            link,
                            header: &header,
                            msg: &msg,
                        },
                    );
                }
                Err(MessageReadError::Parse(_)) => self.sup.handle(t, Input::Undecodable { link }),
                Err(MessageReadError::Io(_)) => break,
            }
        }
        frames
    }

    /// What the supervisor holds of each vehicle is finite.
    pub fn check_views(&self) -> Result<(), String> {
        for v in Vehicle::BOTH {
            let view = self.sup.view(v);
            if let (Some(frame), true) = (self.sup.frame(), view.ekf_origin.is_some()) {
                if let Some(p) = view.position_in(frame) {
                    if !p.0.iter().all(|x| x.is_finite()) {
                        return Err(format!("{v} position {p:?}"));
                    }
                }
            }
            if let Some(vel) = view.velocity_enu() {
                if !vel.0.iter().all(|x| x.is_finite()) {
                    return Err(format!("{v} velocity {vel:?}"));
                }
            }
            if let Some(y) = view.yaw_enu() {
                if !y.0.is_finite() {
                    return Err(format!("{v} yaw {}", y.0));
                }
            }
        }
        Ok(())
    }
}
