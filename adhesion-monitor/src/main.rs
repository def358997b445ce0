//! `adhesion-monitor`: low-adhesion alerts from force estimates, offline, and their evaluation.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use adhesion_monitor::alerts::Episodes;
use adhesion_monitor::evaluate::{TruthAdhesion, evaluate};
use adhesion_monitor::judgement::JudgementTally;
use adhesion_monitor::route_evaluation::{
    RouteEvaluation, RouteEvaluationConfig, RouteTruth, evaluate_route,
};
use adhesion_monitor::{Monitor, MonitorSettings, MonitorStep};
use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};
use pipeline_config::load_params;
use run_files::{EstimateReader, Table, create_output, open_input};
use vehicle_model::Wheelset;

mod alert_ids;
mod calibration_file;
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
        #[command(flatten)]
        route: RouteOpts,
        /// With `--route`: write every wheelset's judgement per 0.2 s window as CSV.
        #[arg(long, requires = "route")]
        judgements: Option<String>,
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
        #[command(flatten)]
        route: RouteOpts,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
}

/// The route of a run.
#[derive(clap::Args, Clone)]
struct RouteOpts {
    /// The route the estimates were made on (preset or file): judge each wheelset from its
    /// longitudinal and (where the sensor set observes it) lateral evidence, raise the alerts
    /// from those judgements, and print the seconds of each level per wheelset (the
    /// estimates must carry this route's checksum).
    #[arg(long)]
    route: Option<String>,
    /// The creep law of the adhesion levels [default: the route's own].
    #[arg(long, requires = "route")]
    creep_law: Option<String>,
    /// The motored axles' creepage offsets against the creep law, carried from the vehicle's
    /// earlier runs: read from this file at the start when it exists, written back at the end.
    #[arg(long, requires = "route")]
    calibration_state: Option<PathBuf>,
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
            pipeline_config::check_config_command(&config, None).map_err(anyhow::Error::msg)
        }
        Command::Offline {
            estimates,
            out,
            levels,
            route,
            judgements,
            model,
        } => {
            let route = RouteArgs::load(
                route.route.as_deref(),
                route.creep_law.as_deref(),
                route.calibration_state,
            )?;
            offline(
                &estimates,
                &out,
                levels.as_deref(),
                &model,
                route,
                judgements.as_deref(),
            )
        }
        Command::Evaluate {
            truth,
            estimates,
            model,
            route,
            json,
        } => {
            let route = RouteArgs::load(
                route.route.as_deref(),
                route.creep_law.as_deref(),
                route.calibration_state,
            )?;
            evaluate_cmd(&truth, &estimates, &model, route, json)
        }
    }
}

/// The route a file's estimates were made on, and the creep law of its levels.
pub(crate) struct RouteArgs {
    pub(crate) route: vehicle_model::Route,
    pub(crate) law: vehicle_model::CreepLaw,
    /// The calibration state file, if any.
    pub(crate) calibration_state: Option<PathBuf>,
}

impl RouteArgs {
    /// The route `route` names (preset or file) with the creep law `creep_law` names (default
    /// the route's own); none without a route.
    pub(crate) fn load(
        route: Option<&str>,
        creep_law: Option<&str>,
        calibration_state: Option<PathBuf>,
    ) -> Result<Option<Self>> {
        let Some(spec) = route else {
            return Ok(None);
        };
        let route = pipeline_config::load_route(spec)
            .map_err(|e| anyhow::anyhow!("{e}"))
            .context("--route")?;
        let law = match creep_law {
            Some(name) => vehicle_model::CreepLaw::from_name(name).context("--creep-law")?,
            None => route.creep_law(),
        };
        Ok(Some(RouteArgs {
            route,
            law,
            calibration_state,
        }))
    }
}

/// Run the monitor over an estimates file; calls back with what every estimate gave. On a
/// route, an estimate made with another route (its checksum) is an error naming its line.
fn monitor_file(
    path: &str,
    model: &ModelArgs,
    route: Option<&RouteArgs>,
    mut on_step: impl FnMut(&shm_types::ForceEstimate, &MonitorStep) -> Result<()>,
) -> Result<Monitor> {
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
    let settings = MonitorSettings::shipped();
    let mut monitor = match route {
        Some(r) => {
            let m = Monitor::on_route(&params, rate, settings, r.route.clone(), r.law);
            match &r.calibration_state {
                Some(path) => calibration_file::load(path)?.into_monitor(m),
                None => m,
            }
        }
        None => Monitor::new(&params, rate, settings),
    };
    let expected = monitor.route_checksum();
    let mut handle = |line: u64, e: &shm_types::ForceEstimate| -> Result<()> {
        if let Some(r) = route
            && e.route_checksum != expected
        {
            bail!(
                "{name}: line {line}: route_checksum {:#x} is not route `{}`'s {expected:#x}: the estimates were made with another route",
                e.route_checksum,
                r.route.id()
            );
        }
        let step = monitor.push_estimate(e);
        on_step(e, &step)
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
    if let Some(path) = route.and_then(|r| r.calibration_state.as_deref()) {
        calibration_file::save(path, &monitor)?;
    }
    let counts = monitor.counts();
    if counts.unassessable > 0 {
        let and_route = if route.is_some() {
            "; on the route each wheelset is judged from its longitudinal evidence alone"
        } else {
            ""
        };
        eprintln!(
            "adhesion-monitor: {name}: {} estimates come from a sensor set that measures no yaw relative to the track (inertial, onboard): their lateral creepage is not observed{and_route}",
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
    Ok(monitor)
}

/// An optional CSV output with its header line.
fn csv_output(path: Option<&str>, header: &str) -> Result<Option<Box<dyn Write>>> {
    let Some(p) = path else {
        return Ok(None);
    };
    let mut w = create_output(p).with_context(|| format!("{p}: cannot create"))?;
    writeln!(w, "{header}")?;
    Ok(Some(w))
}

fn offline(
    estimates: &str,
    out: &str,
    levels: Option<&str>,
    model: &ModelArgs,
    route: Option<RouteArgs>,
    judgements: Option<&str>,
) -> Result<()> {
    let mut alerts = create_output(out).with_context(|| format!("{out}: cannot create"))?;
    let mut level_out = csv_output(
        levels,
        "t,seq,position,level,confidence,p_dry,p_wet,p_low,p_very_low,samples,low_evidence",
    )?;
    let mut judgement_out = csv_output(
        judgements,
        "t,position,wheelset,level,reason,source,confidence,mu,mu_low,mu_high",
    )?;
    let mut tally = JudgementTally::default();
    let mut episodes = Episodes::default();
    let monitor = monitor_file(estimates, model, route.as_ref(), |_, step| {
        if let (Some(w), Some(d)) = (level_out.as_mut(), &step.decision) {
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
        if let Some(j) = &step.judgement {
            tally.record(j);
            if let Some(w) = judgement_out.as_mut() {
                for (wheelset, x) in Wheelset::ALL.iter().zip(&j.wheelsets) {
                    writeln!(
                        w,
                        "{},{},{},{},{},{},{},{},{},{}",
                        j.t,
                        j.position,
                        wheelset.name(),
                        x.level.name(),
                        x.reason.name(),
                        x.source.name(),
                        x.confidence,
                        x.mu,
                        x.mu_band.0,
                        x.mu_band.1
                    )?;
                }
            }
        }
        if let Some(a) = &step.alert {
            let mut a = a.clone();
            a.episode = episodes.of(a.kind, a.state, a.id);
            writeln!(alerts, "{}", serde_json::to_string(&a)?)?;
        }
        Ok(())
    })?;
    alerts.flush()?;
    if let Some(mut w) = level_out {
        w.flush()?;
    }
    if let Some(mut w) = judgement_out {
        w.flush()?;
    }
    if let Some(r) = &route {
        let c = monitor.counts();
        eprintln!(
            "adhesion-monitor: {estimates}: judged on route `{}` ({}), {} windows, {} wheelset-windows where the lateral and longitudinal evidence disagreed; seconds of each level per wheelset:",
            r.route.id(),
            r.law.name(),
            c.windows,
            c.conflicts
        );
        for l in tally.lines(monitor.judgement_window_s().unwrap_or(0.0)) {
            eprintln!("  {l}");
        }
        eprintln!(
            "adhesion-monitor: radius offsets learnt against the creep law while braking: {}",
            adhesion_monitor::law_calibration::describe(&monitor.law_offsets())
        );
    }
    Ok(())
}

fn evaluate_cmd(
    truth: &str,
    estimates: &str,
    model: &ModelArgs,
    route: Option<RouteArgs>,
    json: bool,
) -> Result<()> {
    let (r, name) = open_input(truth).with_context(|| format!("{truth}: cannot open"))?;
    let table = Table::read(r, &name)?;
    let col = |c: &str| {
        table
            .column(c)
            .with_context(|| format!("{name}: missing column `{c}`"))
    };
    let per_wheelset = |prefix: &str| -> Result<Vec<[f64; 4]>> {
        let cols: Vec<&[f64]> = Wheelset::ALL
            .iter()
            .map(|w| col(&format!("{prefix}_{}", w.name())))
            .collect::<Result<_>>()?;
        Ok((0..table.n_rows())
            .map(|i| [cols[0][i], cols[1][i], cols[2][i], cols[3][i]])
            .collect())
    };
    let adhesion = TruthAdhesion {
        t: col("t")?.to_vec(),
        mu0: per_wheelset("mu0")?,
        b: per_wheelset("B")?,
    };
    if let Some(route) = route {
        let rt = RouteTruth {
            adhesion,
            position: col("position")?.to_vec(),
            speed: col("speed")?.to_vec(),
            fx: per_wheelset("Fx")?,
        };
        let (mut judgements, mut alerts) = (Vec::new(), Vec::new());
        let monitor = monitor_file(estimates, model, Some(&route), |_, step| {
            judgements.extend(step.judgement);
            alerts.extend(step.alert.clone());
            Ok(())
        })?;
        let report = evaluate_route(
            &rt,
            &judgements,
            &alerts,
            monitor.judgement_window_s().unwrap_or(0.0),
            monitor.wheelset_x(),
            RouteEvaluationConfig::default(),
        );
        if json {
            println!("{}", serde_json::to_string(&report)?);
        } else {
            print_route_evaluation(&route, &report);
        }
        return Ok(());
    }
    let mut decisions = Vec::new();
    let mut alerts = Vec::new();
    let monitor = monitor_file(estimates, model, None, |_, step| {
        decisions.extend(step.decision);
        alerts.extend(step.alert.clone());
        Ok(())
    })?;
    let config = monitor.classifier_config();
    let report = evaluate(&adhesion, &decisions, &alerts, config.window_s);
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

fn print_route_evaluation(route: &RouteArgs, r: &RouteEvaluation) {
    let opt = |x: Option<f64>| x.map_or("—".to_string(), |d| format!("{d:.2} s"));
    println!(
        "route `{}` ({}): adhesion sections (the leading wheelset's entry and exit):",
        route.route.id(),
        route.law.name()
    );
    println!(
        "   start m    end m  level     reported          judged/on s  alert delay  from braking"
    );
    for s in &r.sections {
        let missed = if s.missed { "  MISSED" } else { "" };
        println!(
            "  {:>8.0} {:>8.0}  {:<9} {:<16} {:>6.1}/{:<6.1} {:>11}  {:>11}{missed}",
            s.start_m,
            s.end_m,
            s.level,
            s.reported,
            s.judged_s,
            s.on_s,
            opt(s.alert_delay_s),
            opt(s.alert_delay_braked_s)
        );
    }
    for (title, m) in [
        ("all running", &r.confusion),
        ("braked or traction time", &r.confusion_excited),
    ] {
        println!("confusion, wheelset-seconds ({title}): true → reported");
        for (truth, row) in m {
            let cells: Vec<String> = row.iter().map(|(k, v)| format!("{k} {v:.1}")).collect();
            println!("  {truth:<9} {}", cells.join(", "));
        }
    }
    for (level, share) in &r.right_excited {
        println!(
            "  {level}: {:.1} % of its braked or traction time reported as a level or pair holding it, {:.1} % as {level} itself",
            100.0 * share,
            100.0 * r.exact_excited.get(level).copied().unwrap_or(0.0)
        );
    }
    let why: Vec<String> = r
        .unknown_excited
        .iter()
        .map(|(k, v)| format!("{k} {v:.1} s"))
        .collect();
    println!(
        "  unknown in braked or traction time: {}",
        if why.is_empty() {
            "none".to_string()
        } else {
            why.join(", ")
        }
    );
    println!(
        "wrong (a level or pair not holding the truth): {:.1} wheelset-s; false LOW_ADHESION alerts: {} in {:.0} s ({:.2} per hour)",
        r.wrong_s, r.false_alerts, r.duration_s, r.false_alerts_per_hour
    );
}
