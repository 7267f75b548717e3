//! The path-following formation controller (thesis chapter 2, figure 6).
//!
//! In, each control period: the UGV and UAV states in the mission ENU frame,
//! the closest point of the path being followed, and the shape the phase asks
//! for. Out: the UGV's speed and turn rate, the UAV's velocity and yaw-rate
//! setpoint, and the formation variables for logs. Pure: time comes in as
//! `dt_s`, nothing is read from a clock or a socket.
//!
//! Layers: speed reduction (2.37) and corridor (2.21) → formation law (2.22)
//! → robot space (2.25, or null-space priority 2.42 / 2.43) → each robot's
//! frame (2.28–2.29) → UAV heading (2.31–2.34) and dynamic compensator (2.36)
//! → saturation to each vehicle's limits.
//!
//! The α singularity. At β = ±π/2 (UAV straight above, the thesis cruise
//! formation) α is undefined, and its error is noise that the thesis
//! controller chases (4.1.2). With [`Singularity::Cartesian`] (the default),
//! whenever the desired β is within `singular_band_rad` of ±π/2 the shape task
//! is expressed in the UAV's Cartesian offset from the UGV, Δ = h2 − h1 =
//! ρ[cαcβ, sαcβ, sβ]: same desired UAV position, same saturated law, but a
//! Jacobian ([−I I]) that has no singularity, so there is no α error to chase.
//! Away from the band the thesis' spherical law is used unchanged.
//!
//! - [`law`]: the formation law, its layers and saturation.
//! - [`trajectory`]: the UAV's position, velocity and acceleration target for
//!   an autopilot that tracks it itself (ArduCopter GUIDED).

pub mod law;
pub mod trajectory;

pub use trajectory::UavTrajectory;

use crate::core::formation::{self, RobotVars, TaskJacobian, TaskPinv};
use crate::core::frames::{wrap_pi, Enu};
use nalgebra::{Matrix3, Vector2, Vector3, Vector6};
use std::f64::consts::FRAC_PI_2;

/// Which partial task has priority (thesis 2.5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Priority {
    /// One task, ẋr = J⁻¹ q̇r (2.25).
    #[default]
    None,
    /// Shape first (2.43): the formation's shape is kept exactly.
    Shape,
    /// Position first (2.42): the virtual robot's motion is kept exactly.
    Position,
}

/// How the shape task is expressed near β = ±π/2.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Singularity {
    /// The thesis' spherical (ρ, α, β) law everywhere.
    Thesis,
    /// The Cartesian offset inside the singular band (see the module doc).
    #[default]
    Cartesian,
}

/// What the UAV is sent.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum UavCommandMode {
    /// The thesis: a velocity setpoint from the dynamic compensator (2.36),
    /// which needs the vehicle's model (`model_k`).
    #[default]
    Velocity,
    /// Position, velocity and acceleration targets from the formation
    /// reference, tracked by the autopilot's own position controller: no
    /// model needed (see [`trajectory`]).
    Trajectory,
}

/// Vehicle limits the commands are saturated to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    pub ugv_max_speed_mps: f64,
    pub ugv_max_turn_rate_radps: f64,
    pub uav_max_speed_mps: f64,
    pub uav_max_climb_mps: f64,
    pub uav_max_yaw_rate_radps: f64,
    /// Acceleration feed-forward bound of a trajectory target (m/s²).
    pub uav_max_accel_mps2: f64,
}

/// Controller parameters (thesis 4.4 gains by default, see [`ControlParams::thesis`]).
#[derive(Debug, Clone, PartialEq)]
pub struct ControlParams {
    /// UGV control point ahead of the axle, a (m).
    pub control_point_m: f64,
    /// L1, L2 of (2.22), order (x, y, z, ρ, α, β).
    pub l1: [f64; 6],
    pub l2: [f64; 6],
    /// L3, L4 of the UAV heading law (2.31).
    pub l3: f64,
    pub l4: f64,
    /// Ld of the dynamic compensator (2.36), order (x, y, z, ψ).
    pub ld: [f64; 4],
    /// The UAV model K1..K8 (2.8, Table 1) used by the compensator.
    pub model_k: [f64; 8],
    /// Use the dynamic compensator (2.36); off sends v_r2 directly.
    pub dynamic_compensator: bool,
    pub vmax_mps: f64,
    pub speed_reduction: bool,
    pub speed_reduction_threshold_radps: f64,
    pub lc: f64,
    /// Corridor half-width e_c (m).
    pub corridor_m: f64,
    pub priority: Priority,
    pub singularity: Singularity,
    pub singular_band_rad: f64,
    /// Saturation (m/s) and slope (1/m) of the Cartesian shape law per axis.
    pub cartesian_gains: [f64; 3],
    pub cartesian_l2: [f64; 3],
    /// What the UAV is sent.
    pub uav_command: UavCommandMode,
    /// How far ahead (s) a trajectory target leads the measured UGV.
    pub trajectory_lead_s: f64,
    pub lag_correction_per_s: f64,
    pub limits: Limits,
}

impl ControlParams {
    /// The thesis set-up: gains (4.4), Table 1 model, Pioneer 3-DX a = 0.15 m.
    pub fn thesis(vmax_mps: f64) -> ControlParams {
        ControlParams {
            control_point_m: 0.15,
            l1: [1.2, 1.2, 1.0, 3.0, 1.5, 1.5],
            l2: [1.0; 6],
            l3: 1.0,
            l4: 1.0,
            ld: [2.0, 2.0, 1.8, 5.0],
            model_k: [
                0.8417, 0.18227, 0.8354, 0.17095, 3.966, 4.001, 9.8524, 4.7295,
            ],
            dynamic_compensator: true,
            vmax_mps,
            speed_reduction: true,
            speed_reduction_threshold_radps: 0.5,
            lc: 1.0,
            corridor_m: 0.15,
            priority: Priority::None,
            singularity: Singularity::Cartesian,
            singular_band_rad: 0.35,
            cartesian_gains: [1.5, 1.5, 1.5],
            cartesian_l2: [2.0, 2.0, 2.0],
            uav_command: UavCommandMode::Velocity,
            trajectory_lead_s: 0.0,
            lag_correction_per_s: 0.0,
            limits: Limits {
                ugv_max_speed_mps: 0.75,
                ugv_max_turn_rate_radps: 1.75,
                uav_max_speed_mps: 2.0,
                uav_max_climb_mps: 1.0,
                uav_max_yaw_rate_radps: 1.75,
                uav_max_accel_mps2: 3.0,
            },
        }
    }
}

/// The UGV as observed: its reference point is the axle midpoint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UgvState {
    pub position: Enu,
    pub yaw_rad: f64,
    pub speed_mps: f64,
    pub turn_rate_radps: f64,
}

impl UgvState {
    /// The control point h1 = p + a[cos ψ, sin ψ] (z = 0, thesis 2.12).
    pub fn control_point(&self, a_m: f64) -> Enu {
        Enu::new(
            self.position.0.x + a_m * self.yaw_rad.cos(),
            self.position.0.y + a_m * self.yaw_rad.sin(),
            0.0,
        )
    }
}

/// The UAV's landed state, as its autopilot reports it (MAVLink's EXTENDED_SYS_STATE): one type for the
/// link, the executor and the records.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum LandedState {
    OnGround,
    Takeoff,
    InAir,
    Landing,
}

/// The UAV as observed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UavState {
    pub position: Enu,
    pub velocity: Enu,
    pub yaw_rad: f64,
    pub yaw_rate_radps: f64,
}

/// The closest point of the path being followed (2.20).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathRef {
    pub closest: Vector2<f64>,
    pub distance_m: f64,
    pub heading_rad: f64,
}

/// What the phase asks of the UAV.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ShapeGoal {
    /// The UAV is not controlled (landed, taking off).
    None,
    /// Hold the formation shape; `alpha_rate_radps` is α̇d when α follows the
    /// UGV heading (α = ψ1 + c gives ω1), used as feed-forward.
    Formation {
        rho_m: f64,
        alpha_rad: f64,
        beta_rad: f64,
        alpha_rate_radps: f64,
    },
    /// Aligned descent: keep the horizontal offset (world, from h1) of the
    /// platform centre, rotating with the UGV at `offset_rate_radps`, and
    /// descend at `descent_mps`.
    Descend {
        offset_xy_m: Vector2<f64>,
        offset_rate_radps: f64,
        descent_mps: f64,
    },
}

/// One control step's input.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepInput {
    pub ugv: UgvState,
    pub uav: Option<UavState>,
    pub path: PathRef,
    pub shape: ShapeGoal,
    /// False makes the path speed zero: the UGV holds its closest point.
    pub ugv_moving: bool,
    /// Vd never exceeds this (m/s; `INFINITY`: no cap): the planner against
    /// time slows or stops the formation for a moving obstacle.
    pub speed_limit_mps: f64,
}

/// The UGV command: speed and turn rate (ENU, counter-clockwise positive).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct UgvCommand {
    pub speed_mps: f64,
    pub turn_rate_radps: f64,
}

/// The UAV command: a velocity in the mission frame and a yaw rate
/// (counter-clockwise).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UavCommand {
    pub velocity: Enu,
    pub yaw_rate_radps: f64,
}

/// Formation variables of one step, for logs and the run summary.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct ControlVars {
    /// Measured q (ρ, α, β are 0 without a UAV).
    pub q: [f64; 6],
    /// Desired qd.
    pub qd: [f64; 6],
    /// q̃ = qd − q (angles wrapped).
    pub q_err: [f64; 6],
    pub vd_mps: f64,
    pub ve_mps: f64,
    pub path_error_m: f64,
    /// |h2 − desired h2| (m), when the UAV is controlled.
    pub uav_error_m: f64,
    /// True when the Cartesian shape law was used this step.
    pub cartesian_shape: bool,
}

/// The UAV's part of a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum UavOutput {
    Velocity(UavCommand),
    Trajectory(UavTrajectory),
}

/// One step's output.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepOutput {
    pub ugv: UgvCommand,
    pub uav: Option<UavOutput>,
    pub vars: ControlVars,
}

/// The controller; its only state is the previous UAV reference (for v̇r2 in 2.36).
#[derive(Debug, Clone)]
pub struct Controller {
    params: ControlParams,
    previous_vr2: Option<[f64; 4]>,
    /// v̇r2 low-passed (2.36 differentiates a reference made of noisy errors).
    filtered_dvr2: [f64; 4],
    /// The trajectory command's reference.
    trajectory: trajectory::TrajectoryState,
}

/// Indices of the shape block in q.
const RHO: usize = 3;
const ALPHA: usize = 4;
const BETA: usize = 5;

impl Controller {
    pub fn new(params: ControlParams) -> Controller {
        Controller {
            params,
            previous_vr2: None,
            filtered_dvr2: [0.0; 4],
            trajectory: trajectory::TrajectoryState::default(),
        }
    }

    pub fn params(&self) -> &ControlParams {
        &self.params
    }

    /// Forget the UAV reference history (after a landing or a take-off).
    pub fn reset_uav(&mut self) {
        self.previous_vr2 = None;
        self.filtered_dvr2 = [0.0; 4];
        self.trajectory.reset();
    }

    /// One control period of `dt_s` seconds.
    pub fn step(&mut self, dt_s: f64, input: &StepInput) -> StepOutput {
        let p = &self.params;
        let a = p.control_point_m;
        let h1 = input.ugv.control_point(a);

        // Speed along the path: 2.37, then the corridor 2.21, then V (2.20).
        let vd = if p.speed_reduction {
            law::reduced_speed(
                p.vmax_mps,
                p.lc,
                p.speed_reduction_threshold_radps,
                input.ugv.turn_rate_radps,
            )
        } else {
            p.vmax_mps
        };
        // A NaN cap stops rather than lifts the cap.
        let cap_mps = if input.speed_limit_mps.is_nan() {
            0.0
        } else {
            input.speed_limit_mps.max(0.0)
        };
        let vd = vd.min(cap_mps);
        let ve = if input.ugv_moving {
            law::corridor_speed(vd, input.path.distance_m, p.corridor_m)
        } else {
            0.0
        };
        let v_path = law::path_velocity(ve, input.path.heading_rad);

        // Position task (2.22, rows x, y, z): qd = [cn, 0].
        let pos_err = Vector3::new(
            input.path.closest.x - h1.0.x,
            input.path.closest.y - h1.0.y,
            -h1.0.z,
        );
        let qdot_p = law::saturated_law(&v_path, &pos_err, &p.l1[0..3], &p.l2[0..3]);

        let mut vars = ControlVars {
            vd_mps: vd,
            ve_mps: ve,
            path_error_m: input.path.distance_m,
            ..ControlVars::default()
        };
        vars.q[0..3].copy_from_slice(h1.0.as_slice());
        vars.qd[0] = input.path.closest.x;
        vars.qd[1] = input.path.closest.y;
        vars.q_err[0..3].copy_from_slice(pos_err.as_slice());

        let (xdot1, uav) = match (input.uav, input.shape, p.uav_command) {
            (Some(uav), shape, UavCommandMode::Velocity) if shape != ShapeGoal::None => {
                let (xdot, vr_yaw) =
                    self.shape_step(&input.ugv, h1, &uav, shape, qdot_p, &mut vars);
                let cmd =
                    self.uav_command(dt_s, &uav, &xdot.fixed_rows::<3>(3).into_owned(), vr_yaw);
                (
                    xdot.fixed_rows::<3>(0).into_owned(),
                    Some(UavOutput::Velocity(cmd)),
                )
            }
            (Some(uav), shape, UavCommandMode::Trajectory) if shape != ShapeGoal::None => {
                let goal = shape_vars(h1, &uav, shape, &mut vars);
                let tp = trajectory::TrajectoryParams {
                    control_point_m: a,
                    gains: p.cartesian_gains,
                    l2: p.cartesian_l2,
                    lead_s: p.trajectory_lead_s,
                    lag_correction_per_s: p.lag_correction_per_s,
                    max_speed_mps: p.limits.uav_max_speed_mps,
                    max_climb_mps: p.limits.uav_max_climb_mps,
                    max_accel_mps2: p.limits.uav_max_accel_mps2,
                    max_yaw_rate_radps: p.limits.uav_max_yaw_rate_radps,
                };
                let target = self.trajectory.step(
                    &tp,
                    dt_s,
                    h1,
                    input.ugv.yaw_rad,
                    input.ugv.speed_mps,
                    input.ugv.turn_rate_radps,
                    uav.position,
                    goal,
                );
                (qdot_p, Some(UavOutput::Trajectory(target)))
            }
            _ => {
                self.previous_vr2 = None;
                self.trajectory.reset();
                (qdot_p, None)
            }
        };

        StepOutput {
            ugv: self.ugv_command(&input.ugv, &xdot1),
            uav,
            vars,
        }
    }

    /// The shape task and the mapping to robot space (2.22, 2.25, 2.42–2.43).
    /// Returns ẋr (6) and the UAV yaw-rate reference (2.31–2.34).
    fn shape_step(
        &self,
        ugv: &UgvState,
        h1: Enu,
        uav: &UavState,
        shape: ShapeGoal,
        qdot_p: Vector3<f64>,
        vars: &mut ControlVars,
    ) -> (Vector6<f64>, f64) {
        let p = &self.params;
        if shape == ShapeGoal::None {
            // Not called without a goal; were it, the UAV would move with the UGV.
            let mut v = Vector6::zeros();
            v.fixed_rows_mut::<3>(0).copy_from(&qdot_p);
            v.fixed_rows_mut::<3>(3).copy_from(&qdot_p);
            return (v, ugv.turn_rate_radps);
        }
        let x = RobotVars {
            h1,
            h2: uav.position,
        };
        let q = formation::forward(&x);
        let goal = shape_vars(h1, uav, shape, vars);
        let (delta_d, rate_radps, descent) = (goal.offset_m, goal.rate_radps, goal.descent_mps);
        let delta = x.h2.0 - h1.0;

        let near_singular = (FRAC_PI_2 - vars.qd[BETA].abs()).abs() < p.singular_band_rad;
        let cartesian =
            descent.is_some() || (p.singularity == Singularity::Cartesian && near_singular);
        vars.cartesian_shape = cartesian;

        let jp = formation::position_jacobian();
        let jp_pinv = position_pinv();
        let xdot = if cartesian {
            // Δ̇r = Δ̇d + Kc tanh(L2 (Δd − Δ)), with Δ̇d the rotation of Δd.
            let ff = Vector3::new(-rate_radps * delta_d.y, rate_radps * delta_d.x, 0.0);
            let err = delta_d - delta;
            let mut ddelta = law::saturated_law(&ff, &err, &p.cartesian_gains, &p.cartesian_l2);
            if let Some(rate) = descent {
                ddelta.z = -rate;
            }
            let js = cartesian_shape_jacobian();
            let js_pinv = cartesian_shape_pinv();
            match p.priority {
                // J_cart⁻¹ = [[I, 0], [I, I]].
                Priority::None => {
                    let mut v = Vector6::zeros();
                    v.fixed_rows_mut::<3>(0).copy_from(&qdot_p);
                    v.fixed_rows_mut::<3>(3).copy_from(&(qdot_p + ddelta));
                    v
                }
                Priority::Shape => {
                    formation::prioritised(&js, &js_pinv, &ddelta, &jp_pinv, &qdot_p)
                }
                Priority::Position => {
                    formation::prioritised(&jp, &jp_pinv, &qdot_p, &js_pinv, &ddelta)
                }
            }
        } else {
            // The thesis' spherical law (2.22) on (ρ, α, β).
            let err = Vector3::new(vars.q_err[RHO], vars.q_err[ALPHA], vars.q_err[BETA]);
            let qdot_s = law::saturated_law(&Vector3::zeros(), &err, &p.l1[3..6], &p.l2[3..6]);
            match (p.priority, formation::shape_jacobian(&x)) {
                (Priority::Shape, Some(js)) => formation::prioritised(
                    &js,
                    &formation::shape_pinv(&q),
                    &qdot_s,
                    &jp_pinv,
                    &qdot_p,
                ),
                (Priority::Position, _) => formation::prioritised(
                    &jp,
                    &jp_pinv,
                    &qdot_p,
                    &formation::shape_pinv(&q),
                    &qdot_s,
                ),
                // 2.25, also the fallback exactly at the singularity.
                _ => {
                    let mut qdot = Vector6::zeros();
                    qdot.fixed_rows_mut::<3>(0).copy_from(&qdot_p);
                    qdot.fixed_rows_mut::<3>(3).copy_from(&qdot_s);
                    formation::jacobian_inverse(&q) * qdot
                }
            }
        };

        // UAV heading (2.31–2.34): ψd = ψ1, ψ̇d = ω1.
        let yaw_rate =
            ugv.turn_rate_radps + p.l3 * (p.l4 * wrap_pi(ugv.yaw_rad - uav.yaw_rad)).tanh();
        (xdot, yaw_rate)
    }

    /// The UGV's own frame (2.29 rows 1–2), then its limits: v and ω are
    /// scaled together so the control point keeps its direction.
    fn ugv_command(&self, ugv: &UgvState, xdot1: &Vector3<f64>) -> UgvCommand {
        let p = &self.params;
        let (s, c) = ugv.yaw_rad.sin_cos();
        let v = c * xdot1.x + s * xdot1.y;
        let w = (-s * xdot1.x + c * xdot1.y) / p.control_point_m;
        if !(v.is_finite() && w.is_finite()) {
            return UgvCommand::default();
        }
        let scale = (v.abs() / p.limits.ugv_max_speed_mps)
            .max(w.abs() / p.limits.ugv_max_turn_rate_radps)
            .max(1.0);
        UgvCommand {
            speed_mps: v / scale,
            turn_rate_radps: w / scale,
        }
    }

    /// The UAV's own frame (2.28–2.29), the dynamic compensator (2.36), and
    /// the limits. The reference velocity is bounded by the vehicle's speed,
    /// climb and yaw-rate limits; the compensator's output u by |u| ≤ 1, the
    /// vehicle's command range, and it becomes a velocity setpoint through the
    /// model's steady-state gain K_odd/K_even (DESIGN.md section 1) — so the
    /// setpoint may exceed the reference while accelerating, never the range.
    fn uav_command(
        &mut self,
        dt_s: f64,
        uav: &UavState,
        xdot2: &Vector3<f64>,
        yaw_rate_ref: f64,
    ) -> UavCommand {
        let p = &self.params;
        let l = &p.limits;
        let mut reference = *xdot2;
        let horizontal = reference.xy().norm();
        if horizontal > l.uav_max_speed_mps {
            let k = l.uav_max_speed_mps / horizontal;
            reference.x *= k;
            reference.y *= k;
        }
        reference.z = reference.z.clamp(-l.uav_max_climb_mps, l.uav_max_climb_mps);
        let yaw_rate_ref = yaw_rate_ref.clamp(-l.uav_max_yaw_rate_radps, l.uav_max_yaw_rate_radps);

        let (s, c) = uav.yaw_rad.sin_cos();
        let to_body = |v: &Vector3<f64>| Vector3::new(c * v.x + s * v.y, -s * v.x + c * v.y, v.z);
        let vr = to_body(&reference);
        let vr2 = [vr.x, vr.y, vr.z, yaw_rate_ref];
        let setpoint_body = if p.dynamic_compensator {
            let v = to_body(&uav.velocity.0);
            let v2 = [v.x, v.y, v.z, uav.yaw_rate_radps];
            let k = &p.model_k;
            let mut sp = [0.0; 4];
            for i in 0..4 {
                let (ku, kv) = (k[2 * i], k[2 * i + 1]);
                // v̇r2 by finite difference, bounded by what the vehicle can
                // do, then low-passed: the reference is made of measured
                // errors, and a raw difference turns position noise into
                // full-range commands.
                let raw = match self.previous_vr2 {
                    Some(prev) if dt_s > 0.0 => ((vr2[i] - prev[i]) / dt_s).clamp(-ku, ku),
                    _ => 0.0,
                };
                let k_f = dt_s / (REFERENCE_RATE_FILTER_S + dt_s);
                self.filtered_dvr2[i] += k_f * (raw - self.filtered_dvr2[i]);
                let dvr = self.filtered_dvr2[i];
                let u = ((dvr + p.ld[i] * (vr2[i] - v2[i]) + kv * v2[i]) / ku).clamp(-1.0, 1.0);
                sp[i] = u * ku / kv;
            }
            sp
        } else {
            vr2
        };
        self.previous_vr2 = Some(vr2);

        // Back to the world frame for a LOCAL_NED-style setpoint.
        let vel = Enu::new(
            c * setpoint_body[0] - s * setpoint_body[1],
            s * setpoint_body[0] + c * setpoint_body[1],
            setpoint_body[2],
        );
        if !(vel.is_finite() && setpoint_body[3].is_finite()) {
            // Never send NaN: hover in place instead.
            return UavCommand {
                velocity: Enu::default(),
                yaw_rate_radps: 0.0,
            };
        }
        UavCommand {
            velocity: vel,
            yaw_rate_radps: setpoint_body[3],
        }
    }

    /// The largest setpoint this controller can send per axis (x, y, z, ψ):
    /// the vehicle's command range |u| ≤ 1 through K_odd/K_even with the
    /// compensator, the reference limits without it.
    pub fn setpoint_bounds(&self) -> [f64; 4] {
        let p = &self.params;
        let l = &p.limits;
        if p.dynamic_compensator {
            let k = &p.model_k;
            [k[0] / k[1], k[2] / k[3], k[4] / k[5], k[6] / k[7]]
        } else {
            [
                l.uav_max_speed_mps,
                l.uav_max_speed_mps,
                l.uav_max_climb_mps,
                l.uav_max_yaw_rate_radps,
            ]
        }
    }
}

/// The formation variables of the shape goal (q, qd, q̃ and |h2 − h2d| into
/// `vars`) and the desired offset Δd = h2d − h1 with its rotation rate.
fn shape_vars(
    h1: Enu,
    uav: &UavState,
    shape: ShapeGoal,
    vars: &mut ControlVars,
) -> trajectory::OffsetGoal {
    let q = formation::forward(&RobotVars {
        h1,
        h2: uav.position,
    });
    vars.q[RHO] = q.rho_m;
    vars.q[ALPHA] = q.alpha_rad;
    vars.q[BETA] = q.beta_rad;
    let goal = match shape {
        ShapeGoal::Formation {
            rho_m,
            alpha_rad,
            beta_rad,
            alpha_rate_radps,
        } => {
            vars.qd[RHO] = rho_m;
            vars.qd[ALPHA] = alpha_rad;
            vars.qd[BETA] = beta_rad;
            trajectory::OffsetGoal {
                offset_m: formation::shape_offset(rho_m, alpha_rad, beta_rad),
                rate_radps: alpha_rate_radps,
                descent_mps: None,
            }
        }
        ShapeGoal::Descend {
            offset_xy_m,
            offset_rate_radps,
            descent_mps,
        } => {
            let d = Vector3::new(offset_xy_m.x, offset_xy_m.y, uav.position.0.z - h1.0.z);
            let dq = formation::forward(&RobotVars {
                h1,
                h2: Enu(h1.0 + d),
            });
            vars.qd[RHO] = dq.rho_m;
            vars.qd[ALPHA] = dq.alpha_rad;
            vars.qd[BETA] = dq.beta_rad;
            trajectory::OffsetGoal {
                offset_m: d,
                rate_radps: offset_rate_radps,
                descent_mps: Some(descent_mps),
            }
        }
        ShapeGoal::None => trajectory::OffsetGoal {
            offset_m: uav.position.0 - h1.0,
            rate_radps: 0.0,
            descent_mps: None,
        },
    };
    vars.q_err[RHO] = vars.qd[RHO] - q.rho_m;
    vars.q_err[ALPHA] = wrap_pi(vars.qd[ALPHA] - q.alpha_rad);
    vars.q_err[BETA] = vars.qd[BETA] - q.beta_rad;
    vars.uav_error_m = (goal.offset_m - (uav.position.0 - h1.0)).norm();
    goal
}

/// Time constant of the low-pass on v̇r2 in the compensator (s): two control
/// periods, which keeps the feed-forward of real manoeuvres (seconds long)
/// and removes most of the step-to-step noise.
pub const REFERENCE_RATE_FILTER_S: f64 = 0.2;

/// Jp⁺ = [I; 0] (Jp = [I 0]).
fn position_pinv() -> TaskPinv {
    let mut p = TaskPinv::zeros();
    p.fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&Matrix3::identity());
    p
}

/// The Cartesian shape task Δ = h2 − h1 has Jacobian [−I I]...
fn cartesian_shape_jacobian() -> TaskJacobian {
    let mut j = TaskJacobian::zeros();
    j.fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&(-Matrix3::identity()));
    j.fixed_view_mut::<3, 3>(0, 3)
        .copy_from(&Matrix3::identity());
    j
}

/// ... and pseudo-inverse ½[−I; I].
fn cartesian_shape_pinv() -> TaskPinv {
    let mut p = TaskPinv::zeros();
    p.fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&(-0.5 * Matrix3::identity()));
    p.fixed_view_mut::<3, 3>(3, 0)
        .copy_from(&(0.5 * Matrix3::identity()));
    p
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ugv_at(x: f64, y: f64, yaw: f64) -> UgvState {
        UgvState {
            position: Enu::new(x, y, 0.0),
            yaw_rad: yaw,
            speed_mps: 0.0,
            turn_rate_radps: 0.0,
        }
    }

    fn velocity_of(out: Option<UavOutput>) -> UavCommand {
        match out {
            Some(UavOutput::Velocity(c)) => c,
            other => panic!("not a velocity command: {other:?}"),
        }
    }

    fn cruise() -> ShapeGoal {
        ShapeGoal::Formation {
            rho_m: 1.2,
            alpha_rad: 0.0,
            beta_rad: FRAC_PI_2,
            alpha_rate_radps: 0.0,
        }
    }

    #[test]
    fn on_the_path_the_ugv_drives_at_vd_along_the_tangent() {
        let mut c = Controller::new(ControlParams::thesis(0.5));
        let ugv = ugv_at(-0.15, 0.0, 0.0);
        let out = c.step(
            0.1,
            &StepInput {
                ugv,
                uav: None,
                path: PathRef {
                    closest: Vector2::new(0.0, 0.0),
                    distance_m: 0.0,
                    heading_rad: 0.0,
                },
                shape: ShapeGoal::None,
                ugv_moving: true,
                speed_limit_mps: f64::INFINITY,
            },
        );
        assert!((out.ugv.speed_mps - 0.5).abs() < 1e-9);
        assert!(out.ugv.turn_rate_radps.abs() < 1e-9);
        assert!(out.uav.is_none());
    }

    #[test]
    fn outside_the_corridor_the_path_speed_is_zero() {
        let mut c = Controller::new(ControlParams::thesis(0.5));
        let out = c.step(
            0.1,
            &StepInput {
                ugv: ugv_at(0.0, -0.65, FRAC_PI_2),
                uav: None,
                path: PathRef {
                    closest: Vector2::new(0.0, 0.0),
                    distance_m: 0.5,
                    heading_rad: 0.0,
                },
                shape: ShapeGoal::None,
                ugv_moving: true,
                speed_limit_mps: f64::INFINITY,
            },
        );
        assert_eq!(out.vars.ve_mps, 0.0);
        // It drives towards the path (north) at the law L1 tanh(0.5).
        assert!((out.ugv.speed_mps - 1.2 * 0.5f64.tanh()).abs() < 1e-6);
    }

    #[test]
    fn commands_respect_limits_and_never_go_nan() {
        let mut c = Controller::new(ControlParams::thesis(0.65));
        let input = StepInput {
            ugv: ugv_at(0.0, 0.0, 0.0),
            uav: Some(UavState {
                position: Enu::new(30.0, -20.0, 5.0),
                velocity: Enu::new(f64::NAN, 0.0, 0.0),
                yaw_rad: 1.0,
                yaw_rate_radps: 0.0,
            }),
            path: PathRef {
                closest: Vector2::new(0.0, 10.0),
                distance_m: 10.0,
                heading_rad: 0.0,
            },
            shape: cruise(),
            ugv_moving: true,
            speed_limit_mps: f64::INFINITY,
        };
        let out = c.step(0.1, &input);
        let l = c.params().limits;
        assert!(out.ugv.speed_mps.abs() <= l.ugv_max_speed_mps + 1e-12);
        assert!(out.ugv.turn_rate_radps.abs() <= l.ugv_max_turn_rate_radps + 1e-12);
        let uav = velocity_of(out.uav);
        assert!(uav.velocity.is_finite());
        assert!(uav.yaw_rate_radps.is_finite());
        let b = c.setpoint_bounds();
        assert!(uav.velocity.east().hypot(uav.velocity.north()) <= b[0].max(b[1]) + 1e-9);
        assert!(uav.velocity.up().abs() <= b[2] + 1e-9 && uav.yaw_rate_radps.abs() <= b[3] + 1e-9);
    }

    #[test]
    fn singular_cruise_ignores_alpha_noise() {
        // GIVEN the UAV 1 mm east of straight above h1 (α measured 0) and the
        // same UAV 1 mm west (α measured π): the thesis law sees an α error of
        // π in the second case; the Cartesian law sees the same 1 mm.
        let ugv = ugv_at(-0.15, 0.0, 0.0);
        let run = |singularity, dx: f64| {
            let mut params = ControlParams::thesis(0.0);
            params.singularity = singularity;
            params.dynamic_compensator = false;
            let mut c = Controller::new(params);
            let out = c.step(
                0.1,
                &StepInput {
                    ugv,
                    uav: Some(UavState {
                        position: Enu::new(dx, 0.0, 1.2),
                        velocity: Enu::default(),
                        yaw_rad: 0.0,
                        yaw_rate_radps: 0.0,
                    }),
                    path: PathRef {
                        closest: Vector2::new(0.0, 0.0),
                        distance_m: 0.0,
                        heading_rad: 0.0,
                    },
                    shape: cruise(),
                    ugv_moving: false,
                    speed_limit_mps: f64::INFINITY,
                },
            );
            velocity_of(out.uav).velocity.0
        };
        // WHEN the UAV is a millimetre off, THEN the Cartesian command is a
        // millimetre-sized correction towards straight above, either side.
        let east = run(Singularity::Cartesian, 0.001);
        let west = run(Singularity::Cartesian, -0.001);
        assert!(east.norm() < 0.01 && east.x < 0.0);
        assert!(west.norm() < 0.01 && west.x > 0.0);
    }
}
