//! Pictures: trajectories like the paper's Fig. 7(a)(b) and the M sweep of Fig. 7(c),
//! as PNG and SVG.

use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

use game_model::Action;
use sim_plant::GameEventKind;

use crate::game::Trace;

#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    #[error("cannot create {path}: {source}")]
    Dir { path: PathBuf, source: std::io::Error },
    #[error("cannot draw {path}: {detail}")]
    Draw { path: PathBuf, detail: String },
}

/// What the drawing functions return: plotters' errors are generic over the backend, so
/// they travel as text until the file they concern is known.
type Result<T> = std::result::Result<T, String>;

const FONT_CANDIDATES: &[&str] = &[
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
    "/System/Library/Fonts/Supplemental/Arial.ttf",
];

/// Registers a TrueType font for text in PNG output; SVG text needs none.
fn ensure_font() -> bool {
    static ONCE: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *ONCE.get_or_init(|| {
        let path = std::env::var("SHEPHERD_FONT").ok().into_iter().chain(FONT_CANDIDATES.iter().map(|s| s.to_string())).find(|p| Path::new(p).exists());
        let Some(path) = path else {
            log::warn!("no TrueType font found (set SHEPHERD_FONT=/path/to/font.ttf); PNG pictures will have no text");
            return false;
        };
        match std::fs::read(&path) {
            Ok(bytes) => plotters::style::register_font("sans-serif", FontStyle::Normal, Box::leak(bytes.into_boxed_slice())).is_ok(),
            Err(_) => false,
        }
    })
}

fn palette(i: usize) -> RGBColor {
    const C: [RGBColor; 10] = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(127, 127, 127),
        RGBColor(188, 189, 34),
        RGBColor(23, 190, 207),
    ];
    C[i % C.len()]
}

fn to_err<E: std::fmt::Debug>(e: E) -> String {
    format!("{e:?}")
}

fn create(dir: &Path) -> std::result::Result<(), PlotError> {
    std::fs::create_dir_all(dir).map_err(|source| PlotError::Dir { path: dir.to_path_buf(), source })
}

fn draw(path: &Path, r: Result<()>) -> std::result::Result<(), PlotError> {
    r.map_err(|detail| PlotError::Draw { path: path.to_path_buf(), detail })
}

fn arena_panel<'a, DB: DrawingBackend>(area: &'a DrawingArea<DB, Shift>, title: &str, size: f64, text: bool) -> Result<ChartContext<'a, DB, Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>>> {
    let mut b = ChartBuilder::on(area);
    b.margin(12).x_label_area_size(30).y_label_area_size(36);
    if text {
        b.caption(title, ("sans-serif", 18));
    }
    let mut chart = b.build_cartesian_2d(-0.5..size + 0.5, -0.5..size + 0.5).map_err(to_err)?;
    let mut mesh = chart.configure_mesh();
    mesh.x_desc("x (m)").y_desc("y (m)").light_line_style(WHITE.mix(0.0));
    if !text {
        mesh.disable_x_axis().disable_y_axis();
    }
    mesh.draw().map_err(to_err)?;
    // Arena edges; the green edge (sheepfold) is y = 0.
    chart.draw_series(LineSeries::new(vec![(0.0, 0.0), (0.0, size), (size, size), (size, 0.0)], BLACK.stroke_width(1))).map_err(to_err)?;
    chart.draw_series(LineSeries::new(vec![(0.0, 0.0), (size, 0.0)], GREEN.stroke_width(4))).map_err(to_err)?;
    Ok(chart)
}

fn draw_trajectories<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, trace: &Trace, size: f64, title: &str, text: bool) -> Result<()> {
    root.fill(&WHITE).map_err(to_err)?;
    let (left, right) = root.split_horizontally(root.dim_in_pixel().0 / 2);
    {
        let mut chart = arena_panel(&left, &format!("(a) targets: {title}"), size, text)?;
        for (i, path) in trace.robots.iter().enumerate() {
            let c = palette(i);
            chart.draw_series(LineSeries::new(path.iter().map(|p| (p[0], p[1])), c.stroke_width(2))).map_err(to_err)?;
            if let Some(p) = path.first() {
                chart.draw_series(std::iter::once(Rectangle::new([(p[0] - 0.25, p[1] - 0.25), (p[0] + 0.25, p[1] + 0.25)], GREEN.stroke_width(2)))).map_err(to_err)?;
            }
            if let Some(p) = path.last() {
                chart.draw_series(std::iter::once(Rectangle::new([(p[0] - 0.25, p[1] - 0.25), (p[0] + 0.25, p[1] + 0.25)], RED.stroke_width(2)))).map_err(to_err)?;
            }
        }
        // Contacts: top touches green dots, head touches red dots (as Fig. 7(a)).
        let at = |robot: usize, t: f64| {
            let k = ((t / trace.interval).round() as usize).saturating_sub(1);
            trace.robots.get(robot).and_then(|p| p.get(k.min(p.len().saturating_sub(1)))).copied()
        };
        for e in &trace.events {
            let (robot, color) = match e.kind {
                GameEventKind::TopTouch { robot } => (robot, GREEN),
                GameEventKind::HeadTouch { robot } => (robot, RED),
                _ => continue,
            };
            if let Some(p) = at(robot, e.t) {
                chart.draw_series(std::iter::once(Circle::new((p[0], p[1]), 4, color.filled()))).map_err(to_err)?;
            }
        }
    }
    {
        let mut chart = arena_panel(&right, "(b) agent", size, text)?;
        chart.draw_series(LineSeries::new(trace.drone.iter().map(|p| (p[0], p[1])), RGBColor(60, 60, 60).stroke_width(1))).map_err(to_err)?;
        for a in &trace.actions {
            if a.decision.action == Action::None {
                continue;
            }
            let k = ((a.end_t / trace.interval).round() as usize).min(trace.drone.len().saturating_sub(1));
            if let Some(p) = trace.drone.get(k) {
                let c = if a.decision.action == Action::Head { RED } else { GREEN };
                chart.draw_series(std::iter::once(Circle::new((p[0], p[1]), 3, c.filled()))).map_err(to_err)?;
            }
        }
    }
    root.present().map_err(to_err)?;
    Ok(())
}

/// Writes `STEM.png` and `STEM.svg` with the episode's trajectories.
pub fn trajectories(dir: &Path, stem: &str, trace: &Trace, size: f64, title: &str) -> std::result::Result<(), PlotError> {
    create(dir)?;
    let text = ensure_font();
    let png = dir.join(format!("{stem}.png"));
    draw(&png, draw_trajectories(BitMapBackend::new(&png, (1200, 620)).into_drawing_area(), trace, size, title, text))?;
    let svg = dir.join(format!("{stem}.svg"));
    draw(&svg, draw_trajectories(SVGBackend::new(&svg, (1200, 620)).into_drawing_area(), trace, size, title, true))
}

/// One row of the Fig. 7(c) sweep.
#[derive(Clone, Debug, serde::Serialize)]
pub struct SweepRow {
    pub samples: usize,
    pub herded_mean: f64,
    pub herded_ci95: f64,
    pub driven_distance_mean_m: f64,
    pub driven_distance_ci95_m: f64,
    /// Fraction of state cells whose greedy operation equals the largest-M table's (eq. 23).
    pub argmax_agreement: f64,
}

/// One panel of a stacked line plot: its label, its ideal value (drawn as a grey line) and
/// how a row gives its value.
type Panel<'a, R> = (&'a str, f64, fn(&R) -> f64);

/// Stacked line panels over one x axis (`x` of each row, labelled `x_desc`).
fn draw_panels<DB: DrawingBackend, R>(root: DrawingArea<DB, Shift>, rows: &[R], x: fn(&R) -> f64, x_desc: &str, panels: &[Panel<'_, R>], title: &str, text: bool) -> Result<()> {
    root.fill(&WHITE).map_err(to_err)?;
    let areas = root.split_evenly((panels.len(), 1));
    let x_max = rows.iter().map(x).fold(1.0f64, f64::max);
    for (area, &(label, max, f)) in areas.iter().zip(panels) {
        let mut b = ChartBuilder::on(area);
        b.margin(12).x_label_area_size(32).y_label_area_size(44);
        if text {
            b.caption(format!("{title}: {label}"), ("sans-serif", 16));
        }
        let lo = rows.iter().map(f).fold(0.0f64, f64::min);
        let mut chart = b.build_cartesian_2d(0.0..x_max * 1.02, lo..max * 1.05).map_err(to_err)?;
        let mut mesh = chart.configure_mesh();
        mesh.x_desc(x_desc).y_desc(label);
        if !text {
            mesh.disable_x_axis().disable_y_axis();
        }
        mesh.draw().map_err(to_err)?;
        chart.draw_series(LineSeries::new(rows.iter().map(|r| (x(r), f(r))), BLUE.stroke_width(2))).map_err(to_err)?;
        chart.draw_series(rows.iter().map(|r| Circle::new((x(r), f(r)), 3, BLUE.filled()))).map_err(to_err)?;
        chart.draw_series(LineSeries::new(vec![(0.0, max), (x_max, max)], BLACK.mix(0.4))).map_err(to_err)?;
    }
    root.present().map_err(to_err)?;
    Ok(())
}

fn draw_sweep<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, rows: &[SweepRow], title: &str, text: bool) -> Result<()> {
    let panels: [Panel<'_, SweepRow>; 3] = [
        ("n_sum (robots herded)", 10.0, |r| r.herded_mean),
        ("d_sum (m)", 100.0, |r| r.driven_distance_mean_m),
        ("greedy action agrees with largest M", 1.0, |r| r.argmax_agreement),
    ];
    draw_panels(root, rows, |r| r.samples as f64, "samples per cell M", &panels, title, text)
}

/// Writes `STEM.png` and `STEM.svg` with the sweep.
pub fn sweep(dir: &Path, stem: &str, rows: &[SweepRow], title: &str) -> std::result::Result<(), PlotError> {
    create(dir)?;
    let text = ensure_font();
    let png = dir.join(format!("{stem}.png"));
    draw(&png, draw_sweep(BitMapBackend::new(&png, (900, 960)).into_drawing_area(), rows, title, text))?;
    let svg = dir.join(format!("{stem}.svg"));
    draw(&svg, draw_sweep(SVGBackend::new(&svg, (900, 960)).into_drawing_area(), rows, title, true))
}

/// One action of the decision timeline: from the decision to the planner's outcome.
#[derive(Clone, Debug, serde::Serialize)]
pub struct TimelineBar {
    pub target: u8,
    pub start: f64,
    pub end: f64,
    pub action: Action,
    pub accomplished: bool,
}

fn draw_timeline<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, bars: &[TimelineBar], herds: &[(u8, f64)], duration: f64, robots: usize, title: &str, text: bool) -> Result<()> {
    root.fill(&WHITE).map_err(to_err)?;
    let mut b = ChartBuilder::on(&root);
    b.margin(12).x_label_area_size(34).y_label_area_size(44);
    if text {
        b.caption(title, ("sans-serif", 18));
    }
    let top = robots.max(1) as f64 - 0.5;
    let mut chart = b.build_cartesian_2d(0.0..duration, -0.5..top).map_err(to_err)?;
    let mut mesh = chart.configure_mesh();
    mesh.x_desc("game time (s)").y_desc("target robot").y_labels(robots.max(1)).y_label_formatter(&|y| format!("{}", y.round() as i64)).light_line_style(WHITE.mix(0.0));
    if !text {
        mesh.disable_x_axis().disable_y_axis();
    }
    mesh.draw().map_err(to_err)?;
    // Actions: top touches green, head touches (landing in front) red; faded when the
    // planner gave up (target gone, timeout, obstacle, superseded).
    for bar in bars {
        let c = if bar.action == Action::Head { RED } else { GREEN };
        let style = if bar.accomplished { c.filled() } else { c.mix(0.3).filled() };
        let y = f64::from(bar.target);
        chart.draw_series(std::iter::once(Rectangle::new([(bar.start, y - 0.3), (bar.end.max(bar.start + 0.5), y + 0.3)], style))).map_err(to_err)?;
    }
    // Herds: a black diamond where each robot crossed the green edge.
    for &(id, t) in herds {
        chart.draw_series(std::iter::once(TriangleMarker::new((t, f64::from(id)), 7, BLACK.filled()))).map_err(to_err)?;
    }
    root.present().map_err(to_err)?;
    Ok(())
}

/// Writes `STEM.png` and `STEM.svg`: which robot the drone worked on when, with which
/// action and whether it was accomplished, and when each robot was herded.
pub fn timeline(dir: &Path, stem: &str, bars: &[TimelineBar], herds: &[(u8, f64)], duration: f64, robots: usize, title: &str) -> std::result::Result<(), PlotError> {
    create(dir)?;
    let text = ensure_font();
    let png = dir.join(format!("{stem}.png"));
    draw(&png, draw_timeline(BitMapBackend::new(&png, (1200, 420)).into_drawing_area(), bars, herds, duration, robots, title, text))?;
    let svg = dir.join(format!("{stem}.svg"));
    draw(&svg, draw_timeline(SVGBackend::new(&svg, (1200, 420)).into_drawing_area(), bars, herds, duration, robots, title, true))
}

fn draw_curve<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, rows: &[crate::dqn_train::CurvePoint], title: &str, text: bool) -> Result<()> {
    let panels: [Panel<'_, crate::dqn_train::CurvePoint>; 2] = [("n_sum (robots herded)", 10.0, |r| r.herded_mean), ("d_sum (m)", 100.0, |r| r.driven_distance_mean_m)];
    draw_panels(root, rows, |r| r.steps as f64, "training steps", &panels, title, text)
}

/// Writes `STEM.png` and `STEM.svg`: the greedy policy's n_sum and d_sum against training
/// steps (paper Fig. 6(c)).
pub fn learning_curve(dir: &Path, stem: &str, rows: &[crate::dqn_train::CurvePoint], title: &str) -> std::result::Result<(), PlotError> {
    create(dir)?;
    let text = ensure_font();
    let png = dir.join(format!("{stem}.png"));
    draw(&png, draw_curve(BitMapBackend::new(&png, (900, 640)).into_drawing_area(), rows, title, text))?;
    let svg = dir.join(format!("{stem}.svg"));
    draw(&svg, draw_curve(SVGBackend::new(&svg, (900, 640)).into_drawing_area(), rows, title, true))
}

/// One panel of the Fig. 5 picture: cruise times against distance, clear and with an
/// obstacle robot in the way, and the predictor's cruise bound `a + b d`.
pub struct CruisePanel {
    pub title: String,
    pub clear: Vec<(f64, f64)>,
    pub obstacle: Vec<(f64, f64)>,
    pub bound: (f64, f64),
}

fn draw_cruise<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, panels: &[CruisePanel], text: bool) -> Result<()> {
    root.fill(&WHITE).map_err(to_err)?;
    let cols = 2;
    let rows = panels.len().div_ceil(cols);
    let areas = root.split_evenly((rows, cols));
    let y_max = panels.iter().flat_map(|p| p.clear.iter().chain(&p.obstacle).map(|q| q.1)).fold(4.0f64, f64::max) * 1.05;
    let x_max = panels.iter().flat_map(|p| p.clear.iter().chain(&p.obstacle).map(|q| q.0)).fold(2.0f64, f64::max) * 1.05;
    for (area, p) in areas.iter().zip(panels) {
        let mut b = ChartBuilder::on(area);
        b.margin(12).x_label_area_size(32).y_label_area_size(44);
        if text {
            b.caption(&p.title, ("sans-serif", 16));
        }
        let mut chart = b.build_cartesian_2d(0.0..x_max, 0.0..y_max).map_err(to_err)?;
        let mut mesh = chart.configure_mesh();
        mesh.x_desc("distance to the target at the decision, m").y_desc("cruise time t_cr, s");
        if !text {
            mesh.disable_x_axis().disable_y_axis();
        }
        mesh.draw().map_err(to_err)?;
        let (green, red) = (palette(2), palette(3));
        let s = chart.draw_series(p.clear.iter().map(|&(x, y)| Circle::new((x, y), 3, green.filled()))).map_err(to_err)?;
        if text {
            s.label("no obstacle").legend(move |(x, y)| Circle::new((x, y), 3, green.filled()));
        }
        let s = chart.draw_series(p.obstacle.iter().map(|&(x, y)| TriangleMarker::new((x, y), 4, red.filled()))).map_err(to_err)?;
        if text {
            s.label("one moving obstacle robot in the way").legend(move |(x, y)| TriangleMarker::new((x, y), 4, red.filled()));
        }
        let (a, k) = p.bound;
        let line = DashedLineSeries::new((0..=20).map(|i| x_max * i as f64 / 20.0).map(|x| (x, a + k * x)), 6, 4, BLUE.stroke_width(2));
        let s = chart.draw_series(line).map_err(to_err)?;
        if text {
            s.label(format!("predictor bound t_cr = {a:.2} + {k:.3} d (eq. 25)")).legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], BLUE.stroke_width(2)));
            chart.configure_series_labels().border_style(BLACK.mix(0.3)).background_style(WHITE.mix(0.9)).position(SeriesLabelPosition::UpperLeft).draw().map_err(to_err)?;
        }
    }
    root.present().map_err(to_err)?;
    Ok(())
}

/// Writes `STEM.png` and `STEM.svg` with the cruise-time panels (paper Fig. 5(b)).
pub fn cruise_times(dir: &Path, stem: &str, panels: &[CruisePanel]) -> std::result::Result<(), PlotError> {
    create(dir)?;
    let text = ensure_font();
    let size = (1200, 460 * panels.len().div_ceil(2) as u32);
    let png = dir.join(format!("{stem}.png"));
    draw(&png, draw_cruise(BitMapBackend::new(&png, size).into_drawing_area(), panels, text))?;
    let svg = dir.join(format!("{stem}.svg"));
    draw(&svg, draw_cruise(SVGBackend::new(&svg, size).into_drawing_area(), panels, true))
}
