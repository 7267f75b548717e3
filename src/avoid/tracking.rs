//! Obstacle tracks: the perception source's reports, associated across
//! reports into tracks with an estimated velocity, aged out when no longer
//! seen, so that a moving obstacle can be told from one that stands.
//!
//! In: each control step, the reports of the step (centre in the mission
//! frame, the mission time each was taken). Out: the tracks, each with a
//! position, a velocity and whether it moves.
//!
//! Association is by position, not by the source's obstacle ids: a lidar
//! node's cluster ids, or a sector ring's, do not follow an object from one
//! scan to the next. Each report goes to the nearest track whose predicted
//! position lies within the gate; reports are taken nearest pair first
//! (greedy global nearest neighbour, enough for the few objects a rover's
//! sensor sees at once). A report no track claims starts a new track.
//!
//! The filter is an alpha-beta (fixed-gain constant-velocity Kalman)
//! filter per axis: robust, no matrices, and its gains say directly how much
//! of each surprise goes into the position and into the velocity.
//!
//! Pure: no I/O, no clocks.

use crate::core::path::Point;

/// How tracks are kept.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackParams {
    /// A report farther than this from a track's predicted position is not
    /// that track's (m): a person at 1.5 m/s moves 0.15 m between 10 Hz
    /// reports, the sensor's noise is centimetres.
    pub gate_m: f64,
    /// A track not seen for this long is dropped (s).
    pub lost_after_s: f64,
    /// Faster than this (estimated), a track moves (m/s).
    pub moving_above_mps: f64,
    /// ... and it stops moving again below this (m/s): hysteresis, so the
    /// noise of a standing person does not flip it.
    pub static_below_mps: f64,
    /// A track's velocity is trusted after this long (s).
    pub confirm_s: f64,
    /// A moving track stops moving only after this long below
    /// `static_below_mps` (s): a walker turning round slows through zero.
    pub still_for_s: f64,
}

impl Default for TrackParams {
    fn default() -> Self {
        TrackParams {
            gate_m: 0.6,
            lost_after_s: 1.0,
            moving_above_mps: 0.15,
            static_below_mps: 0.08,
            confirm_s: 0.5,
            still_for_s: 3.0,
        }
    }
}

/// Alpha-beta gains at 10 Hz reports: the velocity of a person who starts
/// walking settles in about 0.4 s (slower gains let a planner believe a
/// person who just set off at 1.2 m/s walks at 0.2 m/s).
const ALPHA: f64 = 0.6;
const BETA: f64 = 0.35;

/// A track placed from a turning UGV moves only once it is this many times
/// its reports' swing from where it stood: a box placed with a yaw a few
/// tens of ms off jitters by centimetres a report and reads 0.2 m/s, but
/// goes nowhere. On a straight run the swing is 0 and nothing waits.
pub const SWING_FACTOR: f64 = 2.0;
/// A report's swing fades from a track's with this time constant, s (the
/// velocity filter's memory).
pub const SWING_FADE_S: f64 = 0.5;

/// How long after a track sets off its speed estimate is taken as settling, s.
pub const SETTLING_S: f64 = 1.0;

/// One tracked obstacle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Track {
    /// Unique per tracker, never reused.
    pub id: u32,
    /// Filtered centre at `last_seen_s` (mission frame, m).
    pub position_m: Point,
    /// Estimated velocity (m/s).
    pub velocity_mps: Point,
    /// The avoidance radius its reports carried, if any.
    pub r_avd_m: Option<f64>,
    /// The first report's centre (the planner's static circle, as the thesis
    /// keeps the first detection).
    pub first_position_m: Point,
    pub first_seen_s: f64,
    pub last_seen_s: f64,
    pub reports: u32,
    /// Classified as moving (with hysteresis), once confirmed.
    pub moving: bool,
    /// It has been moving at some time (a person who stopped).
    pub ever_moved: bool,
    /// Since when a moving track has been slower than `static_below_mps`.
    pub still_since_s: Option<f64>,
    /// Since when it has moved without a stop (its speed estimate is still
    /// settling for the first [`SETTLING_S`]).
    pub moving_since_s: Option<f64>,
    /// Its reports can tell motion (see [`Report::may_move`]).
    pub may_move: bool,
    /// Where it last stood (its first report, or where it stopped moving),
    /// and the largest recent swing of its reports (m, fading over
    /// [`SWING_FADE_S`]): it moves only once it is [`SWING_FACTOR`] times
    /// that swing from there.
    pub stood_at_m: Point,
    pub swing_m: f64,
}

impl Track {
    /// Its centre predicted at mission time `t_s` (constant velocity).
    pub fn predicted_at(&self, t_s: f64) -> Point {
        self.position_m + self.velocity_mps * (t_s - self.last_seen_s)
    }

    pub fn speed_mps(&self) -> f64 {
        self.velocity_mps.norm()
    }

    /// It set off less than [`SETTLING_S`] ago: its speed may still be
    /// rising towards the true one.
    pub fn speed_settling(&self) -> bool {
        self.moving_since_s
            .is_some_and(|since| self.last_seen_s - since < SETTLING_S)
    }

    /// Old enough for its velocity to mean something.
    pub fn confirmed(&self, params: &TrackParams) -> bool {
        self.last_seen_s - self.first_seen_s >= params.confirm_s && self.reports >= 3
    }
}

/// One report of the perception source.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Report {
    pub centre_m: Point,
    pub r_avd_m: Option<f64>,
    /// Mission time at which it was taken (s).
    pub t_s: f64,
    /// Its motion can be told (a measured centre); false: the track never
    /// counts as moving (a sector ring's guessed centre).
    pub may_move: bool,
    /// How far its placement may have been swung by the UGV's turning (m):
    /// a track moves only once it is [`SWING_FACTOR`] times this from where
    /// it stood.
    pub swing_m: f64,
}

/// The tracks kept so far.
#[derive(Debug, Clone, Default)]
pub struct Tracker {
    params: TrackParams,
    tracks: Vec<Track>,
    next_id: u32,
    /// The reports of the previous step: the source's newest report of an
    /// obstacle is repeated while it is fresh, and counts once.
    previous: Vec<Report>,
}

/// Most tracks kept at once: a bound on the work per step, far above what a
/// rover's sensor sees.
pub const MAX_TRACKS: usize = 64;

impl Tracker {
    pub fn new(params: TrackParams) -> Self {
        Tracker {
            params,
            ..Tracker::default()
        }
    }

    pub fn params(&self) -> &TrackParams {
        &self.params
    }

    pub fn tracks(&self) -> &[Track] {
        &self.tracks
    }

    /// Takes the step's reports (a report seen before, repeated while it is
    /// fresh, is used once) and drops the tracks lost by `now_s`. Returns
    /// the ids of the tracks dropped.
    pub fn update(&mut self, now_s: f64, reports: &[Report]) -> Vec<u32> {
        let previous = std::mem::replace(&mut self.previous, reports.to_vec());
        let fresh: Vec<&Report> = reports
            .iter()
            .filter(|r| {
                r.centre_m.x.is_finite()
                    && r.centre_m.y.is_finite()
                    && r.t_s.is_finite()
                    && !previous.contains(r)
            })
            .collect();

        // Greedy global nearest neighbour: all (track, report) pairs inside
        // the gate, nearest first, each track and report used once.
        let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
        for (ti, track) in self.tracks.iter().enumerate() {
            for (ri, r) in fresh.iter().enumerate() {
                let d = (track.predicted_at(r.t_s) - r.centre_m).norm();
                if d <= self.params.gate_m {
                    pairs.push((d, ti, ri));
                }
            }
        }
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut track_used = vec![false; self.tracks.len()];
        let mut report_used = vec![false; fresh.len()];
        for (_, ti, ri) in pairs {
            if track_used[ti] || report_used[ri] {
                continue;
            }
            track_used[ti] = true;
            report_used[ri] = true;
            let params = self.params;
            correct(&mut self.tracks[ti], fresh[ri], &params);
        }
        for (ri, r) in fresh.iter().enumerate() {
            if report_used[ri] {
                continue;
            }
            if self.tracks.len() >= MAX_TRACKS {
                // The oldest-seen track makes room.
                if let Some(i) = (0..self.tracks.len()).min_by(|&a, &b| {
                    self.tracks[a]
                        .last_seen_s
                        .total_cmp(&self.tracks[b].last_seen_s)
                }) {
                    self.tracks.remove(i);
                }
            }
            self.tracks.push(Track {
                id: self.next_id,
                position_m: r.centre_m,
                velocity_mps: Point::zeros(),
                r_avd_m: r.r_avd_m,
                first_position_m: r.centre_m,
                first_seen_s: r.t_s,
                last_seen_s: r.t_s,
                reports: 1,
                moving: false,
                ever_moved: false,
                still_since_s: None,
                moving_since_s: None,
                may_move: r.may_move,
                stood_at_m: r.centre_m,
                swing_m: r.swing_m,
            });
            self.next_id = self.next_id.wrapping_add(1);
        }

        let lost_after_s = self.params.lost_after_s;
        let mut dropped = Vec::new();
        self.tracks.retain(|t| {
            let keep = now_s - t.last_seen_s <= lost_after_s;
            if !keep {
                dropped.push(t.id);
            }
            keep
        });
        dropped
    }
}

/// The alpha-beta correction of `track` by `report`, and its moving flag.
fn correct(track: &mut Track, report: &Report, params: &TrackParams) {
    let dt = report.t_s - track.last_seen_s;
    if dt <= 1e-6 {
        // Two reports of one instant: average the position, keep the velocity.
        track.position_m = 0.5 * (track.position_m + report.centre_m);
    } else {
        let predicted = track.predicted_at(report.t_s);
        let residual = report.centre_m - predicted;
        track.position_m = predicted + ALPHA * residual;
        track.velocity_mps += (BETA / dt) * residual;
        track.last_seen_s = report.t_s;
    }
    track.reports = track.reports.saturating_add(1);
    if report.r_avd_m.is_some() {
        track.r_avd_m = report.r_avd_m;
    }
    track.may_move &= report.may_move;
    if !track.moving {
        // The swing of the last half second or so: what a turn long ago
        // did to a far report says nothing of this one.
        let fade = (-dt.max(0.0) / SWING_FADE_S).exp();
        track.swing_m = (track.swing_m * fade).max(report.swing_m);
    }
    if track.confirmed(params) && track.may_move {
        let speed = track.speed_mps();
        let gone_m = (track.position_m - track.stood_at_m).norm();
        let beyond_swing = gone_m >= SWING_FACTOR * track.swing_m;
        if speed > params.moving_above_mps && (track.moving || beyond_swing) {
            track.moving = true;
            track.ever_moved = true;
            track.still_since_s = None;
            track.moving_since_s.get_or_insert(report.t_s);
        } else if speed < params.static_below_mps && track.moving {
            let since = *track.still_since_s.get_or_insert(report.t_s);
            if report.t_s - since >= params.still_for_s {
                track.moving = false;
                track.still_since_s = None;
                track.moving_since_s = None;
                track.stood_at_m = track.position_m;
                track.swing_m = 0.0;
            }
        } else {
            track.still_since_s = None;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn report(x: f64, y: f64, t_s: f64) -> Report {
        Report {
            centre_m: Point::new(x, y),
            r_avd_m: None,
            t_s,
            may_move: true,
            swing_m: 0.0,
        }
    }

    /// A small deterministic noise in [-a, a].
    fn jitter(i: u64, a: f64) -> f64 {
        let z = (i.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 11) as f64 / (1u64 << 53) as f64;
        a * (2.0 * z - 1.0)
    }

    #[test]
    fn a_walking_person_gets_its_velocity_and_is_moving() {
        // GIVEN a person walking north at 1.2 m/s, reported at 10 Hz with ±3 cm noise
        let mut tracker = Tracker::new(TrackParams::default());
        for i in 0..30u64 {
            let t = i as f64 * 0.1;
            let r = report(
                2.0 + jitter(i, 0.03),
                -3.0 + 1.2 * t + jitter(i + 99, 0.03),
                t,
            );
            tracker.update(t, &[r]);
        }
        // THEN one track, moving, with the velocity within 0.15 m/s (the
        // gains trade this noise for a fast rise after setting off)
        let tracks = tracker.tracks();
        assert_eq!(tracks.len(), 1);
        let v = tracks[0].velocity_mps;
        assert!((v.x).abs() < 0.15 && (v.y - 1.2).abs() < 0.15, "{v:?}");
        assert!(tracks[0].moving);
    }

    #[test]
    fn a_walker_turning_round_stays_moving_and_one_who_stops_is_static_later() {
        // GIVEN a walker going east at 0.3 m/s, turning back west at 5 s,
        // and standing still from 10 s
        let mut tracker = Tracker::new(TrackParams::default());
        let x_at = |t: f64| {
            if t < 5.0 {
                0.3 * t
            } else if t < 10.0 {
                1.5 - 0.3 * (t - 5.0)
            } else {
                0.0
            }
        };
        let mut moving_until = 0.0;
        for i in 0..200u64 {
            let t = i as f64 * 0.1;
            tracker.update(t, &[report(x_at(t), 0.0, t)]);
            if tracker.tracks()[0].moving {
                moving_until = t;
            }
            // THEN through the turn it never stops moving
            if (1.0..12.0).contains(&t) {
                assert!(
                    tracker.tracks()[0].moving,
                    "at {t:.1} s: {:?}",
                    tracker.tracks()[0]
                );
            }
        }
        // AND it is static about 3 s after it stood still
        assert!(
            (12.0..15.0).contains(&moving_until),
            "moving until {moving_until}"
        );
    }

    #[test]
    fn a_person_setting_off_reads_most_of_their_speed_within_half_a_second() {
        // GIVEN a person standing 2 s, then walking north at 1.2 m/s
        let mut tracker = Tracker::new(TrackParams::default());
        let y_at = |t: f64| if t < 2.0 { 0.0 } else { 1.2 * (t - 2.0) };
        for i in 0..=25u64 {
            let t = i as f64 * 0.1;
            tracker.update(t, &[report(0.0, y_at(t), t)]);
        }
        // THEN at 2.5 s the track moves, settling, at over 1 m/s
        let t = tracker.tracks()[0];
        assert!(t.moving && t.speed_settling(), "{t:?}");
        assert!(t.velocity_mps.y > 1.0, "{t:?}");
    }

    #[test]
    fn a_sector_rings_guessed_centre_never_moves() {
        // GIVEN reports that cannot tell motion (a sector ring), sliding at 0.5 m/s
        let mut tracker = Tracker::new(TrackParams::default());
        for i in 0..30u64 {
            let t = i as f64 * 0.1;
            let r = Report {
                may_move: false,
                swing_m: 0.0,
                ..report(0.5 * t, 0.0, t)
            };
            tracker.update(t, &[r]);
        }
        // THEN the track stays static (the chapter-3 planner's circle)
        assert_eq!(tracker.tracks().len(), 1);
        assert!(!tracker.tracks()[0].moving);
    }

    #[test]
    fn a_standing_box_with_noise_stays_static() {
        let mut tracker = Tracker::new(TrackParams::default());
        for i in 0..100u64 {
            let t = i as f64 * 0.1;
            tracker.update(t, &[report(1.0 + jitter(i, 0.03), jitter(i + 7, 0.03), t)]);
        }
        assert_eq!(tracker.tracks().len(), 1);
        assert!(!tracker.tracks()[0].moving, "{:?}", tracker.tracks()[0]);
    }

    #[test]
    fn a_box_swung_by_the_pose_of_a_turning_ugv_goes_nowhere_and_stays_static() {
        // GIVEN a box 1.56 m away whose reports swing 6 cm back and forth
        // over a second (placed with a yaw 40 ms off while the UGV turns at
        // 1 rad/s: measured over UDP), so that its speed estimate passes
        // 0.15 m/s; the supervisor says each may be swung by 1 × 1.56 ×
        // POSE_SKEW_S
        let mut tracker = Tracker::new(TrackParams::default());
        let mut fastest = 0.0_f64;
        for i in 0..100u64 {
            let t = i as f64 * 0.1;
            let swing = 0.06 * (std::f64::consts::TAU * t).sin();
            let r = Report {
                swing_m: 1.56 * 0.05,
                ..report(1.0, 1.2 + swing, t)
            };
            tracker.update(t, &[r]);
            fastest = fastest.max(tracker.tracks()[0].speed_mps());
            // THEN it never moves
            assert!(
                !tracker.tracks()[0].ever_moved,
                "{t}: {:?}",
                tracker.tracks()[0]
            );
        }
        assert!(fastest > 0.15, "the swing reads as a walk: {fastest}");
    }

    #[test]
    fn two_people_passing_close_keep_their_tracks() {
        // GIVEN two people walking towards each other 0.5 m apart sideways
        let mut tracker = Tracker::new(TrackParams::default());
        for i in 0..50u64 {
            let t = i as f64 * 0.1;
            let a = report(-2.5 + 1.0 * t, 0.25, t);
            let b = report(2.5 - 1.0 * t, -0.25, t);
            // Reported in either order.
            if i % 2 == 0 {
                tracker.update(t, &[a, b]);
            } else {
                tracker.update(t, &[b, a]);
            }
        }
        // THEN still two tracks, each with its own direction
        let tracks = tracker.tracks();
        assert_eq!(tracks.len(), 2);
        let east = tracks.iter().find(|t| t.id == 0).unwrap();
        assert!(east.velocity_mps.x > 0.8, "{east:?}");
        assert!(east.position_m.y > 0.0);
        let west = tracks.iter().find(|t| t.id == 1).unwrap();
        assert!(west.velocity_mps.x < -0.8, "{west:?}");
    }

    #[test]
    fn a_track_not_seen_is_aged_out_and_repeated_reports_count_once() {
        let mut tracker = Tracker::new(TrackParams::default());
        let r = report(1.0, 1.0, 0.0);
        tracker.update(0.0, &[r]);
        // The same report repeated while fresh does not add reports.
        tracker.update(0.1, &[r]);
        assert_eq!(tracker.tracks()[0].reports, 1);
        assert!(tracker.update(0.9, &[]).is_empty());
        assert_eq!(tracker.update(1.2, &[]), vec![0]);
        assert!(tracker.tracks().is_empty());
        // A new report there later is a new track.
        tracker.update(2.0, &[report(1.0, 1.0, 2.0)]);
        assert_eq!(tracker.tracks()[0].id, 1);
    }

    #[test]
    fn non_finite_reports_are_ignored() {
        let mut tracker = Tracker::new(TrackParams::default());
        tracker.update(
            0.0,
            &[
                report(f64::NAN, 0.0, 0.0),
                report(0.0, f64::INFINITY, 0.0),
                report(0.0, 0.0, f64::NAN),
            ],
        );
        assert!(tracker.tracks().is_empty());
    }
}
