//! A line reader that never holds more than a bounded line in memory.

use std::io::BufRead;

use crate::error::{FileError, Problem};

/// Longest line accepted (bytes). A frame of 28 channels is well under 1 KiB.
pub const MAX_LINE: usize = 64 * 1024;

/// One line of text, without its line end.
#[derive(Debug)]
pub struct Line<'a> {
    /// 1-based line number.
    pub number: u64,
    /// The text.
    pub text: &'a str,
    /// Whether the line ended with a newline (false only for a truncated last line).
    pub terminated: bool,
}

/// The UTF-8 byte-order mark, skipped at the start of a file.
const UTF8_BOM: &[u8] = b"\xEF\xBB\xBF";

/// Reads lines of at most [`MAX_LINE`] bytes; a longer line is reported and skipped. CRLF
/// line ends and a UTF-8 byte-order mark at the start are accepted.
pub struct LineReader<R> {
    inner: R,
    file: String,
    buf: Vec<u8>,
    number: u64,
}

impl<R: BufRead> LineReader<R> {
    /// Wrap a reader; `file` names it in errors.
    pub fn new(inner: R, file: impl Into<String>) -> Self {
        LineReader {
            inner,
            file: file.into(),
            buf: Vec::with_capacity(1024),
            number: 0,
        }
    }

    /// The file name used in errors.
    pub fn file(&self) -> &str {
        &self.file
    }

    /// Number of the last line read.
    pub fn line_number(&self) -> u64 {
        self.number
    }

    /// The next line; `None` at the end of the stream.
    pub fn next_line(&mut self) -> Option<Result<Line<'_>, FileError>> {
        self.buf.clear();
        let mut too_long = false;
        let mut terminated = false;
        let mut any = false;
        loop {
            let chunk = match self.inner.fill_buf() {
                Ok(c) => c,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                Err(e) => {
                    return Some(Err(FileError::at_line(
                        &self.file,
                        self.number + 1,
                        Problem::Io(e.to_string()),
                    )));
                }
            };
            if chunk.is_empty() {
                break;
            }
            any = true;
            let (used, done) = match chunk.iter().position(|&b| b == b'\n') {
                Some(i) => (i + 1, true),
                None => (chunk.len(), false),
            };
            let content = if done { &chunk[..used - 1] } else { chunk };
            if !too_long {
                if self.buf.len() + content.len() > MAX_LINE {
                    too_long = true;
                    self.buf.clear();
                } else {
                    self.buf.extend_from_slice(content);
                }
            }
            self.inner.consume(used);
            if done {
                terminated = true;
                break;
            }
        }
        if !any {
            return None;
        }
        self.number += 1;
        if too_long {
            return Some(Err(FileError::at_line(
                &self.file,
                self.number,
                Problem::LineTooLong { limit: MAX_LINE },
            )));
        }
        if self.buf.last() == Some(&b'\r') {
            self.buf.pop();
        }
        // A file saved as "CSV UTF-8" by a spreadsheet starts with a byte-order mark.
        let start = if self.number == 1 && self.buf.starts_with(UTF8_BOM) {
            UTF8_BOM.len()
        } else {
            0
        };
        match std::str::from_utf8(&self.buf[start..]) {
            Ok(text) => Some(Ok(Line {
                number: self.number,
                text,
                terminated,
            })),
            Err(_) => Some(Err(FileError::at_line(
                &self.file,
                self.number,
                Problem::NotText,
            ))),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_byte_order_mark_and_crlf_are_accepted() {
        let text = b"\xEF\xBB\xBFt,seq\r\n0,1\r\n\xEF\xBB\xBF1,2\n";
        let mut r = LineReader::new(&text[..], "excel.csv");
        assert_eq!(r.next_line().unwrap().unwrap().text, "t,seq");
        assert_eq!(r.next_line().unwrap().unwrap().text, "0,1");
        // Only at the start of the file: later it is text that no number parses.
        assert_eq!(r.next_line().unwrap().unwrap().text, "\u{feff}1,2");
    }

    #[test]
    fn long_lines_are_skipped_and_reported() {
        let mut data = b"a,b\n".to_vec();
        data.extend(std::iter::repeat_n(b'x', MAX_LINE + 10));
        data.extend_from_slice(b"\n1,2");
        let mut r = LineReader::new(std::io::BufReader::with_capacity(100, &data[..]), "f.csv");
        assert_eq!(r.next_line().unwrap().unwrap().text, "a,b");
        let e = r.next_line().unwrap().unwrap_err();
        assert!(e.to_string().starts_with("f.csv:2: line longer"), "{e}");
        let last = r.next_line().unwrap().unwrap();
        assert_eq!((last.number, last.text, last.terminated), (3, "1,2", false));
        assert!(r.next_line().is_none());
    }

    #[test]
    fn binary_is_reported() {
        let data = [b'a', b'\n', 0xff, 0xfe, b'\n'];
        let mut r = LineReader::new(&data[..], "g");
        assert!(r.next_line().unwrap().is_ok());
        let e = r.next_line().unwrap().unwrap_err();
        assert_eq!(e.problem, Problem::NotText);
    }
}
