//! Plots of a run, like the thesis figures (chapter 4, Figs 13–33), as SVG.
//!
//! In: a run folder's `steps.csv`, `arcs.json` and `mission.toml` — nothing
//! else, so `tandem report` can redraw an old run. Out: `plots/*.svg`:
//! - `path.svg`: XY view (equal axis scale) of the mission path, the UGV
//!   control point h1 and UAV tracks, both vehicles at every phase change
//!   (UGV: triangle pointing along its heading, UAV: dot, phase number),
//!   obstacles with their dashed avoidance circles and the arcs taken.
//! - `errors.svg`: x̃, ỹ, ρ̃, α̃, β̃ over time, five subplots (Figs 14 / 22),
//!   grey bands where the UAV is landed.
//! - `ugv_speed.svg`: UGV linear and angular speed against the commands and
//!   Vd (Figs 15 / 33).
//! - `height.svg`: UAV height over time (side view), the platform height,
//!   take-offs (▲) and touchdowns (●).
//! - `offset.svg` (missions that estimate the offset between the two
//!   position sources, `[relative]`): the estimate against the true offset
//!   (simulation) per axis, and its σ with the landing-target sightings.
//! - `approach.svg` (the same): each landing's horizontal distance from the
//!   platform centre and height above it, with the sightings.
//! - `spacetime.svg` (runs with moving obstacles): distance along the
//!   mission path against time: the formation's progress (thick where it is
//!   on an avoidance arc) and, at each instant, the stretch of path within
//!   r_avd of each obstacle; the formation's line never runs through a band.
//!
//! Each series has its own colour (the `*_COLOUR` constants), which is how
//! the tests find them in the SVG. Known limitations: SVG only — PNG would
//! need plotters' bitmap backend with a font rasteriser and image codecs;
//! text is laid out with plotters' built-in size estimate (no font files),
//! so legends may be a little wider than their text.

use crate::mission::{Mission, PhaseTag};
use crate::report::record::{ArcsFile, ARCS_FILE, MISSION_FILE, PLOTS_DIR, STEPS_FILE};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

pub const PATH_COLOUR: RGBColor = RGBColor(0x70, 0x70, 0x70);
pub const UGV_COLOUR: RGBColor = RGBColor(0x1F, 0x77, 0xB4);
pub const UAV_COLOUR: RGBColor = RGBColor(0xD6, 0x27, 0x28);
pub const ARC_COLOUR: RGBColor = RGBColor(0x2C, 0xA0, 0x2C);
/// Dashed circle the arcs follow where it differs from the obstacle's own.
pub const ARC_CIRCLE_COLOUR: RGBColor = RGBColor(0x98, 0xDF, 0x8A);
pub const OBSTACLE_COLOUR: RGBColor = RGBColor(0x40, 0x40, 0x40);
/// A moving obstacle's trail: the obstacle's grey, lighter.
pub const TRAIL_COLOUR: RGBColor = RGBColor(0x90, 0x90, 0x90);
/// A moving obstacle's body is drawn along its trail this often, s of mission time.
pub const TRAIL_BODY_EVERY_S: f64 = 10.0;
pub const AVOIDANCE_COLOUR: RGBColor = RGBColor(0xFF, 0x7F, 0x0E);
pub const COMMAND_COLOUR: RGBColor = RGBColor(0x94, 0x67, 0xBD);
pub const VD_COLOUR: RGBColor = RGBColor(0x17, 0xBE, 0xCF);
pub const PLATFORM_COLOUR: RGBColor = RGBColor(0x8C, 0x56, 0x4B);
pub const TAKEOFF_COLOUR: RGBColor = RGBColor(0x2C, 0xA0, 0x2C);
pub const LANDED_SHADE: RGBColor = RGBColor(0xE4, 0xE4, 0xE4);

pub const PATH_SVG: &str = "path.svg";
pub const ERRORS_SVG: &str = "errors.svg";
pub const UGV_SPEED_SVG: &str = "ugv_speed.svg";
pub const HEIGHT_SVG: &str = "height.svg";
pub const OFFSET_SVG: &str = "offset.svg";
pub const APPROACH_SVG: &str = "approach.svg";
pub const SPACETIME_SVG: &str = "spacetime.svg";
/// Landing-target sightings and true values in `offset.svg` / `approach.svg`.
pub const SIGHTING_COLOUR: RGBColor = RGBColor(0x2C, 0xA0, 0x2C);
pub const TRUTH_COLOUR: RGBColor = RGBColor(0x30, 0x30, 0x30);

/// The y-axis labels of the five subplots of `errors.svg`.
pub const ERROR_LABELS: [&str; 5] = ["x̃ (m)", "ỹ (m)", "ρ̃ (m)", "α̃ (rad)", "β̃ (rad)"];
const ERROR_COLUMNS: [&str; 5] = [
    "x_err_m",
    "y_err_m",
    "rho_err_m",
    "alpha_err_rad",
    "beta_err_rad",
];

const MARGIN_PX: u32 = 12;
const X_LABEL_PX: u32 = 40;
const Y_LABEL_PX: u32 = 65;
/// Vehicle triangle size in the XY plot, m (small: the thesis paths are 1.6 m wide).
const UGV_GLYPH_M: f64 = 0.05;
const CIRCLE_VERTICES: usize = 72;
/// Two avoidance circles closer than this (centre and radius, m) are the same.
const CIRCLE_MATCH_M: f64 = 0.01;

#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    #[error("cannot read '{path}': {source} (plots need a run folder with steps.csv, arcs.json and mission.toml)")]
    Read {
        path: String,
        source: std::io::Error,
    },
    #[error("cannot read the steps CSV '{path}': {source}")]
    Csv { path: String, source: csv::Error },
    #[error(
        "'{path}' has no column '{column}' (was it written by an older tandem? re-run the mission)"
    )]
    MissingColumn { path: String, column: String },
    #[error("'{path}' row {row}, column '{column}': '{value}' is not a number")]
    BadValue {
        path: String,
        row: usize,
        column: String,
        value: String,
    },
    #[error("'{path}' has no steps to plot")]
    Empty { path: String },
    #[error("'{path}' is not a valid arcs file: {reason}")]
    Arcs { path: String, reason: String },
    #[error(transparent)]
    Mission(#[from] crate::mission::MissionError),
    #[error("drawing {plot} failed: {reason}")]
    Draw { plot: &'static str, reason: String },
}

/// The per-step CSV, by column.
#[derive(Debug, Clone)]
pub struct StepTable {
    path: String,
    headers: Vec<String>,
    rows: Vec<Vec<String>>,
}

impl StepTable {
    pub fn read(path: &Path) -> Result<StepTable, PlotError> {
        let name = path.display().to_string();
        let csv_err = |source| PlotError::Csv {
            path: name.clone(),
            source,
        };
        let mut reader = csv::Reader::from_path(path).map_err(csv_err)?;
        let headers = reader
            .headers()
            .map_err(csv_err)?
            .iter()
            .map(str::to_string)
            .collect();
        let mut rows = Vec::new();
        for record in reader.records() {
            rows.push(
                record
                    .map_err(csv_err)?
                    .iter()
                    .map(str::to_string)
                    .collect(),
            );
        }
        if rows.is_empty() {
            return Err(PlotError::Empty { path: name });
        }
        Ok(StepTable {
            path: name,
            headers,
            rows,
        })
    }

    pub fn len(&self) -> usize {
        self.rows.len()
    }

    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    fn index(&self, column: &str) -> Result<usize, PlotError> {
        self.headers
            .iter()
            .position(|h| h == column)
            .ok_or_else(|| PlotError::MissingColumn {
                path: self.path.clone(),
                column: column.to_string(),
            })
    }

    /// A column as text.
    pub fn text(&self, column: &str) -> Result<Vec<&str>, PlotError> {
        let i = self.index(column)?;
        Ok(self
            .rows
            .iter()
            .map(|r| r.get(i).map(String::as_str).unwrap_or(""))
            .collect())
    }

    /// The `phase` column as phase kinds (`None`: a cell that names none).
    pub fn phases(&self) -> Result<Vec<Option<PhaseTag>>, PlotError> {
        Ok(self
            .text("phase")?
            .iter()
            .map(|cell| cell.parse().ok())
            .collect())
    }

    /// A numeric column whose empty cells are "no value" (NaN, not drawn).
    pub fn numbers_or_nan(&self, column: &str) -> Result<Vec<f64>, PlotError> {
        let i = self.index(column)?;
        Ok(self
            .rows
            .iter()
            .map(|r| match r.get(i).map(String::as_str).unwrap_or("") {
                "" => f64::NAN,
                cell => cell.parse::<f64>().unwrap_or(f64::NAN),
            })
            .collect())
    }

    /// Whether the table has `column` (older run folders lack newer ones).
    pub fn has(&self, column: &str) -> bool {
        self.headers.iter().any(|h| h == column)
    }

    /// A numeric column (`true` / `false` read as 1 / 0).
    pub fn numbers(&self, column: &str) -> Result<Vec<f64>, PlotError> {
        let i = self.index(column)?;
        self.rows
            .iter()
            .enumerate()
            .map(|(row, r)| {
                let cell = r.get(i).map(String::as_str).unwrap_or("");
                match cell {
                    "true" => Ok(1.0),
                    "false" => Ok(0.0),
                    _ => cell.parse::<f64>().map_err(|_| PlotError::BadValue {
                        path: self.path.clone(),
                        row: row + 1,
                        column: column.to_string(),
                        value: cell.to_string(),
                    }),
                }
            })
            .collect()
    }
}

/// Everything the plots are drawn from.
#[derive(Debug, Clone)]
pub struct PlotInput {
    pub mission: Mission,
    pub steps: StepTable,
    pub arcs: ArcsFile,
}

impl PlotInput {
    /// Reads the three files of a run folder.
    pub fn from_run_folder(dir: &Path) -> Result<PlotInput, PlotError> {
        let mission = Mission::load(&dir.join(MISSION_FILE))?;
        let steps = StepTable::read(&dir.join(STEPS_FILE))?;
        let arcs_path = dir.join(ARCS_FILE);
        let text = std::fs::read_to_string(&arcs_path).map_err(|source| PlotError::Read {
            path: arcs_path.display().to_string(),
            source,
        })?;
        let arcs = serde_json::from_str(&text).map_err(|e| PlotError::Arcs {
            path: arcs_path.display().to_string(),
            reason: e.to_string(),
        })?;
        Ok(PlotInput {
            mission,
            steps,
            arcs,
        })
    }
}

/// (Re)draws every plot of a run folder into `dir/plots/`; returns the files.
pub fn render_run_folder(dir: &Path) -> Result<Vec<PathBuf>, PlotError> {
    let input = PlotInput::from_run_folder(dir)?;
    let out = dir.join(PLOTS_DIR);
    std::fs::create_dir_all(&out).map_err(|source| PlotError::Read {
        path: out.display().to_string(),
        source,
    })?;
    render_all(&input, &out)
}

/// Draws every plot of `input` into the folder `out`.
pub fn render_all(input: &PlotInput, out: &Path) -> Result<Vec<PathBuf>, PlotError> {
    let files = [
        (
            PATH_SVG,
            render_path as fn(&PlotInput, &Path) -> Result<(), PlotError>,
        ),
        (ERRORS_SVG, render_errors),
        (UGV_SPEED_SVG, render_ugv_speed),
        (HEIGHT_SVG, render_height),
    ];
    let mut written = Vec::new();
    for (name, draw) in files {
        let path = out.join(name);
        draw(input, &path)?;
        written.push(path);
    }
    // The offset plots, for missions that estimate it (and folders that
    // recorded it).
    let estimates = input.mission.relative.estimates() && input.steps.has("offset_east_m");
    if estimates {
        for (name, draw) in [
            (
                OFFSET_SVG,
                render_offset as fn(&PlotInput, &Path) -> Result<(), PlotError>,
            ),
            (APPROACH_SVG, render_approach),
        ] {
            let path = out.join(name);
            draw(input, &path)?;
            written.push(path);
        }
    }
    // The space-time picture, for runs with moving obstacles (and folders
    // that recorded the progress).
    if input.arcs.obstacles.iter().any(|o| o.moves()) && input.steps.has("progress_m") {
        let path = out.join(SPACETIME_SVG);
        render_spacetime(input, &path)?;
        written.push(path);
    }
    Ok(written)
}

fn draw_err<E: std::fmt::Display>(plot: &'static str) -> impl Fn(E) -> PlotError {
    move |e| PlotError::Draw {
        plot,
        reason: e.to_string(),
    }
}

/// Index ranges `[start, end)` of consecutive steps where `flag` holds.
fn intervals(flag: &[bool]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut start = None;
    for (i, &f) in flag.iter().enumerate() {
        match (f, start) {
            (true, None) => start = Some(i),
            (false, Some(s)) => {
                out.push((s, i));
                start = None;
            }
            _ => {}
        }
    }
    if let Some(s) = start {
        out.push((s, flag.len()));
    }
    out
}

/// A landed-state cell without case or underscores (`on_ground`, `OnGround` → `onground`).
fn landed_key(cell: &str) -> String {
    cell.chars()
        .filter(|c| *c != '_')
        .map(|c| c.to_ascii_lowercase())
        .collect()
}

fn landed_flags(steps: &StepTable) -> Result<Vec<bool>, PlotError> {
    Ok(steps
        .text("uav_landed")?
        .iter()
        .map(|s| landed_key(s) == "onground")
        .collect())
}

/// Landed intervals as (t_start, t_end), s.
fn landed_spans(steps: &StepTable, t: &[f64]) -> Result<Vec<(f64, f64)>, PlotError> {
    let flags = landed_flags(steps)?;
    let last = t.last().copied().unwrap_or(0.0);
    Ok(intervals(&flags)
        .into_iter()
        .map(|(a, b)| (t[a], t.get(b).copied().unwrap_or(last)))
        .collect())
}

/// (min, max) of finite values, padded; never an empty range.
fn padded_range<'a>(values: impl IntoIterator<Item = &'a f64>, pad_fraction: f64) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for &v in values {
        if v.is_finite() {
            lo = lo.min(v);
            hi = hi.max(v);
        }
    }
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let span = (hi - lo).max(1e-3);
    (lo - pad_fraction * span, hi + pad_fraction * span)
}

fn circle_points(centre: [f64; 2], r: f64) -> Vec<(f64, f64)> {
    (0..=CIRCLE_VERTICES)
        .map(|k| {
            let a = std::f64::consts::TAU * k as f64 / CIRCLE_VERTICES as f64;
            (centre[0] + r * a.cos(), centre[1] + r * a.sin())
        })
        .collect()
}

fn legend_bar(colour: RGBColor) -> impl Fn((i32, i32)) -> Rectangle<(i32, i32)> {
    move |(x, y)| Rectangle::new([(x, y - 2), (x + 18, y + 2)], colour.filled())
}

/// Root area with a title; the title is drawn above the returned area.
fn titled_root<'a>(
    path: &'a Path,
    size: (u32, u32),
    title: &str,
    plot: &'static str,
) -> Result<DrawingArea<SVGBackend<'a>, Shift>, PlotError> {
    let root = SVGBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(draw_err(plot))?;
    root.titled(title, ("sans-serif", 20))
        .map_err(draw_err(plot))
}

/// An SVG chart with metre / second axes, as every plot here draws.
type Chart<'a, 'b> = ChartContext<'a, SVGBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// A chart on `area` with the common margins; `x_label_px` is the height
/// of the x-axis label area.
fn chart_on<'a, 'b>(
    area: &'a DrawingArea<SVGBackend<'b>, Shift>,
    plot: &'static str,
    x_label_px: u32,
    x: (f64, f64),
    y: (f64, f64),
) -> Result<Chart<'a, 'b>, PlotError> {
    let (x, y) = (drawable_range(x), drawable_range(y));
    ChartBuilder::on(area)
        .margin(MARGIN_PX)
        .x_label_area_size(x_label_px)
        .y_label_area_size(Y_LABEL_PX)
        .build_cartesian_2d(x.0..x.1, y.0..y.1)
        .map_err(draw_err(plot))
}

/// An axis range plotters can draw: finite ends, a finite, non-zero span
/// (plotters asserts on NaN ends). A run folder with inf or NaN in it (an
/// edited file, an old run) gets a plot of what is finite.
fn drawable_range((lo, hi): (f64, f64)) -> (f64, f64) {
    let ok = lo.is_finite() && hi.is_finite() && hi > lo && (hi - lo).is_finite();
    match (ok, lo.is_finite()) {
        (true, _) => (lo, hi),
        (false, true) if lo.abs() < 1e300 => (lo - 1.0, lo + 1.0),
        _ => (-1.0, 1.0),
    }
}

/// Axes and tick labels without the light grid; no x description on the
/// upper subplots of a stack.
fn draw_mesh(
    chart: &mut Chart<'_, '_>,
    plot: &'static str,
    x_desc: Option<&str>,
    y_desc: &str,
) -> Result<(), PlotError> {
    let mut mesh = chart.configure_mesh();
    mesh.y_desc(y_desc).light_line_style(WHITE.mix(0.0));
    if let Some(x) = x_desc {
        mesh.x_desc(x);
    }
    mesh.draw().map_err(draw_err(plot))
}

/// Grey bands over the time spans where the UAV is landed, full height.
fn shade_landed(
    chart: &mut Chart<'_, '_>,
    plot: &'static str,
    landed: &[(f64, f64)],
    (y0, y1): (f64, f64),
) -> Result<(), PlotError> {
    chart
        .draw_series(
            landed
                .iter()
                .map(|&(a, b)| Rectangle::new([(a, y0), (b, y1)], LANDED_SHADE.filled())),
        )
        .map_err(draw_err(plot))?;
    Ok(())
}

/// A point plotters can map to pixels: `None` when not finite; far outside
/// the axes it is pulled in to ten spans beyond them (pixel maths in i32
/// overflows on 1e308).
fn tame(chart: &Chart<'_, '_>, (x, y): (f64, f64)) -> Option<(f64, f64)> {
    if !(x.is_finite() && y.is_finite()) {
        return None;
    }
    let pull = |v: f64, r: std::ops::Range<f64>| {
        let span = r.end - r.start;
        v.clamp(r.start - 10.0 * span, r.end + 10.0 * span)
    };
    Some((pull(x, chart.x_range()), pull(y, chart.y_range())))
}

/// A solid line of `colour`; with a label, a legend entry in that colour.
fn draw_line(
    chart: &mut Chart<'_, '_>,
    plot: &'static str,
    points: impl IntoIterator<Item = (f64, f64)>,
    colour: RGBColor,
    width_px: u32,
    label: Option<&str>,
) -> Result<(), PlotError> {
    let points: Vec<(f64, f64)> = points.into_iter().filter_map(|p| tame(chart, p)).collect();
    let series = chart
        .draw_series(LineSeries::new(points, colour.stroke_width(width_px)))
        .map_err(draw_err(plot))?;
    if let Some(label) = label {
        series.label(label).legend(legend_bar(colour));
    }
    Ok(())
}

/// A dashed 1 px line of `colour` (`dash_px` on, `gap_px` off); with a
/// label, a legend entry in that colour.
fn draw_dashed<P>(
    chart: &mut Chart<'_, '_>,
    plot: &'static str,
    points: P,
    (dash_px, gap_px): (u32, u32),
    colour: RGBColor,
    label: Option<&str>,
) -> Result<(), PlotError>
where
    P: IntoIterator<Item = (f64, f64)>,
    P::IntoIter: Clone,
{
    let points: Vec<(f64, f64)> = points.into_iter().filter_map(|p| tame(chart, p)).collect();
    let series = chart
        .draw_series(DashedLineSeries::new(
            points,
            dash_px,
            gap_px,
            colour.stroke_width(1),
        ))
        .map_err(draw_err(plot))?;
    if let Some(label) = label {
        series.label(label).legend(legend_bar(colour));
    }
    Ok(())
}

/// The legend box, upper right, as on every plot with more than one series.
fn draw_legend<'a, 'b: 'a>(chart: &mut Chart<'a, 'b>, plot: &'static str) -> Result<(), PlotError> {
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(draw_err(plot))
}

/// First and last time of a run, s; never an empty range.
fn time_range(t: &[f64]) -> (f64, f64) {
    let t0 = t.iter().copied().find(|v| v.is_finite()).unwrap_or(0.0);
    let t1 = t
        .iter()
        .copied()
        .rev()
        .find(|v| v.is_finite())
        .unwrap_or(t0 + 1.0);
    (t0, t1.max(t0 + 1e-3))
}

/// The XY view (thesis Figs 13, 21, 26–31).
pub fn render_path(input: &PlotInput, out: &Path) -> Result<(), PlotError> {
    const PLOT: &str = "path.svg";
    let s = &input.steps;
    let (h1x, h1y) = (s.numbers("h1_x_m")?, s.numbers("h1_y_m")?);
    let (ugvx, ugvy, ugvyaw) = (
        s.numbers("ugv_x_m")?,
        s.numbers("ugv_y_m")?,
        s.numbers("ugv_yaw_rad")?,
    );
    let (uavx, uavy) = (s.numbers("uav_x_m")?, s.numbers("uav_y_m")?);
    let phase = s.numbers("phase_index")?;
    let mut path_pts: Vec<(f64, f64)> = input
        .mission
        .path
        .points()
        .iter()
        .map(|p| (p.x, p.y))
        .collect();
    if input.mission.path.is_closed() {
        if let Some(&first) = path_pts.first() {
            path_pts.push(first);
        }
    }

    // Bounds of everything drawn, then widened to an equal axis scale.
    let mut xs: Vec<f64> = path_pts.iter().map(|p| p.0).collect();
    let mut ys: Vec<f64> = path_pts.iter().map(|p| p.1).collect();
    xs.extend(h1x.iter().chain(&uavx));
    ys.extend(h1y.iter().chain(&uavy));
    for o in &input.arcs.obstacles {
        let r = o.r_avd_m.max(o.radius_m);
        xs.extend([o.centre_m[0] - r, o.centre_m[0] + r]);
        ys.extend([o.centre_m[1] - r, o.centre_m[1] + r]);
        for [_, x, y] in &o.trail {
            xs.extend([x - o.radius_m, x + o.radius_m]);
            ys.extend([y - o.radius_m, y + o.radius_m]);
        }
    }
    for a in &input.arcs.arcs {
        // An ellipse's semi-major axis bounds it as r_avd bounds a circle.
        xs.extend([a.centre_m[0] - a.r_avd_m, a.centre_m[0] + a.r_avd_m]);
        ys.extend([a.centre_m[1] - a.r_avd_m, a.centre_m[1] + a.r_avd_m]);
    }
    let (mut x0, mut x1) = padded_range(&xs, 0.06);
    let (mut y0, mut y1) = padded_range(&ys, 0.06);

    let area = titled_root(
        out,
        (900, 860),
        &format!("{} — XY", input.mission.name),
        PLOT,
    )?;
    let (aw, ah) = area.dim_in_pixel();
    let plot_w = f64::from(aw.saturating_sub(2 * MARGIN_PX + Y_LABEL_PX).max(1));
    let plot_h = f64::from(ah.saturating_sub(2 * MARGIN_PX + X_LABEL_PX).max(1));
    let m_per_px = ((x1 - x0) / plot_w).max((y1 - y0) / plot_h);
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    (x0, x1) = (cx - m_per_px * plot_w / 2.0, cx + m_per_px * plot_w / 2.0);
    (y0, y1) = (cy - m_per_px * plot_h / 2.0, cy + m_per_px * plot_h / 2.0);

    let mut chart = chart_on(&area, PLOT, X_LABEL_PX, (x0, x1), (y0, y1))?;
    draw_mesh(&mut chart, PLOT, Some("x (m, east)"), "y (m, north)")?;

    let mut first_trail = true;
    for o in input.arcs.obstacles.iter().filter(|o| !o.trail.is_empty()) {
        // A moving obstacle: its trail over the run, its body faint at a
        // few instants (start, every TRAIL_BODY_EVERY_S, end).
        draw_line(
            &mut chart,
            PLOT,
            o.trail.iter().map(|p| (p[1], p[2])),
            TRAIL_COLOUR,
            1,
            first_trail.then_some("moving obstacle's trail"),
        )?;
        first_trail = false;
        let mut next_body_s = 0.0;
        let last = o.trail.len() - 1;
        for (k, p) in o.trail.iter().enumerate() {
            if p[0] + 1e-9 >= next_body_s || k == last {
                chart
                    .draw_series(std::iter::once(Polygon::new(
                        circle_points([p[1], p[2]], o.radius_m),
                        OBSTACLE_COLOUR.mix(0.2).filled(),
                    )))
                    .map_err(draw_err(PLOT))?;
                next_body_s = p[0] + TRAIL_BODY_EVERY_S;
            }
        }
    }
    for (i, o) in input.arcs.obstacles.iter().enumerate() {
        if !o.trail.is_empty() {
            continue;
        }
        let body = chart
            .draw_series(std::iter::once(Polygon::new(
                circle_points(o.centre_m, o.radius_m),
                OBSTACLE_COLOUR.mix(0.7).filled(),
            )))
            .map_err(draw_err(PLOT))?;
        if i == 0 {
            body.label("obstacle").legend(legend_bar(OBSTACLE_COLOUR));
        }
        draw_dashed(
            &mut chart,
            PLOT,
            circle_points(o.centre_m, o.r_avd_m),
            (6, 4),
            AVOIDANCE_COLOUR,
            (i == 0).then_some("avoidance circle r_avd"),
        )?;
    }
    // The circle the planner actually used, where it differs from the
    // obstacle's configured one (e.g. the default r_avd, or a measured centre).
    let mut used_circles: Vec<([f64; 2], f64)> = Vec::new();
    // The ellipses round clusters (avoidance.cluster = "ellipse"), each once.
    let mut ellipses: Vec<&crate::report::record::EllipseTrace> = Vec::new();
    for arc in &input.arcs.arcs {
        if let Some(e) = &arc.ellipse {
            if !ellipses.contains(&e) {
                ellipses.push(e);
            }
            continue;
        }
        let same = |c: [f64; 2], r: f64| {
            (c[0] - arc.centre_m[0]).hypot(c[1] - arc.centre_m[1]) < CIRCLE_MATCH_M
                && (r - arc.r_avd_m).abs() < CIRCLE_MATCH_M
        };
        let known = input
            .arcs
            .obstacles
            .iter()
            .any(|o| same(o.centre_m, o.r_avd_m))
            || used_circles.iter().any(|&(c, r)| same(c, r));
        if !known {
            used_circles.push((arc.centre_m, arc.r_avd_m));
        }
    }
    for (i, (c, r)) in used_circles.iter().enumerate() {
        draw_dashed(
            &mut chart,
            PLOT,
            circle_points(*c, *r),
            (3, 5),
            ARC_CIRCLE_COLOUR,
            (i == 0).then_some("circle the arcs follow"),
        )?;
    }
    for (i, e) in ellipses.iter().enumerate() {
        draw_dashed(
            &mut chart,
            PLOT,
            e.outline(180),
            (3, 5),
            ARC_CIRCLE_COLOUR,
            (i == 0).then_some("ellipse round a cluster"),
        )?;
    }
    draw_line(
        &mut chart,
        PLOT,
        path_pts,
        PATH_COLOUR,
        2,
        Some("mission path"),
    )?;
    for (i, arc) in input.arcs.arcs.iter().enumerate() {
        draw_line(
            &mut chart,
            PLOT,
            arc.points_m.iter().map(|p| (p[0], p[1])),
            ARC_COLOUR,
            3,
            (i == 0).then_some("avoidance arc"),
        )?;
    }
    draw_line(
        &mut chart,
        PLOT,
        h1x.iter().copied().zip(h1y.iter().copied()),
        UGV_COLOUR,
        1,
        Some("UGV control point h1"),
    )?;
    draw_line(
        &mut chart,
        PLOT,
        uavx.iter().copied().zip(uavy.iter().copied()),
        UAV_COLOUR,
        1,
        Some("UAV"),
    )?;

    // The vehicles at the start and at every phase change.
    let changes: Vec<usize> = (0..phase.len())
        .filter(|&i| i == 0 || phase[i] != phase[i - 1])
        .filter(|&i| {
            tame(&chart, (ugvx[i], ugvy[i])) == Some((ugvx[i], ugvy[i]))
                && tame(&chart, (uavx[i], uavy[i])) == Some((uavx[i], uavy[i]))
                && ugvyaw[i].is_finite()
        })
        .collect();
    let glyph = |i: usize| {
        let (px, py, yaw) = (ugvx[i], ugvy[i], ugvyaw[i]);
        let (sn, cs) = yaw.sin_cos();
        let l = UGV_GLYPH_M;
        let pt = |f: f64, s: f64| (px + f * cs - s * sn, py + f * sn + s * cs);
        Polygon::new(
            vec![
                pt(1.2 * l, 0.0),
                pt(-0.6 * l, 0.6 * l),
                pt(-0.6 * l, -0.6 * l),
            ],
            UGV_COLOUR.filled(),
        )
    };
    chart
        .draw_series(changes.iter().map(|&i| glyph(i)))
        .map_err(draw_err(PLOT))?
        .label("UGV at phase change")
        .legend(|(x, y)| {
            Polygon::new(
                vec![(x + 14, y), (x, y - 5), (x, y + 5)],
                UGV_COLOUR.filled(),
            )
        });
    chart
        .draw_series(
            changes
                .iter()
                .map(|&i| Circle::new((uavx[i], uavy[i]), 4, UAV_COLOUR.filled())),
        )
        .map_err(draw_err(PLOT))?
        .label("UAV at phase change")
        .legend(|(x, y)| Circle::new((x + 8, y), 4, UAV_COLOUR.filled()));
    chart
        .draw_series(changes.iter().map(|&i| {
            Text::new(
                format!("{}", phase[i] as i64 + 1),
                (uavx[i] + 2.0 * m_per_px * 4.0, uavy[i]),
                ("sans-serif", 13).into_font().color(&BLACK),
            )
        }))
        .map_err(draw_err(PLOT))?;

    draw_legend(&mut chart, PLOT)?;
    area.present().map_err(draw_err(PLOT))
}

/// One time subplot: landed bands, then the series; returns nothing.
struct Series<'a> {
    label: &'a str,
    values: &'a [f64],
    colour: RGBColor,
    dashed: bool,
}

fn time_subplot(
    area: &DrawingArea<SVGBackend<'_>, Shift>,
    plot: &'static str,
    t: &[f64],
    y_desc: &str,
    series: &[Series<'_>],
    landed: &[(f64, f64)],
    x_desc: Option<&str>,
) -> Result<(), PlotError> {
    let y_range = padded_range(series.iter().flat_map(|s| s.values.iter()), 0.08);
    let x_label_px = if x_desc.is_some() { X_LABEL_PX } else { 22 };
    let mut chart = chart_on(area, plot, x_label_px, time_range(t), y_range)?;
    shade_landed(&mut chart, plot, landed, y_range)?;
    draw_mesh(&mut chart, plot, x_desc, y_desc)?;
    for s in series {
        let pts = t.iter().copied().zip(s.values.iter().copied());
        if s.dashed {
            draw_dashed(&mut chart, plot, pts, (5, 3), s.colour, Some(s.label))?;
        } else {
            draw_line(&mut chart, plot, pts, s.colour, 2, Some(s.label))?;
        }
    }
    if series.len() > 1 {
        draw_legend(&mut chart, plot)?;
    }
    Ok(())
}

/// Formation errors over time (thesis Figs 14, 22).
pub fn render_errors(input: &PlotInput, out: &Path) -> Result<(), PlotError> {
    const PLOT: &str = "errors.svg";
    let s = &input.steps;
    let t = s.numbers("t_s")?;
    let landed = landed_spans(s, &t)?;
    let area = titled_root(
        out,
        (900, 1100),
        &format!(
            "{} — formation errors (grey: UAV landed)",
            input.mission.name
        ),
        PLOT,
    )?;
    let rows = area.split_evenly((ERROR_COLUMNS.len(), 1));
    for (k, (column, label)) in ERROR_COLUMNS.iter().zip(ERROR_LABELS).enumerate() {
        let values = s.numbers(column)?;
        let last = k + 1 == ERROR_COLUMNS.len();
        time_subplot(
            &rows[k],
            PLOT,
            &t,
            label,
            &[Series {
                label,
                values: &values,
                colour: UAV_COLOUR,
                dashed: false,
            }],
            &landed,
            last.then_some("t (s)"),
        )?;
    }
    area.present().map_err(draw_err(PLOT))
}

/// UGV speeds against commands and Vd (thesis Figs 15, 33).
pub fn render_ugv_speed(input: &PlotInput, out: &Path) -> Result<(), PlotError> {
    const PLOT: &str = "ugv_speed.svg";
    let s = &input.steps;
    let t = s.numbers("t_s")?;
    let landed = landed_spans(s, &t)?;
    let v = s.numbers("ugv_speed_mps")?;
    let v_cmd = s.numbers("cmd_ugv_speed_mps")?;
    let vd = s.numbers("vd_mps")?;
    let w = s.numbers("ugv_turn_rate_radps")?;
    let w_cmd = s.numbers("cmd_ugv_turn_rate_radps")?;
    let area = titled_root(
        out,
        (900, 700),
        &format!("{} — UGV speeds", input.mission.name),
        PLOT,
    )?;
    let rows = area.split_evenly((2, 1));
    time_subplot(
        &rows[0],
        PLOT,
        &t,
        "v (m/s)",
        &[
            Series {
                label: "Vd",
                values: &vd,
                colour: VD_COLOUR,
                dashed: false,
            },
            Series {
                label: "commanded v",
                values: &v_cmd,
                colour: COMMAND_COLOUR,
                dashed: true,
            },
            Series {
                label: "measured v",
                values: &v,
                colour: UGV_COLOUR,
                dashed: false,
            },
        ],
        &landed,
        None,
    )?;
    time_subplot(
        &rows[1],
        PLOT,
        &t,
        "ω (rad/s)",
        &[
            Series {
                label: "commanded ω",
                values: &w_cmd,
                colour: COMMAND_COLOUR,
                dashed: true,
            },
            Series {
                label: "measured ω",
                values: &w,
                colour: UGV_COLOUR,
                dashed: false,
            },
        ],
        &landed,
        Some("t (s)"),
    )?;
    area.present().map_err(draw_err(PLOT))
}

/// Take-off and touchdown step indices from the landed-state column.
pub fn takeoffs_and_touchdowns(steps: &StepTable) -> Result<(Vec<usize>, Vec<usize>), PlotError> {
    let landed: Vec<String> = steps
        .text("uav_landed")?
        .iter()
        .map(|s| landed_key(s))
        .collect();
    let (mut up, mut down) = (Vec::new(), Vec::new());
    for i in 1..landed.len() {
        match (landed[i - 1].as_str(), landed[i].as_str()) {
            ("onground", "takeoff" | "inair") => up.push(i),
            ("inair" | "landing" | "takeoff", "onground") => down.push(i),
            _ => {}
        }
    }
    Ok((up, down))
}

/// UAV height over time (side view, thesis Figs 23, 32).
pub fn render_height(input: &PlotInput, out: &Path) -> Result<(), PlotError> {
    const PLOT: &str = "height.svg";
    let s = &input.steps;
    let t = s.numbers("t_s")?;
    let z = s.numbers("uav_z_m")?;
    let landed = landed_spans(s, &t)?;
    let platform_m = input.mission.world.platform.height_m;
    let (up, down) = takeoffs_and_touchdowns(s)?;
    let area = titled_root(
        out,
        (900, 450),
        &format!("{} — UAV height (grey: landed)", input.mission.name),
        PLOT,
    )?;
    let (t0, t1) = time_range(&t);
    let (_, z1) = padded_range(z.iter().chain(std::iter::once(&platform_m)), 0.1);
    let z0 = 0.0_f64.min(z.iter().copied().fold(f64::INFINITY, f64::min));
    let mut chart = chart_on(&area, PLOT, X_LABEL_PX, (t0, t1), (z0, z1))?;
    shade_landed(&mut chart, PLOT, &landed, (z0, z1))?;
    draw_mesh(&mut chart, PLOT, Some("t (s)"), "UAV height z (m)")?;
    draw_dashed(
        &mut chart,
        PLOT,
        [(t0, platform_m), (t1, platform_m)],
        (8, 4),
        PLATFORM_COLOUR,
        Some(&format!("platform top {platform_m:.2} m")),
    )?;
    draw_line(
        &mut chart,
        PLOT,
        t.iter().copied().zip(z.iter().copied()),
        UAV_COLOUR,
        2,
        Some("UAV height"),
    )?;
    let up: Vec<(f64, f64)> = up
        .iter()
        .filter_map(|&i| tame(&chart, (t[i], z[i])))
        .collect();
    let down: Vec<(f64, f64)> = down
        .iter()
        .filter_map(|&i| tame(&chart, (t[i], z[i])))
        .collect();
    chart
        .draw_series(
            up.iter()
                .map(|&p| TriangleMarker::new(p, 7, TAKEOFF_COLOUR.filled())),
        )
        .map_err(draw_err(PLOT))?
        .label("take-off")
        .legend(|(x, y)| TriangleMarker::new((x + 8, y), 6, TAKEOFF_COLOUR.filled()));
    chart
        .draw_series(down.iter().map(|&p| Circle::new(p, 5, UAV_COLOUR.filled())))
        .map_err(draw_err(PLOT))?
        .label("touchdown")
        .legend(|(x, y)| Circle::new((x + 8, y), 5, UAV_COLOUR.filled()));
    draw_legend(&mut chart, PLOT)?;
    area.present().map_err(draw_err(PLOT))
}

/// The steps at which the landing target had just been seen.
fn sightings(input: &PlotInput) -> Result<Vec<bool>, PlotError> {
    let lost_s = input.mission.relative.target_lost_s;
    let age = if input.steps.has("target_age_s") {
        input.steps.numbers_or_nan("target_age_s")?
    } else {
        vec![f64::NAN; input.steps.len()]
    };
    Ok(age.iter().map(|a| a.is_finite() && *a <= lost_s).collect())
}

/// Dots at the steps where `seen`.
fn draw_sightings(
    chart: &mut Chart<'_, '_>,
    plot: &'static str,
    t: &[f64],
    values: &[f64],
    seen: &[bool],
) -> Result<(), PlotError> {
    let dots: Vec<(f64, f64)> = t
        .iter()
        .zip(values)
        .zip(seen)
        .filter(|(_, s)| **s)
        .filter_map(|((&t, &v), _)| tame(chart, (t, v)))
        .collect();
    chart
        .draw_series(
            dots.iter()
                .map(|&p| Circle::new(p, 2, SIGHTING_COLOUR.filled())),
        )
        .map_err(draw_err(plot))?
        .label("landing target seen")
        .legend(|(x, y)| Circle::new((x + 8, y), 3, SIGHTING_COLOUR.filled()));
    Ok(())
}

/// The estimated offset between the two position sources against the true
/// one (simulation), per axis, and its σ with the sightings.
pub fn render_offset(input: &PlotInput, out: &Path) -> Result<(), PlotError> {
    const PLOT: &str = "offset.svg";
    let s = &input.steps;
    let t = s.numbers("t_s")?;
    let landed = landed_spans(s, &t)?;
    let seen = sightings(input)?;
    let area = titled_root(
        out,
        (900, 1000),
        &format!(
            "{} — offset of the UAV's position source from the UGV's (estimate, truth)",
            input.mission.name
        ),
        PLOT,
    )?;
    let rows = area.split_evenly((4, 1));
    for (k, (est, truth, label)) in [
        ("offset_east_m", "true_offset_east_m", "east (m)"),
        ("offset_north_m", "true_offset_north_m", "north (m)"),
        ("offset_up_m", "true_offset_up_m", "up (m)"),
    ]
    .into_iter()
    .enumerate()
    {
        let e = s.numbers_or_nan(est)?;
        let tr = if s.has(truth) {
            s.numbers_or_nan(truth)?
        } else {
            vec![f64::NAN; t.len()]
        };
        let mut series = vec![Series {
            label: "estimate",
            values: &e,
            colour: UAV_COLOUR,
            dashed: false,
        }];
        if tr.iter().any(|v| v.is_finite()) {
            series.push(Series {
                label: "truth (simulation)",
                values: &tr,
                colour: TRUTH_COLOUR,
                dashed: true,
            });
        }
        time_subplot(&rows[k], PLOT, &t, label, &series, &landed, None)?;
    }
    let sigma = s.numbers_or_nan("offset_sigma_h_m")?;
    let y_range = padded_range(sigma.iter(), 0.08);
    let mut chart = chart_on(&rows[3], PLOT, X_LABEL_PX, time_range(&t), y_range)?;
    shade_landed(&mut chart, PLOT, &landed, y_range)?;
    draw_mesh(&mut chart, PLOT, Some("t (s)"), "σ horizontal (m)")?;
    draw_line(
        &mut chart,
        PLOT,
        t.iter().copied().zip(sigma.iter().copied()),
        UAV_COLOUR,
        2,
        Some("σ of the estimate"),
    )?;
    draw_sightings(&mut chart, PLOT, &t, &sigma, &seen)?;
    draw_legend(&mut chart, PLOT)?;
    area.present().map_err(draw_err(PLOT))
}

/// Each landing's approach: horizontal distance from the platform centre
/// and height above it (the controller's view), with the sightings.
pub fn render_approach(input: &PlotInput, out: &Path) -> Result<(), PlotError> {
    const PLOT: &str = "approach.svg";
    let s = &input.steps;
    let m = &input.mission;
    let t = s.numbers("t_s")?;
    let phase = s.phases()?;
    let (ux, uy, yaw) = (
        s.numbers("ugv_x_m")?,
        s.numbers("ugv_y_m")?,
        s.numbers("ugv_yaw_rad")?,
    );
    let (ax, ay, az) = (
        s.numbers("uav_x_m")?,
        s.numbers("uav_y_m")?,
        s.numbers("uav_z_m")?,
    );
    let landing: Vec<bool> = phase.iter().map(|p| *p == Some(PhaseTag::Land)).collect();
    let f = m.world.platform.offset_forward_m;
    let only_landing = |v: f64, i: usize| if landing[i] { v } else { f64::NAN };
    let distance: Vec<f64> = (0..t.len())
        .map(|i| {
            let cx = ux[i] + f * yaw[i].cos();
            let cy = uy[i] + f * yaw[i].sin();
            only_landing((ax[i] - cx).hypot(ay[i] - cy), i)
        })
        .collect();
    let height: Vec<f64> = (0..t.len())
        .map(|i| only_landing(az[i] - m.world.platform.height_m, i))
        .collect();
    let seen: Vec<bool> = sightings(input)?
        .into_iter()
        .zip(&landing)
        .map(|(s, l)| s && *l)
        .collect();
    let area = titled_root(
        out,
        (900, 700),
        &format!("{} — landing approaches (controller's view)", m.name),
        PLOT,
    )?;
    let rows = area.split_evenly((2, 1));
    let landed = landed_spans(s, &t)?;
    for (k, (values, label, line)) in [
        (
            &distance,
            "from the platform centre (m)",
            m.world.platform.radius_m,
        ),
        (&height, "above the platform (m)", m.relative.safe_height_m),
    ]
    .into_iter()
    .enumerate()
    {
        let y_range = padded_range(values.iter().chain(std::iter::once(&line)), 0.08);
        let y_range = (y_range.0.min(0.0), y_range.1);
        let last = k == 1;
        let mut chart = chart_on(
            &rows[k],
            PLOT,
            if last { X_LABEL_PX } else { 22 },
            time_range(&t),
            y_range,
        )?;
        shade_landed(&mut chart, PLOT, &landed, y_range)?;
        draw_mesh(&mut chart, PLOT, last.then_some("t (s)"), label)?;
        let (t0, t1) = time_range(&t);
        draw_dashed(
            &mut chart,
            PLOT,
            [(t0, line), (t1, line)],
            (8, 4),
            PLATFORM_COLOUR,
            Some(if last {
                "relative.safe_height_m"
            } else {
                "platform radius"
            }),
        )?;
        draw_line(
            &mut chart,
            PLOT,
            t.iter().copied().zip(values.iter().copied()),
            UAV_COLOUR,
            2,
            Some("UAV"),
        )?;
        draw_sightings(&mut chart, PLOT, &t, values, &seen)?;
        draw_legend(&mut chart, PLOT)?;
    }
    area.present().map_err(draw_err(PLOT))
}

/// Where the mission path lies within `r_m` of `centre`: intervals of arc
/// length (m), sampled every [`SPACETIME_STEP_M`] along it (a waypoint
/// path's own points are only its corners).
fn occupied_intervals(
    path: &crate::core::path::Path,
    centre: [f64; 2],
    r_m: f64,
) -> Vec<(f64, f64)> {
    let c = crate::core::path::Point::new(centre[0], centre[1]);
    let length_m = path.length_m();
    let n = (length_m / SPACETIME_STEP_M).ceil().clamp(1.0, 1_000_000.0) as usize;
    let mut out: Vec<(f64, f64)> = Vec::new();
    let mut open: Option<(f64, f64)> = None;
    for i in 0..=n {
        let s = (i as f64 * SPACETIME_STEP_M).min(length_m);
        if (path.point_at(s) - c).norm() < r_m {
            open = Some(open.map_or((s, s), |(a, _)| (a, s)));
        } else if let Some(iv) = open.take() {
            out.push(iv);
        }
    }
    out.extend(open);
    out
}

/// Sample spacing along the path for `spacetime.svg`, m.
const SPACETIME_STEP_M: f64 = 0.02;

/// Progress along a closed path unwrapped over laps (it restarts at 0 each lap).
fn unwrap_progress(progress_m: &[f64], length_m: f64, closed: bool) -> Vec<f64> {
    let mut laps = 0.0;
    let mut last: Option<f64> = None;
    progress_m
        .iter()
        .map(|&s| {
            if let (true, Some(prev)) = (closed, last) {
                if s - prev < -0.5 * length_m {
                    laps += length_m;
                } else if s - prev > 0.5 * length_m {
                    laps -= length_m;
                }
            }
            last = Some(s);
            s + laps
        })
        .collect()
}

/// Time step of the obstacles' occupied intervals in `spacetime.svg`, s.
const SPACETIME_STEP_S: f64 = 0.5;

/// Distance along the mission path against time, to judge the planner
/// against time by eye: the formation's
/// progress, and the stretches of path each obstacle occupies (the path
/// within r_avd of its centre) at each instant. Where the formation's line
/// would cross an obstacle's band they were on the same stretch at once.
pub fn render_spacetime(input: &PlotInput, out: &Path) -> Result<(), PlotError> {
    const PLOT: &str = "spacetime.svg";
    let s = &input.steps;
    let t = s.numbers("t_s")?;
    let path = &input.mission.path;
    let length_m = path.length_m();
    let progress = unwrap_progress(&s.numbers("progress_m")?, length_m, path.is_closed());
    let on_arc = s.numbers("on_arc")?;
    let (t0, t1) = time_range(&t);
    let (p_lo, p_hi) = padded_range(progress.iter(), 0.05);
    // Copies of each band one lap apart cover the laps the progress spans.
    let laps: Vec<f64> = if path.is_closed() && length_m > 0.0 {
        let first = (p_lo / length_m).floor() as i64;
        let last = (p_hi / length_m).ceil() as i64;
        (first..=last.min(first + 1000))
            .map(|k| k as f64 * length_m)
            .collect()
    } else {
        vec![0.0]
    };
    let area = titled_root(
        out,
        (900, 600),
        &format!(
            "{} — distance along the path against time",
            input.mission.name
        ),
        PLOT,
    )?;
    let mut chart = chart_on(&area, PLOT, X_LABEL_PX, (t0, t1), (p_lo, p_hi))?;
    draw_mesh(&mut chart, PLOT, Some("t (s)"), "along the path (m)")?;
    let r_default = input.mission.avoidance.r_avd_m;
    let mut labelled = false;
    for o in &input.arcs.obstacles {
        let r_m = if o.r_avd_m > 0.0 {
            o.r_avd_m
        } else {
            r_default
        };
        let mut bands = Vec::new();
        let steps = ((t1 - t0) / SPACETIME_STEP_S).ceil().clamp(1.0, 100_000.0) as usize;
        for k in 0..=steps {
            let tk = t0 + k as f64 * SPACETIME_STEP_S;
            let Some(centre) = o.centre_at(tk) else {
                continue;
            };
            for (a, b) in occupied_intervals(path, centre, r_m) {
                for lap in &laps {
                    let (lo, hi) = (a + lap, b + lap);
                    if hi >= p_lo && lo <= p_hi {
                        bands.push(Rectangle::new(
                            [
                                (tk - 0.5 * SPACETIME_STEP_S, lo),
                                (tk + 0.5 * SPACETIME_STEP_S, hi),
                            ],
                            AVOIDANCE_COLOUR.mix(0.35).filled(),
                        ));
                    }
                }
            }
        }
        let series = chart.draw_series(bands).map_err(draw_err(PLOT))?;
        if !labelled {
            series
                .label("obstacle within r_avd of the path")
                .legend(legend_bar(AVOIDANCE_COLOUR));
            labelled = true;
        }
    }
    draw_line(
        &mut chart,
        PLOT,
        t.iter().copied().zip(progress.iter().copied()),
        UGV_COLOUR,
        2,
        Some("formation (h1's closest point)"),
    )?;
    // The stretches on an avoidance arc (the progress is frozen there).
    for (a, b) in intervals(&on_arc.iter().map(|&v| v > 0.5).collect::<Vec<_>>()) {
        draw_line(
            &mut chart,
            PLOT,
            (a..b).map(|i| (t[i], progress[i])),
            ARC_COLOUR,
            4,
            None,
        )?;
    }
    draw_legend(&mut chart, PLOT)?;
    area.present().map_err(draw_err(PLOT))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn intervals_cover_runs_of_true() {
        assert_eq!(
            intervals(&[true, true, false, true, false, false, true]),
            vec![(0, 2), (3, 4), (6, 7)]
        );
        assert!(intervals(&[false, false]).is_empty());
    }

    #[test]
    fn padded_range_is_never_empty() {
        let (a, b) = padded_range(&[2.0, 2.0], 0.1);
        assert!(b > a);
        assert_eq!(padded_range(&[f64::NAN], 0.1), (-1.0, 1.0));
    }
}
