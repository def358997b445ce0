//! Cross-process tests live in `tests/`; this library only finds the workspace's binaries.

use std::path::PathBuf;

/// Directory of the workspace's binaries for the profile the tests were built with
/// (`cargo test --workspace` builds them all).
pub fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    // target/<profile>/deps/<test> → target/<profile>
    let dir = exe
        .parent()
        .and_then(|d| d.parent())
        .expect("target directory")
        .to_path_buf();
    for b in ["sensor-gateway", "estimator", "adhesion-monitor"] {
        assert!(
            dir.join(b).is_file(),
            "{b} missing in {}: run `cargo test --workspace` (it builds every binary)",
            dir.display()
        );
    }
    dir
}
