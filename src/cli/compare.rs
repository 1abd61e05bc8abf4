//! `beadscope compare`.

use beadscope::base::table::read_rows;
use beadscope::io::sink::set::Manifest;
use beadscope::kinematics::placement::PlacementRow;
use beadscope::quality::macrograph::{compare, frame_distances, read_macro};
use beadscope::recording::WidthRow;

use super::CompareArgs;

/// Writes comparison.csv beside width.csv and prints a summary.
pub fn run(args: &CompareArgs) -> anyhow::Result<super::Status> {
    anyhow::ensure!(
        args.window_mm > 0.0 && args.window_mm.is_finite(),
        "--window-mm {}: must be positive",
        args.window_mm
    );
    if let Some(v) = args.travel_speed_mm_s {
        anyhow::ensure!(v > 0.0 && v.is_finite(), "--travel-speed-mm-s {v}: must be positive");
    }
    let out_dir = match args.width.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => std::path::Path::new("."),
    };
    // Only the files of the run's set, as its manifest names them.
    let manifest = Manifest::open(out_dir)?;
    anyhow::ensure!(
        args.width.file_name().is_some_and(|n| n == "width.csv") && manifest.entry("width.csv").is_some(),
        "{}: --width must be the width.csv of a run's output folder",
        args.width.display()
    );
    let width_path = manifest.trusted(out_dir, "width.csv")?.unwrap_or_else(|| args.width.clone());
    let width: Vec<WidthRow> = read_rows(&width_path)?;
    let placement_path = out_dir.join("placement.csv");
    let placement: Option<Vec<PlacementRow>> = match manifest.trusted(out_dir, "placement.csv")? {
        Some(path) => Some(read_rows(&path)?),
        None => None,
    };
    let cuts = read_macro(&args.macro_csv)?;
    // The window is a length along the bead, for cuts given by time as well.
    anyhow::ensure!(
        placement.is_some() || args.travel_speed_mm_s.is_some(),
        "the {} mm window needs distances along the bead: {} (measure --joints) or --travel-speed-mm-s",
        args.window_mm,
        placement_path.display()
    );
    let distances = frame_distances(&width, placement.as_deref(), args.travel_speed_mm_s);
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
