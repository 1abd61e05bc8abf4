//! `beadscope report OUT_DIR`: one self-contained HTML page of a measured recording, and each
//! of its plots as SVG and PNG.
//!
//! It reads what `measure` (and `compare`) wrote into `OUT_DIR`: `width.csv` (required),
//! `beads.csv`, `placement.csv`, `layer.csv`, `comparison.csv` and `overlay/*.png` when they
//! are there, and optionally the planned path. It writes `OUT_DIR/report.html` (plots as
//! inline SVG, overlay frames as inline PNG, no script and no network) and
//! `OUT_DIR/report/<plot>.svg` and `.png`:
//!
//! | plot | shows | dissertation |
//! |---|---|---|
//! | `width_time` | raw and filtered width against time, per bead, macrograph cuts, bead boundaries | Figures 7.5, 7.8 to 7.12 |
//! | `valid_share` | share of valid frames over a sliding second, per bead | |
//! | `placement_xy` | placed centerline in the x–y plane, planned path, EKF estimate | Figures 7.21, 7.22 |
//! | `deviation` | centerline off the path against distance along it | |
//!
//! Text in the PNGs is drawn with a bundled font (DejaVu Sans, `assets/fonts/`), so no system
//! font library is needed.

mod html;
mod plots;

use std::path::{Path, PathBuf};

use crate::base::table::{read_rows, TableError};
use crate::kinematics::placement::{PlacementRow, Polyline};
use crate::kinematics::PlannedPathError;
use crate::layer::beads::{BeadRow, LayerRow};
use crate::quality::macrograph::ComparisonRow;
use crate::recording::WidthRow;

/// Why the report could not be made.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// The folder has no `width.csv`, the one input the report needs.
    #[error("{out_dir} has no width.csv: run `beadscope measure … --out {out_dir}` first")]
    NoWidth {
        /// The folder.
        out_dir: PathBuf,
    },
    /// An output CSV that cannot be read: the file and the row.
    #[error(transparent)]
    Table(#[from] TableError),
    /// The planned path cannot be read.
    #[error(transparent)]
    PlannedPath(#[from] PlannedPathError),
    /// An overlay frame that cannot be read or shrunk.
    #[error("overlay {path}: {source}")]
    Overlay {
        /// The frame.
        path: PathBuf,
        /// The image error.
        source: image::ImageError,
    },
    /// The bundled font does not load, so the PNGs cannot show text.
    #[error("plot font: the bundled font does not load")]
    Font,
    /// A plot could not be drawn.
    #[error("plot {plot}: {source}")]
    Draw {
        /// The plot's name.
        plot: &'static str,
        /// The drawing backend's error.
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// A plot's pixels do not fill its PNG.
    #[error("plot {plot}: PNG buffer size")]
    PngBuffer {
        /// The plot's name.
        plot: &'static str,
    },
    /// A plot's PNG could not be encoded.
    #[error("plot {plot}: {source}")]
    Png {
        /// The plot's name.
        plot: &'static str,
        /// The encoder's error.
        source: image::ImageError,
    },
    /// An output file could not be written.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
}

/// Everything the report shows, as read from an output folder.
#[derive(Clone, Debug, Default)]
pub struct ReportData {
    /// The folder.
    pub out_dir: PathBuf,
    /// `width.csv`.
    pub width: Vec<WidthRow>,
    /// `beads.csv` (empty if absent).
    pub beads: Vec<BeadRow>,
    /// `placement.csv` (empty if absent).
    pub placement: Vec<PlacementRow>,
    /// `layer.csv` (empty if absent).
    pub layer: Vec<LayerRow>,
    /// `comparison.csv` (empty if absent).
    pub comparison: Vec<ComparisonRow>,
    /// The planned path, if given.
    pub planned_path: Option<Polyline>,
    /// Overlay frames: index and file.
    pub overlays: Vec<(usize, PathBuf)>,
}

impl ReportData {
    /// Reads `out_dir`'s CSVs and overlay list; `planned_path` is a path CSV (`x_mm,y_mm`).
    ///
    /// # Errors
    /// [`ReportError::NoWidth`] without `width.csv`; [`ReportError::Table`] or
    /// [`ReportError::PlannedPath`] naming the file (and row) that cannot be read.
    pub fn load(out_dir: &Path, planned_path: Option<&Path>) -> Result<ReportData, ReportError> {
        let width_path = out_dir.join("width.csv");
        if !width_path.is_file() {
            return Err(ReportError::NoWidth { out_dir: out_dir.to_path_buf() });
        }
        // A CSV that may be missing: no rows then.
        fn rows<T: serde::de::DeserializeOwned>(out_dir: &Path, name: &str) -> Result<Vec<T>, ReportError> {
            let path = out_dir.join(name);
            if path.is_file() {
                Ok(read_rows(&path)?)
            } else {
                Ok(Vec::new())
            }
        }
        let mut overlays: Vec<(usize, PathBuf)> = match std::fs::read_dir(out_dir.join("overlay")) {
            Ok(dir) => dir
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter_map(|p| {
                    let name = p.file_name()?.to_str()?;
                    let index = name.strip_prefix("overlay_")?.strip_suffix(".png")?.parse().ok()?;
                    Some((index, p))
                })
                .collect(),
            Err(_) => Vec::new(),
        };
        overlays.sort();
        Ok(ReportData {
            out_dir: out_dir.to_path_buf(),
            width: read_rows(&width_path)?,
            beads: rows(out_dir, "beads.csv")?,
            placement: rows(out_dir, "placement.csv")?,
            layer: rows(out_dir, "layer.csv")?,
            comparison: rows(out_dir, "comparison.csv")?,
            planned_path: planned_path.map(Polyline::read_csv).transpose()?,
            overlays,
        })
    }
}

/// What [`write_report`] wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct ReportOutput {
    /// `OUT_DIR/report.html`.
    pub html: PathBuf,
    /// Each plot's SVG and PNG.
    pub plots: Vec<(PathBuf, PathBuf)>,
}

/// Draws every plot the data allows and writes the page.
///
/// # Errors
/// [`ReportError`] when a plot cannot be drawn or a file written.
pub fn write_report(data: &ReportData) -> Result<ReportOutput, ReportError> {
    let dir = data.out_dir.join("report");
    std::fs::create_dir_all(&dir).map_err(|source| ReportError::Io { path: dir.clone(), source })?;
    let rendered = plots::render_all(data)?;
    let mut files = Vec::new();
    for plot in &rendered {
        let svg = dir.join(format!("{}.svg", plot.name));
        let png = dir.join(format!("{}.png", plot.name));
        write_file(&svg, plot.svg.as_bytes())?;
        write_file(&png, &plot.png)?;
        files.push((svg, png));
    }
    let page = html::page(data, &rendered)?;
    let html_path = data.out_dir.join("report.html");
    write_file(&html_path, page.as_bytes())?;
    Ok(ReportOutput { html: html_path, plots: files })
}

fn write_file(path: &Path, bytes: &[u8]) -> Result<(), ReportError> {
    std::fs::write(path, bytes).map_err(|source| ReportError::Io { path: path.to_path_buf(), source })
}
