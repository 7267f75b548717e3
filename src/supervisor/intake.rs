//! Frames in: each decoded message to the view of the vehicle that sent it,
//! obstacle reports to the perception source, acks to the command queue,
//! STATUSTEXTs to the events, the parameters the start-up reads to the
//! view; counted per link.
//!
//! In: a frame, the link it came on, run time. Out: the views, the
//! perception store and the estimates brought up to date.

use super::context::Context;
use super::events::{printable, EventKind};
use super::view::At;
use super::{LinkId, RefusedFrames, SAID_MAX_CHARS};
use crate::executor::outcome::Vehicle;
use crate::link::codec::{self, Decoded, Heartbeat, MavMessage, AUTOPILOT_COMPONENT_ID};
use crate::link::signing::Refusal;
use mavlink::{MavHeader, Message};

impl Context {
    /// The vehicle with system id `sysid`, if it is one of ours.
    fn vehicle_of_sysid(&self, sysid: u32) -> Option<Vehicle> {
        if sysid == u32::from(self.mission.ugv.system_id) {
            Some(Vehicle::Ugv)
        } else if sysid == u32::from(self.mission.uav.system_id) {
            Some(Vehicle::Uav)
        } else {
            None
        }
    }

    fn counters(&mut self, link: LinkId) -> &mut super::view::LinkCounters {
        match link {
            LinkId::Ugv => &mut self.vehicles.ugv.view.counters,
            LinkId::Uav => &mut self.vehicles.uav.view.counters,
            LinkId::Perception => &mut self.perception.counters,
            LinkId::Gcs => &mut self.operator.counters,
        }
    }

    pub fn on_undecodable(&mut self, link: LinkId) {
        self.counters(link).undecodable += 1;
    }

    pub fn on_refused(&mut self, link: LinkId, refusal: Refusal) {
        self.counters(link).refused_by_signing += 1;
        let now = self.now_s;
        match self.refused.get_mut(link) {
            Some(r) => {
                r.count += 1;
                r.last = refusal;
            }
            slot @ None => {
                *slot = Some(RefusedFrames {
                    first_s: now,
                    last: refusal,
                    count: 1,
                });
                self.event(EventKind::FramesRefused { link, refusal });
            }
        }
    }

    pub fn on_frame(&mut self, link: LinkId, header: &MavHeader, msg: &MavMessage) {
        // A ground station's frames are the operator's, never telemetry.
        if link == LinkId::Gcs {
            self.counters(link).received += 1;
            return self.on_gcs_frame(header, msg);
        }
        self.take_frame(link, header, msg);
        self.update_estimates();
    }

    fn take_frame(&mut self, link: LinkId, header: &MavHeader, msg: &MavMessage) {
        self.counters(link).received += 1;
        let sender = self.vehicle_of_sysid(header.system_id);
        let decoded = codec::decode(msg);
        if let Ok(Some(d)) = &decoded {
            if self.is_perception_frame(link, header, sender)
                && self.take_perception(link, header, sender, d)
            {
                self.counters(link).accepted += 1;
                return;
            }
        }
        let Some(vehicle) = sender else {
            self.counters(link).foreign += 1;
            return;
        };
        match decoded {
            Ok(Some(d)) => self.apply(vehicle, header, d),
            Ok(None) => self.vehicles[vehicle].view.counters.ignored += 1,
            Err(e) => {
                tracing::debug!(error = %e, %vehicle, "dropped a message");
                let view = &mut self.vehicles[vehicle].view;
                view.counters.rejected_values += 1;
                view.rejected.insert(
                    msg.message_id(),
                    At {
                        value: printable(&e.to_string(), 200),
                        at_s: self.now_s,
                    },
                );
            }
        }
    }

    /// Obstacles come from the perception source's system id, from the
    /// UGV's (a companion on the UGV shares its system id), or on the
    /// perception link.
    fn is_perception_frame(
        &self,
        link: LinkId,
        header: &MavHeader,
        sender: Option<Vehicle>,
    ) -> bool {
        link == LinkId::Perception
            || sender == Some(Vehicle::Ugv)
            || self
                .mission
                .perception
                .system_id
                .is_some_and(|id| u32::from(id) == header.system_id)
    }

    /// What the perception source says: its HEARTBEAT and its reports.
    /// True when the frame was the source's (and is taken).
    fn take_perception(
        &mut self,
        link: LinkId,
        header: &MavHeader,
        sender: Option<Vehicle>,
        decoded: &Decoded,
    ) -> bool {
        let now = self.now_s;
        match decoded {
            // A companion's own HEARTBEAT says the perception source is alive.
            Decoded::Heartbeat(hb)
                if header.component_id != AUTOPILOT_COMPONENT_ID
                    || link == LinkId::Perception
                    || hb.autopilot == codec::Autopilot::Invalid =>
            {
                self.perception.heard(now);
                // The UGV's autopilot heartbeat on the perception link is
                // still the UGV's.
                sender != Some(Vehicle::Ugv) || header.component_id != AUTOPILOT_COMPONENT_ID
            }
            Decoded::Obstacle(o) => {
                let ugv = &self.vehicles.ugv.view;
                self.perception.on_report(o, ugv, self.frame.as_ref(), now);
                true
            }
            Decoded::ObstacleSectors(o) => {
                let ugv = &self.vehicles.ugv.view;
                let radius_m = self.mission.perception.obstacle_radius_m;
                self.perception
                    .on_sectors(o, ugv, self.frame.as_ref(), radius_m, now);
                true
            }
            _ => false,
        }
    }

    /// A decoded message from one of the vehicles.
    fn apply(&mut self, vehicle: Vehicle, header: &MavHeader, decoded: Decoded) {
        let now = self.now_s;
        let view = &mut self.vehicles[vehicle].view;
        view.counters.accepted += 1;
        match decoded {
            Decoded::Heartbeat(hb) => self.apply_heartbeat(vehicle, header, hb),
            Decoded::LocalPosition(p) => {
                let max_speed_mps = match vehicle {
                    Vehicle::Ugv => self.mission.ugv.max_speed_mps,
                    Vehicle::Uav => self
                        .mission
                        .uav
                        .max_speed_mps
                        .max(self.mission.uav.max_climb_mps),
                };
                // Once the vehicles fly, a teleport is lost telemetry for good.
                let in_flight = self.mission_start_s.is_some();
                view.apply_local_position(p, now, max_speed_mps, in_flight);
            }
            Decoded::Attitude(a) => {
                view.attitude = Some(At {
                    value: a,
                    at_s: now,
                })
            }
            Decoded::GlobalPosition(g) => {
                view.global_position = Some(At {
                    value: g,
                    at_s: now,
                })
            }
            Decoded::EkfOrigin(o) => view.apply_origin(o, now),
            Decoded::LandedState(l) => {
                view.landed_state = Some(At {
                    value: l,
                    at_s: now,
                })
            }
            Decoded::SysStatus(s) => {
                view.sys_status = Some(At {
                    value: s,
                    at_s: now,
                })
            }
            Decoded::EkfStatus(s) => {
                view.ekf_status = Some(At {
                    value: s,
                    at_s: now,
                })
            }
            Decoded::CommandAck(a) => {
                if a.target_system
                    .is_none_or(|id| id == self.config.our_system_id)
                {
                    let link = &mut self.vehicles[vehicle];
                    link.commands.on_ack(&a, now, &link.view);
                }
            }
            Decoded::StatusText(s) => {
                let text = printable(&s.text, SAID_MAX_CHARS);
                let severity = s.severity;
                view.push_status_text(s, now);
                self.event(EventKind::VehicleSaid {
                    vehicle,
                    severity,
                    text,
                });
            }
            // The UAV's camera (a companion sharing its system id).
            Decoded::LandingTarget(report) if vehicle == Vehicle::Uav => {
                self.on_landing_target(&report)
            }
            Decoded::LandingTarget(_) => {
                view.counters.accepted -= 1;
                view.counters.ignored += 1;
            }
            // The autopilot's own parameters, those the start-up reads.
            Decoded::ParamValue(p)
                if header.component_id == AUTOPILOT_COMPONENT_ID
                    && super::param_check::reads(&p.name) =>
            {
                view.params.insert(
                    p.name,
                    At {
                        value: p.value,
                        at_s: now,
                    },
                );
            }
            // Another component's, or one nobody asked for (a ground
            // station's parameter download passing through).
            Decoded::ParamValue(_) => {
                view.counters.accepted -= 1;
                view.counters.ignored += 1;
            }
            Decoded::Home(home) => {
                view.home = Some(At {
                    value: home,
                    at_s: now,
                });
                if vehicle == Vehicle::Uav {
                    self.watch_home(home);
                }
            }
            // From a system that is not the perception source.
            Decoded::Obstacle(_) | Decoded::ObstacleSectors(_) => {}
        }
    }

    /// Only the autopilot's HEARTBEAT says the mode: a companion or gimbal
    /// shares the system id.
    fn apply_heartbeat(&mut self, vehicle: Vehicle, header: &MavHeader, hb: Heartbeat) {
        let view = &mut self.vehicles[vehicle].view;
        if hb.autopilot == codec::Autopilot::Invalid
            || header.component_id != AUTOPILOT_COMPONENT_ID
        {
            view.counters.accepted -= 1;
            view.counters.ignored += 1;
            return;
        }
        view.heartbeat = Some(At {
            value: hb,
            at_s: self.now_s,
        });
    }
}
