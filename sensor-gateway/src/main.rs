//! `sensor-gateway`: simulate the vehicle, write frames and truth, and inspect the model.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};
use pipeline_config::{load_params, load_route, load_scenario, load_schedule};
use run_files::plot::{LinePlot, Series, StackedPlot};
use run_files::{Table, create_output, open_input};
use sensor_gateway::simulate::{simulate_route_to, simulate_to};
use vehicle_model::{
    AdhesionLevel, ContactPatch, CreepLaw, SensorSet, TrackLevel, Wheelset, linear,
};

mod run;

#[derive(Parser)]
#[command(
    name = "sensor-gateway",
    version,
    about = "Sensor frames of a railway vehicle: simulate, replay, inspect the model."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Publish frames into iceoryx2 shared memory (train/<id>/frames) from a live simulated
    /// vehicle, a recorded frames file, or stdin.
    Run(run::RunArgs),
    /// Check an installation config: every problem with its key and line (exit status 1 on an
    /// error). A tuning file it names is checked to exist only: `estimator check-config` also
    /// parses it.
    CheckConfig {
        /// The config file.
        #[arg(long)]
        config: PathBuf,
    },
    /// Simulate a run and write its sensor frames (and optionally the truth) as CSV.
    Simulate(SimulateArgs),
    /// Write the four Polach creep curves of the paper's Fig 2 (F/Q against lateral creepage).
    CreepCurves {
        /// CSV output (`-` for stdout): columns creepage,dry,wet,low,very_low.
        #[arg(long, default_value = "-")]
        out: String,
        /// Also draw the curves as SVG.
        #[arg(long)]
        plot: Option<PathBuf>,
        /// Vehicle parameters: preset name or TOML file.
        #[arg(long, default_value = "ward2011")]
        params: String,
        /// Forward speed in m/s (default: the parameters' nominal speed).
        #[arg(long)]
        speed: Option<f64>,
        /// Creep law of the four levels: table1 or polach2005 (MODEL.md §12).
        #[arg(long, default_value = "table1")]
        creep_law: String,
    },
    /// Plot the lumped lateral forces F of truth files against time (the paper's Fig 3).
    PlotForces {
        /// Truth CSV files (repeat for several runs; one trace per file).
        #[arg(long, required = true)]
        truth: Vec<String>,
        /// SVG output.
        #[arg(long)]
        plot: PathBuf,
        /// Wheelset whose force to plot (FF, FR, RF, RR).
        #[arg(long, default_value = "RF")]
        wheelset: String,
        /// Only plot t ≤ this many seconds.
        #[arg(long, default_value_t = 5.0)]
        until: f64,
    },
    /// Draw a route against position (SVG): curvature, cant, the speed limit and planned
    /// speed, the adhesion schedule's μ0, and truth channels of a run on it.
    PlotRoute {
        /// Route file or preset (demo, line).
        #[arg(long)]
        route: String,
        /// SVG output.
        #[arg(long)]
        plot: PathBuf,
        /// A truth CSV of a run (its `position` column is the x axis).
        #[arg(long)]
        truth: Option<String>,
        /// Truth columns to draw, one panel each (repeat; needs `--truth`).
        #[arg(long, requires = "truth")]
        channel: Vec<String>,
    },
    /// Print the linear modes (frequency in Hz, damping ratio) at a speed.
    Eigen {
        /// Forward speed in m/s (default: the parameters' nominal speed).
        #[arg(long)]
        speed: Option<f64>,
        /// Adhesion level whose Polach initial slope gives the creep coefficients.
        #[arg(long, default_value = "dry")]
        adhesion: String,
        /// Vehicle parameters: preset name or TOML file.
        #[arg(long, default_value = "ward2011")]
        params: String,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Find the linear critical speed (least-damped mode loses stability) and hunting frequency.
    CriticalSpeed {
        /// Adhesion level whose Polach initial slope gives the creep coefficients.
        #[arg(long, default_value = "dry")]
        adhesion: String,
        /// Vehicle parameters: preset name or TOML file.
        #[arg(long, default_value = "ward2011")]
        params: String,
        /// Highest speed searched, m/s.
        #[arg(long, default_value_t = 300.0)]
        max_speed: f64,
        /// Print JSON (keys critical_speed_mps, hunting_frequency_hz).
        #[arg(long)]
        json: bool,
    },
    /// Print a vehicle parameter preset as TOML, to copy and edit.
    Params {
        /// Preset name.
        #[arg(long, default_value = "ward2011")]
        preset: String,
    },
    /// Print a scenario preset as TOML, to copy and edit.
    Scenario {
        /// Preset name: dry, wet, low, very-low, switching.
        #[arg(long, default_value = "switching")]
        preset: String,
    },
    /// Print a route preset as TOML to copy and edit (`--preset`), or check a route file or
    /// preset and summarise it (`--check`): length, curves, stops, the largest cant
    /// deficiency, the planned run time, the checksum.
    Route {
        /// Preset name: demo, line.
        #[arg(long, conflicts_with = "check")]
        preset: Option<String>,
        /// A route file (or preset name) to check.
        #[arg(long)]
        check: Option<String>,
    },
}

#[derive(clap::Args)]
struct SimulateArgs {
    /// Scenario: a preset (dry, wet, low, very-low, switching) or a scenario TOML file. With
    /// `--route` it sets the vehicle, seed, rate, RK4 step, track level, sensors and noise
    /// (default `dry`); the route sets the speed and the adhesion.
    #[arg(long, required_unless_present = "route")]
    scenario: Option<String>,
    /// Run a route (file or preset: demo, line): the speed comes from the driver following
    /// its speed plan, the run lasts until the train stops at the route's end unless
    /// `--duration` cuts it.
    #[arg(long, conflicts_with = "speed")]
    route: Option<String>,
    /// Replace the route's adhesion schedule: dry, wet, low, very-low (everywhere) or a
    /// schedule TOML file.
    #[arg(long, requires = "route")]
    schedule: Option<String>,
    /// Creep law of the adhesion levels: table1 (the paper's Table 1) or polach2005 (the
    /// initial creep slope lower on wet and contaminated rail; MODEL.md §12). Default: the
    /// scenario's or route's `creep_law` key, else table1.
    #[arg(long)]
    creep_law: Option<String>,
    /// Write one truth row per this many frames' worth of time (Hz; default every frame).
    #[arg(long)]
    truth_rate: Option<f64>,
    /// Duration in seconds (default: the scenario's).
    #[arg(long)]
    duration: Option<f64>,
    /// Sensor sampling rate in Hz (default: the scenario's, 1000).
    #[arg(long)]
    rate: Option<f64>,
    /// Seed of the sensor noise and of the track (unless the scenario fixes track.seed).
    #[arg(long)]
    seed: Option<u64>,
    /// Sensor set: full-state (28 displacements, velocities, yaws, yaw rates), inertial
    /// (lateral acceleration and yaw rate of each body) or, with `--route`, onboard (inertial
    /// plus tachometers, torque commands, WSP flags, radar, longitudinal accelerometer and
    /// odometry; no true speed or position) or full-state-onboard (full-state plus the same
    /// longitudinal channels, for reference runs).
    #[arg(long)]
    sensors: Option<String>,
    /// With `--route`: how the driver drives, tracking (power or brake at every frame, the
    /// default) or coasting (an energy-saving ATO that coasts on level stretches of the plan,
    /// with jerk-limited traction; the motored axles then roll free and can be calibrated).
    #[arg(long, requires = "route")]
    driver: Option<String>,
    /// With `--route`: the vehicle's seed, which draws its wheels' rolling radii and its
    /// sensors' systematic errors (torque gains, radar scale); default `--seed`. Runs with one
    /// vehicle seed and different `--seed`s are one vehicle on different days, for a
    /// calibration carried from one run to the next.
    #[arg(long, requires = "route")]
    vehicle_seed: Option<u64>,
    /// Forward speed in m/s (default: the scenario's).
    #[arg(long)]
    speed: Option<f64>,
    /// Track irregularity level: low, high or none.
    #[arg(long)]
    track: Option<String>,
    /// Multiply every sensor noise sigma by this factor (0 for noise-free sensors).
    #[arg(long)]
    noise_scale: Option<f64>,
    /// Frames CSV output; `-` writes to stdout for piping into `estimator offline --frames -`.
    #[arg(long)]
    frames: String,
    /// Truth CSV output: lumped forces F and moments M, states, creepages, adhesion in force.
    #[arg(long)]
    truth: Option<String>,
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("sensor-gateway: error: {e:#}");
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
        Command::Simulate(a) => simulate(a),
        Command::CreepCurves {
            out,
            plot,
            params,
            speed,
            creep_law,
        } => creep_curves(&out, plot, &params, speed, creep_law_named(&creep_law)?),
        Command::PlotForces {
            truth,
            plot,
            wheelset,
            until,
        } => plot_forces(&truth, &plot, &wheelset, until),
        Command::PlotRoute {
            route,
            plot,
            truth,
            channel,
        } => plot_route(&route, &plot, truth.as_deref(), &channel),
        Command::Eigen {
            speed,
            adhesion,
            params,
            json,
        } => eigen(speed, &adhesion, &params, json),
        Command::CriticalSpeed {
            adhesion,
            params,
            max_speed,
            json,
        } => critical_speed(&adhesion, &params, max_speed, json),
        Command::Params { preset } => {
            print!(
                "{}",
                vehicle_model::VehicleParams::preset(&preset)?.to_toml()
            );
            Ok(())
        }
        Command::Scenario { preset } => {
            print!("{}", vehicle_model::Scenario::preset(&preset)?.to_toml());
            Ok(())
        }
        Command::Route { preset, check } => match (preset, check) {
            (_, Some(spec)) => {
                let route = load_route(&spec)?;
                println!("{}", route_summary(&route));
                Ok(())
            }
            (preset, None) => {
                let name = preset.as_deref().unwrap_or("demo");
                print!("{}", vehicle_model::RouteFile::preset(name)?.to_toml());
                Ok(())
            }
        },
    }
}

/// What `route --check` prints: one JSON object.
fn route_summary(route: &vehicle_model::Route) -> serde_json::Value {
    use vehicle_model::route::SegmentKind;
    use vehicle_model::speed_plan::{PlanLimits, SpeedPlan};
    let params = vehicle_model::VehicleParams::ward2011();
    let mass = vehicle_model::longitudinal::Equipment::standard().effective_mass(&params);
    let plan = SpeedPlan::new(route, PlanLimits::service(mass));
    let curves: Vec<f64> = route
        .file()
        .segment
        .iter()
        .filter(|s| s.kind == SegmentKind::Curve)
        .filter_map(|s| s.radius_m)
        .collect();
    serde_json::json!({
        "id": route.id(),
        "direction": format!("{:?}", route.file().direction).to_lowercase(),
        "length_m": route.length(),
        "curve_radii_m": curves,
        "stops": route.stops().len(),
        "max_cant_deficiency_ms2": route.max_cant_deficiency_acceleration(),
        "planned_top_speed_ms": plan.top_speed(),
        "planned_run_time_s": plan.run_time(),
        "checksum": format!("{:08x}", route.checksum()),
    })
}

fn simulate(a: SimulateArgs) -> Result<()> {
    let (mut scenario, params) = load_scenario(a.scenario.as_deref().unwrap_or("dry"))?;
    if let Some(r) = a.rate {
        scenario.rate = r;
    }
    if let Some(s) = a.seed {
        scenario.seed = s;
    }
    if let Some(s) = &a.sensors {
        scenario.sensors.set = SensorSet::from_name(s).context("--sensors")?;
    }
    if let Some(v) = a.speed {
        scenario.speed = Some(v);
    }
    if let Some(t) = &a.track {
        scenario.track.level = match t.as_str() {
            "low" => TrackLevel::Low,
            "high" => TrackLevel::High,
            "none" => TrackLevel::None,
            other => bail!("--track: unknown level `{other}` (known: low, high, none)"),
        };
    }
    if let Some(k) = a.noise_scale {
        if !(k.is_finite() && k >= 0.0) {
            bail!("--noise-scale: must be ≥ 0, got {k}");
        }
        scenario.sensors.noise = scenario.sensors.noise.scaled(k);
    }
    if let Some(law) = &a.creep_law {
        scenario.creep_law = creep_law_named(law)?;
    }
    scenario.validate().context("command-line overrides")?;
    if let Some(spec) = &a.route {
        return simulate_route(&a, spec, &scenario, &params);
    }
    if a.truth_rate.is_some() {
        bail!("--truth-rate: only with --route");
    }
    let duration = a.duration.unwrap_or(scenario.duration);
    let frames =
        create_output(&a.frames).with_context(|| format!("{}: cannot create", a.frames))?;
    let truth = match &a.truth {
        Some(p) => Some(create_output(p).with_context(|| format!("{p}: cannot create"))?),
        None => None,
    };
    let total = (duration * scenario.rate).round() as u64 + 1;
    let bar = if duration > 5.0 {
        indicatif::ProgressBar::new(total)
    } else {
        indicatif::ProgressBar::hidden()
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} frames ({eta} left)")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let n = simulate_to(&params, &scenario, duration, frames, truth, |n| {
        bar.set_position(n)
    })?;
    bar.finish_and_clear();
    eprintln!(
        "sensor-gateway: simulated {duration} s of `{}` ({} sensors, seed {}): {n} frames",
        scenario.name,
        scenario.sensors.set.name(),
        scenario.seed
    );
    Ok(())
}

/// `simulate --route`: a route run into frames and truth.
fn simulate_route(
    a: &SimulateArgs,
    spec: &str,
    scenario: &vehicle_model::Scenario,
    params: &vehicle_model::VehicleParams,
) -> Result<()> {
    use vehicle_model::route_simulation::{DriverStyle, RouteRun};
    let mut route = load_route(spec)?;
    if let Some(s) = &a.schedule {
        route = route
            .with_adhesion(load_schedule(s)?)
            .context("--schedule")?;
    }
    if let Some(law) = &a.creep_law {
        route = route
            .with_creep_law(creep_law_named(law)?)
            .context("--creep-law")?;
    }
    let truth_every = match a.truth_rate {
        None => 1,
        Some(hz) if hz.is_finite() && hz > 0.0 && hz <= scenario.rate => {
            (scenario.rate / hz).round() as u64
        }
        Some(hz) => bail!(
            "--truth-rate: must be in (0, {}] Hz (the frame rate), got {hz}",
            scenario.rate
        ),
    };
    let run = RouteRun {
        route,
        seed: scenario.seed,
        rate: scenario.rate,
        max_step: scenario.max_step,
        track: scenario.track.level,
        sensors: scenario.sensors.set,
        noise: scenario.sensors.noise,
        duration: a.duration,
        driver: match &a.driver {
            Some(d) => DriverStyle::from_name(d).context("--driver")?,
            None => DriverStyle::Tracking,
        },
        vehicle: a.vehicle_seed,
    };
    let frames =
        create_output(&a.frames).with_context(|| format!("{}: cannot create", a.frames))?;
    let truth = match &a.truth {
        Some(p) => Some(create_output(p).with_context(|| format!("{p}: cannot create"))?),
        None => None,
    };
    let bar = indicatif::ProgressBar::new_spinner();
    let (n, errors) = simulate_route_to(params, &run, frames, truth, truth_every, |n| {
        bar.set_message(format!("{n} frames"))
    })?;
    bar.finish_and_clear();
    eprintln!(
        "sensor-gateway: ran route `{}` ({} sensors, seed {}): {n} frames, {:.1} s",
        run.route.id(),
        run.sensors.name(),
        run.seed,
        (n.saturating_sub(1)) as f64 / run.rate
    );
    if let Some(e) = errors {
        let gains: Vec<String> = e
            .torque_gain
            .iter()
            .map(|g| format!("{:+.1} %", 100.0 * g))
            .collect();
        eprintln!(
            "sensor-gateway: seeded sensor errors: torque readings {} (FF FR RF RR), radar \
             scale {:+.2} %",
            gains.join(", "),
            100.0 * e.radar_scale
        );
    }
    Ok(())
}

fn adhesion_level(name: &str) -> Result<AdhesionLevel> {
    AdhesionLevel::from_name(name).context("--adhesion")
}

fn creep_law_named(name: &str) -> Result<CreepLaw> {
    CreepLaw::from_name(name).context("--creep-law")
}

fn creep_curves(
    out: &str,
    plot: Option<PathBuf>,
    params: &str,
    speed: Option<f64>,
    law: CreepLaw,
) -> Result<()> {
    let p = load_params(params)?;
    let v = speed.unwrap_or(p.nominal_speed);
    let patch = ContactPatch::new(&p);
    let n = 500;
    let rows: Vec<(f64, [f64; 4])> = (0..=n)
        .map(|i| {
            let xi = 0.05 * i as f64 / n as f64;
            (
                xi,
                AdhesionLevel::ALL.map(|l| patch.adhesion_coefficient(xi, v, &law.params(l))),
            )
        })
        .collect();
    let mut w = create_output(out).with_context(|| format!("{out}: cannot create"))?;
    writeln!(w, "creepage,dry,wet,low,very_low")?;
    for (xi, f) in &rows {
        writeln!(w, "{xi},{},{},{},{}", f[0], f[1], f[2], f[3])?;
    }
    w.flush()?;
    if let Some(path) = plot {
        let series = AdhesionLevel::ALL
            .iter()
            .enumerate()
            .map(|(k, l)| Series {
                label: l.name().replace('_', " "),
                points: rows.iter().map(|(x, f)| (*x, f[k])).collect(),
                light: false,
            })
            .collect();
        LinePlot {
            title: format!("Polach creep curves, pure lateral creepage, V = {v} m/s (Fig 2)"),
            x_label: "lateral creepage ξ_y (–)".into(),
            y_label: "adhesion coefficient F/Q (–)".into(),
            series,
        }
        .write_svg(&path)
        .map_err(anyhow::Error::msg)?;
    }
    Ok(())
}

fn plot_route(
    spec: &str,
    plot: &std::path::Path,
    truth: Option<&str>,
    channels: &[String],
) -> Result<()> {
    use vehicle_model::speed_plan::{PlanLimits, SpeedPlan};
    let route = load_route(spec)?;
    let params = vehicle_model::VehicleParams::ward2011();
    let mass = vehicle_model::longitudinal::Equipment::standard().effective_mass(&params);
    let speed_plan = SpeedPlan::new(&route, PlanLimits::service(mass));
    // Every 2 m of route position, in the order travelled.
    let n = (route.length() / 2.0).ceil() as usize;
    let along: Vec<(f64, f64)> = (0..=n)
        .map(|i| {
            let s = (i as f64 * 2.0).min(route.length());
            (route.position(s), s)
        })
        .collect();
    let series = |label: &str, f: &dyn Fn(f64) -> f64| Series {
        label: label.into(),
        points: along.iter().map(|&(x, s)| (x, f(s))).collect(),
        light: false,
    };
    let panel = |title: &str, y_label: &str, series: Vec<Series>| LinePlot {
        title: title.into(),
        x_label: "route position (m)".into(),
        y_label: y_label.into(),
        series,
    };
    let adhesion = route.adhesion();
    let mut panels = vec![
        panel(
            "curvature (+ left of the travelling train)",
            "κ (1/km)",
            vec![series("curvature", &|s| route.at(s).curvature * 1e3)],
        ),
        panel(
            "cant (+ right rail high)",
            "h (mm)",
            vec![series("cant", &|s| route.at(s).cant * 1e3)],
        ),
        panel(
            "speed",
            "m/s",
            vec![
                series("limit", &|s| route.speed_limit(s)),
                series("planned", &|s| speed_plan.speed(s)),
            ],
        ),
        panel(
            "adhesion schedule",
            "μ0",
            vec![series("μ0", &|s| adhesion.at(route.position(s)).mu0)],
        ),
    ];
    if let Some(path) = truth {
        let (r, name) = open_input(path).with_context(|| format!("{path}: cannot open"))?;
        let table = Table::read(r, &name)?;
        let x = table
            .column("position")
            .with_context(|| format!("{name}: no column `position`"))?;
        for c in channels {
            let y = table
                .column(c)
                .with_context(|| format!("{name}: no column `{c}`"))?;
            panels.push(panel(
                &format!("{c} ({name})"),
                c,
                vec![Series {
                    label: c.clone(),
                    points: x.iter().copied().zip(y.iter().copied()).collect(),
                    light: false,
                }],
            ));
        }
    }
    StackedPlot {
        title: format!(
            "Route `{}`, {:.1} km running {:?}, planned {:.0} s",
            route.id(),
            route.length() / 1e3,
            route.file().direction,
            speed_plan.run_time()
        ),
        panels,
    }
    .write_svg(plot)
    .map_err(anyhow::Error::msg)
}

fn plot_forces(truth: &[String], plot: &std::path::Path, wheelset: &str, until: f64) -> Result<()> {
    let w = Wheelset::ALL
        .into_iter()
        .find(|w| w.name() == wheelset)
        .with_context(|| format!("--wheelset: unknown `{wheelset}` (known: FF, FR, RF, RR)"))?;
    let column = format!("F_{}", w.name());
    let mut series = Vec::new();
    for path in truth {
        let (r, name) = open_input(path).with_context(|| format!("{path}: cannot open"))?;
        let table = Table::read(r, &name)?;
        let t = table
            .column("t")
            .with_context(|| format!("{name}: no column `t`"))?;
        let f = table
            .column(&column)
            .with_context(|| format!("{name}: no column `{column}`"))?;
        series.push(Series {
            label: std::path::Path::new(path)
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| path.clone()),
            points: t
                .iter()
                .zip(f)
                .filter(|(t, _)| **t <= until)
                .map(|(t, f)| (*t, f / 1e3))
                .collect(),
            light: false,
        });
    }
    LinePlot {
        title: format!(
            "Lumped lateral force (creep + gravitational) of wheelset {} (Fig 3)",
            w.name()
        ),
        x_label: "time (s)".into(),
        y_label: format!("F_{} (kN)", w.name()),
        series,
    }
    .write_svg(plot)
    .map_err(anyhow::Error::msg)
}

fn eigen(speed: Option<f64>, adhesion: &str, params: &str, json: bool) -> Result<()> {
    let p = load_params(params)?;
    let v = speed.unwrap_or(p.nominal_speed);
    if !(v.is_finite() && v > 0.0) {
        bail!("--speed: must be > 0 m/s, got {v}");
    }
    let level = adhesion_level(adhesion)?;
    let modes = linear::modes(&p, v, &level.params());
    let describe = |m: &linear::Mode| {
        format!(
            "{} {}",
            m.dominant.0.name(),
            if m.dominant.1 { "yaw" } else { "lateral" }
        )
    };
    if json {
        let list: Vec<_> = modes
            .iter()
            .map(|m| {
                serde_json::json!({
                    "frequency_hz": m.frequency_hz,
                    "damping_ratio": m.damping_ratio,
                    "real": m.eigenvalue.re,
                    "imag": m.eigenvalue.im,
                    "dominant": describe(m),
                })
            })
            .collect();
        println!(
            "{}",
            serde_json::json!({ "speed_mps": v, "adhesion": level.name(), "modes": list })
        );
    } else {
        println!(
            "linear modes at {v} m/s ({} initial slope), least damped first",
            level.name()
        );
        println!(
            "{:>12} {:>10} {:>12} {:>12}  dominant",
            "freq (Hz)", "damping", "Re (1/s)", "Im (1/s)"
        );
        for m in &modes {
            println!(
                "{:>12.3} {:>10.4} {:>12.3} {:>12.3}  {}",
                m.frequency_hz,
                m.damping_ratio,
                m.eigenvalue.re,
                m.eigenvalue.im,
                describe(m)
            );
        }
    }
    Ok(())
}

fn critical_speed(adhesion: &str, params: &str, max_speed: f64, json: bool) -> Result<()> {
    let p = load_params(params)?;
    let level = adhesion_level(adhesion)?;
    let Some(cs) = linear::critical_speed(&p, &level.params(), 1.0, max_speed) else {
        bail!("no loss of stability between 1 and {max_speed} m/s");
    };
    if json {
        println!(
            "{}",
            serde_json::json!({ "critical_speed_mps": cs.speed, "hunting_frequency_hz": cs.hunting_frequency_hz })
        );
    } else {
        println!(
            "linear critical speed {:.2} m/s ({:.1} km/h), hunting frequency {:.2} Hz",
            cs.speed,
            cs.speed * 3.6,
            cs.hunting_frequency_hz
        );
    }
    Ok(())
}
