//! Every mission file in `missions/` loads and validates, and the thesis
//! missions carry the settings of the thesis experiments (chapter 4).

use std::path::PathBuf;
use tandem::mission::{Mission, PhaseKind, Priority, UavStart, UgvMotion, Until};

fn missions_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("missions")
}

fn load(name: &str) -> Mission {
    let path = missions_dir().join(name);
    Mission::load(&path).unwrap_or_else(|e| panic!("{e}"))
}

/// The phase kinds in order, as the file names them, with the UGV motion of
/// take-offs and landings and the duration of timed phases.
fn phase_summary(m: &Mission) -> Vec<String> {
    m.phases
        .iter()
        .map(|p| match &p.kind {
            PhaseKind::TakeOff { ugv, .. } | PhaseKind::Land { ugv, .. } => {
                let motion = if *ugv == UgvMotion::Moving {
                    "moving"
                } else {
                    "stopped"
                };
                format!("{}({motion})", p.kind.name())
            }
            PhaseKind::Navigate {
                until: Until::Duration { s },
                ..
            }
            | PhaseKind::Ride {
                until: Until::Duration { s },
            }
            | PhaseKind::Hold {
                until: Until::Duration { s },
            } => format!("{} {s}s", p.kind.name()),
            other => other.name().to_string(),
        })
        .collect()
}

#[test]
fn every_mission_file_loads_and_validates() {
    let mut count = 0;
    for entry in std::fs::read_dir(missions_dir()).expect("missions/ is readable") {
        let path = entry.expect("directory entry").path();
        if path.extension().and_then(|e| e.to_str()) != Some("toml") {
            continue;
        }
        let m = Mission::load(&path).unwrap_or_else(|e| panic!("{e}"));
        assert!(!m.phases.is_empty(), "{}: no phases", path.display());
        assert!(m.path.length_m() > 0.0, "{}: empty path", path.display());
        count += 1;
    }
    assert!(
        count >= 7,
        "expected the 7 thesis missions, found {count} files"
    );
}

const STATIC: [&str; 3] = ["takeoff(stopped)", "navigate 30s", "land(stopped)"];
const MOVING: [&str; 7] = [
    "takeoff(stopped)",
    "navigate 20s",
    "land(moving)",
    "ride 10s",
    "takeoff(moving)",
    "navigate 15s",
    "land(stopped)",
];

#[test]
fn thesis_missions_carry_the_thesis_settings() {
    // (file, Vmax or Vd, speed reduction, priority, phases)
    let cases: [(&str, f64, bool, Priority, &[&str]); 7] = [
        (
            "thesis_4_1_1_vd045.toml",
            0.45,
            false,
            Priority::None,
            &STATIC,
        ),
        (
            "thesis_4_1_1_vd050.toml",
            0.5,
            false,
            Priority::None,
            &STATIC,
        ),
        (
            "thesis_4_1_1_vmax045.toml",
            0.45,
            true,
            Priority::None,
            &STATIC,
        ),
        (
            "thesis_4_1_1_vmax065.toml",
            0.65,
            true,
            Priority::None,
            &STATIC,
        ),
        ("thesis_4_1_2.toml", 0.5, true, Priority::None, &MOVING),
        (
            "thesis_4_2_1.toml",
            0.5,
            true,
            Priority::Shape,
            &["takeoff(stopped)", "navigate 60s", "land(stopped)"],
        ),
        ("thesis_4_2_2.toml", 0.5, true, Priority::Shape, &MOVING),
    ];
    for (file, vmax_mps, reduction, priority, phases) in cases {
        let m = load(file);
        assert_eq!(m.controller.vmax_mps, vmax_mps, "{file}: vmax");
        assert_eq!(
            m.controller.speed_reduction, reduction,
            "{file}: speed reduction"
        );
        assert_eq!(m.controller.priority, priority, "{file}: priority");
        assert_eq!(phase_summary(&m), phases, "{file}: phases");
        // Common to chapter 4: gains (4.4), the UAV starts on the platform,
        // the closed figure eight (4.1), formations (4.2) and (4.3).
        assert_eq!(
            m.controller.l1,
            [1.2, 1.2, 1.0, 3.0, 1.5, 1.5],
            "{file}: L1"
        );
        assert_eq!(m.controller.ld, [2.0, 2.0, 1.8, 5.0], "{file}: Ld");
        assert_eq!(m.uav.start, UavStart::Platform, "{file}: UAV start");
        assert!(m.path.is_closed(), "{file}: path closed");
        let cruise = m.formation(&m.formation_id("cruise").expect("cruise formation"));
        assert_eq!(cruise.rho_m, 1.2);
        assert!((cruise.beta.at(0.0) - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        let landing = m.formation(&m.formation_id("landing").expect("landing formation"));
        assert_eq!(landing.rho_m, 0.75);
        assert!((landing.alpha.at(0.3) - (0.3 + std::f64::consts::PI)).abs() < 1e-9);
        assert!((landing.beta.at(0.3) - 4.0 * std::f64::consts::PI / 9.0).abs() < 1e-12);
    }
}

#[test]
fn figure_eight_has_the_thesis_size() {
    let m = load("thesis_4_1_1_vd045.toml");
    // x spans ±0.8 m and y ±1.2 m (4.1).
    let (mut x_max, mut y_max) = (0.0f64, 0.0f64);
    for p in m.path.points() {
        x_max = x_max.max(p.x.abs());
        y_max = y_max.max(p.y.abs());
    }
    assert!((x_max - 0.8).abs() < 1e-3, "x extent {x_max}");
    assert!((y_max - 1.2).abs() < 1e-3, "y extent {y_max}");
    // The UGV starts on the path at the origin, heading along it.
    assert!(m.ugv.start.x_m.abs() < 1e-9 && m.ugv.start.y_m.abs() < 1e-9);
    assert!((m.ugv.start.yaw_rad - m.path.heading_at(0.0)).abs() < 1e-3);
}

/// The mission-key reference is the limits table as it is: regenerate it
/// with `cargo run -- keys > missions/KEYS.md` after changing a limit.
#[test]
fn keys_md_is_the_limits_table() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("missions/KEYS.md");
    let file = std::fs::read_to_string(&path).expect("missions/KEYS.md");
    assert_eq!(
        file.trim_end(),
        tandem::mission::limits::markdown().trim_end(),
        "missions/KEYS.md is stale: run `cargo run -- keys > missions/KEYS.md`"
    );
}
