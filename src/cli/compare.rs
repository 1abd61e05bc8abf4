//! `beadscope compare`.

use beadscope::base::table::read_rows;
use beadscope::io::sink::set::Manifest;
use beadscope::kinematics::placement::PlacementRow;
use beadscope::quality::macrograph::{compare, frame_distances, read_macro, MacroCut};
use beadscope::recording::WidthRow;

use super::CompareArgs;

/// A run's widths with each frame's distance along the bead, and the macrograph cuts: what
/// `compare` and `calibrate` take.
pub(super) struct CutInputs {
    /// The run's output folder.
    pub out_dir: std::path::PathBuf,
    /// Its set.
    pub manifest: Manifest,
    /// `width.csv`.
    pub width: Vec<WidthRow>,
    /// Whether the distances come from `placement.csv`.
    pub placed: bool,
    /// Each frame's distance along the bead, mm.
    pub distances: Vec<Option<f64>>,
    /// The cuts.
    pub cuts: Vec<MacroCut>,
}

/// Checks `--window-mm` and `--travel-speed-mm-s`, opens the set of `width` (a run's
/// `width.csv`), reads its widths and placement as the manifest names them, and the cuts.
pub(super) fn cut_inputs(
    width: &std::path::Path,
    macro_csv: &std::path::Path,
    window_mm: f64,
    travel_speed_mm_s: Option<f64>,
) -> anyhow::Result<CutInputs> {
    anyhow::ensure!(window_mm > 0.0 && window_mm.is_finite(), "--window-mm {window_mm}: must be positive");
    if let Some(v) = travel_speed_mm_s {
        anyhow::ensure!(v > 0.0 && v.is_finite(), "--travel-speed-mm-s {v}: must be positive");
    }
    let out_dir = match width.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => std::path::Path::new("."),
    };
    // Only the files of the run's set, as its manifest names them.
    let manifest = Manifest::open(out_dir)?;
    anyhow::ensure!(
        width.file_name().is_some_and(|n| n == "width.csv") && manifest.entry("width.csv").is_some(),
        "{}: --width must be the width.csv of a run's output folder",
        width.display()
    );
    let width_path = manifest.trusted(out_dir, "width.csv")?.unwrap_or_else(|| width.to_path_buf());
    let rows: Vec<WidthRow> = read_rows(&width_path)?;
    let placement: Option<Vec<PlacementRow>> = match manifest.trusted(out_dir, "placement.csv")? {
        Some(path) => Some(read_rows(&path)?),
        None => None,
    };
    let cuts = read_macro(macro_csv)?;
    // The window is a length along the bead, for cuts given by time as well.
    anyhow::ensure!(
        placement.is_some() || travel_speed_mm_s.is_some(),
        "the {window_mm} mm window needs distances along the bead: {} (measure --joints) or --travel-speed-mm-s",
        out_dir.join("placement.csv").display()
    );
    let distances = frame_distances(&rows, placement.as_deref(), travel_speed_mm_s);
    Ok(CutInputs {
        out_dir: out_dir.to_path_buf(),
        manifest,
        width: rows,
        placed: placement.is_some(),
        distances,
        cuts,
    })
}

/// Writes comparison.csv beside width.csv and prints a summary.
pub fn run(args: &CompareArgs) -> anyhow::Result<super::Status> {
    let CutInputs { out_dir, manifest, width, distances, cuts, .. } =
        cut_inputs(&args.width, &args.macro_csv, args.window_mm, args.travel_speed_mm_s)?;
    let out_dir = out_dir.as_path();
    let (rows, summary) = compare(&width, &distances, &cuts, args.window_mm);
    let out = out_dir.join("comparison.csv");
    manifest.amend(out_dir, |staging| {
        beadscope::io::sink::csv::write_all(&staging.path("comparison.csv"), &rows)?;
        staging.add("comparison.csv", Some(rows.len() as u64))
    })?;
    for u in &summary.unmatched {
        eprintln!("warning: {}: cut {} is not matched: {}", args.macro_csv.display(), u.section, u.why);
    }
    let status = if summary.unmatched.is_empty() { super::Status::AllGood } else { super::Status::SomeFailed };
    if args.quiet {
        return Ok(status);
    }
    println!(" section   macrograph mm   vision mm (± sd, frames)   error mm   error %");
    for r in &rows {
        match (r.vision_width_mm, r.error_mm, r.error_pct) {
            (Some(v), Some(e), Some(p)) => println!(
                " {:<9} {:>13.3}   {:>9.3} (± {:.3}, {:>3})     {:>+8.3}   {:>+7.2}",
                r.section,
                r.ref_width_mm,
                v,
                r.vision_std_mm.unwrap_or(0.0),
                r.n_frames,
                e,
                p
            ),
            _ => println!(
                " {:<9} {:>13.3}   no valid frame within {} mm",
                r.section,
                r.ref_width_mm,
                args.window_mm / 2.0
            ),
        }
    }
    if let (Some(mae), Some((sec, big)), Some(pct)) =
        (summary.mean_abs_error_mm, &summary.largest_error, summary.mean_abs_error_pct)
    {
        println!("mean |error| {mae:.3} mm ({pct:.2} %), largest {:.3} mm at section {sec}", big.abs());
    }
    if summary.without_frames > 0 {
        println!("{} cut(s) without valid frames in their window", summary.without_frames);
    }
    println!("wrote {}", out.display());
    Ok(status)
}
