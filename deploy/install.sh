#!/usr/bin/env bash
# Install the four vehicle binaries and the systemd units on the vehicle PC (run as root from the
# repository, after `cargo build --release --workspace`).
set -euo pipefail
cd "$(dirname "$0")/.."
id creepforce >/dev/null 2>&1 || useradd --system --no-create-home --shell /usr/sbin/nologin creepforce
install -d /opt/creepforce/bin /etc/creepforce
install -m 0755 target/release/sensor-gateway target/release/estimator target/release/adhesion-monitor target/release/fleet-uplink /opt/creepforce/bin/
[ -f /etc/creepforce/creepforce.toml ] || install -m 0644 deploy/creepforce.toml /etc/creepforce/
# Edit /etc/creepforce/creepforce.toml, then check it on this machine:
/opt/creepforce/bin/estimator check-config --config /etc/creepforce/creepforce.toml || true
install -m 0644 deploy/creepforce-*.service deploy/creepforce.target /etc/systemd/system/
systemctl daemon-reload
systemctl enable --now creepforce.target
