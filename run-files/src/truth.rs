//! Truth files of simulated runs: `t,seq,position,F_*,M_*,<28 states>,xi_x_*,xi_y_*,mu0_*,A_*,B_*,kA_*,kS_*`.

use std::io::Write;

use vehicle_model::body::{Wheelset, mechanical_state_names};
use vehicle_model::simulation::Sample;

use crate::number::{push_f64, push_u64};

/// Column names of a truth file.
pub fn truth_columns() -> Vec<String> {
    let mut c = vec!["t".to_string(), "seq".into(), "position".into()];
    let per_wheelset = |prefix: &str| Wheelset::ALL.map(|w| format!("{prefix}_{}", w.name()));
    c.extend(per_wheelset("F"));
    c.extend(per_wheelset("M"));
    c.extend(mechanical_state_names());
    for p in ["xi_x", "xi_y", "mu0", "A", "B", "kA", "kS"] {
        c.extend(per_wheelset(p));
    }
    c
}

/// Writes truth rows.
pub struct TruthWriter<W: Write> {
    out: W,
    line: String,
}

impl<W: Write> TruthWriter<W> {
    /// Write the header.
    pub fn new(mut out: W) -> std::io::Result<Self> {
        out.write_all(truth_columns().join(",").as_bytes())?;
        out.write_all(b"\n")?;
        Ok(TruthWriter {
            out,
            line: String::with_capacity(4096),
        })
    }

    /// Write the truth of one sample.
    pub fn write(&mut self, s: &Sample) -> std::io::Result<()> {
        let l = &mut self.line;
        l.clear();
        push_f64(l, s.t);
        l.push(',');
        push_u64(l, s.seq);
        let tr = &s.truth;
        let adh = |f: fn(&vehicle_model::PolachParams) -> f64| tr.adhesion.map(|a| f(&a));
        let groups: [&[f64]; 10] = [
            &[s.position],
            &tr.force,
            &tr.moment,
            &tr.state,
            &tr.creepage_x,
            &tr.creepage_y,
            &adh(|a| a.mu0),
            &adh(|a| a.a),
            &adh(|a| a.b),
            &adh(|a| a.k_a),
        ];
        for g in groups {
            for &v in g {
                l.push(',');
                push_f64(l, v);
            }
        }
        for v in adh(|a| a.k_s) {
            l.push(',');
            push_f64(l, v);
        }
        l.push('\n');
        self.out.write_all(l.as_bytes())
    }

    /// Flush and return the writer.
    pub fn finish(mut self) -> std::io::Result<W> {
        self.out.flush()?;
        Ok(self.out)
    }
}
