//! The landing phase, by stage: align with the phase's landing formation
//! until the UAV is within `landing_tolerance_m` of it for
//! `landing_settle_s`, then an aligned descent over the platform centre
//! (horizontal offset held, rotating with the UGV), touchdown when the UAV
//! reports it is on the ground, then disarm. A descent that drifts off the
//! platform near touchdown climbs back and aligns again (a missed approach)
//! instead of landing beside the UGV; with a landing target, a descent whose
//! offset is uncertain holds at `relative.safe_height_m` for the target
//! (searching) and climbs back to align if it stays unseen.
//!
//! In, each step ([`LandInput`]): the observation, the mission, the landing
//! formation's goal, the platform centre, the UGV's control point h1, the
//! period, and for a moving landing whether the path ahead is gentle
//! ([`straight_ahead`]). Out ([`LandOut`]): the controller's shape goal (the
//! formation, or a descent relative to the platform), the UAV action
//! (disarm or nothing), whether contact with the platform was seen, and
//! whether the landing is done or has failed.

use super::decision::{Stage, UavAction};
use super::observation::{Observation, UavReport};
use super::outcome::FailReason;
use super::takeoff::STAGE_TIMEOUT_S;
use crate::core::control::{LandedState, ShapeGoal};
use crate::core::frames::Enu;
use crate::mission::Mission;
use nalgebra::Vector2;

/// A descent whose horizontal offset exceeds this fraction of the platform
/// radius within [`MISSED_APPROACH_HEIGHT_M`] of the platform climbs back.
pub const MISSED_APPROACH_RADIUS_FRACTION: f64 = 0.6;
pub const MISSED_APPROACH_HEIGHT_M: f64 = 0.15;
/// The descending UAV has touched the platform when it is within this of the
/// platform's height (m, allows for GPS/baro height noise and landing gear)...
pub const CONTACT_HEIGHT_M: f64 = 0.12;
/// ... and moves up or down slower than this (m/s) ...
pub const CONTACT_SPEED_MPS: f64 = 0.08;
/// ... for this long (s).
pub const CONTACT_SETTLE_S: f64 = 0.2;
/// Above this (m) after a contact, the UAV has left the platform again.
pub const CONTACT_LOST_HEIGHT_M: f64 = 0.3;
/// The landing tolerance grows by its own size every this many seconds of
/// alignment (s)...
pub const ALIGN_WIDEN_S: f64 = 10.0;
/// ... up to this fraction of the platform radius.
pub const ALIGN_TOLERANCE_MAX_RADIUS_FRACTION: f64 = 0.4;
/// The descent pauses while the UAV moves over the ground faster than this
/// relative to the platform (m/s): it has not matched the UGV's motion.
pub const DESCENT_MATCH_SPEED_MPS: f64 = 0.3;
/// The landing-target guard acts this long of descent before the safe
/// height (s).
pub const GUARD_LOOKAHEAD_S: f64 = 1.0;
/// Holding for the landing target, the height above the platform returns
/// to `relative.safe_height_m` at this rate (1/s).
pub const SEARCH_HEIGHT_GAIN_PER_S: f64 = 1.0;
/// The descent pauses while the (filtered) horizontal offset from the
/// platform centre exceeds this many landing tolerances.
pub const DESCENT_PAUSE_TOLERANCE_FACTOR: f64 = 1.5;
/// Time constant of the landing-alignment error filter (s).
pub const ALIGN_FILTER_S: f64 = 0.5;
/// A moving landing waits at most this long for a gentle stretch of path (s).
pub const STRAIGHT_WAIT_S: f64 = 30.0;
const MIN_LOOKAHEAD_M: f64 = 0.5;
const LOOKAHEAD_STEP_M: f64 = 0.05;
/// The path ahead of a moving landing is looked at in at most this many
/// points (at [`LOOKAHEAD_STEP_M`]: 500 m, a descent of over 1000 s at
/// 0.5 m/s); a longer lookahead is sampled more coarsely, so that a
/// descent speed of 1e-300 m/s cannot make the check endless.
const MAX_LOOKAHEAD_SAMPLES: f64 = 10_000.0;

/// A landing under way: its stage and the timers and filters of its stages.
#[derive(Debug, Clone)]
pub(super) struct Landing {
    /// Aligning, Descending, Searching, TouchingDown or Disarming.
    stage: Stage,
    /// The landing's start (its timeout and the widening tolerance count from here).
    start_t_s: f64,
    aligned_since_t_s: Option<f64>,
    /// The low-passed distance to the landing formation while aligning.
    align_error_m: Option<f64>,
    /// Since when the descending UAV has rested at the platform's height.
    resting_since_t_s: Option<f64>,
    /// Since when the UAV has held for the landing target.
    searching_since_t_s: Option<f64>,
    /// The low-passed horizontal offset from the platform centre while
    /// descending.
    descent_offset_m: Option<f64>,
    /// The descent passed `relative.safe_height_m` with the offset certain:
    /// below it the marker may leave the camera's view (too close), and the
    /// estimate it left carries the touchdown.
    committed: bool,
}

/// What one landing step reads.
pub(super) struct LandInput<'a> {
    pub obs: &'a Observation,
    pub mission: &'a Mission,
    /// The landing formation's goal for this UGV pose.
    pub formation: ShapeGoal,
    /// The platform centre (world).
    pub centre: Vector2<f64>,
    /// The UGV's control point.
    pub h1: Enu,
    pub dt_s: f64,
    /// The UGV keeps moving during the landing.
    pub moving: bool,
    /// The path ahead is gentle enough to descend on ([`straight_ahead`]).
    pub straight: bool,
}

/// What one landing step decides.
#[derive(Debug, Clone)]
pub(super) struct LandOut {
    pub goal: ShapeGoal,
    pub action: UavAction,
    pub next: LandNext,
    /// The UAV's contact with the platform was seen on this step.
    pub contact: bool,
}

/// What a landing step asks of the executor besides its goal and action.
#[derive(Debug, Clone, PartialEq)]
pub(super) enum LandNext {
    Stay,
    /// Landed and disarmed: the next phase.
    Done,
    /// The landing took too long: the mission fails.
    Abort(FailReason),
}

/// How sure the offset between the position sources is, for the descent's
/// landing-target guard.
#[derive(Debug, Clone, Copy)]
struct Certainty {
    /// The mission uses a landing target: the last metres need the offset certain.
    guarded: bool,
    /// Its horizontal σ is within `relative.landing_sigma_m`.
    precise: bool,
    /// Precise, and the target seen within `relative.target_lost_s`.
    certain: bool,
}

impl LandOut {
    fn stay(goal: ShapeGoal) -> LandOut {
        LandOut {
            goal,
            action: UavAction::None,
            next: LandNext::Stay,
            contact: false,
        }
    }

    fn disarm(contact: bool) -> LandOut {
        LandOut {
            goal: ShapeGoal::None,
            action: UavAction::Disarm,
            next: LandNext::Stay,
            contact,
        }
    }
}

impl Landing {
    pub(super) fn new(t_s: f64) -> Landing {
        Landing {
            stage: Stage::Aligning,
            start_t_s: t_s,
            aligned_since_t_s: None,
            align_error_m: None,
            resting_since_t_s: None,
            searching_since_t_s: None,
            descent_offset_m: None,
            committed: false,
        }
    }

    pub(super) fn stage(&self) -> Stage {
        self.stage
    }

    /// One step of the landing.
    pub(super) fn step(&mut self, input: &LandInput) -> LandOut {
        let obs = input.obs;
        let rel = input.mission.relative;
        let precise = obs.offset.sigma_h_m <= rel.landing_sigma_m;
        let sure = Certainty {
            guarded: rel.uses_target(),
            precise,
            certain: precise
                && obs
                    .offset
                    .target_age_s
                    .is_some_and(|a| a <= rel.target_lost_s),
        };
        if self.start_t_s + STAGE_TIMEOUT_S * 2.0 < obs.t_s {
            return LandOut {
                goal: ShapeGoal::None,
                action: UavAction::None,
                next: LandNext::Abort(FailReason::LandingTimeout {
                    timeout_s: STAGE_TIMEOUT_S * 2.0,
                    stage: format!("{:?}", self.stage),
                }),
                contact: false,
            };
        }
        match self.stage {
            Stage::Aligning | Stage::Flying => self.align(input),
            Stage::Descending => self.descend(input, sure),
            Stage::Searching => self.search(input, sure),
            Stage::TouchingDown => self.touch_down(input),
            Stage::Disarming => {
                if !obs.uav.armed {
                    LandOut {
                        next: LandNext::Done,
                        ..LandOut::stay(ShapeGoal::None)
                    }
                } else {
                    LandOut::disarm(false)
                }
            }
            _ => LandOut::stay(ShapeGoal::None),
        }
    }

    /// Aligning: fly the landing formation until the UAV has held within
    /// the (widening) tolerance for `landing_settle_s`, and, landing on a
    /// moving UGV, the path ahead is gentle (or it has waited
    /// [`STRAIGHT_WAIT_S`]).
    fn align(&mut self, input: &LandInput) -> LandOut {
        let obs = input.obs;
        let c = &input.mission.controller;
        let platform = input.mission.world.platform;
        self.stage = Stage::Aligning;
        if let ShapeGoal::Formation {
            rho_m,
            alpha_rad,
            beta_rad,
            ..
        } = input.formation
        {
            let desired =
                input.h1.0 + crate::core::formation::shape_offset(rho_m, alpha_rad, beta_rad);
            // Low-passed, so position noise does not keep resetting
            // the settle timer; the descent still waits for a steady fit.
            let raw = (desired - obs.uav.state.position.0).norm();
            let k = (input.dt_s / ALIGN_FILTER_S).min(1.0);
            let error = match self.align_error_m {
                Some(e) => e + k * (raw - e),
                None => raw,
            };
            self.align_error_m = Some(error);
            // A noisy or late link may never hold the UAV within the
            // tolerance: widen it the longer the alignment takes, up
            // to a fraction of the platform radius (the descent's
            // missed-approach check still guards the touchdown).
            let waited_s = obs.t_s - self.start_t_s;
            let widest = ALIGN_TOLERANCE_MAX_RADIUS_FRACTION * platform.radius_m;
            let tolerance = (c.landing_tolerance_m * (1.0 + waited_s / ALIGN_WIDEN_S))
                .min(widest.max(c.landing_tolerance_m));
            if error <= tolerance {
                let since = *self.aligned_since_t_s.get_or_insert(obs.t_s);
                let settled = obs.t_s - since >= c.landing_settle_s;
                if settled && (!input.moving || waited_s > STRAIGHT_WAIT_S || input.straight) {
                    self.stage = Stage::Descending;
                }
            } else {
                self.aligned_since_t_s = None;
            }
        }
        LandOut::stay(input.formation)
    }

    /// Descending over the platform centre: holds for the landing target
    /// when the offset is uncertain near the safe height, sees contact,
    /// climbs back on a missed approach, and pauses while the UAV is off
    /// the centre or has not matched the platform's motion.
    fn descend(&mut self, input: &LandInput, sure: Certainty) -> LandOut {
        let obs = input.obs;
        let uav = &obs.uav;
        let m = input.mission;
        let c = &m.controller;
        let platform = m.world.platform;
        let rel = m.relative;
        let offset = input.centre - uav.state.position.xy();
        let height = uav.state.position.up() - platform.height_m;
        if sure.guarded && height <= rel.safe_height_m && sure.certain {
            self.committed = true;
        }
        // Above the commitment the marker must be in sight; below
        // it, the estimate precise enough.
        let holds = if self.committed {
            !sure.precise
        } else {
            !sure.certain
        };
        // Looked at a second of descent ahead: the reference runs up
        // to a carrot below the UAV, which must not pass the safe
        // height before the UAV stops.
        let ahead_m = height - m.uav.land_descent_mps * GUARD_LOOKAHEAD_S;
        if sure.guarded && holds && ahead_m <= rel.safe_height_m {
            tracing::warn!(
                "landing: the offset is uncertain (σ {:.2} m, target {}) at {height:.2} m: holding for the landing target",
                obs.offset.sigma_h_m,
                match obs.offset.target_age_s {
                    Some(a) => format!("last seen {a:.1} s ago"),
                    None => "never seen".into(),
                }
            );
            self.stage = Stage::Searching;
            self.searching_since_t_s = Some(obs.t_s);
            self.resting_since_t_s = None;
            self.committed = false;
        }
        if uav.landed == LandedState::OnGround {
            self.stage = Stage::Disarming;
            return LandOut::disarm(true);
        }
        let mut contact = false;
        // Contact: no longer descending, at the platform's height. The
        // autopilot's land detector takes a second or two more to say
        // ON_GROUND; until then the UAV holds where it touched.
        let resting =
            height < CONTACT_HEIGHT_M && uav.state.velocity.up().abs() < CONTACT_SPEED_MPS;
        if resting {
            let since = *self.resting_since_t_s.get_or_insert(obs.t_s);
            if obs.t_s - since >= CONTACT_SETTLE_S {
                contact = true;
                self.stage = Stage::TouchingDown;
            }
        } else {
            self.resting_since_t_s = None;
        }
        if height < MISSED_APPROACH_HEIGHT_M
            && offset.norm() > MISSED_APPROACH_RADIUS_FRACTION * platform.radius_m
        {
            tracing::warn!(
                "missed approach: {:.3} m off the platform centre at {:.2} m; aligning again",
                offset.norm(),
                height
            );
            self.stage = Stage::Aligning;
            self.aligned_since_t_s = None;
        }
        // Off the centre by more than the landing tolerance (filtered
        // as the alignment is), the descent pauses while the UAV
        // centres: a touchdown goes where the UAV is, not where it
        // should be.
        let k = (input.dt_s / ALIGN_FILTER_S).min(1.0);
        let off = match self.descent_offset_m {
            Some(e) => e + k * (offset.norm() - e),
            None => offset.norm(),
        };
        self.descent_offset_m = Some(off);
        let slip = (uav.state.velocity.xy() - platform_velocity(input)).norm();
        let pause = (off > DESCENT_PAUSE_TOLERANCE_FACTOR * c.landing_tolerance_m
            || slip > DESCENT_MATCH_SPEED_MPS)
            && height > CONTACT_HEIGHT_M;
        LandOut {
            contact,
            ..LandOut::stay(ShapeGoal::Descend {
                offset_xy_m: input.centre - input.h1.xy(),
                offset_rate_radps: obs.ugv.turn_rate_radps,
                descent_mps: if pause { 0.0 } else { m.uav.land_descent_mps },
            })
        }
    }

    /// Searching: hold at the safe height over the platform centre (by the
    /// estimate) until the offset is certain again, or climb back to align
    /// after `relative.search_s`.
    fn search(&mut self, input: &LandInput, sure: Certainty) -> LandOut {
        let obs = input.obs;
        let m = input.mission;
        let rel = m.relative;
        let since = *self.searching_since_t_s.get_or_insert(obs.t_s);
        if sure.certain {
            self.stage = Stage::Descending;
            self.searching_since_t_s = None;
        } else if obs.t_s - since > rel.search_s {
            tracing::warn!(
                "landing: no landing target for {:.1} s: climbing back to the landing formation",
                rel.search_s
            );
            self.stage = Stage::Aligning;
            self.aligned_since_t_s = None;
            self.searching_since_t_s = None;
        }
        // Back up to the safe height over the platform centre (by the
        // estimate) and hold there: the descending reference may be
        // below it.
        let height = obs.uav.state.position.up() - m.world.platform.height_m;
        let descent = m.uav.land_descent_mps;
        LandOut::stay(ShapeGoal::Descend {
            offset_xy_m: input.centre - input.h1.xy(),
            offset_rate_radps: obs.ugv.turn_rate_radps,
            descent_mps: ((height - rel.safe_height_m) * SEARCH_HEIGHT_GAIN_PER_S)
                .clamp(-descent, descent),
        })
    }

    /// Touching down: on the platform, waiting for the autopilot's land
    /// detector; a bounce descends again.
    fn touch_down(&mut self, input: &LandInput) -> LandOut {
        let obs = input.obs;
        let uav = &obs.uav;
        let m = input.mission;
        let height = uav.state.position.up() - m.world.platform.height_m;
        if uav.landed == LandedState::OnGround {
            self.stage = Stage::Disarming;
            return LandOut::disarm(false);
        }
        if height > CONTACT_LOST_HEIGHT_M {
            // It bounced or climbed away: descend again.
            self.stage = Stage::Descending;
            self.resting_since_t_s = None;
        }
        // Hold where it touched (relative to the UGV, which carries
        // it), pushing down so the land detector sees low thrust.
        LandOut::stay(ShapeGoal::Descend {
            offset_xy_m: uav.state.position.xy() - input.h1.xy(),
            offset_rate_radps: obs.ugv.turn_rate_radps,
            descent_mps: m.uav.land_descent_mps,
        })
    }
}

/// The platform's own velocity over the ground (world, m/s): the UAV must
/// move with it (a car at road speed) before it comes down onto it.
fn platform_velocity(input: &LandInput) -> Vector2<f64> {
    let ugv = &input.obs.ugv;
    let (s_yaw, c_yaw) = ugv.yaw_rad.sin_cos();
    let f = input.mission.world.platform.offset_forward_m;
    let w = ugv.turn_rate_radps;
    Vector2::new(
        ugv.speed_mps * c_yaw - f * w * s_yaw,
        ugv.speed_mps * s_yaw + f * w * c_yaw,
    )
}

/// A moving landing descends only where the UGV will not slow down for a
/// curve before touchdown: over the path ahead that the UGV covers during
/// the descent (plus a second), the curvature stays below what would make
/// the speed reduction (2.37) act at Vmax. Touchdown then happens at speed
/// on a gentle stretch, not in the middle of a sharp turn. `arc_m` is the
/// virtual robot's closest point on the mission path (`None`: not known
/// yet, and not straight).
pub(super) fn straight_ahead(m: &Mission, arc_m: Option<f64>, uav: &UavReport) -> bool {
    let c = &m.controller;
    let Some(arc) = arc_m else {
        return false;
    };
    let height_m = (uav.state.position.up() - m.world.platform.height_m).max(0.0);
    let descent_s = height_m / m.uav.land_descent_mps + 1.0;
    let lookahead_m = (c.vmax_mps * descent_s).max(MIN_LOOKAHEAD_M);
    if !lookahead_m.is_finite() {
        return false;
    }
    let max_curvature = c.speed_reduction_threshold_radps / c.vmax_mps.max(1e-3);
    let step_m = LOOKAHEAD_STEP_M.max(lookahead_m / MAX_LOOKAHEAD_SAMPLES);
    let samples = (lookahead_m / step_m).ceil() as usize;
    (0..=samples).all(|i| {
        let at = arc + i as f64 * step_m;
        m.path.curvature_at(at).abs() <= max_curvature
    })
}
