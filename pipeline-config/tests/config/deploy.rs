//! `deploy/` agrees with itself: every unit runs its binary on the installed config, checks it
//! first, pins to the core the example config names, restarts, and keeps shared memory.

use pipeline_config::parse;

const CONFIG: &str = "/etc/creepforce/creepforce.toml";

fn unit(name: &str) -> String {
    let path = format!(
        "{}/../deploy/creepforce-{name}.service",
        env!("CARGO_MANIFEST_DIR")
    );
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"))
}

fn value<'a>(unit: &'a str, key: &str) -> Vec<&'a str> {
    unit.lines()
        .filter_map(|l| l.strip_prefix(key)?.strip_prefix('='))
        .collect()
}

#[test]
fn units_match_the_example_config() {
    let (c, problems) = parse(include_str!("../../../deploy/creepforce.toml"));
    assert!(problems.is_empty(), "{problems:?}");
    for (name, binary, cpu) in [
        ("gateway", "sensor-gateway", c.gateway.cpu),
        ("estimator", "estimator", c.estimator.cpu),
        ("monitor", "adhesion-monitor", c.monitor.cpu),
        ("uplink", "fleet-uplink", c.uplink.cpu),
    ] {
        let u = unit(name);
        let bin = format!("/opt/creepforce/bin/{binary}");
        assert_eq!(
            value(&u, "ExecStart"),
            [format!("{bin} run --config {CONFIG}")],
            "{name}"
        );
        assert_eq!(
            value(&u, "ExecStartPre"),
            [format!("{bin} check-config --config {CONFIG}")],
            "{name}"
        );
        let cpu = cpu.expect("the example pins every process").to_string();
        assert_eq!(
            value(&u, "CPUAffinity"),
            [cpu.as_str()],
            "{name}: CPUAffinity and the config's cpu differ"
        );
        assert_eq!(value(&u, "RemoveIPC"), ["no"], "{name}");
        assert_eq!(value(&u, "Restart"), ["always"], "{name}");
        assert_eq!(value(&u, "User"), ["creepforce"], "{name}");
        assert_eq!(value(&u, "PartOf"), ["creepforce.target"], "{name}");
    }
    assert_ne!(
        c.estimator.cpu, c.gateway.cpu,
        "the estimator has its own core"
    );
    assert_ne!(
        c.estimator.cpu, c.uplink.cpu,
        "the uplink stays off the estimator's core"
    );
    let target = std::fs::read_to_string(format!(
        "{}/../deploy/creepforce.target",
        env!("CARGO_MANIFEST_DIR")
    ))
    .expect("creepforce.target");
    for name in ["gateway", "estimator", "monitor", "uplink"] {
        assert!(
            target.contains(&format!("creepforce-{name}.service")),
            "the target wants {name}"
        );
    }
    assert_eq!(
        value(&unit("estimator"), "LimitRTPRIO"),
        ["99"],
        "realtime_priority needs it"
    );
}
