//! The config's integration tests, one binary: the parser, and `deploy/` against itself.

mod deploy;
mod parse;
