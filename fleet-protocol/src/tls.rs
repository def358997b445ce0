//! The PEM files of a client's TLS link to the broker: the fleet CA that signed the broker's
//! certificate, and the client's own certificate and key (its CN is its user name in the
//! broker's ACL: the vehicle id, or `adhesion-map`).

use std::path::{Path, PathBuf};

/// A PEM file that could not be read, with the setting that named it.
#[derive(Debug, thiserror::Error)]
#[error("{setting} {}: cannot read: {source}", path.display())]
pub struct TlsFileError {
    /// The setting or option that named the file (`uplink.tls_ca`, `--tls-cert`, …).
    pub setting: &'static str,
    /// The file.
    pub path: PathBuf,
    /// Why.
    pub source: std::io::Error,
}

/// The three PEM files' contents, for `rumqttc::Transport::tls(ca, Some((cert, key)), None)`.
#[derive(Clone, Debug)]
pub struct ClientPem {
    /// The CA certificate(s) the broker's certificate must chain to.
    pub ca: Vec<u8>,
    /// The client's certificate.
    pub cert: Vec<u8>,
    /// The client's private key.
    pub key: Vec<u8>,
}

impl ClientPem {
    /// Read the three files; `names` are the settings that named them (CA, certificate, key),
    /// for the error.
    pub fn read(
        [ca, cert, key]: [&Path; 3],
        names: [&'static str; 3],
    ) -> Result<Self, TlsFileError> {
        let read = |path: &Path, setting| {
            std::fs::read(path).map_err(|source| TlsFileError {
                setting,
                path: path.to_owned(),
                source,
            })
        };
        Ok(Self {
            ca: read(ca, names[0])?,
            cert: read(cert, names[1])?,
            key: read(key, names[2])?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_missing_file_is_named_with_its_setting() {
        let d = std::env::temp_dir();
        let ca = d.join(format!("fleet-protocol-ca-{}.pem", std::process::id()));
        std::fs::write(&ca, "ca").expect("write");
        let missing = d.join("no-such-dir-fleet-protocol/cert.pem");
        let e = ClientPem::read([&ca, &missing, &ca], ["a", "b", "c"]).expect_err("missing");
        assert_eq!(e.setting, "b");
        assert!(e.to_string().starts_with("b "), "{e}");
        assert!(e.to_string().contains("cert.pem"), "{e}");
        let ok = ClientPem::read([&ca, &ca, &ca], ["a", "b", "c"]).expect("readable");
        assert_eq!(
            (ok.ca, ok.cert, ok.key),
            (b"ca".to_vec(), b"ca".to_vec(), b"ca".to_vec())
        );
        let _ = std::fs::remove_file(&ca);
    }
}
