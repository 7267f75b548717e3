//! What every stage of a run reads and changes: the mission, each vehicle's
//! link (what is known of it, its command queue, its limits), the mission
//! frame, the perception source, the estimates, and the actions handed out.
//!
//! In: the stages' requests (send this, say that, queue that command). Out:
//! [`Action`]s in order. The stages own their own progress; this owns what
//! outlives a stage.

use super::commands::CommandQueue;
use super::estimate::Estimate;
use super::events::{Event, EventKind};
use super::operator::Operator;
use super::perception::Perception;
use super::view::VehicleView;
use super::{Action, LinkId, Program, RefusedFrames, SupervisorConfig, HEARTBEAT_PERIOD_S};
use crate::core::control::UavTrajectory;
use crate::core::frames::Enu;
use crate::executor::identify::Record;
use crate::executor::outcome::{PerVehicle, Vehicle};
use crate::link::codec::{
    self, CommandRequest, EncodeError, MavMessage, SetpointLimits, Target, TrajectoryTarget,
};
use crate::link::frame::MissionFrame;
use crate::mission::Mission;
use std::collections::VecDeque;

/// One vehicle's link as the supervisor holds it.
#[derive(Debug, Clone)]
pub(super) struct VehicleLink {
    pub view: VehicleView,
    pub commands: CommandQueue,
    /// What the encoder lets through to it.
    pub limits: SetpointLimits,
    /// Its system and autopilot component.
    pub target: Target,
}

/// Frames each link's signing refused, by link.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct RefusedByLink {
    pub ugv: Option<RefusedFrames>,
    pub uav: Option<RefusedFrames>,
    pub perception: Option<RefusedFrames>,
    pub gcs: Option<RefusedFrames>,
}

impl RefusedByLink {
    pub fn get_mut(&mut self, link: LinkId) -> &mut Option<RefusedFrames> {
        match link {
            LinkId::Ugv => &mut self.ugv,
            LinkId::Uav => &mut self.uav,
            LinkId::Perception => &mut self.perception,
            LinkId::Gcs => &mut self.gcs,
        }
    }

    pub fn of(&self, v: Vehicle) -> Option<RefusedFrames> {
        match v {
            Vehicle::Ugv => self.ugv,
            Vehicle::Uav => self.uav,
        }
    }
}

/// The state every stage shares.
#[derive(Debug, Clone)]
pub(super) struct Context {
    pub program: Program,
    pub mission: Mission,
    pub config: SupervisorConfig,
    pub vehicles: PerVehicle<VehicleLink>,
    /// The mission frame, once the UGV's origin anchored it.
    pub frame: Option<MissionFrame>,
    pub perception: Perception,
    pub estimate: Estimate,
    pub refused: RefusedByLink,
    pub actions: VecDeque<Action>,
    /// Run time (vehicle s), never decreasing.
    pub now_s: f64,
    pub next_heartbeat_s: f64,
    /// Events are stamped in run time from here: 0 during the start-up, the
    /// mission's start once flying, the safe end's start after a start-up.
    pub events_zero_s: f64,
    /// Run time of the first control step, once flying began.
    pub mission_start_s: Option<f64>,
    /// An identification's records, kept once its flight is over.
    pub identify_records: Vec<Record>,
    /// The operator's ground stations.
    pub operator: Operator,
}

impl Context {
    pub fn view(&self, v: Vehicle) -> &VehicleView {
        &self.vehicles[v].view
    }

    /// Whether the run uses vehicle `v` (`tandem identify` flies the UAV alone).
    pub fn uses(&self, v: Vehicle) -> bool {
        v == Vehicle::Uav || self.program == Program::Mission
    }

    /// The vehicles the run uses.
    pub fn used(&self) -> Vec<Vehicle> {
        Vehicle::BOTH
            .into_iter()
            .filter(|v| self.uses(*v))
            .collect()
    }

    /// Our HEARTBEAT on every link used, once a period.
    pub fn heartbeat(&mut self) {
        if self.now_s < self.next_heartbeat_s {
            return;
        }
        self.next_heartbeat_s = self.now_s + HEARTBEAT_PERIOD_S;
        let hb = codec::encode_controller_heartbeat(self.config.controller_kind);
        for v in self.used() {
            self.send(v, hb.clone());
        }
        self.send_gcs(hb);
    }

    pub fn send(&mut self, v: Vehicle, msg: MavMessage) {
        self.vehicles[v].view.counters.sent += 1;
        self.actions.push_back(Action::Send {
            link: v.into(),
            msg,
        });
    }

    /// Queues a command for `v` (sent when its queue is free).
    pub fn command(&mut self, v: Vehicle, request: CommandRequest) {
        self.vehicles[v].commands.push(request);
    }

    /// Sends what the command queues have due now.
    pub fn poll_commands(&mut self) {
        for v in Vehicle::BOTH {
            let link = &mut self.vehicles[v];
            if let Some(msg) = link.commands.poll(self.now_s, &link.view) {
                self.send(v, msg);
            }
        }
    }

    /// Drops every queued command and what finished of them: they belong
    /// to a stage that is over.
    pub fn clear_commands(&mut self) {
        for (_, link) in self.vehicles.iter_mut() {
            link.commands.clear();
            while link.commands.take_finished().is_some() {}
        }
    }

    /// The run time of an event happening now.
    pub fn event_time(&self) -> f64 {
        self.now_s - self.events_zero_s
    }

    pub fn event(&mut self, kind: EventKind) {
        let t_s = self.event_time();
        self.event_at(t_s, kind);
    }

    pub fn event_at(&mut self, t_s: f64, kind: EventKind) {
        let event = Event { t_s, kind };
        self.show_event(&event);
        self.actions.push_back(Action::Event(event));
    }

    // ---- setpoints: encoded within the link limits, or refused ----------

    pub fn send_ugv_setpoint(&mut self, speed_mps: f64, turn_rate_radps: f64) {
        let link = &self.vehicles.ugv;
        match codec::encode_ugv_setpoint(link.target, speed_mps, turn_rate_radps, &link.limits) {
            Ok(msg) => self.send(Vehicle::Ugv, msg),
            Err(e) => self.refused_setpoint(Vehicle::Ugv, e),
        }
    }

    pub fn send_uav_velocity(&mut self, velocity: Enu, yaw_rate_radps: f64) {
        let link = &self.vehicles.uav;
        match codec::encode_uav_velocity(link.target, velocity, yaw_rate_radps, &link.limits) {
            Ok(msg) => self.send(Vehicle::Uav, msg),
            Err(e) => self.refused_setpoint(Vehicle::Uav, e),
        }
    }

    pub fn send_uav_hover(&mut self) {
        self.send_uav_velocity(Enu::default(), 0.0);
    }

    /// A trajectory target for the UAV: where it should really be (the
    /// UGV's frame), given to its autopilot in its own source's frame (the
    /// estimated offset between the two sources put back on).
    pub fn send_uav_trajectory(&mut self, t: &UavTrajectory) {
        let (Some(frame), Some(origin)) = (self.frame, self.vehicles.uav.view.ekf_origin) else {
            return self.send_uav_hover();
        };
        let in_uav_source = if self.mission.relative.estimates() {
            Enu(t.position_enu().0 + self.estimate.offset().0)
        } else {
            t.position_enu()
        };
        let target = TrajectoryTarget {
            position_ned: frame.mission_to_local(&origin.value, in_uav_source),
            velocity: t.velocity_enu(),
            acceleration: t.acceleration_enu(),
            yaw_enu_rad: t.yaw_rad,
            yaw_rate_enu_radps: t.yaw_rate_radps,
        };
        let link = &self.vehicles.uav;
        match codec::encode_uav_trajectory(link.target, &target, &link.limits) {
            Ok(msg) => self.send(Vehicle::Uav, msg),
            Err(e) => {
                self.refused_setpoint(Vehicle::Uav, e);
                self.send_uav_hover();
            }
        }
    }

    fn refused_setpoint(&mut self, v: Vehicle, e: EncodeError) {
        self.vehicles[v].view.counters.refused_by_encoder += 1;
        self.event(EventKind::SetpointRefused {
            vehicle: v,
            error: e.to_string(),
        });
    }
}
