//! Which descriptors train the dictionary (thesis 4.2.2: "the first 29 models of each
//! dataset"): the first N models in model-id order, or an explicit list, optionally
//! subsampling each model's rows (seeded, without replacement).

use super::{DictionaryError, invalid};
use crate::rng::Rng;
use faer::{Mat, MatRef};
use serde::{Deserialize, Serialize};

/// The training models: a count (`models = 29`: the first 29 in model-id order) or an
/// explicit list of model indices (`models = [0, 4, 9]`).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum TrainingModels {
    First(usize),
    List(Vec<usize>),
}

/// Training-set selection. Default: the first 29 models, every vertex (thesis 4.2.2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainingParams {
    pub models: TrainingModels,
    /// Keep at most this many rows per model (uniform without replacement, seeded per
    /// model); `None` keeps all. Not from the thesis.
    pub max_points_per_model: Option<usize>,
}

impl Default for TrainingParams {
    fn default() -> Self {
        TrainingParams {
            models: TrainingModels::First(29),
            max_points_per_model: None,
        }
    }
}

impl TrainingParams {
    /// Check every field; the error names it.
    pub fn validate(&self) -> Result<(), DictionaryError> {
        match &self.models {
            TrainingModels::First(0) => return Err(invalid("models", "must be at least 1")),
            TrainingModels::List(l) if l.is_empty() => {
                return Err(invalid("models", "the training list is empty"));
            }
            TrainingModels::List(l) => {
                let mut s = l.clone();
                s.sort_unstable();
                if let Some(w) = s.windows(2).find(|w| w[0] == w[1]) {
                    return Err(invalid("models", format!("model {} listed twice", w[0])));
                }
            }
            _ => {}
        }
        if self.max_points_per_model == Some(0) {
            return Err(invalid("max_points_per_model", "must be at least 1"));
        }
        Ok(())
    }

    /// The model indices selected from `count` models, in the order they are stacked.
    pub fn indices(&self, count: usize) -> Result<Vec<usize>, DictionaryError> {
        self.validate()?;
        match &self.models {
            TrainingModels::First(n) => {
                if *n > count {
                    return Err(DictionaryError::ModelIndex {
                        index: n - 1,
                        count,
                    });
                }
                Ok((0..*n).collect())
            }
            TrainingModels::List(l) => {
                if let Some(&index) = l.iter().find(|&&i| i >= count) {
                    return Err(DictionaryError::ModelIndex { index, count });
                }
                Ok(l.clone())
            }
        }
    }
}

/// Stack the training descriptors: `descriptors[m]` is model m's T_m × D matrix (models in
/// model-id order), `weights[m]` its optional per-row weights. Subsampled rows keep their
/// weights rescaled so each model's total weight is unchanged. Model `m` is subsampled with
/// `Rng::stream(seed, m)`, so the selection of one model does not depend on the others.
pub fn select_training(
    descriptors: &[MatRef<'_, f64>],
    weights: Option<&[&[f64]]>,
    params: &TrainingParams,
    seed: u64,
) -> Result<(Mat<f64>, Option<Vec<f64>>), DictionaryError> {
    if let Some(w) = weights
        && w.len() != descriptors.len()
    {
        return Err(DictionaryError::WeightLength {
            len: w.len(),
            rows: descriptors.len(),
        });
    }
    let mut set = TrainingSet::new(params, descriptors.len(), seed, weights.is_some())?;
    for m in set.models().to_vec() {
        set.add(m, descriptors[m], weights.map(|w| w[m]))?;
    }
    Ok(set.finish())
}

/// The training set built one model at a time ([`select_training`] without holding
/// every model's descriptors): [`TrainingSet::models`] says which models to add, in
/// order; each [`TrainingSet::add`] keeps only that model's selected rows.
pub struct TrainingSet {
    models: Vec<usize>,
    next: usize,
    max_points: Option<usize>,
    seed: u64,
    weighted: bool,
    cols: Option<usize>,
    /// Per added model: its selected rows (a k × D block) and their weights.
    blocks: Vec<(Mat<f64>, Vec<f64>)>,
}

impl TrainingSet {
    /// The selection among `count` models; `weighted`: every model comes with weights.
    pub fn new(
        params: &TrainingParams,
        count: usize,
        seed: u64,
        weighted: bool,
    ) -> Result<Self, DictionaryError> {
        Ok(TrainingSet {
            models: params.indices(count)?,
            next: 0,
            max_points: params.max_points_per_model,
            seed,
            weighted,
            cols: None,
            blocks: Vec::new(),
        })
    }

    /// The models to add, in the order they are stacked.
    pub fn models(&self) -> &[usize] {
        &self.models
    }

    /// Add model `m` (the next of [`TrainingSet::models`]): its T × D descriptors and, for
    /// a weighted set, its T weights.
    pub fn add(
        &mut self,
        m: usize,
        x: MatRef<'_, f64>,
        weights: Option<&[f64]>,
    ) -> Result<(), DictionaryError> {
        if self.models.get(self.next) != Some(&m) {
            return Err(DictionaryError::ModelIndex {
                index: m,
                count: self.models.len(),
            });
        }
        let d = *self.cols.get_or_insert(x.ncols());
        if x.ncols() != d {
            return Err(DictionaryError::DimensionMismatch {
                model: m,
                cols: x.ncols(),
                expected: d,
            });
        }
        let w = match (self.weighted, weights) {
            (true, Some(w)) if w.len() == x.nrows() => Some(w),
            (false, None) => None,
            (_, w) => {
                return Err(DictionaryError::WeightLength {
                    len: w.map_or(0, <[f64]>::len),
                    rows: x.nrows(),
                });
            }
        };
        let keep = self.kept_rows(m, x.nrows());
        let scale = w.map_or(1.0, |w| {
            let all: f64 = w.iter().sum();
            let kept: f64 = keep.iter().map(|&i| w[i]).sum();
            if kept > 0.0 { all / kept } else { 1.0 }
        });
        let block = Mat::from_fn(keep.len(), d, |r, j| x[(keep[r], j)]);
        let bw = w.map_or_else(Vec::new, |w| keep.iter().map(|&i| w[i] * scale).collect());
        self.blocks.push((block, bw));
        self.next += 1;
        Ok(())
    }

    /// Model `m`'s rows to keep (all, or `max_points_per_model` of them, seeded per model).
    fn kept_rows(&self, m: usize, t: usize) -> Vec<usize> {
        match self.max_points {
            Some(cap) if cap < t => {
                let mut rng = Rng::stream(self.seed, m as u64);
                let mut perm: Vec<usize> = (0..t).collect();
                for i in 0..cap {
                    let j = i + rng.below(t - i);
                    perm.swap(i, j);
                }
                let mut k = perm[..cap].to_vec();
                k.sort_unstable();
                k
            }
            _ => (0..t).collect(),
        }
    }

    /// The stacked rows (in model order) and, for a weighted set, their weights.
    pub fn finish(self) -> (Mat<f64>, Option<Vec<f64>>) {
        let n: usize = self.blocks.iter().map(|b| b.0.nrows()).sum();
        let d = self.cols.unwrap_or(0);
        let mut out = Mat::<f64>::zeros(n, d);
        let mut r0 = 0;
        for (b, _) in &self.blocks {
            out.as_mut()
                .submatrix_mut(r0, 0, b.nrows(), d)
                .copy_from(b.as_ref());
            r0 += b.nrows();
        }
        let w = self
            .weighted
            .then(|| self.blocks.into_iter().flat_map(|b| b.1).collect());
        (out, w)
    }
}
