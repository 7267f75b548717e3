//! How an obstacle moves: where its centre is at a given mission time.
//!
//! In: the obstacle's start point, its [`Motion`] (static, a straight
//! line, a loop through waypoints or a seeded random walk in an area; a
//! start time and a seeded extra start delay), the run's seed and the
//! obstacle's index. Out: a [`Track`] whose [`Track::centre_at`] is a pure
//! and cheap function of mission time: the world asks it every 10 ms
//! sub-step, plots ask it for a trail.
//!
//! Seeds: a walk and a start jitter draw from the motion's own seed when it
//! has one, else from [`obstacle_seed`] of the run's seed and the
//! obstacle's index, so N seeds give N different walks and phases, and two
//! obstacles of one run never walk alike.
//!
//! Known limitations: a walk is computed for [`WALK_HORIZON_S`] of motion
//! and stands at its last point after that; it reflects off its area's
//! border like a billiard ball (a person would rather turn); moving bodies
//! pass through each other and through the rover.

use std::sync::Arc;

use nalgebra::Vector2;
use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};

use super::{finite, non_negative, positive, PhysicsError};

/// How long a walk is computed for, s of motion (a day: a mission's longest).
pub const WALK_HORIZON_S: f64 = 86_400.0;
/// A walk's legs last uniformly between these multiples of the mean.
const LEG_MIN_FACTOR: f64 = 0.5;
const LEG_MAX_FACTOR: f64 = 1.5;
/// Shortest mean leg, s: bounds the legs a walk precomputes (at most
/// `WALK_HORIZON_S / (LEG_MIN_FACTOR · MIN_WALK_LEG_S)`).
pub const MIN_WALK_LEG_S: f64 = 0.5;
/// Stream constant for the start jitter, so the jitter's draw never
/// coincides with the walk's first leg.
const JITTER_STREAM: u64 = 0x4A49_5454_4552_0001; // "JITTER"

/// The rectangle a walk keeps inside, world ENU, m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WalkArea {
    pub min_m: Vector2<f64>,
    pub max_m: Vector2<f64>,
}

/// The path of a moving obstacle.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum MotionKind {
    /// It stands at its start point.
    #[default]
    Static,
    /// A constant velocity from the start point, m/s (east, north).
    Line { velocity_mps: Vector2<f64> },
    /// Start → each waypoint → start, again and again, at `speed_mps`; one
    /// waypoint is a back-and-forth.
    Loop {
        waypoints_m: Vec<Vector2<f64>>,
        speed_mps: f64,
    },
    /// Straight legs of random heading and random duration (uniform in
    /// [0.5, 1.5] · `leg_mean_s`) at `speed_mps`, reflected at the border of
    /// `area`, which holds the start point.
    Walk {
        speed_mps: f64,
        leg_mean_s: f64,
        area: WalkArea,
    },
}

/// An obstacle's motion, in mission time.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Motion {
    pub kind: MotionKind,
    /// Mission time the motion starts, s (≥ 0); before it the obstacle
    /// stands at its start point.
    pub start_after_s: f64,
    /// A seeded extra delay, uniform in [0, `start_jitter_s`], s (≥ 0).
    pub start_jitter_s: f64,
    /// Seed of the walk and the jitter; `None`: [`obstacle_seed`] of the
    /// run's seed and the obstacle's index.
    pub seed: Option<u64>,
    /// It gives way to the rover: a person who sees the rover's body close
    /// ahead stops on their track and, if it stays, steps aside round it
    /// and walks on (the world pauses the obstacle's own clock and shifts
    /// its track, [`crate::physics::world::GIVE_WAY_M`]).
    pub gives_way: bool,
}

impl Motion {
    /// Whether it moves at all.
    pub fn is_static(&self) -> bool {
        self.kind == MotionKind::Static
    }
}

/// The seed of obstacle `index`'s walk and jitter in a run seeded
/// `run_seed` (SplitMix64 finaliser of the two).
pub fn obstacle_seed(run_seed: u64, index: usize) -> u64 {
    splitmix(run_seed ^ (index as u64 + 1).wrapping_mul(0xD1B5_4A32_D192_ED03))
}

fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// One straight leg of a walk, unfolded (before the reflection at the border).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Leg {
    /// Motion time the leg starts, s.
    t0_s: f64,
    p0_m: Vector2<f64>,
    vel_mps: Vector2<f64>,
}

#[derive(Debug, Clone, PartialEq)]
enum Path {
    Static,
    Line {
        velocity_mps: Vector2<f64>,
    },
    Loop {
        /// Start, waypoints, start again.
        corners_m: Vec<Vector2<f64>>,
        /// Distance along the loop at each corner, m (last = the length).
        along_m: Vec<f64>,
        speed_mps: f64,
    },
    Walk {
        /// Shared: a world is cloned with its tracks, the legs never change.
        legs: Arc<[Leg]>,
        area: WalkArea,
        /// Motion time the last leg ends, s.
        end_s: f64,
    },
}

/// A motion made concrete for one obstacle: its centre at any mission time.
#[derive(Debug, Clone, PartialEq)]
pub struct Track {
    start_m: Vector2<f64>,
    /// Mission time the motion starts: `start_after_s` + the jitter drawn, s.
    moves_from_s: f64,
    path: Path,
}

impl Track {
    /// The track of obstacle `index` starting at `start_m`; the error names
    /// the bad field.
    pub fn new(
        start_m: Vector2<f64>,
        motion: &Motion,
        run_seed: u64,
        index: usize,
    ) -> Result<Track, PhysicsError> {
        finite("obstacle.centre_m.x", start_m.x)?;
        finite("obstacle.centre_m.y", start_m.y)?;
        non_negative("obstacle.motion.start_after_s", motion.start_after_s)?;
        non_negative("obstacle.motion.start_jitter_s", motion.start_jitter_s)?;
        let seed = motion
            .seed
            .unwrap_or_else(|| obstacle_seed(run_seed, index));
        let jitter_s = if motion.start_jitter_s > 0.0 {
            SmallRng::seed_from_u64(seed ^ JITTER_STREAM).random::<f64>() * motion.start_jitter_s
        } else {
            0.0
        };
        let path = match &motion.kind {
            MotionKind::Static => Path::Static,
            MotionKind::Line { velocity_mps } => {
                finite("obstacle.motion.velocity_mps.x", velocity_mps.x)?;
                finite("obstacle.motion.velocity_mps.y", velocity_mps.y)?;
                Path::Line {
                    velocity_mps: *velocity_mps,
                }
            }
            MotionKind::Loop {
                waypoints_m,
                speed_mps,
            } => {
                positive("obstacle.motion.speed_mps", *speed_mps)?;
                if waypoints_m.is_empty() {
                    return Err(PhysicsError::Inconsistent {
                        name: "obstacle.motion.waypoints_m",
                        why: "a loop needs at least one waypoint",
                    });
                }
                let mut corners_m = Vec::with_capacity(waypoints_m.len() + 2);
                corners_m.push(start_m);
                for w in waypoints_m {
                    finite("obstacle.motion.waypoints_m", w.x)?;
                    finite("obstacle.motion.waypoints_m", w.y)?;
                    corners_m.push(*w);
                }
                corners_m.push(start_m);
                let mut along_m = vec![0.0];
                for pair in corners_m.windows(2) {
                    let last = along_m.last().copied().unwrap_or(0.0);
                    along_m.push(last + (pair[1] - pair[0]).norm());
                }
                positive(
                    "obstacle.motion.waypoints_m (loop length)",
                    along_m.last().copied().unwrap_or(0.0),
                )?;
                Path::Loop {
                    corners_m,
                    along_m,
                    speed_mps: *speed_mps,
                }
            }
            MotionKind::Walk {
                speed_mps,
                leg_mean_s,
                area,
            } => {
                positive("obstacle.motion.speed_mps", *speed_mps)?;
                finite("obstacle.motion.leg_mean_s", *leg_mean_s)?;
                if *leg_mean_s < MIN_WALK_LEG_S {
                    return Err(PhysicsError::Inconsistent {
                        name: "obstacle.motion.leg_mean_s",
                        why: "a walk's mean leg must be at least 0.5 s",
                    });
                }
                for v in [area.min_m.x, area.min_m.y, area.max_m.x, area.max_m.y] {
                    finite("obstacle.motion.area", v)?;
                }
                if !(area.min_m.x < area.max_m.x && area.min_m.y < area.max_m.y) {
                    return Err(PhysicsError::Inconsistent {
                        name: "obstacle.motion.area",
                        why: "a walk's area needs min < max on both axes",
                    });
                }
                let inside = (area.min_m.x..=area.max_m.x).contains(&start_m.x)
                    && (area.min_m.y..=area.max_m.y).contains(&start_m.y);
                if !inside {
                    return Err(PhysicsError::Inconsistent {
                        name: "obstacle.motion.area",
                        why: "a walk starts inside its area: put the start point in it",
                    });
                }
                let (legs, end_s) = walk_legs(seed, start_m, *speed_mps, *leg_mean_s);
                Path::Walk {
                    legs: legs.into(),
                    area: *area,
                    end_s,
                }
            }
        };
        Ok(Track {
            start_m,
            moves_from_s: motion.start_after_s + jitter_s,
            path,
        })
    }

    /// A track that never moves.
    pub fn fixed(start_m: Vector2<f64>) -> Track {
        Track {
            start_m,
            moves_from_s: 0.0,
            path: Path::Static,
        }
    }

    /// Whether it ever moves.
    pub fn moves(&self) -> bool {
        self.path != Path::Static
    }

    /// Mission time the motion starts (start_after_s plus the jitter drawn), s.
    pub fn moves_from_s(&self) -> f64 {
        self.moves_from_s
    }

    /// The centre at mission time `t_s` (the start point before the motion
    /// starts, and for a non-finite time).
    pub fn centre_at(&self, t_s: f64) -> Vector2<f64> {
        let tau_s = t_s - self.moves_from_s;
        // Not yet moving, or a NaN / infinite time: the start point.
        if !tau_s.is_finite() || tau_s <= 0.0 {
            return self.start_m;
        }
        match &self.path {
            Path::Static => self.start_m,
            Path::Line { velocity_mps } => self.start_m + velocity_mps * tau_s,
            Path::Loop {
                corners_m,
                along_m,
                speed_mps,
            } => {
                let length_m = along_m.last().copied().unwrap_or(0.0);
                let d_m = (speed_mps * tau_s).rem_euclid(length_m);
                // The segment [along[i], along[i+1]) holding d; zero-length
                // segments are skipped by the search.
                let i = along_m
                    .partition_point(|a| *a <= d_m)
                    .saturating_sub(1)
                    .min(corners_m.len().saturating_sub(2));
                let seg_m = along_m[i + 1] - along_m[i];
                let f = if seg_m > 0.0 {
                    ((d_m - along_m[i]) / seg_m).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                corners_m[i] + (corners_m[i + 1] - corners_m[i]) * f
            }
            Path::Walk { legs, area, end_s } => {
                let tau_s = tau_s.min(*end_s);
                let i = legs.partition_point(|l| l.t0_s <= tau_s).saturating_sub(1);
                let Some(leg) = legs.get(i) else {
                    return self.start_m;
                };
                let free_m = leg.p0_m + leg.vel_mps * (tau_s - leg.t0_s);
                Vector2::new(
                    fold(free_m.x, area.min_m.x, area.max_m.x),
                    fold(free_m.y, area.min_m.y, area.max_m.y),
                )
            }
        }
    }
}

/// The walk's legs over [`WALK_HORIZON_S`], unfolded: the border's
/// reflection is applied when the position is asked ([`fold`]), so a leg
/// stays one straight line here. Also returns when the last leg ends, s.
fn walk_legs(seed: u64, start_m: Vector2<f64>, speed_mps: f64, leg_mean_s: f64) -> (Vec<Leg>, f64) {
    let mut rng = SmallRng::seed_from_u64(seed);
    let mut legs = Vec::new();
    let (mut t_s, mut p_m) = (0.0, start_m);
    while t_s < WALK_HORIZON_S {
        let heading_rad = rng.random::<f64>() * std::f64::consts::TAU;
        let span_s =
            leg_mean_s * (LEG_MIN_FACTOR + rng.random::<f64>() * (LEG_MAX_FACTOR - LEG_MIN_FACTOR));
        let vel_mps = Vector2::new(heading_rad.cos(), heading_rad.sin()) * speed_mps;
        legs.push(Leg {
            t0_s: t_s,
            p0_m: p_m,
            vel_mps,
        });
        t_s += span_s;
        p_m += vel_mps * span_s;
    }
    (legs, t_s)
}

/// `x` reflected into [lo, hi] as often as needed (a triangle wave): the
/// straight unfolded motion becomes a motion bouncing off the walls.
fn fold(x: f64, lo: f64, hi: f64) -> f64 {
    let width = hi - lo;
    let u = (x - lo).rem_euclid(2.0 * width);
    let folded = if u <= width { u } else { 2.0 * width - u };
    (lo + folded).clamp(lo, hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(x: f64, y: f64) -> Vector2<f64> {
        Vector2::new(x, y)
    }

    fn moving(kind: MotionKind) -> Motion {
        Motion {
            kind,
            ..Motion::default()
        }
    }

    #[test]
    fn a_line_moves_at_its_velocity_from_its_start_time() {
        let motion = Motion {
            start_after_s: 2.0,
            ..moving(MotionKind::Line {
                velocity_mps: v(0.5, -0.25),
            })
        };
        let track = Track::new(v(1.0, 2.0), &motion, 7, 0).expect("valid");
        assert!(track.moves());
        // Before the start (and before the mission clock, t = 0) it stands.
        assert_eq!(track.centre_at(0.0), v(1.0, 2.0));
        assert_eq!(track.centre_at(2.0), v(1.0, 2.0));
        assert!((track.centre_at(6.0) - v(3.0, 1.0)).norm() < 1e-12);
        assert_eq!(track.centre_at(f64::NAN), v(1.0, 2.0));
    }

    #[test]
    fn a_loop_goes_round_and_wraps() {
        // GIVEN a square loop of side 2 m at 1 m/s: 8 s a round
        let motion = moving(MotionKind::Loop {
            waypoints_m: vec![v(2.0, 0.0), v(2.0, 2.0), v(0.0, 2.0)],
            speed_mps: 1.0,
        });
        let track = Track::new(v(0.0, 0.0), &motion, 0, 0).expect("valid");
        // THEN it passes each corner in turn and is back at the start after 8 s
        for (t_s, want) in [
            (1.0, v(1.0, 0.0)),
            (2.0, v(2.0, 0.0)),
            (3.0, v(2.0, 1.0)),
            (5.0, v(1.0, 2.0)),
            (7.0, v(0.0, 1.0)),
            (8.0, v(0.0, 0.0)),
            (9.0, v(1.0, 0.0)),
            (8.0 * 100.0 + 3.0, v(2.0, 1.0)),
        ] {
            assert!(
                (track.centre_at(t_s) - want).norm() < 1e-9,
                "at {t_s} s: {:?}",
                track.centre_at(t_s)
            );
        }
    }

    #[test]
    fn a_one_waypoint_loop_paces_back_and_forth() {
        let motion = moving(MotionKind::Loop {
            waypoints_m: vec![v(0.0, 3.0)],
            speed_mps: 1.5,
        });
        let track = Track::new(v(0.0, 0.0), &motion, 0, 0).expect("valid");
        assert!((track.centre_at(1.0) - v(0.0, 1.5)).norm() < 1e-12);
        assert!((track.centre_at(2.0) - v(0.0, 3.0)).norm() < 1e-12);
        assert!((track.centre_at(3.0) - v(0.0, 1.5)).norm() < 1e-12);
        assert!((track.centre_at(4.0) - v(0.0, 0.0)).norm() < 1e-12);
        assert!((track.centre_at(5.0) - v(0.0, 1.5)).norm() < 1e-12);
    }

    fn walk(seed: Option<u64>) -> Motion {
        Motion {
            seed,
            ..moving(MotionKind::Walk {
                speed_mps: 1.2,
                leg_mean_s: 2.0,
                area: WalkArea {
                    min_m: v(-2.0, -1.0),
                    max_m: v(3.0, 1.0),
                },
            })
        }
    }

    #[test]
    fn a_walk_stays_in_its_area_at_its_speed_and_differs_between_seeds() {
        let tracks: Vec<Track> = (0..5)
            .map(|run_seed| Track::new(v(0.0, 0.0), &walk(None), run_seed, 2).expect("valid"))
            .collect();
        for track in &tracks {
            let mut last = track.centre_at(0.0);
            let mut travelled_m = 0.0;
            for k in 1..=60_000 {
                let p = track.centre_at(k as f64 * 0.01);
                assert!(
                    (-2.0..=3.0).contains(&p.x) && (-1.0..=1.0).contains(&p.y),
                    "{p:?}"
                );
                let step_m = (p - last).norm();
                // Never faster than its speed (a bounce only shortens a step).
                assert!(step_m <= 1.2 * 0.01 + 1e-9, "{step_m}");
                travelled_m += step_m;
                last = p;
            }
            // 600 s at 1.2 m/s, less what the bounces' corners cut.
            assert!(travelled_m > 0.95 * 720.0, "{travelled_m}");
            // Deterministic: the same seed, the same walk.
            let again = Track::new(v(0.0, 0.0), &walk(None), 0, 2).expect("valid");
            assert_eq!(again.centre_at(123.4), tracks[0].centre_at(123.4));
        }
        let at_100: Vec<Vector2<f64>> = tracks.iter().map(|t| t.centre_at(100.0)).collect();
        for i in 0..at_100.len() {
            for j in 0..i {
                assert!(
                    (at_100[i] - at_100[j]).norm() > 1e-6,
                    "seeds {i} and {j} walk alike"
                );
            }
        }
        // Another index of the same run walks differently too; an explicit
        // seed overrides the run's.
        let other = Track::new(v(0.0, 0.0), &walk(None), 0, 3).expect("valid");
        assert_ne!(other.centre_at(100.0), tracks[0].centre_at(100.0));
        let own_a = Track::new(v(0.0, 0.0), &walk(Some(42)), 0, 2).expect("valid");
        let own_b = Track::new(v(0.0, 0.0), &walk(Some(42)), 9, 5).expect("valid");
        assert_eq!(own_a.centre_at(77.0), own_b.centre_at(77.0));
    }

    #[test]
    fn the_start_jitter_is_seeded_and_within_its_bound() {
        let motion = Motion {
            start_after_s: 10.0,
            start_jitter_s: 4.0,
            ..moving(MotionKind::Line {
                velocity_mps: v(1.0, 0.0),
            })
        };
        let starts: Vec<f64> = (0..50)
            .map(|seed| {
                Track::new(v(0.0, 0.0), &motion, seed, 0)
                    .expect("valid")
                    .moves_from_s()
            })
            .collect();
        assert!(
            starts.iter().all(|s| (10.0..=14.0).contains(s)),
            "{starts:?}"
        );
        let spread = starts.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
            - starts.iter().cloned().fold(f64::INFINITY, f64::min);
        assert!(spread > 2.0, "the phases differ between seeds: {starts:?}");
        let same = Track::new(v(0.0, 0.0), &motion, 3, 0).expect("valid");
        assert_eq!(same.moves_from_s(), starts[3]);
        // And the obstacle waits for its drawn start.
        assert_eq!(same.centre_at(starts[3]), v(0.0, 0.0));
        assert!((same.centre_at(starts[3] + 2.0) - v(2.0, 0.0)).norm() < 1e-9);
    }

    #[test]
    fn bad_motions_are_refused_by_name() {
        let err =
            |m: Motion, start: Vector2<f64>| Track::new(start, &m, 0, 0).unwrap_err().to_string();
        let e = err(
            moving(MotionKind::Loop {
                waypoints_m: vec![v(0.0, 0.0)],
                speed_mps: 1.0,
            }),
            v(0.0, 0.0),
        );
        assert!(e.contains("loop length"), "{e}");
        let e = err(
            moving(MotionKind::Loop {
                waypoints_m: vec![v(1.0, 0.0)],
                speed_mps: 0.0,
            }),
            v(0.0, 0.0),
        );
        assert!(e.contains("speed_mps"), "{e}");
        let e = err(walk(None), v(5.0, 0.0));
        assert!(e.contains("obstacle.motion.area"), "{e}");
        let e = err(
            Motion {
                start_after_s: -1.0,
                ..Motion::default()
            },
            v(0.0, 0.0),
        );
        assert!(e.contains("start_after_s"), "{e}");
    }

    #[test]
    fn fold_reflects_at_both_walls() {
        assert_eq!(fold(0.5, 0.0, 1.0), 0.5);
        assert!((fold(1.25, 0.0, 1.0) - 0.75).abs() < 1e-12);
        assert!((fold(-0.25, 0.0, 1.0) - 0.25).abs() < 1e-12);
        assert!((fold(2.25, 0.0, 1.0) - 0.25).abs() < 1e-12);
    }
}
