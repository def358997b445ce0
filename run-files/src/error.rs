//! Errors that name the file, the line and the column.

use std::fmt;

/// Where in a file a problem is.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Location {
    /// File name as given by the user (`-` or `<stdin>` for standard input).
    pub file: String,
    /// 1-based line number (0 when the problem is the file as a whole).
    pub line: u64,
    /// 1-based column (field) number and the column's name, when one field is at fault.
    pub column: Option<(usize, String)>,
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file)?;
        if self.line > 0 {
            write!(f, ":{}", self.line)?;
        }
        if let Some((col, name)) = &self.column {
            write!(f, ": column {col} (`{name}`)")?;
        }
        Ok(())
    }
}

/// What is wrong with a file.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum Problem {
    /// The file has no header line.
    #[error("empty file: expected a header line")]
    Empty,
    /// A line longer than the reader accepts.
    #[error("line longer than {limit} bytes")]
    LineTooLong {
        /// The limit (bytes).
        limit: usize,
    },
    /// Bytes that are not UTF-8 text.
    #[error("not UTF-8 text (binary data?)")]
    NotText,
    /// A header that does not describe a known layout.
    #[error("bad header: {0}")]
    Header(String),
    /// A row with the wrong number of fields.
    #[error("expected {expected} fields, found {found}{}", if *.truncated { " (truncated last line?)" } else { "" })]
    FieldCount {
        /// Fields in the header.
        expected: usize,
        /// Fields in this row.
        found: usize,
        /// The row is the file's last and has no line end.
        truncated: bool,
    },
    /// A field that is not a number.
    #[error("not a number: {0:?}")]
    NotANumber(String),
    /// A field that must be finite but is not.
    #[error("must be finite, found {0}")]
    NotFinite(String),
    /// Time that does not increase.
    #[error("time must increase: {t} s after {previous} s")]
    TimeNotIncreasing {
        /// This row's time (s).
        t: f64,
        /// The previous row's time (s).
        previous: f64,
    },
    /// Sequence numbers that do not increase.
    #[error("seq must increase: {seq} after {previous}")]
    SeqNotIncreasing {
        /// This row's seq.
        seq: u64,
        /// The previous row's seq.
        previous: u64,
    },
    /// A read error of the underlying stream.
    #[error("read error: {0}")]
    Io(String),
}

/// A problem at a location.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{location}: {problem}")]
pub struct FileError {
    /// Where.
    pub location: Location,
    /// What.
    pub problem: Problem,
}

impl FileError {
    /// A problem with a whole line (or the whole file when `line` is 0).
    pub fn at_line(file: &str, line: u64, problem: Problem) -> Self {
        FileError {
            location: Location {
                file: file.to_string(),
                line,
                column: None,
            },
            problem,
        }
    }

    /// A problem with one field.
    pub fn at_field(file: &str, line: u64, column: usize, name: &str, problem: Problem) -> Self {
        FileError {
            location: Location {
                file: file.to_string(),
                line,
                column: Some((column, name.to_string())),
            },
            problem,
        }
    }

    /// True for problems after which the rest of the file cannot be read (I/O, binary data
    /// is still skippable line by line, so only I/O errors are fatal).
    pub fn is_fatal(&self) -> bool {
        matches!(
            self.problem,
            Problem::Io(_) | Problem::Empty | Problem::Header(_)
        )
    }
}
