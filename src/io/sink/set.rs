//! A run's outputs as one set. Every file of a run is written into a staging folder inside
//! the output folder (`OUT/.beadscope-staging/`); when the run has ended, its manifest
//! (`run.json`: the inputs with their sizes and modification times, the config's hash, the
//! options, the version, and each file of the set with its size, rows and fingerprint) is
//! written there last, and the set is committed:
//!
//! 1. the staging folder is renamed to `OUT/.beadscope-commit/` (one rename: the commit
//!    point; before it the old set is untouched, after it the new set wins);
//! 2. the files of the earlier set that the new one does not hold are removed, the new files
//!    are moved into `OUT/`, and `run.json` is moved last;
//! 3. the commit folder is removed.
//!
//! Step 2 is idempotent: when a kill interrupts it, whatever opens the folder next (a reader
//! through [`Manifest::open`], or the next run through [`Staging::begin`]) finishes it first
//! (rolls the commit forward). So a kill at any moment leaves, as far as any reader can tell,
//! either the old complete set or the new one. Readers trust only files the manifest names,
//! and only while their size and fingerprint still match it.
//!
//! A run that fails removes its staging folder (and the output folder and the folders above
//! it that the run created, as long as they stay empty): no partial files are left behind. A run that is interrupted on
//! purpose (Ctrl-C) keeps it, to be resumed.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::io::{SetError, SinkError};

/// The manifest's file name.
pub const MANIFEST: &str = "run.json";
/// The staging folder's name inside the output folder.
pub const STAGING: &str = ".beadscope-staging";
/// The folder a set is committed from.
const COMMITTING: &str = ".beadscope-commit";
/// The staging folder of a command that adds files to a set (`compare`, `report`, `plan-next`): apart
/// from [`STAGING`], so that it never touches a run kept to be resumed.
const AMENDING: &str = ".beadscope-amend";
/// The lock file: one writer at a time in an output folder.
const LOCK: &str = ".beadscope-lock";
/// What beadscope writes into an output folder: removed when a set is committed into a folder
/// that has no manifest (written by hand or by a version without manifests), so that no stale
/// output of an earlier run stays beside the new set.
const KNOWN_OUTPUTS: &[&str] = &[
    "width.csv",
    "latency.csv",
    "beads.csv",
    "placement.csv",
    "layer.csv",
    "comparison.csv",
    "defects.csv",
    "next_path.csv",
    "report.html",
    "report",
    "overlay",
    "width.csv.partial",
    "beads.csv.partial",
    "placement.csv.partial",
    "layer.csv.partial",
    "comparison.csv.partial",
    "defects.csv.partial",
    "next_path.csv.partial",
    "latency.csv.partial",
    "run.json.partial",
];

/// The output folder held for one writer: while it is held, no other beadscope process
/// stages, commits or rolls a commit forward there.
#[derive(Debug)]
pub struct OutputLock {
    _file: std::fs::File,
}

impl OutputLock {
    /// Takes the lock of `out_dir` (which must exist).
    ///
    /// # Errors
    /// [`SinkError::Busy`] when another process holds it; [`SinkError::Io`] when the lock file
    /// cannot be opened.
    pub fn take(out_dir: &Path) -> Result<OutputLock, SinkError> {
        let path = out_dir.join(LOCK);
        let file = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(&path)
            .map_err(|source| SinkError::Io { path: path.clone(), source })?;
        match file.try_lock() {
            Ok(()) => Ok(OutputLock { _file: file }),
            Err(std::fs::TryLockError::WouldBlock) => Err(SinkError::Busy { out_dir: out_dir.to_path_buf() }),
            Err(std::fs::TryLockError::Error(source)) => Err(SinkError::Io { path, source }),
        }
    }
}

/// One input of a run as it was when the run read it.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct InputStamp {
    /// What the input is (`recording`, `config`, `joints`, `path`, `wire_angles`, `macro`, …).
    pub role: String,
    /// Its absolute path (as given where it cannot be resolved).
    pub path: String,
    /// Its size in bytes; for a folder, the total of its files.
    pub bytes: u64,
    /// For a folder, the number of files in it (not recursive); 1 for a file.
    pub files: u64,
    /// The latest modification time, in nanoseconds since the Unix epoch (for a folder, of
    /// its files: an output folder made inside it does not count).
    pub mtime_unix_ns: u64,
    /// For a folder, the FNV-1a 64 hashes of its files' names summed (wrapping), in hex: a
    /// frame renamed or replaced by one of the same size and time still changes it.
    pub names_fnv1a64_sum: Option<String>,
}

impl InputStamp {
    /// Reads `path`'s size and modification time.
    ///
    /// # Errors
    /// [`SetError::Input`] when `path` cannot be read.
    pub fn of(role: &str, path: &Path) -> Result<InputStamp, SetError> {
        let err = |source| SetError::Input { path: path.to_path_buf(), source };
        let meta = std::fs::metadata(path).map_err(err)?;
        let (mut bytes, mut files, mut mtime, mut names) = (0, 0, 0, None);
        if meta.is_dir() {
            // The names' hashes summed: the same whatever order the folder lists them in, and
            // nothing kept per file (a folder may hold a long recording's frames).
            let mut sum = 0u64;
            for entry in std::fs::read_dir(path).map_err(err)? {
                let Ok(entry) = entry else { continue };
                let Ok(m) = entry.metadata() else { continue };
                if m.is_file() {
                    bytes += m.len();
                    files += 1;
                    mtime = mtime.max(mtime_ns(&m));
                    sum = sum.wrapping_add(fnv1a64(entry.file_name().as_encoded_bytes()));
                }
            }
            names = Some(format!("{sum:016x}"));
        } else {
            bytes = meta.len();
            files = 1;
            mtime = mtime_ns(&meta);
        }
        let absolute = std::fs::canonicalize(path).unwrap_or_else(|_| path.to_path_buf());
        Ok(InputStamp {
            role: role.to_string(),
            path: absolute.to_string_lossy().into_owned(),
            bytes,
            files,
            mtime_unix_ns: mtime,
            names_fnv1a64_sum: names,
        })
    }

    /// Whether the input at its path is still as stamped (same size, file count and time).
    pub fn unchanged(&self) -> bool {
        InputStamp::of(&self.role, Path::new(&self.path)).is_ok_and(|now| now == *self)
    }
}

fn mtime_ns(meta: &std::fs::Metadata) -> u64 {
    meta.modified()
        .ok()
        .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
        .map_or(0, |d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))
}

/// One file (or folder of files, such as `overlay/`) of a set.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct FileEntry {
    /// Its name inside the output folder (a folder's ends in `/`).
    pub name: String,
    /// Rows, for a CSV (the header not counted).
    pub rows: Option<u64>,
    /// Size in bytes (a folder's: the total of its files).
    pub bytes: u64,
    /// For a folder, how many files it holds.
    pub files: Option<u64>,
    /// FNV-1a 64-bit hash of a file's bytes, in hex (a folder has none): tells a file that
    /// changed or belongs to another set. Not a cryptographic hash.
    pub fnv1a64: Option<String>,
}

impl FileEntry {
    /// The entry of `path` (a file, or a folder of files) under `name`.
    fn of(path: &Path, name: &str, rows: Option<u64>) -> Result<FileEntry, std::io::Error> {
        let meta = std::fs::metadata(path)?;
        if meta.is_dir() {
            let (files, bytes) = folder_size(path)?;
            return Ok(FileEntry {
                name: format!("{}/", name.trim_end_matches('/')),
                rows,
                bytes,
                files: Some(files),
                fnv1a64: None,
            });
        }
        let (bytes, hash) = fnv1a64_file(path)?;
        Ok(FileEntry { name: name.to_string(), rows, bytes, files: None, fnv1a64: Some(format!("{hash:016x}")) })
    }

    /// The entry's path relative to the output folder.
    fn rel(&self) -> &str {
        self.name.trim_end_matches('/')
    }

    /// Whether `path` still holds what this entry describes.
    fn matches(&self, path: &Path) -> bool {
        FileEntry::of(path, &self.name, self.rows).is_ok_and(|now| FileEntry { rows: self.rows, ..now } == *self)
    }
}

/// Files and bytes in a folder (one level; the sets' folders are flat).
fn folder_size(dir: &Path) -> Result<(u64, u64), std::io::Error> {
    let (mut files, mut bytes) = (0, 0);
    for entry in std::fs::read_dir(dir)? {
        let m = entry?.metadata()?;
        if m.is_file() {
            files += 1;
            bytes += m.len();
        }
    }
    Ok((files, bytes))
}

/// FNV-1a's start value.
const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;

/// FNV-1a, 64 bits, going on from `h`.
fn fnv1a64_from(h: u64, bytes: &[u8]) -> u64 {
    bytes.iter().fold(h, |h, &b| (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3))
}

/// FNV-1a, 64 bits.
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    fnv1a64_from(FNV_OFFSET, bytes)
}

/// A file's length and FNV-1a hash, read a block at a time (memory does not grow with it).
fn fnv1a64_file(path: &Path) -> Result<(u64, u64), std::io::Error> {
    use std::io::Read;
    let mut file = std::fs::File::open(path)?;
    let mut block = vec![0u8; 64 * 1024];
    let (mut len, mut h) = (0u64, FNV_OFFSET);
    loop {
        let n = match file.read(&mut block) {
            Ok(0) => return Ok((len, h)),
            Ok(n) => n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(e),
        };
        len += n as u64;
        h = fnv1a64_from(h, &block[..n]);
    }
}

/// `run.json`: what made a set and what it holds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// The beadscope version that wrote the set.
    pub beadscope_version: String,
    /// The command that made the set (`measure`, `batch`, `watch`).
    pub command: String,
    /// When the set was committed, seconds since the Unix epoch.
    pub committed_unix_s: f64,
    /// The inputs as read.
    pub inputs: Vec<InputStamp>,
    /// FNV-1a 64 of the config file's bytes, in hex.
    pub config_fnv1a64: Option<String>,
    /// The options of the run (flag → value), as given.
    pub options: std::collections::BTreeMap<String, String>,
    /// What the run said of itself: frames, valid, reasons (free-form for readers).
    pub summary: serde_json::Value,
    /// The files of the set.
    pub files: Vec<FileEntry>,
}

/// What a run tells its manifest besides the files.
#[derive(Clone, Debug, Default)]
pub struct RunInfo {
    /// The command.
    pub command: String,
    /// The inputs.
    pub inputs: Vec<InputStamp>,
    /// The config file's hash.
    pub config_fnv1a64: Option<String>,
    /// The options.
    pub options: std::collections::BTreeMap<String, String>,
    /// The run's summary.
    pub summary: serde_json::Value,
}

impl Manifest {
    /// The manifest of a set of `files` made by the run `info` describes, committed now.
    fn new(info: RunInfo, files: Vec<FileEntry>) -> Manifest {
        Manifest {
            beadscope_version: env!("CARGO_PKG_VERSION").to_string(),
            command: info.command,
            committed_unix_s: std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0.0, |d| d.as_secs_f64()),
            inputs: info.inputs,
            config_fnv1a64: info.config_fnv1a64,
            options: info.options,
            summary: info.summary,
            files,
        }
    }

    /// Opens the set in `out_dir`, first finishing a commit a kill interrupted.
    ///
    /// # Errors
    /// [`SetError::NoManifest`] when the folder holds no complete set;
    /// [`SetError::Manifest`] when `run.json` cannot be read.
    pub fn open(out_dir: &Path) -> Result<Manifest, SetError> {
        // Only when no writer holds the folder (a writer finishes its own commit); where the
        // lock cannot be taken at all (a read-only folder) the set is read as it is.
        if let Ok(_lock) = OutputLock::take(out_dir) {
            roll_forward(out_dir).map_err(|e| SetError::Commit { out_dir: out_dir.to_path_buf(), source: e })?;
        }
        Manifest::read_at(out_dir)
    }

    fn read_at(out_dir: &Path) -> Result<Manifest, SetError> {
        let path = out_dir.join(MANIFEST);
        let text = match std::fs::read_to_string(&path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                return Err(SetError::NoManifest { out_dir: out_dir.to_path_buf() })
            }
            Err(source) => return Err(SetError::Input { path, source }),
        };
        serde_json::from_str(&text).map_err(|e| SetError::Manifest { path, why: e.to_string() })
    }

    /// The entry named `name`, if the set holds it.
    pub fn entry(&self, name: &str) -> Option<&FileEntry> {
        self.files.iter().find(|f| f.rel() == name.trim_end_matches('/'))
    }

    /// The path of `name` in `out_dir` if the set holds it and it still matches the manifest;
    /// `None` if the set does not hold it.
    ///
    /// # Errors
    /// [`SetError::Changed`] when the file is named but missing or changed since.
    pub fn trusted(&self, out_dir: &Path, name: &str) -> Result<Option<PathBuf>, SetError> {
        let Some(entry) = self.entry(name).filter(|e| is_plain_name(e.rel())) else { return Ok(None) };
        let path = out_dir.join(entry.rel());
        if entry.matches(&path) {
            Ok(Some(path))
        } else {
            Err(SetError::Changed { path, manifest: out_dir.join(MANIFEST) })
        }
    }

    /// The run information this manifest holds, for a command that adds files to the set.
    pub fn info(&self) -> RunInfo {
        RunInfo {
            command: self.command.clone(),
            inputs: self.inputs.clone(),
            config_fnv1a64: self.config_fnv1a64.clone(),
            options: self.options.clone(),
            summary: self.summary.clone(),
        }
    }

    /// Adds files to the set in `out_dir` (a command that derives them from the set, such as
    /// `compare` or `report`): `write` writes them into the staging folder it is given and
    /// adds them; the set is then committed with its earlier files kept, replacing earlier
    /// files of the same names.
    ///
    /// # Errors
    /// [`SinkError`] from the staging folder, `write`, or the commit.
    pub fn amend<E: From<SinkError>>(
        &self,
        out_dir: &Path,
        write: impl FnOnce(&mut Staging) -> Result<(), E>,
    ) -> Result<Manifest, E> {
        let mut staging = Staging::begin_at(out_dir, AMENDING)?;
        write(&mut staging)?;
        Ok(staging.commit(self.info(), &self.files)?)
    }

    /// Whether every file of the set is still as written and every input unchanged: what a
    /// batch's second run skips.
    pub fn is_current(&self, out_dir: &Path) -> bool {
        self.files.iter().all(|f| f.matches(&out_dir.join(f.rel()))) && self.inputs.iter().all(InputStamp::unchanged)
    }
}

/// The files of a run being written: a staging folder committed as one set.
#[derive(Debug)]
pub struct Staging {
    out_dir: PathBuf,
    dir: PathBuf,
    /// The output folder did not exist before: removed again if the run fails and it is empty.
    created_out: bool,
    /// The folders above it the run created, deepest first: removed too when left empty.
    created_parents: Vec<PathBuf>,
    files: Vec<FileEntry>,
    /// Kept on drop (an interrupted run, to be resumed) rather than removed.
    keep: bool,
    /// Held from the start to the commit.
    _lock: OutputLock,
}

impl Staging {
    /// Starts a run's set in `out_dir` (created if missing): finishes an interrupted commit,
    /// and replaces any staging folder an earlier run left.
    ///
    /// # Errors
    /// [`SinkError`] when the folders cannot be created or cleared.
    pub fn begin(out_dir: &Path) -> Result<Staging, SinkError> {
        Staging::begin_at(out_dir, STAGING)
    }

    fn begin_at(out_dir: &Path, name: &str) -> Result<Staging, SinkError> {
        let created_out = !out_dir.exists();
        let created_parents: Vec<PathBuf> = out_dir
            .ancestors()
            .skip(1)
            .take_while(|p| !p.as_os_str().is_empty() && !p.exists())
            .map(Path::to_path_buf)
            .collect();
        std::fs::create_dir_all(out_dir)
            .map_err(|source| SinkError::CreateFolder { path: out_dir.to_path_buf(), source })?;
        let lock = match OutputLock::take(out_dir) {
            Ok(lock) => lock,
            Err(e) => {
                if created_out {
                    let _ = std::fs::remove_file(out_dir.join(LOCK));
                    let _ = std::fs::remove_dir(out_dir);
                    remove_empty(&created_parents);
                }
                return Err(e);
            }
        };
        let staging = Staging {
            out_dir: out_dir.to_path_buf(),
            dir: out_dir.join(name),
            created_out,
            created_parents,
            files: Vec::new(),
            keep: false,
            _lock: lock,
        };
        roll_forward(out_dir).map_err(|source| SinkError::Io { path: out_dir.join(COMMITTING), source })?;
        if staging.dir.exists() {
            std::fs::remove_dir_all(&staging.dir)
                .map_err(|source| SinkError::Io { path: staging.dir.clone(), source })?;
        }
        std::fs::create_dir(&staging.dir)
            .map_err(|source| SinkError::CreateFolder { path: staging.dir.clone(), source })?;
        Ok(staging)
    }

    /// Continues the staging folder an interrupted run kept in `out_dir`.
    ///
    /// # Errors
    /// [`SinkError::Io`] when there is none.
    /// The staging folder is kept if the resumed run fails too: it can be resumed again.
    pub fn resume(out_dir: &Path) -> Result<Staging, SinkError> {
        let dir = out_dir.join(STAGING);
        if !dir.is_dir() {
            return Err(SinkError::Io {
                path: dir,
                source: std::io::Error::new(std::io::ErrorKind::NotFound, "no interrupted run to resume here"),
            });
        }
        let lock = OutputLock::take(out_dir)?;
        Ok(Staging {
            out_dir: out_dir.to_path_buf(),
            dir,
            created_out: false,
            created_parents: Vec::new(),
            files: Vec::new(),
            keep: true,
            _lock: lock,
        })
    }

    /// Where the file `name` of the set is written while the run lasts.
    pub fn path(&self, name: &str) -> PathBuf {
        self.dir.join(name)
    }

    /// The staging folder itself.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The output folder the set is committed into.
    pub fn out_dir(&self) -> &Path {
        &self.out_dir
    }

    /// Adds the finished file (or folder) `name` to the set, with its rows for a CSV.
    ///
    /// # Errors
    /// [`SinkError::Io`] when the staged file cannot be read back.
    pub fn add(&mut self, name: &str, rows: Option<u64>) -> Result<(), SinkError> {
        let path = self.path(name);
        let entry = FileEntry::of(&path, name, rows).map_err(|source| SinkError::Io { path, source })?;
        self.files.retain(|f| f.rel() != entry.rel());
        self.files.push(entry);
        Ok(())
    }

    /// Keeps the staging folder when dropped: an interrupted run that can be resumed.
    pub fn keep_for_resume(mut self) {
        self.keep = true;
    }

    /// Commits the set: its manifest written last, then moved into the output folder in one
    /// step that a kill cannot leave half done (see the module's documentation). `carry`
    /// names files of the folder's current set that stay part of the new one (a command that
    /// adds to a set, such as `compare`).
    ///
    /// # Errors
    /// [`SinkError`] when the manifest cannot be written or the set moved.
    pub fn commit(mut self, info: RunInfo, carry: &[FileEntry]) -> Result<Manifest, SinkError> {
        let mut files: Vec<FileEntry> =
            carry.iter().filter(|c| !self.files.iter().any(|f| f.rel() == c.rel())).cloned().collect();
        files.append(&mut self.files);
        let manifest = Manifest::new(info, files);
        let io = |path: &Path| {
            let path = path.to_path_buf();
            move |source| SinkError::Io { path, source }
        };
        write_manifest(&self.dir.join(MANIFEST), &manifest)?;
        sync_dir(&self.dir).map_err(io(&self.dir))?;
        let committing = self.out_dir.join(COMMITTING);
        std::fs::rename(&self.dir, &committing).map_err(io(&committing))?;
        sync_dir(&self.out_dir).map_err(io(&self.out_dir))?;
        self.keep = true;
        roll_forward(&self.out_dir).map_err(io(&committing))?;
        Ok(manifest)
    }
}

/// Prepares `out_dir` for a live run, whose files are written in place as rows come: the
/// earlier set's manifest and outputs are removed first, so that nothing vouches for a mix
/// of the two runs while the live one writes. [`commit_in_place`] ends it.
///
/// # Errors
/// [`SinkError`] when the folder cannot be created or cleared.
pub fn begin_in_place(out_dir: &Path) -> Result<OutputLock, SinkError> {
    std::fs::create_dir_all(out_dir)
        .map_err(|source| SinkError::CreateFolder { path: out_dir.to_path_buf(), source })?;
    let lock = OutputLock::take(out_dir)?;
    let io = |path: PathBuf| move |source| SinkError::Io { path, source };
    roll_forward(out_dir).map_err(io(out_dir.join(COMMITTING)))?;
    let stale = earlier_outputs(out_dir);
    remove_any(&out_dir.join(MANIFEST)).map_err(io(out_dir.join(MANIFEST)))?;
    for name in stale {
        remove_any(&out_dir.join(&name)).map_err(io(out_dir.join(&name)))?;
    }
    Ok(lock)
}

/// Ends a live run: its files, written in place, named with their rows in a manifest written
/// last (under a temporary name, renamed into place).
///
/// # Errors
/// [`SinkError`] when a file cannot be read back or the manifest written.
pub fn commit_in_place(out_dir: &Path, files: &[(&str, Option<u64>)], info: RunInfo) -> Result<Manifest, SinkError> {
    let mut entries = Vec::new();
    for (name, rows) in files {
        let path = out_dir.join(name);
        entries.push(FileEntry::of(&path, name, *rows).map_err(|source| SinkError::Io { path, source })?);
    }
    let manifest = Manifest::new(info, entries);
    let tmp = out_dir.join(format!("{MANIFEST}.partial"));
    write_manifest(&tmp, &manifest)?;
    let path = out_dir.join(MANIFEST);
    std::fs::rename(&tmp, &path).map_err(|source| SinkError::Io { path, source })?;
    Ok(manifest)
}

fn write_manifest(path: &Path, manifest: &Manifest) -> Result<(), SinkError> {
    let err = |source| SinkError::Io { path: path.to_path_buf(), source };
    let text = serde_json::to_string_pretty(manifest).map_err(|e| err(std::io::Error::other(e.to_string())))?;
    write_synced(path, text.as_bytes()).map_err(err)
}

impl Drop for Staging {
    fn drop(&mut self) {
        if self.keep {
            return;
        }
        let _ = std::fs::remove_dir_all(&self.dir);
        if self.created_out {
            // Only if nothing else is there: nothing of the user's is removed.
            let only_lock = std::fs::read_dir(&self.out_dir)
                .map(|d| d.filter_map(Result::ok).all(|e| e.file_name() == LOCK))
                .unwrap_or(false);
            if only_lock {
                let _ = std::fs::remove_file(self.out_dir.join(LOCK));
                let _ = std::fs::remove_dir(&self.out_dir);
                remove_empty(&self.created_parents);
            }
        }
    }
}

/// Removes `dirs` (deepest first) while each is empty: a folder holding anything stays, and
/// so do the ones above it.
fn remove_empty(dirs: &[PathBuf]) {
    for dir in dirs {
        if std::fs::remove_dir(dir).is_err() {
            return;
        }
    }
}

/// Finishes a commit a kill interrupted in `out_dir` (nothing when none is pending).
fn roll_forward(out_dir: &Path) -> Result<(), std::io::Error> {
    let committing = out_dir.join(COMMITTING);
    let new_manifest = committing.join(MANIFEST);
    if !committing.is_dir() {
        return Ok(());
    }
    let Ok(text) = std::fs::read_to_string(&new_manifest) else {
        // The manifest is moved last: a commit folder without one has been moved already.
        return std::fs::remove_dir_all(&committing);
    };
    let new: Manifest = serde_json::from_str(&text).map_err(|e| std::io::Error::other(e.to_string()))?;
    if let Some(bad) = new.files.iter().find(|f| !is_plain_name(f.rel())) {
        return Err(std::io::Error::other(format!("run.json names {:?}, not a file of the folder", bad.name)));
    }
    let keep: BTreeSet<&str> = new.files.iter().map(FileEntry::rel).collect();
    let stale = earlier_outputs(out_dir);
    for name in stale.iter().filter(|n| !keep.contains(n.as_str())) {
        remove_any(&out_dir.join(name))?;
    }
    for entry in &new.files {
        let from = committing.join(entry.rel());
        if from.exists() {
            let to = out_dir.join(entry.rel());
            if to.is_dir() {
                remove_any(&to)?;
            }
            std::fs::rename(&from, &to)?;
        }
    }
    sync_dir(out_dir)?;
    std::fs::rename(&new_manifest, out_dir.join(MANIFEST))?;
    sync_dir(out_dir)?;
    std::fs::remove_dir_all(&committing)
}

/// The outputs of the set now in `out_dir`: the files its manifest names, or, without a
/// manifest, every name beadscope writes.
fn earlier_outputs(out_dir: &Path) -> Vec<String> {
    match Manifest::read_at(out_dir) {
        Ok(old) => old.files.iter().map(|f| f.rel().to_string()).filter(|n| is_plain_name(n)).collect(),
        Err(_) => KNOWN_OUTPUTS.iter().map(|s| s.to_string()).collect(),
    }
}

/// Whether a manifest's name is one plain entry of the output folder (no separator, not `..`).
fn is_plain_name(name: &str) -> bool {
    let mut parts = Path::new(name).components();
    matches!((parts.next(), parts.next()), (Some(std::path::Component::Normal(_)), None))
}

/// Removes a file or a folder; nothing if it is not there.
fn remove_any(path: &Path) -> Result<(), std::io::Error> {
    let result = match std::fs::symlink_metadata(path) {
        Ok(m) if m.is_dir() => std::fs::remove_dir_all(path),
        Ok(_) => std::fs::remove_file(path),
        Err(e) => Err(e),
    };
    match result {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        other => other,
    }
}

fn write_synced(path: &Path, bytes: &[u8]) -> Result<(), std::io::Error> {
    use std::io::Write;
    let mut file = std::fs::File::create(path)?;
    file.write_all(bytes)?;
    file.sync_all()
}

/// Makes a folder's renames durable (where the platform allows opening a folder).
fn sync_dir(dir: &Path) -> Result<(), std::io::Error> {
    match std::fs::File::open(dir) {
        Ok(f) => f.sync_all().or(Ok(())),
        Err(_) => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn info() -> RunInfo {
        RunInfo { command: "measure".into(), ..RunInfo::default() }
    }

    fn stage(out: &Path, files: &[(&str, &str)]) -> Staging {
        let mut s = Staging::begin(out).unwrap();
        for (name, text) in files {
            std::fs::write(s.path(name), text).unwrap();
            s.add(name, Some(1)).unwrap();
        }
        s
    }

    #[test]
    fn a_commit_replaces_the_earlier_set_and_removes_what_it_does_not_write() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("out");
        stage(&out, &[("width.csv", "a\n1\n"), ("placement.csv", "p\n1\n")]).commit(info(), &[]).unwrap();
        std::fs::write(out.join("notes.txt"), "mine").unwrap();
        let m = stage(&out, &[("width.csv", "a\n2\n")]).commit(info(), &[]).unwrap();
        assert_eq!(std::fs::read_to_string(out.join("width.csv")).unwrap(), "a\n2\n");
        assert!(!out.join("placement.csv").exists(), "stale output left");
        assert!(out.join("notes.txt").exists(), "a file beadscope did not write was removed");
        assert!(!out.join(STAGING).exists() && !out.join(COMMITTING).exists());
        assert_eq!(Manifest::open(&out).unwrap(), m);
        assert!(m.trusted(&out, "width.csv").unwrap().is_some());
        assert!(m.trusted(&out, "placement.csv").unwrap().is_none());
    }

    #[test]
    fn an_interrupted_commit_is_finished_by_the_next_reader() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("out");
        stage(&out, &[("width.csv", "old\n"), ("beads.csv", "old\n")]).commit(info(), &[]).unwrap();
        // A commit killed after its first move: the new width.csv is in place, the rest not.
        let s = stage(&out, &[("width.csv", "new\n"), ("beads.csv", "new\n")]);
        let staged = s.dir.clone();
        let manifest = Manifest {
            beadscope_version: "x".into(),
            command: "measure".into(),
            committed_unix_s: 0.0,
            inputs: vec![],
            config_fnv1a64: None,
            options: Default::default(),
            summary: serde_json::Value::Null,
            files: s.files.clone(),
        };
        std::fs::write(staged.join(MANIFEST), serde_json::to_string(&manifest).unwrap()).unwrap();
        s.keep_for_resume();
        std::fs::rename(&staged, out.join(COMMITTING)).unwrap();
        std::fs::rename(out.join(COMMITTING).join("width.csv"), out.join("width.csv")).unwrap();
        let m = Manifest::open(&out).unwrap();
        assert_eq!(m.command, "measure");
        for name in ["width.csv", "beads.csv"] {
            assert_eq!(std::fs::read_to_string(out.join(name)).unwrap(), "new\n", "{name}");
            assert!(m.trusted(&out, name).unwrap().is_some());
        }
        assert!(!out.join(COMMITTING).exists());
    }

    #[test]
    fn a_changed_file_is_not_trusted() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("out");
        let m = stage(&out, &[("width.csv", "a\n1\n")]).commit(info(), &[]).unwrap();
        std::fs::write(out.join("width.csv"), "a\n9\n").unwrap();
        assert!(matches!(m.trusted(&out, "width.csv"), Err(SetError::Changed { .. })));
        assert!(!m.is_current(&out));
    }

    #[test]
    fn a_failed_run_leaves_nothing_behind() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("new_out");
        drop(stage(&out, &[("width.csv", "a\n")]));
        assert!(!out.exists(), "an empty output folder was left");
        // Folders it made above the output folder go too; one that holds something stays.
        let nested = dir.path().join("runs/2026/out");
        drop(stage(&nested, &[("width.csv", "a\n")]));
        assert!(!dir.path().join("runs").exists(), "empty parent folders were left");
        let kept = dir.path().join("kept/deeper/out");
        std::fs::create_dir(dir.path().join("kept")).unwrap();
        std::fs::write(dir.path().join("kept/note.txt"), "mine").unwrap();
        drop(stage(&kept, &[("width.csv", "a\n")]));
        assert!(!dir.path().join("kept/deeper").exists() && dir.path().join("kept/note.txt").exists());
    }

    #[test]
    fn a_folder_without_manifest_is_cleared_of_known_outputs() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().to_path_buf();
        std::fs::write(out.join("placement.csv"), "old").unwrap();
        std::fs::create_dir(out.join("overlay")).unwrap();
        std::fs::write(out.join("overlay/overlay_000001.png"), "old").unwrap();
        std::fs::write(out.join("frame_0001.png"), "input").unwrap();
        stage(&out, &[("width.csv", "a\n")]).commit(info(), &[]).unwrap();
        assert!(!out.join("placement.csv").exists() && !out.join("overlay").exists());
        assert!(out.join("frame_0001.png").exists());
    }

    #[test]
    fn a_second_writer_is_refused_and_a_kept_run_survives_an_amend() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("out");
        let m = stage(&out, &[("width.csv", "a\n")]).commit(info(), &[]).unwrap();
        let first = Staging::begin(&out).unwrap();
        assert!(matches!(Staging::begin(&out), Err(SinkError::Busy { .. })));
        std::fs::write(first.path("resume.json"), "{}").unwrap();
        first.keep_for_resume();
        m.amend(&out, |s: &mut Staging| {
            std::fs::write(s.path("comparison.csv"), "c\n").unwrap();
            s.add("comparison.csv", Some(0))
        })
        .unwrap();
        assert!(out.join(STAGING).join("resume.json").is_file(), "an amend discarded the kept run");
        assert!(Manifest::open(&out).unwrap().entry("comparison.csv").is_some());
    }

    #[test]
    fn a_manifest_naming_a_path_outside_the_folder_is_refused() {
        assert!(is_plain_name("width.csv") && is_plain_name("overlay"));
        assert!(!is_plain_name("../x") && !is_plain_name("/etc/passwd") && !is_plain_name("a/b") && !is_plain_name(""));
    }

    #[test]
    fn fnv_matches_its_reference_values() {
        assert_eq!(fnv1a64(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a64(b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(fnv1a64(b"foobar"), 0x8594_4171_f739_67e8);
    }
}
