//! Property tests (a bounded fuzz run in CI): the CSV frame reader and the TOML parsers never
//! panic on arbitrary input, and every row they accept has finite time and valid-flagged
//! channels that are finite.

use proptest::prelude::*;
use run_files::FrameReader;

fn header() -> String {
    let mut cols = vec!["t".to_string(), "seq".into()];
    for b in ["FF", "FR", "BF", "RF", "RR", "BR", "V"] {
        for q in ["ay", "yawrate"] {
            cols.push(format!("{q}_{b}"));
        }
    }
    cols.join(",")
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    #[test]
    fn frame_reader_never_panics_on_bytes(body in proptest::collection::vec(any::<u8>(), 0..2000)) {
        let _run = tests::shared();
        let mut data = header().into_bytes();
        data.push(b'\n');
        data.extend(body);
        if let Ok(reader) = FrameReader::new(&data[..], "fuzz.csv") {
            for r in reader.take(1000).flatten() {
                prop_assert!(r.frame.t.is_finite());
                for i in 0..14 {
                    if r.frame.is_valid(i) {
                        prop_assert!(r.frame.values[i].is_finite());
                    }
                }
            }
        }
    }

    #[test]
    fn frame_reader_never_panics_on_csv_like_text(
        rows in proptest::collection::vec(proptest::collection::vec("[-0-9.eE,NaninfA-z ]{0,12}", 0..20), 0..20)
    ) {
        let _run = tests::shared();
        let mut text = header();
        for r in rows {
            text.push('\n');
            text.push_str(&r.join(","));
        }
        if let Ok(reader) = FrameReader::new(text.as_bytes(), "fuzz.csv") {
            for rec in reader {
                let _ = rec;
            }
        }
    }

    #[test]
    fn toml_parsers_never_panic(text in "[a-z_=\\[\\]\\.0-9\" \n-]{0,300}") {
        let _run = tests::shared();
        let _ = vehicle_model::Scenario::from_toml(&text);
        let _ = vehicle_model::VehicleParams::from_toml(&text);
        let _ = estimator::Tuning::from_toml(&text);
    }

    #[test]
    fn scenario_values_out_of_range_are_rejected_not_panicking(rate in -1e9f64..1e9, step in -1.0f64..1.0) {
        let _run = tests::shared();
        let text = vehicle_model::Scenario::switching().to_toml()
            .replace("rate = 1000.0", &format!("rate = {rate:?}"))
            .replace("max_step = 0.00025", &format!("max_step = {step:?}"));
        let _ = vehicle_model::Scenario::from_toml(&text);
    }
}
