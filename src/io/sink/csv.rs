//! CSV output written atomically: rows go to `NAME.partial`, which is renamed to `NAME` by
//! [`RowSink::finish`]. A crash or kill leaves only the `.partial` file.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use serde::Serialize;

use super::RowSink;
use crate::io::SinkError;

/// A CSV file that appears under its name only once complete.
pub struct AtomicCsvSink {
    final_path: PathBuf,
    tmp_path: PathBuf,
    writer: csv::Writer<Counted>,
    /// Bytes the file held when this sink took it over (a resumed run's rows kept).
    base_bytes: u64,
}

/// The file's buffered writer, counting the bytes handed to it; its `flush` reaches the file
/// only when `to_file` is set, so that the CSV writer's own buffer can be emptied into it (and
/// counted) without writing the file.
struct Counted {
    file: BufWriter<File>,
    bytes: u64,
    to_file: std::cell::Cell<bool>,
}

impl Counted {
    fn new(file: File) -> Counted {
        Counted { file: BufWriter::new(file), bytes: 0, to_file: std::cell::Cell::new(true) }
    }
}

impl std::io::Write for Counted {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.file.write(buf)?;
        self.bytes += n as u64;
        Ok(n)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        if self.to_file.get() {
            self.file.flush()
        } else {
            Ok(())
        }
    }
}

impl AtomicCsvSink {
    /// Starts `path` (written as `path.partial` until finished); the header comes from the
    /// row type's field names.
    ///
    /// # Errors
    /// [`SinkError::Io`] if the temporary file cannot be created.
    pub fn create(path: &Path) -> Result<AtomicCsvSink, SinkError> {
        let tmp_path = Self::partial_path(path);
        let file = File::create(&tmp_path).map_err(|source| SinkError::Io { path: tmp_path.clone(), source })?;
        Ok(AtomicCsvSink {
            final_path: path.to_path_buf(),
            tmp_path,
            writer: csv::Writer::from_writer(Counted::new(file)),
            base_bytes: 0,
        })
    }

    /// Goes on with the unfinished `path.partial` of an interrupted run: its first
    /// `keep_bytes` (whole rows, the header among them) are kept, anything after them is cut
    /// off, and rows are appended without a second header.
    ///
    /// # Errors
    /// [`SinkError::Io`] if the temporary file is missing, shorter than `keep_bytes`, or
    /// cannot be cut.
    pub fn resume(path: &Path, keep_bytes: u64) -> Result<AtomicCsvSink, SinkError> {
        let tmp_path = Self::partial_path(path);
        let err = |source| SinkError::Io { path: tmp_path.clone(), source };
        let file = std::fs::OpenOptions::new().write(true).open(&tmp_path).map_err(err)?;
        let len = file.metadata().map_err(err)?.len();
        if len < keep_bytes {
            let why = format!("holds {len} bytes, the saved state says {keep_bytes}");
            return Err(err(std::io::Error::new(std::io::ErrorKind::InvalidData, why)));
        }
        file.set_len(keep_bytes).map_err(err)?;
        let mut file = file;
        std::io::Seek::seek(&mut file, std::io::SeekFrom::End(0)).map_err(err)?;
        // A run stopped before its first row wrote no header yet.
        let writer = csv::WriterBuilder::new().has_headers(keep_bytes == 0).from_writer(Counted::new(file));
        Ok(AtomicCsvSink { final_path: path.to_path_buf(), tmp_path, writer, base_bytes: keep_bytes })
    }

    /// `path.partial`: where the rows go until the file is finished.
    pub fn partial_path(path: &Path) -> PathBuf {
        let mut tmp = path.as_os_str().to_owned();
        tmp.push(".partial");
        PathBuf::from(tmp)
    }

    /// The path the file will have when finished.
    pub fn path(&self) -> &Path {
        &self.final_path
    }
}

impl<R: Serialize> RowSink<R> for AtomicCsvSink {
    fn write_row(&mut self, row: &R) -> Result<(), SinkError> {
        self.writer.serialize(row).map_err(|source| SinkError::Csv { path: self.tmp_path.clone(), source })
    }

    fn flush(&mut self) -> Result<(), SinkError> {
        self.writer.get_ref().to_file.set(true);
        self.writer.flush().map_err(|source| SinkError::Io { path: self.tmp_path.clone(), source })
    }

    fn staged_bytes(&mut self) -> Result<Option<u64>, SinkError> {
        self.writer.get_ref().to_file.set(false);
        let moved = self.writer.flush();
        self.writer.get_ref().to_file.set(true);
        moved.map_err(|source| SinkError::Io { path: self.tmp_path.clone(), source })?;
        Ok(Some(self.base_bytes + self.writer.get_ref().bytes))
    }

    fn finish(self: Box<Self>) -> Result<(), SinkError> {
        let AtomicCsvSink { final_path, tmp_path, writer, .. } = *self;
        let file = writer
            .into_inner()
            .map_err(|e| SinkError::Io { path: tmp_path.clone(), source: std::io::Error::other(e.to_string()) })?
            .file
            .into_inner()
            .map_err(|e| SinkError::Io { path: tmp_path.clone(), source: e.into_error() })?;
        file.sync_all().map_err(|source| SinkError::Io { path: tmp_path.clone(), source })?;
        std::fs::rename(&tmp_path, &final_path).map_err(|source| SinkError::Io { path: final_path.clone(), source })
    }
}

/// Writes all of `rows` to `path` atomically.
///
/// # Errors
/// [`SinkError`] when the file cannot be written.
pub fn write_all<R: Serialize>(path: &Path, rows: &[R]) -> Result<(), SinkError> {
    let mut sink = Box::new(AtomicCsvSink::create(path)?);
    for row in rows {
        RowSink::<R>::write_row(sink.as_mut(), row)?;
    }
    RowSink::<R>::finish(sink)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Serialize)]
    struct Row {
        a: u32,
        b: Option<f64>,
    }

    #[test]
    fn file_appears_only_when_finished() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("x.csv");
        let mut sink = Box::new(AtomicCsvSink::create(&path).unwrap());
        sink.write_row(&Row { a: 1, b: None }).unwrap();
        RowSink::<Row>::flush(sink.as_mut()).unwrap();
        assert!(!path.exists());
        RowSink::<Row>::finish(sink).unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "a,b\n1,\n");
        assert!(!dir.path().join("x.csv.partial").exists());
    }
}
