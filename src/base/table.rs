//! Named-column CSV input for the small tables users hand in (planned paths, macrograph cuts,
//! EKF observations, wire angles, profiles): columns found by name, cells read as finite
//! numbers, every error naming the file, the 1-based data row and the column.

use std::path::{Path, PathBuf};

/// The rows of a CSV that beadscope wrote (width.csv, beads.csv, placement.csv, …), read by
/// their column names.
///
/// # Errors
/// A message naming the file and the 1-based data row.
pub fn read_rows<T: serde::de::DeserializeOwned>(path: &Path) -> Result<Vec<T>, String> {
    let mut r = csv::Reader::from_path(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    r.deserialize()
        .enumerate()
        .map(|(k, row)| row.map_err(|e| format!("{}, row {}: {e}", path.display(), k + 1)))
        .collect()
}

/// An open CSV file and its header.
pub struct Table {
    path: PathBuf,
    header: csv::StringRecord,
    reader: csv::Reader<std::fs::File>,
}

/// One data row.
pub struct Row<'a> {
    path: &'a Path,
    /// 1-based data row (the header not counted).
    pub row: usize,
    record: csv::StringRecord,
}

impl Table {
    /// Opens `path` (cells trimmed); `what` names the table in the error.
    ///
    /// # Errors
    /// A message naming the file when it cannot be read or its header parsed.
    pub fn open(path: &Path, what: &str) -> Result<Table, String> {
        let mut reader = csv::ReaderBuilder::new()
            .trim(csv::Trim::All)
            .from_path(path)
            .map_err(|e| format!("cannot read {what} {}: {e}", path.display()))?;
        let header = reader.headers().map_err(|e| format!("{}: header: {e}", path.display()))?.clone();
        Ok(Table { path: path.to_path_buf(), header, reader })
    }

    /// The index of column `name`.
    pub fn column(&self, name: &str) -> Option<usize> {
        self.header.iter().position(|h| h == name)
    }

    /// The header as written, for messages.
    pub fn header(&self) -> Vec<&str> {
        self.header.iter().collect()
    }

    /// Calls `each` on every data row in order, stopping at the first error.
    ///
    /// # Errors
    /// A row that cannot be parsed, or the first error `each` returns.
    pub fn for_each_row(&mut self, mut each: impl FnMut(&Row<'_>) -> Result<(), String>) -> Result<(), String> {
        for (k, rec) in self.reader.records().enumerate() {
            let record = rec.map_err(|e| format!("{}, row {}: {e}", self.path.display(), k + 1))?;
            each(&Row { path: &self.path, row: k + 1, record })?;
        }
        Ok(())
    }
}

impl Row<'_> {
    /// The text of column `col` (empty when the row is short).
    pub fn text(&self, col: usize) -> &str {
        self.record.get(col).unwrap_or("")
    }

    /// Column `col` (`name` for the message) as a finite number; an empty cell is `None`.
    ///
    /// # Errors
    /// A cell that is not a finite number (NaN included).
    pub fn number(&self, col: usize, name: &str) -> Result<Option<f64>, String> {
        match self.text(col) {
            "" => Ok(None),
            t => t.parse::<f64>().ok().filter(|v| v.is_finite()).map(Some).ok_or_else(|| {
                format!("{}, row {}, column {name}: `{t}` is not a finite number", self.path.display(), self.row)
            }),
        }
    }

    /// [`Row::number`], the cell required.
    ///
    /// # Errors
    /// An empty cell, or one that is not a finite number.
    pub fn required(&self, col: usize, name: &str) -> Result<f64, String> {
        self.number(col, name)?.ok_or_else(|| self.error(&format!("column {name}: empty")))
    }

    /// A message about this row: `FILE, row N: message`.
    pub fn error(&self, message: &str) -> String {
        format!("{}, row {}: {message}", self.path.display(), self.row)
    }
}
