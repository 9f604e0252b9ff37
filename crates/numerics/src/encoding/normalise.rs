//! Power normalisation PN(z) = sign(z)|z|^{1/2} (thesis eq. 4.11) and L2 normalisation
//! z/‖z‖ (eq. 4.12), following Perronnin et al. 2010. A zero vector stays zero.

use serde::{Deserialize, Serialize};

/// Which post-normalisations to apply, power first, then L2.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Normalisation {
    /// Power normalisation (eq. 4.11).
    pub power: bool,
    /// L2 normalisation (eq. 4.12).
    pub l2: bool,
}

impl Default for Normalisation {
    /// Both, as the thesis applies to FV and SV.
    fn default() -> Self {
        Normalisation {
            power: true,
            l2: true,
        }
    }
}

impl Normalisation {
    /// Neither.
    pub const NONE: Normalisation = Normalisation {
        power: false,
        l2: false,
    };

    /// Apply in place.
    pub fn apply(&self, z: &mut [f64]) {
        if self.power {
            power_normalise(z);
        }
        if self.l2 {
            l2_normalise(z);
        }
    }
}

/// sign(z)|z|^{1/2}, elementwise.
pub fn power_normalise(z: &mut [f64]) {
    for v in z.iter_mut() {
        *v = v.signum() * v.abs().sqrt();
        if *v == 0.0 {
            *v = 0.0; // no negative zero
        }
    }
}

/// z/‖z‖₂; a zero vector is left unchanged.
pub fn l2_normalise(z: &mut [f64]) {
    let n = z.iter().map(|v| v * v).sum::<f64>().sqrt();
    if n > 0.0 {
        for v in z.iter_mut() {
            *v /= n;
        }
    }
}
