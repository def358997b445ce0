//! Physics checks of the simulator: rest, settling, convergence under step halving, flange
//! bounds, energy balance, determinism.

use nalgebra::SVector;
use vehicle_model::suspension::{SuspensionModel, mass_diagonal};
use vehicle_model::*;

fn run(scenario: &Scenario, duration: f64) -> Vec<Sample> {
    Simulation::new(&VehicleParams::ward2011(), scenario, duration)
        .expect("valid scenario")
        .collect()
}

fn quiet(level: AdhesionLevel) -> Scenario {
    let mut s = Scenario::constant(level);
    s.track.level = TrackLevel::None;
    s.sensors.noise = NoiseSigmas::default().scaled(0.0);
    s
}

fn rms(values: impl Iterator<Item = f64>) -> f64 {
    let (sum, n) = values.fold((0.0, 0usize), |(s, n), v| (s + v * v, n + 1));
    (sum / n as f64).sqrt()
}

#[test]
fn stays_at_rest_without_excitation() {
    let samples = run(&quiet(AdhesionLevel::Dry), 5.0);
    for s in &samples {
        assert!(s.truth.state.iter().all(|&v| v == 0.0));
        assert!(
            s.truth
                .force
                .iter()
                .chain(&s.truth.moment)
                .all(|&v| v == 0.0)
        );
        assert!(s.channel_values().iter().all(|&v| v == 0.0));
    }
}

#[test]
fn settles_from_an_initial_offset_on_dry_rail() {
    let p = VehicleParams::ward2011();
    let least = linear::modes(&p, 20.0, &AdhesionLevel::Dry.params())[0];
    assert!(
        least.damping_ratio > 0.0,
        "linear model unstable at 20 m/s: {least:?}"
    );
    let mut s = quiet(AdhesionLevel::Dry);
    s.initial.lateral_offset = 3e-3;
    let samples = run(&s, 20.0);
    let peak = |range: std::ops::Range<usize>| {
        samples[range]
            .iter()
            .flat_map(|s| Wheelset::ALL.map(|w| s.truth.state[w.body().state_y()].abs()))
            .fold(0.0f64, f64::max)
    };
    let early = peak(0..1000);
    let late = peak(18_000..20_001);
    assert!(early >= 2.9e-3, "initial offset seen: {early}");
    assert!(late < 0.01 * early, "settled: late {late} vs early {early}");
}

#[test]
fn halving_the_step_changes_force_rms_by_less_than_0_1_percent() {
    for level in [AdhesionLevel::Dry, AdhesionLevel::VeryLow] {
        let mut coarse = Scenario::constant(level);
        coarse.max_step = 2.5e-4;
        let mut fine = coarse.clone();
        fine.max_step = 1.25e-4;
        let a = run(&coarse, 10.0);
        let b = run(&fine, 10.0);
        for w in 0..N_WHEELSETS {
            for (name, get) in [
                (
                    "F",
                    (|s: &Sample, w: usize| s.truth.force[w]) as fn(&Sample, usize) -> f64,
                ),
                ("M", |s: &Sample, w: usize| s.truth.moment[w]),
            ] {
                let ra = rms(a.iter().map(|s| get(s, w)));
                let rb = rms(b.iter().map(|s| get(s, w)));
                let rel = (ra - rb).abs() / rb;
                assert!(
                    rel < 1e-3,
                    "{level:?} {name}{w}: rms {ra} vs {rb} ({rel:e})"
                );
            }
        }
    }
}

#[test]
fn very_low_adhesion_stays_within_the_flange_limits() {
    let p = VehicleParams::ward2011();
    let mut s = Scenario::constant(AdhesionLevel::VeryLow);
    s.track.level = TrackLevel::High;
    let samples = run(&s, 30.0);
    let mut worst: f64 = 0.0;
    for smp in &samples {
        assert!(smp.truth.state.iter().all(|v| v.is_finite()));
        for w in Wheelset::ALL {
            let c = smp.truth.contacts[w.index()];
            // y_r from the gravitational force −(Wλ/l0) y_r.
            let y_r = -c.gravity_force * p.geometry.half_contact_distance
                / (p.axle_load() * p.geometry.conicity);
            worst = worst.max(y_r.abs());
        }
    }
    assert!(worst < p.flange.clearance + 4e-3, "|y_r| reached {worst}");
}

/// Over a run, the change of kinetic plus suspension potential energy equals the work of the
/// wheel–rail forces minus the energy the dampers dissipated.
#[test]
fn energy_balance_holds() {
    let p = VehicleParams::ward2011();
    let susp = SuspensionModel::new(&p);
    let (k, c) = (susp.stiffness_matrix(), susp.damping_matrix());
    let m = mass_diagonal(&p);
    let mut s = Scenario::constant(AdhesionLevel::Wet);
    s.track.level = TrackLevel::High;
    s.max_step = 1e-4;
    s.rate = 5000.0;
    let samples = run(&s, 4.0);
    let coords = |x: &[f64; N_MECH]| {
        let mut q = SVector::<f64, N_DOF>::zeros();
        let mut qd = SVector::<f64, N_DOF>::zeros();
        for b in Body::ALL {
            q[b.dof_y()] = x[b.state_y()];
            q[b.dof_psi()] = x[b.state_psi()];
            qd[b.dof_y()] = x[b.state_ydot()];
            qd[b.dof_psi()] = x[b.state_psidot()];
        }
        (q, qd)
    };
    let energy = |x: &[f64; N_MECH]| {
        let (q, qd) = coords(x);
        let kinetic: f64 = (0..N_DOF).map(|i| 0.5 * m[i] * qd[i] * qd[i]).sum();
        kinetic + 0.5 * (q.transpose() * k * q)[0]
    };
    let net_power = |smp: &Sample| {
        let (_, qd) = coords(&smp.truth.state);
        let contact: f64 = Wheelset::ALL
            .iter()
            .map(|w| {
                let b = w.body();
                smp.truth.force[w.index()] * qd[b.dof_y()]
                    + smp.truth.moment[w.index()] * qd[b.dof_psi()]
            })
            .sum();
        contact - (qd.transpose() * c * qd)[0]
    };
    let dt = 1.0 / s.rate;
    let mut work = 0.0;
    let mut gross = 0.0;
    for pair in samples.windows(2) {
        let (p0, p1) = (net_power(&pair[0]), net_power(&pair[1]));
        work += 0.5 * dt * (p0 + p1);
        gross += 0.5 * dt * (p0.abs() + p1.abs());
    }
    let de = energy(&samples.last().unwrap().truth.state) - energy(&samples[0].truth.state);
    assert!(gross > 0.0);
    assert!(
        (de - work).abs() < 1e-3 * gross,
        "ΔE {de} vs work {work} (gross {gross})"
    );
}

#[test]
fn same_seed_repeats_and_other_seed_differs() {
    let a = run(&Scenario::switching(), 1.0);
    let b = run(&Scenario::switching(), 1.0);
    let mut other = Scenario::switching();
    other.seed = 2;
    let c = run(&other, 1.0);
    assert_eq!(a, b);
    assert_ne!(a[500].channels, c[500].channels);
    assert_ne!(a[500].truth.force, c[500].truth.force);
}

#[test]
fn linear_critical_speed_is_above_the_operating_speed() {
    let p = VehicleParams::ward2011();
    let cs = linear::critical_speed(&p, &AdhesionLevel::Dry.params(), 1.0, 200.0).expect("found");
    assert!(cs.speed > p.nominal_speed, "{cs:?}");
    assert!(linear::max_real_part(&p, cs.speed - 0.5, &AdhesionLevel::Dry.params()) < 0.0);
    assert!(linear::max_real_part(&p, cs.speed + 0.5, &AdhesionLevel::Dry.params()) > 0.0);
    assert!(cs.hunting_frequency_hz > 0.5 && cs.hunting_frequency_hz < 20.0);
}

#[test]
fn the_creep_law_changes_only_the_contaminated_levels() {
    let under = |level, law| {
        let mut s = Scenario::constant(level);
        s.creep_law = law;
        run(&s, 2.0)
    };
    // Dry has the same parameters under both laws: the runs are bit-identical.
    let (a, b) = (
        under(AdhesionLevel::Dry, CreepLaw::Table1),
        under(AdhesionLevel::Dry, CreepLaw::Polach2005),
    );
    assert!(
        a.iter()
            .zip(&b)
            .all(|(x, y)| x.truth.force == y.truth.force)
    );
    // On wet rail the lower creep slope (k_A 0.3, k_S 0.1) needs larger creepages for the
    // forces the same track input asks: measured 1.58× the rms of table1's on the RF wheelset.
    let (t, p) = (
        under(AdhesionLevel::Wet, CreepLaw::Table1),
        under(AdhesionLevel::Wet, CreepLaw::Polach2005),
    );
    assert!(
        p[0].truth
            .adhesion
            .iter()
            .all(|a| a.k_a == 0.3 && a.k_s == 0.1)
    );
    let creep_rms = |s: &[Sample]| rms(s.iter().skip(500).map(|x| x.truth.creepage_y[2]));
    assert!(
        creep_rms(&p) > 1.4 * creep_rms(&t),
        "creepage rms {} vs {}",
        creep_rms(&p),
        creep_rms(&t)
    );
}

/// FNV-1a over the bits of every frame channel and truth force of the first 12 s of the
/// `switching` scenario (dry, then low from 10 s) for one sensor set.
fn switching_fingerprint(set: SensorSet) -> u64 {
    let mut s = Scenario::switching();
    s.sensors.set = set;
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for smp in run(&s, 12.0) {
        let t = &smp.truth;
        for v in smp.channel_values().iter().chain(&t.force).chain(&t.moment) {
            for b in v.to_bits().to_le_bytes() {
                h = (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
            }
        }
    }
    h
}

#[test]
fn the_scenarios_frames_and_truth_are_those_of_the_published_results() {
    // Recorded at commit f105c79, whose `simulate --scenario switching` frames and truth
    // are those the Table 3 and monitor figures in docs/ were made from (checked by md5 of
    // the CSVs against the release before the route work). A change here changes every
    // published figure: rerun them, then update these.
    let got = [SensorSet::FullState, SensorSet::Inertial].map(switching_fingerprint);
    assert_eq!(
        got,
        [0x9ff1_7634_7d95_a3de, 0x66bb_2d86_4748_5ba3],
        "fingerprints {got:x?}"
    );
}
