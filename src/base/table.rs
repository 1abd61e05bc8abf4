//! Named-column CSV input for the small tables users hand in (planned paths, macrograph cuts,
//! EKF observations, wire angles, profiles): columns found by name, cells read as finite
//! numbers, every error naming the file, the 1-based data row and the column.

use std::path::{Path, PathBuf};

/// A CSV table that cannot be read: the file, and the row and column where there is one.
#[derive(Debug, thiserror::Error)]
pub enum TableError {
    /// The file cannot be opened.
    #[error("cannot read {}{path}: {source}", prefix(*.what))]
    Open {
        /// What the table holds (`observations`, `path`, …), when the caller names it.
        what: Option<&'static str>,
        /// The file.
        path: PathBuf,
        /// The reader's error (I/O).
        source: csv::Error,
    },
    /// The header row cannot be read.
    #[error("{path}: header: {source}")]
    Header {
        /// The file.
        path: PathBuf,
        /// The reader's error.
        source: csv::Error,
    },
    /// A data row cannot be read or does not fit the row type.
    #[error("{path}, row {row}: {source}")]
    Record {
        /// The file.
        path: PathBuf,
        /// 1-based data row (the header not counted).
        row: usize,
        /// The reader's error.
        source: csv::Error,
    },
    /// A cell that is not a finite number (NaN included).
    #[error("{path}, row {row}, column {column}: `{text}` is not a finite number")]
    NotANumber {
        /// The file.
        path: PathBuf,
        /// 1-based data row.
        row: usize,
        /// The column's name.
        column: &'static str,
        /// The cell as written.
        text: String,
    },
    /// An empty cell where a number is required.
    #[error("{path}, row {row}: column {column}: empty")]
    Empty {
        /// The file.
        path: PathBuf,
        /// 1-based data row.
        row: usize,
        /// The column's name.
        column: &'static str,
    },
    /// A cell outside the range its quantity can take.
    #[error("{path}, row {row}, column {column}: {value} is outside ±{limit} ({what})")]
    OutOfRange {
        /// The file.
        path: PathBuf,
        /// 1-based data row.
        row: usize,
        /// The column.
        column: &'static str,
        /// The value.
        value: f64,
        /// Largest magnitude allowed.
        limit: f64,
        /// What the limit stands for.
        what: &'static str,
    },
}

/// `what` and a space, before the file's name.
fn prefix(what: Option<&str>) -> String {
    what.map(|w| format!("{w} ")).unwrap_or_default()
}

/// The rows of a CSV that beadscope wrote (width.csv, beads.csv, placement.csv, …), read by
/// their column names.
///
/// # Errors
/// [`TableError::Open`] naming the file, [`TableError::Record`] naming it and the 1-based
/// data row.
pub fn read_rows<T: serde::de::DeserializeOwned>(path: &Path) -> Result<Vec<T>, TableError> {
    let mut r = csv::Reader::from_path(path).map_err(|source| TableError::Open {
        what: None,
        path: path.to_path_buf(),
        source,
    })?;
    r.deserialize()
        .enumerate()
        .map(|(k, row)| row.map_err(|source| TableError::Record { path: path.to_path_buf(), row: k + 1, source }))
        .collect()
}

/// An open CSV file and its header.
pub struct Table {
    path: PathBuf,
    header: csv::StringRecord,
    reader: csv::Reader<Box<dyn std::io::Read>>,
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
    /// [`TableError::Open`] when the file cannot be read, [`TableError::Header`] when its
    /// header cannot be parsed.
    pub fn open(path: &Path, what: &'static str) -> Result<Table, TableError> {
        let file = std::fs::File::open(path).map_err(|e| TableError::Open {
            what: Some(what),
            path: path.to_path_buf(),
            source: csv::Error::from(e),
        })?;
        Table::from_reader(file, path)
    }

    /// [`Table::open`] from any reader (bytes in memory, a pipe); `path` only names the
    /// source in errors.
    ///
    /// # Errors
    /// [`TableError::Header`] when the header cannot be parsed.
    pub fn from_reader(reader: impl std::io::Read + 'static, path: &Path) -> Result<Table, TableError> {
        let reader: Box<dyn std::io::Read> = Box::new(reader);
        let mut reader = csv::ReaderBuilder::new().trim(csv::Trim::All).from_reader(reader);
        let header =
            reader.headers().map_err(|source| TableError::Header { path: path.to_path_buf(), source })?.clone();
        Ok(Table { path: path.to_path_buf(), header, reader })
    }

    /// The index of column `name`.
    pub fn column(&self, name: &str) -> Option<usize> {
        self.header.iter().position(|h| h == name)
    }

    /// The header as written, for messages.
    pub fn header(&self) -> Vec<String> {
        self.header.iter().map(str::to_string).collect()
    }

    /// Calls `each` on every data row in order, stopping at the first error. `each` returns
    /// the caller's error type, which a row that cannot be read converts into.
    ///
    /// # Errors
    /// [`TableError::Record`] for a row that cannot be parsed, or the first error `each`
    /// returns.
    pub fn for_each_row<E: From<TableError>>(
        &mut self,
        mut each: impl FnMut(&Row<'_>) -> Result<(), E>,
    ) -> Result<(), E> {
        for (k, rec) in self.reader.records().enumerate() {
            let record = rec.map_err(|source| TableError::Record { path: self.path.clone(), row: k + 1, source })?;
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
    /// [`TableError::NotANumber`] for a cell that is not a finite number (NaN included).
    pub fn number(&self, col: usize, name: &'static str) -> Result<Option<f64>, TableError> {
        match self.text(col) {
            "" => Ok(None),
            t => t.parse::<f64>().ok().filter(|v| v.is_finite()).map(Some).ok_or_else(|| TableError::NotANumber {
                path: self.path.to_path_buf(),
                row: self.row,
                column: name,
                text: t.to_string(),
            }),
        }
    }

    /// [`Row::number`], the cell required.
    ///
    /// # Errors
    /// [`TableError::Empty`] for an empty cell, [`TableError::NotANumber`] for one that is not
    /// a finite number.
    pub fn required(&self, col: usize, name: &'static str) -> Result<f64, TableError> {
        self.number(col, name)?.ok_or_else(|| TableError::Empty {
            path: self.path.to_path_buf(),
            row: self.row,
            column: name,
        })
    }

    /// `value` of `column` checked against `±limit` (`what`: the limit's unit or meaning).
    ///
    /// # Errors
    /// [`TableError::OutOfRange`] naming the file, row and column.
    pub fn bounded(&self, column: &'static str, value: f64, limit: f64, what: &'static str) -> Result<(), TableError> {
        if crate::base::check::within(value, limit) {
            return Ok(());
        }
        Err(TableError::OutOfRange { path: self.path.to_path_buf(), row: self.row, column, value, limit, what })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cells_name_the_file_row_and_column() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.csv");
        std::fs::write(&path, "a,b\n1,2\n3,\nx,4\n").unwrap();
        let mut table = Table::open(&path, "test table").unwrap();
        let (a, b) = (table.column("a").unwrap(), table.column("b").unwrap());
        let mut seen = Vec::new();
        let err = table
            .for_each_row(|row| -> Result<(), TableError> {
                seen.push(row.number(b, "b")?);
                row.required(a, "a")?;
                Ok(())
            })
            .unwrap_err();
        assert_eq!(seen, vec![Some(2.0), None, Some(4.0)]);
        assert!(matches!(&err, TableError::NotANumber { row: 3, column: "a", text, .. } if text == "x"), "{err}");
        assert_eq!(err.to_string(), format!("{}, row 3, column a: `x` is not a finite number", path.display()));
        let mut table = Table::open(&path, "test table").unwrap();
        let err = table.for_each_row(|row| row.required(b, "b").map(|_| ())).unwrap_err();
        assert!(matches!(err, TableError::Empty { row: 2, column: "b", .. }), "{err}");
        let missing = dir.path().join("missing.csv");
        let err = Table::open(&missing, "test table").err().unwrap().to_string();
        assert!(err.starts_with(&format!("cannot read test table {}: ", missing.display())), "{err}");
        let err = read_rows::<(f64, f64)>(&missing).unwrap_err().to_string();
        assert!(err.starts_with(&format!("cannot read {}: ", missing.display())), "{err}");
    }
}
