//! The report page: one HTML file with everything inline (SVG plots, PNG thumbnails as data
//! URIs, CSS); no script, nothing fetched.

use std::fmt::Write as _;

use super::plots::{defect_mark, DefectMark, Rendered};
use super::{ReportData, ReportError, SpecSource, SpecVerdict};
use crate::config::spec::SpecParams;
use crate::recording::defects::{DefectKind, DefectRow, Verdict};
use crate::vision::previous_bead::BeadSide;
use crate::vision::Reason;

/// Overlay thumbnails in the strip, at most.
const STRIP_FRAMES: usize = 8;
/// Thumbnail width, px.
const THUMB_WIDTH: u32 = 320;

pub(super) fn page(data: &ReportData, plots: &[Rendered]) -> Result<String, ReportError> {
    let mut h = String::new();
    let folder = escape(&data.out_dir.display().to_string());
    let frames = data.width.len();
    let valid = data.width.iter().filter(|r| r.valid == 1).count();
    let share = 100.0 * valid as f64 / frames.max(1) as f64;
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <title>beadscope report: {folder}</title>\n<style>{CSS}</style>\n</head>\n<body>\n\
         <h1>beadscope report</h1>\n<p class=\"meta\">{folder} · {frames} frames, {valid} valid ({share:.1} %)\
         {beads}</p>\n",
        beads = if data.beads.len() > 1 { format!(" · {} beads", data.beads.len()) } else { String::new() },
    );
    if let Some(verdict) = &data.spec {
        verdict_section(&mut h, data, verdict);
    }
    for plot in plots {
        let svg = plot.svg.trim_start_matches(|c| c != '<');
        let svg = match svg.strip_prefix("<?xml") {
            Some(rest) => rest.split_once("?>").map_or(svg, |(_, s)| s.trim_start()),
            None => svg,
        };
        let _ = write!(
            h,
            "<figure class=\"plot\" id=\"{name}\">\n{svg}\n<figcaption>{title} · \
             <a href=\"report/{name}.svg\">SVG</a> · <a href=\"report/{name}.png\">PNG</a></figcaption>\n</figure>\n",
            name = plot.name,
            title = escape(plot.title),
        );
    }
    beads_table(&mut h, data);
    layer_table(&mut h, data);
    comparison_table(&mut h, data);
    overlay_strip(&mut h, data)?;
    h.push_str("</body>\n</html>\n");
    Ok(h)
}

const CSS: &str = "body{font-family:sans-serif;margin:24px;color:#222;max-width:1000px}\
h1{font-size:22px;margin:0 0 4px}h2{font-size:17px;margin:28px 0 8px}.meta{color:#555;margin:0 0 16px}\
figure{margin:0 0 24px}figcaption{font-size:13px;color:#444;margin-top:4px}\
table{border-collapse:collapse;font-size:13px}td,th{border:1px solid #ccc;padding:3px 8px;text-align:right}\
th{background:#f3f3f3}.strip{display:flex;flex-wrap:wrap;gap:8px}.strip figure{margin:0;width:320px}\
.strip img{width:320px;display:block}td.out{color:#fff;background:#c0004f;font-weight:bold}\
td.in{color:#fff;background:#1d7a4f;font-weight:bold}td.text{text-align:left}.verdict{font-size:15px;margin:0 0 8px}\
.verdict b.out{color:#c0004f}.verdict b.in{color:#1d7a4f}.note{font-size:13px;color:#555}";

fn escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

fn mm(v: Option<f64>) -> String {
    v.map_or("–".to_string(), |v| format!("{v:.3}"))
}

fn table(h: &mut String, heading: &str, columns: &[&str], rows: impl Iterator<Item = Vec<String>>) {
    let _ = write!(h, "<h2>{}</h2>\n<table>\n<tr>", escape(heading));
    for c in columns {
        let _ = write!(h, "<th>{}</th>", escape(c));
    }
    h.push_str("</tr>\n");
    for row in rows {
        h.push_str("<tr>");
        for cell in row {
            let _ = write!(h, "<td>{}</td>", escape(&cell));
        }
        h.push_str("</tr>\n");
    }
    h.push_str("</table>\n");
}

/// The verdict by the spec, at the top: the layer's, each bead's, and every out-of-spec segment.
fn verdict_section(h: &mut String, data: &ReportData, verdict: &SpecVerdict) {
    let SpecVerdict { spec, source, findings } = verdict;
    let from = match source {
        SpecSource::Run => "the run's config (run.json)".to_string(),
        SpecSource::File(path) => path.display().to_string(),
    };
    let out = findings.beads.iter().filter(|b| !b.in_spec).count();
    let (class, word) = match findings.verdict() {
        Verdict::InSpec => ("in", "in spec"),
        Verdict::NotJudged => ("out", "NOT JUDGED"),
        Verdict::OutOfSpec => ("out", "OUT OF SPEC"),
    };
    let _ = write!(
        h,
        "<section id=\"verdict\">\n<h2>Spec verdict</h2>\n<p class=\"verdict\">Layer ({}): \
         <b class=\"{class}\">{word}</b> · {} out of spec · {} out-of-spec segment{}</p>\n\
         <p class=\"note\">Spec from {}: {}</p>\n",
        count(findings.beads.len(), "bead"),
        count(out, "bead"),
        findings.defects.len(),
        if findings.defects.len() == 1 { "" } else { "s" },
        escape(&from),
        escape(&describe_spec(spec)),
    );
    if !findings.unchecked.is_empty() {
        let keys: Vec<String> = findings.unchecked.iter().map(|k| format!("spec.{k}")).collect();
        let _ = writeln!(
            h,
            "<p class=\"note\">Not checked (the outputs lack what they need: placement.csv, measure --joints): {}</p>",
            escape(&keys.join(", "))
        );
    }
    // Each bead: its verdict, valid share and defects by kind.
    h.push_str(
        "<table id=\"verdict-beads\">\n<tr><th>bead</th><th>verdict</th><th>frames judged</th><th>valid (%)</th>",
    );
    for kind in DefectKind::ALL {
        let _ = write!(h, "<th>{}</th>", kind.code());
    }
    h.push_str("</tr>\n");
    for b in &findings.beads {
        let (class, word) = if b.in_spec { ("in", "in spec") } else { ("out", "OUT OF SPEC") };
        let share = b.valid_share.map_or("–".to_string(), |s| format!("{:.1}", 100.0 * s));
        let _ =
            write!(h, "<tr><td>{}</td><td class=\"{class}\">{word}</td><td>{}</td><td>{share}</td>", b.bead, b.frames);
        for kind in DefectKind::ALL {
            let _ = write!(h, "<td>{}</td>", b.defects.get(&kind).copied().unwrap_or(0));
        }
        h.push_str("</tr>\n");
    }
    h.push_str("</table>\n");
    if findings.defects.is_empty() {
        h.push_str("<p class=\"note\">No out-of-spec segment.</p>\n</section>\n");
        return;
    }
    // Each segment: where along the bead, how bad, where on the part.
    let columns = [
        "bead",
        "kind",
        "along the bead",
        "time (s)",
        "frames",
        "worst",
        "limit",
        "worst frame",
        "on the part (x, y, z mm)",
    ];
    h.push_str("<h2>Out-of-spec segments</h2>\n<table id=\"verdict-defects\">\n<tr>");
    for c in columns {
        let _ = write!(h, "<th>{}</th>", escape(c));
    }
    h.push_str("</tr>\n");
    let mut unplaced = Vec::new();
    for d in &findings.defects {
        let cells = defect_cells(d);
        h.push_str("<tr>");
        for (k, cell) in cells.iter().enumerate() {
            let class = if k == 1 || k == 8 { " class=\"text\"" } else { "" };
            let _ = write!(h, "<td{class}>{}</td>", escape(cell));
        }
        h.push_str("</tr>\n");
        if !data.placement.is_empty() && defect_mark(data, d) == DefectMark::Unplaced {
            unplaced.push(format!("{} of bead {} at frames {}–{}", d.kind.code(), d.bead, d.start_frame, d.end_frame));
        }
    }
    h.push_str("</table>\n");
    if !unplaced.is_empty() {
        let _ = writeln!(
            h,
            "<p class=\"note\">Not drawn on the placement (no placed point): {}</p>",
            escape(&unplaced.join("; "))
        );
    }
    h.push_str("</section>\n");
}

/// The spec's keys as a line of text.
fn describe_spec(spec: &SpecParams) -> String {
    let mut parts = Vec::new();
    if let (Some(n), Some(t)) = (spec.width_nominal_mm, spec.width_tolerance_mm) {
        parts.push(format!("width {n:.3} ± {t:.3} mm"));
    }
    if let Some(v) = spec.max_width_rate {
        parts.push(format!("width rate ≤ {v} mm/mm"));
    }
    if let Some(v) = spec.max_deviation_mm {
        parts.push(format!("deviation ≤ {v} mm"));
    }
    if let Some(v) = spec.min_valid_share {
        parts.push(format!("valid share ≥ {:.1} %", 100.0 * v));
    }
    if let Some(v) = spec.min_length_mm {
        parts.push(format!("a violation counts from {v} mm"));
    }
    if let Some(v) = spec.min_frames {
        parts.push(format!("or {v} frames"));
    }
    parts.join(", ")
}

/// A segment's cells, in the order of [`verdict_section`]'s columns.
fn defect_cells(d: &DefectRow) -> Vec<String> {
    let along = match (d.start_mm, d.end_mm) {
        (Some(a), Some(b)) => format!("{a:.1}–{b:.1} mm"),
        _ => format!("frames {}–{}", d.start_frame, d.end_frame),
    };
    let unit = |v: f64| match d.kind {
        DefectKind::WidthRate => format!("{v:.3} mm/mm"),
        _ => format!("{v:.3} mm"),
    };
    let place = match (d.worst_x_mm, d.worst_y_mm, d.worst_z_mm) {
        (Some(x), Some(y), Some(z)) => format!("{x:.1}, {y:.1}, {z:.1}"),
        _ => d.reason.as_ref().map_or("–".to_string(), |r| format!("– (mostly {r})")),
    };
    vec![
        d.bead.to_string(),
        d.kind.code().to_string(),
        along,
        format!("{:.2}–{:.2}", d.start_s, d.end_s),
        d.frames.to_string(),
        d.worst.map_or("–".to_string(), unit),
        d.limit.map_or("–".to_string(), unit),
        d.worst_frame.map_or("–".to_string(), |f| f.to_string()),
        place,
    ]
}

fn beads_table(h: &mut String, data: &ReportData) {
    if data.beads.is_empty() {
        return;
    }
    let columns = [
        "bead",
        "start (s)",
        "end (s)",
        "frames",
        "valid (%)",
        "mean width (mm)",
        "std (mm)",
        "first half (mm)",
        "second half (mm)",
        "steady mean (mm)",
        "earlier bead",
    ];
    let rows = data.beads.iter().map(|b| {
        vec![
            b.bead.to_string(),
            format!("{:.2}", b.start_s),
            format!("{:.2}", b.end_s),
            b.frames.to_string(),
            format!("{:.1}", 100.0 * b.valid_frac),
            mm(b.mean_width_mm),
            mm(b.std_width_mm),
            mm(b.first_half_mm),
            mm(b.second_half_mm),
            mm(b.steady_mean_mm),
            BeadSide::code_or_none(b.previous_bead_side).to_string(),
        ]
    });
    table(h, "Beads", &columns, rows);
}

fn layer_table(h: &mut String, data: &ReportData) {
    if data.layer.is_empty() {
        return;
    }
    let columns = [
        "beads",
        "step-over (mm)",
        "std (mm)",
        "frames",
        "width (mm)",
        "step-over / width",
        "flat optimum 0.667 w (mm)",
        "tangent optimum 0.738 w (mm)",
    ];
    let rows = data.layer.iter().map(|r| {
        vec![
            format!("{} → {}", r.previous_bead, r.bead),
            mm(r.step_over_mm),
            mm(r.step_over_std_mm),
            r.n_frames.to_string(),
            mm(r.width_mm),
            mm(r.step_over_ratio),
            mm(r.flat_optimum_mm),
            mm(r.tangent_optimum_mm),
        ]
    });
    table(h, "Step-over between adjacent beads (section 3.2.2)", &columns, rows);
}

fn comparison_table(h: &mut String, data: &ReportData) {
    if data.comparison.is_empty() {
        return;
    }
    let columns = ["section", "macrograph (mm)", "vision (mm)", "std (mm)", "frames", "error (mm)", "error (%)"];
    let rows = data.comparison.iter().map(|c| {
        vec![
            c.section.clone(),
            format!("{:.3}", c.ref_width_mm),
            mm(c.vision_width_mm),
            mm(c.vision_std_mm),
            c.n_frames.to_string(),
            mm(c.error_mm),
            c.error_pct.map_or("–".to_string(), |v| format!("{v:.2}")),
        ]
    });
    table(h, "Macrograph comparison", &columns, rows);
}

/// Up to [`STRIP_FRAMES`] overlays spread over the recording, as inline thumbnails.
fn overlay_strip(h: &mut String, data: &ReportData) -> Result<(), ReportError> {
    if data.overlays.is_empty() {
        return Ok(());
    }
    let n = data.overlays.len();
    let picks: Vec<usize> = if n <= STRIP_FRAMES {
        (0..n).collect()
    } else {
        (0..STRIP_FRAMES).map(|k| k * (n - 1) / (STRIP_FRAMES - 1)).collect()
    };
    h.push_str("<h2>Overlay frames</h2>\n<div class=\"strip\">\n");
    for k in picks {
        let (index, path) = &data.overlays[k];
        let overlay_error = |source| ReportError::Overlay { path: path.clone(), source };
        let image = image::open(path).map_err(overlay_error)?.into_rgb8();
        let height = (image.height() as u64 * THUMB_WIDTH as u64 / image.width().max(1) as u64).max(1) as u32;
        let thumb = image::imageops::resize(&image, THUMB_WIDTH, height, image::imageops::FilterType::Triangle);
        let mut png = Vec::new();
        thumb.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png).map_err(overlay_error)?;
        let caption = match data.width.get(*index) {
            Some(r) => match (r.width_mm, r.valid) {
                (Some(w), 1) => format!("frame {index} · {:.2} s · {w:.3} mm", r.time_s),
                _ => {
                    format!(
                        "frame {index} · {:.2} s · {}",
                        r.time_s,
                        r.reason.as_ref().map_or("–".to_string(), Reason::code)
                    )
                }
            },
            None => format!("frame {index}"),
        };
        let _ = writeln!(
            h,
            "<figure><img alt=\"overlay of frame {index}\" src=\"data:image/png;base64,{}\">\
             <figcaption>{}</figcaption></figure>",
            base64(&png),
            escape(&caption)
        );
    }
    h.push_str("</div>\n");
    Ok(())
}

/// Standard base64 with padding (RFC 4648).
fn base64(bytes: &[u8]) -> String {
    const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [chunk[0], *chunk.get(1).unwrap_or(&0), *chunk.get(2).unwrap_or(&0)];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        for (i, shift) in [18, 12, 6, 0].into_iter().enumerate() {
            if i <= chunk.len() {
                out.push(ALPHABET[((n >> shift) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

/// `1 bead`, `3 beads`.
fn count(n: usize, what: &str) -> String {
    format!("{n} {what}{}", if n == 1 { "" } else { "s" })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_matches_rfc_4648_vectors() {
        for (input, expected) in
            [("", ""), ("f", "Zg=="), ("fo", "Zm8="), ("foo", "Zm9v"), ("foob", "Zm9vYg=="), ("fooba", "Zm9vYmE=")]
        {
            assert_eq!(base64(input.as_bytes()), expected);
        }
        assert_eq!(escape("<a & \"b\">"), "&lt;a &amp; &quot;b&quot;&gt;");
    }
}
