//! Reading a frames file with the `csv` crate against `run_files::FrameReader`, to measure
//! what switching the readers to the crate would give (docs/file-formats.md, "Why the
//! readers are not the csv crate"). Both parse every field to `f64`; the crate's reader checks
//! nothing else. `cargo run --release -p lab --bin csv_compare -- frames.csv [repeats = 5]`.

use std::time::Instant;

fn main() {
    let mut args = std::env::args().skip(1);
    let path = args
        .next()
        .expect("usage: csv_compare <frames.csv> [repeats]");
    let repeats: usize = args.next().map_or(5, |s| s.parse().expect("repeats"));
    let bytes = std::fs::metadata(&path).expect("frames file").len() as f64;
    let mut ours = Vec::new();
    let mut crate_csv = Vec::new();
    for _ in 0..repeats {
        let t = Instant::now();
        let (input, name) = run_files::open_input(&path).expect("open");
        let mut r = run_files::FrameReader::new(input, &name).expect("header");
        let mut sum = 0.0;
        while let Some(rec) = r.next_frame() {
            sum += rec.expect("valid").frame.values[0];
        }
        std::hint::black_box(sum);
        ours.push(t.elapsed().as_secs_f64());

        let t = Instant::now();
        let mut r = csv::ReaderBuilder::new().from_path(&path).expect("open");
        let mut record = csv::ByteRecord::new();
        let mut sum = 0.0;
        while r.read_byte_record(&mut record).expect("valid") {
            for field in record.iter() {
                let v: f64 = std::str::from_utf8(field)
                    .ok()
                    .and_then(|s| s.parse().ok())
                    .unwrap_or(f64::NAN);
                sum += v;
            }
        }
        std::hint::black_box(sum);
        crate_csv.push(t.elapsed().as_secs_f64());
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let (a, b) = (median(&mut ours), median(&mut crate_csv));
    println!(
        "{path}: {:.1} MB; median of {repeats}: run_files::FrameReader {:.3} s ({:.0} MB/s), csv crate {:.3} s ({:.0} MB/s), ratio {:.2}",
        bytes / 1e6,
        a,
        bytes / 1e6 / a,
        b,
        bytes / 1e6 / b,
        a / b
    );
}
