//! `fleet-uplink`: the monitor's alerts, from iceoryx2 shared memory, to the fleet's MQTT
//! broker, each kept on disk until the adhesion map acknowledges it.

use anyhow::Result;
use clap::{Parser, Subcommand};

mod run;

#[derive(Parser)]
#[command(
    version,
    about = "The vehicle's uplink: alerts to the fleet's MQTT broker, kept on disk until the adhesion map acknowledges them"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Subscribe to the monitor's alerts and publish them until SIGINT/SIGTERM.
    Run(Box<run::RunArgs>),
    /// Check an installation config: every problem with its key and line, and the files,
    /// directories and cores it names on this machine (exit status 1 on an error).
    CheckConfig {
        /// The config file.
        #[arg(long)]
        config: std::path::PathBuf,
    },
}

fn main() -> Result<()> {
    match Cli::parse().command {
        Command::Run(a) => run::run(*a),
        Command::CheckConfig { config } => {
            pipeline_config::check_config_command(&config, None).map_err(anyhow::Error::msg)
        }
    }
}
