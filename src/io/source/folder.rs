//! A folder of png or tiff frames ([`FolderSource`]), with times from `timestamps.csv` or a
//! frame rate.

use std::path::{Path, PathBuf};

use crate::io::source::{FrameData, FrameRef, FrameSource};
use crate::io::SourceError;

/// A folder of `.png`, `.tif` or `.tiff` frames, sorted by the number in their names, with
/// times from `timestamps.csv` beside them or from a frame rate.
#[derive(Debug)]
pub struct FolderSource {
    frames: Vec<FrameRef>,
    next: usize,
    size: (u32, u32),
}

/// How frame times are found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FrameTiming {
    /// `timestamps.csv` if present, else this rate, frames/s.
    TimestampsOr(f64),
    /// This rate, frames/s, even if `timestamps.csv` exists.
    Fps(f64),
}

/// The name of the optional timestamps file in a frames folder.
pub const TIMESTAMPS_FILE: &str = "timestamps.csv";

impl FolderSource {
    /// Lists `dir`, sorts the frames, reads their times and checks that all headers agree on
    /// one frame size (frames whose header cannot be read are kept: their rows will say why).
    ///
    /// # Errors
    /// [`SourceError`] for a missing folder, a folder without frames, a bad
    /// `timestamps.csv`, frames of different sizes, or no readable frame at all.
    pub fn open(dir: &Path, timing: FrameTiming) -> Result<FolderSource, SourceError> {
        let (frames, _) = list(dir, timing)?;
        let size = common_size(dir, &frames)?;
        Ok(FolderSource { frames, next: 0, size })
    }
}

/// The folder's frames in order with their times, and where the times came from.
fn list(dir: &Path, timing: FrameTiming) -> Result<(Vec<FrameRef>, String), SourceError> {
    let meta =
        std::fs::metadata(dir).map_err(|e| SourceError::Folder { path: dir.to_path_buf(), reason: e.to_string() })?;
    if !meta.is_dir() {
        return Err(SourceError::Folder { path: dir.to_path_buf(), reason: "not a folder".into() });
    }
    let entries = std::fs::read_dir(dir).map_err(|source| SourceError::Io { path: dir.to_path_buf(), source })?;
    let mut files: Vec<(String, PathBuf)> = Vec::new();
    for entry in entries {
        let entry = entry.map_err(|source| SourceError::Io { path: dir.to_path_buf(), source })?;
        let path = entry.path();
        let Some(name) = path.file_name().and_then(|n| n.to_str()).map(str::to_string) else {
            continue;
        };
        if is_frame_name(&name) && path.is_file() {
            files.push((name, path));
        }
    }
    if files.is_empty() {
        return Err(SourceError::NoFrames(dir.to_path_buf()));
    }
    files.sort_by_cached_key(|f| natural_key(&f.0));

    let ts_path = dir.join(TIMESTAMPS_FILE);
    let (times, timing_name): (Vec<f64>, String) = match timing {
        FrameTiming::TimestampsOr(_) if ts_path.is_file() => {
            let map = read_timestamps(&ts_path)?;
            let mut times = Vec::with_capacity(files.len());
            for (name, _) in &files {
                match map.get(name.as_str()) {
                    Some(&t) => times.push(t),
                    None => return Err(SourceError::MissingTimestamp { path: ts_path.clone(), file: name.clone() }),
                }
            }
            (times, TIMESTAMPS_FILE.to_string())
        }
        FrameTiming::TimestampsOr(fps) | FrameTiming::Fps(fps) => {
            ((0..files.len()).map(|i| i as f64 / fps).collect(), format!("{fps} frames/s"))
        }
    };

    let frames: Vec<FrameRef> = files
        .into_iter()
        .zip(times)
        .enumerate()
        .map(|(index, ((name, path), time_s))| FrameRef::new(index, name, time_s, FrameData::File(path)))
        .collect();
    Ok((frames, timing_name))
}

/// Reads every header in parallel; all readable ones must agree.
fn common_size(dir: &Path, frames: &[FrameRef]) -> Result<(u32, u32), SourceError> {
    use rayon::prelude::*;
    let sizes: Vec<Result<(u32, u32), crate::io::FrameError>> = frames.par_iter().map(FrameRef::dimensions).collect();
    let Some((first_i, &first)) = sizes.iter().enumerate().find_map(|(i, s)| s.as_ref().ok().map(|s| (i, s))) else {
        let first = match sizes.first() {
            Some(Err(e)) => format!("{}: {e}", frames[0].name),
            _ => String::new(),
        };
        return Err(SourceError::NoReadableFrame { path: dir.to_path_buf(), count: frames.len(), first });
    };
    for (i, s) in sizes.iter().enumerate() {
        if let Ok(s) = s {
            if *s != first {
                return Err(SourceError::SizeMismatch {
                    file: frames[i].name.clone(),
                    width: s.0,
                    height: s.1,
                    first_file: frames[first_i].name.clone(),
                    first_width: first.0,
                    first_height: first.1,
                });
            }
        }
    }
    Ok(first)
}

impl FrameSource for FolderSource {
    fn len_hint(&self) -> Option<usize> {
        Some(self.frames.len())
    }

    fn frame_size(&self) -> (u32, u32) {
        self.size
    }

    fn next_batch(&mut self, max: usize) -> Result<Vec<FrameRef>, SourceError> {
        let end = (self.next + max.max(1)).min(self.frames.len());
        let batch = self.frames[self.next..end].to_vec();
        self.next = end;
        Ok(batch)
    }
}

/// What a frame folder holds: its frames' sizes and depths (every header read, in
/// parallel), and their times.
///
/// # Errors
/// As [`FolderSource::open`], but for frames of different sizes, which are counted.
pub fn inspect(dir: &Path, timing: FrameTiming) -> Result<crate::io::source::FolderInfo, SourceError> {
    use rayon::prelude::*;
    let (frames, timing_name) = list(dir, timing)?;
    let kinds: Vec<Option<(u32, u32, String)>> = frames
        .par_iter()
        .map(|f| {
            let FrameData::File(path) = &f.data else { return None };
            let reader = image::ImageReader::open(path).ok()?.with_guessed_format().ok()?;
            let decoder = reader.into_decoder().ok()?;
            let (w, h) = image::ImageDecoder::dimensions(&decoder);
            let depth = format!("{:?}", image::ImageDecoder::color_type(&decoder));
            Some((w, h, depth))
        })
        .collect();
    let mut sizes: Vec<crate::io::source::FrameSizeCount> = Vec::new();
    for (width, height, depth) in kinds.iter().flatten() {
        match sizes.iter_mut().find(|s| s.width == *width && s.height == *height && s.depth == *depth) {
            Some(s) => s.count += 1,
            None => sizes.push(crate::io::source::FrameSizeCount {
                width: *width,
                height: *height,
                depth: depth.clone(),
                count: 1,
            }),
        }
    }
    Ok(crate::io::source::FolderInfo {
        path: dir.to_path_buf(),
        frames: frames.len(),
        unreadable: kinds.iter().filter(|k| k.is_none()).count(),
        sizes,
        first_time_s: frames.first().map_or(0.0, |f| f.time_s),
        last_time_s: frames.last().map_or(0.0, |f| f.time_s),
        timing: timing_name,
    })
}

/// Whether a file name is a frame's: `.png`, `.tif` or `.tiff`, in any case.
pub(crate) fn is_frame_name(name: &str) -> bool {
    let ext = Path::new(name).extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    matches!(ext.as_deref(), Some("png" | "tif" | "tiff"))
}

/// Sort key: the text with every run of digits compared as a number, so `f_10` follows `f_9`.
pub(crate) fn natural_key(name: &str) -> Vec<NaturalPart> {
    let mut parts = Vec::new();
    let mut chars = name.chars().peekable();
    while let Some(&c) = chars.peek() {
        if c.is_ascii_digit() {
            let mut digits = String::new();
            while let Some(&d) = chars.peek().filter(|d| d.is_ascii_digit()) {
                digits.push(d);
                chars.next();
            }
            let trimmed = digits.trim_start_matches('0');
            parts.push(NaturalPart::Number(trimmed.len(), trimmed.to_string(), digits.len()));
        } else {
            let mut text = String::new();
            while let Some(&d) = chars.peek().filter(|d| !d.is_ascii_digit()) {
                text.push(d);
                chars.next();
            }
            parts.push(NaturalPart::Text(text));
        }
    }
    parts
}

/// One part of a [`natural_key`]: a run of digits or of other characters.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub(crate) enum NaturalPart {
    /// Digits without leading zeros: (length, digits, original length), so any size compares.
    Number(usize, String, usize),
    Text(String),
}

/// `timestamps.csv`: `file,time_s` rows, with or without a header row.
fn read_timestamps(path: &Path) -> Result<std::collections::HashMap<String, f64>, SourceError> {
    let mut reader =
        csv::ReaderBuilder::new()
            .has_headers(false)
            .flexible(true)
            .trim(csv::Trim::All)
            .from_path(path)
            .map_err(|e| SourceError::Timestamps { path: path.to_path_buf(), row: 0, reason: e.to_string() })?;
    let mut map = std::collections::HashMap::new();
    for (i, rec) in reader.records().enumerate() {
        let row = i + 1;
        let rec = rec.map_err(|e| SourceError::Timestamps { path: path.to_path_buf(), row, reason: e.to_string() })?;
        if rec.len() < 2 {
            return Err(SourceError::Timestamps {
                path: path.to_path_buf(),
                row,
                reason: format!("expected `file,time_s`, found {} field(s)", rec.len()),
            });
        }
        let time: Result<f64, _> = rec[1].parse();
        match time {
            Ok(t) if t.is_finite() => {
                if map.insert(rec[0].to_string(), t).is_some() {
                    return Err(SourceError::Timestamps {
                        path: path.to_path_buf(),
                        row,
                        reason: format!("frame {} listed twice", &rec[0]),
                    });
                }
            }
            _ if row == 1 => {} // header
            _ => {
                return Err(SourceError::Timestamps {
                    path: path.to_path_buf(),
                    row,
                    reason: format!("time `{}` is not a number of seconds", &rec[1]),
                })
            }
        }
    }
    Ok(map)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn natural_order() {
        let mut names = vec!["f10.png", "f9.png", "f0100.png", "f011.png", "a.png"];
        names.sort_by_key(|n| natural_key(n));
        assert_eq!(names, vec!["a.png", "f9.png", "f10.png", "f011.png", "f0100.png"]);
    }
}
