//! Fits per-axis response models to the records of an identification
//! flight, by the simulation-error method: each candidate model is driven
//! by the recorded setpoints from the recorded initial velocity, and the
//! parameters that make its velocity closest to the measured one (least
//! squares, Nelder–Mead in log-parameter space) win.
//!
//! Models, per axis:
//! - **thesis (2.8)**: v̇ = K_odd·u − K_even·v with u = clamp(v_sp·K_even/K_odd,
//!   ±1): a first-order lag whose acceleration from rest is bounded by K_odd.
//!   What the thesis compensator (2.36) needs (`uav.model_k`).
//! - **ArduCopter-like**: what ArduCopter's position controller does with a
//!   GUIDED velocity target (`shape_vel_accel`): a path is shaped towards
//!   the target with an acceleration from a square-root controller of the
//!   velocity error (gain j/a, within ±a, changing at most at j), the
//!   position controller follows the path (position P, velocity PI and the
//!   path's acceleration as feed-forward, at ArduCopter's default gains),
//!   and the airframe reaches the commanded acceleration after a dead time
//!   and a first-order lag. Yaw: the rate target is smoothed by the input
//!   time constant and the yaw-acceleration limit, the heading held at
//!   ATC_ANG_YAW_P. Fitted: the limits, the time constant, the dead time and
//!   the lag (and the vertical velocity gain). Its parameters are
//!   tandem-sitl's (`[world.uav]`), so a simulation can fly this airframe.
//!
//! In: [`Record`]s. Out: a [`FitReport`] with both fits per axis, their
//! quality (NRMSE: rms error over rms response), and the mission lines.
//! Pure.

use super::{Axis, Record};
use serde::Serialize;

/// Integration step of the simulated candidates (s): fine enough that the
/// dead time (a whole number of steps) is resolved to 2 ms.
const SUBSTEP_S: f64 = 0.002;
/// Nelder–Mead iterations per start.
const ITERATIONS: usize = 400;

/// Both fits of one axis.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AxisFit {
    pub axis: Axis,
    /// Thesis model (2.8): K_odd (acceleration per unit command) and K_even (1/s).
    pub k_odd: f64,
    pub k_even: f64,
    /// False when no step drove the axis into saturation: K_odd then does
    /// not show in the response and is set from the axis' speed limit
    /// (K_odd = K_even · limit, so the compensator's |u| ≤ 1 is that limit).
    pub k_odd_identified: bool,
    /// NRMSE of the thesis model (0 = perfect).
    pub nrmse_first_order: f64,
    /// The ArduCopter-like model.
    pub arducopter: ArduAxis,
    pub nrmse_arducopter: f64,
    /// Time to 63 % of each nonzero step, measured in the records (s).
    pub rise_63_s: Vec<(f64, f64)>,
    pub samples: usize,
}

/// The fits of every axis flown.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FitReport {
    pub axes: Vec<AxisFit>,
}

impl FitReport {
    pub fn axis(&self, axis: Axis) -> Option<&AxisFit> {
        self.axes.iter().find(|a| a.axis == axis)
    }

    /// K1..K8 of the thesis model in mission order (x, y, z, yaw).
    pub fn model_k(&self) -> Option<[f64; 8]> {
        let mut k = [0.0; 8];
        for axis in Axis::ALL {
            let a = self.axis(axis)?;
            k[2 * axis.index()] = a.k_odd;
            k[2 * axis.index() + 1] = a.k_even;
        }
        Some(k)
    }

    /// The lines to paste into a mission for this vehicle.
    pub fn mission_lines(&self) -> String {
        let mut s =
            String::from("# Identified by `tandem identify`; fit error (NRMSE) per axis:\n");
        for a in &self.axes {
            s += &format!(
                "#   {:<16} thesis model {:5.1} %, ArduCopter-like model {:5.1} %\n",
                a.axis.name(),
                100.0 * a.nrmse_first_order,
                100.0 * a.nrmse_arducopter
            );
        }
        s += "[uav]\n";
        if let Some(k) = self.model_k() {
            s += &format!(
                "# The thesis model (2.8), for command = \"velocity\" (the compensator 2.36).\nmodel_k = [{}]\n",
                k.iter().map(|v| format!("{v:.4}")).collect::<Vec<_>>().join(", ")
            );
        }
        let horizontal: Vec<&AxisFit> = self
            .axes
            .iter()
            .filter(|a| matches!(a.axis, Axis::X | Axis::Y))
            .collect();
        if !horizontal.is_empty() {
            let a = mean(horizontal.iter().map(|a| a.arducopter.accel_max));
            match crate::mission::limits::limit_for("uav.max_accel_mps2") {
                Some(l) if !l.contains(a) => {
                    s += &format!(
                        "# The fit found a horizontal acceleration limit of {a:.1} m/s², outside the\n# plausible {} m/s²: this airframe is not acceleration-limited as ArduCopter is,\n# so max_accel_mps2 is left at the mission's value.\n",
                        l.range_text()
                    )
                }
                _ => {
                    s += &format!(
                        "# The vehicle's own horizontal acceleration limit: bounds the trajectory\n# command's acceleration feed-forward (command = \"trajectory\").\nmax_accel_mps2 = {a:.2}\n"
                    )
                }
            }
        }
        s += "\n[world.uav]\n# tandem-sitl flies this airframe (the ArduCopter-like model).\ndynamics = \"arducopter\"\n";
        if !horizontal.is_empty() {
            let m = |f: fn(&ArduAxis) -> f64| mean(horizontal.iter().map(|a| f(&a.arducopter)));
            s += &format!(
                "accel_xy_max_mps2 = {:.3}\njerk_xy_max_mps3 = {:.3}\nresponse_delay_xy_s = {:.3}\naccel_lag_xy_s = {:.3}\n",
                m(|a| a.accel_max),
                m(|a| a.jerk_max),
                m(|a| a.delay_s),
                m(|a| a.lag_s)
            );
        }
        if let Some(z) = self.axis(Axis::Z) {
            let a = &z.arducopter;
            s += &format!(
                "accel_z_max_mps2 = {:.3}\njerk_z_max_mps3 = {:.3}\nresponse_delay_z_s = {:.3}\naccel_lag_z_s = {:.3}\nvel_z_gain_per_s = {:.3}\n",
                a.accel_max, a.jerk_max, a.delay_s, a.lag_s, a.vel_gain_per_s
            );
        }
        if let Some(y) = self.axis(Axis::Yaw) {
            let a = &y.arducopter;
            s += &format!(
                "yaw_accel_max_radps2 = {:.3}\nyaw_input_tc_s = {:.3}\nyaw_response_delay_s = {:.3}\nyaw_rate_lag_s = {:.3}\n",
                a.accel_max, a.jerk_max, a.delay_s, a.lag_s
            );
        }
        s
    }
}

impl FitReport {
    /// `mission_text` with the identified keys put in (its `[uav]` and
    /// `[world.uav]` tables; comments are not kept). What a user gets by
    /// pasting [`FitReport::mission_lines`].
    pub fn merged_into(&self, mission_text: &str) -> Result<String, toml::de::Error> {
        let mut doc: toml::Table = toml::from_str(mission_text)?;
        let lines: toml::Table = toml::from_str(&self.mission_lines())?;
        for (section, keys) in lines {
            let (Some(keys), Some(path)) = (keys.as_table(), Some(section.as_str())) else {
                continue;
            };
            let target = match path {
                "world" => doc
                    .entry("world")
                    .or_insert_with(|| toml::Value::Table(toml::Table::new())),
                other => doc
                    .entry(other)
                    .or_insert_with(|| toml::Value::Table(toml::Table::new())),
            };
            if let Some(t) = target.as_table_mut() {
                merge(t, keys);
            }
        }
        Ok(toml::to_string(&doc).unwrap_or_default())
    }
}

fn merge(into: &mut toml::Table, from: &toml::Table) {
    for (k, v) in from {
        match (into.get_mut(k), v) {
            (Some(toml::Value::Table(a)), toml::Value::Table(b)) => merge(a, b),
            _ => {
                into.insert(k.clone(), v.clone());
            }
        }
    }
}

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let (sum, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    sum / n.max(1) as f64
}

/// Fits every axis that has records. `limits` are the vehicle's largest
/// setpoints per axis (x, y, z m/s, yaw rad/s): where a step never reached
/// saturation, K_odd is set from them.
pub fn fit(records: &[Record], limits: [f64; 4]) -> FitReport {
    let axes = Axis::ALL
        .iter()
        .filter_map(|&axis| {
            let r: Vec<&Record> = records.iter().filter(|r| r.axis == axis).collect();
            (r.len() >= 20).then(|| fit_axis(axis, &r, limits[axis.index()]))
        })
        .collect();
    FitReport { axes }
}

/// K_odd counts as seen when making it 3× larger worsens the fit by this much.
const IDENTIFIED_SSE_RISE: f64 = 0.05;

fn fit_axis(axis: Axis, records: &[&Record], limit: f64) -> AxisFit {
    let i = axis.index();
    let t: Vec<f64> = records.iter().map(|r| r.t_s).collect();
    let sp: Vec<f64> = records.iter().map(|r| r.setpoint[i]).collect();
    let v: Vec<f64> = records.iter().map(|r| r.measured[i]).collect();
    let scale = rms(&v).max(1e-6);

    // The thesis model: (K_odd, K_even).
    let first = |p: &[f64]| {
        let (k_odd, k_even) = (p[0].exp(), p[1].exp());
        sse(
            &simulate(&t, &sp, v[0], |vel, _st, sp, h| {
                let u = (sp * k_even / k_odd).clamp(-1.0, 1.0);
                vel + h * (k_odd * u - k_even * vel)
            }),
            &v,
        )
    };
    let best_first = best_of(
        &first,
        &[
            [1.0f64.ln(), 1.0f64.ln()],
            [3.0f64.ln(), 2.0f64.ln()],
            [0.8f64.ln(), 0.2f64.ln()],
        ],
    );
    let (mut k_odd, k_even) = (best_first[0].exp(), best_first[1].exp());
    let best_sse = first(&best_first);
    let looser = first(&[best_first[0] + 3f64.ln(), best_first[1]]);
    let k_odd_identified = looser > best_sse * (1.0 + IDENTIFIED_SSE_RISE) + 1e-12;
    if !k_odd_identified {
        k_odd = k_even * limit;
    }

    // The ArduCopter-like model.
    let kind = match axis {
        Axis::X | Axis::Y => LoopKind::Horizontal,
        Axis::Z => LoopKind::Vertical,
        Axis::Yaw => LoopKind::Yaw,
    };
    let model = |p: &[f64]| ArduAxis {
        accel_max: p[0].exp(),
        jerk_max: p[1].exp(),
        lag_s: p[2].exp(),
        delay_s: p[3].exp(),
        vel_gain_per_s: p.get(4).map_or(1.0, |g| g.exp()),
    };
    let ardu_sse = |p: &[f64]| sse(&simulate_arducopter(&t, &sp, v[0], kind, &model(p)), &v);
    let starts: Vec<Vec<f64>> = match kind {
        LoopKind::Horizontal => vec![
            vec![2.0, 4.0, 0.1, 0.05],
            vec![4.0, 10.0, 0.05, 0.1],
            vec![1.0, 2.0, 0.2, 0.02],
        ],
        LoopKind::Vertical => vec![
            vec![1.0, 4.0, 0.1, 0.05, 1.5],
            vec![2.0, 8.0, 0.05, 0.02, 3.0],
        ],
        LoopKind::Yaw => vec![vec![4.0, 0.15, 0.2, 0.05], vec![2.0, 0.3, 0.1, 0.1]],
    }
    .into_iter()
    .map(|s| s.into_iter().map(f64::ln).collect())
    .collect();
    let best_ardu = starts
        .iter()
        .map(|s| nelder_mead(&ardu_sse, s, 0.5))
        .min_by(|a, b| ardu_sse(a).total_cmp(&ardu_sse(b)))
        .unwrap_or_else(|| starts[0].clone());
    let arducopter = model(&best_ardu);
    let n = v.len() as f64;
    AxisFit {
        axis,
        k_odd,
        k_even,
        k_odd_identified,
        nrmse_first_order: (best_sse / n).sqrt() / scale,
        arducopter,
        nrmse_arducopter: (ardu_sse(&best_ardu) / n).sqrt() / scale,
        rise_63_s: rise_times(&t, &sp, &v),
        samples: records.len(),
    }
}

/// Which loop structure an axis of the ArduCopter-like model has.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LoopKind {
    /// x, y: position P 1/s, velocity P 2/s and I 1/s² (ArduCopter's
    /// PSC_POSXY_P, PSC_VELXY_P, PSC_VELXY_I defaults).
    Horizontal,
    /// z: position P 1/s; the velocity gain is fitted (the firmware's
    /// velocity-then-acceleration loops act like one gain).
    Vertical,
    /// Yaw rate: the rate target is smoothed by the input time constant and
    /// limited by the yaw acceleration; the heading held at 4.5/s
    /// (ATC_ANG_YAW_P).
    Yaw,
}

/// The ArduCopter-like model of one axis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ArduAxis {
    /// Acceleration limit of the shaping (m/s², rad/s² for yaw).
    pub accel_max: f64,
    /// Jerk limit of the shaping (m/s³); for yaw the input time constant (s).
    pub jerk_max: f64,
    /// The airframe's lag on acceleration (s).
    pub lag_s: f64,
    /// Dead time before the vehicle responds (s).
    pub delay_s: f64,
    /// Velocity gain (vertical only, 1/s).
    pub vel_gain_per_s: f64,
}

const POS_XY_P: f64 = 1.0;
const VEL_XY_P: f64 = 2.0;
const VEL_XY_I: f64 = 1.0;
const POS_Z_P: f64 = 1.0;
const YAW_ANGLE_P: f64 = 4.5;

/// The ArduCopter-like model's response to the setpoints (what
/// `AC_PosControl` does with a GUIDED velocity target, and
/// `AC_AttitudeControl` with a yaw-rate target).
pub fn simulate_arducopter(
    t: &[f64],
    sp: &[f64],
    v0: f64,
    kind: LoopKind,
    m: &ArduAxis,
) -> Vec<f64> {
    let lag_steps = (m.delay_s / SUBSTEP_S).round().max(0.0) as usize;
    let mut targets: std::collections::VecDeque<f64> = std::collections::VecDeque::new();
    // The shaped path, and the vehicle.
    let (mut path_p, mut path_v, mut path_a) = (0.0, v0, 0.0);
    let (mut pos, mut accel, mut integral) = (0.0, 0.0, 0.0);
    simulate(t, sp, v0, |vel, _st, target, h| {
        targets.push_back(target);
        let target = if targets.len() > lag_steps {
            targets.pop_front().unwrap_or(target)
        } else {
            v0
        };
        match kind {
            LoopKind::Horizontal | LoopKind::Vertical => {
                path_p += path_v * h + path_a * 0.5 * h * h;
                path_v += path_a * h;
                let kpa = m.jerk_max / m.accel_max;
                let desired = sqrt_controller(target - path_v, kpa, m.jerk_max)
                    .clamp(-m.accel_max, m.accel_max);
                path_a += (desired - path_a).clamp(-m.jerk_max * h, m.jerk_max * h);
                let (pos_p, vel_p, vel_i) = match kind {
                    LoopKind::Horizontal => (POS_XY_P, VEL_XY_P, VEL_XY_I),
                    _ => (POS_Z_P, m.vel_gain_per_s, 0.0),
                };
                let vel_target = path_v + sqrt_controller(path_p - pos, pos_p, m.accel_max);
                let err = vel_target - vel;
                integral += err * vel_i * h;
                let cmd = path_a + err * vel_p + integral;
                accel += (cmd - accel) * (h / m.lag_s).min(1.0);
                pos += vel * h + accel * 0.5 * h * h;
                vel + accel * h
            }
            LoopKind::Yaw => {
                // path_v: the rate target, path_p: the heading target.
                let smoothed = path_v + (target - path_v) * (h / m.jerk_max).min(1.0);
                let step = m.accel_max * h;
                path_v += (smoothed - path_v).clamp(-step, step);
                path_p += path_v * h;
                let cmd = path_v + YAW_ANGLE_P * (path_p - pos);
                let rate = vel + (cmd - vel) * (h / m.lag_s).min(1.0);
                pos += rate * h;
                rate
            }
        }
    })
}

/// ArduPilot's square-root controller: linear (gain `p`) near zero error,
/// the square root beyond, so that `second_order_limit` is respected.
pub fn sqrt_controller(error: f64, p: f64, second_order_limit: f64) -> f64 {
    if second_order_limit <= 0.0 {
        return error * p;
    }
    if p <= 0.0 {
        return error.signum() * (2.0 * second_order_limit * error.abs()).sqrt();
    }
    let linear = second_order_limit / (p * p);
    if error.abs() > linear {
        error.signum() * (2.0 * second_order_limit * (error.abs() - linear / 2.0)).sqrt()
    } else {
        error * p
    }
}

/// Steps a model through the records: the setpoint of record k holds until
/// record k+1; returns the model's velocity at each record.
fn simulate(
    t: &[f64],
    sp: &[f64],
    v0: f64,
    mut step: impl FnMut(f64, f64, f64, f64) -> f64,
) -> Vec<f64> {
    let mut out = Vec::with_capacity(t.len());
    let mut vel = v0;
    out.push(vel);
    for k in 1..t.len() {
        let dt = (t[k] - t[k - 1]).clamp(0.0, 1.0);
        let n = ((dt / SUBSTEP_S).ceil() as usize).max(1);
        let h = dt / n as f64;
        for j in 0..n {
            vel = step(vel, t[k - 1] + j as f64 * h, sp[k - 1], h);
            if !vel.is_finite() {
                vel = 1e6;
            }
        }
        out.push(vel);
    }
    out
}

fn sse(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}

fn rms(v: &[f64]) -> f64 {
    (v.iter().map(|x| x * x).sum::<f64>() / v.len().max(1) as f64).sqrt()
}

fn best_of(f: &dyn Fn(&[f64]) -> f64, starts: &[[f64; 2]]) -> Vec<f64> {
    starts
        .iter()
        .map(|s| nelder_mead(f, s, 0.5))
        .min_by(|a, b| f(a).total_cmp(&f(b)))
        .unwrap_or_else(|| starts[0].to_vec())
}

/// Nelder–Mead simplex minimisation from `x0` with initial steps `step`.
pub fn nelder_mead(f: &dyn Fn(&[f64]) -> f64, x0: &[f64], step: f64) -> Vec<f64> {
    let n = x0.len();
    let mut simplex: Vec<(Vec<f64>, f64)> = (0..=n)
        .map(|i| {
            let mut x = x0.to_vec();
            if i > 0 {
                x[i - 1] += step;
            }
            let fx = f(&x);
            (x, fx)
        })
        .collect();
    for _ in 0..ITERATIONS {
        simplex.sort_by(|a, b| a.1.total_cmp(&b.1));
        let (best, worst) = (simplex[0].1, simplex[n].1);
        if (worst - best).abs() <= 1e-12 * (1.0 + best.abs()) {
            break;
        }
        let centroid: Vec<f64> = (0..n)
            .map(|j| simplex[..n].iter().map(|(x, _)| x[j]).sum::<f64>() / n as f64)
            .collect();
        let towards = |c: f64| -> Vec<f64> {
            (0..n)
                .map(|j| centroid[j] + c * (simplex[n].0[j] - centroid[j]))
                .collect()
        };
        let xr = towards(-1.0);
        let fr = f(&xr);
        if fr < simplex[0].1 {
            let xe = towards(-2.0);
            let fe = f(&xe);
            simplex[n] = if fe < fr { (xe, fe) } else { (xr, fr) };
        } else if fr < simplex[n - 1].1 {
            simplex[n] = (xr, fr);
        } else {
            let xc = towards(0.5);
            let fc = f(&xc);
            if fc < simplex[n].1 {
                simplex[n] = (xc, fc);
            } else {
                let x0 = simplex[0].0.clone();
                for s in simplex.iter_mut().skip(1) {
                    s.0 = (0..n).map(|j| x0[j] + 0.5 * (s.0[j] - x0[j])).collect();
                    s.1 = f(&s.0);
                }
            }
        }
    }
    simplex.sort_by(|a, b| a.1.total_cmp(&b.1));
    simplex.swap_remove(0).0
}

/// Time from each setpoint change to 63 % of that change, per step: (step size, s).
fn rise_times(t: &[f64], sp: &[f64], v: &[f64]) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    let mut k = 1;
    while k < sp.len() {
        if (sp[k] - sp[k - 1]).abs() > 1e-9 {
            let (from, to, t0) = (v[k], sp[k], t[k]);
            let target = from + 0.63 * (to - from);
            let rising = to > from;
            let hit = (k..sp.len())
                .take_while(|&j| (sp[j] - sp[k]).abs() < 1e-9)
                .find(|&j| {
                    if rising {
                        v[j] >= target
                    } else {
                        v[j] <= target
                    }
                });
            if let Some(j) = hit {
                out.push((to - sp[k - 1], t[j] - t0));
            }
        }
        k += 1;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    const STEPS: [f64; 12] = [
        0.5, 0.0, -0.5, 0.0, 1.0, 0.0, -1.0, 0.0, 2.0, 0.0, -2.0, 0.0,
    ];

    /// Records of one axis whose response to `levels` (held 4 s each) is
    /// `model`, sampled at 10 Hz.
    fn records(
        axis: Axis,
        levels: &[f64],
        model: impl Fn(&[f64], &[f64]) -> Vec<f64>,
    ) -> Vec<Record> {
        let t: Vec<f64> = (0..levels.len() * 40).map(|i| i as f64 * 0.1).collect();
        let sp: Vec<f64> = t.iter().map(|t| levels[(*t / 4.0) as usize]).collect();
        let v = model(&t, &sp);
        t.iter()
            .zip(&sp)
            .zip(&v)
            .map(|((t, s), v)| {
                let mut setpoint = [0.0; 4];
                let mut measured = [0.0; 4];
                setpoint[axis.index()] = *s;
                measured[axis.index()] = *v;
                Record {
                    t_s: *t,
                    segment: 0,
                    axis,
                    setpoint,
                    measured,
                }
            })
            .collect()
    }

    fn bebop_z(t: &[f64], sp: &[f64]) -> Vec<f64> {
        // Table 1, z: K5 3.966, K6 4.001 (saturates beyond 0.99 m/s).
        let (k_odd, k_even) = (3.966, 4.001);
        simulate(t, sp, 0.0, |v, _, s, h| {
            let u = (s * k_even / k_odd).clamp(-1.0, 1.0);
            v + h * (k_odd * u - k_even * v)
        })
    }

    #[test]
    fn the_thesis_model_is_recovered_when_a_step_saturates() {
        let r = records(Axis::Z, &STEPS, bebop_z);
        let a = fit(&r, [2.0; 4]).axes[0].clone();
        assert!(a.k_odd_identified, "{a:?}");
        assert!((a.k_odd / 3.966 - 1.0).abs() < 0.02, "{a:?}");
        assert!((a.k_even / 4.001 - 1.0).abs() < 0.02, "{a:?}");
        assert!(a.nrmse_first_order < 0.01);
    }

    #[test]
    fn an_unsaturated_k_odd_is_said_so_and_taken_from_the_limit() {
        // Steps within 0.5 m/s never reach the 0.99 m/s saturation.
        let small = [0.5, 0.0, -0.5, 0.0, 0.3, 0.0, -0.3, 0.0];
        let r = records(Axis::Z, &small, bebop_z);
        let a = fit(&r, [1.0, 1.0, 1.5, 1.0]).axes[0].clone();
        assert!(!a.k_odd_identified, "{a:?}");
        assert!((a.k_even / 4.001 - 1.0).abs() < 0.02, "{a:?}");
        assert!((a.k_odd / (a.k_even * 1.5) - 1.0).abs() < 1e-9);
    }

    #[test]
    fn the_arducopter_like_model_is_recovered() {
        let truth = ArduAxis {
            accel_max: 2.5,
            jerk_max: 5.0,
            lag_s: 0.06,
            delay_s: 0.07,
            vel_gain_per_s: 1.0,
        };
        let r = records(Axis::Y, &STEPS, |t, sp| {
            simulate_arducopter(t, sp, 0.0, LoopKind::Horizontal, &truth)
        });
        let f = fit(&r, [2.0; 4]);
        let a = f.axis(Axis::Y).expect("y fitted").clone();
        let m = a.arducopter;
        assert!((m.accel_max / 2.5 - 1.0).abs() < 0.05, "{a:?}");
        assert!((m.jerk_max / 5.0 - 1.0).abs() < 0.05, "{a:?}");
        assert!((m.lag_s + m.delay_s - 0.13).abs() < 0.02, "{a:?}");
        assert!(a.nrmse_arducopter < a.nrmse_first_order, "{a:?}");
        assert!(f.mission_lines().contains("accel_xy_max_mps2 = 2."));
    }

    #[test]
    fn sqrt_controller_is_linear_then_square_root() {
        assert!((sqrt_controller(0.1, 2.0, 4.0) - 0.2).abs() < 1e-12);
        // Beyond linear = 4/4 = 1: sqrt(2·4·(3 − 0.5)).
        assert!((sqrt_controller(3.0, 2.0, 4.0) - (20.0f64).sqrt()).abs() < 1e-12);
        assert!(sqrt_controller(-3.0, 2.0, 4.0) < 0.0);
    }
}
