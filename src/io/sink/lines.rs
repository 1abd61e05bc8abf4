//! Rows streamed as they come, for a live run: CSV (a header, then one line per row) or JSON
//! lines (one object per row, every column), to a file created afresh or to any writer
//! (stdout). Each row is flushed as soon as it is written, so a reader following the file or
//! the pipe sees only complete rows.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use serde::Serialize;

use super::RowSink;
use crate::io::SinkError;

/// How rows are written.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LineFormat {
    /// CSV with a header row.
    Csv,
    /// One JSON object per line.
    JsonLines,
}

/// The encoder behind a [`LineSink`].
enum Encoder<W: Write> {
    Csv(Box<csv::Writer<W>>),
    Json(W),
}

/// Rows written and flushed one by one.
pub struct LineSink<W: Write> {
    /// The file's path, or a name for a stream (`stdout`), for messages.
    name: PathBuf,
    encoder: Encoder<W>,
}

impl LineSink<BufWriter<File>> {
    /// Creates `path` (replacing a file there) and writes rows to it as they come.
    ///
    /// # Errors
    /// [`SinkError::Io`] if the file cannot be created.
    pub fn create(path: &Path, format: LineFormat) -> Result<Self, SinkError> {
        let file = File::create(path).map_err(|source| SinkError::Io { path: path.to_path_buf(), source })?;
        Ok(LineSink::new(BufWriter::new(file), format, path))
    }
}

impl<W: Write> LineSink<W> {
    /// Rows to `writer`; `name` says where they go in messages.
    pub fn new(writer: W, format: LineFormat, name: &Path) -> Self {
        let encoder = match format {
            LineFormat::Csv => Encoder::Csv(Box::new(csv::Writer::from_writer(writer))),
            LineFormat::JsonLines => Encoder::Json(writer),
        };
        LineSink { name: name.to_path_buf(), encoder }
    }

    fn io_error(&self, source: std::io::Error) -> SinkError {
        SinkError::Io { path: self.name.clone(), source }
    }
}

impl<R: Serialize, W: Write> RowSink<R> for LineSink<W> {
    fn write_row(&mut self, row: &R) -> Result<(), SinkError> {
        match &mut self.encoder {
            Encoder::Csv(w) => {
                w.serialize(row).map_err(|source| SinkError::Csv { path: self.name.clone(), source })?;
            }
            Encoder::Json(w) => {
                let line = serde_json::to_string(row).map_err(std::io::Error::other);
                let written = line.and_then(|line| writeln!(w, "{line}"));
                written.map_err(|e| SinkError::Io { path: self.name.clone(), source: e })?;
            }
        }
        RowSink::<R>::flush(self)
    }

    fn flush(&mut self) -> Result<(), SinkError> {
        let result = match &mut self.encoder {
            Encoder::Csv(w) => w.flush(),
            Encoder::Json(w) => w.flush(),
        };
        result.map_err(|e| self.io_error(e))
    }

    fn finish(mut self: Box<Self>) -> Result<(), SinkError> {
        RowSink::<R>::flush(self.as_mut())
    }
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
    fn each_row_is_on_disk_once_written() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("x.csv");
        let mut sink = Box::new(LineSink::create(&path, LineFormat::Csv).unwrap());
        sink.write_row(&Row { a: 1, b: None }).unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "a,b\n1,\n");
        sink.write_row(&Row { a: 2, b: Some(0.5) }).unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "a,b\n1,\n2,0.5\n");
        RowSink::<Row>::finish(sink).unwrap();
    }

    #[test]
    fn json_lines_give_every_column() {
        let mut out = Vec::new();
        {
            let mut sink = LineSink::new(&mut out, LineFormat::JsonLines, Path::new("stdout"));
            sink.write_row(&Row { a: 1, b: None }).unwrap();
            sink.write_row(&Row { a: 2, b: Some(0.5) }).unwrap();
        }
        assert_eq!(String::from_utf8(out).unwrap(), "{\"a\":1,\"b\":null}\n{\"a\":2,\"b\":0.5}\n");
    }
}
