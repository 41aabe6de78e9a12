//! Figures for a person, as PNG (plotters' bitmap backend, text through ab_glyph).
//!
//! * `readout.png`: like the paper's Figure 2, an n × n grid of panels (row = reader agent, column =
//!   target agent), test accuracy against the timestep, one line per feature set, chance (the share of
//!   the most frequent label) dashed.
//! * `sheldon.png`: the Sheldon table as a heatmap with the percentages written in.
//!
//! Text needs a TrueType font; DejaVu Sans is read at run time from the usual system folders (the
//! Debian package `fonts-dejavu-core`), so building needs no font or fontconfig development files.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::{FontStyle, FontTransform, register_font};

use crate::error::AnalysisError;
use crate::probes::Feature;
use crate::readout::{Readout, Split};
use crate::sheldon_table::SheldonTable;

const FONT_CANDIDATES: [&str; 3] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
];
/// A drawing area of a bitmap, in pixels.
type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;
/// A chart with two `f64` axes on a bitmap.
type Chart<'a, 'b> =
    ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

const FEATURE_COLORS: [RGBColor; 4] = [
    RGBColor(120, 120, 120),
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
];

/// Registers DejaVu Sans as plotters' "sans-serif" once per process.
fn ensure_font() -> Result<(), String> {
    static FONT: OnceLock<Result<(), String>> = OnceLock::new();
    FONT.get_or_init(|| {
        let path = FONT_CANDIDATES
            .iter()
            .find(|p| Path::new(p).is_file())
            .ok_or_else(|| {
                format!(
                    "no DejaVu Sans font found (looked in {}); install fonts-dejavu-core",
                    FONT_CANDIDATES.join(", ")
                )
            })?;
        let bytes = std::fs::read(path).map_err(|e| format!("{path}: {e}"))?;
        // plotters keeps fonts for the whole process; leaking the one file read is intended.
        let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
        register_font("sans-serif", FontStyle::Normal, bytes)
            .map_err(|_| format!("{path}: not a usable font"))
    })
    .clone()
}

fn figure_error(path: &Path) -> impl Fn(String) -> AnalysisError + '_ {
    move |problem| AnalysisError::Figure {
        path: path.to_owned(),
        problem,
    }
}

fn draw_err<E: std::fmt::Debug>(e: E) -> String {
    format!("{e:?}")
}

/// Draws the readout grid into `path`.
pub fn readout_figure(readout: &Readout, path: &Path) -> Result<(), AnalysisError> {
    ensure_font().map_err(figure_error(path))?;
    draw_readout(readout, path).map_err(figure_error(path))
}

fn draw_readout(readout: &Readout, path: &Path) -> Result<(), String> {
    let n = readout.agents;
    let panel = 360u32;
    let root = BitMapBackend::new(path, (panel * n as u32 + 40, panel * n as u32 + 110))
        .into_drawing_area();
    root.fill(&WHITE).map_err(draw_err)?;
    let root = root
        .titled(
            "Reading the target's final landmark: test accuracy per timestep",
            ("sans-serif", 26),
        )
        .map_err(draw_err)?;
    let (body, legend) = root.split_vertically(panel * n as u32 + 30);
    let panels = body.margin(0, 0, 10, 30).split_evenly((n, n));
    let last = readout.steps.saturating_sub(1) as f64;
    for (k, area) in panels.iter().enumerate() {
        draw_readout_panel(readout, k / n, k % n, last, area)?;
    }
    draw_readout_legend(&legend)?;
    root.present().map_err(draw_err)
}

/// Panel (`i`, `j`) of the readout grid into `area`: agent `i` reading agent `j`'s target, test
/// accuracy against the timestep (0 to `last`) for each feature set, and chance dashed.
fn draw_readout_panel(
    readout: &Readout,
    i: usize,
    j: usize,
    last: f64,
    area: &Area<'_>,
) -> Result<(), String> {
    let relation = if i == j { "own" } else { "other" };
    let mut chart = ChartBuilder::on(area)
        .caption(
            format!("agent {} reads agent {} ({relation})", i + 1, j + 1),
            ("sans-serif", 18),
        )
        .margin(8)
        .x_label_area_size(34)
        .y_label_area_size(44)
        .build_cartesian_2d(0.0..last.max(1.0), 0.0..1.0)
        .map_err(draw_err)?;
    chart
        .configure_mesh()
        .x_desc("timestep")
        .y_desc("test accuracy")
        .x_label_formatter(&|x| format!("{x:.0}"))
        .label_style(("sans-serif", 13))
        .axis_desc_style(("sans-serif", 14))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(draw_err)?;
    for (f, color) in Feature::ALL.iter().zip(FEATURE_COLORS) {
        let points: Vec<(f64, f64)> = (0..readout.steps)
            .map(|t| (t as f64, readout.get(i, j, t, *f, Split::Test)))
            .filter(|(_, a)| a.is_finite())
            .collect();
        chart
            .draw_series(LineSeries::new(points, color.stroke_width(2)))
            .map_err(draw_err)?;
    }
    draw_chance_dashes(&mut chart, readout.chance[j], readout.steps, last)
}

/// The chance level `chance` (if finite) as a dashed line over the `steps` timesteps of `chart`, one
/// dash every other step, cut at `last`.
fn draw_chance_dashes(
    chart: &mut Chart<'_, '_>,
    chance: f64,
    steps: usize,
    last: f64,
) -> Result<(), String> {
    if chance.is_finite() {
        let dashes = (0..steps.max(2) - 1).step_by(2).map(|t| {
            PathElement::new(
                vec![(t as f64, chance), ((t as f64 + 1.0).min(last), chance)],
                BLACK.stroke_width(1),
            )
        });
        chart.draw_series(dashes).map_err(draw_err)?;
    }
    Ok(())
}

/// The readout grid's legend into `legend`: one swatch per feature set, and chance.
fn draw_readout_legend(legend: &Area<'_>) -> Result<(), String> {
    let items: Vec<(String, RGBColor)> = Feature::ALL
        .iter()
        .zip(FEATURE_COLORS)
        .map(|(f, c)| (f.name().to_owned(), c))
        .chain(std::iter::once((
            "chance (majority label)".to_owned(),
            BLACK,
        )))
        .collect();
    let mut x = 60i32;
    for (label, color) in items {
        legend
            .draw(&PathElement::new(
                vec![(x, 30), (x + 40, 30)],
                color.stroke_width(3),
            ))
            .map_err(draw_err)?;
        legend
            .draw(&Text::new(label.clone(), (x + 48, 20), ("sans-serif", 18)))
            .map_err(draw_err)?;
        x += 60 + 11 * label.len() as i32;
    }
    Ok(())
}

/// Draws the Sheldon table as a heatmap into `path`.
pub fn sheldon_figure(table: &SheldonTable, path: &Path) -> Result<(), AnalysisError> {
    ensure_font().map_err(figure_error(path))?;
    draw_sheldon(table, path).map_err(figure_error(path))
}

fn draw_sheldon(table: &SheldonTable, path: &Path) -> Result<(), String> {
    let n = table.covered.len();
    let cell = 120i32;
    let (left, top) = (150i32, 110i32);
    let size = (
        left as u32 + cell as u32 * n as u32 + 40,
        top as u32 + cell as u32 * n as u32 + 60,
    );
    let root = BitMapBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(draw_err)?;
    let title = format!(
        "With two Sheldons: % of {} episodes fully covered",
        table.episodes
    );
    root.draw(&Text::new(title, (20, 15), ("sans-serif", 22)))
        .map_err(draw_err)?;
    root.draw(&Text::new(
        "free landmark (the one no Sheldon targets)",
        (left, 55),
        ("sans-serif", 17),
    ))
    .map_err(draw_err)?;
    for (i, row) in table.covered.iter().enumerate() {
        let y = top + cell * i as i32;
        root.draw(&Text::new(
            format!("trained agent {}", i + 1),
            (15, y + cell / 2 - 9),
            ("sans-serif", 17),
        ))
        .map_err(draw_err)?;
        for (f, &v) in row.iter().enumerate() {
            let x = left + cell * f as i32;
            if i == 0 {
                root.draw(&Text::new(
                    format!("L{}", f + 1),
                    (x + cell / 2 - 10, top - 28),
                    ("sans-serif", 18),
                ))
                .map_err(draw_err)?;
            }
            // white (0 %) to dark blue (100 %)
            let shade = |white: f64, full: f64| (white + (full - white) * v.clamp(0.0, 1.0)) as u8;
            let fill = RGBColor(shade(255.0, 8.0), shade(255.0, 48.0), shade(255.0, 107.0));
            root.draw(&Rectangle::new(
                [(x, y), (x + cell - 2, y + cell - 2)],
                fill.filled(),
            ))
            .map_err(draw_err)?;
            let text_color = if v > 0.5 { WHITE } else { BLACK };
            let label = format!("{:.0}%", 100.0 * v);
            let style = TextStyle::from(("sans-serif", 26).into_font()).color(&text_color);
            root.draw(&Text::new(
                label,
                (x + cell / 2 - 24, y + cell / 2 - 14),
                style,
            ))
            .map_err(draw_err)?;
        }
    }
    root.present().map_err(draw_err)
}

/// Draws a cross-play matrix as a heatmap into `path`: `matrix[a][b]` (a fraction) for row run `a`
/// and column run `b`, labelled by `labels`; lines separate consecutive runs of different `groups`
/// (their schemes). The picture is drawn into a temporary file beside `path` and renamed over it.
pub fn crossplay_figure(
    labels: &[String],
    groups: &[&str],
    matrix: &[Vec<f64>],
    episodes: u64,
    path: &Path,
) -> Result<(), AnalysisError> {
    ensure_font().map_err(figure_error(path))?;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = path.with_file_name(format!(".tmp-{}-{name}", std::process::id()));
    let drawn = draw_crossplay(labels, groups, matrix, episodes, &tmp).map_err(figure_error(path));
    let renamed = drawn.and_then(|()| {
        std::fs::rename(&tmp, path).map_err(|source| AnalysisError::Io {
            path: path.to_owned(),
            source,
        })
    });
    if renamed.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    renamed
}

fn draw_crossplay(
    labels: &[String],
    groups: &[&str],
    matrix: &[Vec<f64>],
    episodes: u64,
    path: &Path,
) -> Result<(), String> {
    let layout = CrossplayLayout::new(labels, matrix.len());
    let root = BitMapBackend::new(path, layout.size()).into_drawing_area();
    root.fill(&WHITE).map_err(draw_err)?;
    draw_crossplay_titles(&root, episodes)?;
    let label_font = ("sans-serif", 13).into_font();
    for (a, row) in matrix.iter().enumerate() {
        draw_crossplay_labels(&root, &layout, a, &labels[a], &label_font)?;
        for (b, &v) in row.iter().enumerate() {
            draw_crossplay_cell(&root, &layout, a, b, v)?;
        }
    }
    draw_scheme_boundaries(&root, &layout, groups)?;
    root.present().map_err(draw_err)
}

/// Where the cross-play heatmap's parts go, in pixels.
#[derive(Debug, Clone, Copy)]
struct CrossplayLayout {
    /// Runs: rows and columns of the matrix.
    n: usize,
    /// The side of a cell.
    cell: i32,
    /// The x of the first column (room for the row labels).
    left: i32,
    /// The y of the first row (room for the titles and the column labels).
    top: i32,
    /// The font size of the values written in the cells.
    value_size: i32,
}

impl CrossplayLayout {
    /// The layout of `n` runs labelled by `labels`: large cells for up to 6 runs, margins for the
    /// longest label (up to 40 characters).
    fn new(labels: &[String], n: usize) -> Self {
        let cell = if n <= 6 { 90i32 } else { 44 };
        let longest = labels.iter().map(|l| l.chars().count()).max().unwrap_or(0) as i32;
        let margin = 20 + 8 * longest.min(40);
        let (left, top) = (margin, 70 + margin);
        let value_size = if cell >= 80 { 22 } else { 13 };
        Self {
            n,
            cell,
            left,
            top,
            value_size,
        }
    }

    /// The picture's width and height.
    fn size(&self) -> (u32, u32) {
        (
            (self.left + self.cell * self.n as i32 + 30) as u32,
            (self.top + self.cell * self.n as i32 + 30) as u32,
        )
    }
}

/// The cross-play heatmap's title (with the `episodes` per cell) and the line that explains rows and
/// columns.
fn draw_crossplay_titles(root: &Area<'_>, episodes: u64) -> Result<(), String> {
    let title = format!(
        "Cross-play: % of {episodes} episodes fully covered (row agent with the column's partners)"
    );
    root.draw(&Text::new(title, (15, 12), ("sans-serif", 18)))
        .map_err(draw_err)?;
    root.draw(&Text::new(
        "rows: the run of the one agent (mean over its slots); columns: the run of the two others; diagonal: self-play",
        (15, 38),
        ("sans-serif", 13),
    ))
    .map_err(draw_err)?;
    Ok(())
}

/// Run `a`'s `label` in `font`, left of its row and (rotated) above its column.
fn draw_crossplay_labels(
    root: &Area<'_>,
    layout: &CrossplayLayout,
    a: usize,
    label: &str,
    font: &FontDesc<'_>,
) -> Result<(), String> {
    let CrossplayLayout {
        cell, left, top, ..
    } = *layout;
    let y = top + cell * a as i32;
    root.draw(&Text::new(
        label.to_owned(),
        (10, y + cell / 2 - 7),
        font.clone(),
    ))
    .map_err(draw_err)?;
    root.draw(&Text::new(
        label.to_owned(),
        (left + cell * a as i32 + cell / 2 - 7, top - 8),
        font.clone().transform(FontTransform::Rotate270),
    ))
    .map_err(draw_err)?;
    Ok(())
}

/// The cell of row `a` and column `b`: shaded by the fraction `v` (white to dark blue), outlined in
/// red on the diagonal, with the percentage written in.
fn draw_crossplay_cell(
    root: &Area<'_>,
    layout: &CrossplayLayout,
    a: usize,
    b: usize,
    v: f64,
) -> Result<(), String> {
    let CrossplayLayout {
        cell,
        left,
        top,
        value_size,
        ..
    } = *layout;
    let y = top + cell * a as i32;
    let x = left + cell * b as i32;
    let shade = |white: f64, full: f64| (white + (full - white) * v.clamp(0.0, 1.0)) as u8;
    let fill = RGBColor(shade(255.0, 8.0), shade(255.0, 48.0), shade(255.0, 107.0));
    root.draw(&Rectangle::new(
        [(x, y), (x + cell - 1, y + cell - 1)],
        fill.filled(),
    ))
    .map_err(draw_err)?;
    if a == b {
        root.draw(&Rectangle::new(
            [(x, y), (x + cell - 1, y + cell - 1)],
            RGBColor(214, 39, 40).stroke_width(2),
        ))
        .map_err(draw_err)?;
    }
    let text_color = if v > 0.5 { WHITE } else { BLACK };
    let style = TextStyle::from(("sans-serif", value_size).into_font()).color(&text_color);
    let label = format!("{:.0}", 100.0 * v);
    let width = value_size * label.len() as i32 / 2;
    root.draw(&Text::new(
        label,
        (x + cell / 2 - width / 2, y + cell / 2 - value_size / 2),
        style,
    ))
    .map_err(draw_err)?;
    Ok(())
}

/// Scheme boundaries: a line before every run whose group (in `groups`) differs from the previous
/// one, across the rows and across the columns.
fn draw_scheme_boundaries(
    root: &Area<'_>,
    layout: &CrossplayLayout,
    groups: &[&str],
) -> Result<(), String> {
    let CrossplayLayout {
        n, cell, left, top, ..
    } = *layout;
    let end = cell * n as i32;
    for k in 1..n {
        if groups.get(k) != groups.get(k - 1) {
            let at = cell * k as i32;
            let line = BLACK.stroke_width(3);
            root.draw(&PathElement::new(
                vec![(left + at, top), (left + at, top + end)],
                line,
            ))
            .map_err(draw_err)?;
            root.draw(&PathElement::new(
                vec![(left, top + at), (left + end, top + at)],
                line,
            ))
            .map_err(draw_err)?;
        }
    }
    Ok(())
}

/// One bar of [`bar_chart`]: a mean and the half-length of its error bar (a standard deviation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bar {
    /// The bar's height.
    pub mean: f64,
    /// Half the error bar's length (a standard deviation, same units as `mean`).
    pub std: f64,
}

/// One group of bars of [`bar_chart`]: a label (drawn under the axis) and one bar per series.
#[derive(Debug, Clone, PartialEq)]
pub struct BarGroup {
    /// The group's label, drawn under the axis.
    pub label: String,
    /// One bar per series, in the legend's order.
    pub bars: Vec<Bar>,
}

/// A grouped bar chart with error bars (the paper's Figure 3): one group per scheme, one bar per
/// series, values in [0, 1]. Series come in pairs: series 2k is drawn solid in colour k and series
/// 2k + 1 in a light shade of the same colour with an outline (ours beside the paper's). Group labels
/// sit under the x axis and the legend under the chart, so neither covers a bar.
pub fn bar_chart(
    title: &str,
    series: &[&str],
    groups: &[BarGroup],
    path: &Path,
) -> Result<(), AnalysisError> {
    bar_chart_with(
        title,
        "fraction of episodes fully covered",
        series,
        groups,
        path,
    )
}

/// [`bar_chart`] with another y-axis description (values still in [0, 1]).
pub fn bar_chart_with(
    title: &str,
    y_desc: &str,
    series: &[&str],
    groups: &[BarGroup],
    path: &Path,
) -> Result<(), AnalysisError> {
    ensure_font().map_err(figure_error(path))?;
    draw_bars(title, y_desc, series, groups, path).map_err(figure_error(path))
}

/// The fill and outline of series `k` (see [`bar_chart`]).
fn bar_style(k: usize) -> (ShapeStyle, RGBColor) {
    let color = FEATURE_COLORS[(k / 2 + 1) % FEATURE_COLORS.len()];
    if k.is_multiple_of(2) {
        (color.filled(), color)
    } else {
        // a solid light shade (not transparency, so the grid does not show through)
        let light = |c: u8| c + ((255 - c) as f64 * 0.65) as u8;
        let RGBColor(r, g, b) = color;
        (RGBColor(light(r), light(g), light(b)).filled(), color)
    }
}

fn draw_bars(
    title: &str,
    y_desc: &str,
    series: &[&str],
    groups: &[BarGroup],
    path: &Path,
) -> Result<(), String> {
    let legend_rows = series.len().div_ceil(2) as u32;
    let height = 560 + 28 * legend_rows;
    let root = BitMapBackend::new(path, ((230 * groups.len() as u32 + 160).max(820), height))
        .into_drawing_area();
    root.fill(&WHITE).map_err(draw_err)?;
    let (plot, legend) = root.split_vertically(height - 28 * legend_rows - 10);
    let n_series = series.len().max(1);
    let mut chart = ChartBuilder::on(&plot)
        .caption(title, ("sans-serif", 24))
        .margin(20)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(0f64..groups.len() as f64, 0f64..1f64)
        .map_err(draw_err)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(0)
        .y_desc(y_desc)
        .label_style(("sans-serif", 16))
        .draw()
        .map_err(draw_err)?;
    let width = 0.8 / n_series as f64;
    for (g, group) in groups.iter().enumerate() {
        draw_bar_group(&mut chart, &plot, g, group, width)?;
    }
    draw_bar_legend(&legend, series)?;
    root.present().map_err(draw_err)
}

/// Group `g` of the bar chart: its bars (each `width` wide, in the colours of their series) with
/// their error bars, and its label under the axis of `plot`.
fn draw_bar_group(
    chart: &mut Chart<'_, '_>,
    plot: &Area<'_>,
    g: usize,
    group: &BarGroup,
    width: f64,
) -> Result<(), String> {
    for (k, bar) in group.bars.iter().enumerate() {
        let x0 = g as f64 + 0.1 + width * k as f64;
        let (fill, outline) = bar_style(k);
        chart
            .draw_series([
                Rectangle::new([(x0, 0.0), (x0 + width * 0.9, bar.mean)], fill),
                Rectangle::new(
                    [(x0, 0.0), (x0 + width * 0.9, bar.mean)],
                    outline.stroke_width(1),
                ),
            ])
            .map_err(draw_err)?;
        let xc = x0 + width * 0.45;
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![
                    (xc, (bar.mean - bar.std).max(0.0)),
                    (xc, (bar.mean + bar.std).min(1.0)),
                ],
                BLACK.stroke_width(2),
            )))
            .map_err(draw_err)?;
    }
    // the label under the axis, centred on the group (pixel coordinates of the plot area)
    let (px, py) = chart.backend_coord(&(g as f64 + 0.5, 0.0));
    let style = ("sans-serif", 18)
        .into_font()
        .into_text_style(plot)
        .pos(Pos::new(HPos::Center, VPos::Top));
    plot.draw(&Text::new(group.label.clone(), (px, py + 8), style))
        .map_err(draw_err)?;
    Ok(())
}

/// The bar chart's legend into `legend`: a swatch and the name of each of `series`, two (ours, the
/// paper's) per row.
fn draw_bar_legend(legend: &Area<'_>, series: &[&str]) -> Result<(), String> {
    for (k, name) in series.iter().enumerate() {
        let (fill, outline) = bar_style(k);
        let x = 90 + (k % 2) as i32 * 330;
        let y = 6 + (k / 2) as i32 * 28;
        legend
            .draw(&Rectangle::new([(x, y), (x + 22, y + 16)], fill))
            .map_err(draw_err)?;
        legend
            .draw(&Rectangle::new(
                [(x, y), (x + 22, y + 16)],
                outline.stroke_width(1),
            ))
            .map_err(draw_err)?;
        legend
            .draw(&Text::new(
                name.to_string(),
                (x + 30, y),
                ("sans-serif", 16).into_font(),
            ))
            .map_err(draw_err)?;
    }
    Ok(())
}

/// One line of [`line_chart`]: a name and its (x, y) points.
#[derive(Debug, Clone, PartialEq)]
pub struct Line {
    /// The legend entry.
    pub name: String,
    /// The points, in drawing order.
    pub points: Vec<(f64, f64)>,
}

/// A line chart (learning curves): lines over a shared x axis.
pub fn line_chart(
    title: &str,
    x_desc: &str,
    y_desc: &str,
    lines: &[Line],
    path: &Path,
) -> Result<(), AnalysisError> {
    ensure_font().map_err(figure_error(path))?;
    draw_lines(title, x_desc, y_desc, lines, path).map_err(figure_error(path))
}

fn draw_lines(
    title: &str,
    x_desc: &str,
    y_desc: &str,
    lines: &[Line],
    path: &Path,
) -> Result<(), String> {
    let points = || lines.iter().flat_map(|l| l.points.iter());
    let x_max = points().map(|p| p.0).fold(1.0, f64::max);
    let y_min = points()
        .map(|p| p.1)
        .filter(|y| y.is_finite())
        .fold(f64::INFINITY, f64::min)
        .min(0.0);
    let y_max = points()
        .map(|p| p.1)
        .filter(|y| y.is_finite())
        .fold(f64::NEG_INFINITY, f64::max)
        .max(y_min + 1e-9);
    let root = BitMapBackend::new(path, (900, 520)).into_drawing_area();
    root.fill(&WHITE).map_err(draw_err)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 24))
        .margin(20)
        .x_label_area_size(50)
        .y_label_area_size(70)
        .build_cartesian_2d(0f64..x_max, y_min..y_max * 1.05)
        .map_err(draw_err)?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .x_label_formatter(&|x| format!("{x:.0}"))
        .label_style(("sans-serif", 16))
        .draw()
        .map_err(draw_err)?;
    let palette = [
        RGBColor(31, 119, 180),
        RGBColor(214, 39, 40),
        RGBColor(44, 160, 44),
        RGBColor(148, 103, 189),
        RGBColor(255, 127, 14),
        RGBColor(140, 86, 75),
        RGBColor(120, 120, 120),
    ];
    for (i, line) in lines.iter().enumerate() {
        let color = palette[i % palette.len()];
        chart
            .draw_series(LineSeries::new(
                line.points.iter().copied(),
                color.stroke_width(2),
            ))
            .map_err(draw_err)?
            .label(line.name.clone())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(3))
            });
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .label_font(("sans-serif", 16))
        .position(SeriesLabelPosition::LowerRight)
        .draw()
        .map_err(draw_err)?;
    root.present().map_err(draw_err)
}

/// One point of the readout over training: mean test accuracy for others' targets.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrainingReadoutPoint {
    /// Training episodes of the checkpoint the readout was fitted on.
    pub episodes: u64,
    /// The feature set read out.
    pub feature: Feature,
    /// The step t within the episode.
    pub t: usize,
    /// Mean test accuracy over reader ≠ target pairs.
    pub accuracy: f64,
    /// Mean chance level over those pairs' targets.
    pub chance: f64,
}

/// Reads readout.csv (written by `evaluator::training_recorder`) into the mean over reader ≠ target
/// pairs per (episodes, feature, t), sorted by episodes.
pub fn training_readout_points(csv: &Path) -> Result<Vec<TrainingReadoutPoint>, AnalysisError> {
    let text = std::fs::read_to_string(csv).map_err(|source| AnalysisError::Io {
        path: csv.to_owned(),
        source,
    })?;
    let bad = |line: usize, problem: &str| AnalysisError::BadProbes {
        path: csv.to_owned(),
        problem: format!("line {line}: {problem}"),
    };
    let mut sums: std::collections::BTreeMap<(u64, usize, usize), (f64, f64, f64)> =
        std::collections::BTreeMap::new();
    for (n, line) in text.lines().enumerate().skip(1) {
        if line.trim().is_empty() {
            continue;
        }
        let cols: Vec<&str> = line.split(',').collect();
        if cols.len() != 9 {
            return Err(bad(n + 1, "expected 9 columns"));
        }
        let num = |k: usize| -> Result<f64, AnalysisError> {
            cols[k]
                .parse::<f64>()
                .map_err(|_| bad(n + 1, &format!("column {} is not a number", k + 1)))
        };
        let (episodes, reader, target, t) = (num(0)? as u64, num(1)?, num(2)?, num(4)? as usize);
        if reader == target {
            continue;
        }
        let Some(fi) = Feature::ALL.iter().position(|f| f.name() == cols[3]) else {
            return Err(bad(n + 1, &format!("unknown feature {:?}", cols[3])));
        };
        let e = sums.entry((episodes, fi, t)).or_insert((0.0, 0.0, 0.0));
        e.0 += num(5)?;
        e.1 += num(7)?;
        e.2 += 1.0;
    }
    Ok(sums
        .into_iter()
        .map(
            |((episodes, fi, t), (acc, chance, count))| TrainingReadoutPoint {
                episodes,
                feature: Feature::ALL[fi],
                t,
                accuracy: acc / count,
                chance: chance / count,
            },
        )
        .collect())
}

/// `readout-training.png`: test accuracy of the readout of others' final landmarks from obs, h1 and h2
/// at the first and the last step, against training episodes (from readout.csv), with chance.
pub fn readout_training_figure(csv: &Path, path: &Path) -> Result<(), AnalysisError> {
    let points = training_readout_points(csv)?;
    let last = points.iter().map(|p| p.t).max().unwrap_or(0);
    let mut lines = Vec::new();
    for f in [Feature::H1, Feature::H2, Feature::Obs] {
        for t in [0, last] {
            lines.push(Line {
                name: format!("{} t={t}", f.name()),
                points: points
                    .iter()
                    .filter(|p| p.feature == f && p.t == t)
                    .map(|p| (p.episodes as f64, p.accuracy))
                    .collect(),
            });
        }
    }
    lines.push(Line {
        name: "chance".into(),
        points: points
            .iter()
            .filter(|p| p.feature == Feature::Obs && p.t == 0)
            .map(|p| (p.episodes as f64, p.chance))
            .collect(),
    });
    line_chart(
        "Reading the others' final landmark over training",
        "training episodes",
        "test accuracy (others' targets)",
        &lines,
        path,
    )
}

/// `DIR/figures/NAME`, creating the folder.
pub fn figure_path(dir: &Path, name: &str) -> Result<PathBuf, AnalysisError> {
    let figures = dir.join("figures");
    std::fs::create_dir_all(&figures).map_err(|source| AnalysisError::Io {
        path: figures.clone(),
        source,
    })?;
    Ok(figures.join(name))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_crossplay_heatmap_is_written_in_place_of_a_temporary_file() {
        if ensure_font().is_err() {
            eprintln!("skipped: no DejaVu font");
            return;
        }
        let dir = std::env::temp_dir().join(format!("intentions-crossplay-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("crossplay.png");
        let labels: Vec<String> = ["vanilla-1", "vanilla-2", "shared-1"]
            .map(String::from)
            .to_vec();
        let matrix = vec![
            vec![0.6, 0.1, 0.2],
            vec![0.05, 0.7, 0.3],
            vec![0.2, 0.3, 0.25],
        ];
        let groups = ["vanilla", "vanilla", "shared"];
        crossplay_figure(&labels, &groups, &matrix, 4000, &path).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        assert_eq!(&bytes[1..4], b"PNG");
        let names: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, vec![std::ffi::OsString::from("crossplay.png")]);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn both_figures_are_written_as_png_files() {
        if ensure_font().is_err() {
            eprintln!("skipped: no DejaVu font");
            return;
        }
        let dir = std::env::temp_dir().join(format!("intentions-figures-{}", std::process::id()));
        let steps = 25;
        let accuracy: Vec<f64> = (0..3 * 3 * steps * 4 * 2)
            .map(|k| 0.3 + 0.6 * ((k / 8) % steps) as f64 / 24.0)
            .collect();
        let readout = Readout {
            agents: 3,
            steps,
            accuracy,
            epochs: vec![200; 3 * 3 * steps * 4],
            selected_episodes: vec![100; 3],
            chance: vec![0.4, 0.35, 0.5],
            seconds: 0.0,
        };
        let path = figure_path(&dir, "readout.png").unwrap();
        readout_figure(&readout, &path).unwrap();
        let table = SheldonTable {
            episodes: 40,
            covered: vec![
                vec![0.65, 0.42, 0.03],
                vec![0.28, 0.75, 0.02],
                vec![0.05, 0.02, 0.78],
            ],
        };
        let sheldon = figure_path(&dir, "sheldon.png").unwrap();
        sheldon_figure(&table, &sheldon).unwrap();
        for p in [&path, &sheldon] {
            let bytes = std::fs::read(p).unwrap();
            assert_eq!(&bytes[1..4], b"PNG", "{}", p.display());
        }
        if std::env::var_os("INTENTIONS_KEEP_FIGURES").is_none() {
            let _ = std::fs::remove_dir_all(&dir);
        } else {
            eprintln!("figures kept in {}", dir.display());
        }
    }
}
