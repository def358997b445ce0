//! A streaming reader of numeric CSV tables (truth, estimates): a header of column names, then
//! rows of numbers.

use std::io::BufRead;

use crate::error::{FileError, Problem};
use crate::lines::LineReader;

/// Reads a numeric table row by row.
pub struct TableReader<R> {
    lines: LineReader<R>,
    file: String,
    columns: Vec<String>,
    row: Vec<f64>,
}

impl<R: BufRead> TableReader<R> {
    /// Read the header. `file` names the input in errors.
    pub fn new(inner: R, file: &str) -> Result<Self, FileError> {
        let mut lines = LineReader::new(inner, file);
        let columns = match lines.next_line() {
            None => return Err(FileError::at_line(file, 0, Problem::Empty)),
            Some(Err(e)) => return Err(e),
            Some(Ok(line)) => line
                .text
                .split(',')
                .map(|s| s.trim().to_string())
                .collect::<Vec<_>>(),
        };
        if columns.iter().all(|c| c.is_empty()) {
            return Err(FileError::at_line(file, 1, Problem::Empty));
        }
        for (i, c) in columns.iter().enumerate() {
            if c.is_empty() {
                return Err(FileError::at_field(
                    file,
                    1,
                    i + 1,
                    "",
                    Problem::Header("empty column name".into()),
                ));
            }
            if columns[..i].contains(c) {
                return Err(FileError::at_field(
                    file,
                    1,
                    i + 1,
                    c,
                    Problem::Header("duplicate column".into()),
                ));
            }
        }
        let n = columns.len();
        Ok(TableReader {
            lines,
            file: file.to_string(),
            columns,
            row: Vec::with_capacity(n),
        })
    }

    /// Column names.
    pub fn columns(&self) -> &[String] {
        &self.columns
    }

    /// Index of a column.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|c| c == name)
    }

    /// Index of a column that must exist.
    pub fn require(&self, name: &str) -> Result<usize, FileError> {
        self.index_of(name).ok_or_else(|| {
            FileError::at_line(
                &self.file,
                1,
                Problem::Header(format!("missing column `{name}`")),
            )
        })
    }

    /// The file name used in errors.
    pub fn file(&self) -> &str {
        &self.file
    }

    /// The next row: (line number, values). Blank lines are skipped.
    pub fn next_row(&mut self) -> Option<Result<(u64, &[f64]), FileError>> {
        loop {
            let line = match self.lines.next_line()? {
                Ok(l) => l,
                Err(e) => return Some(Err(e)),
            };
            if line.text.trim().is_empty() {
                continue;
            }
            self.row.clear();
            let file = self.file.as_str();
            let mut count = 0;
            for (i, field) in line.text.split(',').enumerate() {
                count += 1;
                if i >= self.columns.len() {
                    continue;
                }
                match field.trim().parse::<f64>() {
                    Ok(v) => self.row.push(v),
                    Err(_) => {
                        return Some(Err(FileError::at_field(
                            file,
                            line.number,
                            i + 1,
                            &self.columns[i],
                            Problem::NotANumber(field.chars().take(40).collect()),
                        )));
                    }
                }
            }
            if count != self.columns.len() {
                return Some(Err(FileError::at_line(
                    file,
                    line.number,
                    Problem::FieldCount {
                        expected: self.columns.len(),
                        found: count,
                        truncated: !line.terminated,
                    },
                )));
            }
            return Some(Ok((line.number, &self.row)));
        }
    }
}

/// A whole numeric table in memory, column-major.
#[derive(Clone, Debug, PartialEq)]
pub struct Table {
    /// Column names.
    pub columns: Vec<String>,
    /// `data[c][r]`: column c, row r.
    pub data: Vec<Vec<f64>>,
}

impl Table {
    /// Read a whole table; the first bad row is an error.
    pub fn read<R: BufRead>(inner: R, file: &str) -> Result<Table, FileError> {
        let mut r = TableReader::new(inner, file)?;
        let columns = r.columns().to_vec();
        let mut data = vec![Vec::new(); columns.len()];
        while let Some(row) = r.next_row() {
            let (_, values) = row?;
            for (col, &v) in data.iter_mut().zip(values) {
                col.push(v);
            }
        }
        Ok(Table { columns, data })
    }

    /// A column by name.
    pub fn column(&self, name: &str) -> Option<&[f64]> {
        self.columns
            .iter()
            .position(|c| c == name)
            .map(|i| self.data[i].as_slice())
    }

    /// Number of rows.
    pub fn n_rows(&self) -> usize {
        self.data.first().map_or(0, |c| c.len())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_and_reports_fields() {
        let t = Table::read("t,a\n0,1.5\n1,2\n".as_bytes(), "x.csv").unwrap();
        assert_eq!(t.column("a").unwrap(), &[1.5, 2.0]);
        let e = Table::read("t,a\n0,1.5\n1,abc\n".as_bytes(), "x.csv").unwrap_err();
        assert_eq!(
            e.to_string(),
            "x.csv:3: column 2 (`a`): not a number: \"abc\""
        );
        let e = Table::read("t,a\n0,1.5\n1".as_bytes(), "x.csv").unwrap_err();
        assert!(
            e.to_string()
                .contains("x.csv:3: expected 2 fields, found 1 (truncated"),
            "{e}"
        );
        let e = Table::read("".as_bytes(), "x.csv").unwrap_err();
        assert_eq!(e.problem, Problem::Empty);
    }
}
