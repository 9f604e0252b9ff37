//! Histogram encoding / vector quantisation (thesis 2.5.3; Sivic & Zisserman 2003): each
//! descriptor is assigned to its nearest codeword (ties to the lowest index) and the
//! histogram accumulates the descriptor weights, so it sums to 1 with `weights = None` and
//! to Σw otherwise.

use super::{Encoding, EncodingError, Normalisation, check_input, codebook, pool_chunks};
use crate::dictionary::DictionaryModel;
use faer::MatRef;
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

impl VqParams {
    pub fn validate(&self) -> Result<(), EncodingError> {
        Ok(())
    }
}

impl Encoding for VqParams {
    fn output_len(&self, model: &DictionaryModel) -> Result<usize, EncodingError> {
        Ok(model.size())
    }
    fn encode(
        &self,
        model: &DictionaryModel,
        x: MatRef<'_, f64>,
        weights: Option<&[f64]>,
    ) -> Result<Vec<f64>, EncodingError> {
        let (w, _) = check_input(model, x, weights)?;
        let cb = codebook(model);
        let k = cb.centres.nrows();
        let per_chunk = |s: usize, d: MatRef<'_, f64>| {
            let mut h = vec![0.0; k];
            for i in 0..d.ncols() {
                let col = d.col(i);
                let mut best = 0;
                for a in 1..k {
                    if col[a] < col[best] {
                        best = a;
                    }
                }
                h[best] += w[s + i];
            }
            h
        };
        let mut h = pool_chunks(cb.centres.as_ref(), x, per_chunk, |a, b| a + b);
        self.normalise.apply(&mut h);
        Ok(h)
    }
}
