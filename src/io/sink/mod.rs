//! Where rows go. A [`RowSink`] takes rows in frame order and flushes as it goes; `finish`
//! makes the output final. [`csv::AtomicCsvSink`] writes a CSV under a temporary name and
//! renames it into place only when the run completes, so an interrupted run never leaves a
//! file that looks complete. [`lines::LineSink`] streams rows as they come (CSV or JSON lines,
//! each flushed), for a live run. [`overlay`] draws annotated frames.

pub mod csv;
pub mod lines;
pub mod overlay;
pub mod set;

use crate::io::SinkError;

/// A destination for rows of type `R`.
pub trait RowSink<R> {
    /// Appends one row.
    ///
    /// # Errors
    /// [`SinkError`] when the destination cannot be written.
    fn write_row(&mut self, row: &R) -> Result<(), SinkError>;
    /// Pushes buffered rows to the destination (they are not final until `finish`).
    ///
    /// # Errors
    /// [`SinkError`] when the destination cannot be written.
    fn flush(&mut self) -> Result<(), SinkError>;
    /// How long the destination will be, in bytes, once the rows written so far are flushed,
    /// said before they are (a run saves its state with it, then flushes: a kill between the
    /// two leaves fewer bytes than the state says, and the run goes on from the state before).
    /// `None` (the default) when the sink cannot say.
    ///
    /// # Errors
    /// [`SinkError`] when the rows cannot be moved out of the row buffer.
    fn staged_bytes(&mut self) -> Result<Option<u64>, SinkError> {
        Ok(None)
    }
    /// Makes the output final.
    ///
    /// # Errors
    /// [`SinkError`] when the destination cannot be written or renamed.
    fn finish(self: Box<Self>) -> Result<(), SinkError>;
}

/// Rows kept in memory (tests, benchmarks, and callers that post-process).
impl<R: Clone> RowSink<R> for Vec<R> {
    fn write_row(&mut self, row: &R) -> Result<(), SinkError> {
        self.push(row.clone());
        Ok(())
    }

    fn flush(&mut self) -> Result<(), SinkError> {
        Ok(())
    }

    fn finish(self: Box<Self>) -> Result<(), SinkError> {
        Ok(())
    }
}
