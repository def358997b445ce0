//! The bench's integration tests, one binary: every subcommand's report, and the soak (long
//! suite).

mod cli;
mod soak;
