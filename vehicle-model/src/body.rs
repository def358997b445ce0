//! The seven rigid bodies of the vehicle and the state layout of MODEL.md §1 (eq 55).

/// One of the seven rigid bodies, in the order of the paper's state vector (eq 55).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Body {
    /// Front bogie, front wheelset (x = c + L).
    FF,
    /// Front bogie, rear wheelset (x = c − L).
    FR,
    /// Front bogie frame (x = +c).
    BF,
    /// Rear bogie, front wheelset (x = −c + L).
    RF,
    /// Rear bogie, rear wheelset (x = −c − L).
    RR,
    /// Rear bogie frame (x = −c).
    BR,
    /// Vehicle body (x = 0).
    V,
}

/// Number of rigid bodies.
pub const N_BODIES: usize = 7;
/// Degrees of freedom: lateral displacement y and yaw ψ of each body.
pub const N_DOF: usize = 2 * N_BODIES;
/// Mechanical states `[y ẏ ψ ψ̇]` per body (eq 55, first 28 entries).
pub const N_MECH: usize = 4 * N_BODIES;
/// Number of wheelsets.
pub const N_WHEELSETS: usize = 4;

impl Body {
    /// All bodies in eq 55 order.
    pub const ALL: [Body; N_BODIES] = [
        Body::FF,
        Body::FR,
        Body::BF,
        Body::RF,
        Body::RR,
        Body::BR,
        Body::V,
    ];

    /// Position in eq 55 order.
    pub const fn index(self) -> usize {
        self as usize
    }

    /// The paper's name (`FF`, `FR`, `BF`, `RF`, `RR`, `BR`, `V`).
    pub const fn name(self) -> &'static str {
        match self {
            Body::FF => "FF",
            Body::FR => "FR",
            Body::BF => "BF",
            Body::RF => "RF",
            Body::RR => "RR",
            Body::BR => "BR",
            Body::V => "V",
        }
    }

    /// Parse a body name as printed by [`Body::name`].
    pub fn from_name(name: &str) -> Option<Body> {
        Body::ALL.into_iter().find(|b| b.name() == name)
    }

    /// The wheelset this body is, if it is one.
    pub const fn wheelset(self) -> Option<Wheelset> {
        match self {
            Body::FF => Some(Wheelset::FF),
            Body::FR => Some(Wheelset::FR),
            Body::RF => Some(Wheelset::RF),
            Body::RR => Some(Wheelset::RR),
            _ => None,
        }
    }

    /// Index of the lateral displacement y in the 14-DOF coordinate vector q.
    pub const fn dof_y(self) -> usize {
        2 * self.index()
    }

    /// Index of the yaw angle ψ in the 14-DOF coordinate vector q.
    pub const fn dof_psi(self) -> usize {
        2 * self.index() + 1
    }

    /// Index of y (m) in the 28-state mechanical vector (eq 55).
    pub const fn state_y(self) -> usize {
        4 * self.index()
    }
    /// Index of ẏ (m/s) in the state vector.
    pub const fn state_ydot(self) -> usize {
        4 * self.index() + 1
    }
    /// Index of ψ (rad) in the state vector.
    pub const fn state_psi(self) -> usize {
        4 * self.index() + 2
    }
    /// Index of ψ̇ (rad/s) in the state vector.
    pub const fn state_psidot(self) -> usize {
        4 * self.index() + 3
    }
}

/// One of the four wheelsets, in eq 55 order of the force states.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Wheelset {
    /// Front bogie, front wheelset.
    FF,
    /// Front bogie, rear wheelset.
    FR,
    /// Rear bogie, front wheelset.
    RF,
    /// Rear bogie, rear wheelset.
    RR,
}

impl Wheelset {
    /// All wheelsets in eq 55 order.
    pub const ALL: [Wheelset; N_WHEELSETS] =
        [Wheelset::FF, Wheelset::FR, Wheelset::RF, Wheelset::RR];

    /// Each bogie's two wheelsets, front bogie first: [FF, FR], [RF, RR].
    pub const BY_BOGIE: [[Wheelset; 2]; 2] =
        [[Wheelset::FF, Wheelset::FR], [Wheelset::RF, Wheelset::RR]];

    /// Position 0..4 in eq 55 order of the force states.
    pub const fn index(self) -> usize {
        self as usize
    }

    /// The paper's name.
    pub const fn name(self) -> &'static str {
        self.body().name()
    }

    /// The rigid body of this wheelset.
    pub const fn body(self) -> Body {
        match self {
            Wheelset::FF => Body::FF,
            Wheelset::FR => Body::FR,
            Wheelset::RF => Body::RF,
            Wheelset::RR => Body::RR,
        }
    }

    /// The bogie frame this wheelset is mounted in.
    pub const fn bogie(self) -> Body {
        match self {
            Wheelset::FF | Wheelset::FR => Body::BF,
            Wheelset::RF | Wheelset::RR => Body::BR,
        }
    }

    /// s_i: +1 for the front bogie, −1 for the rear.
    pub const fn bogie_sign(self) -> f64 {
        match self {
            Wheelset::FF | Wheelset::FR => 1.0,
            Wheelset::RF | Wheelset::RR => -1.0,
        }
    }

    /// s_j: +1 for a bogie's front wheelset, −1 for its rear one.
    pub const fn axle_sign(self) -> f64 {
        match self {
            Wheelset::FF | Wheelset::RF => 1.0,
            Wheelset::FR | Wheelset::RR => -1.0,
        }
    }
}

/// Longitudinal position of a body's centre relative to the vehicle body centre (m, forward
/// positive), given the bogie semi-spacing `c` (m) and the semi-wheelbase `l` (m).
pub fn body_x(body: Body, c: f64, l: f64) -> f64 {
    match body {
        Body::FF => c + l,
        Body::FR => c - l,
        Body::BF => c,
        Body::RF => -c + l,
        Body::RR => -c - l,
        Body::BR => -c,
        Body::V => 0.0,
    }
}

/// Names of the 28 mechanical states in eq 55 order: `y_FF ydot_FF psi_FF psidot_FF y_FR …`.
pub fn mechanical_state_names() -> Vec<String> {
    let mut names = Vec::with_capacity(N_MECH);
    for b in Body::ALL {
        for q in ["y", "ydot", "psi", "psidot"] {
            names.push(format!("{q}_{}", b.name()));
        }
    }
    names
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layout_follows_eq55() {
        assert_eq!(Body::BF.state_y(), 8);
        assert_eq!(Body::V.state_psidot(), 27);
        let names = mechanical_state_names();
        assert_eq!(names[0], "y_FF");
        assert_eq!(names[9], "ydot_BF");
        assert_eq!(names[27], "psidot_V");
        for w in Wheelset::ALL {
            assert_eq!(w.body().wheelset(), Some(w));
            assert_eq!(Body::from_name(w.name()), Some(w.body()));
        }
        for (pair, bogie) in Wheelset::BY_BOGIE.iter().zip([Body::BF, Body::BR]) {
            assert!(pair.iter().all(|w| w.bogie() == bogie));
        }
    }
}
