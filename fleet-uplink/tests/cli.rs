//! The `fleet-uplink` command line: bad input is refused with the file, line and key.
//! (Also makes `cargo test --workspace` build the binary the cross-process tests run.)

use std::process::Command;

fn uplink(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_fleet-uplink"))
        .args(args)
        .output()
        .expect("fleet-uplink runs")
}

#[test]
fn check_config_names_the_bad_uplink_key_and_its_line() {
    let d = tests::TestDir::new("uplink-cli", "check");
    let config = d.join("c.toml");
    std::fs::write(&config, "vehicle_id = \"7\"\n[uplink]\nfleet = \"a/b\"\n").unwrap();
    let o = uplink(&["check-config", "--config", config.to_str().unwrap()]);
    assert!(!o.status.success());
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.contains("c.toml:3:") && out.contains("uplink.fleet"),
        "{out}"
    );
}

#[test]
fn a_bad_broker_address_is_refused() {
    let o = uplink(&["run", "--broker", "nowhere"]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("--broker") && err.contains("HOST:PORT"),
        "{err}"
    );
}
