//! A batch: the recordings under a root folder, each one unit of work (`beadscope batch`).
//!
//! A recording is found by its config: a folder holding `beadscope.toml` is a recording's
//! folder, and the recording is
//! - the frames in that folder itself (with `timestamps.csv` beside them, as ever), or
//! - each video, ROS 1 bag or MCAP file in it, or
//! - each sub-folder of frames in it that has no `beadscope.toml` of its own.
//!
//! Beside the config, `joints.csv` (placement), `path.csv` (the planned path) and `macro.csv`
//! (macrograph cuts) are used when present. Each recording's outputs go to
//! `OUT_ROOT/<its path under ROOT>` (a file's without its extension). Hidden folders, the
//! output root and output folders (holding `run.json`) are not searched.

use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::io::sink::set::MANIFEST;

/// The config file that makes a folder a recording's.
pub const CONFIG_NAME: &str = "beadscope.toml";
/// The output root under ROOT when `--out` is not given.
pub const DEFAULT_OUT: &str = "beadscope-out";
/// Extensions of the recording files a batch takes (videos, bags); others are ignored.
const RECORDING_EXTENSIONS: &[&str] =
    &["mp4", "m4v", "mov", "mkv", "avi", "webm", "mpg", "mpeg", "ts", "h264", "264", "bag", "mcap"];

/// One recording of a batch and the files it is measured with.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Recording {
    /// Its path under the root (`/`-separated), the name `batch.csv` gives it.
    pub name: String,
    /// The frame folder, video or bag.
    pub input: PathBuf,
    /// `beadscope.toml`.
    pub config: PathBuf,
    /// `joints.csv`, if beside the config.
    pub joints: Option<PathBuf>,
    /// `path.csv`, if beside the config.
    pub path: Option<PathBuf>,
    /// `macro.csv`, if beside the config.
    pub macro_csv: Option<PathBuf>,
    /// Its output folder.
    pub out: PathBuf,
}

/// Why the recordings of a batch cannot be listed.
#[derive(Debug, thiserror::Error)]
pub enum BatchError {
    /// The root is not a readable folder.
    #[error("batch root {path}: {source}")]
    Root {
        /// The root.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A folder under the root cannot be read.
    #[error("cannot list {path}: {source}")]
    Folder {
        /// The folder.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// Two recordings would write into one output folder.
    #[error("recordings {first} and {second} would share the output folder {out}: rename one")]
    SharedOutput {
        /// The first recording's input.
        first: PathBuf,
        /// The second's.
        second: PathBuf,
        /// The folder.
        out: PathBuf,
    },
}

/// Every recording under `root`, in path order, with outputs under `out_root`.
///
/// # Errors
/// [`BatchError`] when the root or a folder under it cannot be read, or two recordings would
/// share an output folder.
pub fn discover(root: &Path, out_root: &Path) -> Result<Vec<Recording>, BatchError> {
    let meta = std::fs::metadata(root).map_err(|source| BatchError::Root { path: root.to_path_buf(), source })?;
    if !meta.is_dir() {
        let source = std::io::Error::new(std::io::ErrorKind::NotADirectory, "not a folder");
        return Err(BatchError::Root { path: root.to_path_buf(), source });
    }
    let skip_out = std::fs::canonicalize(out_root).ok();
    let mut found = Vec::new();
    walk(root, root, skip_out.as_deref(), out_root, &mut found)?;
    for (i, a) in found.iter().enumerate() {
        if let Some(b) = found[i + 1..].iter().find(|b| b.out == a.out) {
            return Err(BatchError::SharedOutput {
                first: a.input.clone(),
                second: b.input.clone(),
                out: a.out.clone(),
            });
        }
    }
    Ok(found)
}

/// The entries of a folder, sorted by name.
fn entries(dir: &Path) -> Result<Vec<(PathBuf, bool)>, BatchError> {
    let err = |source| BatchError::Folder { path: dir.to_path_buf(), source };
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).map_err(err)? {
        let e = e.map_err(err)?;
        let path = e.path();
        // Through symbolic links: a link to a recording is a recording.
        let is_dir = std::fs::metadata(&path).is_ok_and(|m| m.is_dir());
        out.push((path, is_dir));
    }
    out.sort();
    Ok(out)
}

fn holds_frames(entries: &[(PathBuf, bool)]) -> bool {
    entries.iter().any(|(p, is_dir)| {
        !is_dir && p.file_name().and_then(|n| n.to_str()).is_some_and(crate::io::source::folder::is_frame_name)
    })
}

fn is_recording_file(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| RECORDING_EXTENSIONS.contains(&e.to_ascii_lowercase().as_str()))
}

fn hidden(path: &Path) -> bool {
    path.file_name().and_then(|n| n.to_str()).is_some_and(|n| n.starts_with('.'))
}

/// `path` under `root`, `/`-separated (the root itself: its own name).
fn name_under(root: &Path, path: &Path) -> String {
    let rel = path.strip_prefix(root).unwrap_or(path);
    let parts: Vec<String> = rel.components().map(|c| c.as_os_str().to_string_lossy().into_owned()).collect();
    if parts.is_empty() {
        root.file_name().map_or_else(|| ".".to_string(), |n| n.to_string_lossy().into_owned())
    } else {
        parts.join("/")
    }
}

fn walk(
    root: &Path,
    dir: &Path,
    skip: Option<&Path>,
    out_root: &Path,
    found: &mut Vec<Recording>,
) -> Result<(), BatchError> {
    let list = entries(dir)?;
    let config = dir.join(CONFIG_NAME);
    let own_config = list.iter().any(|(p, is_dir)| !is_dir && p == &config);
    let beside = |name: &str| Some(dir.join(name)).filter(|p| p.is_file());
    let mut consumed: Vec<&Path> = Vec::new();
    if own_config {
        let recording = |input: PathBuf, name: String| Recording {
            out: out_root.join(&name),
            name,
            input,
            config: config.clone(),
            joints: beside("joints.csv"),
            path: beside("path.csv"),
            macro_csv: beside("macro.csv"),
        };
        if holds_frames(&list) {
            found.push(recording(dir.to_path_buf(), name_under(root, dir)));
        }
        for (p, is_dir) in &list {
            if hidden(p) {
                continue;
            }
            if !is_dir && is_recording_file(p) {
                let stem = p.with_extension("");
                found.push(recording(p.clone(), name_under(root, &stem)));
            } else if *is_dir && !p.join(CONFIG_NAME).exists() && !p.join(MANIFEST).exists() {
                let sub = entries(p)?;
                if holds_frames(&sub) && !is_output_root(p, skip) {
                    found.push(recording(p.clone(), name_under(root, p)));
                    consumed.push(p);
                }
            }
        }
    }
    for (p, is_dir) in &list {
        if !is_dir
            || hidden(p)
            || consumed.contains(&p.as_path())
            || is_output_root(p, skip)
            || p.join(MANIFEST).exists()
        {
            continue;
        }
        walk(root, p, skip, out_root, found)?;
    }
    Ok(())
}

fn is_output_root(path: &Path, skip: Option<&Path>) -> bool {
    skip.is_some_and(|s| std::fs::canonicalize(path).is_ok_and(|c| c == s))
}

/// The `beadscope measure` arguments of one recording (after the program name), as `batch
/// --plan` prints them for a scheduler.
pub fn measure_args(rec: &Recording) -> Vec<String> {
    let s = |p: &Path| p.to_string_lossy().into_owned();
    let mut args =
        vec!["measure".to_string(), s(&rec.input), "--config".into(), s(&rec.config), "--out".into(), s(&rec.out)];
    if let Some(j) = &rec.joints {
        args.extend(["--joints".to_string(), s(j)]);
    }
    if let Some(p) = &rec.path {
        args.extend(["--path".to_string(), s(p)]);
    }
    args.push("--quiet".into());
    args
}

/// `arg` quoted for a POSIX shell where it needs it.
pub fn shell_quote(arg: &str) -> String {
    let plain = !arg.is_empty() && arg.chars().all(|c| c.is_ascii_alphanumeric() || "_./-=:,+@%".contains(c));
    if plain {
        arg.to_string()
    } else {
        format!("'{}'", arg.replace('\'', r"'\''"))
    }
}

/// How a recording of a batch ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum BatchStatus {
    /// Measured, every frame read.
    Ok,
    /// Measured, but some frames could not be read or some cuts not matched.
    SomeFailed,
    /// The recording could not be measured.
    Failed,
    /// Its outputs were complete and newer than its inputs and config: not redone.
    Skipped,
}

/// One row of `batch.csv`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BatchRow {
    /// The recording's path under the root.
    pub recording: String,
    /// `folder`, `video`, `ros1_bag` or `mcap`.
    pub input_kind: Option<&'static str>,
    /// Frames measured.
    pub frames: Option<u64>,
    /// Share of the frames that are valid, 0 to 1.
    pub valid_share: Option<f64>,
    /// Mean of the filtered width over the valid frames, mm.
    pub width_filtered_mean_mm: Option<f64>,
    /// Its sample standard deviation, mm.
    pub width_filtered_std_mm: Option<f64>,
    /// How it ended.
    pub status: BatchStatus,
    /// What failed (empty when nothing did).
    pub error: String,
    /// Its output folder.
    pub out: String,
}

impl BatchRow {
    /// The row of a recording whose set's manifest summary is `summary`.
    pub fn from_summary(
        rec: &Recording,
        kind: Option<&'static str>,
        summary: &serde_json::Value,
        status: BatchStatus,
    ) -> Self {
        let frames = summary.get("frames").and_then(serde_json::Value::as_u64);
        let valid = summary.get("valid").and_then(serde_json::Value::as_u64);
        BatchRow {
            recording: rec.name.clone(),
            input_kind: kind,
            frames,
            valid_share: match (valid, frames) {
                (Some(v), Some(f)) if f > 0 => Some(v as f64 / f as f64),
                _ => None,
            },
            width_filtered_mean_mm: summary.get("width_filtered_mean_mm").and_then(serde_json::Value::as_f64),
            width_filtered_std_mm: summary.get("width_filtered_std_mm").and_then(serde_json::Value::as_f64),
            status,
            error: String::new(),
            out: rec.out.to_string_lossy().into_owned(),
        }
    }

    /// The row of a recording that failed with `error`.
    pub fn failed(rec: &Recording, kind: Option<&'static str>, error: String) -> Self {
        BatchRow {
            recording: rec.name.clone(),
            input_kind: kind,
            frames: None,
            valid_share: None,
            width_filtered_mean_mm: None,
            width_filtered_std_mm: None,
            status: BatchStatus::Failed,
            error: error.split_whitespace().collect::<Vec<_>>().join(" "),
            out: rec.out.to_string_lossy().into_owned(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn touch(p: &Path) {
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(p, b"x").unwrap();
    }

    #[test]
    fn recordings_are_found_by_their_config() {
        let dir = tempfile::tempdir().unwrap();
        let root = dir.path().join("root");
        touch(&root.join("a/beadscope.toml"));
        touch(&root.join("a/frame_0001.png"));
        touch(&root.join("a/joints.csv"));
        touch(&root.join("b/beadscope.toml"));
        touch(&root.join("b/run1.mp4"));
        touch(&root.join("b/run2.bag"));
        touch(&root.join("b/notes.txt"));
        touch(&root.join("b/frames/f_001.tif"));
        touch(&root.join("c/frame_1.png")); // no config: not a recording
        touch(&root.join(".hidden/beadscope.toml"));
        touch(&root.join(".hidden/f_1.png"));
        touch(&root.join("beadscope-out/a/run.json"));
        let out = root.join(DEFAULT_OUT);
        let found = discover(&root, &out).unwrap();
        let names: Vec<&str> = found.iter().map(|r| r.name.as_str()).collect();
        assert_eq!(names, ["a", "b/frames", "b/run1", "b/run2"]);
        assert_eq!(found[0].joints, Some(root.join("a/joints.csv")));
        assert_eq!(found[1].joints, None);
        assert_eq!(found[2].out, out.join("b/run1"));
        assert_eq!(found[2].config, root.join("b/beadscope.toml"));
    }

    #[test]
    fn two_recordings_sharing_an_output_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        touch(&dir.path().join("beadscope.toml"));
        touch(&dir.path().join("r.mp4"));
        touch(&dir.path().join("r.bag"));
        let err = discover(dir.path(), &dir.path().join("o")).unwrap_err();
        assert!(err.to_string().contains("share the output folder"), "{err}");
    }

    #[test]
    fn a_missing_root_is_named() {
        let err = discover(Path::new("/no/such/root"), Path::new("/tmp/o")).unwrap_err();
        assert!(err.to_string().contains("/no/such/root"), "{err}");
    }

    #[test]
    fn arguments_are_quoted_only_where_needed() {
        assert_eq!(shell_quote("a/b_c.mp4"), "a/b_c.mp4");
        assert_eq!(shell_quote("my run"), "'my run'");
        assert_eq!(shell_quote("it's"), r"'it'\''s'");
        assert_eq!(shell_quote(""), "''");
    }
}
