//! The lab: research programs apart from the product (`cargo run --release -p lab --example
//! NAME`). Each example's doc comment says what it measures and which page of
//! `docs/experiments/` reports it. The product crates never depend on this one.
//!
//! - [`knobs`]: classifier settings read from environment variables, shared by `sweep` and
//!   `falsecheck`.

pub mod knobs;
