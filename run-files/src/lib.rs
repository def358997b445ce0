//! The CSV files of a run. Readers never hold more than one bounded line, check every field,
//! and report problems as `file:line: column N (`name`): problem`. Writers print the shortest
//! text that parses back to the same `f64`, so a file replayed gives bit-identical numbers.

pub mod error;
pub mod estimates;
pub mod frames;
pub mod lines;
pub mod number;
pub mod plot;
pub mod table;
pub mod truth;

pub use error::{FileError, Location, Problem};
pub use estimates::{EstimateReader, EstimateWriter, estimate_columns};
pub use frames::{FrameLayout, FrameReader, FrameRecord, FrameWriter};
pub use table::{Table, TableReader};
pub use truth::{TruthWriter, route_truth_columns, truth_columns};

use std::io::{BufRead, BufReader};

/// Open a file for reading, or standard input for `-`. Returns the reader and the name to use
/// in messages.
pub fn open_input(path: &str) -> std::io::Result<(Box<dyn BufRead>, String)> {
    if path == "-" {
        Ok((
            Box::new(BufReader::with_capacity(1 << 16, std::io::stdin())),
            "<stdin>".to_string(),
        ))
    } else {
        let f = std::fs::File::open(path)?;
        Ok((
            Box::new(BufReader::with_capacity(1 << 16, f)),
            path.to_string(),
        ))
    }
}

/// Create a file for writing, or standard output for `-`.
pub fn create_output(path: &str) -> std::io::Result<Box<dyn std::io::Write>> {
    if path == "-" {
        Ok(Box::new(std::io::BufWriter::with_capacity(
            1 << 16,
            std::io::stdout().lock(),
        )))
    } else {
        Ok(Box::new(std::io::BufWriter::with_capacity(
            1 << 16,
            std::fs::File::create(path)?,
        )))
    }
}
