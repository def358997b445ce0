//! The `adhesion-map` command line: bad input is refused with what is wrong.
//! (Also makes `cargo test --workspace` build the binary the cross-process tests run.)

use std::process::Command;

fn map(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_adhesion-map"))
        .args(args)
        .output()
        .expect("adhesion-map runs")
}

#[test]
fn a_bad_broker_address_is_refused() {
    let o = map(&["run", "--broker", "127.0.0.1:notaport"]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("--broker") && err.contains("notaport"),
        "{err}"
    );
}

#[test]
fn an_http_address_in_use_is_refused() {
    let d = tests::TestDir::new("map-cli", "http");
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = taken.local_addr().unwrap().to_string();
    let db = d.join("m.sqlite");
    let o = map(&["run", "--http", &addr, "--db", db.to_str().unwrap()]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("--http") && err.contains("cannot listen"),
        "{err}"
    );
}
