//! The sparse linear policy of MELP: `action = W ((s - mean) / std)`.
//!
//! `W` is `n_actions × n_observations`; a boolean mask of the same shape
//! marks the trainable entries (the paper's Fig. 3). Entries outside the
//! mask keep their initial value (normally 0) through training. The
//! observation shift/scale is the normalizer ARS V2 learns (identity by
//! default).
//!
//! # File format
//! JSON, one object:
//! ```json
//! {"format": "melp-sparse-linear-policy", "version": 1,
//!  "observation_names": ["roll", ...], "action_names": ["a_hr_p", ...],
//!  "weights": [[...], ...],  // n_actions rows of n_observations numbers
//!  "mask": [[true, false, ...], ...],  // same shape, trainable entries
//!  "observation_mean": [...], "observation_std": [...],
//!  "controller_options": {"hip_yaw_in_stance": "neutral"}}
//! ```
//! Numbers are written with enough digits to read back bit for bit.
//! `controller_options` (optional, left out when empty) are the options of
//! the controller the policy was trained with, by name: this crate only
//! keeps them; the robot's controller reads them.

use crate::error::{finite, length, MelpError, Result};
use crate::io;
use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::HashSet;
use std::path::Path;

const FORMAT: &str = "melp-sparse-linear-policy";

/// A sparse linear policy with named observations and actions.
#[derive(Debug, Clone, PartialEq)]
pub struct SparseLinearPolicy {
    weights: DMatrix<f64>,
    mask: DMatrix<bool>,
    observation_names: Vec<String>,
    action_names: Vec<String>,
    observation_mean: DVector<f64>,
    observation_std: DVector<f64>,
    controller_options: ControllerOptions,
}

/// Options of the controller a policy was trained with, by name (JSON values).
pub type ControllerOptions = serde_json::Map<String, serde_json::Value>;

/// The on-disk form of a policy (see the module docs).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PolicyFile {
    pub format: String,
    pub version: u32,
    pub observation_names: Vec<String>,
    pub action_names: Vec<String>,
    pub weights: Vec<Vec<f64>>,
    pub mask: Vec<Vec<bool>>,
    pub observation_mean: Vec<f64>,
    pub observation_std: Vec<f64>,
    #[serde(default, skip_serializing_if = "ControllerOptions::is_empty")]
    pub controller_options: ControllerOptions,
}

fn validate_names(name: &'static str, names: &[String]) -> Result<()> {
    let mut seen = HashSet::new();
    for n in names {
        if n.is_empty() || !seen.insert(n.as_str()) {
            return Err(MelpError::Invalid {
                name,
                message: format!("names must be non-empty and unique, got {n:?}"),
            });
        }
    }
    Ok(())
}

/// Checks a normalization: finite mean, finite std > 0, right length.
fn validate_normalization(mean: &[f64], std: &[f64], n_obs: usize) -> Result<()> {
    length("observation_mean", mean.len(), n_obs)?;
    length("observation_std", std.len(), n_obs)?;
    finite("observation_mean", mean)?;
    finite("observation_std", std)?;
    if let Some(&bad) = std.iter().find(|s| **s <= 0.0) {
        return Err(MelpError::InvalidValue {
            name: "observation_std",
            requirement: "> 0",
            value: bad,
        });
    }
    Ok(())
}

impl SparseLinearPolicy {
    /// A policy from its weights (`n_actions × n_observations`), mask of
    /// trainable entries (same shape) and names, with identity normalization.
    pub fn new(
        weights: DMatrix<f64>,
        mask: DMatrix<bool>,
        observation_names: Vec<String>,
        action_names: Vec<String>,
    ) -> Result<Self> {
        let (n_act, n_obs) = weights.shape();
        if n_act == 0 || n_obs == 0 {
            return Err(MelpError::Shape {
                name: "weights",
                expected: "at least 1 × 1".into(),
                found: format!("{n_act} × {n_obs}"),
            });
        }
        if mask.shape() != weights.shape() {
            return Err(MelpError::Shape {
                name: "mask",
                expected: format!("{n_act} × {n_obs} (the shape of weights)"),
                found: format!("{} × {}", mask.nrows(), mask.ncols()),
            });
        }
        finite("weights", weights.as_slice())?;
        length("observation_names", observation_names.len(), n_obs)?;
        length("action_names", action_names.len(), n_act)?;
        validate_names("observation_names", &observation_names)?;
        validate_names("action_names", &action_names)?;
        Ok(Self {
            weights,
            mask,
            observation_names,
            action_names,
            observation_mean: DVector::zeros(n_obs),
            observation_std: DVector::from_element(n_obs, 1.0),
            controller_options: ControllerOptions::new(),
        })
    }

    /// The options of the controller this policy was trained with (empty:
    /// the controller's defaults).
    pub fn controller_options(&self) -> &ControllerOptions {
        &self.controller_options
    }

    pub fn set_controller_options(&mut self, options: ControllerOptions) {
        self.controller_options = options;
    }

    /// [`Self::controller_options`] as JSON text (an object).
    pub fn controller_options_json(&self) -> String {
        serde_json::Value::Object(self.controller_options.clone()).to_string()
    }

    /// Sets the controller options from JSON text, which must be an object;
    /// anything else is an error that changes nothing.
    pub fn set_controller_options_json(&mut self, text: &str) -> Result<()> {
        match serde_json::from_str(text) {
            Ok(serde_json::Value::Object(options)) => {
                self.controller_options = options;
                Ok(())
            }
            _ => Err(MelpError::Invalid {
                name: "controller_options",
                message: format!("must be a JSON object of options by name, got {text:.80}"),
            }),
        }
    }

    pub fn n_observations(&self) -> usize {
        self.weights.ncols()
    }

    pub fn n_actions(&self) -> usize {
        self.weights.nrows()
    }

    pub fn weights(&self) -> &DMatrix<f64> {
        &self.weights
    }

    pub fn mask(&self) -> &DMatrix<bool> {
        &self.mask
    }

    pub fn observation_names(&self) -> &[String] {
        &self.observation_names
    }

    pub fn action_names(&self) -> &[String] {
        &self.action_names
    }

    pub fn observation_mean(&self) -> &DVector<f64> {
        &self.observation_mean
    }

    pub fn observation_std(&self) -> &DVector<f64> {
        &self.observation_std
    }

    /// Sets the observation normalization `(s - mean) / std`.
    pub fn set_normalization(&mut self, mean: &[f64], std: &[f64]) -> Result<()> {
        validate_normalization(mean, std, self.n_observations())?;
        self.observation_mean = DVector::from_column_slice(mean);
        self.observation_std = DVector::from_column_slice(std);
        Ok(())
    }

    /// Row-major flat indices (`row * n_observations + col`) of the
    /// trainable entries, ascending.
    pub fn trainable_indices(&self) -> Vec<usize> {
        let n_obs = self.n_observations();
        (0..self.n_actions() * n_obs)
            .filter(|i| self.mask[(i / n_obs, i % n_obs)])
            .collect()
    }

    /// The trainable entries, in the order of [`Self::trainable_indices`].
    pub fn parameters(&self) -> Vec<f64> {
        let n_obs = self.n_observations();
        self.trainable_indices()
            .iter()
            .map(|i| self.weights[(i / n_obs, i % n_obs)])
            .collect()
    }

    /// Adds `delta` (one value per trainable entry) to the trainable entries;
    /// the others are untouched.
    /// Nothing changes when a sum overflows to infinity (an error naming
    /// `delta`).
    pub fn add_to_parameters(&mut self, delta: &[f64]) -> Result<()> {
        let indices = self.trainable_indices();
        length("delta", delta.len(), indices.len())?;
        finite("delta", delta)?;
        let n_obs = self.n_observations();
        let mut weights = self.weights.clone();
        for (i, d) in indices.iter().zip(delta) {
            weights[(i / n_obs, i % n_obs)] += d;
        }
        if let Some(i) = weights.iter().position(|w| !w.is_finite()) {
            return Err(MelpError::Invalid {
                name: "delta",
                message: format!("the weight at flat index {i} overflows to infinity"),
            });
        }
        self.weights = weights;
        Ok(())
    }

    /// Replaces the weights, which must keep the entries outside the mask.
    pub fn set_weights(&mut self, weights: DMatrix<f64>) -> Result<()> {
        if weights.shape() != self.weights.shape() {
            return Err(MelpError::Shape {
                name: "weights",
                expected: format!("{} × {}", self.n_actions(), self.n_observations()),
                found: format!("{} × {}", weights.nrows(), weights.ncols()),
            });
        }
        finite("weights", weights.as_slice())?;
        let frozen_changed = weights
            .iter()
            .zip(self.weights.iter())
            .zip(self.mask.iter())
            .any(|((new, old), trainable)| !trainable && new != old);
        if frozen_changed {
            return Err(MelpError::Invalid {
                name: "weights",
                message: "entries outside the mask must keep their values".into(),
            });
        }
        self.weights = weights;
        Ok(())
    }

    /// `W ((s - mean) / std)` for one observation; an action that
    /// overflows to infinity is an error naming `observation`.
    pub fn act(&self, observation: &[f64]) -> Result<Vec<f64>> {
        length("observation", observation.len(), self.n_observations())?;
        finite("observation", observation)?;
        let (mean, std) = (
            self.observation_mean.as_slice(),
            self.observation_std.as_slice(),
        );
        let actions: Vec<f64> = (0..self.n_actions())
            .map(|r| {
                let row: Vec<f64> = self.weights.row(r).iter().copied().collect();
                weighted_sum(&row, observation, mean, std)
            })
            .collect();
        finite_actions("observation", &actions, self.n_actions())?;
        Ok(actions)
    }

    /// The on-disk form.
    pub fn to_file(&self) -> PolicyFile {
        PolicyFile {
            format: FORMAT.into(),
            version: 1,
            observation_names: self.observation_names.clone(),
            action_names: self.action_names.clone(),
            weights: (0..self.n_actions())
                .map(|r| self.weights.row(r).iter().copied().collect())
                .collect(),
            mask: (0..self.n_actions())
                .map(|r| self.mask.row(r).iter().copied().collect())
                .collect(),
            observation_mean: self.observation_mean.as_slice().to_vec(),
            observation_std: self.observation_std.as_slice().to_vec(),
            controller_options: self.controller_options.clone(),
        }
    }

    /// A policy from its on-disk form, validated.
    pub fn from_file(file: PolicyFile) -> Result<Self> {
        if file.format != FORMAT || file.version != 1 {
            return Err(MelpError::Invalid {
                name: "policy file",
                message: format!(
                    "expected format {FORMAT:?} version 1, got {:?} version {}",
                    file.format, file.version
                ),
            });
        }
        let n_act = file.weights.len();
        let n_obs = file.weights.first().map_or(0, Vec::len);
        let rectangular =
            |rows: &[Vec<_>]| rows.len() == n_act && rows.iter().all(|r| r.len() == n_obs);
        if !rectangular(&file.weights)
            || !file
                .mask
                .iter()
                .map(|r| r.len())
                .eq(file.weights.iter().map(Vec::len))
        {
            return Err(MelpError::Shape {
                name: "policy file weights/mask",
                expected: format!("{n_act} rows of {n_obs}, the same for both"),
                found: "rows of different lengths".into(),
            });
        }
        let weights = DMatrix::from_fn(n_act, n_obs, |r, c| file.weights[r][c]);
        let mask = DMatrix::from_fn(n_act, n_obs, |r, c| file.mask[r][c]);
        let mut policy = Self::new(weights, mask, file.observation_names, file.action_names)?;
        policy.set_normalization(&file.observation_mean, &file.observation_std)?;
        policy.controller_options = file.controller_options;
        Ok(policy)
    }

    /// JSON text of the on-disk form.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(&self.to_file()).expect("a policy file always serializes")
    }

    /// Writes the policy atomically to `path`, after checking that the file
    /// reads back as this policy (a file that cannot be loaded never
    /// replaces a good one).
    pub fn save(&self, path: &Path) -> Result<()> {
        let json = self.to_json();
        let back = parse_policy_file(&json).and_then(Self::from_file);
        if back.as_ref() != Ok(self) {
            return Err(MelpError::Invalid {
                name: "policy",
                message: "the state does not survive a round trip through JSON; not saved".into(),
            });
        }
        io::write_atomic(path, &json)
    }

    /// Reads a policy written by [`Self::save`].
    pub fn load(path: &Path) -> Result<Self> {
        let text = io::read(path)?;
        Self::from_file(io::parse(path, &text)?).map_err(|e| io::invalid(path, e))
    }
}

/// One action: `Σ_c row[c] ((s[c] - mean[c]) / std[c])`, summed in column
/// order. Every policy evaluation (single, batch, controller) goes through
/// it, so they agree bit for bit.
pub fn weighted_sum(row: &[f64], observation: &[f64], mean: &[f64], std: &[f64]) -> f64 {
    row.iter()
        .zip(observation)
        .zip(mean.iter().zip(std))
        .map(|((w, s), (m, d))| w * ((s - m) / d))
        .sum()
}

/// `Ok(())` when every action (rows of `n_actions`) is finite; else an error
/// naming the input `name` that made it overflow.
fn finite_actions(name: &'static str, actions: &[f64], n_actions: usize) -> Result<()> {
    match actions.iter().position(|a| !a.is_finite()) {
        None => Ok(()),
        Some(i) => Err(MelpError::Invalid {
            name,
            message: format!(
                "W ((s - mean) / std) overflows to {} at row {}, action {}",
                actions[i],
                i / n_actions.max(1),
                i % n_actions.max(1)
            ),
        }),
    }
}

/// Parses the JSON text of a policy file (not yet validated: see
/// [`SparseLinearPolicy::from_file`]).
pub fn parse_policy_file(text: &str) -> Result<PolicyFile> {
    serde_json::from_str(text).map_err(|e| MelpError::Invalid {
        name: "policy file",
        message: e.to_string(),
    })
}

/// `B` different policies applied to `B` observations in one parallel call:
/// `actions[b] = W_b ((observations[b] - mean) / std)`.
///
/// `weights` holds `B` row-major `n_actions × n_observations` matrices back
/// to back, `observations` `B` rows of `n_observations`; the result holds
/// `B` rows of `n_actions`. Each row is computed alone, so the result does
/// not depend on the thread count.
pub fn act_batch(
    weights: &[f64],
    observations: &[f64],
    n_observations: usize,
    mean: &[f64],
    std: &[f64],
) -> Result<Vec<f64>> {
    if n_observations == 0 || !observations.len().is_multiple_of(n_observations) {
        return Err(MelpError::Shape {
            name: "observations",
            expected: format!("B × {n_observations}"),
            found: format!("{} values", observations.len()),
        });
    }
    let batch = observations.len() / n_observations;
    let per_policy = weights.len().checked_div(batch).unwrap_or(0);
    if per_policy == 0
        || !per_policy.is_multiple_of(n_observations)
        || per_policy * batch != weights.len()
    {
        return Err(MelpError::Shape {
            name: "weights",
            expected: format!("{batch} × n_actions × {n_observations}"),
            found: format!("{} values", weights.len()),
        });
    }
    finite("weights", weights)?;
    finite("observations", observations)?;
    validate_normalization(mean, std, n_observations)?;
    let n_actions = per_policy / n_observations;
    let mut actions = vec![0.0; batch * n_actions];
    actions
        .par_chunks_mut(n_actions)
        .zip(weights.par_chunks(per_policy))
        .zip(observations.par_chunks(n_observations))
        .for_each(|((action, w), s)| {
            for (a, row) in action.iter_mut().zip(w.chunks(n_observations)) {
                *a = weighted_sum(row, s, mean, std);
            }
        });
    finite_actions("observations", &actions, n_actions)?;
    Ok(actions)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(prefix: &str, n: usize) -> Vec<String> {
        (0..n).map(|i| format!("{prefix}{i}")).collect()
    }

    fn policy() -> SparseLinearPolicy {
        let weights = DMatrix::from_fn(2, 3, |r, c| (r * 3 + c) as f64);
        let mask = DMatrix::from_fn(2, 3, |r, c| (r + c) % 2 == 0);
        SparseLinearPolicy::new(weights, mask, names("s", 3), names("a", 2)).unwrap()
    }

    #[test]
    fn act_is_the_matrix_vector_product() {
        assert_eq!(policy().act(&[1.0, 2.0, 3.0]).unwrap(), vec![8.0, 26.0]);
    }

    #[test]
    fn updates_touch_masked_entries_only() {
        let mut p = policy();
        let before = p.weights().clone();
        p.add_to_parameters(&[1.0, 1.0, 1.0]).unwrap();
        for r in 0..2 {
            for c in 0..3 {
                let changed = p.weights()[(r, c)] != before[(r, c)];
                assert_eq!(changed, p.mask()[(r, c)]);
            }
        }
    }

    #[test]
    fn file_round_trip_is_exact() {
        let mut p = policy();
        p.add_to_parameters(&[0.1, 1.0 / 3.0, -2e-17]).unwrap();
        p.set_normalization(&[0.5, 0.25, 1e-3], &[1.5, 2.0 / 3.0, 7.0])
            .unwrap();
        let back =
            SparseLinearPolicy::from_file(serde_json::from_str(&p.to_json()).unwrap()).unwrap();
        assert_eq!(p, back);
    }

    #[test]
    fn controller_options_round_trip_and_are_left_out_when_empty() {
        let mut p = policy();
        assert!(!p.to_json().contains("controller_options"));
        let mut options = ControllerOptions::new();
        options.insert("hip_yaw_in_stance".into(), "neutral".into());
        p.set_controller_options(options.clone());
        let back =
            SparseLinearPolicy::from_file(serde_json::from_str(&p.to_json()).unwrap()).unwrap();
        assert_eq!(back.controller_options(), &options);
        assert_eq!(p, back);
    }

    #[test]
    fn batch_matches_single_policies() {
        let p = policy();
        let w: Vec<f64> = p.to_file().weights.concat();
        let weights = [w.clone(), w.iter().map(|x| -x).collect()].concat();
        let obs = [1.0, 2.0, 3.0, 1.0, 0.0, 0.0];
        let out = act_batch(&weights, &obs, 3, &[0.0; 3], &[1.0; 3]).unwrap();
        assert_eq!(out, vec![8.0, 26.0, 0.0, -3.0]);
        assert!(act_batch(&weights[1..], &obs, 3, &[0.0; 3], &[1.0; 3]).is_err());
    }

    #[test]
    fn overflowing_actions_and_updates_are_errors_that_change_nothing() {
        let mut p = policy();
        let error = p.act(&[1e308, 1e308, 1e308]).unwrap_err();
        assert!(error.to_string().contains("observation"), "{error}");
        let w: Vec<f64> = p.to_file().weights.concat();
        let error = act_batch(&w, &[1e308, 1e308, 1e308], 3, &[0.0; 3], &[1.0; 3]).unwrap_err();
        assert!(error.to_string().contains("observations"), "{error}");
        let before = p.clone();
        assert!(p.add_to_parameters(&[f64::MAX, f64::MAX, 1.0]).is_ok());
        let after_first = p.clone();
        let error = p.add_to_parameters(&[f64::MAX, 0.0, 0.0]).unwrap_err();
        assert!(error.to_string().contains("delta"), "{error}");
        assert_eq!(p, after_first);
        assert_ne!(p, before);
    }

    #[test]
    fn bad_shapes_and_values_are_rejected() {
        let p = policy();
        assert!(p
            .act(&[1.0])
            .unwrap_err()
            .to_string()
            .contains("observation"));
        assert!(p
            .act(&[1.0, f64::NAN, 0.0])
            .unwrap_err()
            .to_string()
            .contains("observation"));
        let bad_mask = SparseLinearPolicy::new(
            DMatrix::zeros(2, 3),
            DMatrix::from_element(3, 2, true),
            names("s", 3),
            names("a", 2),
        );
        assert!(bad_mask.unwrap_err().to_string().contains("mask"));
    }
}
