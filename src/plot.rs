//! PNG line plots for the robot-control report.
//!
//! [`write_panels`] draws 1..=4 [`Panel`]s stacked vertically in one PNG, with a figure title
//! on top, a caption, axis labels, grid lines and a legend per panel.
//!
//! Input data is handled defensively, so bad data never causes a panic:
//! * non-finite points (NaN / ±inf in `x` or `y`) are skipped, and the line is broken there;
//! * with `log_y`, non-positive `y` values are skipped as well;
//! * an empty (or fully invalid) series still gets a legend entry, marked "(no data)";
//! * a constant series (all values equal) still gets a valid, padded axis range;
//! * series longer than [`MAX_POINTS_PER_SERIES`] are reduced to per-bucket min/max, which
//!   keeps peaks visible while 5 000-sample traces still render quickly.
//!
//! Text uses the bundled DejaVu Sans font (`assets/DejaVuSans.ttf`), registered once with
//! plotters' `ab_glyph` text backend under the family name `"sans-serif"`, so no system
//! fonts are needed.

use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::chart::SeriesAnno;
use plotters::coord::ranged1d::{AsRangedCoord, ValueFormatter};
use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::{register_font, FontStyle};

/// One line on a panel.
#[derive(Clone, Debug)]
pub struct Series {
    /// Legend text; an empty label leaves the series out of the legend.
    pub label: String,
    pub x: Vec<f64>,
    /// Must have the same length as `x`.
    pub y: Vec<f64>,
    /// Draw as a dashed line (e.g. references / set-points).
    pub dashed: bool,
}

/// One chart (axes + series) of a figure.
#[derive(Clone, Debug)]
pub struct Panel {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
    /// Logarithmic y axis; non-positive y values are skipped.
    pub log_y: bool,
}

/// Why a figure could not be written. Every variant names the output path.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    #[error("plot {}: need 1..={MAX_PANELS} panels, got {count}", path.display())]
    PanelCount { path: PathBuf, count: usize },

    #[error(
        "plot {}: invalid size {width_px}x{height_per_panel_px} px per panel \
         (need width {MIN_WIDTH_PX}..={MAX_SIDE_PX}, panel height \
         {MIN_PANEL_HEIGHT_PX}..={MAX_SIDE_PX}, total height <= {MAX_SIDE_PX})",
        path.display()
    )]
    Size {
        path: PathBuf,
        width_px: u32,
        height_per_panel_px: u32,
    },

    #[error(
        "plot {}: panel {panel} series {series} ({label:?}) has {x_len} x values but {y_len} y values",
        path.display()
    )]
    SeriesLength {
        path: PathBuf,
        panel: usize,
        series: usize,
        label: String,
        x_len: usize,
        y_len: usize,
    },

    #[error("plot {}: could not load the embedded font", path.display())]
    Font { path: PathBuf },

    #[error("plot {}: drawing failed: {message}", path.display())]
    Draw { path: PathBuf, message: String },

    #[error("plot {}: could not write the PNG file: {message}", path.display())]
    Write { path: PathBuf, message: String },
}

/// Maximum number of panels in one figure.
pub const MAX_PANELS: usize = 4;
/// Series with more (valid) points than this are down-sampled before drawing.
pub const MAX_POINTS_PER_SERIES: usize = 2000;
/// Smallest accepted figure width in pixels.
pub const MIN_WIDTH_PX: u32 = 200;
/// Smallest accepted panel height in pixels.
pub const MIN_PANEL_HEIGHT_PX: u32 = 120;
/// Largest accepted figure width / total height in pixels.
pub const MAX_SIDE_PX: u32 = 8_192;

const FONT_FAMILY: &str = "sans-serif";
const FONT_BYTES: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
const TITLE_HEIGHT_PX: u32 = 44;

/// Series colours, cycled by series index.
const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 90, 200),   // blue
    RGBColor(214, 39, 40),   // red
    RGBColor(44, 160, 44),   // green
    RGBColor(0, 0, 0),       // black
    RGBColor(255, 127, 14),  // orange
    RGBColor(148, 103, 189), // purple
    RGBColor(23, 190, 207),  // cyan
    RGBColor(140, 86, 75),   // brown
];

/// Register the bundled font once; later calls return the cached outcome.
fn ensure_font() -> bool {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    *REGISTERED.get_or_init(|| register_font(FONT_FAMILY, FontStyle::Normal, FONT_BYTES).is_ok())
}

/// Write one PNG with `panels` (1..=4) stacked vertically under a figure title.
///
/// The image is `width_px` wide and `height_per_panel_px * panels.len()` tall, plus a title
/// strip of 44 px when `title` is non-empty. The file is first rendered to a hidden temporary
/// file in the same directory and then renamed over `path`, so a failed call never leaves a
/// half-written figure behind. The output is always PNG, whatever the extension of `path`.
pub fn write_panels(
    path: &Path,
    title: &str,
    panels: &[Panel],
    width_px: u32,
    height_per_panel_px: u32,
) -> Result<(), PlotError> {
    let err_path = || path.to_path_buf();

    if panels.is_empty() || panels.len() > MAX_PANELS {
        return Err(PlotError::PanelCount {
            path: err_path(),
            count: panels.len(),
        });
    }
    let title_h = if title.trim().is_empty() { 0 } else { TITLE_HEIGHT_PX };
    let total_h = u64::from(height_per_panel_px) * panels.len() as u64 + u64::from(title_h);
    if !(MIN_WIDTH_PX..=MAX_SIDE_PX).contains(&width_px)
        || !(MIN_PANEL_HEIGHT_PX..=MAX_SIDE_PX).contains(&height_per_panel_px)
        || total_h > u64::from(MAX_SIDE_PX)
    {
        return Err(PlotError::Size {
            path: err_path(),
            width_px,
            height_per_panel_px,
        });
    }
    // Bounded by MAX_SIDE_PX above.
    let total_h = total_h as u32;

    for (pi, panel) in panels.iter().enumerate() {
        for (si, s) in panel.series.iter().enumerate() {
            if s.x.len() != s.y.len() {
                return Err(PlotError::SeriesLength {
                    path: err_path(),
                    panel: pi,
                    series: si,
                    label: s.label.clone(),
                    x_len: s.x.len(),
                    y_len: s.y.len(),
                });
            }
        }
    }

    if !ensure_font() {
        return Err(PlotError::Font { path: err_path() });
    }

    let prepared: Vec<PreparedPanel> = panels.iter().map(PreparedPanel::new).collect();

    let tmp = temp_sibling(path);
    let result = render(&tmp, title, title_h, &prepared, (width_px, total_h));
    match result {
        Ok(()) => std::fs::rename(&tmp, path).map_err(|e| {
            let _ = std::fs::remove_file(&tmp);
            PlotError::Write {
                path: err_path(),
                message: e.to_string(),
            }
        }),
        Err(e) => {
            // The backend is dropped inside `render`, so nothing writes `tmp` any more.
            let _ = std::fs::remove_file(&tmp);
            Err(match e {
                RenderError::Draw(message) => PlotError::Draw {
                    path: err_path(),
                    message,
                },
                RenderError::Write(message) => PlotError::Write {
                    path: err_path(),
                    message,
                },
            })
        }
    }
}

/// `dir/.name.<pid>-<n>.tmp.png` next to `path` (the `.png` ending selects the encoder).
fn temp_sibling(path: &Path) -> PathBuf {
    use std::sync::atomic::{AtomicU64, Ordering};
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let name = path
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "plot".to_owned());
    path.with_file_name(format!(".{name}.{}-{n}.tmp.png", std::process::id()))
}

enum RenderError {
    Draw(String),
    Write(String),
}

fn draw_err<E: std::fmt::Display>(e: E) -> RenderError {
    RenderError::Draw(e.to_string())
}

fn render(
    file: &Path,
    title: &str,
    title_h: u32,
    panels: &[PreparedPanel],
    size: (u32, u32),
) -> Result<(), RenderError> {
    let root = BitMapBackend::new(file, size).into_drawing_area();
    root.fill(&WHITE).map_err(draw_err)?;

    let body = if title_h > 0 {
        let (head, body) = root.split_vertically(title_h);
        let style = TextStyle::from((FONT_FAMILY, 24).into_font())
            .color(&BLACK)
            .pos(Pos::new(HPos::Center, VPos::Center));
        let (w, h) = head.dim_in_pixel();
        head.draw_text(title, &style, ((w / 2) as i32, (h / 2) as i32))
            .map_err(draw_err)?;
        body
    } else {
        root.clone()
    };

    let areas = body.split_evenly((panels.len(), 1));
    for (area, panel) in areas.iter().zip(panels) {
        let x = panel.x_range.clone();
        if panel.log_y {
            let fmt = |v: &f64| fmt_log_tick(*v);
            draw_panel(area, panel, x, panel.y_range.clone().log_scale(), Some(&fmt))?;
        } else {
            draw_panel(area, panel, x, panel.y_range.clone(), None)?;
        }
    }

    root.present().map_err(|e| RenderError::Write(e.to_string()))?;
    Ok(())
}

fn draw_panel<DB, Y>(
    area: &DrawingArea<DB, Shift>,
    panel: &PreparedPanel,
    x_range: Range<f64>,
    y_range: Y,
    y_fmt: Option<&dyn Fn(&f64) -> String>,
) -> Result<(), RenderError>
where
    DB: DrawingBackend,
    Y: AsRangedCoord<Value = f64>,
    Y::CoordDescType: ValueFormatter<f64>,
{
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, (FONT_FAMILY, 18))
        .margin_top(4)
        .margin_bottom(6)
        .margin_left(10)
        .margin_right(20)
        .x_label_area_size(44)
        .y_label_area_size(78)
        .build_cartesian_2d(x_range, y_range)
        .map_err(draw_err)?;

    {
        let mut mesh = chart.configure_mesh();
        // The y description is drawn by `draw_y_desc`: plotters' ab_glyph text backend
        // ignores font rotation, so `y_desc` would come out horizontal.
        mesh.x_desc(panel.x_label.as_str())
            .label_style((FONT_FAMILY, 13))
            .axis_desc_style((FONT_FAMILY, 15))
            .bold_line_style(RGBColor(200, 200, 200))
            .light_line_style(RGBColor(236, 236, 236))
            .x_labels(10)
            .y_labels(8);
        if let Some(f) = y_fmt {
            mesh.y_label_formatter(f);
        }
        mesh.draw().map_err(draw_err)?;
    }
    {
        let base = area.get_base_pixel();
        let rows = chart.plotting_area().get_pixel_range().1;
        let center_y = (rows.start + rows.end) / 2 - base.1;
        let max_len = u32::try_from(rows.end - rows.start).unwrap_or(0);
        draw_y_desc(area, &panel.y_label, (Y_DESC_CENTER_X, center_y), max_len)?;
    }

    let legend_entries = draw_lines(&mut chart, panel)?;
    if !legend_entries.is_empty() {
        let position = legend_position(panel, &chart, legend_entries)?;
        chart
            .configure_series_labels()
            .position(position)
            .label_font((FONT_FAMILY, LEGEND_FONT_PX))
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(120, 120, 120))
            .margin(LEGEND_MARGIN_PX)
            .draw()
            .map_err(draw_err)?;
    }
    Ok(())
}

/// Every series of `panel` on `chart` (solid or dashed lines; a dot for a segment of one
/// point), each labelled once; a labelled series with nothing to draw keeps its legend entry
/// as "(no data)". Returns the legend's entries.
fn draw_lines<DB, CT>(chart: &mut ChartContext<'_, DB, CT>, panel: &PreparedPanel) -> Result<Vec<String>, RenderError>
where
    DB: DrawingBackend,
    CT: plotters::coord::CoordTranslate<From = (f64, f64)>,
{
    let mut legend_entries: Vec<String> = Vec::new();
    for (i, s) in panel.series.iter().enumerate() {
        let color = PALETTE[i % PALETTE.len()];
        let line = color.stroke_width(2);
        let dashed = s.dashed;

        let mut labelled = false;
        for seg in &s.segments {
            let anno = if seg.iter().all(|p| *p == seg[0]) {
                // An isolated valid point between gaps (or a run of identical points): a dot,
                // as a zero-length line would be invisible.
                chart
                    .draw_series(std::iter::once(Circle::new(seg[0], 2, color.filled())))
                    .map_err(draw_err)?
            } else if dashed {
                chart
                    .draw_series(DashedLineSeries::new(seg.iter().copied(), 8, 5, line))
                    .map_err(draw_err)?
            } else {
                chart
                    .draw_series(LineSeries::new(seg.iter().copied(), line))
                    .map_err(draw_err)?
            };
            if !labelled && !s.label.is_empty() {
                set_legend(anno, s.label.clone(), line, dashed);
                legend_entries.push(s.label.clone());
                labelled = true;
            }
        }
        if !labelled && !s.label.is_empty() {
            // No drawable data: keep the legend entry so the reader sees the series is missing.
            let anno = chart
                .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())
                .map_err(draw_err)?;
            let label = format!("{} (no data)", s.label);
            set_legend(anno, label.clone(), line, dashed);
            legend_entries.push(label);
        }
    }
    Ok(legend_entries)
}

/// Horizontal centre (px from the panel's left edge) of the rotated y-axis description.
const Y_DESC_CENTER_X: i32 = 20;
const Y_DESC_FONT_PX: u32 = 15;
const LEGEND_FONT_PX: u32 = 13;
const LEGEND_MARGIN_PX: u32 = 8;

/// Draw `text` rotated 90° counter-clockwise (reading bottom to top) centred on `center`.
///
/// The text is rendered horizontally into a small in-memory bitmap and copied pixel by pixel
/// (as black with the glyph coverage as alpha), rotated. The font shrinks (down to 9 px) if
/// the text is longer than `max_len` pixels.
fn draw_y_desc<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    text: &str,
    center: (i32, i32),
    max_len: u32,
) -> Result<(), RenderError> {
    if text.trim().is_empty() {
        return Ok(());
    }
    let mut font_px = Y_DESC_FONT_PX;
    let mut style = TextStyle::from((FONT_FAMILY, font_px).into_font()).color(&BLACK);
    let (mut tw, _) = area.estimate_text_size(text, &style).map_err(draw_err)?;
    while tw > max_len && font_px > 9 {
        font_px -= 1;
        style = TextStyle::from((FONT_FAMILY, font_px).into_font()).color(&BLACK);
        tw = area.estimate_text_size(text, &style).map_err(draw_err)?.0;
    }
    // Generous box: the layout estimate ignores descenders and overhangs.
    let pad = font_px;
    let (bw, bh) = (tw.min(MAX_SIDE_PX) + 2 * pad, 3 * font_px);
    let mut buf = vec![255u8; bw as usize * bh as usize * 3];
    {
        let backend: BitMapBackend = BitMapBackend::with_buffer_and_format(&mut buf, (bw, bh)).map_err(draw_err)?;
        let tmp = backend.into_drawing_area();
        let style = style.pos(Pos::new(HPos::Left, VPos::Center));
        tmp.draw_text(text, &style, (pad as i32, (bh / 2) as i32))
            .map_err(draw_err)?;
        tmp.present().map_err(draw_err)?;
    }

    // Coverage per pixel (0 = background), and the inked bounding box for exact centring.
    let cover = |x: u32, y: u32| 255 - buf[(y as usize * bw as usize + x as usize) * 3];
    let (mut x0, mut x1, mut y0, mut y1) = (u32::MAX, 0, u32::MAX, 0);
    for y in 0..bh {
        for x in 0..bw {
            if cover(x, y) > 0 {
                (x0, x1, y0, y1) = (x0.min(x), x1.max(x), y0.min(y), y1.max(y));
            }
        }
    }
    if x0 > x1 {
        return Ok(()); // nothing inked (e.g. only spaces or missing glyphs)
    }
    let (mx, my) = ((x0 + x1) as i32 / 2, (y0 + y1) as i32 / 2);
    let (w, h) = area.dim_in_pixel();
    for y in y0..=y1 {
        for x in x0..=x1 {
            let c = cover(x, y);
            if c == 0 {
                continue;
            }
            let tx = center.0 + (y as i32 - my);
            let ty = center.1 - (x as i32 - mx);
            if tx < 0 || ty < 0 || tx >= w as i32 || ty >= h as i32 {
                continue;
            }
            area.draw_pixel((tx, ty), &BLACK.mix(f64::from(c) / 255.0))
                .map_err(draw_err)?;
        }
    }
    Ok(())
}

/// Pick the legend corner that covers the fewest data points (ties: upper right first).
fn legend_position<DB: DrawingBackend, CT: plotters::coord::CoordTranslate>(
    panel: &PreparedPanel,
    chart: &ChartContext<'_, DB, CT>,
    entries: Vec<String>,
) -> Result<SeriesLabelPosition, RenderError> {
    let plot = chart.plotting_area();
    let (pw, ph) = plot.dim_in_pixel();
    if pw == 0 || ph == 0 {
        return Ok(SeriesLabelPosition::UpperRight);
    }
    let style = TextStyle::from((FONT_FAMILY, LEGEND_FONT_PX).into_font());
    let mut text_w = 0;
    for e in &entries {
        text_w = text_w.max(plot.estimate_text_size(e, &style).map_err(draw_err)?.0);
    }
    // Same layout as plotters: 30 px marker area + text, inner margin on both sides, rows of
    // 1.25 font heights (plotters' font height is size / 1.24), 5 px from the plot edge; plus
    // a few px of slack.
    let lw = text_w + 30 + 2 * LEGEND_MARGIN_PX + 8;
    let lh = entries.len() as u32 * (LEGEND_FONT_PX + 1) + 2 * LEGEND_MARGIN_PX + 8;
    let (fw, fh) = (f64::from(lw) / f64::from(pw), f64::from(lh) / f64::from(ph));

    let xr = &panel.x_range;
    let fx = |x: f64| (x - xr.start) / (xr.end - xr.start);
    let (ylo, yhi) = (panel.y_range.start, panel.y_range.end);
    let fy = |y: f64| {
        if panel.log_y {
            (y.ln() - ylo.ln()) / (yhi.ln() - ylo.ln())
        } else {
            (y - ylo) / (yhi - ylo)
        }
    };

    use SeriesLabelPosition as P;
    // (position, x window, y window) in fractions of the plotting area, y = 0 at the bottom.
    let mid = (0.5 - fw / 2.0, 0.5 + fw / 2.0);
    let candidates = [
        (P::UpperRight, (1.0 - fw, 1.0), (1.0 - fh, 1.0)),
        (P::UpperLeft, (0.0, fw), (1.0 - fh, 1.0)),
        (P::LowerRight, (1.0 - fw, 1.0), (0.0, fh)),
        (P::LowerLeft, (0.0, fw), (0.0, fh)),
        (P::UpperMiddle, mid, (1.0 - fh, 1.0)),
        (P::LowerMiddle, mid, (0.0, fh)),
    ];
    let mut hits = [0usize; 6];
    let mut count = |x: f64, y: f64| {
        let (x, y) = (fx(x), fy(y));
        for (k, (_, (xa, xb), (ya, yb))) in candidates.iter().enumerate() {
            if (*xa..=*xb).contains(&x) && (*ya..=*yb).contains(&y) {
                hits[k] += 1;
            }
        }
    };
    for seg in panel.series.iter().flat_map(|s| s.segments.iter()) {
        if let Some(&(x, y)) = seg.first() {
            count(x, y);
        }
        // Also sample along each line piece, so sparse data still occupies its corner.
        for w in seg.windows(2) {
            let ((xa, ya), (xb, yb)) = (w[0], w[1]);
            // About one sample per 2.5 % of the plot along the piece.
            let span = (fx(xb) - fx(xa)).abs().max((fy(yb) - fy(ya)).abs());
            let steps = (span * 40.0).ceil().clamp(1.0, 40.0) as u32;
            for k in 1..=steps {
                let t = f64::from(k) / f64::from(steps);
                let y = if panel.log_y {
                    (ya.ln() + t * (yb.ln() - ya.ln())).exp()
                } else {
                    ya + t * (yb - ya)
                };
                count(xa + t * (xb - xa), y);
            }
        }
    }
    let best = (0..candidates.len()).min_by_key(|&k| (hits[k], k)).unwrap_or(0);
    Ok(candidates.into_iter().nth(best).map_or(P::UpperRight, |c| c.0))
}

/// Label a drawn series and give it a legend marker matching its line style.
fn set_legend<DB: DrawingBackend>(anno: &mut SeriesAnno<'_, DB>, label: String, line: ShapeStyle, dashed: bool) {
    anno.label(label);
    if dashed {
        anno.legend(move |(x, y)| DashedPathElement::new(vec![(x, y), (x + 24, y)], 6, 4, line));
    } else {
        anno.legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], line));
    }
}

/// Series reduced to drawable, down-sampled segments, plus the panel's axis ranges.
struct PreparedPanel {
    title: String,
    x_label: String,
    y_label: String,
    log_y: bool,
    series: Vec<PreparedSeries>,
    x_range: Range<f64>,
    y_range: Range<f64>,
}

struct PreparedSeries {
    label: String,
    dashed: bool,
    /// Runs of consecutive valid points; invalid points split runs.
    segments: Vec<Vec<(f64, f64)>>,
}

impl PreparedPanel {
    fn new(panel: &Panel) -> Self {
        let series: Vec<PreparedSeries> = panel
            .series
            .iter()
            .map(|s| PreparedSeries {
                label: s.label.clone(),
                dashed: s.dashed,
                segments: prepare_segments(&s.x, &s.y, panel.log_y),
            })
            .collect();

        let mut xb = Bounds::default();
        let mut yb = Bounds::default();
        for (x, y) in series.iter().flat_map(|s| s.segments.iter().flatten()) {
            xb.add(*x);
            yb.add(*y);
        }
        let x_range = match xb.get() {
            Some((lo, hi)) if lo < hi => lo..hi,
            Some((lo, hi)) => linear_range(lo, hi, 0.0),
            None => 0.0..1.0,
        };
        let y_range = match (yb.get(), panel.log_y) {
            (Some((lo, hi)), true) => log_range(lo, hi),
            (Some((lo, hi)), false) => linear_range(lo, hi, 0.05),
            (None, true) => 1.0..10.0,
            (None, false) => 0.0..1.0,
        };

        Self {
            title: panel.title.clone(),
            x_label: panel.x_label.clone(),
            y_label: panel.y_label.clone(),
            log_y: panel.log_y,
            series,
            x_range,
            y_range,
        }
    }
}

#[derive(Default)]
struct Bounds(Option<(f64, f64)>);

impl Bounds {
    fn add(&mut self, v: f64) {
        self.0 = Some(match self.0 {
            Some((lo, hi)) => (lo.min(v), hi.max(v)),
            None => (v, v),
        });
    }
    fn get(&self) -> Option<(f64, f64)> {
        self.0
    }
}

/// Split `(x, y)` into runs of valid points and down-sample long data.
fn prepare_segments(x: &[f64], y: &[f64], log_y: bool) -> Vec<Vec<(f64, f64)>> {
    let valid = |&(x, y): &(f64, f64)| x.is_finite() && y.is_finite() && (!log_y || y > 0.0);

    let mut segments: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut current: Vec<(f64, f64)> = Vec::new();
    for p in x.iter().copied().zip(y.iter().copied()) {
        if valid(&p) {
            current.push(p);
        } else if !current.is_empty() {
            segments.push(std::mem::take(&mut current));
        }
    }
    if !current.is_empty() {
        segments.push(current);
    }

    let total: usize = segments.iter().map(Vec::len).sum();
    if total <= MAX_POINTS_PER_SERIES {
        return segments;
    }
    // Each bucket contributes at most two points (its min and max).
    let bucket = total.div_ceil(MAX_POINTS_PER_SERIES / 2);
    segments
        .into_iter()
        .map(|seg| downsample_min_max(&seg, bucket))
        .collect()
}

/// Keep the first and last point, and per `bucket` points of the interior the minimum and
/// maximum of y, in their original order.
fn downsample_min_max(seg: &[(f64, f64)], bucket: usize) -> Vec<(f64, f64)> {
    if seg.len() <= 2 || bucket <= 1 {
        return seg.to_vec();
    }
    let mut out = Vec::with_capacity(2 + 2 * (seg.len() / bucket + 1));
    out.push(seg[0]);
    for chunk in seg[1..seg.len() - 1].chunks(bucket) {
        let (mut imin, mut imax) = (0, 0);
        for (i, p) in chunk.iter().enumerate() {
            if p.1 < chunk[imin].1 {
                imin = i;
            }
            if p.1 > chunk[imax].1 {
                imax = i;
            }
        }
        let (a, b) = (imin.min(imax), imin.max(imax));
        out.push(chunk[a]);
        if b != a {
            out.push(chunk[b]);
        }
    }
    out.push(seg[seg.len() - 1]);
    out
}

/// A valid (finite, non-empty) linear axis range covering `lo..=hi` with relative padding.
fn linear_range(lo: f64, hi: f64, pad_frac: f64) -> Range<f64> {
    if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
        return 0.0..1.0;
    }
    let span = hi - lo;
    let mag = lo.abs().max(hi.abs());
    let (a, b) = if span.is_finite() && span > 0.0 && span > 1e-9 * mag {
        let pad = span * pad_frac;
        (lo - pad, hi + pad)
    } else {
        // Constant (or numerically constant) data: open a window around it.
        let pad = if mag > 1e-300 { mag * 0.1 } else { 1.0 };
        (lo - pad, hi + pad)
    };
    if a.is_finite() && b.is_finite() && a < b {
        a..b
    } else if lo < hi {
        lo..hi
    } else if hi > 0.0 {
        0.0..hi
    } else if lo < 0.0 {
        lo..0.0
    } else {
        0.0..1.0
    }
}

/// A log axis range from whole decades, at least one decade wide (so plotters has ticks).
fn log_range(lo: f64, hi: f64) -> Range<f64> {
    if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && lo <= hi) {
        return 1.0..10.0;
    }
    let a = lo.log10().floor().clamp(-300.0, 300.0);
    let mut b = hi.log10().ceil().clamp(-300.0, 300.0);
    if b <= a {
        b = a + 1.0;
    }
    10f64.powf(a)..10f64.powf(b)
}

/// Tick label on a log axis: plain numbers for 1e-3..1e4, otherwise `2e-5` style.
fn fmt_log_tick(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 {
        return "0".to_owned();
    }
    if (1e-3..1e4).contains(&a) {
        // Trim the float noise of values like 0.30000000000000004.
        let s = format!("{:.4}", v);
        let s = s.trim_end_matches('0').trim_end_matches('.');
        return s.to_owned();
    }
    let s = format!("{:.1e}", v);
    s.replace(".0e", "e")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn downsample_keeps_extremes_and_bounds_size() {
        let n = 5000;
        let x: Vec<f64> = (0..n).map(|i| i as f64).collect();
        let mut y: Vec<f64> = x.iter().map(|t| (t * 0.01).sin()).collect();
        y[1234] = 50.0;
        y[4321] = -50.0;
        let segs = prepare_segments(&x, &y, false);
        assert_eq!(segs.len(), 1);
        let s = &segs[0];
        assert!(s.len() <= MAX_POINTS_PER_SERIES + 2, "{}", s.len());
        assert!(s.iter().any(|p| p.1 == 50.0));
        assert!(s.iter().any(|p| p.1 == -50.0));
        assert_eq!(s[0], (0.0, y[0]));
        assert_eq!(*s.last().unwrap(), ((n - 1) as f64, y[n - 1]));
        assert!(s.windows(2).all(|w| w[0].0 < w[1].0), "order preserved");
    }

    #[test]
    fn invalid_points_split_segments() {
        let x = [0.0, 1.0, 2.0, 3.0, 4.0, f64::NAN, 6.0];
        let y = [1.0, f64::INFINITY, 2.0, -1.0, 3.0, 4.0, 5.0];
        assert_eq!(prepare_segments(&x, &y, false).len(), 3);
        // log: -1.0 is dropped too
        let segs = prepare_segments(&x, &y, true);
        assert_eq!(
            segs,
            vec![vec![(0.0, 1.0)], vec![(2.0, 2.0)], vec![(4.0, 3.0)], vec![(6.0, 5.0)]]
        );
    }

    #[test]
    fn ranges_are_always_valid() {
        for (lo, hi) in [
            (0.0, 0.0),
            (5.0, 5.0),
            (-3.0, -3.0),
            (1e300, 1e300),
            (-1.7e308, 1.7e308),
            (f64::MAX, f64::MAX),
            (5e-324, 5e-324),
            (1.0, 1.0 + 1e-15),
        ] {
            let r = linear_range(lo, hi, 0.05);
            assert!(
                r.start.is_finite() && r.end.is_finite() && r.start < r.end,
                "{lo} {hi} -> {r:?}"
            );
            assert!(r.start <= lo && r.end >= hi, "{lo} {hi} -> {r:?}");
        }
        for (lo, hi) in [
            (1.0, 1.0),
            (2.0, 5.0),
            (1e-320, 1e-320),
            (1e-3, 1e3),
            (f64::MAX, f64::MAX),
        ] {
            let r = log_range(lo, hi);
            assert!(
                r.start > 0.0 && r.end.is_finite() && r.start < r.end,
                "{lo} {hi} -> {r:?}"
            );
        }
        assert_eq!(log_range(2.0, 5.0), 1.0..10.0);
    }

    #[test]
    fn log_tick_format() {
        assert_eq!(fmt_log_tick(1.0), "1");
        assert_eq!(fmt_log_tick(0.01), "0.01");
        assert_eq!(fmt_log_tick(3000.0), "3000");
        assert_eq!(fmt_log_tick(1e-5), "1e-5");
        assert_eq!(fmt_log_tick(2e6), "2e6");
    }
}
