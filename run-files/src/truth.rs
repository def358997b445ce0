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

/// The columns a route run adds to a truth file: per wheelset `Fx_*` (N, both wheels),
/// `xi_x_mean_*`, `omega_*` (rad/s), `torque_*` (N m applied), `command_*` (N m after WSP;
/// traction positive, brake negative), `wsp_*` (0/1), `radius_*` (m), `tgamma_*` (J/m, both wheels) and
/// `tgamma_L_*`, `tgamma_R_*`; per frame `kappa` (1/m), `cant` (m), `a_cd` (m/s²), `speed`
/// (m/s), `accel` (m/s²), `gradient`, `distance` (m), all at the body centre.
pub fn route_truth_columns() -> Vec<String> {
    let mut c = Vec::new();
    for p in [
        "Fx",
        "xi_x_mean",
        "omega",
        "torque",
        "command",
        "wsp",
        "radius",
        "tgamma",
        "tgamma_L",
        "tgamma_R",
    ] {
        c.extend(Wheelset::ALL.map(|w| format!("{p}_{}", w.name())));
    }
    for p in [
        "kappa", "cant", "a_cd", "speed", "accel", "gradient", "distance",
    ] {
        c.push(p.to_string());
    }
    c
}

/// Writes truth rows.
pub struct TruthWriter<W: Write> {
    out: W,
    line: String,
    route: bool,
}

impl<W: Write> TruthWriter<W> {
    /// Write the header.
    pub fn new(out: W) -> std::io::Result<Self> {
        Self::with_columns(out, false)
    }

    /// Write the header of a route run's truth: [`truth_columns`] then
    /// [`route_truth_columns`].
    pub fn for_route(out: W) -> std::io::Result<Self> {
        Self::with_columns(out, true)
    }

    fn with_columns(mut out: W, route: bool) -> std::io::Result<Self> {
        let mut columns = truth_columns();
        if route {
            columns.extend(route_truth_columns());
        }
        out.write_all(columns.join(",").as_bytes())?;
        out.write_all(b"\n")?;
        Ok(TruthWriter {
            out,
            line: String::with_capacity(8192),
            route,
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
        if self.route {
            let n = route_truth_columns().len();
            match &tr.longitudinal {
                None => {
                    for _ in 0..n {
                        l.push_str(",NaN");
                    }
                }
                Some(r) => {
                    let flag = r.protection_active.map(|a| if a { 1.0 } else { 0.0 });
                    let both = r.wear_number.map(|w| w[0] + w[1]);
                    let left = r.wear_number.map(|w| w[0]);
                    let right = r.wear_number.map(|w| w[1]);
                    let groups: [&[f64]; 11] = [
                        &r.longitudinal_force,
                        &r.mean_creepage_x,
                        &r.omega,
                        &r.torque,
                        &r.command,
                        &flag,
                        &r.radius,
                        &both,
                        &left,
                        &right,
                        &[
                            r.curvature,
                            r.cant,
                            r.cant_deficiency,
                            s.speed,
                            r.acceleration,
                            r.gradient,
                            r.distance,
                        ],
                    ];
                    for g in groups {
                        for &v in g {
                            l.push(',');
                            push_f64(l, v);
                        }
                    }
                }
            }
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
