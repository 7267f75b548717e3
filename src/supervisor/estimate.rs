//! Where the vehicles are, as the controller should believe it: each
//! position report through its vehicle's smoother, the offset between the
//! two vehicles' position sources (measured on the platform before the
//! flight, and from landing-target sightings), and the observation the
//! executor steps on, with each report carried to the tick.
//!
//! In: the vehicles' views (updated by [`super::intake`]), the mission frame
//! and run time. Out: the [`Observation`] of a control step; the offset the
//! UAV's targets are shifted by. Each report is estimated on once, after
//! the frame that brings it; the tick only reads the estimates.

use super::context::Context;
use super::view::At;
use super::PREDICT_MAX_S;
use crate::core::control::{LandedState, UavState, UgvState};
use crate::core::frames::{wrap_pi, Enu, Frd};
use crate::core::relative::{sighting_body_frd, OffsetEstimate, PositionSmoother};
use crate::executor::outcome::{PerVehicle, Vehicle};
use crate::executor::{self, Observation, OffsetSense, SeenObstacle, UavReport};
use crate::link::codec::{LandingTargetFrame, LandingTargetReport};
use crate::link::frame::MissionFrame;
use crate::mission::{Mission, UavStart};

/// Without EXTENDED_SYS_STATE, an armed UAV higher than this (m) counts as
/// flying.
const FLYING_WITHOUT_LANDED_STATE_M: f64 = 0.5;

/// The estimates a run keeps.
#[derive(Debug, Clone)]
pub(super) struct Estimate {
    /// The offset between the UAV's and the UGV's position sources.
    relative: OffsetEstimate,
    /// The UAV report last taken as a pre-flight measurement (its time).
    preflight_sampled_s: Option<f64>,
    /// The pre-flight measurements end when the UAV first arms.
    preflight_open: bool,
    /// Whether the landing target was in sight at the last sighting check.
    pub target_in_sight: bool,
    /// Each vehicle's position smoothed with its velocity
    /// (`relative.smoothing_s`), and the report time it is of.
    smoothers: PerVehicle<PositionSmoother>,
    smoothed: PerVehicle<Option<At<Enu>>>,
}

impl Estimate {
    pub fn new(m: &Mission) -> Estimate {
        Estimate {
            relative: OffsetEstimate::new(m.relative.model),
            preflight_sampled_s: None,
            preflight_open: true,
            target_in_sight: false,
            smoothers: PerVehicle::from_fn(|_| PositionSmoother::new(m.relative.smoothing_s)),
            smoothed: PerVehicle::default(),
        }
    }

    /// The UAV's source minus the UGV's (m).
    pub fn offset(&self) -> Enu {
        self.relative.offset()
    }

    pub fn relative(&self) -> &OffsetEstimate {
        &self.relative
    }

    /// The offset estimate carried to `now_s`.
    pub fn predict(&mut self, now_s: f64) {
        self.relative.predict(now_s);
    }
}

impl Context {
    /// After each frame: a position report not yet through its vehicle's
    /// smoother goes through (a report that came before the UGV's origin
    /// does once the origin comes), and before the flight the UAV's newest
    /// report on the platform is a pre-flight offset measurement (once the
    /// UGV's pose is known). Each report is taken once.
    pub fn update_estimates(&mut self) {
        for v in Vehicle::BOTH {
            self.smooth_position(v);
        }
        self.sample_preflight_offset();
    }

    fn smooth_position(&mut self, v: Vehicle) {
        let Some(report) = self.view(v).local_position else {
            return;
        };
        if self.estimate.smoothed[v].is_some_and(|s| s.at_s == report.at_s) {
            return;
        }
        let Some(frame) = self.frame_or_provisional() else {
            return;
        };
        let view = self.view(v);
        let (Some(pos), Some(vel)) = (view.position_in(&frame), view.velocity_enu()) else {
            return;
        };
        let e = &mut self.estimate;
        let value = e.smoothers[v].report(report.at_s, pos, vel);
        e.smoothed[v] = Some(At {
            value,
            at_s: report.at_s,
        });
    }

    /// Before the UAV first arms, with it on the platform: each new UAV
    /// report is a measurement of the offset between the two sources.
    fn sample_preflight_offset(&mut self) {
        if !self.estimate.preflight_open
            || !self.mission.relative.estimates()
            || self.mission.uav.start != UavStart::Platform
            || !self.uses(Vehicle::Ugv)
        {
            return;
        }
        if self.view(Vehicle::Uav).armed() == Some(true) {
            self.estimate.preflight_open = false;
        }
        let uav = self.view(Vehicle::Uav);
        if !self.estimate.preflight_open
            || matches!(
                uav.landed(),
                Some(LandedState::InAir | LandedState::Takeoff)
            )
        {
            return;
        }
        let Some(report) = uav.local_position else {
            return;
        };
        if self.estimate.preflight_sampled_s == Some(report.at_s) || uav.implausible.is_some() {
            return;
        }
        let Some(frame) = self.frame_or_provisional() else {
            return;
        };
        let (Some(uav_pos), Some(top)) =
            (uav.position_in(&frame), self.platform_top_by_ugv(&frame))
        else {
            return;
        };
        self.estimate.preflight_sampled_s = Some(report.at_s);
        self.estimate.relative.preflight(self.now_s, uav_pos, top);
    }

    /// A LANDING_TARGET from the UAV (its camera or companion): the
    /// platform's marker seen from the UAV is a measurement of the offset.
    pub fn on_landing_target(&mut self, t: &LandingTargetReport) {
        if !self.mission.relative.uses_target() {
            return;
        }
        let sighting = match t.position_body_frd_m {
            Some(p) => Some(p),
            None if t.frame == LandingTargetFrame::BodyFrd => sighting_body_frd(
                false,
                true,
                [0.0; 3],
                t.angle_x_rad,
                t.angle_y_rad,
                t.distance_m,
            ),
            None => None,
        };
        let (Some(sighting), Some(frame)) = (sighting, self.frame) else {
            return;
        };
        let now = self.now_s;
        let uav = self.view(Vehicle::Uav);
        let (Some(att), Some(pos), Some(lp)) = (
            uav.attitude,
            self.position_of(Vehicle::Uav, &frame),
            uav.local_position,
        ) else {
            return;
        };
        let vel = uav.velocity_enu().unwrap_or_default();
        let uav_now = Enu(pos.0 + vel.0 * (now - lp.at_s).clamp(0.0, PREDICT_MAX_S));
        let [forward, right, down] = sighting;
        let from_uav = Frd::new(forward, right, down).to_enu(
            att.value.roll_rad,
            att.value.pitch_rad,
            att.value.yaw_ned,
        );
        let Some(platform) = self.platform_top_by_ugv(&frame) else {
            return;
        };
        self.estimate
            .relative
            .target(now, uav_now, from_uav, platform);
    }

    /// A vehicle's position in the mission frame: smoothed when the mission
    /// smooths and the smoother has the newest report.
    pub fn position_of(&self, v: Vehicle, frame: &MissionFrame) -> Option<Enu> {
        let view = self.view(v);
        let at_s = view.local_position?.at_s;
        match self.estimate.smoothed[v] {
            Some(s) if s.at_s == at_s && self.mission.relative.smoothing_s > 0.0 => Some(s.value),
            _ => view.position_in(frame),
        }
    }

    /// The UGV's report carried to now, in the mission frame: pose, speed
    /// along its heading and turn rate.
    pub fn ugv_now(&self, frame: &MissionFrame) -> Option<UgvState> {
        let ugv = self.view(Vehicle::Ugv);
        let age = |at_s: f64| (self.now_s - at_s).clamp(0.0, PREDICT_MAX_S);
        let vel = ugv.velocity_enu().unwrap_or_default();
        let turn = ugv.yaw_rate_enu_radps().unwrap_or(0.0);
        let pos =
            Enu(self.position_of(Vehicle::Ugv, frame)?.0 + vel.0 * age(ugv.local_position?.at_s));
        let yaw = wrap_pi(ugv.yaw_enu()?.0 + turn * age(ugv.attitude?.at_s));
        Some(UgvState {
            position: Enu::new(pos.0.x, pos.0.y, 0.0),
            yaw_rad: yaw,
            speed_mps: vel.0.x * yaw.cos() + vel.0.y * yaw.sin(),
            turn_rate_radps: turn,
        })
    }

    /// The mission frame, or before it is anchored the UGV's origin's.
    fn frame_or_provisional(&self) -> Option<MissionFrame> {
        self.frame
            .or_else(|| MissionFrame::new(self.view(Vehicle::Ugv).ekf_origin?.value).ok())
    }

    /// Where the platform's top is by the UGV's report (mission frame).
    fn platform_top_by_ugv(&self, frame: &MissionFrame) -> Option<Enu> {
        let ugv = self.ugv_now(frame)?;
        let c = executor::platform_centre(&self.mission, &ugv);
        Some(Enu::new(c.x, c.y, self.mission.world.platform.height_m))
    }

    /// The telemetry as the executor's observation at mission time `t_s`,
    /// each report carried to now at its own velocity (never further than
    /// [`PREDICT_MAX_S`]: older reports are the freshness failsafe's).
    pub fn observe(&self, frame: &MissionFrame, t_s: f64) -> Option<Observation> {
        let uav = self.view(Vehicle::Uav);
        let now = self.now_s;
        let age = |at_s: f64| (now - at_s).clamp(0.0, PREDICT_MAX_S);
        let ugv = self.ugv_now(frame)?;
        let uav_vel = uav.velocity_enu().unwrap_or_default();
        let uav_rate = uav.yaw_rate_enu_radps().unwrap_or(0.0);
        let uav_reported =
            Enu(self.position_of(Vehicle::Uav, frame)?.0
                + uav_vel.0 * age(uav.local_position?.at_s));
        // In the UGV's frame: the offset between the two sources taken off.
        let estimates = self.mission.relative.estimates();
        let uav_pos = if estimates {
            self.estimate.relative.correct(uav_reported)
        } else {
            uav_reported
        };
        let uav_yaw = wrap_pi(uav.yaw_enu()?.0 + uav_rate * age(uav.attitude?.at_s));
        let armed = uav.armed() == Some(true);
        let landed =
            uav.landed()
                .unwrap_or(if armed && uav_pos.up() > FLYING_WITHOUT_LANDED_STATE_M {
                    LandedState::InAir
                } else {
                    LandedState::OnGround
                });
        Some(Observation {
            t_s,
            ugv,
            uav: UavReport {
                state: UavState {
                    position: uav_pos,
                    velocity: uav_vel,
                    yaw_rad: uav_yaw,
                    yaw_rate_radps: uav_rate,
                },
                armed,
                landed,
            },
            obstacles_seen: self.obstacles_seen(t_s),
            offset: if estimates {
                let r = &self.estimate.relative;
                OffsetSense {
                    offset_m: r.offset(),
                    sigma_h_m: r.sigma_h_m(),
                    target_age_s: r.last_target_t_s().map(|t| now - t),
                }
            } else {
                OffsetSense::default()
            },
        })
    }

    /// The fresh obstacle reports, stamped in mission time.
    fn obstacles_seen(&self, t_s: f64) -> Vec<SeenObstacle> {
        let now = self.now_s;
        self.perception
            .fresh(now)
            .map(|o| SeenObstacle {
                centre_m: o.value.centre_m,
                // Mission time of the report: its age before this observation.
                t_s: t_s - (now - o.at_s),
                r_avd_m: None,
                may_move: o.value.may_move(),
                swing_m: o.value.swing_m,
            })
            .collect()
    }
}
