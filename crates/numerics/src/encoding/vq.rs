//! Histogram encoding / vector quantisation (thesis 2.5.3; Sivic & Zisserman 2003): each
//! descriptor is assigned to its nearest codeword (ties to the lowest index) and the
//! histogram accumulates the descriptor weights, so it sums to 1 with `weights = None` and
//! to Σw otherwise.

use super::{Encoding, EncodingError, Normalisation, check_input, codebook};
use crate::dictionary::DictionaryModel;
use crate::dictionary::linalg::{chunks, row_sq_norms, sq_dists_t};
use faer::MatRef;
use rayon::prelude::*;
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
        let cn = row_sq_norms(cb.centres.as_ref());
        let xn = row_sq_norms(x);
        let parts: Vec<Vec<f64>> = chunks(x.nrows())
            .into_par_iter()
            .map(|(s, e)| {
                let d = sq_dists_t(cb.centres.as_ref(), &cn, x.subrows(s, e - s), &xn[s..e]);
                let mut h = vec![0.0; k];
                for i in 0..e - s {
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
            })
            .collect();
        let mut h = vec![0.0; k];
        for p in parts {
            for (a, b) in h.iter_mut().zip(p) {
                *a += b;
            }
        }
        self.normalise.apply(&mut h);
        Ok(h)
    }
}
