//! `cargo xtask plot`: learning curves and a per-seed summary from runs' `eval.csv`.
//!
//! Each argument is a run directory (it holds `eval.csv`) or a results directory whose
//! `seed-*/` subdirectories are runs, optionally labelled as `DIR=LABEL`. One line per
//! run with its evaluation standard deviation shaded; the summary gives the final and
//! best evaluation and, with `--threshold`, the first step reaching it.

use anyhow::{Context, Result, bail};
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// Options of `cargo xtask plot`.
#[derive(clap::Args, Debug)]
pub struct PlotArgs {
    /// Run or results directories, each optionally `DIR=LABEL`.
    #[arg(required = true, value_name = "DIR[=LABEL]")]
    dirs: Vec<String>,
    /// The SVG to write [default: DIR/learning_curve.svg for a single DIR].
    #[arg(long, value_name = "FILE")]
    out: Option<PathBuf>,
    /// Figure title.
    #[arg(long, default_value = "")]
    title: String,
    /// Also report the first env step whose evaluation reaches this return.
    #[arg(long)]
    threshold: Option<f64>,
}

/// One evaluation row.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EvalPoint {
    /// Env step.
    pub step: u64,
    /// The line's value.
    pub mean: f64,
    /// Half the shaded band's width.
    pub std: f64,
}

/// A line of a figure and its legend name.
#[derive(Debug)]
pub struct Curve {
    /// Legend name; `None` leaves the line out of the legend (a run of a variant already
    /// named there).
    pub name: Option<String>,
    /// Its points, by env step.
    pub points: Vec<EvalPoint>,
    /// Its colour, an index into [`COLORS`]; `None` takes the curve's place in the figure,
    /// so that lines of one series can share one colour.
    pub color: Option<usize>,
}

impl Curve {
    /// A named line in the colour of its place in the figure.
    pub fn named(name: String, points: Vec<EvalPoint>) -> Self {
        Self {
            name: Some(name),
            points,
            color: None,
        }
    }
}

/// One row of an `eval.csv`: its env step and every other numeric cell by column name
/// (empty cells left out).
#[derive(Debug, Clone, PartialEq)]
pub struct EvalRow {
    /// The `env_step` cell.
    pub step: u64,
    /// The DMControl-GB setting of the row (`mode`; `train` in logs without the column).
    pub mode: String,
    /// The other cells.
    pub values: std::collections::BTreeMap<String, f64>,
}

/// The evaluation modes of `rows` in the order they first appear (the training setting
/// first), each once.
pub fn modes<'a>(rows: impl IntoIterator<Item = &'a EvalRow>) -> Vec<String> {
    let mut modes: Vec<String> = Vec::new();
    for r in rows {
        if !modes.contains(&r.mode) {
            modes.push(r.mode.clone());
        }
    }
    modes
}

/// Reads an `eval.csv` (`env_step` first, then named numeric columns), naming the file
/// and line of a bad cell.
pub fn read_eval_rows(path: &Path) -> Result<Vec<EvalRow>> {
    let text = std::fs::read_to_string(path).with_context(|| format!("{}", path.display()))?;
    let mut lines = text.lines().enumerate();
    let header: Vec<&str> = lines
        .next()
        .map(|(_, h)| h.split(',').collect())
        .unwrap_or_default();
    if header.first() != Some(&"env_step") {
        bail!(
            "{}: no `env_step` column first in the header",
            path.display()
        );
    }
    let mut rows = Vec::new();
    for (i, line) in lines.filter(|(_, l)| !l.trim().is_empty()) {
        let bad = |name: &str| {
            format!(
                "{} line {}: `{name}` is not a number",
                path.display(),
                i + 1
            )
        };
        let cells: Vec<&str> = line.split(',').collect();
        let step = cells[0].parse().with_context(|| bad("env_step"))?;
        let mut values = std::collections::BTreeMap::new();
        let mut mode = String::from("train");
        for (name, cell) in header.iter().zip(&cells).skip(1) {
            if *name == "mode" {
                if !cell.is_empty() {
                    mode = cell.to_string();
                }
            } else if !cell.is_empty() {
                values.insert(name.to_string(), cell.parse().with_context(|| bad(name))?);
            }
        }
        rows.push(EvalRow { step, mode, values });
    }
    Ok(rows)
}

/// Reads `env_step,mean_return,std_return,...` rows of the first evaluation mode (the
/// training setting), naming the file and line of a bad one.
fn read_eval(path: &Path) -> Result<Vec<EvalPoint>> {
    let rows = read_eval_rows(path)?;
    let first = modes(&rows).into_iter().next();
    let points = rows
        .into_iter()
        .filter(|r| Some(&r.mode) == first.as_ref())
        .map(|row| {
            let get = |name: &str| {
                row.values.get(name).copied().with_context(|| {
                    format!(
                        "{}: env step {}: no `{name}` value",
                        path.display(),
                        row.step
                    )
                })
            };
            Ok(EvalPoint {
                step: row.step,
                mean: get("mean_return")?,
                std: get("std_return")?,
            })
        })
        .collect::<Result<Vec<_>>>()?;
    if points.is_empty() {
        bail!("{}: no evaluation rows", path.display());
    }
    Ok(points)
}

/// The runs an argument names: itself, or its `seed-*` subdirectories.
fn curves_of(arg: &str) -> Result<Vec<Curve>> {
    let (dir, label) = match arg.split_once('=') {
        Some((d, l)) => (Path::new(d), Some(l)),
        None => (Path::new(arg), None),
    };
    let base = label.map(str::to_string).unwrap_or_else(|| {
        dir.file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| dir.display().to_string())
    });
    if dir.join("eval.csv").exists() {
        return Ok(vec![Curve::named(base, read_eval(&dir.join("eval.csv"))?)]);
    }
    let mut seeds: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("{}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name()
                .is_some_and(|n| n.to_string_lossy().starts_with("seed-"))
                && p.join("eval.csv").exists()
        })
        .collect();
    seeds.sort();
    if seeds.is_empty() {
        bail!(
            "{}: neither a run (no eval.csv) nor a results directory (no seed-*/eval.csv)",
            dir.display()
        );
    }
    seeds
        .iter()
        .map(|s| {
            let seed = s.file_name().expect("listed").to_string_lossy();
            Ok(Curve::named(
                format!("{base}, {seed}"),
                read_eval(&s.join("eval.csv"))?,
            ))
        })
        .collect()
}

/// One summary line per run.
fn summary(curve: &Curve, threshold: Option<f64>) -> String {
    let last = curve
        .points
        .last()
        .expect("read_eval keeps at least one row");
    let best = curve
        .points
        .iter()
        .map(|p| p.mean)
        .fold(f64::NEG_INFINITY, f64::max);
    let mut line = format!(
        "{}: final {:.1} at {}, best {best:.1}",
        curve.name.as_deref().unwrap_or(""),
        last.mean,
        last.step
    );
    if let Some(t) = threshold {
        match curve.points.iter().find(|p| p.mean >= t) {
            Some(p) => line.push_str(&format!(", first >= {t} at {}", p.step)),
            None => line.push_str(&format!(", never >= {t}")),
        }
    }
    line
}

/// Line colours, distinct on white (matplotlib's tab10 order).
/// The figures' line colours, in the order of their series.
pub const COLORS: [(u8, u8, u8); 8] = [
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
    (127, 127, 127),
];

/// Draws the curves into an SVG at `out`.
fn draw(curves: &[Curve], title: &str, out: &Path) -> Result<()> {
    crate::fonts::register(None)?;
    let root = SVGBackend::new(out, (780, 480)).into_drawing_area();
    draw_on(&root, curves, title, None)?;
    root.present()
        .with_context(|| format!("writing {}", out.display()))?;
    Ok(())
}

/// Draws the curves (a line and a shaded band each) on `root`, any plotters backend, the
/// x axis to `x_max` at least (a budget not yet reached).
/// Draws a `width x height` RGB figure with `draw` and writes it as a PNG at `path`.
pub fn write_png(
    path: &Path,
    (width, height): (u32, u32),
    draw: impl FnOnce(&DrawingArea<BitMapBackend, plotters::coord::Shift>) -> Result<()>,
) -> Result<()> {
    let mut pixels = vec![255u8; (width * height * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut pixels, (width, height)).into_drawing_area();
        draw(&root)?;
        root.present()?;
    }
    let file = std::fs::File::create(path).with_context(|| format!("{}", path.display()))?;
    let mut encoder = png::Encoder::new(std::io::BufWriter::new(file), width, height);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder
        .write_header()
        .with_context(|| format!("writing {}", path.display()))?;
    writer
        .write_image_data(&pixels)
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

pub fn draw_on<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    curves: &[Curve],
    title: &str,
    x_max: Option<u64>,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let max_step = curves
        .iter()
        .flat_map(|c| c.points.iter().map(|p| p.step))
        .chain(x_max)
        .max()
        .unwrap_or(1)
        .max(1);
    let (lo, hi) = curves
        .iter()
        .flat_map(|c| c.points.iter())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(p.mean - p.std), hi.max(p.mean + p.std))
        });
    let pad = ((hi - lo) * 0.05).max(1.0);
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(root)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(56)
        .build_cartesian_2d(0f64..max_step as f64, (lo - pad).min(0.0)..hi + pad)?;
    chart
        .configure_mesh()
        .x_desc("environment steps (action repeat counted)")
        .y_desc("evaluation return (mean action)")
        .light_line_style(TRANSPARENT)
        .bold_line_style(RGBColor(225, 225, 225))
        .x_label_formatter(&|x| match *x as u64 {
            0 => "0".to_string(),
            s if s % 1000 == 0 => format!("{}k", s / 1000),
            s => s.to_string(),
        })
        .y_label_formatter(&|y| format!("{y:.0}"))
        .draw()?;
    for (i, curve) in curves.iter().enumerate() {
        let (r, g, b) = COLORS[curve.color.unwrap_or(i) % COLORS.len()];
        let color = RGBColor(r, g, b).to_rgba();
        let band: Vec<(f64, f64)> = curve
            .points
            .iter()
            .map(|p| (p.step as f64, p.mean + p.std))
            .chain(
                curve
                    .points
                    .iter()
                    .rev()
                    .map(|p| (p.step as f64, p.mean - p.std)),
            )
            .collect();
        chart.draw_series(std::iter::once(Polygon::new(
            band,
            color.mix(0.15).filled(),
        )))?;
        let line: Vec<(f64, f64)> = curve
            .points
            .iter()
            .map(|p| (p.step as f64, p.mean))
            .collect();
        let series = chart.draw_series(LineSeries::new(line.clone(), color.stroke_width(2)))?;
        if let Some(name) = &curve.name {
            series.label(name.clone()).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
            });
        }
        chart.draw_series(line.into_iter().map(|p| Circle::new(p, 3, color.filled())))?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.3))
        .draw()?;
    Ok(())
}

/// Runs `cargo xtask plot`.
pub fn run(args: &PlotArgs) -> Result<()> {
    let out = match (&args.out, args.dirs.as_slice()) {
        (Some(out), _) => out.clone(),
        (None, [one]) => Path::new(one.split('=').next().unwrap_or(one)).join("learning_curve.svg"),
        (None, _) => bail!("--out FILE is needed with several directories"),
    };
    let mut curves = Vec::new();
    for dir in &args.dirs {
        curves.extend(curves_of(dir)?);
    }
    for curve in &curves {
        println!("{}", summary(curve, args.threshold));
    }
    draw(&curves, &args.title, &out)?;
    println!("{}", out.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("xtask-plot-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn a_results_directory_plots_each_seed_and_summarises_it() {
        let d = dir("seeds");
        for (seed, rows) in [
            (1, "0,10,1,5\n5000,300,20,5\n10000,720,15,5\n"),
            (2, "0,12,2,5\n5000,650,30,5\n10000,710,9,5\n"),
        ] {
            let s = d.join(format!("seed-{seed}"));
            std::fs::create_dir_all(&s).unwrap();
            std::fs::write(
                s.join("eval.csv"),
                format!("env_step,mean_return,std_return,episodes\n{rows}"),
            )
            .unwrap();
        }
        let curves = curves_of(&format!("{}=ours", d.display())).unwrap();
        assert_eq!(curves.len(), 2);
        assert_eq!(curves[0].name.as_deref(), Some("ours, seed-1"));
        assert_eq!(
            summary(&curves[0], Some(700.0)),
            "ours, seed-1: final 720.0 at 10000, best 720.0, first >= 700 at 10000"
        );
        assert_eq!(
            summary(&curves[1], Some(600.0)),
            "ours, seed-2: final 710.0 at 10000, best 710.0, first >= 600 at 5000"
        );
        let out = d.join("curve.svg");
        draw(&curves, "test", &out).unwrap();
        let svg = std::fs::read_to_string(&out).unwrap();
        assert!(
            svg.starts_with("<svg") && svg.contains("ours, seed-2"),
            "{}",
            &svg[..200.min(svg.len())]
        );
        let _ = std::fs::remove_dir_all(d);
    }

    #[test]
    fn bad_rows_name_the_file_and_line() {
        let d = dir("bad");
        std::fs::write(
            d.join("eval.csv"),
            "env_step,mean_return,std_return\n0,1,0\n10,x,0\n",
        )
        .unwrap();
        let err = format!("{:#}", curves_of(d.to_str().unwrap()).unwrap_err());
        assert!(
            err.contains("eval.csv line 3") && err.contains("mean_return"),
            "{err}"
        );
        std::fs::write(d.join("eval.csv"), "step,return\n").unwrap();
        let err = format!("{:#}", curves_of(d.to_str().unwrap()).unwrap_err());
        assert!(err.contains("no `env_step` column"), "{err}");
        let _ = std::fs::remove_dir_all(d);
    }
}
