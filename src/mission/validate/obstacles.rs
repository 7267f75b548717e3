//! Obstacles, known (`[[avoidance.known_obstacles]]`, a fixed map) and in
//! the world (`[[world.obstacles]]`): body and avoidance radii, the
//! mission-time window a world obstacle stands in, and its motion, read by
//! tandem-sitl's one reader of the motion keys.
//!
//! In: the raw tables, the avoidance radii, the UGV's body. Out: the
//! [`Obstacle`]s.

use super::*;
use tandem_sitl::config::{read_motion, ConfigError, MotionField, MotionKeys};
use tandem_sitl::physics::motion::Motion;

impl Ctx<'_> {
    pub(super) fn obstacles(
        &self,
        key: &str,
        raw: &Option<S<Vec<S<RawObstacle>>>>,
        r_det_m: f64,
        r_avd_m: f64,
        ugv: &UgvConfig,
        timed: bool,
    ) -> Result<Vec<Obstacle>> {
        let Some(list) = raw else {
            return Ok(Vec::new());
        };
        list.get_ref()
            .iter()
            .enumerate()
            .map(|(i, o)| self.obstacle(&format!("{key}[{i}]"), o, r_det_m, r_avd_m, ugv, timed))
            .collect()
    }

    fn obstacle(
        &self,
        key: &str,
        raw: &S<RawObstacle>,
        r_det_m: f64,
        r_avd_m: f64,
        ugv: &UgvConfig,
        timed: bool,
    ) -> Result<Obstacle> {
        let line = self.line(raw);
        let o = raw.get_ref();
        let radius_m = self.num(
            key,
            "radius_m",
            &o.radius_m,
            Rule::Positive,
            None,
            "m",
            line,
        )?;
        let own = match &o.r_avd_m {
            Some(v) => Some(self.num(key, "r_avd_m", &o.r_avd_m, Rule::Positive, None, "m", line).and_then(|r| {
                if r >= r_det_m {
                    Err(self.invalid(
                        join(key, "r_avd_m"),
                        self.line(v),
                        format!("{r} m is not below avoidance.r_det_m = {r_det_m} m: the obstacle must be detected before its avoidance circle is reached; lower r_avd_m or raise r_det_m"),
                    ))
                } else {
                    Ok(r)
                }
            })?),
            None => None,
        };
        // The control point follows the avoidance circle: it must keep the
        // UGV's body clear of the obstacle's body.
        let needed_m = radius_m + ugv.body_radius_m;
        let effective = own.unwrap_or(r_avd_m);
        if effective <= needed_m {
            let (k, l, which) = match &o.r_avd_m {
                Some(v) => (join(key, "r_avd_m"), self.line(v), "its r_avd_m"),
                None => (join(key, "radius_m"), line, "avoidance.r_avd_m"),
            };
            return Err(self.invalid(
                k,
                l,
                format!(
                    "{which} = {effective} m does not clear the obstacle radius {radius_m} m plus the UGV body radius {} m: give an avoidance radius above {needed_m} m (and below r_det_m = {r_det_m} m)",
                    ugv.body_radius_m
                ),
            ));
        }
        let (appears_after_s, disappears_after_s) = self.obstacle_window(key, o, timed, line)?;
        let x_m = self.num(key, "x_m", &o.x_m, Rule::Finite, None, "m", line)?;
        let y_m = self.num(key, "y_m", &o.y_m, Rule::Finite, None, "m", line)?;
        let motion = self.obstacle_motion(key, o, timed, line, [x_m, y_m])?;
        Ok(Obstacle {
            x_m,
            y_m,
            radius_m,
            r_avd_m: own,
            appears_after_s,
            disappears_after_s,
            motion,
        })
    }

    /// The mission-time window in which an obstacle stands: `[appears,
    /// disappears)`, s. Only world obstacles (`timed`) may have one: a known
    /// obstacle is a map the planner holds from the start.
    fn obstacle_window(
        &self,
        key: &str,
        o: &RawObstacle,
        timed: bool,
        line: usize,
    ) -> Result<(f64, Option<f64>)> {
        if !timed {
            let given = [
                ("appears_after_s", &o.appears_after_s),
                ("disappears_after_s", &o.disappears_after_s),
            ];
            if let Some((field, Some(v))) = given.iter().find(|(_, v)| v.is_some()) {
                return Err(self.invalid(
                    join(key, field),
                    self.line(v),
                    "a known obstacle is on the map from the start and cannot appear or disappear: remove the key, or list it under [[world.obstacles]]",
                ));
            }
        }
        let appears_s = self.num(
            key,
            "appears_after_s",
            &o.appears_after_s,
            Rule::NonNegative,
            Some(0.0),
            "s",
            line,
        )?;
        let disappears_s = match &o.disappears_after_s {
            None => None,
            Some(v) => {
                let end_s = self.num(
                    key,
                    "disappears_after_s",
                    &o.disappears_after_s,
                    Rule::NonNegative,
                    None,
                    "s",
                    line,
                )?;
                if end_s <= appears_s {
                    return Err(self.invalid(
                        join(key, "disappears_after_s"),
                        self.line(v),
                        format!("{end_s} s is not after appears_after_s = {appears_s} s: the obstacle would never stand; give a later time or remove the key"),
                    ));
                }
                Some(end_s)
            }
        };
        Ok((appears_s, disappears_s))
    }

    /// A world obstacle's motion (`motion` and the keys of its kind), read
    /// by tandem-sitl's one reader of them ([`read_motion`]): its error
    /// names the key by type, and is put on that key's line (on the
    /// obstacle's table when the key is missing). A known obstacle does not
    /// move: any motion key is refused by name and line.
    fn obstacle_motion(
        &self,
        key: &str,
        o: &RawObstacle,
        timed: bool,
        line: usize,
        start_m: [f64; 2],
    ) -> Result<Motion> {
        if !timed {
            let given = MotionField::ALL
                .into_iter()
                .find_map(|field| Some((field, self.motion_key_line(o, field, None)?)));
            if let Some((field, l)) = given {
                return Err(self.invalid(
                    join(key, field.name()),
                    l,
                    "a known obstacle is a fixed map and cannot move: remove the key, or list it under [[world.obstacles]]",
                ));
            }
            return Ok(Motion::default());
        }
        let value = |v: &Option<S<f64>>| v.as_ref().map(|v| *v.get_ref());
        let keys = MotionKeys {
            motion: o.motion.as_ref().map(|v| v.get_ref().clone()),
            velocity_mps: o.velocity_mps.as_ref().map(|v| v.get_ref().clone()),
            waypoints: o
                .waypoints
                .as_ref()
                .map(|list| list.get_ref().iter().map(|w| w.get_ref().clone()).collect()),
            speed_mps: value(&o.speed_mps),
            walk_leg_s: value(&o.walk_leg_s),
            walk_area_m: o.walk_area_m.as_ref().map(|v| v.get_ref().clone()),
            walk_seed: o.walk_seed.as_ref().map(|v| *v.get_ref()),
            start_after_s: value(&o.start_after_s),
            start_jitter_s: value(&o.start_jitter_s),
            gives_way: o.gives_way.as_ref().map(|v| *v.get_ref()),
        };
        read_motion(key, &keys, start_m).map_err(|e| match e {
            ConfigError::Motion {
                key: full,
                field,
                waypoint,
                message,
            } => {
                let l = self.motion_key_line(o, field, waypoint).unwrap_or(line);
                self.invalid(full, l, message)
            }
            ConfigError::WorldKey { key: full, message } => self.invalid(full, line, message),
            other => self.invalid(key, line, other.to_string()),
        })
    }

    /// The line of an obstacle's motion key `field` (of waypoint
    /// `waypoint` when given), if the key is written.
    fn motion_key_line(
        &self,
        o: &RawObstacle,
        field: MotionField,
        waypoint: Option<usize>,
    ) -> Option<usize> {
        match field {
            MotionField::Motion => self.key_line(&o.motion),
            MotionField::VelocityMps => self.key_line(&o.velocity_mps),
            MotionField::Waypoints => o.waypoints.as_ref().map(|list| {
                waypoint
                    .and_then(|i| list.get_ref().get(i))
                    .map_or_else(|| self.line(list), |w| self.line(w))
            }),
            MotionField::SpeedMps => self.key_line(&o.speed_mps),
            MotionField::WalkLegS => self.key_line(&o.walk_leg_s),
            MotionField::WalkAreaM => self.key_line(&o.walk_area_m),
            MotionField::WalkSeed => self.key_line(&o.walk_seed),
            MotionField::StartAfterS => self.key_line(&o.start_after_s),
            MotionField::StartJitterS => self.key_line(&o.start_jitter_s),
            MotionField::GivesWay => self.key_line(&o.gives_way),
        }
    }
}
