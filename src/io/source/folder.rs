//! A folder of png or tiff frames ([`FolderSource`]), with times from `timestamps.csv` or a
//! frame rate.

use std::path::{Path, PathBuf};

use crate::io::source::{FrameData, FrameRef, FrameSource};
use crate::io::SourceError;

/// A folder of `.png`, `.tif` or `.tiff` frames, sorted by the number in their names, with
/// times from `timestamps.csv` beside them or from a frame rate.
#[derive(Debug)]
pub struct FolderSource {
    frames: FrameList,
    next: usize,
    size: (u32, u32),
}

/// A folder's frames in order, compactly: their names in one string, their times (a rate, or
/// the listed times of `timestamps.csv`), and the few frames that are not plain files to read
/// by their name (a link that leads nowhere, another size, a name that is not UTF-8). A frame
/// costs its name's bytes and 4 bytes beside it (12 with listed times); its [`FrameRef`] (with
/// its path) is made when the source hands it out.
#[derive(Debug)]
struct FrameList {
    dir: PathBuf,
    names: Names,
    times: FrameClock,
    special: std::collections::BTreeMap<usize, FrameData>,
}

/// Names in one string, each found by where it ends.
#[derive(Debug, Default)]
struct Names {
    text: String,
    ends: Vec<u32>,
}

impl Names {
    fn with_capacity(bytes: usize, names: usize) -> Names {
        Names { text: String::with_capacity(bytes), ends: Vec::with_capacity(names) }
    }

    fn len(&self) -> usize {
        self.ends.len()
    }

    fn get(&self, index: usize) -> &str {
        let start = if index == 0 { 0 } else { self.ends[index - 1] as usize };
        &self.text[start..self.ends[index] as usize]
    }

    /// Adds `name`, returning its index; `None` once the names pass 4 GiB.
    fn push(&mut self, name: &str) -> Option<u32> {
        self.text.push_str(name);
        let end = u32::try_from(self.text.len()).ok()?;
        let index = u32::try_from(self.ends.len()).ok()?;
        self.ends.push(end);
        Some(index)
    }
}

fn too_many_names(dir: &Path) -> SourceError {
    SourceError::Folder { path: dir.to_path_buf(), reason: "its frame names take more than 4 GiB".into() }
}

/// When each frame was taken.
#[derive(Debug)]
enum FrameClock {
    /// Frame `i` at `i / fps` s.
    Rate {
        /// Frames a second.
        fps: f64,
    },
    /// From `timestamps.csv`, in frame order.
    Listed(Vec<f64>),
}

impl FrameClock {
    /// Frame `index`'s time, s.
    fn at_s(&self, index: usize) -> f64 {
        match self {
            FrameClock::Rate { fps } => index as f64 / fps,
            FrameClock::Listed(times) => times[index],
        }
    }
}

impl FrameList {
    fn len(&self) -> usize {
        self.names.len()
    }

    fn name(&self, index: usize) -> &str {
        self.names.get(index)
    }

    /// Frame `index` as the pipeline takes it.
    fn frame(&self, index: usize) -> FrameRef {
        let name = self.name(index);
        let data = match self.special.get(&index) {
            Some(data) => data.clone(),
            None => FrameData::File(self.dir.join(name)),
        };
        FrameRef::new(index, name.to_string(), self.times.at_s(index), data)
    }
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
    /// Lists `dir`, sorts the frames, reads their times and finds the recording's frame size
    /// from the headers. Every frame file is kept: one whose header cannot be read, or that
    /// declares another size, or a link that cannot be followed, gets a row that says why.
    ///
    /// # Errors
    /// [`SourceError`] for a missing folder, a folder without frame files, a bad
    /// `timestamps.csv`, or no readable frame at all.
    pub fn open(dir: &Path, timing: FrameTiming) -> Result<FolderSource, SourceError> {
        let (mut frames, _) = list(dir, timing)?;
        let size = common_size(dir, &mut frames)?;
        Ok(FolderSource { frames, next: 0, size })
    }
}

/// The folder's frames in order with their times, and where the times came from.
fn list(dir: &Path, timing: FrameTiming) -> Result<(FrameList, String), SourceError> {
    let meta =
        std::fs::metadata(dir).map_err(|e| SourceError::Folder { path: dir.to_path_buf(), reason: e.to_string() })?;
    if !meta.is_dir() {
        return Err(SourceError::Folder { path: dir.to_path_buf(), reason: "not a folder".into() });
    }
    let entries = std::fs::read_dir(dir).map_err(|source| SourceError::Io { path: dir.to_path_buf(), source })?;
    // Every frame file gets a row: names that are not UTF-8 are shown lossily, and a link
    // that leads nowhere (dangling, a loop) is a frame that cannot be read, not a gap.
    // A name that is not UTF-8 keeps its real path (its shown name is lossy); a frame that
    // cannot be followed, why. The names go straight into one string (a long recording's
    // listing costs its names' bytes and a few bytes a frame, nothing per name on the heap).
    let mut listed = Names::default();
    let mut special: Vec<(u32, FrameData)> = Vec::new();
    for entry in entries {
        let entry = entry.map_err(|source| SourceError::Io { path: dir.to_path_buf(), source })?;
        let raw = entry.file_name();
        let name = raw.to_string_lossy();
        if name == TIMESTAMPS_FILE || !is_frame_name(&name) {
            continue;
        }
        let path = entry.path();
        let data = match std::fs::metadata(&path) {
            Ok(m) if m.is_file() => raw.to_str().is_none().then_some(FrameData::File(path)),
            Ok(_) => continue, // a folder named like a frame
            Err(e) => {
                let why = match std::fs::symlink_metadata(&path) {
                    Ok(l) if l.file_type().is_symlink() => {
                        format!("{name}: symbolic link that cannot be followed: {e}")
                    }
                    _ => format!("{name}: {e}"),
                };
                Some(FrameData::Unreadable(why))
            }
        };
        let index = listed.push(&name).ok_or_else(|| too_many_names(dir))?;
        if let Some(data) = data {
            special.push((index, data));
        }
    }
    if listed.len() == 0 {
        return Err(SourceError::NoFrames(dir.to_path_buf()));
    }
    // Sorted through an index (the index sorted in place; the names are then copied once, in
    // order, into their final string); equal shown names (two names that are not UTF-8 can
    // show alike) keep the listing's order.
    let mut order: Vec<u32> = (0..listed.len() as u32).collect();
    order.sort_unstable_by(|&a, &b| natural_cmp(listed.get(a as usize), listed.get(b as usize)).then(a.cmp(&b)));
    let mut names = Names::with_capacity(listed.text.len(), listed.len());
    for &i in &order {
        names.push(listed.get(i as usize)).ok_or_else(|| too_many_names(dir))?;
    }
    drop(listed);
    // The few frames that are not plain files, by their place in the sorted order.
    let mut rank = vec![0u32; if special.is_empty() { 0 } else { order.len() }];
    if !special.is_empty() {
        for (sorted, &i) in order.iter().enumerate() {
            rank[i as usize] = sorted as u32;
        }
    }
    drop(order);
    let special: std::collections::BTreeMap<usize, FrameData> =
        special.into_iter().map(|(i, data)| (rank[i as usize] as usize, data)).collect();
    drop(rank);

    let ts_path = dir.join(TIMESTAMPS_FILE);
    let (times, timing_name): (FrameClock, String) = match timing {
        FrameTiming::TimestampsOr(_) if ts_path.is_file() => {
            let map = read_timestamps(&ts_path)?;
            let mut times = Vec::with_capacity(names.len());
            let mut last: Option<(f64, usize, &str)> = None;
            for name in (0..names.len()).map(|i| names.get(i)) {
                let Some(&(t, row)) = map.get(name) else {
                    return Err(SourceError::MissingTimestamp { path: ts_path.clone(), file: name.to_string() });
                };
                if let Some((t0, row0, name0)) = last {
                    if t <= t0 {
                        return Err(SourceError::Timestamps {
                            path: ts_path.clone(),
                            row,
                            reason: format!(
                                "frame {name} at {t} s is not after frame {name0} at {t0} s (row {row0}): \
                                 times must increase in frame order"
                            ),
                        });
                    }
                }
                last = Some((t, row, name));
                times.push(t);
            }
            (FrameClock::Listed(times), TIMESTAMPS_FILE.to_string())
        }
        FrameTiming::TimestampsOr(fps) | FrameTiming::Fps(fps) => (FrameClock::Rate { fps }, format!("{fps} frames/s")),
    };

    let frames = FrameList { dir: dir.to_path_buf(), names, times, special };
    Ok((frames, timing_name))
}

/// Reads every header in parallel. The recording's size is the one most frames declare (the
/// earliest of equals); a frame that declares another is kept as
/// [`FrameData::OtherSize`], never decoded: its row says `size_mismatch`.
fn common_size(dir: &Path, frames: &mut FrameList) -> Result<(u32, u32), SourceError> {
    use rayon::prelude::*;
    // The sizes counted, nothing kept per frame; the frames of another size are found by a
    // second look at the headers, only when there are several sizes.
    let counts = (0..frames.len())
        .into_par_iter()
        .fold(Vec::new, |mut counts: Vec<SizeCount>, i| {
            if let Ok(size) = frames.frame(i).dimensions() {
                tally(&mut counts, SizeCount { size, frames: 1, first: i });
            }
            counts
        })
        .reduce(Vec::new, |mut a, b| {
            b.into_iter().for_each(|c| tally(&mut a, c));
            a
        });
    // The most common; of equals, the one met first in frame order.
    let Some(&SizeCount { size, .. }) =
        counts.iter().max_by(|a, b| a.frames.cmp(&b.frames).then(b.first.cmp(&a.first)))
    else {
        let first = match frames.frame(0).dimensions() {
            Err(e) => format!("{}: {e}", frames.name(0)),
            Ok(_) => String::new(),
        };
        return Err(SourceError::NoReadableFrame { path: dir.to_path_buf(), count: frames.len(), first });
    };
    if counts.len() > 1 {
        let others: Vec<(usize, (u32, u32))> = (0..frames.len())
            .into_par_iter()
            .filter_map(|i| frames.frame(i).dimensions().ok().filter(|s| *s != size).map(|s| (i, s)))
            .collect();
        for (index, s) in others {
            frames.special.insert(index, FrameData::OtherSize { width: s.0, height: s.1 });
        }
    }
    Ok(size)
}

/// Frames of one size: how many, and the first of them in frame order.
#[derive(Clone, Copy)]
struct SizeCount {
    size: (u32, u32),
    frames: usize,
    first: usize,
}

/// Adds `c` to the count of its size in `counts`.
fn tally(counts: &mut Vec<SizeCount>, c: SizeCount) {
    match counts.iter_mut().find(|k| k.size == c.size) {
        Some(k) => {
            k.frames += c.frames;
            k.first = k.first.min(c.first);
        }
        None => counts.push(c),
    }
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
        let batch = (self.next..end).map(|i| self.frames.frame(i)).collect();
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
    let kinds: Vec<Option<(u32, u32, String)>> = (0..frames.len())
        .into_par_iter()
        .map(|i| {
            let f = frames.frame(i);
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
        first_time_s: frames.times.at_s(0),
        last_time_s: frames.times.at_s(frames.len() - 1),
        timing: timing_name,
    })
}

/// Whether a file name is a frame's: `.png`, `.tif` or `.tiff`, in any case.
pub fn is_frame_name(name: &str) -> bool {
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

/// [`natural_key`]'s order without building the keys: `a` against `b` part by part.
pub(crate) fn natural_cmp(a: &str, b: &str) -> std::cmp::Ordering {
    use std::cmp::Ordering;
    let (mut a, mut b) = (a, b);
    loop {
        match (next_part(a), next_part(b)) {
            (None, None) => return Ordering::Equal,
            (None, Some(_)) => return Ordering::Less,
            (Some(_), None) => return Ordering::Greater,
            (Some((pa, ra)), Some((pb, rb))) => {
                let order = match (pa, pb) {
                    (Part::Number(x), Part::Number(y)) => {
                        let (tx, ty) = (x.trim_start_matches('0'), y.trim_start_matches('0'));
                        tx.len().cmp(&ty.len()).then(tx.cmp(ty)).then(x.len().cmp(&y.len()))
                    }
                    (Part::Number(_), Part::Text(_)) => Ordering::Less,
                    (Part::Text(_), Part::Number(_)) => Ordering::Greater,
                    (Part::Text(x), Part::Text(y)) => x.cmp(y),
                };
                if order != Ordering::Equal {
                    return order;
                }
                (a, b) = (ra, rb);
            }
        }
    }
}

/// A part of a name for [`natural_cmp`]: a run of ASCII digits or of other characters.
enum Part<'a> {
    Number(&'a str),
    Text(&'a str),
}

/// The first part of `s` and the rest.
fn next_part(s: &str) -> Option<(Part<'_>, &str)> {
    let first = s.chars().next()?;
    let digit = first.is_ascii_digit();
    let end = s.find(|c: char| c.is_ascii_digit() != digit).unwrap_or(s.len());
    let (part, rest) = s.split_at(end);
    Some((if digit { Part::Number(part) } else { Part::Text(part) }, rest))
}

/// One part of a [`natural_key`]: a run of digits or of other characters.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub(crate) enum NaturalPart {
    /// Digits without leading zeros: (length, digits, original length), so any size compares.
    Number(usize, String, usize),
    Text(String),
}

/// Largest time a `timestamps.csv` may give, s (about 30 years: anything beyond is not a
/// recording's clock).
pub const MAX_TIME_S: f64 = 1e9;

/// `timestamps.csv`: `file,time_s` rows, with or without a header row (a first row whose
/// time is not a number at all); each frame's time and its row.
fn read_timestamps(path: &Path) -> Result<FrameTimes, SourceError> {
    let file = std::fs::File::open(path).map_err(|e| SourceError::Timestamps {
        path: path.to_path_buf(),
        row: 0,
        reason: csv::Error::from(e).to_string(),
    })?;
    read_timestamps_from(file, path)
}

/// Each frame file's time, s, and its 1-based row in `timestamps.csv`.
pub type FrameTimes = std::collections::HashMap<String, (f64, usize)>;

/// A `timestamps.csv` read from any reader (`file,time_s` rows, with or without a header
/// row); `path` only names the source in errors.
///
/// # Errors
/// [`SourceError::Timestamps`] naming the file and the row: a row of fewer than two fields,
/// a time that is not a number or beyond ±[`MAX_TIME_S`], a frame listed twice.
pub fn read_timestamps_from(reader: impl std::io::Read, path: &Path) -> Result<FrameTimes, SourceError> {
    let bad = |row: usize, reason: String| SourceError::Timestamps { path: path.to_path_buf(), row, reason };
    let mut reader =
        csv::ReaderBuilder::new().has_headers(false).flexible(true).trim(csv::Trim::All).from_reader(reader);
    let mut map = std::collections::HashMap::new();
    for (i, rec) in reader.byte_records().enumerate() {
        let row = i + 1;
        let rec = rec.map_err(|e| bad(row, e.to_string()))?;
        if rec.len() < 2 {
            return Err(bad(row, format!("expected `file,time_s`, found {} field(s)", rec.len())));
        }
        let file = String::from_utf8_lossy(&rec[0]).into_owned();
        let text = String::from_utf8_lossy(&rec[1]).into_owned();
        match text.parse::<f64>() {
            Ok(t) if t.is_finite() && t.abs() <= MAX_TIME_S => {
                if map.insert(file.clone(), (t, row)).is_some() {
                    return Err(bad(row, format!("frame {file} listed twice")));
                }
            }
            Ok(t) => {
                return Err(bad(
                    row,
                    format!("time_s `{text}` ({t}) is not a time: must be finite, within ±{MAX_TIME_S} s"),
                ))
            }
            Err(_) if row == 1 => {} // header
            Err(_) => return Err(bad(row, format!("time_s `{text}` is not a number of seconds"))),
        }
    }
    Ok(map)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn natural_cmp_orders_as_the_keys_do() {
        let names = [
            "f10.png",
            "f9.png",
            "f0100.png",
            "f011.png",
            "a.png",
            "f010.png",
            "f10a.png",
            "f10.tif",
            "10",
            "010",
            "",
            "a",
            "a1b2",
            "a01b2",
            "a1b02",
            "ä1.png",
            "f",
            "f0",
            "f00",
            "1a",
            "a1",
        ];
        for a in names {
            for b in names {
                assert_eq!(natural_cmp(a, b), natural_key(a).cmp(&natural_key(b)), "{a:?} vs {b:?}");
            }
        }
    }

    #[test]
    fn natural_order() {
        let mut names = vec!["f10.png", "f9.png", "f0100.png", "f011.png", "a.png"];
        names.sort_by_key(|n| natural_key(n));
        assert_eq!(names, vec!["a.png", "f9.png", "f10.png", "f011.png", "f0100.png"]);
    }

    fn png(path: &Path, w: u32, h: u32) {
        image::GrayImage::new(w, h).save(path).unwrap();
    }

    #[test]
    fn every_frame_file_gets_a_row() {
        use std::os::unix::ffi::OsStrExt;
        let dir = tempfile::tempdir().unwrap();
        for i in 0..3 {
            png(&dir.path().join(format!("f{i}.png")), 8, 8);
        }
        let odd = std::ffi::OsStr::from_bytes(b"f3_\xff.png");
        png(&dir.path().join(odd), 8, 8);
        std::os::unix::fs::symlink(dir.path().join("missing.png"), dir.path().join("f4.png")).unwrap();
        std::os::unix::fs::symlink(dir.path().join("f5.png"), dir.path().join("f5.png")).unwrap();
        let mut src = FolderSource::open(dir.path(), FrameTiming::Fps(10.0)).unwrap();
        let frames = src.next_batch(100).unwrap();
        let names: Vec<&str> = frames.iter().map(|f| f.name.as_str()).collect();
        assert_eq!(names, ["f0.png", "f1.png", "f2.png", "f3_\u{fffd}.png", "f4.png", "f5.png"]);
        assert!(matches!(frames[3].data, FrameData::File(_)));
        assert!(frames[3].decode().is_ok());
        for f in &frames[4..] {
            let FrameData::Unreadable(why) = &f.data else { panic!("{f:?}") };
            assert!(why.contains(&f.name) && why.contains("symbolic link"), "{why}");
        }
        assert!((frames[5].time_s - 0.5).abs() < 1e-12);
    }

    #[test]
    fn a_folder_of_one_non_utf8_frame_is_not_empty() {
        use std::os::unix::ffi::OsStrExt;
        let dir = tempfile::tempdir().unwrap();
        png(&dir.path().join(std::ffi::OsStr::from_bytes(b"\xfe.png")), 8, 8);
        let src = FolderSource::open(dir.path(), FrameTiming::Fps(10.0)).unwrap();
        assert_eq!(src.len_hint(), Some(1));
    }

    #[test]
    fn a_frame_of_another_size_keeps_its_row() {
        let dir = tempfile::tempdir().unwrap();
        png(&dir.path().join("f0.png"), 20, 10);
        png(&dir.path().join("f1.png"), 8, 8);
        png(&dir.path().join("f2.png"), 8, 8);
        let mut src = FolderSource::open(dir.path(), FrameTiming::Fps(10.0)).unwrap();
        assert_eq!(src.frame_size(), (8, 8));
        let frames = src.next_batch(10).unwrap();
        assert_eq!(frames[0].data, FrameData::OtherSize { width: 20, height: 10 });
        assert!(matches!(frames[1].data, FrameData::File(_)));
    }

    #[test]
    fn timestamps_are_checked_row_by_row() {
        let dir = tempfile::tempdir().unwrap();
        for i in 0..3 {
            png(&dir.path().join(format!("f{i}.png")), 8, 8);
        }
        let cases = [
            ("f0.png,0.0\nf1.png,0.2\nf2.png,0.1\n", 3, "not after"),
            ("f0.png,0.5\nf1.png,0.5\nf2.png,0.5\n", 2, "not after"),
            ("f0.png,0.0\nf1.png,1e308\nf2.png,0.1\n", 2, "not a time"),
            ("f0.png,nan\nf1.png,0.1\nf2.png,0.2\n", 1, "not a time"),
            ("file,time_s\nf0.png,0.0\nf1.png,inf\nf2.png,0.2\n", 3, "not a time"),
            ("f0.png,0.0\nf1.png,x\nf2.png,0.2\n", 2, "not a number"),
        ];
        for (text, row, what) in cases {
            std::fs::write(dir.path().join(TIMESTAMPS_FILE), text).unwrap();
            let e = FolderSource::open(dir.path(), FrameTiming::TimestampsOr(55.0)).unwrap_err();
            let SourceError::Timestamps { row: r, reason, .. } = &e else { panic!("{e}") };
            assert_eq!(*r, row, "{text}: {e}");
            assert!(reason.contains(what), "{text}: {e}");
        }
        std::fs::write(dir.path().join(TIMESTAMPS_FILE), "file,time_s\nf0.png,0.0\nf1.png,0.1\nf2.png,0.3\n").unwrap();
        let mut src = FolderSource::open(dir.path(), FrameTiming::TimestampsOr(55.0)).unwrap();
        assert_eq!(src.next_batch(9).unwrap()[2].time_s, 0.3);
    }
}
