//! The plots of the thesis missions are valid SVG and show what they claim.

use std::path::{Path, PathBuf};
use tandem::mission::Mission;
use tandem::report::plots::{self, ERROR_LABELS};
use tandem::run::folder::{self, PLOTS_DIR};
use tandem::run::lockstep::{SimOptions, SimRun};

fn fly(mission_text: &str, name: &str) -> (PathBuf, SimRun) {
    let m = Mission::from_toml_str(mission_text).expect("mission validates");
    let dir = std::env::temp_dir().join(format!("tandem-plots-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let run = folder::sim_to_folder(&m, &SimOptions::default(), &dir, &mut |_| {}).expect("sim");
    (dir, run)
}

fn thesis_4_1_2() -> String {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("missions/thesis_4_1_2.toml");
    std::fs::read_to_string(p).expect("mission file")
}

fn hex(c: plotters::style::RGBColor) -> String {
    format!("#{:02X}{:02X}{:02X}", c.0, c.1, c.2)
}

/// Elements named `tag` whose attribute `attr` is colour `c`.
fn count(doc: &roxmltree::Document, tag: &str, attr: &str, c: plotters::style::RGBColor) -> usize {
    let want = hex(c);
    doc.descendants()
        .filter(|n| n.has_tag_name(tag) && n.attribute(attr) == Some(want.as_str()))
        .count()
}

fn texts(doc: &roxmltree::Document) -> Vec<String> {
    doc.descendants()
        .filter(|n| n.has_tag_name("text"))
        .map(|n| n.text().unwrap_or("").trim().to_string())
        .collect()
}

fn parse(dir: &Path, file: &str) -> String {
    std::fs::read_to_string(dir.join(PLOTS_DIR).join(file)).expect("plot written")
}

#[test]
fn thesis_4_1_2_plots_show_tracks_errors_speeds_and_landings() {
    // GIVEN thesis 4.1.2 (two take-offs, a landing on the moving UGV, no obstacles)
    let (dir, run) = fly(&thesis_4_1_2(), "4-1-2");
    let s = &run.summary;

    // path.svg: one polyline per track (legend entries are bars, not lines)
    let text = parse(&dir, plots::PATH_SVG);
    let doc = roxmltree::Document::parse(&text).expect("path.svg is XML");
    for (what, tag, attr, colour, n) in [
        ("mission path", "polyline", "stroke", plots::PATH_COLOUR, 1),
        ("UGV h1 track", "polyline", "stroke", plots::UGV_COLOUR, 1),
        ("UAV track", "polyline", "stroke", plots::UAV_COLOUR, 1),
        ("no arcs", "polyline", "stroke", plots::ARC_COLOUR, 0),
        ("no obstacles", "polygon", "fill", plots::OBSTACLE_COLOUR, 0),
    ] {
        assert_eq!(count(&doc, tag, attr, colour), n, "{what}");
    }
    // The 7 phases: a UGV triangle and a UAV dot at each start (+1 legend glyph each).
    assert_eq!(count(&doc, "polygon", "fill", plots::UGV_COLOUR), 7 + 1);
    assert_eq!(count(&doc, "circle", "fill", plots::UAV_COLOUR), 7 + 1);
    // Equal axis scale: the root is the declared size.
    let svg = doc.root_element();
    assert_eq!(svg.attribute("width"), Some("900"));

    // errors.svg: five subplots, landed intervals shaded
    let text = parse(&dir, plots::ERRORS_SVG);
    let doc = roxmltree::Document::parse(&text).expect("errors.svg is XML");
    let labels = texts(&doc);
    for l in ERROR_LABELS {
        assert_eq!(labels.iter().filter(|t| t.as_str() == l).count(), 1, "{l}");
    }
    assert_eq!(
        count(&doc, "polyline", "stroke", plots::UAV_COLOUR),
        5,
        "one curve per subplot"
    );
    // Landed at the start, during the ride and after the final landing: 3 bands x 5.
    assert_eq!(count(&doc, "rect", "fill", plots::LANDED_SHADE), 3 * 5);

    // ugv_speed.svg: measured v and ω, Vd; commands dashed (a polyline per dash)
    let text = parse(&dir, plots::UGV_SPEED_SVG);
    let doc = roxmltree::Document::parse(&text).expect("ugv_speed.svg is XML");
    assert_eq!(count(&doc, "polyline", "stroke", plots::UGV_COLOUR), 2);
    assert_eq!(count(&doc, "polyline", "stroke", plots::VD_COLOUR), 1);
    assert!(count(&doc, "polyline", "stroke", plots::COMMAND_COLOUR) > 10);

    // height.svg: a take-off marker per take-off, a dot per landing (+ legend)
    let text = parse(&dir, plots::HEIGHT_SVG);
    let doc = roxmltree::Document::parse(&text).expect("height.svg is XML");
    assert_eq!(s.takeoffs, 2);
    assert_eq!(
        count(&doc, "polygon", "fill", plots::TAKEOFF_COLOUR),
        s.takeoffs + 1
    );
    assert_eq!(
        count(&doc, "circle", "fill", plots::UAV_COLOUR),
        s.landings.len() + 1
    );
    assert!(
        count(&doc, "polyline", "stroke", plots::PLATFORM_COLOUR) > 0,
        "platform line"
    );
    assert!(texts(&doc)
        .iter()
        .any(|t| t.starts_with("platform top 0.30 m")));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn obstacles_are_drawn_with_their_avoidance_circles_and_arcs() {
    // GIVEN thesis 4.1.2 with avoidance on and an obstacle on the path's right lobe
    let text = thesis_4_1_2().replace(
        "[avoidance]\nenabled = false",
        "[avoidance]\nenabled = true",
    ) + "\n[[world.obstacles]]\nx_m = 0.8\ny_m = 0.85\nradius_m = 0.1\nr_avd_m = 0.45\n";
    let (dir, run) = fly(&text, "obstacle");
    assert!(
        !run.arcs.is_empty(),
        "the formation went around the obstacle"
    );
    // THEN path.svg has the obstacle body, its dashed circle and one line per arc
    let svg = parse(&dir, plots::PATH_SVG);
    let doc = roxmltree::Document::parse(&svg).expect("path.svg is XML");
    assert_eq!(count(&doc, "polygon", "fill", plots::OBSTACLE_COLOUR), 1);
    assert!(
        count(&doc, "polyline", "stroke", plots::AVOIDANCE_COLOUR) > 10,
        "dashed circle"
    );
    assert_eq!(
        count(&doc, "polyline", "stroke", plots::ARC_COLOUR),
        run.arcs.len()
    );
    // ... and `report` redraws the same file from the folder alone
    std::fs::remove_dir_all(dir.join(PLOTS_DIR)).expect("remove plots");
    plots::render_run_folder(&dir).expect("redraw");
    assert_eq!(parse(&dir, plots::PATH_SVG), svg);
    std::fs::remove_dir_all(&dir).ok();
}

/// A run folder whose steps hold inf, NaN and ±1e308 (a
/// run from before the plausibility limits, or an edited file) is redrawn
/// without a panic: plots of the finite values, or an error.
#[test]
fn hostile_numbers_in_a_run_folder_never_panic_the_plots() {
    let (dir, _) = fly(&thesis_4_1_2(), "hostile");
    let steps = dir.join("steps.csv");
    let text = std::fs::read_to_string(&steps).expect("steps");
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let poison = ["inf", "-inf", "NaN", "1e308", "-1e308"];
    for (i, line) in lines.iter_mut().enumerate().skip(1) {
        let mut cells: Vec<String> = line.split(',').map(str::to_string).collect();
        // Every numeric column of some rows, and one column of every row.
        for (j, cell) in cells.iter_mut().enumerate() {
            if cell.parse::<f64>().is_ok() && (i % 7 == 0 || j == i % 40) {
                *cell = poison[(i + j) % poison.len()].to_string();
            }
        }
        *line = cells.join(",");
    }
    std::fs::write(&steps, lines.join("\n") + "\n").expect("write");
    let drawn = std::panic::catch_unwind(|| plots::render_run_folder(&dir));
    assert!(drawn.is_ok(), "the plots panicked");
    let _ = std::fs::remove_dir_all(&dir);
}

/// GIVEN the field 4.1.2 run with the landing-target camera, THEN
/// `offset.svg` draws the estimate and the simulation's true offset on each
/// axis and the sightings on the σ subplot, and `approach.svg` draws both
/// landings' approaches with the sightings.
#[test]
fn the_offset_estimate_and_the_approach_are_drawn_with_the_sightings() {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("missions/field_4_1_2_target.toml");
    let text = std::fs::read_to_string(p).expect("mission file");
    let (dir, run) = fly(&text, "offset");
    assert!(run.summary.completed, "{}", run.summary.human());
    let svg = parse(&dir, plots::OFFSET_SVG);
    let doc = roxmltree::Document::parse(&svg).expect("valid SVG");
    // Estimate (solid) and truth (dashed: many short segments) per axis.
    assert!(count(&doc, "polyline", "stroke", plots::UAV_COLOUR) >= 4);
    assert!(count(&doc, "polyline", "stroke", plots::TRUTH_COLOUR) >= 3);
    assert!(
        count(&doc, "circle", "fill", plots::SIGHTING_COLOUR) > 50,
        "the camera saw the marker for most of the flight"
    );
    let labels = texts(&doc);
    for want in ["east (m)", "north (m)", "up (m)", "σ horizontal (m)"] {
        assert!(labels.iter().any(|t| t == want), "{want}: {labels:?}");
    }
    let svg = parse(&dir, plots::APPROACH_SVG);
    let doc = roxmltree::Document::parse(&svg).expect("valid SVG");
    assert!(count(&doc, "polyline", "stroke", plots::UAV_COLOUR) >= 2);
    assert!(count(&doc, "circle", "fill", plots::SIGHTING_COLOUR) > 10);
    let _ = std::fs::remove_dir_all(&dir);
}

/// GIVEN thesis 4.1.2 with an obstacle walking a straight line
/// away from the path from mission time 5 s WHEN flown THEN the run carries
/// its trail (start point until 5 s, then the line, to the run's end), and
/// path.svg draws that trail as one polyline with the body faint at the
/// start, every 10 s and at the end.
#[test]
fn a_moving_obstacle_is_drawn_as_its_trail() {
    let text = thesis_4_1_2()
        + "\n[[world.obstacles]]\nx_m = 4\ny_m = -3\nradius_m = 0.2\n\
           motion = \"line\"\nvelocity_mps = [0, -0.05]\nstart_after_s = 5\n";
    let (dir, run) = fly(&text, "trail");
    let trail = &run.obstacles[0].trail;
    let end_s = run.summary.duration_s;
    assert!(trail.len() > 100, "{} samples", trail.len());
    // The world's truth, sampled every 0.1 s of mission time.
    assert!(
        trail[0][0] < 0.1 && trail[0][1..] == [4.0, -3.0],
        "{:?}",
        trail[0]
    );
    let last = trail[trail.len() - 1];
    // The last sample is the world's last 0.1 s sample before the end (at
    // 68.91 s for 69.0 s, measured), where the line puts the obstacle
    // exactly (measured: no error).
    assert!(
        last[0] <= end_s && end_s - last[0] < 0.1 + 1e-9,
        "{last:?} vs {end_s}"
    );
    let moved_m = 0.05 * (last[0] - 5.0);
    assert!((last[2] - (-3.0 - moved_m)).abs() < 1e-9, "{last:?}");
    assert!(trail
        .iter()
        .filter(|p| p[0] <= 5.0)
        .all(|p| p[1] == 4.0 && p[2] == -3.0));

    let svg = parse(&dir, plots::PATH_SVG);
    let doc = roxmltree::Document::parse(&svg).expect("path.svg is XML");
    let trails: Vec<_> = doc
        .descendants()
        .filter(|n| {
            n.has_tag_name("polyline")
                && n.attribute("stroke") == Some(hex(plots::TRAIL_COLOUR).as_str())
        })
        .collect();
    assert_eq!(trails.len(), 1, "one trail");
    let points = trails[0]
        .attribute("points")
        .unwrap_or("")
        .split_whitespace()
        .count();
    assert_eq!(points, trail.len(), "the trail's every sample is drawn");
    // Bodies at 0, 10, 20, ... s and at the end; no static body.
    let bodies = (end_s / plots::TRAIL_BODY_EVERY_S).floor() as usize + 2;
    assert_eq!(
        count(&doc, "polygon", "fill", plots::OBSTACLE_COLOUR),
        bodies,
        "a body at the start, every 10 s and at the end of {end_s} s"
    );
    // arcs.json carries the trail for a redraw.
    let arcs =
        std::fs::read_to_string(dir.join(tandem::report::record::ARCS_FILE)).expect("arcs.json");
    assert!(arcs.contains("\"trail\""), "{arcs}");
    std::fs::remove_dir_all(dir.join(PLOTS_DIR)).expect("remove plots");
    plots::render_run_folder(&dir).expect("redraw");
    assert_eq!(parse(&dir, plots::PATH_SVG), svg);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn arcs_round_a_cluster_ellipse_plot_the_ellipse_they_follow() {
    // GIVEN scenario 6 flown with avoidance.cluster = "ellipse",
    let p =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("missions/avoid_6_two_clusters_ellipse.toml");
    let text = std::fs::read_to_string(p).expect("mission file");
    let (dir, run) = fly(&text, "ellipse");
    // WHEN its arcs are recorded and plotted,
    let ellipses: Vec<_> = run.arcs.iter().filter_map(|a| a.ellipse.as_ref()).collect();
    // THEN the arcs round the grown clusters carry their ellipses, every
    // recorded arc point lies on the ellipse it goes round (or on the
    // lead-in inside it), and path.svg names the ellipse in its legend.
    assert!(
        ellipses.iter().any(|e| e.members.len() == 3),
        "{ellipses:?}"
    );
    for a in run.arcs.iter().filter(|a| a.ellipse.is_some()) {
        let e = a.ellipse.as_ref().unwrap();
        let (s, c) = e.heading_rad.sin_cos();
        let level = |p: &[f64; 2]| {
            let (dx, dy) = (p[0] - e.centre_m[0], p[1] - e.centre_m[1]);
            let (x, y) = (c * dx + s * dy, -s * dx + c * dy);
            (x / e.semi_major_m).powi(2) + (y / e.semi_minor_m).powi(2) - 1.0
        };
        assert!(
            a.points_m.iter().all(|p| level(p) < 1e-6),
            "arc {} leaves its ellipse",
            a.seq
        );
        assert!(
            level(a.points_m.last().unwrap()).abs() < 1e-6,
            "arc {} ends off it",
            a.seq
        );
    }
    let svg = parse(&dir, plots::PATH_SVG);
    let doc = roxmltree::Document::parse(&svg).expect("path.svg is XML");
    assert!(texts(&doc).iter().any(|t| t == "ellipse round a cluster"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// GIVEN the head-on mission (a person walking along the path at
/// the formation) WHEN flown THEN spacetime.svg is drawn: the formation's
/// progress as one line and the person's occupied stretches as bands that
/// move down the path over time; a run without moving obstacles has none.
#[test]
fn a_moving_obstacle_run_has_a_space_time_plot() {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("missions/moving_head_on.toml");
    let text = std::fs::read_to_string(p).expect("mission file");
    let (dir, run) = fly(&text, "spacetime");
    assert!(run.obstacles[0].moves());
    let svg = parse(&dir, plots::SPACETIME_SVG);
    let doc = roxmltree::Document::parse(&svg).expect("spacetime.svg is XML");
    assert!(
        count(&doc, "polyline", "stroke", plots::UGV_COLOUR) >= 1,
        "the progress line"
    );
    let bands = count(&doc, "rect", "fill", plots::AVOIDANCE_COLOUR);
    // The person is on the path for tens of seconds, a band every 0.5 s.
    assert!(bands > 40, "{bands} bands");
    let _ = std::fs::remove_dir_all(&dir);
    let (dir, _) = fly(&thesis_4_1_2(), "no-spacetime");
    assert!(!dir.join(PLOTS_DIR).join(plots::SPACETIME_SVG).exists());
    let _ = std::fs::remove_dir_all(&dir);
}
