//! `embedded-broker --port N`: an rumqttd MQTT 3.1.1 broker on 127.0.0.1:N, in memory, for
//! the fast suite's fleet tests (no install) and `bench fleet` without Mosquitto. A test
//! kills it with SIGKILL and starts it again to play a broker crash: what it held is gone,
//! as with a broker that had not persisted it.

use anyhow::{Context, Result};
use clap::Parser;

#[derive(Parser)]
#[command(about = "An in-memory MQTT broker (rumqttd) on 127.0.0.1, for tests and benchmarks")]
struct Args {
    /// The port to listen on.
    #[arg(long)]
    port: u16,
    /// Most connections.
    #[arg(long, default_value_t = 2000)]
    max_connections: usize,
}

fn main() -> Result<()> {
    let a = Args::parse();
    let text = format!(
        r#"
id = 0
[router]
id = 0
max_connections = {max}
max_outgoing_packet_count = 200
max_segment_size = 104857600
max_segment_count = 10

[v4.1]
name = "v4-1"
listen = "127.0.0.1:{port}"
next_connection_delay_ms = 0
    [v4.1.connections]
    connection_timeout_ms = 60000
    max_payload_size = 65536
    max_inflight_count = 500
    dynamic_filters = true
"#,
        max = a.max_connections,
        port = a.port
    );
    let config: rumqttd::Config = toml::from_str(&text).context("the broker's config")?;
    eprintln!("embedded-broker: listening on 127.0.0.1:{}", a.port);
    rumqttd::Broker::new(config)
        .start()
        .map_err(|e| anyhow::anyhow!("the broker stopped: {e}"))?;
    Ok(())
}
