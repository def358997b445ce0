//! `estimator`: estimate lumped creep forces from sensor frames, score them, reproduce the
//! paper's Table 3, export the filter model.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};
use estimator::design::FilterDesign;
use estimator::score::{SETTLE_S, fit, join_by_seq};
use estimator::table3::{PAPER_TABLE3, RunFits, perturbed, simulate_and_estimate, table3};
use estimator::{EstimatorStage, SMOOTHING_LAG_FRAMES, StageSettings, Tuning, riccati};
use pipeline_config::{load_params, load_route};
use run_files::plot::{LinePlot, Series};
use run_files::{EstimateWriter, FrameReader, Table, create_output, open_input};
use shm_types::AxleHealth;
use vehicle_model::filter_model::state_names;
use vehicle_model::{AdhesionLevel, NoiseSigmas, Scenario, SensorSet, VehicleParams, Wheelset};

mod calibration_file;
mod run;

#[derive(Parser)]
#[command(
    name = "estimator",
    version,
    about = "Kalman–Bucy estimation of the lumped wheel–rail creep forces of each wheelset."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(clap::Args, Clone)]
struct FilterArgs {
    /// Filter tuning: `auto` (`default` for full-state frames, `inertial` for inertial ones),
    /// `paper` (eq 56), `default`, `inertial`, or a tuning TOML file.
    #[arg(long, default_value = "auto")]
    tuning: String,
    /// Vehicle parameters of the filter model: preset name or TOML file.
    #[arg(long, default_value = "ward2011")]
    params: String,
    /// The route the frames were taken on (preset or route TOML file): its curvature and
    /// cant under the frames' position enter the filter as known inputs. Without it, tangent
    /// track is assumed.
    #[arg(long)]
    route: Option<String>,
}

#[derive(Subcommand)]
enum Command {
    /// Run on shared memory: frames from train/<id>/frames, estimates to train/<id>/estimates.
    Run(run::RunArgs),
    /// Estimate every frame of a frames CSV file (or stdin) and write the estimates as CSV.
    Offline {
        /// Frames CSV (`-` for stdin).
        #[arg(long)]
        frames: String,
        /// Estimates CSV output (`-` for stdout).
        #[arg(long)]
        out: String,
        /// Bad rows: `stop` at the first (exit 1), or `skip` them, each reported and counted.
        #[arg(long, default_value = "stop")]
        on_bad_row: String,
        /// Also smooth every estimate over this many frames (fixed-lag smoother; 0: none).
        /// Each row then carries the smoothed estimate of the frame this many rows earlier.
        #[arg(long, default_value_t = SMOOTHING_LAG_FRAMES as u16, value_parser = clap::value_parser!(u16).range(0..=200))]
        smoothing_lag: u16,
        /// The axles' radius calibration carried from the vehicle's earlier runs: read from
        /// this file at the start when it exists, written back at the end (onboard frames).
        #[arg(long)]
        calibration_state: Option<PathBuf>,
        #[command(flatten)]
        filter: FilterArgs,
    },
    /// R² (eq 57, after the first 2 s) and rms error of every F and M against a truth file.
    Score {
        /// Estimates CSV (from `estimator offline`).
        #[arg(long)]
        estimates: String,
        /// Truth CSV (from `sensor-gateway simulate --truth`).
        #[arg(long)]
        truth: String,
        /// Print one JSON object keyed by column name (with `--route`: by section, then
        /// column).
        #[arg(long)]
        json: bool,
        /// Score by section of this route (preset or file): each tangent, transition and curve
        /// apart with its own means removed, and pooled by kind; only frames above 5 m/s.
        #[arg(long)]
        route: Option<String>,
    },
    /// Reproduce the paper's Table 3: simulate the four adhesion levels, estimate, score.
    Table3 {
        /// Duration of each run (s).
        #[arg(long, default_value_t = 30.0)]
        duration: f64,
        /// Seed of noise and track.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Sensor set: full-state or inertial.
        #[arg(long, default_value = "full-state")]
        sensors: String,
        /// Multiply every mass and stiffness of the filter's model by this factor (robustness).
        #[arg(long, default_value_t = 1.0)]
        mismatch: f64,
        /// Print JSON: level → column → R².
        #[arg(long)]
        json: bool,
        /// Plot estimated against modelled F_FR over 5 s of the dry run (Fig 4) as SVG.
        #[arg(long)]
        plot: Option<PathBuf>,
        /// Plot the `switching` scenario's F_FR, estimated and modelled (Fig 5) as SVG.
        #[arg(long)]
        plot_switching: Option<PathBuf>,
        #[command(flatten)]
        filter: FilterArgs,
    },
    /// Write the filter model as JSON: A, C, Q, R (continuous), Phi, Qd, H, Rd, dt and the
    /// steady-state prior covariance, unscaled SI, eq 55 order.
    ExportModel {
        /// Sensor set: full-state or inertial.
        #[arg(long, default_value = "full-state")]
        sensors: String,
        /// Frame rate (Hz).
        #[arg(long, default_value_t = 1000.0)]
        rate: f64,
        /// JSON output (`-` for stdout).
        #[arg(long)]
        out: String,
        #[command(flatten)]
        filter: FilterArgs,
    },
    /// Observability of the filter model for a sensor set: rank in scaled units, the
    /// unobservable directions named by their states, and the steady-state σ of every F and M.
    Observability {
        /// Sensor set: full-state or inertial.
        #[arg(long, default_value = "full-state")]
        sensors: String,
        /// Use only the channels listed in this file (names separated by commas, spaces or
        /// lines, e.g. `ay_BF yawrate_BF ay_V`), a subset of the sensor set's channels.
        #[arg(long)]
        channels: Option<String>,
        /// Print JSON.
        #[arg(long)]
        json: bool,
        #[command(flatten)]
        filter: FilterArgs,
    },
    /// Check an installation config (`deploy/creepforce.toml`): print every problem with its
    /// key and line, and the files it names, the directories it writes to and the cores it pins
    /// to on this machine. Exit status 1 when there is an error.
    CheckConfig {
        /// The config file.
        #[arg(long)]
        config: PathBuf,
    },
    /// Print a built-in tuning as TOML, to copy and edit.
    Tuning {
        /// `paper` or `default`.
        #[arg(long, default_value = "default")]
        preset: String,
    },
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("estimator: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Run(a) => run::run(a),
        Command::CheckConfig { config } => check_config(&config),
        Command::Offline {
            frames,
            out,
            on_bad_row,
            smoothing_lag,
            calibration_state,
            filter,
        } => offline(
            &frames,
            &out,
            &on_bad_row,
            smoothing_lag,
            calibration_state.as_deref(),
            &filter,
        ),
        Command::Score {
            estimates,
            truth,
            json,
            route,
        } => match route {
            None => score(&estimates, &truth, json),
            Some(spec) => score_by_section(
                &estimates,
                &truth,
                &load_route(&spec).context("--route")?,
                json,
            ),
        },
        Command::Table3 {
            duration,
            seed,
            sensors,
            mismatch,
            json,
            plot,
            plot_switching,
            filter,
        } => table3_cmd(
            duration,
            seed,
            &sensors,
            mismatch,
            json,
            plot,
            plot_switching,
            &filter,
        ),
        Command::ExportModel {
            sensors,
            rate,
            out,
            filter,
        } => export_model(&sensors, rate, &out, &filter),
        Command::Observability {
            sensors,
            channels,
            json,
            filter,
        } => observability(&sensors, channels.as_deref(), json, &filter),
        Command::Tuning { preset } => {
            let t = Tuning::preset(&preset).with_context(|| {
                format!("--preset: unknown tuning `{preset}` (known: paper, default)")
            })?;
            print!("{}", t.to_toml());
            Ok(())
        }
    }
}

fn check_config(path: &std::path::Path) -> Result<()> {
    let tuning = |spec: &str| Tuning::load(spec).map(|_| ());
    pipeline_config::check_config_command(path, Some(&tuning)).map_err(anyhow::Error::msg)
}

fn load_tuning_for(spec: &str, sensors: SensorSet) -> Result<Tuning> {
    if spec == "auto" {
        return Ok(Tuning::for_sensors(sensors));
    }
    load_tuning(spec)
}

fn load_tuning(spec: &str) -> Result<Tuning> {
    Tuning::load(spec).map_err(|e| anyhow::anyhow!("--tuning: {e}"))
}

fn sensor_set(name: &str) -> Result<SensorSet> {
    SensorSet::from_name(name).context("--sensors")
}

/// The next frame; under `skip`, bad rows are reported, counted and passed over.
fn next_good<R: std::io::BufRead>(
    reader: &mut FrameReader<R>,
    skip: bool,
    skipped: &mut u64,
) -> Result<Option<run_files::FrameRecord>> {
    loop {
        match reader.next_frame() {
            None => return Ok(None),
            Some(Ok(r)) => return Ok(Some(r)),
            Some(Err(e)) if skip && !e.is_fatal() => {
                *skipped += 1;
                eprintln!("estimator: skipped: {e}");
            }
            Some(Err(e)) => return Err(e.into()),
        }
    }
}

fn offline(
    frames: &str,
    out: &str,
    on_bad_row: &str,
    smoothing_lag: u16,
    calibration_state: Option<&std::path::Path>,
    args: &FilterArgs,
) -> Result<()> {
    let skip = match on_bad_row {
        "stop" => false,
        "skip" => true,
        other => bail!("--on-bad-row: `{other}` is neither stop nor skip"),
    };
    let params = load_params(&args.params)?;
    let (input, name) = open_input(frames).with_context(|| format!("{frames}: cannot open"))?;
    let mut reader = FrameReader::new(input, &name)?;
    if let Some(report) = reader.missing_report() {
        eprintln!("estimator: {report}");
    }
    let sensors = reader.sensors();
    let tuning = load_tuning_for(&args.tuning, sensors)?;
    let mut skipped = 0u64;
    // The frame period comes from the first two frames.
    let Some(first) = next_good(&mut reader, skip, &mut skipped)? else {
        bail!("{name}: no frames after the header");
    };
    let second = next_good(&mut reader, skip, &mut skipped)?;
    let dt = match &second {
        Some(s) => (s.frame.t - first.frame.t) / (s.frame.seq - first.frame.seq) as f64,
        None => 1e-3,
    };
    if !(dt.is_finite() && dt > 0.0 && dt < 1.0) {
        bail!("{name}: cannot infer the frame period from the first two frames (dt = {dt} s)");
    }
    let route = args
        .route
        .as_deref()
        .map(|spec| load_route(spec).context("--route"))
        .transpose()?;
    let params_r0 = params.geometry.rolling_radius;
    let mut stage = EstimatorStage::new(StageSettings {
        params,
        tuning: Some(tuning),
        frame_period_s: (dt * 1e9).round() / 1e9,
        smoothing_lag: usize::from(smoothing_lag),
        route,
    });
    if let Some(path) = calibration_state {
        stage = stage.with_carried_radii(&calibration_file::load(path)?);
    }
    let w = create_output(out).with_context(|| format!("{out}: cannot create"))?;
    let mut w = EstimateWriter::new(w).context("writing estimates")?;
    let mut emit = |f: &vehicle_model::sensors::Frame| -> Result<()> {
        let e = stage
            .estimate(f, sensors)
            .context("the smoother of this filter")?;
        w.write(&e).context("writing estimates")
    };
    emit(&first.frame)?;
    if let Some(s) = second {
        emit(&s.frame)?;
        while let Some(rec) = next_good(&mut reader, skip, &mut skipped)? {
            emit(&rec.frame)?;
        }
    }
    w.finish().context("writing estimates")?;
    if skip {
        eprintln!(
            "estimator: skipped {skipped} bad row{}",
            if skipped == 1 { "" } else { "s" }
        );
    }
    if let Some(c) = stage.calibration() {
        eprintln!("estimator: {}", calibration_summary(c, params_r0));
    }
    if let Some(path) = calibration_state {
        calibration_file::save(path, &stage)?;
    }
    if let Some(l) = stage.longitudinal() {
        eprintln!("estimator: {}", longitudinal_summary(l));
    }
    if stage.off_route_frames() > 0 {
        eprintln!(
            "estimator: {} frames had no position on the route (flagged off_route, estimated as on tangent track)",
            stage.off_route_frames()
        );
    }
    if stage.off_gain_frames() > 0 {
        eprintln!(
            "estimator: {} frames' corrections were off the smoother's steady gain (passed on unsmoothed)",
            stage.off_gain_frames()
        );
    }
    Ok(())
}

/// The longitudinal estimation's fitted torque gains, resistance and radar scale at the end
/// of a run, and its sensor faults.
fn longitudinal_summary(l: &estimator::longitudinal::LongitudinalEstimator) -> String {
    let gains: Vec<String> = Wheelset::ALL
        .iter()
        .map(|&w| {
            let g = l.torque_gain(w);
            format!("{} {:.4} (σ {:.4})", w.name(), g.value, g.sd)
        })
        .collect();
    let r = l.resistance_scale();
    let radar = l.speed_scale().map_or(
        "not yet (fewer than two position fixes 100 m apart)".to_string(),
        |s| format!("{:.5} (σ {:.1e}, {} fixes)", s.scale, s.sd, s.fixes),
    );
    format!(
        "longitudinal: torque gain, true over read: {}; running resistance over Davis's {:.3} (σ {:.3}), from {} blocks; radar over true speed {radar}; {} axle-frames with a failed tachometer, {} without a torque reading",
        gains.join("; "),
        r.value,
        r.sd,
        l.fitted_blocks(),
        l.failed_tachometer_frames(),
        l.missing_torque_frames()
    )
}

/// The radius calibration at the end of a run, one axle after the other.
fn calibration_summary(c: &estimator::calibration::RadiusCalibration, r0: f64) -> String {
    let axles: Vec<String> = Wheelset::ALL
        .iter()
        .map(|&w| match c.ratio(w) {
            Some(q) => format!(
                "{} {:.6} (σ {:.1e}, {})",
                w.name(),
                q.radius / r0,
                q.sd / q.radius,
                if q.carried {
                    "carried".to_string()
                } else {
                    format!(
                        "{} frames{}",
                        q.frames,
                        if q.steady { ", steady" } else { "" }
                    )
                }
            ),
            None => format!("{} not calibrated (never rolled free)", w.name()),
        })
        .collect();
    format!("radius calibration, r_w (1 + k) / r0: {}", axles.join("; "))
}

fn read_table(path: &str) -> Result<Table> {
    let (r, name) = open_input(path).with_context(|| format!("{path}: cannot open"))?;
    Ok(Table::read(r, &name)?)
}

/// A column of a table, or an error naming the file.
fn need(t: &Table, file: &str, c: &str) -> Result<Vec<f64>> {
    Ok(t.column(c)
        .with_context(|| format!("{file}: missing column `{c}`"))?
        .to_vec())
}

/// An estimates table and a truth table, their rows paired by seq after the settling time.
struct Paired {
    est: Table,
    tru: Table,
    /// (estimate row, truth row).
    pairs: Vec<(usize, usize)>,
}

fn paired(estimates: &str, truth: &str) -> Result<Paired> {
    let est = read_table(estimates)?;
    let tru = read_table(truth)?;
    let pairs = join_by_seq(
        &need(&est, estimates, "seq")?,
        &need(&tru, truth, "seq")?,
        &need(&tru, truth, "t")?,
        SETTLE_S,
    );
    Ok(Paired { est, tru, pairs })
}

fn score(estimates: &str, truth: &str, json: bool) -> Result<()> {
    let Paired { est, tru, pairs } = paired(estimates, truth)?;
    if pairs.len() < 10 {
        bail!(
            "only {} frames in common after {SETTLE_S} s: are these files from the same run?",
            pairs.len()
        );
    }
    let mut obj = serde_json::Map::new();
    let mut rows = Vec::new();
    for p in ["F", "M"] {
        for w in Wheelset::ALL {
            let c = format!("{p}_{}", w.name());
            let e = need(&est, estimates, &c)?;
            let t = need(&tru, truth, &c)?;
            let ev: Vec<f64> = pairs.iter().map(|&(i, _)| e[i]).collect();
            let tv: Vec<f64> = pairs.iter().map(|&(_, j)| t[j]).collect();
            let f = fit(&ev, &tv);
            obj.insert(
                c.clone(),
                serde_json::json!({ "r2": f.r2, "rms_error": f.rms_error, "n": f.n }),
            );
            rows.push((c, f));
        }
    }
    if json {
        println!("{}", serde_json::Value::Object(obj));
    } else {
        println!(
            "{:<6} {:>8} {:>12}  (eq 57, {} frames after {SETTLE_S} s)",
            "column",
            "R²",
            "rms error",
            pairs.len()
        );
        for (c, f) in rows {
            let unit = if c.starts_with('F') { "N" } else { "N m" };
            println!("{c:<6} {:>8.4} {:>10.1} {unit}", f.r2, f.rms_error);
        }
    }
    Ok(())
}

/// Frames below this speed (m/s) are not scored by section: nobody judges adhesion there.
const SECTION_SCORE_MIN_SPEED: f64 = 5.0;

fn score_by_section(
    estimates: &str,
    truth: &str,
    route: &vehicle_model::Route,
    json: bool,
) -> Result<()> {
    use estimator::score::FitSums;
    let Paired { est, tru, pairs } = paired(estimates, truth)?;
    let position = need(&tru, truth, "position")?;
    let speed = need(&tru, truth, "speed")?;
    let sections = route.sections();
    // Members of each section: pair indices whose truth position lies in it, at speed.
    let mut members = vec![Vec::new(); sections.len()];
    for (k, &(_, j)) in pairs.iter().enumerate() {
        if speed[j] < SECTION_SCORE_MIN_SPEED {
            continue;
        }
        if let Some(i) = sections
            .iter()
            .position(|s| (s.from_m..s.to_m).contains(&position[j]))
        {
            members[i].push(k);
        }
    }
    let columns: Vec<String> = ["F", "M"]
        .iter()
        .flat_map(|p| Wheelset::ALL.map(|w| format!("{p}_{}", w.name())))
        .collect();
    let mut values = Vec::new();
    for c in &columns {
        let e = need(&est, estimates, c)?;
        let t = need(&tru, truth, c)?;
        let ev: Vec<f64> = pairs.iter().map(|&(i, _)| e[i]).collect();
        let tv: Vec<f64> = pairs.iter().map(|&(_, j)| t[j]).collect();
        values.push((ev, tv));
    }
    let mean =
        |v: &[f64], m: &[usize]| m.iter().map(|&i| v[i]).sum::<f64>() / m.len().max(1) as f64;
    let mut by_section = serde_json::Map::new();
    let mut by_kind: std::collections::BTreeMap<String, Vec<FitSums>> = Default::default();
    let mut table = Vec::new();
    for (section, m) in sections.iter().zip(&members) {
        if m.len() < 10 {
            continue;
        }
        let mut obj = serde_json::Map::new();
        let mut fits = Vec::new();
        let kind = section.name().split('-').nth(1).unwrap_or("").to_string() + "s";
        let pooled = by_kind
            .entry(kind)
            .or_insert_with(|| vec![FitSums::default(); columns.len()]);
        for (k, (c, (ev, tv))) in columns.iter().zip(&values).enumerate() {
            let sums = FitSums::of(ev, tv, m);
            pooled[k] = pooled[k].pooled(sums);
            let f = sums.fit();
            obj.insert(
                c.clone(),
                serde_json::json!({
                    "r2": f.r2, "rms_error": f.rms_error, "n": f.n,
                    "mean_truth": mean(tv, m), "mean_estimate": mean(ev, m),
                }),
            );
            fits.push((f, mean(tv, m), mean(ev, m)));
        }
        by_section.insert(section.name(), serde_json::Value::Object(obj));
        table.push((section.name(), section.from_m, section.to_m, fits));
    }
    let mut kinds = serde_json::Map::new();
    for (kind, sums) in &by_kind {
        let obj: serde_json::Map<String, serde_json::Value> = columns
            .iter()
            .zip(sums)
            .map(|(c, s)| {
                let f = s.fit();
                (
                    c.clone(),
                    serde_json::json!({ "r2": f.r2, "rms_error": f.rms_error, "n": f.n }),
                )
            })
            .collect();
        kinds.insert(kind.clone(), serde_json::Value::Object(obj));
    }
    let longitudinal = score_longitudinal(&est, &tru, truth, &pairs)?;
    // Tγ's mean per section, truth / estimate (J/m), where estimated: a wear index is read
    // as an average over the track, not frame by frame.
    let mut wear = Vec::new();
    for w in Wheelset::ALL {
        let c = format!("tgamma_{}", w.name());
        let (Some(e), Some(t)) = (est.column(&c), tru.column(&c)) else {
            continue;
        };
        let means: Vec<(String, f64, f64, usize)> = sections
            .iter()
            .zip(&members)
            .map(|(section, m)| {
                let (mut n, mut st, mut se) = (0usize, 0.0, 0.0);
                for &k in m {
                    let (i, j) = pairs[k];
                    if e[i].is_finite() {
                        n += 1;
                        st += t[j];
                        se += e[i];
                    }
                }
                let d = n.max(1) as f64;
                (section.name(), st / d, se / d, n)
            })
            .collect();
        if means.iter().any(|m| m.3 > 0) {
            wear.push((c, means));
        }
    }
    if json {
        let mut obj = serde_json::Map::new();
        for (c, means) in &wear {
            let per: serde_json::Map<String, serde_json::Value> = means
                .iter()
                .filter(|m| m.3 > 0)
                .map(|(name, t, e, n)| {
                    (
                        name.clone(),
                        serde_json::json!({ "mean_truth": t, "mean_estimate": e, "n": n }),
                    )
                })
                .collect();
            obj.insert(format!("{c}_by_section"), serde_json::Value::Object(per));
        }
        for (c, f) in &longitudinal {
            obj.insert(
                c.clone(),
                serde_json::json!({ "r2": f.r2, "rms_error": f.rms_error, "n": f.n }),
            );
        }
        println!(
            "{}",
            serde_json::json!({
                "route": route.id(), "sections": by_section, "kinds": kinds,
                "longitudinal": obj,
            })
        );
        return Ok(());
    }
    println!(
        "route `{}`: R² (eq 57) by section, each section's means removed; frames after {SETTLE_S} s above {SECTION_SCORE_MIN_SPEED} m/s",
        route.id()
    );
    print!("{:<22} {:>13} {:>6}", "section", "positions m", "frames");
    for c in &columns {
        print!(" {c:>7}");
    }
    println!();
    for (name, from, to, fits) in &table {
        print!(
            "{name:<22} {:>13} {:>6}",
            format!("{from:.0}-{to:.0}"),
            fits[0].0.n
        );
        for (f, _, _) in fits {
            print!(" {:>7.3}", f.r2);
        }
        println!();
    }
    for (kind, sums) in &by_kind {
        print!(
            "{:<22} {:>13} {:>6}",
            format!("all {kind}"),
            "",
            sums[0].fit().n
        );
        for s in sums {
            print!(" {:>7.3}", s.fit().r2);
        }
        println!();
    }
    if longitudinal.iter().all(|(_, f)| f.n == 0) {
        println!("longitudinal: not estimated (no Fx_* / xi_x_mean_* values in {estimates})");
    } else {
        println!(
            "longitudinal, while braking or in traction (|torque| > {LOADED_TORQUE} N m) above {SECTION_SCORE_MIN_SPEED} m/s (Tγ: all frames above it), where estimated:"
        );
        for (c, f) in &longitudinal {
            if f.n == 0 {
                println!(
                    "{c:<14} not estimated ({})",
                    if c.starts_with("Fx") {
                        "no torque reading"
                    } else if c.starts_with("xi") {
                        "the axle never calibrated"
                    } else {
                        "the set does not observe both creepages, or the axle is not calibrated"
                    }
                );
            } else {
                println!(
                    "{c:<14} R² {:>7.4}  rms error {:>9.3e}  {:>7} frames",
                    f.r2, f.rms_error, f.n
                );
            }
        }
    }
    if !wear.is_empty() {
        println!("mean Tγ per section where estimated, truth / estimate (J/m):");
        for (k, section) in sections.iter().enumerate() {
            print!("{:<22}", section.name());
            for (c, means) in &wear {
                let (_, t, e, n) = &means[k];
                if *n > 0 {
                    print!(" {c} {t:>6.2}/{e:<6.2}");
                }
            }
            println!();
        }
    }
    println!("mean force and moment in each curve, truth / estimate (N, N m):");
    for (name, _, _, fits) in table.iter().filter(|t| t.0.contains("curve")) {
        print!("{name:<22}");
        for (_, t, e) in fits {
            print!(" {t:>6.0}/{e:<6.0}");
        }
        println!();
    }
    Ok(())
}

/// |Applied torque| (N m) above which an axle counts as braking or in traction.
const LOADED_TORQUE: f64 = 100.0;

/// F_x and ξ̄_x per axle while it brakes or drives above 5 m/s, and Tγ above 5 m/s, over the
/// frames where the estimate is a number (ξ̄_x: once calibrated); empty fits when the files
/// lack the columns.
fn score_longitudinal(
    est: &Table,
    tru: &Table,
    truth: &str,
    pairs: &[(usize, usize)],
) -> Result<Vec<(String, estimator::score::Fit)>> {
    let speed = need(tru, truth, "speed")?;
    // Column `c`'s fit over the paired frames above 5 m/s where the estimate is a number and
    // `keep` holds for the truth row.
    let fit_column =
        |c: &str, keep: &dyn Fn(usize, usize) -> bool| -> Result<estimator::score::Fit> {
            let t = need(tru, truth, c)?;
            let (ev, tv): (Vec<f64>, Vec<f64>) = match est.column(c) {
                None => (Vec::new(), Vec::new()),
                Some(e) => pairs
                    .iter()
                    .filter(|&&(i, j)| {
                        e[i].is_finite() && speed[j] >= SECTION_SCORE_MIN_SPEED && keep(i, j)
                    })
                    .map(|&(i, j)| (e[i], t[j]))
                    .unzip(),
            };
            Ok(fit(&ev, &tv))
        };
    let mut out = Vec::new();
    for w in Wheelset::ALL {
        let torque = need(tru, truth, &format!("torque_{}", w.name()))?;
        let loaded = |_: usize, j: usize| torque[j].abs() > LOADED_TORQUE;
        let c = format!("Fx_{}", w.name());
        out.push((c.clone(), fit_column(&c, &loaded)?));
        // ξ̄_x once calibrated: before, it is at the nominal radius.
        let health = est.column(&format!("axle_health_{}", w.name()));
        let calibrated = |i: usize, j: usize| {
            loaded(i, j)
                && health.is_none_or(|h| {
                    !AxleHealth::from_bits_truncate(h[i] as u8).contains(AxleHealth::NOT_CALIBRATED)
                })
        };
        let c = format!("xi_x_mean_{}", w.name());
        out.push((c.clone(), fit_column(&c, &calibrated)?));
    }
    // Tγ wherever the axle runs above 5 m/s: the curves make most of it, braking or not.
    for w in Wheelset::ALL {
        let c = format!("tgamma_{}", w.name());
        out.push((c.clone(), fit_column(&c, &|_, _| true)?));
    }
    Ok(out)
}

#[allow(clippy::too_many_arguments)]
fn table3_cmd(
    duration: f64,
    seed: u64,
    sensors: &str,
    mismatch: f64,
    json: bool,
    plot: Option<PathBuf>,
    plot_switching: Option<PathBuf>,
    args: &FilterArgs,
) -> Result<()> {
    if !(duration.is_finite() && duration > SETTLE_S + 1.0) {
        bail!("--duration: must exceed {} s", SETTLE_S + 1.0);
    }
    if !(mismatch.is_finite() && mismatch > 0.5 && mismatch < 2.0) {
        bail!("--mismatch: must be in (0.5, 2), got {mismatch}");
    }
    let params = load_params(&args.params)?;
    let filter_params = perturbed(&params, mismatch);
    let set = sensor_set(sensors)?;
    let tuning = load_tuning_for(&args.tuning, set)?;
    let results = table3(&params, &filter_params, &tuning, set, duration, seed)?;
    if json {
        let mut obj = serde_json::Map::new();
        for (level, fits) in &results {
            let mut cols = serde_json::Map::new();
            for w in Wheelset::ALL {
                cols.insert(format!("F_{}", w.name()), fits.force[w.index()].r2.into());
            }
            for w in Wheelset::ALL {
                cols.insert(format!("M_{}", w.name()), fits.moment[w.index()].r2.into());
            }
            obj.insert(level.name().into(), serde_json::Value::Object(cols));
        }
        println!("{}", serde_json::Value::Object(obj));
    } else {
        print_table3(&results, &tuning, set, duration, seed, mismatch);
    }
    if let Some(path) = plot {
        let mut s = Scenario::constant(AdhesionLevel::Dry);
        s.seed = seed;
        s.sensors.set = set;
        let run = simulate_and_estimate(&params, &filter_params, &s, 7.0, &tuning)?;
        let window = |f: &dyn Fn(usize) -> f64| -> Vec<(f64, f64)> {
            (0..run.samples.len())
                .filter(|&i| run.samples[i].t >= 2.0)
                .map(|i| (run.samples[i].t, f(i) / 1e3))
                .collect()
        };
        LinePlot {
            title: format!(
                "F_FR, dry, 20 m/s: modelled and estimated ({} tuning) — Fig 4",
                tuning.name
            ),
            x_label: "time (s)".into(),
            y_label: "F_FR (kN)".into(),
            series: vec![
                Series {
                    label: "modelled".into(),
                    points: window(&|i| run.samples[i].truth.force[1]),
                    light: false,
                },
                Series {
                    label: "estimated".into(),
                    points: window(&|i| run.estimates[i].force[1]),
                    light: true,
                },
            ],
        }
        .write_svg(&path)
        .map_err(anyhow::Error::msg)?;
    }
    if let Some(path) = plot_switching {
        let mut s = Scenario::switching();
        s.seed = seed;
        s.sensors.set = set;
        let run = simulate_and_estimate(&params, &filter_params, &s, s.duration, &tuning)?;
        let pts = |f: &dyn Fn(usize) -> f64| -> Vec<(f64, f64)> {
            (0..run.samples.len())
                .step_by(5)
                .map(|i| (run.samples[i].t, f(i) / 1e3))
                .collect()
        };
        LinePlot {
            title:
                "Switching adhesion dry → low → wet → very low: F_FR modelled and estimated — Fig 5"
                    .into(),
            x_label: "time (s)".into(),
            y_label: "F_FR (kN)".into(),
            series: vec![
                Series {
                    label: "modelled".into(),
                    points: pts(&|i| run.samples[i].truth.force[1]),
                    light: false,
                },
                Series {
                    label: "estimated".into(),
                    points: pts(&|i| run.estimates[i].force[1]),
                    light: true,
                },
            ],
        }
        .write_svg(&path)
        .map_err(anyhow::Error::msg)?;
    }
    Ok(())
}

fn print_table3(
    results: &[(AdhesionLevel, RunFits)],
    tuning: &Tuning,
    set: SensorSet,
    duration: f64,
    seed: u64,
    mismatch: f64,
) {
    println!(
        "R² (%) of the lumped forces and moments, eq 57 after {SETTLE_S} s; {duration} s runs, seed {seed}, {} sensors, `{}` tuning{}",
        set.name(),
        tuning.name,
        if mismatch != 1.0 {
            format!(", filter masses and stiffnesses ×{mismatch}")
        } else {
            String::new()
        }
    );
    print!("{:<6}", "");
    for (level, _) in results {
        print!(" {:>9} {:>7}", level.name(), "paper");
    }
    println!();
    for w in Wheelset::ALL {
        print!("{:<6}", format!("F_{}", w.name()));
        for (k, (_, fits)) in results.iter().enumerate() {
            print!(
                " {:>9.2} {:>7.2}",
                100.0 * fits.force[w.index()].r2,
                PAPER_TABLE3[w.index()][k]
            );
        }
        println!();
    }
    for w in Wheelset::ALL {
        print!("{:<6}", format!("M_{}", w.name()));
        for (_, fits) in results {
            print!(" {:>9.2} {:>7}", 100.0 * fits.moment[w.index()].r2, "–");
        }
        println!();
    }
}

fn export_model(sensors: &str, rate: f64, out: &str, args: &FilterArgs) -> Result<()> {
    if !(rate.is_finite() && rate > 0.0) {
        bail!("--rate: must be > 0 Hz");
    }
    let params: VehicleParams = load_params(&args.params)?;
    let set = sensor_set(sensors)?;
    let tuning = load_tuning_for(&args.tuning, set)?;
    let dt = 1.0 / rate;
    let d = FilterDesign::new(&params, &tuning, set, &NoiseSigmas::default(), dt);
    let p_steady = riccati::steady_state_prior(&d.phi, &d.qd, &d.h)
        .context("steady-state Riccati solution")?;
    let rows = |m: &nalgebra::DMatrix<f64>| -> Vec<Vec<f64>> {
        (0..m.nrows())
            .map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect())
            .collect()
    };
    let rd = d.rd_si();
    let json = serde_json::json!({
        "description": "Filter model, unscaled SI, state order eq 55. x' = A x + w (E[ww'] = Q dt-continuous), y = C x + v (continuous R = Rd*dt); discrete: x_k+1 = Phi x_k + w_k (Qd), y_k = H x_k + v_k (Rd). P_prior_steady solves the DARE of (Phi, H, Qd, Rd).",
        "tuning": tuning.name,
        "sensors": set.name(),
        "states": state_names(),
        "channels": set.channel_names(),
        "dt": dt,
        "A": rows(&d.a),
        "C": rows(&d.c),
        "Q": d.q.iter().copied().collect::<Vec<_>>(),
        "R": rd.iter().map(|v| v * dt).collect::<Vec<_>>(),
        "Phi": rows(&d.phi_si()),
        "Qd": rows(&d.covariance_to_si(&d.qd)),
        "H": rows(&d.c),
        "Rd": rd.iter().copied().collect::<Vec<_>>(),
        "P_prior_steady": rows(&d.covariance_to_si(&p_steady)),
    });
    let mut w = create_output(out).with_context(|| format!("{out}: cannot create"))?;
    serde_json::to_writer(&mut w, &json)?;
    writeln!(w)?;
    w.flush()?;
    Ok(())
}

fn observability(
    sensors: &str,
    channels: Option<&str>,
    json: bool,
    args: &FilterArgs,
) -> Result<()> {
    let params = load_params(&args.params)?;
    let set = sensor_set(sensors)?;
    let tuning = load_tuning_for(&args.tuning, set)?;
    let d = FilterDesign::new(&params, &tuning, set, &NoiseSigmas::default(), 1e-3);
    let names = set.channel_names();
    let mut rows: Vec<usize> = match channels {
        None => (0..d.n_channels).collect(),
        Some(path) => {
            let text =
                std::fs::read_to_string(path).with_context(|| format!("{path}: cannot read"))?;
            let mut rows = Vec::new();
            for (lineno, line) in text.lines().enumerate() {
                for (col, name) in line
                    .split(|c: char| c == ',' || c.is_whitespace())
                    .filter(|s| !s.is_empty())
                    .enumerate()
                {
                    let Some(i) = names.iter().position(|n| n == name) else {
                        bail!(
                            "{path}:{}: channel {} `{name}` is not a {} channel (known: {})",
                            lineno + 1,
                            col + 1,
                            set.name(),
                            names.join(" ")
                        );
                    };
                    rows.push(i);
                }
            }
            rows.sort_unstable();
            rows.dedup();
            rows
        }
    };
    // The anchor pseudo-measurements of the tuning always apply.
    rows.extend(d.n_channels..d.rows.len());
    let r = estimator::observability::analyse(&d, &rows, 0.5, 1e-13);
    let sd_names: Vec<String> = ["F", "M"]
        .iter()
        .flat_map(|p| Wheelset::ALL.map(|w| format!("{p}_{}", w.name())))
        .collect();
    if json {
        let dirs: Vec<_> = r
            .unobservable
            .iter()
            .map(|u| serde_json::json!({ "relative_information": u.relative_information, "states": u.states.iter().map(|(n, c)| serde_json::json!({"state": n, "component": c})).collect::<Vec<_>>() }))
            .collect();
        let sd = r.steady_sd.map(|s| {
            sd_names
                .iter()
                .zip(s)
                .map(|(n, v)| (n.clone(), serde_json::json!(v)))
                .collect::<serde_json::Map<_, _>>()
        });
        println!(
            "{}",
            serde_json::json!({ "sensors": set.name(), "tuning": tuning.name, "channels": rows.iter().filter(|&&i| i < d.n_channels).map(|&i| names[i].clone()).collect::<Vec<_>>(), "rank": r.rank, "states": r.n, "unobservable": dirs, "steady_sd": sd })
        );
        return Ok(());
    }
    println!(
        "{} sensors ({} channels{}), `{}` tuning: observability rank {} of {} (scaled units, Gramian over {} s, tolerance {:e})",
        set.name(),
        rows.iter().filter(|&&i| i < d.n_channels).count(),
        if d.rows.len() > d.n_channels {
            format!(
                " + {} anchor pseudo-measurements",
                d.rows.len() - d.n_channels
            )
        } else {
            String::new()
        },
        tuning.name,
        r.rank,
        r.n,
        r.horizon_s,
        r.tolerance
    );
    for (k, u) in r.unobservable.iter().enumerate() {
        let desc: Vec<String> = u
            .states
            .iter()
            .map(|(n, c)| format!("{c:+.2}·{n}"))
            .collect();
        println!("  unobservable {}: {}", k + 1, desc.join(" "));
    }
    match r.steady_sd {
        Some(sd) => {
            println!("  steady-state σ:");
            for (n, v) in sd_names.iter().zip(sd) {
                println!(
                    "    {n:<5} {v:>8.1} {}",
                    if n.starts_with('F') { "N" } else { "N m" }
                );
            }
        }
        None => println!(
            "  no steady state: the Riccati equation has no stabilising solution (unobservable modes that do not decay)"
        ),
    }
    Ok(())
}
