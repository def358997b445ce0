//! Alert ids that never repeat, across restarts of the monitor: ids are taken from blocks
//! reserved in a small state file before any of them is used, so a restart (even after
//! SIGKILL or power loss) starts after the last reserved block. Ids increase in the order the
//! alerts are emitted; a restart leaves a gap, never a repeat.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};

/// Ids reserved per write of the state file.
const BLOCK: u64 = 1000;

/// The allocator of alert ids.
pub struct AlertIds {
    /// The state file (`None`: ids from 1, not kept over a restart).
    path: Option<PathBuf>,
    next: u64,
    reserved_until: u64,
}

fn read_next(path: &Path) -> Result<Option<u64>> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(e).with_context(|| format!("{}: cannot read", path.display())),
    };
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let Some(value) = line.strip_prefix("next =") else {
            bail!(
                "{}:{}: expected `next = <id>`, got `{line}`",
                path.display(),
                i + 1
            );
        };
        let n: u64 = value.trim().parse().with_context(|| {
            format!(
                "{}:{}: key `next`: `{}` is not an id",
                path.display(),
                i + 1,
                value.trim()
            )
        })?;
        if n == 0 {
            bail!("{}:{}: key `next`: ids start at 1", path.display(), i + 1);
        }
        return Ok(Some(n));
    }
    bail!(
        "{}: no `next = <id>` line; remove the file only if no alert of this vehicle was ever sent (ids would repeat)",
        path.display()
    )
}

impl AlertIds {
    /// Ids continuing after those reserved in `path` (created when absent).
    pub fn open(path: Option<&Path>) -> Result<Self> {
        let Some(path) = path else {
            return Ok(AlertIds {
                path: None,
                next: 1,
                reserved_until: u64::MAX,
            });
        };
        let next = read_next(path)?.unwrap_or(1);
        let mut ids = AlertIds {
            path: Some(path.to_path_buf()),
            next,
            reserved_until: next,
        };
        ids.reserve()?;
        Ok(ids)
    }

    /// Reserve the next block on disk (write, fsync, rename) before using any id of it.
    fn reserve(&mut self) -> Result<()> {
        let Some(path) = &self.path else {
            return Ok(());
        };
        let until = self.next + BLOCK;
        let tmp = path.with_extension("tmp");
        let write = || -> std::io::Result<()> {
            let mut f = std::fs::File::create(&tmp)?;
            writeln!(
                f,
                "# adhesion-monitor alert ids: every id below `next` is used or reserved.\nnext = {until}"
            )?;
            f.sync_all()?;
            std::fs::rename(&tmp, path)?;
            if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
                std::fs::File::open(dir)?.sync_all()?;
            }
            Ok(())
        };
        write().with_context(|| format!("{}: cannot reserve alert ids", path.display()))?;
        self.reserved_until = until;
        Ok(())
    }

    /// The next id.
    pub fn take(&mut self) -> Result<u64> {
        if self.next >= self.reserved_until {
            self.reserve()?;
        }
        let id = self.next;
        self.next += 1;
        Ok(id)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A scratch directory (removed when the test passes) and the ids file in it.
    fn tmp(test: &str) -> (::tests::TestDir, PathBuf) {
        let d = ::tests::TestDir::new("alert-ids", test);
        let path = d.join("ids");
        (d, path)
    }

    #[test]
    fn ids_never_repeat_over_restarts() {
        let (_dir, path) = tmp("restart");
        let mut seen = Vec::new();
        for _ in 0..3 {
            let mut ids = AlertIds::open(Some(&path)).unwrap();
            for _ in 0..(BLOCK + 5) {
                seen.push(ids.take().unwrap());
            }
            // Dropped without any shutdown, as by SIGKILL.
        }
        assert!(seen.windows(2).all(|w| w[0] < w[1]), "not increasing");
        assert_eq!(seen[0], 1);
    }

    #[test]
    fn without_a_file_ids_count_from_one() {
        let mut ids = AlertIds::open(None).unwrap();
        assert_eq!((ids.take().unwrap(), ids.take().unwrap()), (1, 2));
    }

    #[test]
    fn a_damaged_file_is_an_error_naming_it() {
        let (_dir, path) = tmp("damaged");
        std::fs::write(&path, "next = twelve\n").unwrap();
        let e = format!("{:#}", AlertIds::open(Some(&path)).err().unwrap());
        assert!(e.contains("ids:1: key `next`"), "{e}");
        std::fs::write(&path, "# only a comment\n").unwrap();
        assert!(AlertIds::open(Some(&path)).is_err());
    }
}
