//! The report's plots, each drawn once per backend: SVG (inline in the page and a file) and
//! PNG (a file). Every plot has axes with units, a legend, and bead boundaries where beads
//! are known.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::{ReportData, ReportError};
use crate::vision::Reason;

/// Plot size, px.
const SIZE: (u32, u32) = (960, 480);

/// One drawn plot.
pub(super) struct Rendered {
    /// File stem, e.g. `width_time`.
    pub name: &'static str,
    /// Caption in the page.
    pub title: &'static str,
    /// SVG text.
    pub svg: String,
    /// PNG bytes.
    pub png: Vec<u8>,
}

/// Tableau 10: one colour per bead, repeating after ten.
const PALETTE: [RGBColor; 10] = [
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

fn bead_colour(bead: usize) -> RGBColor {
    PALETTE[bead.saturating_sub(1) % PALETTE.len()]
}

/// The font the PNGs are drawn with (the SVGs name `sans-serif` and the browser draws it).
static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

fn register_font() -> Result<(), ReportError> {
    static ONCE: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let ok = *ONCE.get_or_init(|| plotters::style::register_font("sans-serif", FontStyle::Normal, FONT).is_ok());
    if ok {
        Ok(())
    } else {
        Err(ReportError::Font)
    }
}

/// What drawing on backend `DB` fails with.
type DrawResult<T, DB> = Result<T, DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// A plot: what to draw on any backend.
trait Plot {
    const NAME: &'static str;
    const TITLE: &'static str;
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, data: &ReportData) -> DrawResult<(), DB>;
}

fn render<P: Plot>(plot: &P, data: &ReportData) -> Result<Rendered, ReportError> {
    fn fail<E: std::error::Error + Send + Sync + 'static>(plot: &'static str) -> impl Fn(E) -> ReportError {
        move |e| ReportError::Draw { plot, source: Box::new(e) }
    }
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        plot.draw(&root, data).map_err(fail(P::NAME))?;
        root.present().map_err(fail(P::NAME))?;
    }
    let mut rgb = vec![0u8; (SIZE.0 * SIZE.1 * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, SIZE).into_drawing_area();
        plot.draw(&root, data).map_err(fail(P::NAME))?;
        root.present().map_err(fail(P::NAME))?;
    }
    let image = image::RgbImage::from_raw(SIZE.0, SIZE.1, rgb).ok_or(ReportError::PngBuffer { plot: P::NAME })?;
    let mut png = Vec::new();
    image
        .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .map_err(|source| ReportError::Png { plot: P::NAME, source })?;
    Ok(Rendered { name: P::NAME, title: P::TITLE, svg, png })
}

/// Every plot the data allows: the width and the valid share always, placement and
/// deviation with `placement.csv`.
pub(super) fn render_all(data: &ReportData) -> Result<Vec<Rendered>, ReportError> {
    register_font()?;
    let mut out = vec![render(&WidthTime, data)?, render(&ValidShare, data)?];
    if data.placement.iter().any(|p| p.valid == 1) {
        out.push(render(&PlacementXy, data)?);
        out.push(render(&Deviation, data)?);
    }
    Ok(out)
}

/// `lo..hi` padded by 5 % (or ±0.5 around a single value).
fn padded(values: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let (lo, hi) =
        values.filter(|v| v.is_finite()).fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    if lo > hi {
        return None;
    }
    let pad = if hi > lo { 0.05 * (hi - lo) } else { 0.5 };
    Some((lo - pad, hi + pad))
}

/// A chart with `f64` axes.
type Chart<'a, DB> =
    ChartContext<'a, DB, Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>>;

/// `root` filled white, and on it a chart captioned `caption` over `x` × `y` with the axis
/// labels `desc` (x, y) and `y_label_px` for the y tick labels.
fn chart<'a, DB: DrawingBackend + 'a>(
    root: &'a DrawingArea<DB, Shift>,
    caption: &str,
    x: (f64, f64),
    y: (f64, f64),
    desc: (&str, &str),
    y_label_px: u32,
) -> DrawResult<Chart<'a, DB>, DB> {
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(root)
        .caption(caption, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(42)
        .y_label_area_size(y_label_px)
        .build_cartesian_2d(x.0..x.1, y.0..y.1)?;
    chart
        .configure_mesh()
        .x_desc(desc.0)
        .y_desc(desc.1)
        .label_style(("sans-serif", 13))
        .axis_desc_style(("sans-serif", 15))
        .draw()?;
    Ok(chart)
}

/// A legend key: a short line in `style`.
fn line_key(style: ShapeStyle) -> impl Fn((i32, i32)) -> PathElement<(i32, i32)> {
    move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], style)
}

/// The distinct bead numbers of `beads`, in order.
fn distinct(beads: impl Iterator<Item = usize>) -> Vec<usize> {
    let mut beads: Vec<usize> = beads.collect();
    beads.sort_unstable();
    beads.dedup();
    beads
}

/// The beads' arc-on spans, s: from `beads.csv`, else from the width rows' bead column.
fn bead_spans(data: &ReportData) -> Vec<(usize, f64, f64)> {
    if !data.beads.is_empty() {
        return data.beads.iter().map(|b| (b.bead, b.start_s, b.end_s)).collect();
    }
    let mut spans: Vec<(usize, f64, f64)> = Vec::new();
    for r in data.width.iter().filter(|r| r.bead > 0) {
        match spans.last_mut() {
            Some(s) if s.0 == r.bead => s.2 = r.time_s,
            _ => spans.push((r.bead, r.time_s, r.time_s)),
        }
    }
    spans
}

/// Dashed vertical lines at each bead's start and end, with its number at the top.
fn draw_bead_boundaries<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    spans: &[(usize, f64, f64)],
    y: (f64, f64),
) -> DrawResult<(), DB> {
    let style = ShapeStyle::from(&BLACK.mix(0.45)).stroke_width(1);
    for (i, &(bead, start, end)) in spans.iter().enumerate() {
        for t in [start, end] {
            let series = chart.draw_series(DashedLineSeries::new(vec![(t, y.0), (t, y.1)], 6, 4, style))?;
            if i == 0 && t == start {
                series.label("bead start / end").legend(line_key(BLACK.mix(0.45).stroke_width(1)));
            }
        }
        let label_at = (start + (end - start) * 0.02, y.0 + (y.1 - y.0) * 0.06);
        chart.draw_series(std::iter::once(Text::new(
            format!("bead {bead}"),
            label_at,
            ("sans-serif", 13).into_font().color(&bead_colour(bead)),
        )))?;
    }
    Ok(())
}

fn legend<'a, DB: DrawingBackend + 'a>(chart: &mut Chart<'a, DB>) -> DrawResult<(), DB> {
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.5))
        .label_font(("sans-serif", 13))
        .draw()
}

fn beads_in(data: &ReportData) -> Vec<usize> {
    let mut beads = distinct(data.width.iter().map(|r| r.bead).filter(|&b| b > 0));
    if beads.is_empty() {
        beads.push(0);
    }
    beads
}

/// Raw and filtered width against time, per bead, macrograph cuts, bead boundaries.
struct WidthTime;

impl Plot for WidthTime {
    const NAME: &'static str = "width_time";
    const TITLE: &'static str = "Bead width against time: raw (dots) and filtered (lines) per bead, macrograph cuts";

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, data: &ReportData) -> DrawResult<(), DB> {
        let x = padded(data.width.iter().map(|r| r.time_s)).unwrap_or((0.0, 1.0));
        let widths = data.width.iter().filter_map(|r| r.width_mm).chain(data.comparison.iter().map(|c| c.ref_width_mm));
        let y = padded(widths).unwrap_or((0.0, 1.0));
        let mut chart = chart(root, "Bead width", x, y, ("time (s)", "width (mm)"), 64)?;
        draw_bead_boundaries(&mut chart, &bead_spans(data), y)?;
        for (k, bead) in beads_in(data).into_iter().enumerate() {
            let colour = bead_colour(bead.max(1));
            let rows = data.width.iter().filter(|r| r.bead == bead || bead == 0);
            let raw: Vec<(f64, f64)> = rows.clone().filter_map(|r| Some((r.time_s, r.width_mm?))).collect();
            let dots = chart.draw_series(raw.iter().map(|&p| Circle::new(p, 2, colour.mix(0.35).filled())))?;
            if k == 0 {
                dots.label("raw width (every measured frame)")
                    .legend(move |(x, y)| Circle::new((x + 9, y), 3, colour.mix(0.35).filled()));
            }
            let filtered: Vec<(f64, f64)> =
                rows.filter(|r| r.valid == 1).filter_map(|r| Some((r.time_s, r.width_filtered_mm?))).collect();
            chart
                .draw_series(LineSeries::new(filtered, colour.stroke_width(2)))?
                .label(if bead == 0 { "filtered width".to_string() } else { format!("filtered, bead {bead}") })
                .legend(line_key(colour.stroke_width(2)));
        }
        let cuts: Vec<(f64, f64)> = data.comparison.iter().filter_map(|c| Some((c.time_s?, c.ref_width_mm))).collect();
        if !cuts.is_empty() {
            chart
                .draw_series(cuts.iter().map(|&p| Cross::new(p, 7, BLACK.stroke_width(2))))?
                .label("macrograph cut")
                .legend(|(x, y)| Cross::new((x + 9, y), 5, BLACK.stroke_width(2)));
        }
        legend(&mut chart)
    }
}

/// Share of valid frames within ±0.5 s, over the frames with the arc on.
struct ValidShare;

impl Plot for ValidShare {
    const NAME: &'static str = "valid_share";
    const TITLE: &'static str = "Share of valid frames over a sliding second (arc-on frames), per bead";

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, data: &ReportData) -> DrawResult<(), DB> {
        let x = padded(data.width.iter().map(|r| r.time_s)).unwrap_or((0.0, 1.0));
        let y = (0.0, 105.0);
        let mut chart = chart(root, "Valid frames", x, y, ("time (s)", "valid share (%)"), 64)?;
        draw_bead_boundaries(&mut chart, &bead_spans(data), y)?;
        for bead in beads_in(data) {
            let rows: Vec<(f64, u8)> = data
                .width
                .iter()
                .filter(|r| (bead == 0 || r.bead == bead) && r.reason != Some(Reason::ArcOff))
                .map(|r| (r.time_s, r.valid))
                .collect();
            let (mut lo, mut hi, mut valid) = (0usize, 0usize, 0usize);
            let mut share = Vec::with_capacity(rows.len());
            for &(t, _) in &rows {
                while hi < rows.len() && rows[hi].0 <= t + 0.5 {
                    valid += usize::from(rows[hi].1);
                    hi += 1;
                }
                while rows[lo].0 < t - 0.5 {
                    valid -= usize::from(rows[lo].1);
                    lo += 1;
                }
                share.push((t, 100.0 * valid as f64 / (hi - lo) as f64));
            }
            let colour = bead_colour(bead.max(1));
            chart
                .draw_series(LineSeries::new(share, colour.stroke_width(2)))?
                .label(if bead == 0 { "valid share".to_string() } else { format!("bead {bead}") })
                .legend(line_key(colour.stroke_width(2)));
        }
        legend(&mut chart)
    }
}

/// Placed centerline in the base frame's x–y plane, the planned path, the EKF estimate.
struct PlacementXy;

impl Plot for PlacementXy {
    const NAME: &'static str = "placement_xy";
    const TITLE: &'static str =
        "Bead placement in the robot's x–y plane: measured centerline, planned path, EKF estimate";

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, data: &ReportData) -> DrawResult<(), DB> {
        let placed: Vec<&crate::kinematics::placement::PlacementRow> =
            data.placement.iter().filter(|p| p.valid == 1).collect();
        let path: Vec<(f64, f64)> =
            data.planned_path.iter().flat_map(|p| p.points.iter().map(|q| (q.x, q.y))).collect();
        let xs = placed.iter().filter_map(|p| p.x_mm).chain(path.iter().map(|p| p.0));
        let ys = placed.iter().filter_map(|p| p.y_mm).chain(path.iter().map(|p| p.1));
        let (x, y) = (padded(xs).unwrap_or((0.0, 1.0)), padded(ys).unwrap_or((0.0, 1.0)));
        // Equal millimetres per pixel on both axes (the plot area is about 860 × 400 px).
        let scale = ((x.1 - x.0) / 860.0).max((y.1 - y.0) / 400.0);
        let (cx, cy) = ((x.0 + x.1) / 2.0, (y.0 + y.1) / 2.0);
        let (x, y) = ((cx - 430.0 * scale, cx + 430.0 * scale), (cy - 200.0 * scale, cy + 200.0 * scale));
        let mut chart = chart(root, "Placement (base frame)", x, y, ("x (mm)", "y (mm)"), 72)?;
        if !path.is_empty() {
            chart
                .draw_series(LineSeries::new(path, BLACK.mix(0.5).stroke_width(1)))?
                .label("planned path")
                .legend(line_key(BLACK.mix(0.5).stroke_width(1)));
        }
        for bead in distinct(data.width.iter().map(|r| r.bead)) {
            let points: Vec<(f64, f64)> = placed
                .iter()
                .filter(|p| data.width.get(p.frame).is_none_or(|w| w.bead == bead))
                .filter_map(|p| Some((p.x_mm?, p.y_mm?)))
                .collect();
            if points.is_empty() {
                continue;
            }
            let colour = bead_colour(bead.max(1));
            chart
                .draw_series(points.iter().map(|&p| Circle::new(p, 2, colour.filled())))?
                .label(if bead == 0 { "measured centerline".to_string() } else { format!("centerline, bead {bead}") })
                .legend(move |(x, y)| Circle::new((x + 9, y), 3, colour.filled()));
        }
        let estimate: Vec<(f64, f64)> = placed.iter().filter_map(|p| Some((p.est_x_mm?, p.est_y_mm?))).collect();
        if !estimate.is_empty() {
            chart
                .draw_series(LineSeries::new(estimate, BLACK.stroke_width(2)))?
                .label("EKF estimate")
                .legend(line_key(BLACK.stroke_width(2)));
        }
        legend(&mut chart)
    }
}

/// Centerline off the path against distance along the TCP path.
struct Deviation;

impl Plot for Deviation {
    const NAME: &'static str = "deviation";
    const TITLE: &'static str = "Centerline deviation from the path against distance travelled (left positive)";

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, data: &ReportData) -> DrawResult<(), DB> {
        // Distance travelled by the TCP up to each row.
        let mut travelled = Vec::with_capacity(data.placement.len());
        let (mut total, mut last): (f64, Option<(f64, f64)>) = (0.0, None);
        for p in &data.placement {
            if let (Some(x), Some(y)) = (p.tcp_x_mm, p.tcp_y_mm) {
                if let Some((lx, ly)) = last {
                    total += (x - lx).hypot(y - ly);
                }
                last = Some((x, y));
            }
            travelled.push(total);
        }
        let points: Vec<(usize, f64, f64)> = data
            .placement
            .iter()
            .zip(&travelled)
            .filter(|(p, _)| p.valid == 1)
            .filter_map(|(p, &d)| Some((data.width.get(p.frame).map_or(0, |w| w.bead), d, p.deviation_mm?)))
            .collect();
        let x = padded(points.iter().map(|p| p.1)).unwrap_or((0.0, 1.0));
        let y = padded(points.iter().map(|p| p.2).chain([0.0])).unwrap_or((-1.0, 1.0));
        let mut chart =
            chart(root, "Deviation from the path", x, y, ("distance travelled by the TCP (mm)", "deviation (mm)"), 64)?;
        chart.draw_series(LineSeries::new(vec![(x.0, 0.0), (x.1, 0.0)], BLACK.mix(0.4)))?;
        for bead in distinct(points.iter().map(|p| p.0)) {
            let colour = bead_colour(bead.max(1));
            let series: Vec<(f64, f64)> = points.iter().filter(|p| p.0 == bead).map(|p| (p.1, p.2)).collect();
            chart
                .draw_series(LineSeries::new(series, colour.stroke_width(2)))?
                .label(if bead == 0 { "deviation".to_string() } else { format!("bead {bead}") })
                .legend(line_key(colour.stroke_width(2)));
        }
        legend(&mut chart)
    }
}
