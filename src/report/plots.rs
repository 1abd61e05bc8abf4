//! The report's plots, each drawn once per backend: SVG (inline in the page and a file) and
//! PNG (a file). Every plot has axes with units, a legend, and bead boundaries where beads
//! are known.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::{ReportData, ReportError, SpecVerdict};
use crate::recording::defects::{DefectKind, DefectRow};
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

/// The spec's band: a light translucent green between its limits ([`BAND_ALPHA`]), its
/// nominal and limits drawn in it solid. Away from the palette, so that a test can find it.
pub(super) const BAND: RGBColor = RGBColor(0, 170, 110);
/// Opacity of the band's fill: over white it reads (204, 238, 226).
pub(super) const BAND_ALPHA: f64 = 0.2;
/// Out-of-spec segments and defect marks: a crimson away from the palette's red.
pub(super) const DEFECT: RGBColor = RGBColor(220, 0, 120);
/// Opacity of a segment's span over the width plot: over white it reads (247, 199, 225).
pub(super) const DEFECT_ALPHA: f64 = 0.22;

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

/// Every plot the data allows: the width against the spec with a spec, the width and the
/// valid share always, placement and deviation with `placement.csv`.
pub(super) fn render_all(data: &ReportData) -> Result<Vec<Rendered>, ReportError> {
    register_font()?;
    let mut out = Vec::new();
    if let Some(verdict) = &data.spec {
        out.push(render(&WidthSpec(verdict), data)?);
    }
    out.push(render(&WidthTime, data)?);
    out.push(render(&ValidShare, data)?);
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
        if let Some(verdict) = &data.spec {
            draw_defect_marks(&mut chart, data, verdict)?;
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

/// Distance along its bead of every width row, mm, as the spec judges it (`defects.csv`'s
/// origin): the TCP's travel over the bead's frames, from its first valid frame; `None`
/// before that frame, between beads and without a TCP.
fn bead_distances(data: &ReportData) -> Vec<Option<f64>> {
    let tcp = |i: usize, frame: usize| -> Option<[f64; 3]> {
        let p = data.placement.get(i).filter(|p| p.frame == frame)?;
        Some([p.tcp_x_mm?, p.tcp_y_mm?, p.tcp_z_mm?])
    };
    let mut out = Vec::with_capacity(data.width.len());
    let (mut bead, mut travel, mut started) = (0, 0.0, false);
    let (mut last, mut origin): (Option<[f64; 3]>, Option<f64>) = (None, None);
    for (i, r) in data.width.iter().enumerate() {
        if r.bead != bead {
            (bead, travel, last, origin, started) = (r.bead, 0.0, None, None, false);
        }
        let here = tcp(i, r.frame);
        if let (Some(a), Some(b)) = (last, here) {
            let [dx, dy, dz]: [f64; 3] = std::array::from_fn(|k| b[k] - a[k]);
            travel += (dx * dx + dy * dy + dz * dz).sqrt();
        }
        if here.is_some() {
            last = here;
        }
        if r.bead > 0 && !started && r.valid == 1 {
            started = true;
            origin = here.map(|_| travel);
        }
        out.push(match (started, here, origin) {
            (true, Some(_), Some(o)) if r.bead > 0 => Some(travel - o),
            _ => None,
        });
    }
    out
}

/// The width against the spec: along each bead from its first valid frame (the origin of
/// `defects.csv`) where the run has TCP distances, else against time; the band of
/// `width_nominal_mm ± width_tolerance_mm` shaded with its nominal line, each out-of-spec
/// segment a translucent span labelled by its kind.
struct WidthSpec<'a>(&'a SpecVerdict);

impl Plot for WidthSpec<'_> {
    const NAME: &'static str = "width_spec";
    const TITLE: &'static str =
        "Bead width against the spec: the width band (green) and the out-of-spec segments (crimson), per bead";

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>, data: &ReportData) -> DrawResult<(), DB> {
        let SpecVerdict { spec, findings, .. } = self.0;
        let distances = bead_distances(data);
        let by_distance = distances.iter().any(Option::is_some);
        // Each row's x: its distance along the bead, or its time.
        let x_of = |i: usize| if by_distance { distances[i] } else { data.width.get(i).map(|r| r.time_s) };
        let span_of = |d: &DefectRow| -> Option<(f64, f64)> {
            if by_distance {
                let index = |frame| data.width.iter().position(|r| r.frame == frame);
                let at = |mm: Option<f64>, frame| mm.or_else(|| index(frame).and_then(x_of));
                Some((at(d.start_mm, d.start_frame)?, at(d.end_mm, d.end_frame)?))
            } else {
                Some((d.start_s, d.end_s))
            }
        };
        let band = spec.width_band_mm();
        let xs = (0..data.width.len()).filter_map(x_of);
        let x = padded(xs).unwrap_or((0.0, 1.0));
        let widths = data.width.iter().enumerate().filter(|(i, _)| x_of(*i).is_some()).filter_map(|(_, r)| r.width_mm);
        let y = padded(widths.chain(band.iter().flat_map(|&(lo, hi)| [lo, hi]))).unwrap_or((0.0, 1.0));
        let x_desc = if by_distance { "distance along the bead (mm)" } else { "time (s)" };
        let mut chart = chart(root, "Bead width against the spec", x, y, (x_desc, "width (mm)"), 64)?;
        // 1. The band, under everything.
        if let (Some((lo, hi)), Some(nominal)) = (band, spec.width_nominal_mm) {
            chart
                .draw_series(std::iter::once(Rectangle::new([(x.0, lo), (x.1, hi)], BAND.mix(BAND_ALPHA).filled())))?
                .label(format!("spec band {lo:.2}–{hi:.2} mm"))
                .legend(|(x, y)| Rectangle::new([(x, y - 5), (x + 18, y + 5)], BAND.mix(BAND_ALPHA).filled()));
            for limit in [lo, hi] {
                chart.draw_series(LineSeries::new(vec![(x.0, limit), (x.1, limit)], BAND.stroke_width(1)))?;
            }
            chart
                .draw_series(DashedLineSeries::new(vec![(x.0, nominal), (x.1, nominal)], 8, 5, BAND.stroke_width(2)))?
                .label(format!("nominal {nominal:.2} mm"))
                .legend(line_key(BAND.stroke_width(2)));
        }
        // 2. The out-of-spec segments: at least 0.4 % of the axis wide, so that one frame shows.
        let min_half = 0.002 * (x.1 - x.0);
        let spans: Vec<(&DefectRow, f64, f64)> = findings
            .defects
            .iter()
            .filter_map(|d| span_of(d).map(|(a, b)| (d, a.min(b), a.max(b))))
            .map(|(d, a, b)| {
                let mid = 0.5 * (a + b);
                (d, a.min(mid - min_half), b.max(mid + min_half))
            })
            .collect();
        if !spans.is_empty() {
            chart
                .draw_series(
                    spans
                        .iter()
                        .map(|&(_, a, b)| Rectangle::new([(a, y.0), (b, y.1)], DEFECT.mix(DEFECT_ALPHA).filled())),
                )?
                .label("out of spec")
                .legend(|(x, y)| Rectangle::new([(x, y - 5), (x + 18, y + 5)], DEFECT.mix(DEFECT_ALPHA).filled()));
        }
        // 3. The widths, per bead.
        if !by_distance {
            draw_bead_boundaries(&mut chart, &bead_spans(data), y)?;
        }
        for bead in beads_in(data) {
            let colour = bead_colour(bead.max(1));
            let rows = || data.width.iter().enumerate().filter(|(_, r)| r.bead == bead || bead == 0);
            let raw: Vec<(f64, f64)> = rows().filter_map(|(i, r)| Some((x_of(i)?, r.width_mm?))).collect();
            chart.draw_series(raw.iter().map(|&p| Circle::new(p, 2, colour.mix(0.35).filled())))?;
            let filtered: Vec<(f64, f64)> = rows()
                .filter(|(_, r)| r.valid == 1)
                .filter_map(|(i, r)| Some((x_of(i)?, r.width_filtered_mm?)))
                .collect();
            chart
                .draw_series(LineSeries::new(filtered, colour.stroke_width(2)))?
                .label(if bead == 0 { "width (dots raw, line filtered)".to_string() } else { format!("bead {bead}") })
                .legend(line_key(colour.stroke_width(2)));
        }
        // 4. Each segment's kind over it, stacked where segments overlap.
        let several = findings.beads.len() > 1;
        for (k, &(d, a, _)) in spans.iter().enumerate() {
            let text = if several { format!("{} (bead {})", d.kind.code(), d.bead) } else { d.kind.code().to_string() };
            let at = (a, y.1 - (y.1 - y.0) * (0.06 + 0.05 * (k % 3) as f64));
            chart.draw_series(std::iter::once(Text::new(text, at, ("sans-serif", 13).into_font().color(&DEFECT))))?;
        }
        legend(&mut chart)
    }
}

/// Where a defect is drawn on the part (the placement plot's x–y plane, mm).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum DefectMark {
    /// Its worst point, C of the worst frame.
    Point(f64, f64),
    /// An `unmeasured` stretch: from the placed point nearest its first frame to the one
    /// nearest its last, of the same bead.
    Segment((f64, f64), (f64, f64)),
    /// Nowhere: no worst point and no placed frame of its bead.
    Unplaced,
}

/// Where `d` is drawn on the part.
pub(super) fn defect_mark(data: &ReportData, d: &DefectRow) -> DefectMark {
    if let (Some(x), Some(y)) = (d.worst_x_mm, d.worst_y_mm) {
        return DefectMark::Point(x, y);
    }
    if d.kind != DefectKind::Unmeasured {
        return DefectMark::Unplaced;
    }
    let bead_of = |frame: usize| data.width.iter().find(|r| r.frame == frame).map(|r| r.bead);
    let placed = || {
        data.placement
            .iter()
            .filter(|p| p.valid == 1 && bead_of(p.frame) == Some(d.bead))
            .filter_map(|p| Some((p.frame, (p.x_mm?, p.y_mm?))))
    };
    let nearest = |frame: usize| placed().min_by_key(|(f, _)| f.abs_diff(frame)).map(|(_, xy)| xy);
    match (nearest(d.start_frame), nearest(d.end_frame)) {
        (Some(a), Some(b)) => DefectMark::Segment(a, b),
        _ => DefectMark::Unplaced,
    }
}

/// The spec's defects where they lie on the part: a crimson cross in a circle at each worst
/// point, a thick crimson line over each unmeasured stretch, each labelled by its kind (above a
/// point, below a stretch, where a rising centerline does not cross it).
fn draw_defect_marks<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    data: &ReportData,
    verdict: &SpecVerdict,
) -> DrawResult<(), DB> {
    let style = DEFECT.stroke_width(3);
    let (mut point_keyed, mut segment_keyed) = (false, false);
    for d in &verdict.findings.defects {
        let (label_at, offset) = match defect_mark(data, d) {
            DefectMark::Point(x, y) => {
                let marker = EmptyElement::at((x, y)) + Circle::new((0, 0), 9, style) + Cross::new((0, 0), 6, style);
                let drawn = chart.draw_series(std::iter::once(marker))?;
                if !std::mem::replace(&mut point_keyed, true) {
                    drawn.label("out of spec (worst point)").legend(move |(x, y)| {
                        EmptyElement::at((x + 9, y)) + Circle::new((0, 0), 6, style) + Cross::new((0, 0), 4, style)
                    });
                }
                ((x, y), (12, -22))
            }
            DefectMark::Segment(a, b) => {
                let drawn = chart.draw_series(LineSeries::new(vec![a, b], DEFECT.stroke_width(5)))?;
                if !std::mem::replace(&mut segment_keyed, true) {
                    drawn.label("unmeasured stretch").legend(line_key(DEFECT.stroke_width(5)));
                }
                (a, (12, 6))
            }
            DefectMark::Unplaced => continue,
        };
        let text = format!("{} (bead {})", d.kind.code(), d.bead);
        let label = EmptyElement::at(label_at) + Text::new(text, offset, ("sans-serif", 13).into_font().color(&DEFECT));
        chart.draw_series(std::iter::once(label))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Ten frames of bead 1, 1 mm apart along x: frame 0 before the first valid one, frames
    /// 4 to 6 unmeasured (their TCP known, their centerline not placed).
    fn data() -> ReportData {
        let unmeasured = |i: usize| i == 0 || (4..=6).contains(&i);
        let width = (0..10)
            .map(|i| {
                serde_json::from_value(serde_json::json!({
                    "frame": i, "file": format!("f{i}.png"), "time_s": 0.1 * i as f64,
                    "valid": u8::from(!unmeasured(i)), "bead": 1,
                    "width_mm": (!unmeasured(i)).then_some(6.5),
                }))
                .unwrap()
            })
            .collect();
        let placement = (0..10)
            .map(|i| {
                let placed = !unmeasured(i);
                serde_json::from_value(serde_json::json!({
                    "frame": i, "time_s": 0.1 * i as f64, "valid": u8::from(placed),
                    "x_mm": placed.then_some(i as f64), "y_mm": placed.then_some(0.0),
                    "tcp_x_mm": i as f64, "tcp_y_mm": 0.0, "tcp_z_mm": 0.0,
                }))
                .unwrap()
            })
            .collect();
        ReportData { width, placement, ..ReportData::default() }
    }

    fn defect(kind: DefectKind, frames: (usize, usize), worst_xy: Option<(f64, f64)>) -> DefectRow {
        DefectRow {
            bead: 1,
            kind,
            start_s: 0.1 * frames.0 as f64,
            end_s: 0.1 * frames.1 as f64,
            start_frame: frames.0,
            end_frame: frames.1,
            start_mm: None,
            end_mm: None,
            length_mm: None,
            frames: frames.1 - frames.0 + 1,
            worst: None,
            worst_frame: None,
            worst_x_mm: worst_xy.map(|p| p.0),
            worst_y_mm: worst_xy.map(|p| p.1),
            worst_z_mm: worst_xy.map(|_| 0.0),
            limit: None,
            reason: None,
        }
    }

    #[test]
    fn distances_start_at_the_first_valid_frame_as_the_spec_judges() {
        let d = bead_distances(&data());
        assert_eq!(d[0], None);
        assert_eq!(d[1], Some(0.0));
        assert_eq!(d[5], Some(4.0), "an unmeasured frame with a TCP has its distance");
        assert_eq!(d[9], Some(8.0));
    }

    #[test]
    fn defects_are_marked_at_their_worst_point_or_over_their_stretch() {
        let data = data();
        let narrow = defect(DefectKind::TooNarrow, (2, 3), Some((2.5, 0.1)));
        assert_eq!(defect_mark(&data, &narrow), DefectMark::Point(2.5, 0.1));
        let gap = defect(DefectKind::Unmeasured, (4, 6), None);
        assert_eq!(defect_mark(&data, &gap), DefectMark::Segment((3.0, 0.0), (7.0, 0.0)));
        let unplaced = defect(DefectKind::TooWide, (4, 6), None);
        assert_eq!(defect_mark(&data, &unplaced), DefectMark::Unplaced);
    }
}
