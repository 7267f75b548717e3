//! The obstacles' time windows and motions, read from whole missions.

/// The integration tests' mission texts (one builder for both).
#[path = "../../../tests/common/mission_text.rs"]
mod mission_text;

/// The time window of world obstacles (`appears_after_s`, `disappears_after_s`).
mod obstacle_window_tests {
    use crate::mission::Mission;

    /// A 10 m line with the UAV flying from the start.
    pub(super) fn base() -> String {
        super::mission_text::MissionText::waypoints("window", "[[0, 0], [10, 0]]")
            .uav_start(0.0, 0.0, 1.0)
            .text()
    }

    fn with_obstacle(table: &str, keys: &str) -> String {
        let base = base();
        format!("{base}\n[[{table}]]\nx_m = 5\ny_m = 0.3\nradius_m = 0.2\n{keys}")
    }

    pub(super) fn refusal(text: &str) -> String {
        match Mission::from_toml_str(text) {
            Ok(_) => panic!("accepted but should be refused:\n{text}"),
            Err(e) => e.to_string(),
        }
    }

    /// 1-based line of the first line holding `needle`.
    pub(super) fn line_of(text: &str, needle: &str) -> usize {
        text.lines()
            .position(|l| l.contains(needle))
            .map_or(0, |i| i + 1)
    }

    #[test]
    fn a_world_obstacle_stands_in_its_window_and_by_default_always() {
        let m =
            Mission::from_toml_str(&with_obstacle("world.obstacles", "")).expect("valid mission");
        let o = &m.world.obstacles[0];
        assert_eq!((o.appears_after_s, o.disappears_after_s), (0.0, None));
        assert!(o.present_at(0.0) && o.present_at(1e6));

        let text = with_obstacle(
            "world.obstacles",
            "appears_after_s = 40\ndisappears_after_s = 80.5\n",
        );
        let o = Mission::from_toml_str(&text)
            .expect("valid mission")
            .world
            .obstacles[0]
            .clone();
        assert_eq!(
            (o.appears_after_s, o.disappears_after_s),
            (40.0, Some(80.5))
        );
        assert!(!o.present_at(39.9) && o.present_at(40.0) && o.present_at(80.4));
        assert!(!o.present_at(80.5), "gone at disappears_after_s");
    }

    #[test]
    fn bad_windows_are_refused_by_key_and_line() {
        let text = with_obstacle("world.obstacles", "appears_after_s = -1\n");
        let msg = refusal(&text);
        let line = line_of(&text, "appears_after_s");
        assert!(
            msg.contains(&format!("line {line}"))
                && msg.contains("world.obstacles[0].appears_after_s: "),
            "{msg}"
        );

        let text = with_obstacle(
            "world.obstacles",
            "appears_after_s = 50\ndisappears_after_s = 50\n",
        );
        let msg = refusal(&text);
        let line = line_of(&text, "disappears_after_s");
        assert!(
            msg.contains(&format!("line {line}"))
                && msg.contains("world.obstacles[0].disappears_after_s: ")
                && msg.contains("not after appears_after_s = 50"),
            "{msg}"
        );

        // A known obstacle is a map held from the start: no window.
        let text = with_obstacle("avoidance.known_obstacles", "disappears_after_s = 9\n");
        let msg = refusal(&text);
        let line = line_of(&text, "disappears_after_s");
        assert!(
            msg.contains(&format!("line {line}"))
                && msg.contains("avoidance.known_obstacles[0].disappears_after_s: ")
                && msg.contains("[[world.obstacles]]"),
            "{msg}"
        );
    }
}

/// World obstacles' motions (`motion` and the keys of each kind).
mod obstacle_motion_tests {
    use crate::mission::Mission;
    use nalgebra::Vector2;
    use tandem_sitl::physics::motion::{Motion, MotionKind, WalkArea};

    fn with_obstacle(table: &str, keys: &str) -> String {
        let base = super::obstacle_window_tests::base();
        format!("{base}\n[[{table}]]\nx_m = 5\ny_m = 0.3\nradius_m = 0.2\n{keys}")
    }

    fn motion_of(keys: &str) -> Motion {
        Mission::from_toml_str(&with_obstacle("world.obstacles", keys))
            .expect("valid mission")
            .world
            .obstacles[0]
            .motion
            .clone()
    }

    #[test]
    fn each_motion_kind_is_read_with_its_keys() {
        assert_eq!(motion_of(""), Motion::default());
        let m = motion_of("motion = \"line\"\nvelocity_mps = [0, -1.2]\nstart_after_s = 4\n");
        assert_eq!(
            m.kind,
            MotionKind::Line {
                velocity_mps: Vector2::new(0.0, -1.2)
            }
        );
        assert_eq!(m.start_after_s, 4.0);
        let m = motion_of(
            "motion = \"loop\"\nwaypoints = [[8, 0.3], [8, 3]]\nspeed_mps = 1\nstart_jitter_s = 6\n",
        );
        assert_eq!(
            m.kind,
            MotionKind::Loop {
                waypoints_m: vec![Vector2::new(8.0, 0.3), Vector2::new(8.0, 3.0)],
                speed_mps: 1.0
            }
        );
        assert_eq!(m.start_jitter_s, 6.0);
        let m = motion_of(
            "motion = \"walk\"\nspeed_mps = 0.8\nwalk_area_m = [3, -2, 7, 2]\nwalk_leg_s = 3\nwalk_seed = 11\ngives_way = true\n",
        );
        assert_eq!(
            m.kind,
            MotionKind::Walk {
                speed_mps: 0.8,
                leg_mean_s: 3.0,
                area: WalkArea {
                    min_m: Vector2::new(3.0, -2.0),
                    max_m: Vector2::new(7.0, 2.0),
                },
            }
        );
        assert_eq!((m.seed, m.gives_way), (Some(11), true));
    }

    #[test]
    fn bad_motions_are_refused_by_key_and_line() {
        for (keys, key, needle, words) in [
            (
                "motion = \"line\"\nvelocity_mps = [1, 0]\nwaypoints = [[1, 1]]\n",
                "world.obstacles[0].waypoints",
                "waypoints = [[1",
                "is a key of motion = \"loop\", not of motion = \"line\"",
            ),
            (
                "walk_seed = 3\n",
                "world.obstacles[0].walk_seed",
                "walk_seed",
                "not of motion = \"static\"",
            ),
            (
                "motion = \"fly\"\n",
                "world.obstacles[0].motion",
                "motion",
                "write \"static\", \"line\", \"loop\" or \"walk\"",
            ),
            (
                "motion = \"line\"\n",
                "world.obstacles[0].velocity_mps",
                "[[world.obstacles]]",
                "missing: motion = \"line\" needs",
            ),
            (
                "motion = \"line\"\nvelocity_mps = [8, 8]\n",
                "world.obstacles[0].velocity_mps",
                "velocity_mps",
                "at most 10 m/s",
            ),
            (
                "motion = \"loop\"\nwaypoints = [[5, 0.3]]\nspeed_mps = 1\n",
                "world.obstacles[0].waypoints",
                "waypoints = [[5",
                "no length",
            ),
            (
                "motion = \"loop\"\nwaypoints = [[5, 20000]]\nspeed_mps = 1\n",
                "world.obstacles[0].waypoints[0]",
                "waypoints = [[5",
                "each coordinate must be -10000 to 10000 m",
            ),
            (
                "motion = \"loop\"\nwaypoints = [\n  [8, 0.3],\n  [8, nan],\n]\nspeed_mps = 1\n",
                "world.obstacles[0].waypoints[1]",
                "[8, nan]",
                "with 2 finite numbers",
            ),
            (
                "motion = \"walk\"\nspeed_mps = 11\nwalk_area_m = [0, 0, 9, 9]\n",
                "world.obstacles[0].speed_mps",
                "speed_mps",
                "at most 10 m/s",
            ),
            (
                "motion = \"walk\"\nspeed_mps = 1\nwalk_area_m = [6, 0, 9, 9]\n",
                "world.obstacles[0].walk_area_m",
                "walk_area_m",
                "starts inside its area",
            ),
            (
                "motion = \"walk\"\nspeed_mps = 1\nwalk_area_m = [0, 0, 9]\n",
                "world.obstacles[0].walk_area_m",
                "walk_area_m",
                "[x_min, y_min, x_max, y_max]",
            ),
            (
                "motion = \"line\"\nvelocity_mps = [1, 0]\nstart_jitter_s = -1\n",
                "world.obstacles[0].start_jitter_s",
                "start_jitter_s",
                "give 0 to 86400 s",
            ),
        ] {
            let text = with_obstacle("world.obstacles", keys);
            let msg = super::obstacle_window_tests::refusal(&text);
            let line = super::obstacle_window_tests::line_of(&text, needle);
            assert!(
                msg.contains(&format!("{key}: ")) && msg.contains(words),
                "{keys:?}: {msg}"
            );
            assert!(
                msg.contains(&format!("line {line}")),
                "{keys:?}: line {line}: {msg}"
            );
        }
        // A known obstacle is a fixed map: it does not move.
        let text = with_obstacle(
            "avoidance.known_obstacles",
            "motion = \"line\"\nvelocity_mps = [1, 0]\n",
        );
        let msg = super::obstacle_window_tests::refusal(&text);
        assert!(
            msg.contains("avoidance.known_obstacles[0].motion: ") && msg.contains("cannot move"),
            "{msg}"
        );
    }
}
