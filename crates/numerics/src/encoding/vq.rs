//! Histogram encoding / vector quantisation (thesis 2.5.3; Sivic & Zisserman 2003): each
//! descriptor is assigned to its nearest codeword (ties to the lowest index) and the
//! histogram accumulates the descriptor weights, so it sums to 1 with `weights = None` and
//! to Σw otherwise.

use super::{Checked, Encoding, EncodingError, Normalisation, codebook, pool_rows};
use faer::ColRef;
use serde::{Deserialize, Serialize};

/// VQ parameters. Default: no post-normalisation (the raw histogram).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VqParams {
    pub normalise: Normalisation,
}

impl Default for VqParams {
    fn default() -> Self {
        VqParams {
            normalise: Normalisation::NONE,
        }
    }
}

impl Encoding for VqParams {
    fn normalisation(&self) -> Normalisation {
        self.normalise
    }
    /// Each row's weight goes to its nearest codeword (ties to the lowest index).
    fn code(&self, input: &Checked<'_>) -> Result<Vec<f64>, EncodingError> {
        let w = &input.weights;
        let nearest = |h: &mut [f64], row: usize, d: ColRef<'_, f64>| {
            let mut best = 0;
            for a in 1..d.nrows() {
                if d[a] < d[best] {
                    best = a;
                }
            }
            h[best] += w[row];
        };
        let sum = |a: f64, b: f64| a + b;
        Ok(pool_rows(&codebook(input.model), input.x, sum, nearest))
    }
}
