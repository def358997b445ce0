//! `adhesion-monitor`: low-adhesion alerts from force estimates, offline, and their evaluation.

use std::io::Write;
use std::process::ExitCode;

use adhesion_monitor::evaluate::{TruthAdhesion, evaluate};
use adhesion_monitor::{AlertEvent, ClassifierConfig, Monitor, MonitorSettings, WindowDecision};
use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};
use pipeline_config::load_params;
use run_files::{EstimateReader, Table, create_output, open_input};
use vehicle_model::Wheelset;

mod alert_ids;
mod run;

#[derive(Parser)]
#[command(
    name = "adhesion-monitor",
    version,
    about = "Adhesion condition and LOW_ADHESION alerts from lumped creep-force estimates."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run on shared memory: estimates from train/<id>/estimates, alerts to train/<id>/alerts
    /// and stdout, latency histograms of every stage.
    Run(run::RunArgs),
    /// Check an installation config: every problem with its key and line, and the files,
    /// directories and cores it names on this machine (exit status 1 on an error).
    CheckConfig {
        /// The config file.
        #[arg(long)]
        config: std::path::PathBuf,
    },
    /// Classify an estimates file (or stdin) and write alerts as JSON lines.
    Offline {
        /// Estimates CSV from `estimator offline` (`-` for stdin).
        #[arg(long)]
        estimates: String,
        /// Alerts output, JSON lines (`-` for stdout).
        #[arg(long, default_value = "-")]
        out: String,
        /// Also write every window's level and confidence as CSV.
        #[arg(long)]
        levels: Option<String>,
        /// The route the estimates were made on (preset or file): also judge each axle from
        /// its longitudinal force and creepage while it brakes or drives, and print the
        /// seconds of each verdict per axle (the estimates must carry this route's checksum).
        #[arg(long)]
        route: Option<String>,
        /// With `--route`: write every axle's longitudinal verdict per 0.2 s window as CSV.
        #[arg(long, requires = "route")]
        axles: Option<String>,
        #[command(flatten)]
        model: ModelArgs,
    },
    /// Compare the alerts and levels from estimates against a truth file.
    Evaluate {
        /// Truth CSV from `sensor-gateway simulate --truth`.
        #[arg(long)]
        truth: String,
        /// Estimates CSV from `estimator offline`.
        #[arg(long)]
        estimates: String,
        #[command(flatten)]
        model: ModelArgs,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
}

/// The vehicle model of the Polach bank.
#[derive(clap::Args, Clone)]
struct ModelArgs {
    /// Vehicle parameters: preset name or TOML file.
    #[arg(long, default_value = "ward2011")]
    params: String,
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("adhesion-monitor: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Run(a) => run::run(a),
        Command::CheckConfig { config } => {
            let (report, ok) = pipeline_config::check_config(&config, None);
            println!("{report}");
            if !ok {
                anyhow::bail!("{}: not a usable config", config.display());
            }
            Ok(())
        }
        Command::Offline {
            estimates,
            out,
            levels,
            route,
            axles,
            model,
        } => {
            let replay = match route {
                Some(r) => Some(LongitudinalReplay::new(&r, axles.as_deref(), &model)?),
                None => None,
            };
            offline(&estimates, &out, levels.as_deref(), &model, replay)
        }
        Command::Evaluate {
            truth,
            estimates,
            model,
            json,
        } => evaluate_cmd(&truth, &estimates, &model, json),
    }
}

/// Run the monitor over an estimates file; calls back with every decision and alert.
fn monitor_file(
    path: &str,
    model: &ModelArgs,
    mut on_estimate: impl FnMut(u64, &shm_types::ForceEstimate) -> Result<()>,
    mut on_decision: impl FnMut(&WindowDecision) -> Result<()>,
    mut on_alert: impl FnMut(&AlertEvent) -> Result<()>,
) -> Result<ClassifierConfig> {
    let params = load_params(&model.params)?;
    let (input, name) = open_input(path).with_context(|| format!("{path}: cannot open"))?;
    let mut reader = EstimateReader::new(input, &name)?;
    // The first two estimates, read ahead for the estimate rate.
    let mut first = Vec::new();
    while first.len() < 2 {
        match reader.next_estimate() {
            Some(r) => first.push(r?),
            None => break,
        }
    }
    if first.is_empty() {
        bail!("{name}: no estimates after the header");
    }
    let rate = if let [(_, a), (_, b)] = first.as_slice() {
        1.0 / ((b.t - a.t) / (b.seq.saturating_sub(a.seq)).max(1) as f64)
    } else {
        1000.0
    };
    let mut monitor = Monitor::new(&params, rate, MonitorSettings::shipped());
    let mut handle = |line: u64, e: &shm_types::ForceEstimate| -> Result<()> {
        on_estimate(line, e)?;
        let (d, a) = monitor.push_estimate(e);
        if let Some(d) = d {
            on_decision(&d)?;
        }
        if let Some(a) = a {
            on_alert(&a)?;
        }
        Ok(())
    };
    let mut estimates = 0u64;
    for (line, e) in &first {
        estimates += 1;
        handle(*line, e)?;
    }
    while let Some(r) = reader.next_estimate() {
        estimates += 1;
        let (line, e) = r?;
        handle(line, &e)?;
    }
    let counts = monitor.counts();
    if counts.unassessable > 0 {
        eprintln!(
            "adhesion-monitor: warning: {name}: {} estimates come from a sensor set that measures no yaw relative to the track (inertial, onboard); adhesion was not judged from them",
            counts.unassessable
        );
    }
    let lag = monitor.smoothing_lag();
    if lag > 0 {
        eprintln!(
            "adhesion-monitor: {name}: {estimates} estimates, smoothed over {lag} frames by the estimator: {} classified smoothed, {} not (the start, gaps, resets, a gain not yet steady)",
            counts.smoothed, counts.not_smoothed
        );
    }
    if counts.other_lag > 0 {
        eprintln!(
            "adhesion-monitor: warning: {name}: {} estimates were smoothed over another lag than the first {lag} frames and were not classified",
            counts.other_lag
        );
    }
    Ok(monitor.classifier_config())
}

fn offline(
    estimates: &str,
    out: &str,
    levels: Option<&str>,
    model: &ModelArgs,
    mut replay: Option<LongitudinalReplay>,
) -> Result<()> {
    let mut alerts = create_output(out).with_context(|| format!("{out}: cannot create"))?;
    let mut level_out = match levels {
        Some(p) => {
            let mut w = create_output(p).with_context(|| format!("{p}: cannot create"))?;
            writeln!(
                w,
                "t,seq,position,level,confidence,p_dry,p_wet,p_low,p_very_low,samples,low_evidence"
            )?;
            Some(w)
        }
        None => None,
    };
    monitor_file(
        estimates,
        model,
        |line, e| match replay.as_mut() {
            Some(r) => r.push(estimates, line, e),
            None => Ok(()),
        },
        |d| {
            if let Some(w) = level_out.as_mut() {
                let p = d.probabilities;
                writeln!(
                    w,
                    "{},{},{},{},{},{},{},{},{},{},{}",
                    d.t,
                    d.seq,
                    d.position,
                    d.level.map_or("unknown", |l| l.name()),
                    d.confidence,
                    p[0],
                    p[1],
                    p[2],
                    p[3],
                    d.informative,
                    d.low_evidence
                )?;
            }
            Ok(())
        },
        |a| {
            writeln!(alerts, "{}", serde_json::to_string(a)?)?;
            Ok(())
        },
    )?;
    alerts.flush()?;
    if let Some(mut w) = level_out {
        w.flush()?;
    }
    if let Some(r) = replay {
        r.finish(estimates)?;
    }
    Ok(())
}

/// Half the span of track under the vehicle whose curvature gates the longitudinal evidence
/// (m), beside three σ of the position estimate: the vehicle's half length and a margin.
const VEHICLE_HALF_SPAN: f64 = 12.0;

/// The longitudinal evidence over estimates made on a route: every axle's verdict per
/// window to a CSV, the seconds of each verdict per axle to stderr at the end.
struct LongitudinalReplay {
    route: vehicle_model::Route,
    evidence: adhesion_monitor::longitudinal::LongitudinalEvidence,
    tally: adhesion_monitor::longitudinal::VerdictTally,
    out: Option<Box<dyn Write>>,
}

impl LongitudinalReplay {
    fn new(route: &str, axles: Option<&str>, model: &ModelArgs) -> Result<Self> {
        use adhesion_monitor::longitudinal::{LongitudinalConfig, LongitudinalEvidence};
        let params = load_params(&model.params)?;
        let route =
            pipeline_config::inputs::load_route(route).map_err(|e| anyhow::anyhow!("{e}"))?;
        let evidence =
            LongitudinalEvidence::new(&params, route.creep_law(), LongitudinalConfig::default());
        let out = match axles {
            Some(p) => {
                let mut w = create_output(p).with_context(|| format!("{p}: cannot create"))?;
                writeln!(w, "t,position,axle,verdict,reason,adhesion_in_use,samples")?;
                Some(w)
            }
            None => None,
        };
        Ok(LongitudinalReplay {
            route,
            evidence,
            tally: Default::default(),
            out,
        })
    }

    /// One estimate, from line `line` of `name`.
    fn push(&mut self, name: &str, line: u64, e: &shm_types::ForceEstimate) -> Result<()> {
        use adhesion_monitor::longitudinal::{LongitudinalSample, Verdict, curvature_under};
        let expected = u64::from(self.route.checksum());
        if e.route_checksum != expected {
            bail!(
                "{name}: line {line}: route_checksum {:#x} is not route `{}`'s {expected:#x}: the estimates were made with another route",
                e.route_checksum,
                self.route.id()
            );
        }
        let half = VEHICLE_HALF_SPAN + 3.0 * e.position_sd.max(0.0);
        let curvature = if e.position.is_finite() {
            curvature_under(&self.route, e.position, half)
        } else {
            f64::NAN
        };
        let sample = LongitudinalSample::from_record(e, curvature);
        let Some(judged) = self.evidence.push(&sample) else {
            return Ok(());
        };
        self.tally.record(&judged, self.evidence.config().window_s);
        if let Some(w) = self.out.as_mut() {
            for (wheelset, j) in vehicle_model::Wheelset::ALL.iter().zip(&judged) {
                let reason = match j.verdict {
                    Verdict::Unknown(why) => why.name(),
                    _ => "",
                };
                writeln!(
                    w,
                    "{},{},{},{},{reason},{},{}",
                    e.t,
                    e.position,
                    wheelset.name(),
                    j.verdict.name(),
                    j.adhesion_in_use,
                    j.samples
                )?;
            }
        }
        Ok(())
    }

    fn finish(self, name: &str) -> Result<()> {
        if let Some(mut w) = self.out {
            w.flush()?;
        }
        eprintln!(
            "adhesion-monitor: {name}: longitudinal evidence on route `{}` ({}), seconds of each verdict per axle:",
            self.route.id(),
            self.route.creep_law().name()
        );
        for l in self.tally.lines() {
            eprintln!("  {l}");
        }
        Ok(())
    }
}

fn evaluate_cmd(truth: &str, estimates: &str, model: &ModelArgs, json: bool) -> Result<()> {
    let (r, name) = open_input(truth).with_context(|| format!("{truth}: cannot open"))?;
    let table = Table::read(r, &name)?;
    let col = |c: &str| {
        table
            .column(c)
            .with_context(|| format!("{name}: missing column `{c}`"))
    };
    let mut ta = TruthAdhesion {
        t: col("t")?.to_vec(),
        ..Default::default()
    };
    let mu0: Vec<&[f64]> = Wheelset::ALL
        .iter()
        .map(|w| col(&format!("mu0_{}", w.name())))
        .collect::<Result<_>>()?;
    let b: Vec<&[f64]> = Wheelset::ALL
        .iter()
        .map(|w| col(&format!("B_{}", w.name())))
        .collect::<Result<_>>()?;
    for i in 0..table.n_rows() {
        ta.mu0.push([mu0[0][i], mu0[1][i], mu0[2][i], mu0[3][i]]);
        ta.b.push([b[0][i], b[1][i], b[2][i], b[3][i]]);
    }
    let mut decisions = Vec::new();
    let mut alerts = Vec::new();
    let config = monitor_file(
        estimates,
        model,
        |_, _| Ok(()),
        |d| {
            decisions.push(*d);
            Ok(())
        },
        |a| {
            alerts.push(a.clone());
            Ok(())
        },
    )?;
    let report = evaluate(&ta, &decisions, &alerts, config.window_s);
    if json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        println!(
            "accuracy outside transitions ({} s windows):",
            config.window_s
        );
        for (level, acc) in &report.accuracy {
            println!(
                "  {level:<9} {:>6.1} %  ({} decisions)",
                100.0 * acc,
                report.decisions[level]
            );
        }
        println!("transitions (t = leading wheelset enters):");
        for t in &report.transitions {
            let d = t
                .alert_delay_s
                .map_or("none".to_string(), |d| format!("{d:.2} s"));
            let raised = t.raised_delay_s.map_or(String::new(), |r| {
                format!(" (LOW_ADHESION active after {r:.2} s)")
            });
            println!(
                "  {:>7.2} s {:>8} → {:<8} alert delay {d}{raised}",
                t.t_s, t.from, t.to
            );
        }
        println!(
            "false LOW_ADHESION alerts: {} in {:.0} s ({:.2} per hour)",
            report.false_alerts, report.duration_s, report.false_alerts_per_hour
        );
    }
    Ok(())
}
