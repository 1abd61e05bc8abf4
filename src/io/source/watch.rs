//! A folder the camera software is still writing into ([`WatchSource`]): each frame is handed
//! out once its file is complete, in name order, as it arrives.
//!
//! # Completion
//! A frame file (`.png`, `.tif`, `.tiff`) is complete when
//! - the writer closes it after writing (inotify `IN_CLOSE_WRITE`), or it is renamed into the
//!   folder (`IN_MOVED_TO`); or
//! - in the polling fallback (no inotify, or the folder cannot be watched), and for files that
//!   were already there when the watch started, its size and modification time have not
//!   changed for [`WatchOptions::settle`] (or, in the first listing only, it was last modified
//!   longer ago than that).
//!
//! Metadata changes (`chmod`, `touch`) are ignored. A file written again after its close and
//! before it was handed out is being written again: complete at its next close or once it has
//! settled.
//!
//! A half-written file is never handed out; a file deleted before it was measured, or still
//! being written when the watch ends, is handed out as [`FrameData::Unreadable`] with what
//! happened, so it keeps its row.
//!
//! # End
//! The watch ends on [`WatchOptions::stop`], after [`WatchOptions::idle_timeout`], or when the
//! folder is deleted or moved away (an event on the folder itself, a failed listing, or a look
//! every 250 ms whether it is still there).
//!
//! # Order
//! Complete frames are released in name order (numbers in names compared as numbers). A
//! complete frame is released at once unless a file with a smaller name is still being
//! written; then it waits for that file up to [`WatchOptions::reorder_window`] from its own
//! completion. A frame that completes after a frame with a larger name was released is
//! measured when it arrives, after it (it is counted in [`WatchReport::late`]).
//!
//! # Times
//! With a frame rate, frame `i` is at `i / fps`. Without, a frame's time is its file's
//! modification time (when it was last written) relative to the first frame's, never earlier
//! than the frame before it: a wall clock, not the camera's.
//!
//! The work runs on an observer thread that stamps each frame with the instant it saw the
//! file complete ([`FrameRef::ready`]), so latency counts the time a frame waits while the
//! pipeline is busy with earlier ones.

use std::collections::{BTreeMap, HashMap, HashSet, VecDeque};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender, TryRecvError};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant, SystemTime};

use notify::event::{AccessKind, AccessMode, EventKind, ModifyKind, RenameMode};
use notify::Watcher;

use super::folder::{is_frame_name, natural_key, NaturalPart};
use crate::io::source::{FrameData, FrameRef, FrameSource};
use crate::io::SourceError;

/// A watched folder that cannot be followed.
#[derive(Debug, thiserror::Error)]
pub enum WatchError {
    /// The path is not a folder that can be listed.
    #[error("watched folder {path}: {reason}")]
    Folder {
        /// The folder.
        path: PathBuf,
        /// Why it cannot be followed.
        reason: String,
    },
    /// The watch ended before a frame whose size can be read was complete.
    #[error("watched folder {path}: {end} before a readable frame arrived ({frames} unreadable)")]
    NoFrame {
        /// The folder.
        path: PathBuf,
        /// Why the watch ended.
        end: WatchEnd,
        /// Frames that arrived but whose header could not be read.
        frames: usize,
    },
    /// The observer thread could not be started.
    #[error("watched folder {path}: cannot start the observer thread: {source}")]
    Thread {
        /// The folder.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// A bad option.
    #[error("watch option {name}: {reason}")]
    Option {
        /// The option.
        name: &'static str,
        /// What is wrong.
        reason: String,
    },
}

/// The longest duration a [`WatchOptions`] field may hold (about 31 years), s.
pub const MAX_DURATION: Duration = Duration::from_secs(1_000_000_000);

/// How often the observer looks whether its folder is still there.
const FOLDER_CHECK: Duration = Duration::from_millis(250);

/// Why a watch ends when its folder goes.
const FOLDER_REMOVED: &str = "the folder was removed or moved away";

/// How a [`WatchSource`] follows its folder.
#[derive(Clone, Debug)]
pub struct WatchOptions {
    /// A frame rate, frames/s: frame `i` at `i / fps`. Without, file modification times.
    pub fps: Option<f64>,
    /// End the watch when no file has appeared, grown, completed or gone for this long.
    pub idle_timeout: Option<Duration>,
    /// How long a complete frame waits for a smaller-named file still being written.
    pub reorder_window: Duration,
    /// How long a file's size and modification time must stay unchanged to be taken as
    /// complete when it is found by listing (polling, and files there at the start).
    pub settle: Duration,
    /// How often the folder is listed in the polling fallback, and files found by listing are
    /// looked at while they settle.
    pub poll_interval: Duration,
    /// Poll even where inotify would work.
    pub force_polling: bool,
    /// Set from outside (Ctrl-C) to end the watch; frames already complete are still handed out.
    pub stop: Arc<AtomicBool>,
}

impl Default for WatchOptions {
    fn default() -> Self {
        WatchOptions {
            fps: None,
            idle_timeout: None,
            reorder_window: Duration::from_millis(250),
            settle: Duration::from_millis(200),
            poll_interval: Duration::from_millis(10),
            force_polling: false,
            stop: Arc::new(AtomicBool::new(false)),
        }
    }
}

/// How completion is detected.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Detection {
    /// inotify events: close after writing, rename into place.
    Events,
    /// Listing the folder: a file is complete once its size has settled.
    Polling {
        /// Why events are not used.
        why: String,
    },
}

impl std::fmt::Display for Detection {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Detection::Events => write!(f, "inotify (a frame is taken when its file is closed or renamed in)"),
            Detection::Polling { why } => write!(f, "polling ({why}; a frame is taken once its size has settled)"),
        }
    }
}

/// Why a watch ended.
#[derive(Clone, Debug, PartialEq)]
pub enum WatchEnd {
    /// No file activity for the idle timeout, s.
    Idle(f64),
    /// The stop flag was set (Ctrl-C, SIGTERM).
    Stopped,
    /// The folder could no longer be listed or watched.
    FolderGone(String),
}

impl std::fmt::Display for WatchEnd {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            WatchEnd::Idle(s) => write!(f, "no new frame for {s} s"),
            WatchEnd::Stopped => write!(f, "interrupted"),
            WatchEnd::FolderGone(why) => write!(f, "folder lost: {why}"),
        }
    }
}

/// What a watch did, once it has ended.
#[derive(Clone, Debug, PartialEq)]
pub struct WatchReport {
    /// Why it ended.
    pub end: WatchEnd,
    /// Frames handed out.
    pub frames: usize,
    /// Frames released after a frame with a larger name (out of name order), by name.
    pub late: Vec<String>,
}

/// When each handed-out frame became complete, by frame index: a sink takes them to give
/// each row its latency.
#[derive(Clone, Debug, Default)]
pub struct ReadyTimes(Arc<Mutex<HashMap<usize, Instant>>>);

impl ReadyTimes {
    /// Records frame `index`'s instant.
    fn insert(&self, index: usize, ready: Instant) {
        if let Ok(mut map) = self.0.lock() {
            map.insert(index, ready);
        }
    }

    /// Frame `index`'s instant, forgotten once taken.
    pub fn take(&self, index: usize) -> Option<Instant> {
        self.0.lock().ok().and_then(|mut map| map.remove(&index))
    }
}

/// A folder followed as the camera writes into it; frames in name order, each once complete.
pub struct WatchSource {
    dir: PathBuf,
    frames: Receiver<Message>,
    buffer: VecDeque<FrameRef>,
    size: (u32, u32),
    detection: Detection,
    report: Option<WatchReport>,
    ready: ReadyTimes,
    closed: Arc<AtomicBool>,
    /// Kept alive for the watch: dropping it ends the inotify events.
    _watcher: Option<notify::RecommendedWatcher>,
}

/// What the observer thread sends.
enum Message {
    Frame(FrameRef),
    End(WatchReport),
}

impl WatchSource {
    /// Starts following `dir` and waits for the first complete frame whose size can be read
    /// (frames there already count: they are handed out first, in name order).
    ///
    /// # Errors
    /// [`WatchError`] when `dir` is not a folder, the options are bad, or the watch ends
    /// (idle, stopped, folder gone) before a readable frame is complete.
    pub fn open(dir: &Path, options: WatchOptions) -> Result<WatchSource, WatchError> {
        if let Some(fps) = options.fps {
            if !(fps > 0.0 && fps.is_finite()) {
                return Err(WatchError::Option { name: "fps", reason: format!("{fps}: must be positive") });
            }
        }
        if options.poll_interval.is_zero() {
            return Err(WatchError::Option { name: "poll_interval", reason: "must be more than 0".into() });
        }
        if options.settle.is_zero() {
            return Err(WatchError::Option { name: "settle", reason: "must be more than 0".into() });
        }
        let durations = [
            ("idle_timeout", options.idle_timeout),
            ("reorder_window", Some(options.reorder_window)),
            ("settle", Some(options.settle)),
            ("poll_interval", Some(options.poll_interval)),
        ];
        for (name, d) in durations {
            if let Some(d) = d.filter(|d| *d > MAX_DURATION) {
                let reason = format!("{} s: at most {} s", d.as_secs_f64(), MAX_DURATION.as_secs());
                return Err(WatchError::Option { name, reason });
            }
        }
        let meta =
            std::fs::metadata(dir).map_err(|e| WatchError::Folder { path: dir.into(), reason: e.to_string() })?;
        if !meta.is_dir() {
            return Err(WatchError::Folder { path: dir.into(), reason: "not a folder".into() });
        }
        // 1. Events first, then the listing: a file closed between the two is seen either way.
        let (event_tx, event_rx) = mpsc::channel::<Stamped>();
        let (watcher, detection) = if options.force_polling {
            (None, Detection::Polling { why: "asked for".into() })
        } else {
            match start_watcher(dir, event_tx) {
                Ok(w) => (Some(w), Detection::Events),
                Err(why) => (None, Detection::Polling { why }),
            }
        };
        // 2. The observer thread lists the folder, then follows it.
        let (frame_tx, frame_rx) = mpsc::channel();
        let closed = Arc::new(AtomicBool::new(false));
        let observer = Observer::new(dir, options, detection == Detection::Events, event_rx, frame_tx, closed.clone());
        std::thread::Builder::new()
            .name("beadscope-watch".into())
            .spawn(move || observer.run())
            .map_err(|source| WatchError::Thread { path: dir.into(), source })?;
        let mut source = WatchSource {
            dir: dir.to_path_buf(),
            frames: frame_rx,
            buffer: VecDeque::new(),
            size: (0, 0),
            detection,
            report: None,
            ready: ReadyTimes::default(),
            closed,
            _watcher: watcher,
        };
        // 3. The frame size comes from the first frame whose header reads.
        loop {
            match source.receive(None) {
                Some(frame) => {
                    let size = frame.dimensions().ok();
                    source.buffer.push_back(frame);
                    if let Some(size) = size {
                        source.size = size;
                        return Ok(source);
                    }
                }
                None => {
                    let end = source.report.as_ref().map_or(WatchEnd::Stopped, |r| r.end.clone());
                    return Err(WatchError::NoFrame { path: source.dir.clone(), end, frames: source.buffer.len() });
                }
            }
        }
    }

    /// How completion is detected.
    pub fn detection(&self) -> &Detection {
        &self.detection
    }

    /// Each handed-out frame's completion instant, for the sink that writes its row.
    pub fn ready_times(&self) -> ReadyTimes {
        self.ready.clone()
    }

    /// What the watch did, once it has ended (after `next_batch` returned no frames).
    pub fn report(&self) -> Option<&WatchReport> {
        self.report.as_ref()
    }

    /// The next frame from the observer: waits up to `wait` (`None`: until there is one or
    /// the watch ends); `None` when there is none.
    fn receive(&mut self, wait: Option<Duration>) -> Option<FrameRef> {
        if self.report.is_some() {
            return None;
        }
        let message = match wait {
            None => self.frames.recv().ok(),
            Some(d) if d.is_zero() => match self.frames.try_recv() {
                Ok(m) => Some(m),
                Err(TryRecvError::Empty) => return None,
                Err(TryRecvError::Disconnected) => None,
            },
            Some(d) => match self.frames.recv_timeout(d) {
                Ok(m) => Some(m),
                Err(RecvTimeoutError::Timeout) => return None,
                Err(RecvTimeoutError::Disconnected) => None,
            },
        };
        match message {
            Some(Message::Frame(f)) => Some(f),
            Some(Message::End(report)) => {
                self.report = Some(report);
                None
            }
            None => {
                // The observer is gone without a report: it can only have lost its folder.
                self.report = Some(WatchReport {
                    end: WatchEnd::FolderGone("the observer stopped".into()),
                    frames: 0,
                    late: Vec::new(),
                });
                None
            }
        }
    }
}

impl Drop for WatchSource {
    fn drop(&mut self) {
        self.closed.store(true, Ordering::Relaxed);
    }
}

impl FrameSource for WatchSource {
    fn len_hint(&self) -> Option<usize> {
        None
    }

    fn frame_size(&self) -> (u32, u32) {
        self.size
    }

    /// Blocks until at least one frame is complete or the watch ends; then hands out what is
    /// ready, up to `max`.
    fn next_batch(&mut self, max: usize) -> Result<Vec<FrameRef>, SourceError> {
        let max = max.max(1);
        if self.buffer.is_empty() {
            if let Some(f) = self.receive(None) {
                self.buffer.push_back(f);
            }
        }
        while self.buffer.len() < max {
            match self.receive(Some(Duration::ZERO)) {
                Some(f) => self.buffer.push_back(f),
                None => break,
            }
        }
        let n = self.buffer.len().min(max);
        let mut batch: Vec<FrameRef> = self.buffer.drain(..n).collect();
        for f in &mut batch {
            // Deleted between its completion and now: say so, not the decoder's "not found".
            if let FrameData::File(path) = &f.data {
                if matches!(path.try_exists(), Ok(false)) {
                    f.data = FrameData::Unreadable(format!("{}: deleted before it was measured", f.name));
                }
            }
            if let Some(ready) = f.ready {
                self.ready.insert(f.index, ready);
            }
        }
        Ok(batch)
    }
}

/// An inotify event with the instant the handler got it.
type Stamped = (Instant, notify::Result<notify::Event>);

/// inotify on `dir` (not its subfolders), or why it cannot be had.
fn start_watcher(dir: &Path, tx: Sender<Stamped>) -> Result<notify::RecommendedWatcher, String> {
    let config =
        notify::Config::default().with_event_kinds(notify::EventKindMask::CORE | notify::EventKindMask::ACCESS_CLOSE);
    let handler = move |event: notify::Result<notify::Event>| {
        let _ = tx.send((Instant::now(), event));
    };
    let mut watcher = notify::RecommendedWatcher::new(handler, config).map_err(|e| e.to_string())?;
    if notify::RecommendedWatcher::kind() == notify::WatcherKind::PollWatcher {
        return Err("no file events on this platform".into());
    }
    watcher.watch(dir, notify::RecursiveMode::NonRecursive).map_err(|e| e.to_string())?;
    Ok(watcher)
}

/// `t + d`, or, when that is beyond what an instant can hold, as late as `t` can be made.
fn later(t: Instant, d: Duration) -> Instant {
    t.checked_add(d).or_else(|| t.checked_add(MAX_DURATION)).unwrap_or(t)
}

/// A file seen but not yet handed out.
#[derive(Debug)]
enum FileState {
    /// Being written. `by_settle`: found by listing, so it is complete once `size` and
    /// `mtime` stayed unchanged for the settle time since `changed` (or a close event comes).
    Writing { size: u64, mtime: Option<SystemTime>, changed: Instant, by_settle: bool },
    /// Complete since `ready`, last written at `written`.
    Complete { ready: Instant, written: SystemTime },
    /// Gone before it was handed out (its row says why).
    Lost { ready: Instant, why: String },
}

/// Files keyed by name order.
type Key = (Vec<NaturalPart>, String);

/// The observer thread's state.
struct Observer {
    dir: PathBuf,
    options: WatchOptions,
    events: Option<Receiver<Stamped>>,
    out: Sender<Message>,
    closed: Arc<AtomicBool>,
    files: BTreeMap<Key, FileState>,
    /// Names handed out (their later events are ignored).
    released: HashSet<String>,
    /// The largest name handed out, to tell late frames.
    last_released: Option<Key>,
    late: Vec<String>,
    next_index: usize,
    /// The first frame's write time, and the last time given (times never go back).
    first_written: Option<SystemTime>,
    last_time_s: f64,
    last_activity: Instant,
    next_scan: Instant,
    /// When to look next whether the folder is still there.
    next_folder_check: Instant,
    /// The first listing runs: files last written longer ago than the settle time are
    /// complete at once (later, a lagging file server clock must not make a half-written
    /// file look old).
    starting: bool,
    /// Set when an event says the folder itself went away.
    folder_gone: bool,
}

impl Observer {
    fn new(
        dir: &Path,
        options: WatchOptions,
        events: bool,
        event_rx: Receiver<Stamped>,
        out: Sender<Message>,
        closed: Arc<AtomicBool>,
    ) -> Observer {
        let now = Instant::now();
        Observer {
            dir: dir.to_path_buf(),
            options,
            events: events.then_some(event_rx),
            out,
            closed,
            files: BTreeMap::new(),
            released: HashSet::new(),
            last_released: None,
            late: Vec::new(),
            next_index: 0,
            first_written: None,
            last_time_s: 0.0,
            last_activity: now,
            next_scan: now,
            next_folder_check: now + FOLDER_CHECK,
            starting: true,
            folder_gone: false,
        }
    }

    /// Follows the folder until the watch ends; then hands out what is left and the report.
    fn run(mut self) {
        // Frames already there: listed, and those settled long ago complete at once.
        let first = self.scan(Instant::now());
        self.starting = false;
        let end = match first {
            Ok(()) => self.follow(),
            Err(why) => WatchEnd::FolderGone(why),
        };
        self.finish(end);
    }

    /// The main loop: events or listings, releases, until the watch ends.
    fn follow(&mut self) -> WatchEnd {
        loop {
            let now = Instant::now();
            if self.options.stop.load(Ordering::Relaxed) || self.closed.load(Ordering::Relaxed) {
                return WatchEnd::Stopped;
            }
            // 1. The folder itself: an event on it, or not there any more.
            if now >= self.next_folder_check {
                self.next_folder_check = later(now, FOLDER_CHECK);
                if !self.dir.is_dir() {
                    self.folder_gone = true;
                }
            }
            if self.folder_gone {
                return WatchEnd::FolderGone(FOLDER_REMOVED.into());
            }
            // 2. Listing: the polling fallback, and files that settle.
            let settling = self.files.values().any(|f| matches!(f, FileState::Writing { by_settle: true, .. }));
            if now >= self.next_scan && (self.events.is_none() || settling) {
                let result = if self.events.is_none() { self.scan(now) } else { self.check_settling(now) };
                if let Err(why) = result {
                    let removed = !self.dir.is_dir();
                    return WatchEnd::FolderGone(if removed { FOLDER_REMOVED.into() } else { why });
                }
                self.next_scan = later(now, self.options.poll_interval);
            }
            // 3. Hand out what may go.
            if !self.release(Instant::now(), false) {
                return WatchEnd::Stopped;
            }
            // 4. Idle?
            let now = Instant::now();
            if let Some(idle) = self.options.idle_timeout {
                if now.duration_since(self.last_activity) >= idle && !self.holds_complete() {
                    return WatchEnd::Idle(idle.as_secs_f64());
                }
            }
            // 5. Wait for an event or the next deadline.
            let wait = self.next_wake(now);
            match &self.events {
                Some(rx) => match rx.recv_timeout(wait) {
                    Ok(stamped) => {
                        self.on_event(stamped);
                        let pending: Vec<Stamped> = self.events.iter().flat_map(|rx| rx.try_iter()).collect();
                        for stamped in pending {
                            self.on_event(stamped);
                        }
                    }
                    Err(RecvTimeoutError::Timeout) => {}
                    Err(RecvTimeoutError::Disconnected) => return WatchEnd::FolderGone("file events ended".into()),
                },
                None => std::thread::sleep(wait),
            }
        }
    }

    /// Whether a complete or lost file waits to be handed out.
    fn holds_complete(&self) -> bool {
        self.files.values().any(|f| !matches!(f, FileState::Writing { .. }))
    }

    /// How long to wait: until the next listing, the end of a reorder wait, the idle timeout,
    /// and never more than 50 ms (the stop flag is looked at between waits).
    fn next_wake(&self, now: Instant) -> Duration {
        let mut wake = later(now, Duration::from_millis(50));
        let settling = self.files.values().any(|f| matches!(f, FileState::Writing { by_settle: true, .. }));
        if self.events.is_none() || settling {
            wake = wake.min(self.next_scan);
        }
        for f in self.files.values() {
            if let FileState::Complete { ready, .. } | FileState::Lost { ready, .. } = f {
                wake = wake.min(later(*ready, self.options.reorder_window));
            }
        }
        if let Some(idle) = self.options.idle_timeout {
            wake = wake.min(later(self.last_activity, idle));
        }
        wake.saturating_duration_since(now).max(Duration::from_micros(200))
    }

    fn key(name: &str) -> Key {
        (natural_key(name), name.to_string())
    }

    /// One inotify event.
    fn on_event(&mut self, (at, event): Stamped) {
        let event = match event {
            Ok(e) => e,
            Err(_) => {
                // A lost or failed event: list the folder and let new files settle.
                self.rescan(at);
                return;
            }
        };
        if event.need_rescan() {
            self.rescan(at);
            return;
        }
        if event.paths.contains(&self.dir)
            && matches!(event.kind, EventKind::Remove(_) | EventKind::Modify(ModifyKind::Name(_)))
        {
            // The folder itself was deleted or moved away.
            self.folder_gone = true;
            return;
        }
        let names: Vec<String> =
            event.paths.iter().filter_map(|p| p.file_name().and_then(|n| n.to_str()).map(str::to_string)).collect();
        match event.kind {
            EventKind::Create(_) => names.iter().for_each(|n| self.on_writing(n, at, false)),
            EventKind::Modify(ModifyKind::Name(RenameMode::From)) => names.iter().for_each(|n| self.on_gone(n, at)),
            EventKind::Modify(ModifyKind::Name(RenameMode::Both)) => {
                if let [from, to] = names.as_slice() {
                    self.on_gone(from, at);
                    self.on_complete(to, at);
                }
            }
            EventKind::Modify(ModifyKind::Name(_)) => names.iter().for_each(|n| self.on_complete(n, at)),
            // chmod, touch, extended attributes: the content is the same.
            EventKind::Modify(ModifyKind::Metadata(_)) => {}
            EventKind::Modify(_) => names.iter().for_each(|n| self.on_writing(n, at, false)),
            EventKind::Access(AccessKind::Close(AccessMode::Write)) => {
                names.iter().for_each(|n| self.on_complete(n, at))
            }
            EventKind::Remove(_) => names.iter().for_each(|n| self.on_gone(n, at)),
            _ => {}
        }
    }

    /// A file is (still) being written.
    fn on_writing(&mut self, name: &str, at: Instant, by_settle: bool) {
        if !is_frame_name(name) || self.released.contains(name) {
            return;
        }
        self.last_activity = at;
        let key = Self::key(name);
        match self.files.get_mut(&key) {
            Some(FileState::Writing { changed, .. }) => *changed = at,
            // Written again after a close: complete again at its next close, or once it has
            // settled (a writer may keep it open this time).
            Some(FileState::Complete { .. }) => {
                self.files.insert(key, FileState::Writing { size: 0, mtime: None, changed: at, by_settle: true });
            }
            Some(state) => *state = FileState::Writing { size: 0, mtime: None, changed: at, by_settle },
            None => {
                self.files.insert(key, FileState::Writing { size: 0, mtime: None, changed: at, by_settle });
            }
        }
    }

    /// A file was closed after writing or renamed into place.
    fn on_complete(&mut self, name: &str, at: Instant) {
        if !is_frame_name(name) || self.released.contains(name) {
            return;
        }
        self.last_activity = at;
        let key = Self::key(name);
        let Ok(meta) = std::fs::metadata(self.dir.join(name)) else {
            // Closed after it was deleted: the deletion is what happened to it.
            if matches!(self.files.get(&key), Some(FileState::Writing { .. } | FileState::Complete { .. })) {
                self.on_gone(name, at);
            }
            return;
        };
        let written = meta.modified().unwrap_or_else(|_| SystemTime::now());
        self.files.insert(key, FileState::Complete { ready: at, written });
    }

    /// A file was deleted or renamed away before it was handed out.
    fn on_gone(&mut self, name: &str, at: Instant) {
        if !is_frame_name(name) || self.released.contains(name) {
            return;
        }
        self.last_activity = at;
        let key = Self::key(name);
        let why = match self.files.get(&key) {
            Some(FileState::Writing { .. }) => "deleted while it was being written",
            Some(FileState::Complete { .. }) => "deleted before it was measured",
            Some(FileState::Lost { .. }) | None => return,
        };
        self.files.insert(key, FileState::Lost { ready: at, why: why.into() });
    }

    /// After lost events: every file not yet known is taken up by listing.
    fn rescan(&mut self, at: Instant) {
        // A failure here shows again at the next listing or event.
        let _ = self.scan(at);
    }

    /// Lists the folder: new files start settling (or, in the first listing, are complete when
    /// last written longer ago than the settle time), settling files are checked, listed files that vanished are
    /// lost.
    fn scan(&mut self, now: Instant) -> Result<(), String> {
        let entries = std::fs::read_dir(&self.dir).map_err(|e| format!("{}: {e}", self.dir.display()))?;
        let mut present: HashSet<String> = HashSet::new();
        for entry in entries.flatten() {
            let Some(name) = entry.file_name().to_str().map(str::to_string) else { continue };
            if !is_frame_name(&name) || self.released.contains(&name) {
                continue;
            }
            let Ok(meta) = entry.metadata() else { continue };
            if !meta.is_file() {
                continue;
            }
            present.insert(name.clone());
            self.observe(&name, meta.len(), meta.modified().ok(), now);
        }
        if self.events.is_none() {
            let vanished: Vec<String> = self
                .files
                .iter()
                .filter(|(k, f)| !present.contains(&k.1) && !matches!(f, FileState::Lost { .. }))
                .map(|(k, _)| k.1.clone())
                .collect();
            for name in vanished {
                self.on_gone(&name, now);
            }
        }
        Ok(())
    }

    /// Looks again at the files that settle (inotify mode: found by listing).
    fn check_settling(&mut self, now: Instant) -> Result<(), String> {
        let names: Vec<String> = self
            .files
            .iter()
            .filter(|(_, f)| matches!(f, FileState::Writing { by_settle: true, .. }))
            .map(|(k, _)| k.1.clone())
            .collect();
        for name in names {
            match std::fs::metadata(self.dir.join(&name)) {
                Ok(meta) => self.observe(&name, meta.len(), meta.modified().ok(), now),
                Err(_) => self.on_gone(&name, now),
            }
        }
        Ok(())
    }

    /// A listed file's size and modification time.
    fn observe(&mut self, name: &str, size: u64, mtime: Option<SystemTime>, now: Instant) {
        let settle = self.options.settle;
        let settled_long_ago = self.starting
            && mtime.and_then(|m| SystemTime::now().duration_since(m).ok()).is_some_and(|age| age >= settle);
        let key = Self::key(name);
        let complete = match self.files.get_mut(&key) {
            None => {
                self.last_activity = now;
                if settled_long_ago {
                    true
                } else {
                    self.files.insert(key.clone(), FileState::Writing { size, mtime, changed: now, by_settle: true });
                    false
                }
            }
            Some(FileState::Writing { size: s, mtime: m, changed, by_settle: true }) => {
                if *s != size || *m != mtime {
                    (*s, *m, *changed) = (size, mtime, now);
                    self.last_activity = now;
                    false
                } else {
                    now.duration_since(*changed) >= settle
                }
            }
            Some(_) => false,
        };
        if complete {
            let written = mtime.unwrap_or_else(SystemTime::now);
            self.files.insert(key, FileState::Complete { ready: now, written });
        }
    }

    /// Hands out, in name order, each complete or lost file that need not wait: none with a
    /// smaller name is being written, or it has waited the reorder window. `ending`: all go.
    /// False when nobody receives the frames any more.
    fn release(&mut self, now: Instant, ending: bool) -> bool {
        let window = self.options.reorder_window;
        let mut blocked = false;
        let mut go: Vec<Key> = Vec::new();
        for (key, state) in &self.files {
            match state {
                FileState::Writing { .. } if ending => go.push(key.clone()),
                FileState::Writing { .. } => blocked = true,
                FileState::Complete { ready, .. } | FileState::Lost { ready, .. } => {
                    if !ending && blocked && ready.checked_add(window).is_none_or(|end| now < end) {
                        break;
                    }
                    go.push(key.clone());
                }
            }
        }
        for key in go {
            let Some(state) = self.files.remove(&key) else { continue };
            let path = self.dir.join(&key.1);
            let (ready, written, data) = match state {
                FileState::Complete { ready, written } => (ready, Some(written), FrameData::File(path)),
                FileState::Lost { ready, why } => (ready, None, FrameData::Unreadable(format!("{}: {why}", key.1))),
                FileState::Writing { changed, .. } => (
                    changed,
                    None,
                    FrameData::Unreadable(format!("{}: still being written when the watch stopped", key.1)),
                ),
            };
            if self.last_released.as_ref().is_some_and(|last| *last > key) {
                self.late.push(key.1.clone());
            } else {
                self.last_released = Some(key.clone());
            }
            let index = self.next_index;
            self.next_index += 1;
            let time_s = self.time_s(index, written);
            self.released.insert(key.1.clone());
            let frame = FrameRef { index, name: key.1, time_s, data, ready: Some(ready) };
            if self.out.send(Message::Frame(frame)).is_err() {
                return false;
            }
        }
        true
    }

    /// The time of frame `index`, s: from the frame rate, else from its write time.
    fn time_s(&mut self, index: usize, written: Option<SystemTime>) -> f64 {
        if let Some(fps) = self.options.fps {
            return index as f64 / fps;
        }
        let written = written.unwrap_or_else(SystemTime::now);
        let first = *self.first_written.get_or_insert(written);
        let t = written.duration_since(first).map_or(0.0, |d| d.as_secs_f64());
        self.last_time_s = self.last_time_s.max(t);
        self.last_time_s
    }

    /// The end: files still being written are lost, everything left is handed out in name
    /// order, then the report.
    fn finish(mut self, end: WatchEnd) {
        let _ = self.release(Instant::now(), true);
        let report = WatchReport { end, frames: self.next_index, late: std::mem::take(&mut self.late) };
        let _ = self.out.send(Message::End(report));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn options(polling: bool) -> WatchOptions {
        WatchOptions {
            idle_timeout: Some(Duration::from_millis(400)),
            force_polling: polling,
            settle: Duration::from_millis(60),
            ..WatchOptions::default()
        }
    }

    fn png(value: u8) -> Vec<u8> {
        let img = image::GrayImage::from_pixel(8, 6, image::Luma([value]));
        let mut bytes = Vec::new();
        img.write_to(&mut std::io::Cursor::new(&mut bytes), image::ImageFormat::Png).unwrap();
        bytes
    }

    fn drain(source: &mut WatchSource) -> Vec<FrameRef> {
        let mut all = Vec::new();
        loop {
            let batch = source.next_batch(4).unwrap();
            if batch.is_empty() {
                return all;
            }
            all.extend(batch);
        }
    }

    #[test]
    fn frames_already_there_come_first_in_name_order() {
        for polling in [false, true] {
            let dir = tempfile::tempdir().unwrap();
            for i in [10, 2, 1] {
                std::fs::write(dir.path().join(format!("f_{i}.png")), png(i as u8)).unwrap();
            }
            std::fs::write(dir.path().join("notes.txt"), b"not a frame").unwrap();
            let mut source = WatchSource::open(dir.path(), options(polling)).unwrap();
            assert_eq!(source.frame_size(), (8, 6));
            let w = dir.path().join("f_11.png");
            std::fs::write(&w, png(11)).unwrap();
            let frames = drain(&mut source);
            let names: Vec<&str> = frames.iter().map(|f| f.name.as_str()).collect();
            assert_eq!(names, ["f_1.png", "f_2.png", "f_10.png", "f_11.png"], "polling {polling}");
            assert!(frames.iter().enumerate().all(|(i, f)| f.index == i && f.ready.is_some()));
            assert!(frames.windows(2).all(|w| w[0].time_s <= w[1].time_s));
            assert_eq!(source.report().unwrap().end, WatchEnd::Idle(0.4));
        }
    }

    #[test]
    fn a_smaller_name_being_written_holds_a_complete_frame() {
        for polling in [false, true] {
            let dir = tempfile::tempdir().unwrap();
            std::fs::write(dir.path().join("f_0.png"), png(0)).unwrap();
            let mut source = WatchSource::open(dir.path(), options(polling)).unwrap();
            assert_eq!(source.next_batch(8).unwrap().len(), 1);
            let bytes = png(1);
            let mut slow = std::fs::File::create(dir.path().join("f_1.png")).unwrap();
            std::io::Write::write_all(&mut slow, &bytes[..bytes.len() / 2]).unwrap();
            std::thread::sleep(Duration::from_millis(30));
            std::fs::write(dir.path().join("f_2.png"), png(2)).unwrap();
            std::thread::sleep(Duration::from_millis(30));
            std::io::Write::write_all(&mut slow, &bytes[bytes.len() / 2..]).unwrap();
            drop(slow);
            let frames = drain(&mut source);
            let names: Vec<&str> = frames.iter().map(|f| f.name.as_str()).collect();
            assert_eq!(names, ["f_1.png", "f_2.png"], "polling {polling}");
            for f in &frames {
                f.decode().unwrap_or_else(|e| panic!("{} (polling {polling}): {e}", f.name));
            }
            assert!(source.report().unwrap().late.is_empty());
        }
    }

    #[test]
    fn a_file_deleted_while_written_keeps_its_frame_with_the_reason() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("f_0.png"), png(0)).unwrap();
        let mut source = WatchSource::open(dir.path(), options(false)).unwrap();
        let half = dir.path().join("f_1.png");
        let mut file = std::fs::File::create(&half).unwrap();
        std::io::Write::write_all(&mut file, &png(1)[..20]).unwrap();
        std::thread::sleep(Duration::from_millis(30));
        std::fs::remove_file(&half).unwrap();
        drop(file);
        let frames = drain(&mut source);
        assert_eq!(frames.len(), 2);
        match &frames[1].data {
            FrameData::Unreadable(why) => assert!(why.contains("deleted while it was being written"), "{why}"),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn stop_flag_ends_the_watch_and_no_frame_is_an_error() {
        let dir = tempfile::tempdir().unwrap();
        let opts = WatchOptions { idle_timeout: None, ..WatchOptions::default() };
        let stop = opts.stop.clone();
        let t = std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(100));
            stop.store(true, Ordering::Relaxed);
        });
        let err = WatchSource::open(dir.path(), opts).err().unwrap();
        t.join().unwrap();
        assert!(matches!(err, WatchError::NoFrame { end: WatchEnd::Stopped, frames: 0, .. }), "{err}");
        assert!(WatchSource::open(&dir.path().join("missing"), options(false)).is_err());
    }

    #[test]
    fn times_from_fps() {
        let dir = tempfile::tempdir().unwrap();
        for i in 0..3 {
            std::fs::write(dir.path().join(format!("f_{i}.png")), png(i)).unwrap();
        }
        let mut source = WatchSource::open(dir.path(), WatchOptions { fps: Some(4.0), ..options(false) }).unwrap();
        let times: Vec<f64> = drain(&mut source).iter().map(|f| f.time_s).collect();
        assert_eq!(times, [0.0, 0.25, 0.5]);
    }

    /// f_1 is open for writing, so f_2 (complete) waits in the reorder window; meanwhile
    /// `chmod` changes f_2's metadata and f_3 is re-opened and written without a close.
    #[test]
    fn metadata_changes_keep_a_frame_complete_and_a_rewritten_one_settles() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("f_0.png"), png(0)).unwrap();
        let opts = WatchOptions { reorder_window: Duration::from_secs(5), ..options(false) };
        let mut source = WatchSource::open(dir.path(), opts).unwrap();
        assert_eq!(source.next_batch(8).unwrap().len(), 1);
        let mut slow = std::fs::File::create(dir.path().join("f_1.png")).unwrap();
        std::fs::write(dir.path().join("f_2.png"), png(2)).unwrap();
        std::fs::write(dir.path().join("f_3.png"), png(3)).unwrap();
        std::thread::sleep(Duration::from_millis(30));
        let f2 = dir.path().join("f_2.png");
        let mut perms = std::fs::metadata(&f2).unwrap().permissions();
        perms.set_readonly(true);
        let chmod_at = Instant::now();
        std::fs::set_permissions(&f2, perms).unwrap();
        let mut again = std::fs::File::options().write(true).open(dir.path().join("f_3.png")).unwrap();
        std::io::Write::write_all(&mut again, &png(3)).unwrap();
        std::io::Write::write_all(&mut slow, &png(1)).unwrap();
        drop(slow);
        let frames = drain(&mut source);
        drop(again);
        let names: Vec<&str> = frames.iter().map(|f| f.name.as_str()).collect();
        assert_eq!(names, ["f_1.png", "f_2.png", "f_3.png"]);
        assert!(frames[1].ready.unwrap() < chmod_at, "f_2 complete since its close, not since the chmod");
        for f in &frames {
            f.decode().unwrap_or_else(|e| panic!("{}: {e}", f.name));
        }
    }

    #[test]
    fn a_removed_folder_ends_the_watch() {
        let parent = tempfile::tempdir().unwrap();
        let dir = parent.path().join("live");
        std::fs::create_dir(&dir).unwrap();
        std::fs::write(dir.join("f_0.png"), png(0)).unwrap();
        for polling in [false, true] {
            let opts = WatchOptions { idle_timeout: None, ..options(polling) };
            let mut source = WatchSource::open(&dir, opts).unwrap();
            assert_eq!(source.next_batch(8).unwrap().len(), 1);
            let moved = parent.path().join("moved");
            std::fs::rename(&dir, &moved).unwrap();
            let start = Instant::now();
            assert!(drain(&mut source).is_empty());
            assert!(start.elapsed() < Duration::from_secs(2), "polling {polling}");
            assert_eq!(source.report().unwrap().end, WatchEnd::FolderGone(FOLDER_REMOVED.into()), "{polling}");
            std::fs::rename(&moved, &dir).unwrap();
        }
        let mut source = WatchSource::open(&dir, WatchOptions { idle_timeout: None, ..options(false) }).unwrap();
        assert_eq!(source.next_batch(8).unwrap().len(), 1);
        std::fs::remove_dir_all(&dir).unwrap();
        assert!(drain(&mut source).is_empty());
        assert_eq!(source.report().unwrap().end, WatchEnd::FolderGone(FOLDER_REMOVED.into()));
    }

    /// A lagging file server clock: a new, half-written file whose modification time is an
    /// hour old still has to settle.
    #[test]
    fn an_old_modification_time_completes_only_files_there_at_the_start() {
        let dir = tempfile::tempdir().unwrap();
        let hour_ago = SystemTime::now() - Duration::from_secs(3600);
        let old = dir.path().join("f_0.png");
        std::fs::write(&old, png(0)).unwrap();
        std::fs::File::options().append(true).open(&old).unwrap().set_modified(hour_ago).unwrap();
        let opts = WatchOptions { settle: Duration::from_millis(300), ..options(true) };
        let start = Instant::now();
        let mut source = WatchSource::open(dir.path(), opts).unwrap();
        assert!(start.elapsed() < Duration::from_millis(250), "a file there at the start is complete at once");
        assert_eq!(source.next_batch(8).unwrap().len(), 1);
        let bytes = png(1);
        let mut half = std::fs::File::create(dir.path().join("f_1.png")).unwrap();
        std::io::Write::write_all(&mut half, &bytes[..bytes.len() / 2]).unwrap();
        half.set_modified(hour_ago).unwrap();
        assert!(source.receive(Some(Duration::from_millis(150))).is_none(), "half-written file handed out");
        std::io::Write::write_all(&mut half, &bytes[bytes.len() / 2..]).unwrap();
        half.set_modified(hour_ago).unwrap();
        drop(half);
        let frames = drain(&mut source);
        assert_eq!(frames.len(), 1);
        frames[0].decode().unwrap();
    }

    #[test]
    fn a_complete_file_deleted_before_it_is_handed_out_says_so() {
        let dir = tempfile::tempdir().unwrap();
        for i in 0..2 {
            std::fs::write(dir.path().join(format!("f_{i}.png")), png(i)).unwrap();
        }
        let mut source = WatchSource::open(dir.path(), options(false)).unwrap();
        std::thread::sleep(Duration::from_millis(30));
        std::fs::remove_file(dir.path().join("f_1.png")).unwrap();
        let frames = drain(&mut source);
        assert_eq!(frames.len(), 2);
        let why = frames[1].decode().unwrap_err().to_string();
        assert!(why.contains("f_1.png: deleted before it was measured"), "{why}");
    }

    #[test]
    fn bad_durations_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let huge = Duration::from_secs(10_000_000_000);
        for (name, opts) in [
            ("idle_timeout", WatchOptions { idle_timeout: Some(huge), ..options(false) }),
            ("reorder_window", WatchOptions { reorder_window: huge, ..options(false) }),
            ("settle", WatchOptions { settle: Duration::ZERO, ..options(false) }),
            ("poll_interval", WatchOptions { poll_interval: huge, ..options(false) }),
        ] {
            match WatchSource::open(dir.path(), opts) {
                Err(WatchError::Option { name: n, .. }) => assert_eq!(n, name),
                Err(e) => panic!("{name}: {e}"),
                Ok(_) => panic!("{name} accepted"),
            }
        }
        // The largest accepted durations do not overflow the observer's clock.
        let far = WatchOptions { idle_timeout: Some(MAX_DURATION), reorder_window: MAX_DURATION, ..options(false) };
        let stop = far.stop.clone();
        std::fs::write(dir.path().join("f_0.png"), png(0)).unwrap();
        let mut source = WatchSource::open(dir.path(), far).unwrap();
        assert_eq!(source.next_batch(8).unwrap().len(), 1);
        stop.store(true, Ordering::Relaxed);
        assert!(drain(&mut source).is_empty());
        assert_eq!(source.report().unwrap().end, WatchEnd::Stopped);
    }
}
