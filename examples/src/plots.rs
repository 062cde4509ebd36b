//! PNG figures (plotters): trajectories with resets shaded, and the robustness figures.
//!
//! Text is rendered with a TrueType font read at run time (DejaVu Sans, Debian package
//! `fonts-dejavu-core`); `PENDULUM_MPC_FONT` names another TTF file.

use crate::competition::{ResetCause, RunResult};
use crate::model::Robot;
use crate::robustness::{Criterion, ModelParam, PassRule, RobustnessResult};
use plotters::prelude::*;
use std::path::Path;
use std::sync::OnceLock;

/// Environment variable naming a TTF file to use instead of the system's DejaVu Sans.
pub const FONT_ENV: &str = "PENDULUM_MPC_FONT";
/// Where DejaVu Sans is looked for.
pub const FONT_PATHS: [&str; 3] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
];
/// The end-effector threshold line drawn on height plots (m).
pub const HEIGHT_THRESHOLD: f64 = 0.45;

const FONT: &str = "sans-serif";
const TITLE_SIZE: u32 = 20;
const RESET_SHADE: RGBColor = RGBColor(255, 215, 160);
/// Shade of the resets that a limit violation started (real-system stage).
const VIOLATION_SHADE: RGBColor = RGBColor(250, 170, 170);
/// Colour of the real-system stage's limit lines.
const LIMIT_COLOUR: RGBColor = RGBColor(200, 30, 30);
const C1: RGBColor = RGBColor(31, 119, 180);
const C2: RGBColor = RGBColor(214, 39, 40);
const C3: RGBColor = RGBColor(44, 160, 44);

/// Colour of a robot in comparative figures.
pub fn robot_colour(r: Robot) -> RGBColor {
    match r {
        Robot::Acrobot => C1,
        Robot::Pendubot => RGBColor(255, 127, 14),
    }
}

/// Load and register the font once; the error says which package provides it.
pub fn ensure_font() -> Result<(), String> {
    static DONE: OnceLock<Result<(), String>> = OnceLock::new();
    DONE.get_or_init(|| {
        let candidates: Vec<String> = std::env::var(FONT_ENV)
            .into_iter()
            .chain(FONT_PATHS.iter().map(|s| s.to_string()))
            .collect();
        for p in &candidates {
            if let Ok(bytes) = std::fs::read(p) {
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                return plotters::style::register_font(FONT, FontStyle::Normal, bytes)
                    .map_err(|_| format!("font file {p} is not a valid TrueType font"));
            }
        }
        Err(format!(
            "no font for the plots: install DejaVu Sans (Debian: apt-get install fonts-dejavu-core) \
             or set {FONT_ENV} to a .ttf file (looked in {candidates:?})"
        ))
    })
    .clone()
}

/// Tick label: no "-0", scientific notation for tiny values, at most 3 decimals without trailing zeros.
pub fn fmt_tick(v: &f64) -> String {
    let v = if v.abs() < 1e-12 { 0.0 } else { *v };
    if v != 0.0 && v.abs() < 1e-3 {
        return format!("{v:.0e}");
    }
    let s = format!("{v:.3}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    s.to_string()
}

fn err<E: std::fmt::Display>(e: E) -> String {
    format!("plotting failed: {e}")
}

/// Largest magnitude an axis reaches: a diverged run's values beyond it are drawn at the
/// edge (plotters hangs laying out ticks over a range near `f64::MAX`).
pub const AXIS_LIMIT: f64 = 1e6;

/// The axis range of the finite values, padded, within `+-AXIS_LIMIT`.
fn bounds<'a>(vals: impl Iterator<Item = &'a f64>, pad_min: f64) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in vals.filter(|v| v.is_finite()) {
        let v = v.clamp(-AXIS_LIMIT, AXIS_LIMIT);
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(pad_min);
    (lo - pad, hi + pad)
}

/// Decimate a series to at most `max` points for drawing (every k-th point, last one kept).
fn thin(n: usize, max: usize) -> impl Iterator<Item = usize> {
    let k = n.div_ceil(max).max(1);
    (0..n)
        .step_by(k)
        .chain(if n > 0 && !(n - 1).is_multiple_of(k) {
            Some(n - 1)
        } else {
            None
        })
}

type Area<'a> = DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>;

struct Series<'s> {
    label: &'s str,
    colour: RGBColor,
    values: Vec<f64>,
}

/// Which of the real-system stage's limits a panel marks.
#[derive(Clone, Copy)]
enum LimitLines {
    None,
    Angle,
    Velocity,
}

impl LimitLines {
    fn value(self, run: &RunResult) -> Option<f64> {
        let limits = run.stage.rules().limits?;
        match self {
            LimitLines::None => None,
            LimitLines::Angle => Some(limits.angle),
            LimitLines::Velocity => Some(limits.velocity),
        }
    }
}

#[allow(clippy::too_many_arguments)]
fn panel(
    area: &Area,
    run: &RunResult,
    y_desc: &str,
    series: &[Series],
    hline: Option<f64>,
    limit_lines: LimitLines,
    x_desc: bool,
) -> Result<(), String> {
    let t = &run.trajectory.t;
    let t_end = run.t_final.max(t.last().copied().unwrap_or(1.0));
    let (mut lo, mut hi) = bounds(series.iter().flat_map(|s| s.values.iter()), 0.05);
    if let Some(h) = hline {
        lo = lo.min(h - 0.05);
        hi = hi.max(h + 0.05);
    }
    let limit = limit_lines.value(run);
    if let Some(l) = limit {
        lo = lo.min(-1.05 * l);
        hi = hi.max(1.05 * l);
    }
    let mut chart = ChartBuilder::on(area)
        .margin(8)
        .x_label_area_size(if x_desc { 45 } else { 25 })
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..t_end, lo..hi)
        .map_err(err)?;
    let mut mesh = chart.configure_mesh();
    mesh.y_desc(y_desc)
        .x_label_formatter(&fmt_tick)
        .y_label_formatter(&fmt_tick)
        .label_style((FONT, 17))
        .axis_desc_style((FONT, 19))
        .light_line_style(WHITE.mix(0.0));
    if x_desc {
        mesh.x_desc("time [s]");
    }
    mesh.draw().map_err(err)?;
    chart
        .draw_series(run.schedule.resets.iter().map(|r| {
            let shade = match r.cause {
                ResetCause::Scheduled => RESET_SHADE,
                ResetCause::Violation => VIOLATION_SHADE,
            };
            Rectangle::new([(r.start(), lo), (r.end(), hi)], shade.filled())
        }))
        .map_err(err)?;
    if let Some(l) = limit {
        for (i, v) in [l, -l].into_iter().enumerate() {
            let line = chart
                .draw_series(LineSeries::new(
                    [(0.0, v), (t_end, v)],
                    ShapeStyle::from(&LIMIT_COLOUR).stroke_width(1),
                ))
                .map_err(err)?;
            if i == 0 {
                line.label(format!("limit +-{}", fmt_tick(&l)))
                    .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], LIMIT_COLOUR));
            }
        }
    }
    if let Some(h) = hline {
        chart
            .draw_series(LineSeries::new(
                [(0.0, h), (t_end, h)],
                ShapeStyle::from(&BLACK.mix(0.6)).stroke_width(1),
            ))
            .map_err(err)?
            .label(format!("{h} m threshold"))
            .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLACK.mix(0.6)));
    }
    for s in series {
        // A diverged run may hold non-finite values: they are left out, not drawn; huge ones
        // are drawn at the edge.
        let pts: Vec<(f64, f64)> = thin(t.len(), 6000)
            .map(|k| (t[k], s.values[k]))
            .filter(|(_, v)| v.is_finite())
            .map(|(t, v)| (t, v.clamp(lo, hi)))
            .collect();
        let c = s.colour;
        chart
            .draw_series(LineSeries::new(pts, ShapeStyle::from(&c).stroke_width(1)))
            .map_err(err)?
            .label(s.label)
            .legend(move |(x, y)| {
                PathElement::new([(x, y), (x + 20, y)], ShapeStyle::from(&c).stroke_width(2))
            });
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.3))
        .label_font((FONT, 16))
        .draw()
        .map_err(err)?;
    Ok(())
}

fn col(run: &RunResult, f: impl Fn(usize) -> f64) -> Vec<f64> {
    (0..run.trajectory.t.len()).map(f).collect()
}

/// The run figure of the CLI: angles, velocities, torques and end-effector height (0.45 m line),
/// reset intervals shaded.
pub fn plot_run(path: &Path, run: &RunResult, title: &str) -> Result<(), String> {
    ensure_font()?;
    let tr = &run.trajectory;
    let root = BitMapBackend::new(path, (1400, 1500)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let root = root.titled(title, (FONT, TITLE_SIZE)).map_err(err)?;
    let areas = root.split_evenly((4, 1));
    panel(
        &areas[0],
        run,
        "angle [rad]",
        &[
            Series {
                label: "q1 (measured)",
                colour: C1,
                values: col(run, |k| tr.x_meas[k][0]),
            },
            Series {
                label: "q2 (measured)",
                colour: C2,
                values: col(run, |k| tr.x_meas[k][1]),
            },
        ],
        None,
        LimitLines::Angle,
        false,
    )?;
    panel(
        &areas[1],
        run,
        "velocity [rad/s]",
        &[
            Series {
                label: "dq1 (measured)",
                colour: C1,
                values: col(run, |k| tr.x_meas[k][2]),
            },
            Series {
                label: "dq2 (measured)",
                colour: C2,
                values: col(run, |k| tr.x_meas[k][3]),
            },
        ],
        None,
        LimitLines::Velocity,
        false,
    )?;
    panel(
        &areas[2],
        run,
        "torque [N m]",
        &[
            Series {
                label: "tau1 (commanded)",
                colour: C1,
                values: col(run, |k| tr.u_cmd[k][0]),
            },
            Series {
                label: "tau2 (commanded)",
                colour: C2,
                values: col(run, |k| tr.u_cmd[k][1]),
            },
        ],
        None,
        LimitLines::None,
        false,
    )?;
    panel(
        &areas[3],
        run,
        "end-effector height [m]",
        &[Series {
            label: "ee2_y",
            colour: C3,
            values: tr.ee_height.clone(),
        }],
        Some(HEIGHT_THRESHOLD),
        LimitLines::None,
        true,
    )?;
    root.present().map_err(err)
}

/// The paper's disturbed-trajectory figure: angles, active-joint torque and end-effector height,
/// resets shaded.
pub fn plot_disturbed(path: &Path, run: &RunResult, title: &str) -> Result<(), String> {
    ensure_font()?;
    let tr = &run.trajectory;
    let a = run.robot.active_joint();
    let root = BitMapBackend::new(path, (1400, 1100)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let root = root.titled(title, (FONT, TITLE_SIZE)).map_err(err)?;
    let areas = root.split_evenly((3, 1));
    panel(
        &areas[0],
        run,
        "angle [rad]",
        &[
            Series {
                label: "q1",
                colour: C1,
                values: col(run, |k| tr.x[k][0]),
            },
            Series {
                label: "q2",
                colour: C2,
                values: col(run, |k| tr.x[k][1]),
            },
        ],
        None,
        LimitLines::Angle,
        false,
    )?;
    let label = format!("tau{} (active joint, applied)", a + 1);
    panel(
        &areas[1],
        run,
        "torque [N m]",
        &[Series {
            label: &label,
            colour: C1,
            values: col(run, |k| tr.u_applied[k][a]),
        }],
        None,
        LimitLines::None,
        false,
    )?;
    panel(
        &areas[2],
        run,
        "end-effector height [m]",
        &[Series {
            label: "ee2_y",
            colour: C3,
            values: tr.ee_height.clone(),
        }],
        Some(HEIGHT_THRESHOLD),
        LimitLines::None,
        true,
    )?;
    root.present().map_err(err)
}

/// Largest font size of the settings lines under a robustness figure's title.
const SETTINGS_SIZE: u32 = 15;
/// Font size per pixel of width and character of a settings line that still fits: the
/// inverse of a character's width (about 0.55 of the font size), with a margin.
const SETTINGS_WIDTH_PER_SIZE: f64 = 1.7;

/// `root` below the title and one line per robot naming its controller's settings (they differ
/// between the robots: solver, horizon, estimator).
fn titled_with_settings<'a>(
    root: &Area<'a>,
    title: &str,
    results: &[RobustnessResult],
) -> Result<Area<'a>, String> {
    let mut area = root.titled(title, (FONT, TITLE_SIZE)).map_err(err)?;
    for r in results {
        let line = format!("{}: {}", r.robot.name(), r.controller);
        // Small enough for the line to fit the width (a character is about half the size wide).
        let width = area.dim_in_pixel().0 as f64;
        let fit = (SETTINGS_WIDTH_PER_SIZE * width / line.chars().count().max(1) as f64) as u32;
        let size = SETTINGS_SIZE.min(fit.max(1));
        area = area.titled(&line, (FONT, size)).map_err(err)?;
    }
    Ok(area)
}

/// The robustness bar chart: one bar per criterion (and the overall score), robots side by side,
/// each robot's settings named under the title.
pub fn plot_robustness_bars(
    path: &Path,
    results: &[RobustnessResult],
    title: &str,
) -> Result<(), String> {
    ensure_font()?;
    let Some(first) = results.first() else {
        return Err("no robustness results to plot".into());
    };
    let mut names: Vec<String> = first
        .criteria
        .iter()
        .map(|c| c.criterion.title().to_string())
        .collect();
    names.push("Overall".into());
    let n = names.len();
    let figure = BitMapBackend::new(path, (1400, 800)).into_drawing_area();
    figure.fill(&WHITE).map_err(err)?;
    let root = titled_with_settings(&figure, title, results)?;
    let x_range = -0.5..(n as f64 - 0.5);
    let mut chart = ChartBuilder::on(&root)
        .margin(15)
        .x_label_area_size(50)
        .y_label_area_size(80)
        .build_cartesian_2d(x_range, 0.0..1.1)
        .map_err(err)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .y_desc("score (fraction of levels / runs passed) [-]")
        .x_desc("criterion")
        .x_label_formatter(&|_| String::new())
        .y_label_formatter(&fmt_tick)
        .label_style((FONT, 17))
        .axis_desc_style((FONT, 19))
        .draw()
        .map_err(err)?;
    // Criterion names under the bars, placed in pixels below the x axis.
    let label_style =
        TextStyle::from((FONT, 18).into_font()).pos(plotters::style::text_anchor::Pos::new(
            plotters::style::text_anchor::HPos::Center,
            plotters::style::text_anchor::VPos::Top,
        ));
    for (i, name) in names.iter().enumerate() {
        // In the figure's pixels: the chart's backend coordinates are the figure's.
        let (px, py) = chart.backend_coord(&(i as f64, 0.0));
        figure
            .draw(&Text::new(name.clone(), (px, py + 8), label_style.clone()))
            .map_err(err)?;
    }
    let m = results.len() as f64;
    let width = 0.8 / m;
    for (ri, r) in results.iter().enumerate() {
        let mut scores: Vec<f64> = r.criteria.iter().map(|c| c.score).collect();
        scores.push(r.overall);
        let colour = robot_colour(r.robot);
        let x0 = |i: usize| i as f64 - 0.4 + ri as f64 * width;
        chart
            .draw_series(scores.iter().enumerate().map(|(i, s)| {
                Rectangle::new([(x0(i), 0.0), (x0(i) + width * 0.95, *s)], colour.filled())
            }))
            .map_err(err)?
            .label(r.robot.name())
            .legend(move |(x, y)| Rectangle::new([(x, y - 6), (x + 14, y + 6)], colour.filled()));
        chart
            .draw_series(scores.iter().enumerate().map(|(i, s)| {
                Text::new(
                    format!("{:.0}%", 100.0 * s),
                    (x0(i) + width * 0.2, s + 0.05),
                    (FONT, 16),
                )
            }))
            .map_err(err)?;
    }
    chart
        .configure_series_labels()
        // Upper left: above the model-inaccuracy bars, clear of the overall score's label.
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.3))
        .label_font((FONT, 18))
        .draw()
        .map_err(err)?;
    figure.present().map_err(err)
}

fn success_chart(
    area: &Area,
    caption: &str,
    x_desc: &str,
    curves: &[(Robot, Vec<(f64, f64)>)],
    majority_line: bool,
) -> Result<(), String> {
    let (lo, hi) = bounds(
        curves.iter().flat_map(|(_, c)| c.iter().map(|p| &p.0)),
        1e-9,
    );
    let mut chart = ChartBuilder::on(area)
        .caption(caption, (FONT, 18))
        .margin(10)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(lo..hi, -0.05..1.1)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc("success rate [-]")
        .x_labels(5)
        .x_label_formatter(&fmt_tick)
        .y_label_formatter(&fmt_tick)
        .light_line_style(WHITE.mix(0.0))
        .label_style((FONT, 14))
        .axis_desc_style((FONT, 15))
        .draw()
        .map_err(err)?;
    if majority_line {
        chart
            .draw_series(LineSeries::new(
                [(lo, 0.5), (hi, 0.5)],
                ShapeStyle::from(&BLACK.mix(0.5)).stroke_width(1),
            ))
            .map_err(err)?
            .label("pass: > 0.5")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLACK.mix(0.5)));
    }
    for (i, (robot, pts)) in curves.iter().enumerate() {
        let c = robot_colour(*robot);
        // Later robots get smaller markers so that coinciding points stay visible.
        let marker = 7 - 3 * i.min(1) as i32;
        chart
            .draw_series(LineSeries::new(
                pts.clone(),
                ShapeStyle::from(&c).stroke_width(2),
            ))
            .map_err(err)?
            .label(robot.name())
            .legend(move |(x, y)| {
                PathElement::new([(x, y), (x + 20, y)], ShapeStyle::from(&c).stroke_width(2))
            });
        chart
            .draw_series(pts.iter().map(|p| Circle::new(*p, marker, c.filled())))
            .map_err(err)?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::MiddleLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.3))
        .label_font((FONT, 14))
        .draw()
        .map_err(err)?;
    Ok(())
}

/// Success over the levels of one criterion (x axis in the criterion's unit), robots overlaid,
/// each robot's settings named under the title.
/// Model inaccuracy gets one small chart per swept parameter.
pub fn plot_criterion_levels(
    path: &Path,
    criterion: Criterion,
    results: &[RobustnessResult],
    title: &str,
) -> Result<(), String> {
    ensure_font()?;
    let levels_of = |r: &RobustnessResult| {
        r.criteria
            .iter()
            .find(|c| c.criterion == criterion)
            .map(|c| c.levels.clone())
            .unwrap_or_default()
    };
    let rate = |l: &crate::robustness::LevelResult| l.successes as f64 / l.runs.max(1) as f64;
    if criterion == Criterion::Model {
        let root = BitMapBackend::new(path, (1600, 900)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let root = titled_with_settings(&root, title, results)?;
        let areas = root.split_evenly((2, 5));
        for (area, p) in areas.iter().zip(ModelParam::ALL) {
            let curves: Vec<(Robot, Vec<(f64, f64)>)> = results
                .iter()
                .map(|r| {
                    let pts = levels_of(r)
                        .iter()
                        .filter(|l| l.level.param == Some(p))
                        .map(|l| (l.level.value, rate(l)))
                        .collect();
                    (r.robot, pts)
                })
                .collect();
            success_chart(area, p.name(), p.label(), &curves, false)?;
        }
        return root.present().map_err(err);
    }
    let root = BitMapBackend::new(path, (1000, 650)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let root = titled_with_settings(&root, title, results)?;
    let curves: Vec<(Robot, Vec<(f64, f64)>)> = results
        .iter()
        .map(|r| {
            (
                r.robot,
                levels_of(r)
                    .iter()
                    .map(|l| (l.level.value, rate(l)))
                    .collect(),
            )
        })
        .collect();
    let majority =
        crate::robustness::CriterionSpec::new(criterion, true).rule == PassRule::Majority;
    success_chart(&root, "", criterion.level_label(), &curves, majority)?;
    root.present().map_err(err)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::competition::{swingup, Trajectory};
    use crate::controller::ZeroController;

    #[test]
    fn tick_labels() {
        assert_eq!(fmt_tick(&-0.0), "0");
        assert_eq!(fmt_tick(&-1e-17), "0");
        assert_eq!(fmt_tick(&5e-5), "5e-5");
        assert_eq!(fmt_tick(&0.25), "0.25");
        assert_eq!(fmt_tick(&10.0), "10");
    }

    #[test]
    fn axes_stay_finite_and_sane() {
        let huge = [-1e308, 1e308, f64::NAN, f64::INFINITY];
        let (lo, hi) = bounds(huge.iter(), 0.05);
        assert!(
            lo >= -1.1 * AXIS_LIMIT && hi <= 1.1 * AXIS_LIMIT,
            "{lo} {hi}"
        );
        assert!(
            lo < -AXIS_LIMIT * 0.99 && hi > AXIS_LIMIT * 0.99,
            "{lo} {hi}"
        );
        assert_eq!(bounds([f64::NAN].iter(), 0.05), (-1.0, 1.0));
        let (lo, hi) = bounds([1.0, 2.0].iter(), 0.05);
        assert!((lo - 0.95).abs() < 1e-12 && (hi - 2.05).abs() < 1e-12);
    }

    #[test]
    fn a_run_from_a_huge_start_plots_in_bounded_time() {
        let run = swingup(
            &mut ZeroController,
            Robot::Pendubot,
            [-1e308, 1e308, -1e308, 1e308],
            0.1,
        );
        let dir = std::env::temp_dir().join(format!("pmpc-plot-huge-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("run.png");
        // Without the axis clamp this never returns.
        let (done, wait) = std::sync::mpsc::channel();
        let path = p.clone();
        std::thread::spawn(move || done.send(plot_run(&path, &run, "huge")).unwrap());
        let result = wait
            .recv_timeout(std::time::Duration::from_secs(60))
            .expect("plotting finishes");
        result.unwrap();
        assert!(std::fs::metadata(&p).unwrap().len() > 10_000);
    }

    #[test]
    fn a_diverged_run_still_plots() {
        let mut run = swingup(
            &mut ZeroController,
            Robot::Pendubot,
            [0.5, 0.0, 0.0, 0.0],
            0.2,
        );
        let tr: &mut Trajectory = &mut run.trajectory;
        tr.x_meas[50] = [f64::NAN, f64::INFINITY, 0.0, 0.0];
        tr.ee_height[60] = f64::NAN;
        let dir = std::env::temp_dir().join(format!("pmpc-plot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("run.png");
        plot_run(&p, &run, "test").unwrap();
        assert!(std::fs::metadata(&p).unwrap().len() > 10_000);
    }
}
