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
//! | `width_spec` | with a spec: width against distance along each bead (or time), the spec's band, the out-of-spec segments | |
//! | `width_time` | raw and filtered width against time, per bead, macrograph cuts, bead boundaries | Figures 7.5, 7.8 to 7.12 |
//! | `valid_share` | share of valid frames over a sliding second, per bead | |
//! | `placement_xy` | placed centerline in the x–y plane, planned path, EKF estimate, defects where they lie | Figures 7.21, 7.22 |
//! | `deviation` | centerline off the path against distance along it | |
//!
//! With a spec (the one the run's config held, recorded in `run.json`'s `spec.*` options, or a
//! spec file given to the report) the page opens with the verdict: each bead's and the layer's,
//! judged by [`judge_files`] on the set's `width.csv` and `placement.csv` as `beadscope check`
//! judges them, and the out-of-spec segments listed.
//!
//! Text in the PNGs is drawn with a bundled font (DejaVu Sans, `assets/fonts/`), so no system
//! font library is needed.

mod html;
mod plots;

use std::path::{Path, PathBuf};

use crate::base::table::{read_rows, TableError};
use crate::config::spec::SpecParams;
use crate::config::ConfigError;
use crate::io::sink::set::Manifest;
use crate::io::{SetError, SinkError};
use crate::kinematics::placement::{PlacementRow, Polyline};
use crate::kinematics::PlannedPathError;
use crate::layer::beads::{BeadRow, LayerRow};
use crate::quality::macrograph::ComparisonRow;
use crate::recording::defects::{judge_files, SpecFindings};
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
    /// The folder's set is incomplete or changed since its run (`run.json`).
    #[error(transparent)]
    Set(#[from] SetError),
    /// The report could not be added to the folder's set.
    #[error(transparent)]
    Sink(#[from] SinkError),
    /// The spec file given to the report cannot be read or is not a valid `[spec]` table.
    #[error(transparent)]
    Spec(#[from] ConfigError),
    /// The run's manifest records a spec (`spec.*` options) that does not read back.
    #[error("{path}: its spec.* options do not read back as a [spec] table")]
    RunSpec {
        /// The manifest, `OUT_DIR/run.json`.
        path: PathBuf,
    },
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
    /// The set's manifest, when read from a folder: the report is added to the set.
    pub manifest: Option<Manifest>,
    /// The spec the run is judged by and its verdict, when there is a spec.
    pub spec: Option<SpecVerdict>,
}

/// Where the report's spec comes from.
#[derive(Clone, Debug, PartialEq)]
pub enum SpecSource {
    /// The run's config, as its manifest records it (`run.json` `spec.*` options).
    Run,
    /// A spec file given to the report.
    File(PathBuf),
}

/// A spec and the run's verdict by it.
#[derive(Clone, Debug, PartialEq)]
pub struct SpecVerdict {
    /// The spec (not empty).
    pub spec: SpecParams,
    /// Where it comes from.
    pub source: SpecSource,
    /// Every out-of-spec segment and each bead's verdict ([`judge_files`]).
    pub findings: SpecFindings,
}

impl ReportData {
    /// Reads `out_dir`'s CSVs and overlay list; `planned_path` is a path CSV (`x_mm,y_mm`);
    /// `spec_file` a TOML file with a `[spec]` table ([`SpecParams::load`]) to judge the run
    /// by instead of the spec its config held.
    ///
    /// # Errors
    /// [`ReportError::NoWidth`] without `width.csv`; [`ReportError::Table`] or
    /// [`ReportError::PlannedPath`] naming the file (and row) that cannot be read;
    /// [`ReportError::Spec`] for a spec file that is not a valid `[spec]` table,
    /// [`ReportError::RunSpec`] when the run's recorded spec does not read back.
    pub fn load(
        out_dir: &Path,
        planned_path: Option<&Path>,
        spec_file: Option<&Path>,
    ) -> Result<ReportData, ReportError> {
        // The spec file first: a bad one is an error whatever the outputs.
        let given =
            spec_file.map(|p| SpecParams::load(p).map(|s| (s, SpecSource::File(p.to_path_buf())))).transpose()?;
        let manifest = match Manifest::open(out_dir) {
            Err(SetError::NoManifest { .. }) if !out_dir.join("width.csv").is_file() => {
                return Err(ReportError::NoWidth { out_dir: out_dir.to_path_buf() })
            }
            other => other?,
        };
        let Some(width_path) = manifest.trusted(out_dir, "width.csv")? else {
            return Err(ReportError::NoWidth { out_dir: out_dir.to_path_buf() });
        };
        // A CSV of the set, or no rows when the set has none.
        fn rows<T: serde::de::DeserializeOwned>(
            m: &Manifest,
            out_dir: &Path,
            name: &str,
        ) -> Result<Vec<T>, ReportError> {
            match m.trusted(out_dir, name)? {
                Some(path) => Ok(read_rows(&path)?),
                None => Ok(Vec::new()),
            }
        }
        let mut overlays: Vec<(usize, PathBuf)> = match manifest.trusted(out_dir, "overlay")? {
            Some(dir) => std::fs::read_dir(dir)
                .map_err(|source| ReportError::Io { path: out_dir.join("overlay"), source })?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter_map(|p| {
                    let name = p.file_name()?.to_str()?;
                    let index = name.strip_prefix("overlay_")?.strip_suffix(".png")?.parse().ok()?;
                    Some((index, p))
                })
                .collect(),
            None => Vec::new(),
        };
        overlays.sort();
        let spec = match given {
            Some(given) => Some(given),
            None => {
                let spec = SpecParams::from_options(&manifest.options)
                    .ok_or_else(|| ReportError::RunSpec { path: out_dir.join("run.json") })?;
                Some((spec, SpecSource::Run))
            }
        };
        let spec = match spec.filter(|(s, _)| !s.is_empty()) {
            Some((spec, source)) => {
                let placement = manifest.trusted(out_dir, "placement.csv")?;
                let findings = judge_files(&width_path, placement.as_deref(), spec)?;
                Some(SpecVerdict { spec, source, findings })
            }
            None => None,
        };
        Ok(ReportData {
            out_dir: out_dir.to_path_buf(),
            width: read_rows(&width_path)?,
            beads: rows(&manifest, out_dir, "beads.csv")?,
            placement: rows(&manifest, out_dir, "placement.csv")?,
            layer: rows(&manifest, out_dir, "layer.csv")?,
            comparison: rows(&manifest, out_dir, "comparison.csv")?,
            planned_path: planned_path.map(Polyline::read_csv).transpose()?,
            overlays,
            manifest: Some(manifest),
            spec,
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
    let rendered = plots::render_all(data)?;
    let page = html::page(data, &rendered)?;
    let names: Vec<&str> = rendered.iter().map(|p| p.name).collect();
    let files = names
        .iter()
        .map(|n| (data.out_dir.join(format!("report/{n}.svg")), data.out_dir.join(format!("report/{n}.png"))))
        .collect();
    let write = |at: &dyn Fn(&str) -> PathBuf| -> Result<(), ReportError> {
        let dir = at("report");
        std::fs::create_dir_all(&dir).map_err(|source| ReportError::Io { path: dir.clone(), source })?;
        for plot in &rendered {
            write_file(&dir.join(format!("{}.svg", plot.name)), plot.svg.as_bytes())?;
            write_file(&dir.join(format!("{}.png", plot.name)), &plot.png)?;
        }
        write_file(&at("report.html"), page.as_bytes())
    };
    match &data.manifest {
        Some(manifest) => {
            manifest.amend(&data.out_dir, |staging| {
                write(&|name| staging.path(name))?;
                staging.add("report", None)?;
                staging.add("report.html", None).map_err(ReportError::from)
            })?;
        }
        None => write(&|name| data.out_dir.join(name))?,
    }
    Ok(ReportOutput { html: data.out_dir.join("report.html"), plots: files })
}

fn write_file(path: &Path, bytes: &[u8]) -> Result<(), ReportError> {
    std::fs::write(path, bytes).map_err(|source| ReportError::Io { path: path.to_path_buf(), source })
}
