//! A video file (`.mp4`, `.avi`, `.mkv`, `.mov`: anything FFmpeg reads), decoded by the
//! `ffmpeg` program in a child process.
//!
//! 1. `ffprobe` reads the container: the first video stream's codec, pixel format, size, frame
//!    count and rate ([`inspect`]). A file it cannot read is refused with what it said.
//! 2. `ffmpeg` decodes that stream and writes every frame to its stdout, a pipe, as raw
//!    `gray` (8 bits) or `gray16le` (sources deeper than 8 bits): nothing goes to disk. With
//!    `-fps_mode passthrough` it neither drops nor duplicates a frame.
//! 3. The `showinfo` filter prints each frame's presentation timestamp on stderr, in the same
//!    order as the frames leave on stdout: frame `n`'s time is its pts less the first frame's
//!    (a variable frame rate is followed as it is). The timestamps are rescaled to
//!    nanoseconds inside ffmpeg (`settb`), so no container's clock loses precision in print.
//!    `--fps` overrides them (time = index / fps).
//! 4. A reader thread drains stdout into a bounded channel (about two batches), so ffmpeg
//!    decodes while the pipeline measures, and memory stays flat in the recording's length.
//!
//! The child never outlives its source: dropping a [`VideoSource`] kills and reaps it. If
//! beadscope itself dies, the pipe's read end closes and ffmpeg's next write fails (`EPIPE`),
//! so it exits.

use std::collections::VecDeque;
use std::ffi::OsString;
use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStderr, ChildStdout, Command, ExitStatus, Stdio};
use std::sync::mpsc::{channel, sync_channel, Receiver, RecvTimeoutError, Sender, SyncSender};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

use crate::io::source::{FrameData, FrameRef, FrameSource, InputOptions, RawEncoding, RawImage, VideoInfo};
use crate::io::SourceError;

/// How to install FFmpeg, for the message when it is missing.
const INSTALL_HINT: &str = "install FFmpeg (Debian/Ubuntu: `sudo apt-get install ffmpeg`; Fedora: `sudo dnf install \
     ffmpeg`; Arch: `sudo pacman -S ffmpeg`; macOS: `brew install ffmpeg`; Windows: `winget install ffmpeg`) or put \
     its `ffmpeg` and `ffprobe` programs on the PATH";

/// The stderr lines of ffmpeg or ffprobe kept for an error message.
const STDERR_TAIL_LINES: usize = 6;

/// Decoded frames held between ffmpeg and the pipeline at most, bytes (the channel's bound is
/// also at most two default batches of frames).
const MAX_BUFFERED_BYTES: usize = 256 << 20;

/// How long a frame's pixels wait for its `showinfo` line, which ffmpeg wrote before them:
/// only a log this build cannot read takes that long, and then the video stops with an error
/// instead of hanging with ffmpeg blocked on a full pipe.
const FRAME_INFO_WAIT: std::time::Duration = std::time::Duration::from_secs(20);

/// The timestamp unit asked of ffmpeg's filter graph (`settb`): 1 ns.
const PTS_PER_SECOND: f64 = 1e9;

/// A video that cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum VideoError {
    /// `ffmpeg` or `ffprobe` is not on the PATH.
    #[error("{path}: reading a video needs the `{program}` program, which is not on the PATH: {hint}", hint = INSTALL_HINT)]
    FfmpegMissing {
        /// The video.
        path: PathBuf,
        /// `ffmpeg` or `ffprobe`.
        program: &'static str,
    },
    /// `ffmpeg` or `ffprobe` could not be started or waited for.
    #[error("{path}: cannot run `{program}`: {source}")]
    Spawn {
        /// The video.
        path: PathBuf,
        /// `ffmpeg` or `ffprobe`.
        program: &'static str,
        /// The I/O error.
        source: std::io::Error,
    },
    /// ffprobe cannot read the file.
    #[error("{path} is not a video ffmpeg can read: ffprobe says: {said}")]
    NotAVideo {
        /// The file.
        path: PathBuf,
        /// ffprobe's message (its last lines on stderr).
        said: String,
    },
    /// ffprobe's answer cannot be understood.
    #[error("{path}: cannot understand ffprobe's answer: {reason}")]
    Probe {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
    /// The file has no video stream (only audio, subtitles or data).
    #[error("{path} holds no video stream")]
    NoVideoStream {
        /// The file.
        path: PathBuf,
    },
    /// The video stream has no usable frame size.
    #[error("{path}: the video stream has no frame size ({width}×{height}, codec {codec})")]
    NoSize {
        /// The file.
        path: PathBuf,
        /// Width, px.
        width: u32,
        /// Height, px.
        height: u32,
        /// The codec.
        codec: String,
    },
    /// ffmpeg decoded no frame at all.
    #[error("{path}: ffmpeg decoded no frame ({status}): {said}")]
    NoFrames {
        /// The file.
        path: PathBuf,
        /// ffmpeg's exit status.
        status: String,
        /// ffmpeg's last lines on stderr.
        said: String,
    },
    /// ffmpeg failed after delivering some frames.
    #[error("{path}: ffmpeg stopped with {status} after frame {last_frame}: {said}")]
    Ffmpeg {
        /// The file.
        path: PathBuf,
        /// The last frame delivered, 0-based.
        last_frame: usize,
        /// ffmpeg's exit status.
        status: String,
        /// ffmpeg's last lines on stderr.
        said: String,
    },
    /// A frame of another size than the first (the stream changed its resolution).
    #[error("{path}, frame {frame}: {width}×{height}, but the video started at {first_width}×{first_height}: all frames of a recording must have one size")]
    SizeChanged {
        /// The file.
        path: PathBuf,
        /// The frame, 0-based.
        frame: usize,
        /// Its width, px.
        width: u32,
        /// Its height, px.
        height: u32,
        /// The first frame's width, px.
        first_width: u32,
        /// The first frame's height, px.
        first_height: u32,
    },
    /// A frame came without a timestamp and the stream has no rate to place it by.
    #[error("{path}, frame {frame}: no timestamp and no frame rate in the stream; give one with --fps")]
    NoTimestamp {
        /// The file.
        path: PathBuf,
        /// The frame, 0-based.
        frame: usize,
    },
    /// ffmpeg delivered a frame without its `showinfo` line (an ffmpeg whose log this build
    /// does not understand).
    #[error("{path}, frame {frame}: ffmpeg gave no timestamp line (showinfo) for the frame within {} s", FRAME_INFO_WAIT.as_secs())]
    NoFrameInfo {
        /// The file.
        path: PathBuf,
        /// The frame, 0-based.
        frame: usize,
    },
    /// Reading ffmpeg's output failed.
    #[error("{path}, frame {frame}: reading ffmpeg's output: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The frame being read, 0-based.
        frame: usize,
        /// The I/O error.
        source: std::io::Error,
    },
}

/// FFmpeg's names of the lossless video codecs; every other codec is taken for a lossy one
/// (H.264 and H.265 can be lossless too, at `-qp 0`, but the stream does not say so).
const LOSSLESS_CODECS: [&str; 37] = [
    "rawvideo", "ffv1", "png", "apng", "tiff", "huffyuv", "ffvhuff", "utvideo", "magicyuv", "lagarith", "qtrle",
    "zlib", "jpegls", "bmp", "qoi", "v210", "v410", "ppm", "pgm", "pgmyuv", "gif", "r210", "r10k", "v308", "v408",
    "yuv4", "ayuv", "dpx", "sgi", "targa", "pam", "pcx", "xwd", "sunrast", "zmbv", "cllc", "y41p",
];

/// The first video stream of a file, as ffprobe reads it.
#[derive(Clone, Debug, PartialEq)]
struct Probe {
    container: String,
    codec: String,
    pixel_format: String,
    width: u32,
    height: u32,
    /// Frames, as the container says (absent in Matroska and some AVIs).
    frames: Option<u64>,
    /// The average frame rate, frames/s, else the stream's base rate.
    fps: Option<f64>,
    duration_s: Option<f64>,
    /// Bits per sample of the source (8 for `yuv420p`, 10 for `yuv420p10le`, 16 for `gray16le`).
    source_bits: u8,
    /// Luma in the full 0–255 range (`yuvj…`, `color_range` `pc`), not 16–235.
    full_range: bool,
    /// The installed FFmpeg's release (`ffprobe -show_program_version`), where it says one.
    ffmpeg_version: Option<(u32, u32)>,
}

impl Probe {
    /// Whether the stream's codec is a lossy one.
    fn lossy(&self) -> bool {
        !LOSSLESS_CODECS.contains(&self.codec.as_str())
    }

    /// What frames are measured in: 16-bit gray for sources deeper than 8 bits, else 8-bit.
    fn encoding(&self) -> RawEncoding {
        if self.source_bits > 8 {
            RawEncoding::Mono16 { big_endian: false }
        } else {
            RawEncoding::Mono8
        }
    }
}

/// One frame's line of ffmpeg's `showinfo` filter.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct ShowinfoFrame {
    /// Presentation timestamp, ns (`None`: the frame has none).
    pts_ns: Option<i64>,
    /// The frame's size, px.
    size: Option<(u32, u32)>,
}

/// What the reader thread hands on.
enum Item {
    /// A whole frame's pixels and its `showinfo` line.
    Frame(Vec<u8>, Option<ShowinfoFrame>),
    /// The output ended inside a frame: the bytes there were.
    Partial(usize),
    /// The reader failed.
    Failed(VideoError),
}

/// Frames of a video file, streamed from ffmpeg.
#[derive(Debug)]
pub struct VideoSource {
    path: PathBuf,
    probe: Probe,
    encoding: RawEncoding,
    fps_override: Option<f64>,
    child: Option<Child>,
    frames: Option<Receiver<Item>>,
    reader: Option<JoinHandle<()>>,
    stderr: Option<JoinHandle<()>>,
    /// ffmpeg's last warning and error lines.
    stderr_tail: Arc<Mutex<VecDeque<String>>>,
    next_index: usize,
    first_pts_ns: Option<i64>,
    last_time_s: Option<f64>,
    /// An error met after a batch's frames: returned by the next call.
    pending: Option<VideoError>,
    done: bool,
}

impl VideoSource {
    /// Reads `path` with ffprobe and starts ffmpeg decoding it.
    ///
    /// # Errors
    /// [`VideoError`] when ffmpeg is missing, or the file is not a video ffmpeg reads.
    pub fn open(path: &Path, options: &InputOptions) -> Result<VideoSource, SourceError> {
        let probe = probe(path)?;
        let frames_hint = match probe.frames {
            Some(n) => Some(n),
            None => count_packets(path).ok().flatten(),
        };
        let probe = Probe { frames: frames_hint, ..probe };
        if probe.width == 0 || probe.height == 0 {
            let (width, height, codec) = (probe.width, probe.height, probe.codec.clone());
            return Err(VideoError::NoSize { path: path.to_path_buf(), width, height, codec }.into());
        }
        let encoding = probe.encoding();
        let (w, h) = (probe.width as usize, probe.height as usize);
        let frame_bytes = w * h * encoding.bytes_per_pixel();

        let fps_mode = match probe.ffmpeg_version {
            Some(v) if v < (5, 1) => FpsMode::Vsync,
            _ => FpsMode::FpsMode,
        };
        let mut child = ffmpeg_command(path, &probe, fps_mode)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| spawn_error(path, "ffmpeg", e))?;
        let (Some(stdout), Some(stderr)) = (child.stdout.take(), child.stderr.take()) else {
            kill_and_reap(&mut child);
            let e = std::io::Error::other("no pipe to the child");
            return Err(VideoError::Spawn { path: path.to_path_buf(), program: "ffmpeg", source: e }.into());
        };
        let stderr_tail = Arc::new(Mutex::new(VecDeque::new()));
        let (meta_tx, meta_rx) = channel();
        let stderr_thread = spawn_stderr_reader(stderr, meta_tx, Arc::clone(&stderr_tail));
        let capacity = channel_capacity(frame_bytes);
        let (tx, rx) = sync_channel(capacity);
        let reader = spawn_frame_reader(path.to_path_buf(), stdout, frame_bytes, meta_rx, tx);
        Ok(VideoSource {
            path: path.to_path_buf(),
            probe,
            encoding,
            fps_override: options.fps,
            child: Some(child),
            frames: Some(rx),
            reader: Some(reader),
            stderr: Some(stderr_thread),
            stderr_tail,
            next_index: 0,
            first_pts_ns: None,
            last_time_s: None,
            pending: None,
            done: false,
        })
    }

    /// The frame `index` from the reader's item, or the error that ends the video.
    fn frame(&mut self, item: Item) -> Result<FrameRef, VideoError> {
        let index = self.next_index;
        let (data, meta) = match item {
            Item::Frame(data, meta) => (data, meta),
            Item::Partial(got) => {
                let want = self.probe.width as usize * self.probe.height as usize * self.encoding.bytes_per_pixel();
                let reason = format!("frame {index}: ffmpeg's output ended after {got} of the frame's {want} bytes");
                let time_s = self.time_s(index, None)?;
                return Ok(FrameRef::new(
                    index,
                    crate::io::source::frame_label(index),
                    time_s,
                    FrameData::Unreadable(reason),
                ));
            }
            Item::Failed(e) => return Err(e),
        };
        if let Some((width, height)) = meta.and_then(|m| m.size) {
            if (width, height) != (self.probe.width, self.probe.height) {
                return Err(VideoError::SizeChanged {
                    path: self.path.clone(),
                    frame: index,
                    width,
                    height,
                    first_width: self.probe.width,
                    first_height: self.probe.height,
                });
            }
        }
        let time_s = self.time_s(index, meta.and_then(|m| m.pts_ns))?;
        let raw = RawImage {
            encoding: self.encoding,
            width: self.probe.width,
            height: self.probe.height,
            step: self.probe.width as usize * self.encoding.bytes_per_pixel(),
            data,
        };
        Ok(FrameRef::new(index, crate::io::source::frame_label(index), time_s, FrameData::Raw(raw)))
    }

    /// Frame `index`'s time, s: from `--fps`, else its pts from the first frame's, else (no pts)
    /// one nominal frame after the previous frame.
    fn time_s(&mut self, index: usize, pts_ns: Option<i64>) -> Result<f64, VideoError> {
        let t = match (self.fps_override, pts_ns) {
            (Some(fps), _) => index as f64 / fps,
            (None, Some(pts)) => {
                let first = *self.first_pts_ns.get_or_insert(pts);
                pts.saturating_sub(first) as f64 / PTS_PER_SECOND
            }
            (None, None) => match (self.probe.fps, self.last_time_s) {
                (Some(fps), Some(last)) => last + 1.0 / fps,
                (Some(_), None) => 0.0,
                (None, _) => return Err(VideoError::NoTimestamp { path: self.path.clone(), frame: index }),
            },
        };
        self.last_time_s = Some(t);
        Ok(t)
    }

    /// After the last frame: ffmpeg's exit, an error if it failed or decoded nothing.
    fn finish(&mut self) -> Result<(), VideoError> {
        self.frames = None;
        let status = match self.child.as_mut().map(Child::wait) {
            Some(Ok(s)) => Some(s),
            Some(Err(source)) => {
                return Err(VideoError::Spawn { path: self.path.clone(), program: "ffmpeg", source });
            }
            None => None,
        };
        self.child = None;
        join(&mut self.reader);
        join(&mut self.stderr);
        let said = self.said();
        match (status, self.next_index) {
            (Some(s), 0) => Err(VideoError::NoFrames { path: self.path.clone(), status: status_text(s), said }),
            (Some(s), n) if !s.success() => {
                Err(VideoError::Ffmpeg { path: self.path.clone(), last_frame: n - 1, status: status_text(s), said })
            }
            _ => Ok(()),
        }
    }

    /// ffmpeg's last warning and error lines, joined.
    fn said(&self) -> String {
        tail_text(&self.stderr_tail)
    }

    /// The video's description, as [`inspect`] gives it.
    pub fn info(&self) -> VideoInfo {
        video_info(&self.path, &self.probe)
    }
}

impl FrameSource for VideoSource {
    fn len_hint(&self) -> Option<usize> {
        self.probe.frames.and_then(|n| usize::try_from(n).ok())
    }

    fn frame_size(&self) -> (u32, u32) {
        (self.probe.width, self.probe.height)
    }

    fn lossy(&self) -> bool {
        self.probe.lossy()
    }

    fn next_batch(&mut self, max: usize) -> Result<Vec<FrameRef>, SourceError> {
        if let Some(e) = self.pending.take() {
            self.done = true;
            return Err(e.into());
        }
        let mut batch = Vec::with_capacity(max.min(64));
        while batch.len() < max && !self.done {
            let item = self.frames.as_ref().and_then(|rx| rx.recv().ok());
            let Some(item) = item else {
                self.done = true;
                if let Err(e) = self.finish() {
                    self.pending = Some(e);
                }
                break;
            };
            match self.frame(item) {
                Ok(frame) => {
                    batch.push(frame);
                    self.next_index += 1;
                }
                Err(e) => {
                    self.done = true;
                    self.shut_down();
                    self.pending = Some(e);
                }
            }
        }
        if batch.is_empty() {
            if let Some(e) = self.pending.take() {
                return Err(e.into());
            }
        }
        Ok(batch)
    }
}

impl VideoSource {
    /// Stops ffmpeg and its reader threads.
    fn shut_down(&mut self) {
        self.frames = None;
        if let Some(mut child) = self.child.take() {
            kill_and_reap(&mut child);
        }
        join(&mut self.reader);
        join(&mut self.stderr);
    }
}

impl Drop for VideoSource {
    fn drop(&mut self) {
        self.shut_down();
    }
}

/// What the video holds, from ffprobe (frames counted from the packets where the container
/// does not say).
///
/// # Errors
/// [`VideoError`] when ffprobe is missing or the file is not a video it reads.
pub fn inspect(path: &Path) -> Result<VideoInfo, SourceError> {
    let mut probe = probe(path)?;
    if probe.frames.is_none() {
        probe.frames = count_packets(path)?;
    }
    Ok(video_info(path, &probe))
}

fn video_info(path: &Path, probe: &Probe) -> VideoInfo {
    VideoInfo {
        path: path.to_path_buf(),
        container: probe.container.clone(),
        codec: probe.codec.clone(),
        pixel_format: probe.pixel_format.clone(),
        width: probe.width,
        height: probe.height,
        frames: probe.frames,
        fps: probe.fps,
        duration_s: probe.duration_s,
        bits: if probe.source_bits > 8 { 16 } else { 8 },
    }
}

/// The decoded frames the channel holds: two default batches, at most [`MAX_BUFFERED_BYTES`].
fn channel_capacity(frame_bytes: usize) -> usize {
    let batches = 2 * 16 * rayon::current_num_threads();
    batches.min(MAX_BUFFERED_BYTES / frame_bytes.max(1)).max(2)
}

/// The path as ffmpeg's `file:` protocol, so no name is taken for another protocol or an
/// option.
fn file_url(path: &Path) -> OsString {
    let mut url = OsString::from("file:");
    url.push(path.as_os_str());
    url
}

/// The message for a program that could not be started.
fn spawn_error(path: &Path, program: &'static str, e: std::io::Error) -> VideoError {
    if e.kind() == std::io::ErrorKind::NotFound {
        VideoError::FfmpegMissing { path: path.to_path_buf(), program }
    } else {
        VideoError::Spawn { path: path.to_path_buf(), program, source: e }
    }
}

/// Runs a program to its end and returns its stdout, or its stderr's last lines if it failed.
fn run_capture(path: &Path, program: &'static str, args: &[OsString]) -> Result<Result<Vec<u8>, String>, VideoError> {
    let out =
        Command::new(program).args(args).stdin(Stdio::null()).output().map_err(|e| spawn_error(path, program, e))?;
    if out.status.success() {
        Ok(Ok(out.stdout))
    } else {
        let text = String::from_utf8_lossy(&out.stderr);
        let lines: Vec<String> = text.lines().map(str::trim).filter(|l| !l.is_empty()).map(tidy).collect();
        let tail = lines[lines.len().saturating_sub(STDERR_TAIL_LINES)..].join("; ");
        Ok(Err(if tail.is_empty() { status_text(out.status) } else { tail }))
    }
}

/// 1. The first video stream, from ffprobe's JSON.
fn probe(path: &Path) -> Result<Probe, VideoError> {
    let entries = "format=format_name,duration:stream=codec_name,pix_fmt,width,height,nb_frames,avg_frame_rate,\
                   r_frame_rate,duration,bits_per_raw_sample,color_range";
    let args: Vec<OsString> = ["-v", "error", "-hide_banner", "-show_program_version", "-select_streams", "v:0"]
        .iter()
        .chain(&["-show_entries", entries])
        .map(OsString::from)
        .chain(["-of".into(), "json".into(), file_url(path)])
        .collect();
    match run_capture(path, "ffprobe", &args)? {
        Ok(json) => parse_probe(&json).map_err(|e| match e {
            ProbeParse::NoVideoStream => VideoError::NoVideoStream { path: path.to_path_buf() },
            ProbeParse::Bad(reason) => VideoError::Probe { path: path.to_path_buf(), reason },
        }),
        Err(said) => Err(VideoError::NotAVideo { path: path.to_path_buf(), said }),
    }
}

/// Frames of the first video stream counted from its packets (the file read once, not
/// decoded).
fn count_packets(path: &Path) -> Result<Option<u64>, VideoError> {
    let args: Vec<OsString> = [
        "-v",
        "error",
        "-hide_banner",
        "-select_streams",
        "v:0",
        "-count_packets",
        "-show_entries",
        "stream=nb_read_packets",
        "-of",
        "csv=p=0",
    ]
    .iter()
    .map(OsString::from)
    .chain([file_url(path)])
    .collect();
    match run_capture(path, "ffprobe", &args)? {
        Ok(out) => Ok(String::from_utf8_lossy(&out).trim().trim_end_matches(',').parse().ok()),
        Err(said) => Err(VideoError::NotAVideo { path: path.to_path_buf(), said }),
    }
}

/// Why ffprobe's JSON gives no stream.
#[derive(Debug, PartialEq)]
enum ProbeParse {
    NoVideoStream,
    Bad(String),
}

/// Parses `ffprobe -show_entries … -of json`: numbers come as numbers or as strings, and
/// `N/A` or `0/0` stand for unknown.
fn parse_probe(json: &[u8]) -> Result<Probe, ProbeParse> {
    let v: serde_json::Value = serde_json::from_slice(json).map_err(|e| ProbeParse::Bad(e.to_string()))?;
    let stream =
        v.get("streams").and_then(|s| s.as_array()).and_then(|s| s.first()).ok_or(ProbeParse::NoVideoStream)?;
    let format = v.get("format");
    let text = |obj: Option<&serde_json::Value>, key: &str| -> Option<String> {
        match obj?.get(key)? {
            serde_json::Value::String(s) if !s.is_empty() && s != "N/A" => Some(s.clone()),
            serde_json::Value::Number(n) => Some(n.to_string()),
            _ => None,
        }
    };
    let dim = |key: &str| -> Result<u32, ProbeParse> {
        text(Some(stream), key).map_or(Ok(0), |s| s.parse().map_err(|_| ProbeParse::Bad(format!("{key} {s:?}"))))
    };
    let pixel_format = text(Some(stream), "pix_fmt").unwrap_or_default();
    let full_range = text(Some(stream), "color_range").as_deref() == Some("pc") || pixel_format.starts_with("yuvj");
    let ffmpeg_version = text(v.get("program_version"), "version").and_then(|v| parse_version(&v));
    let raw_bits = text(Some(stream), "bits_per_raw_sample").and_then(|s| s.parse::<u32>().ok());
    let fps = text(Some(stream), "avg_frame_rate")
        .and_then(|r| parse_rate(&r))
        .or_else(|| text(Some(stream), "r_frame_rate").and_then(|r| parse_rate(&r)));
    let duration_s = text(Some(stream), "duration")
        .or_else(|| text(format, "duration"))
        .and_then(|d| d.parse::<f64>().ok())
        .filter(|d| d.is_finite() && *d >= 0.0);
    Ok(Probe {
        container: text(format, "format_name").unwrap_or_default(),
        codec: text(Some(stream), "codec_name").unwrap_or_default(),
        width: dim("width")?,
        height: dim("height")?,
        frames: text(Some(stream), "nb_frames").and_then(|n| n.parse().ok()).filter(|&n| n > 0),
        fps,
        duration_s,
        source_bits: source_bits(&pixel_format, raw_bits),
        full_range,
        ffmpeg_version,
        pixel_format,
    })
}

/// `30000/1001` → 29.97; `0/0`, `N/A` → `None`.
fn parse_rate(text: &str) -> Option<f64> {
    let rate = match text.split_once('/') {
        Some((n, d)) => n.trim().parse::<f64>().ok()? / d.trim().parse::<f64>().ok()?,
        None => text.trim().parse::<f64>().ok()?,
    };
    (rate.is_finite() && rate > 0.0).then_some(rate)
}

/// Bits per sample of a pixel format: the stream's `bits_per_raw_sample` where it gives one,
/// else read from FFmpeg's name (`yuv420p10le` 10, `gray16le` 16, `p010le` 10, `rgb48le` 16,
/// `grayf32le` float, taken as 16; `yuv420p`, `nv12`, `rgb24` 8).
fn source_bits(pixel_format: &str, bits_per_raw_sample: Option<u32>) -> u8 {
    if let Some(b) = bits_per_raw_sample.filter(|&b| (1..=32).contains(&b)) {
        return b.min(16) as u8;
    }
    let name = pixel_format.trim_end_matches("le").trim_end_matches("be");
    if name.contains("f32") || name.contains("f16") {
        return 16;
    }
    // `nv16` and `nv24` are 8-bit 4:2:2 and 4:4:4; `nv20` is 10-bit.
    if name.starts_with("nv") {
        return if name == "nv20" { 10 } else { 8 };
    }
    // The depth ends the name (`yuv420p10`, `gray12`, `ya16`, `bayer_rggb16`, `x2rgb10`), but
    // semi-planar and packed 4-letter names put the chroma layout first (`p010`, `p416`,
    // `y210`), and some give bits per pixel (`rgb48`, `rgba64`, `xv30`, `xv36`).
    let digits_at = name.trim_end_matches(|c: char| c.is_ascii_digit()).len();
    let mut digits = &name[digits_at..];
    if name.len() == 4 && digits.len() == 3 && (name.starts_with('p') || name.starts_with('y')) {
        digits = &digits[1..];
    }
    match digits.parse::<u32>() {
        Ok(d @ 9..=16) => d as u8,
        Ok(30) => 10,
        Ok(36) => 12,
        Ok(48 | 64) => 16,
        _ => 8,
    }
}

/// How the installed ffmpeg is told to pass frames through unchanged.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum FpsMode {
    /// `-fps_mode passthrough` (FFmpeg 5.1 and later).
    FpsMode,
    /// `-vsync passthrough` (earlier releases).
    Vsync,
}

/// `5.1.9-0+deb12u1` → (5, 1); `n4.4.2` → (4, 4); a git build (`N-113000-g…`) → `None`,
/// taken for a recent one.
fn parse_version(word: &str) -> Option<(u32, u32)> {
    let word = word.strip_prefix('n').unwrap_or(word);
    let mut parts = word.split(|c: char| !c.is_ascii_digit());
    let major = parts.next()?.parse().ok()?;
    let minor = parts.next().and_then(|m| m.parse().ok()).unwrap_or(0);
    Some((major, minor))
}

/// 2. ffmpeg decoding the first video stream to raw gray on stdout, each frame's pts in
///    nanoseconds on stderr.
fn ffmpeg_command(path: &Path, probe: &Probe, mode: FpsMode) -> Command {
    let pix_fmt = match probe.encoding() {
        RawEncoding::Mono16 { .. } => "gray16le",
        _ => "gray",
    };
    let filters = format!("settb=1/1000000000,showinfo=checksum=0{}", luma_filter(probe));
    let mut cmd = Command::new("ffmpeg");
    cmd.args(["-hide_banner", "-nostdin", "-nostats", "-loglevel", "level+info", "-noautorotate", "-i"]);
    cmd.arg(file_url(path));
    cmd.args(["-map", "0:v:0", "-an", "-sn", "-dn", "-vf", &filters]);
    match mode {
        FpsMode::FpsMode => cmd.args(["-fps_mode", "passthrough"]),
        FpsMode::Vsync => cmd.args(["-vsync", "passthrough"]),
    };
    cmd.args(["-f", "rawvideo", "-pix_fmt", pix_fmt, "pipe:1"]);
    cmd
}

/// The filters that turn an 8-bit planar YUV frame into gray without the scaler: its Y plane,
/// stretched from 16–235 to 0–255 where the stream is limited range (what the scaler's
/// conversion to `gray` gives, value for value, in a third less time). Other formats go
/// through the scaler (`-pix_fmt`).
fn luma_filter(probe: &Probe) -> &'static str {
    let name = probe.pixel_format.as_str();
    let planar_8_bit_yuv = name.starts_with("yuv") && name.ends_with('p') && probe.source_bits <= 8;
    match (planar_8_bit_yuv, probe.full_range) {
        (false, _) => "",
        (true, true) => ",extractplanes=y",
        (true, false) => ",extractplanes=y,lut=c0='clip((val-16)*255/219+0.5\\,0\\,255)'",
    }
}

/// Parses one `showinfo` frame line:
/// `[Parsed_showinfo_1 @ 0x…] [info] n:   3 pts:55000000 pts_time:0.055 … s:128x128 …`.
fn parse_showinfo(line: &str) -> Option<ShowinfoFrame> {
    let (context, rest) = line.strip_prefix('[')?.split_once(']')?;
    if !context.contains("showinfo") {
        return None;
    }
    let rest = rest.trim_start();
    let rest = match rest.strip_prefix('[') {
        Some(r) => r.split_once(']')?.1.trim_start(),
        None => rest,
    };
    let rest = rest.strip_prefix("n:")?;
    let field = |key: &str| -> Option<&str> {
        let at = rest.find(key)?;
        rest[at + key.len()..].split_whitespace().next()
    };
    // The filter's own counter (restarting when the graph is rebuilt): only tells a frame line.
    rest.split_whitespace().next()?.parse::<u64>().ok()?;
    let pts_ns = field(" pts:").and_then(|p| p.parse::<i64>().ok());
    let size = field(" s:").and_then(|s| {
        let (w, h) = s.split_once('x')?;
        Some((w.parse().ok()?, h.parse().ok()?))
    });
    Some(ShowinfoFrame { pts_ns, size })
}

/// An ffmpeg or ffprobe stderr line for a message: without the level tag, the context's
/// address (`[h264 @ 0x55d0…]` becomes `[h264]`) and the `file:` before the path.
fn tidy(line: &str) -> String {
    let mut out = String::with_capacity(line.len());
    let mut rest = line;
    while let Some(at) = rest.find(" @ 0x") {
        out.push_str(&rest[..at]);
        rest = rest[at + 5..].trim_start_matches(|c: char| c.is_ascii_hexdigit());
    }
    out.push_str(rest);
    for level in ["[warning] ", "[error] ", "[fatal] ", "[panic] ", "[info] "] {
        out = out.replace(level, "");
    }
    out.replace("file:", "")
}

/// Whether an ffmpeg stderr line (with `-loglevel level+…`) is a warning or an error.
fn is_complaint(line: &str) -> bool {
    ["[warning]", "[error]", "[fatal]", "[panic]"].iter().any(|l| line.contains(l)) || line.contains("received signal")
}

/// Reads ffmpeg's stderr: `showinfo` frames go to `meta`, complaints to `tail`.
fn spawn_stderr_reader(
    stderr: ChildStderr,
    meta: Sender<ShowinfoFrame>,
    tail: Arc<Mutex<VecDeque<String>>>,
) -> JoinHandle<()> {
    std::thread::spawn(move || {
        let mut reader = BufReader::new(stderr);
        let mut line = Vec::new();
        loop {
            line.clear();
            match reader.read_until(b'\n', &mut line) {
                Ok(0) | Err(_) => break,
                Ok(_) => {}
            }
            let text = String::from_utf8_lossy(&line);
            let text = text.trim_end();
            if let Some(frame) = parse_showinfo(text) {
                // The frame reader may have stopped; the lines are still drained.
                let _ = meta.send(frame);
            } else if is_complaint(text) {
                if let Ok(mut t) = tail.lock() {
                    if t.len() == STDERR_TAIL_LINES {
                        t.pop_front();
                    }
                    t.push_back(tidy(text));
                }
            }
        }
    })
}

/// 4. Reads whole frames from ffmpeg's stdout, each with its `showinfo` line, into `frames`.
fn spawn_frame_reader(
    path: PathBuf,
    stdout: ChildStdout,
    frame_bytes: usize,
    meta: Receiver<ShowinfoFrame>,
    frames: SyncSender<Item>,
) -> JoinHandle<()> {
    std::thread::spawn(move || {
        let mut stdout = stdout;
        for index in 0.. {
            let mut data = Vec::with_capacity(frame_bytes);
            let item = match (&mut stdout).take(frame_bytes as u64).read_to_end(&mut data) {
                Ok(0) => break,
                Ok(n) if n < frame_bytes => Item::Partial(n),
                // The frame's line was written before its pixels; it may still be in transit.
                Ok(_) => match meta.recv_timeout(FRAME_INFO_WAIT) {
                    Ok(m) => Item::Frame(data, Some(m)),
                    // ffmpeg has exited and its stderr is read to the end.
                    Err(RecvTimeoutError::Disconnected) => Item::Frame(data, None),
                    Err(RecvTimeoutError::Timeout) => {
                        Item::Failed(VideoError::NoFrameInfo { path: path.clone(), frame: index })
                    }
                },
                Err(source) => Item::Failed(VideoError::Read { path: path.clone(), frame: index, source }),
            };
            let last = !matches!(item, Item::Frame(..));
            if frames.send(item).is_err() || last {
                break;
            }
        }
    })
}

/// Kills a child and waits for it, so no zombie is left.
fn kill_and_reap(child: &mut Child) {
    // An exited child cannot be killed: the error says so and the wait reaps it.
    let _ = child.kill();
    let _ = child.wait();
}

fn join(handle: &mut Option<JoinHandle<()>>) {
    if let Some(h) = handle.take() {
        // A reader thread that panicked has nothing left to hand on.
        let _ = h.join();
    }
}

fn status_text(status: ExitStatus) -> String {
    match status.code() {
        Some(code) => format!("exit status {code}"),
        None => format!("{status}"),
    }
}

fn tail_text(tail: &Mutex<VecDeque<String>>) -> String {
    let lines: Vec<String> = tail.lock().map(|t| t.iter().cloned().collect()).unwrap_or_default();
    if lines.is_empty() {
        "no warning or error on its stderr".to_string()
    } else {
        lines.join("; ")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MKV_JSON: &str = r#"{
        "programs": [],
        "streams": [{"codec_name": "ffv1", "width": 128, "height": 128, "pix_fmt": "gray16le",
                     "r_frame_rate": "55/1", "avg_frame_rate": "55/1", "bits_per_raw_sample": "16"}],
        "format": {"format_name": "matroska,webm", "duration": "0.545000"}
    }"#;

    #[test]
    fn ffprobe_json_of_a_matroska_file() {
        let p = parse_probe(MKV_JSON.as_bytes()).unwrap();
        assert_eq!(p.container, "matroska,webm");
        assert_eq!(p.codec, "ffv1");
        assert!(!p.lossy());
        assert_eq!((p.width, p.height), (128, 128));
        assert_eq!(p.frames, None);
        assert_eq!(p.fps, Some(55.0));
        assert_eq!(p.duration_s, Some(0.545));
        assert_eq!(p.source_bits, 16);
        assert_eq!(p.encoding(), RawEncoding::Mono16 { big_endian: false });
    }

    #[test]
    fn ffprobe_json_of_an_mp4_file() {
        let json = r#"{"streams": [{"codec_name": "h264", "width": 640, "height": 480, "pix_fmt": "yuv420p",
            "r_frame_rate": "30000/1001", "avg_frame_rate": "30000/1001", "duration": "1.001000",
            "bits_per_raw_sample": "8", "nb_frames": "30"}],
            "format": {"format_name": "mov,mp4,m4a,3gp,3g2,mj2", "duration": "1.001000"}}"#;
        let p = parse_probe(json.as_bytes()).unwrap();
        assert!(p.lossy(), "H.264");
        assert_eq!(p.frames, Some(30));
        assert!((p.fps.unwrap() - 29.97002997).abs() < 1e-6);
        assert_eq!(p.source_bits, 8);
        assert_eq!(p.encoding(), RawEncoding::Mono8);
        assert!(luma_filter(&p).contains("extractplanes=y,lut"));
        let full = Probe { pixel_format: "yuvj420p".into(), full_range: true, ..p.clone() };
        assert_eq!(luma_filter(&full), ",extractplanes=y");
        let deep = Probe { pixel_format: "yuv420p10le".into(), source_bits: 10, ..p.clone() };
        assert_eq!(luma_filter(&deep), "");
        let nv12 = Probe { pixel_format: "nv12".into(), ..p };
        assert_eq!(luma_filter(&nv12), "");
    }

    #[test]
    fn ffprobe_json_without_video_or_with_nonsense() {
        assert_eq!(parse_probe(br#"{"streams": [], "format": {}}"#), Err(ProbeParse::NoVideoStream));
        assert_eq!(parse_probe(br#"{}"#), Err(ProbeParse::NoVideoStream));
        assert!(matches!(parse_probe(b"not json"), Err(ProbeParse::Bad(_))));
        let bad = br#"{"streams": [{"width": "wide"}]}"#;
        assert!(matches!(parse_probe(bad), Err(ProbeParse::Bad(r)) if r.contains("width")));
        // Unknowns: N/A, 0/0, missing fields.
        let p = parse_probe(br#"{"streams": [{"avg_frame_rate": "0/0", "r_frame_rate": "25/1", "nb_frames": "N/A"}]}"#)
            .unwrap();
        assert_eq!((p.width, p.height, p.frames, p.fps, p.duration_s), (0, 0, None, Some(25.0), None));
    }

    #[test]
    fn rates() {
        assert_eq!(parse_rate("55/1"), Some(55.0));
        assert_eq!(parse_rate("0/0"), None);
        assert_eq!(parse_rate("N/A"), None);
        assert_eq!(parse_rate("-5/1"), None);
        assert_eq!(parse_rate("12.5"), Some(12.5));
    }

    #[test]
    fn bits_of_pixel_formats() {
        for (fmt, bits) in [
            ("yuv420p", 8),
            ("yuvj420p", 8),
            ("nv12", 8),
            ("gray", 8),
            ("rgb24", 8),
            ("bgr0", 8),
            ("yuv420p10le", 10),
            ("yuv444p12be", 12),
            ("gray16le", 16),
            ("gray10le", 10),
            ("p010le", 10),
            ("p016le", 16),
            ("y210le", 10),
            ("rgb48le", 16),
            ("bgra64be", 16),
            ("ya16le", 16),
            ("bayer_rggb16le", 16),
            ("bayer_rggb8", 8),
            ("grayf32le", 16),
            ("rgb565le", 8),
            ("nv16", 8),
            ("nv20le", 10),
            ("xv36le", 12),
            ("rgba64le", 16),
            ("x2rgb10le", 10),
            ("", 8),
        ] {
            assert_eq!(source_bits(fmt, None), bits, "{fmt}");
        }
        assert_eq!(source_bits("yuv420p", Some(10)), 10);
        assert_eq!(source_bits("gray16le", Some(0)), 16);
    }

    #[test]
    fn showinfo_lines() {
        let line = "[Parsed_showinfo_1 @ 0x5621a26f39c0] [info] n:   3 pts:55000000 pts_time:0.055   pos:    65491 \
                    fmt:gray16le sar:0/1 s:128x128 i:P iskey:0 type:I ";
        assert_eq!(parse_showinfo(line), Some(ShowinfoFrame { pts_ns: Some(55_000_000), size: Some((128, 128)) }));
        // Without the level prefix, a later release's fields, no pts, negative pts.
        let later = "[Parsed_showinfo_1 @ 0x1] n: 120 pts:-33366667 pts_time:-0.0333667 duration:33366667 \
                     duration_time:0.0333667 fmt:yuv420p cl:left sar:1/1 s:640x480 i:P iskey:1 type:I";
        assert_eq!(parse_showinfo(later).unwrap().pts_ns, Some(-33_366_667));
        assert_eq!(parse_showinfo(later).unwrap().size, Some((640, 480)));
        let nopts = "[Parsed_showinfo_1 @ 0x1] [info] n:   0 pts:  NOPTS pts_time:NOPTS pos: -1 fmt:gray s:4x2";
        assert_eq!(parse_showinfo(nopts), Some(ShowinfoFrame { pts_ns: None, size: Some((4, 2)) }));
        // Not frame lines.
        for other in [
            "[Parsed_showinfo_1 @ 0x1] [info] config in time_base: 1/1000000000, frame_rate: 55/1",
            "[Parsed_showinfo_1 @ 0x1] [info] color_range:pc color_space:unknown",
            "[h264 @ 0x1] [error] n: 3 pts:5",
            "[info] Stream mapping:",
            "",
        ] {
            assert_eq!(parse_showinfo(other), None, "{other}");
        }
    }

    #[test]
    fn versions() {
        assert_eq!(parse_version("5.1.9-0+deb12u1"), Some((5, 1)));
        assert_eq!(parse_version("n4.4.2"), Some((4, 4)));
        assert_eq!(parse_version("7.0"), Some((7, 0)));
        assert_eq!(parse_version("N-113000-gabc"), None);
        assert_eq!(parse_version(""), None);
    }

    #[test]
    fn complaints_and_names() {
        assert!(is_complaint("[mov,mp4 @ 0x1] [error] moov atom not found"));
        assert!(is_complaint("[warning] something"));
        assert!(!is_complaint("[info] Stream mapping:"));
        assert!(is_complaint("[info] Exiting normally, received signal 2."));
        assert_eq!(
            tidy("[mov,mp4,m4a,3gp,3g2,mj2 @ 0x55befd3aa280] [error] moov atom not found"),
            "[mov,mp4,m4a,3gp,3g2,mj2] moov atom not found"
        );
        assert_eq!(tidy("[error] file:t.mp4: Invalid data"), "t.mp4: Invalid data");
        assert_eq!(crate::io::source::frame_label(123), "frame_000123");
        assert!(channel_capacity(1280 * 1024) >= 2);
        assert_eq!(channel_capacity(usize::MAX), 2);
        assert_eq!(file_url(Path::new("a:b.mp4")), OsString::from("file:a:b.mp4"));
    }
}
