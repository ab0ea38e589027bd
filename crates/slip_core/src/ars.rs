//! Augmented Random Search (Mania, Guy & Recht, 2018), restricted to the
//! trainable entries of a [`SparseLinearPolicy`].
//!
//! One iteration, driven by any rollout engine through ask/tell:
//! 1. [`Ars::ask`]: sample `N` directions `δ_k` (zero outside the mask) and
//!    return the `2N` policies `W + ν δ_k` (rows `0..N`) and `W − ν δ_k`
//!    (rows `N..2N`), to be evaluated with [`Ars::normalization`];
//! 2. the engine evaluates them and calls [`Ars::tell`] with the `2N`
//!    returns (and, for V2, the statistics of the observations it saw);
//! 3. `tell` sorts directions by `max(r+, r−)`, keeps the top `b`, and steps
//!    `W += α / (b σ_R) Σ_k (r+_k − r−_k) δ_k` with `σ_R` the standard
//!    deviation of the `2b` returns kept; then merges the observation
//!    statistics into the running normalizer.
//!
//! V1 uses raw observations; V2 normalizes them by the running mean and
//! standard deviation (Welford). `b = N` gives ARS V1/V2, `b < N` the
//! top-b variants V1-t/V2-t.
//!
//! Randomness is counter-based: `δ_k[i]` is a pure function of
//! `(seed, iteration, k, i)`, so results depend neither on the thread count
//! nor on evaluation order, and the full state is `(W, normalizer,
//! iteration, seed)`.
//!
//! # Bounds and failures
//! `N <= MAX_DIRECTIONS`, the `2N` matrices of one [`Ars::ask`] hold at most
//! [`MAX_ASK_VALUES`] numbers, and [`RunningStats`] at most
//! [`MAX_DIMENSION`] components. Every mutation validates first: a `tell`
//! or `push` that fails (bad shapes, non-finite values, or finite ones whose
//! statistics or update overflow `f64`) changes nothing, so the state is
//! always finite and [`Ars::save`] always writes a file that loads.

use crate::error::{at_most, finite, length, positive, MelpError, Result};
use crate::io;
use crate::policy::{PolicyFile, SparseLinearPolicy};
use serde::{Deserialize, Serialize};
use std::path::Path;

const FORMAT: &str = "melp-ars";

/// Directions one iteration may sample (`N`).
pub const MAX_DIRECTIONS: usize = 100_000;

/// Numbers the `2N` perturbed matrices of one [`Ars::ask`] may hold
/// (`2 N n_actions n_observations`): 128 MiB of `f64`.
pub const MAX_ASK_VALUES: usize = 1 << 24;

/// Components a [`RunningStats`] may have.
pub const MAX_DIMENSION: usize = 1 << 20;

/// Which ARS variant.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ArsVersion {
    /// Raw observations.
    V1,
    /// Observations normalized by the running mean and standard deviation.
    V2,
}

/// Hyper-parameters of ARS.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ArsConfig {
    pub version: ArsVersion,
    /// Directions sampled per iteration (`N`).
    pub n_directions: usize,
    /// Directions kept for the update (`b <= N`).
    pub top_directions: usize,
    /// Step size `α`.
    pub step_size: f64,
    /// Exploration noise `ν` (standard deviation of the perturbation).
    pub noise: f64,
    /// Seed of the counter-based RNG.
    pub seed: u64,
    /// Observation indices never normalized (e.g. a constant bias input).
    pub unnormalized: Vec<usize>,
}

impl ArsConfig {
    fn validate(&self, n_observations: usize, n_weights: usize) -> Result<()> {
        if self.n_directions == 0 {
            return Err(MelpError::InvalidValue {
                name: "n_directions",
                requirement: ">= 1",
                value: 0.0,
            });
        }
        let n = self.n_directions as f64;
        at_most("n_directions", "n_directions", n, MAX_DIRECTIONS)?;
        at_most(
            "n_directions",
            "values asked (2 n_directions n_actions n_observations)",
            2.0 * n * n_weights as f64,
            MAX_ASK_VALUES,
        )?;
        if self.top_directions == 0 || self.top_directions > self.n_directions {
            return Err(MelpError::InvalidValue {
                name: "top_directions",
                requirement: "between 1 and n_directions",
                value: self.top_directions as f64,
            });
        }
        positive("step_size", self.step_size)?;
        positive("noise", self.noise)?;
        if let Some(&bad) = self.unnormalized.iter().find(|&&i| i >= n_observations) {
            return Err(MelpError::Invalid {
                name: "unnormalized",
                message: format!(
                    "observation index {bad} out of range for {n_observations} observations"
                ),
            });
        }
        Ok(())
    }
}

/// Running mean and variance of observations (Welford), mergeable (Chan et
/// al.) so that partial statistics from parallel rollouts combine exactly
/// as if pushed one by one (up to rounding).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunningStats {
    pub count: u64,
    pub mean: Vec<f64>,
    /// Sum of squared deviations from the mean.
    pub m2: Vec<f64>,
}

impl RunningStats {
    /// Empty statistics of `dim` components (see [`Self::checked`] for a
    /// `dim` that comes from input).
    pub fn new(dim: usize) -> Self {
        Self {
            count: 0,
            mean: vec![0.0; dim],
            m2: vec![0.0; dim],
        }
    }

    /// [`Self::new`], with `dim <= MAX_DIMENSION` checked first.
    pub fn checked(dim: usize) -> Result<Self> {
        at_most("dim", "dim", dim as f64, MAX_DIMENSION)?;
        Ok(Self::new(dim))
    }

    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    /// Adds one observation. Nothing changes on error, including when the
    /// running variance of finite values would overflow `f64`.
    pub fn push(&mut self, observation: &[f64]) -> Result<()> {
        length("observation", observation.len(), self.dim())?;
        finite("observation", observation)?;
        let count = self.count.checked_add(1).ok_or(MelpError::Invalid {
            name: "observation",
            message: "the count of observations is at its maximum".into(),
        })?;
        let n = count as f64;
        let mut mean = self.mean.clone();
        let mut m2 = self.m2.clone();
        for ((mean, m2), x) in mean.iter_mut().zip(&mut m2).zip(observation) {
            let delta = x - *mean;
            *mean += delta / n;
            *m2 += delta * (x - *mean);
        }
        self.commit("observation", count, mean, m2)
    }

    /// Adds every observation of another set of statistics; nothing changes
    /// on error.
    pub fn merge(&mut self, other: &RunningStats) -> Result<()> {
        length("observation statistics", other.dim(), self.dim())?;
        other.validate("observation statistics")?;
        if other.count == 0 {
            return Ok(());
        }
        let count = self
            .count
            .checked_add(other.count)
            .ok_or(MelpError::Invalid {
                name: "observation statistics",
                message: "the merged count overflows u64".into(),
            })?;
        let (na, nb) = (self.count as f64, other.count as f64);
        let n = na + nb;
        let mut mean = self.mean.clone();
        let mut m2 = self.m2.clone();
        for i in 0..self.dim() {
            let delta = other.mean[i] - mean[i];
            mean[i] += delta * nb / n;
            m2[i] += other.m2[i] + delta * delta * na * nb / n;
        }
        self.commit("observation statistics", count, mean, m2)
    }

    /// Replaces the state by a candidate that is finite, else an error
    /// naming the input `name` that made it overflow.
    fn commit(
        &mut self,
        name: &'static str,
        count: u64,
        mean: Vec<f64>,
        m2: Vec<f64>,
    ) -> Result<()> {
        if !mean.iter().chain(&m2).all(|v| v.is_finite()) {
            return Err(MelpError::Invalid {
                name,
                message: "the running mean or variance overflows f64 (values too large)".into(),
            });
        }
        self.count = count;
        self.mean = mean;
        self.m2 = m2;
        Ok(())
    }

    /// `Ok(())` for statistics as [`Self::push`] and [`Self::merge`] leave
    /// them: as many `m2` as `mean` components, all finite, `m2 >= 0`, and
    /// all zero before the first observation.
    pub fn validate(&self, name: &'static str) -> Result<()> {
        length(name, self.m2.len(), self.dim())?;
        at_most(name, "dim", self.dim() as f64, MAX_DIMENSION)?;
        finite(name, &self.mean)?;
        finite(name, &self.m2)?;
        if let Some(&bad) = self.m2.iter().find(|v| **v < 0.0) {
            return Err(MelpError::InvalidValue {
                name,
                requirement: "a sum of squares >= 0",
                value: bad,
            });
        }
        if self.count == 0 && self.mean.iter().chain(&self.m2).any(|v| *v != 0.0) {
            return Err(MelpError::Invalid {
                name,
                message: "statistics of no observation must be all zero".into(),
            });
        }
        Ok(())
    }

    /// Population variance of each component (0 before any observation).
    pub fn variance(&self) -> Vec<f64> {
        let n = self.count.max(1) as f64;
        self.m2.iter().map(|m2| m2 / n).collect()
    }
}

/// SplitMix64's output function: a bijective 64-bit mixer.
fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// Two independent 64-bit words that are a pure function of the key.
fn hashed(seed: u64, iteration: u64, direction: u64, index: u64) -> (u64, u64) {
    const GOLDEN: u64 = 0x9e37_79b9_7f4a_7c15;
    let key = mix(mix(mix(seed.wrapping_add(GOLDEN)) ^ iteration.wrapping_mul(GOLDEN)) ^ direction);
    let lane = |l: u64| mix(key ^ mix(index.wrapping_mul(2).wrapping_add(l).wrapping_add(GOLDEN)));
    (lane(0), lane(1))
}

/// A uniform draw in (0, 1) (never 0 or 1) from 53 random bits.
fn unit(bits: u64) -> f64 {
    ((bits >> 11) as f64 + 0.5) * (1.0 / (1u64 << 53) as f64)
}

/// A uniform draw in (0, 1) that is a pure function of its key.
pub fn uniform(seed: u64, iteration: u64, direction: u64, index: u64) -> f64 {
    unit(hashed(seed, iteration, direction, index).0)
}

/// A standard normal draw (Box–Muller) that is a pure function of its key.
pub fn gaussian(seed: u64, iteration: u64, direction: u64, index: u64) -> f64 {
    let (a, b) = hashed(seed, iteration, direction, index);
    (-2.0 * unit(a).ln()).sqrt() * (std::f64::consts::TAU * unit(b)).cos()
}

/// The observation shift and scale a policy is evaluated with.
#[derive(Debug, Clone, PartialEq)]
pub struct Normalization {
    pub mean: Vec<f64>,
    pub std: Vec<f64>,
}

/// What one update did.
#[derive(Debug, Clone, PartialEq)]
pub struct UpdateReport {
    /// Iteration just completed (0-based).
    pub iteration: u64,
    /// Mean and maximum of the `2N` returns.
    pub mean_return: f64,
    pub max_return: f64,
    /// `σ_R` of the `2b` returns kept (the step is skipped when it is 0).
    pub reward_std: f64,
    /// Euclidean norm of the change of the trainable weights.
    pub step_norm: f64,
}

/// The ARS optimizer: the policy, the normalizer and the iteration count.
#[derive(Debug, Clone, PartialEq)]
pub struct Ars {
    config: ArsConfig,
    policy: SparseLinearPolicy,
    stats: RunningStats,
    iteration: u64,
}

/// The on-disk form of an [`Ars`] state: JSON, exact round trip.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct ArsFile {
    format: String,
    version: u32,
    config: ArsConfig,
    policy: PolicyFile,
    stats: RunningStats,
    iteration: u64,
}

impl Ars {
    /// Starts ARS from `policy` (its weights are the initial `W`; its own
    /// normalization is ignored: ARS owns the normalizer).
    pub fn new(policy: SparseLinearPolicy, config: ArsConfig) -> Result<Self> {
        let n_weights = policy.n_actions() * policy.n_observations();
        config.validate(policy.n_observations(), n_weights)?;
        if policy.trainable_indices().is_empty() {
            return Err(MelpError::Invalid {
                name: "policy",
                message: "the mask has no trainable entry".into(),
            });
        }
        let n_obs = policy.n_observations();
        let mut policy = policy;
        policy.set_normalization(&vec![0.0; n_obs], &vec![1.0; n_obs])?;
        Ok(Self {
            config,
            policy,
            stats: RunningStats::new(n_obs),
            iteration: 0,
        })
    }

    pub fn config(&self) -> &ArsConfig {
        &self.config
    }

    pub fn iteration(&self) -> u64 {
        self.iteration
    }

    pub fn stats(&self) -> &RunningStats {
        &self.stats
    }

    /// The direction `δ_k` of this iteration, over the trainable entries.
    fn direction(&self, k: usize, indices: &[usize]) -> Vec<f64> {
        let c = &self.config;
        indices
            .iter()
            .map(|&i| gaussian(c.seed, self.iteration, k as u64, i as u64))
            .collect()
    }

    /// The `2N` perturbed weight matrices of this iteration, row-major and
    /// back to back: `W + ν δ_k` for `k < N`, then `W − ν δ_k`; an error
    /// naming `noise` when one of them overflows `f64`.
    pub fn ask(&self) -> Result<Vec<f64>> {
        let indices = self.policy.trainable_indices();
        let n = self.config.n_directions;
        let base: Vec<f64> = self.policy.to_file().weights.concat();
        let mut out = Vec::with_capacity(2 * n * base.len());
        let directions: Vec<Vec<f64>> = (0..n).map(|k| self.direction(k, &indices)).collect();
        for sign in [1.0, -1.0] {
            for delta in &directions {
                let mut w = base.clone();
                for (&i, d) in indices.iter().zip(delta) {
                    w[i] += sign * self.config.noise * d;
                }
                out.extend(w);
            }
        }
        if let Some(i) = out.iter().position(|w| !w.is_finite()) {
            return Err(MelpError::Invalid {
                name: "noise",
                message: format!(
                    "W ± noise δ overflows f64 at value {i} (noise = {})",
                    self.config.noise
                ),
            });
        }
        Ok(out)
    }

    /// The normalization the asked policies are to be evaluated with:
    /// identity for V1; for V2 the running mean and standard deviation
    /// (a standard deviation below 1e-8, or no data yet, counts as 1),
    /// identity on the `unnormalized` observations.
    pub fn normalization(&self) -> Normalization {
        let n_obs = self.policy.n_observations();
        let mut mean = vec![0.0; n_obs];
        let mut std = vec![1.0; n_obs];
        if self.config.version == ArsVersion::V2 && self.stats.count > 0 {
            for (i, var) in self.stats.variance().into_iter().enumerate() {
                if self.config.unnormalized.contains(&i) {
                    continue;
                }
                mean[i] = self.stats.mean[i];
                let s = var.sqrt();
                std[i] = if s < 1e-8 { 1.0 } else { s };
            }
        }
        Normalization { mean, std }
    }

    /// Updates `W` from the returns of the policies of [`Self::ask`]
    /// (`returns[k]` for `W + ν δ_k`, `returns[N + k]` for `W − ν δ_k`), then
    /// merges `observations` (statistics of the states visited during the
    /// rollouts) into the normalizer, and moves to the next iteration.
    ///
    /// Validates everything first and changes nothing on error: returns or
    /// observations whose statistics, update or report overflow `f64` are
    /// rejected before they enter the state.
    pub fn tell(
        &mut self,
        returns: &[f64],
        observations: Option<&RunningStats>,
    ) -> Result<UpdateReport> {
        let n = self.config.n_directions;
        length("returns", returns.len(), 2 * n)?;
        finite("returns", returns)?;
        let mut stats = self.stats.clone();
        if let Some(o) = observations {
            length("observations", o.dim(), self.policy.n_observations())?;
            stats.merge(o).map_err(|e| rename(e, "observations"))?;
        }
        let iteration = self.iteration.checked_add(1).ok_or(MelpError::Invalid {
            name: "ARS state",
            message: "the iteration count is at its maximum".into(),
        })?;
        let (plus, minus) = returns.split_at(n);
        let mut order: Vec<usize> = (0..n).collect();
        // Best first by max(r+, r−); ties keep the lower index.
        order.sort_by(|&a, &b| {
            plus[b]
                .max(minus[b])
                .total_cmp(&plus[a].max(minus[a]))
                .then(a.cmp(&b))
        });
        let kept = &order[..self.config.top_directions];
        let kept_returns: Vec<f64> = kept.iter().flat_map(|&k| [plus[k], minus[k]]).collect();
        let reward_std = population_std(&kept_returns);
        let indices = self.policy.trainable_indices();
        let mut step = vec![0.0; indices.len()];
        let mut policy = self.policy.clone();
        if reward_std > 0.0 {
            let scale = self.config.step_size / (self.config.top_directions as f64 * reward_std);
            for &k in kept {
                let weight = scale * (plus[k] - minus[k]);
                for (s, d) in step.iter_mut().zip(self.direction(k, &indices)) {
                    *s += weight * d;
                }
            }
            policy
                .add_to_parameters(&step)
                .map_err(|e| rename(e, "returns"))?;
        }
        let report = UpdateReport {
            iteration: self.iteration,
            mean_return: returns.iter().sum::<f64>() / returns.len() as f64,
            max_return: returns.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            reward_std,
            step_norm: step.iter().map(|s| s * s).sum::<f64>().sqrt(),
        };
        let summary = [report.mean_return, report.reward_std, report.step_norm];
        if !summary.iter().all(|v| v.is_finite()) {
            return Err(MelpError::Invalid {
                name: "returns",
                message: format!(
                    "their mean, standard deviation or the step overflows f64 \
                     (mean {}, std {}, step norm {}): returns too large",
                    report.mean_return, report.reward_std, report.step_norm
                ),
            });
        }
        self.policy = policy;
        self.stats = stats;
        self.iteration = iteration;
        Ok(report)
    }

    /// The current policy, with the current normalization built in.
    pub fn policy(&self) -> SparseLinearPolicy {
        let Normalization { mean, std } = self.normalization();
        let mut policy = self.policy.clone();
        policy
            .set_normalization(&mean, &std)
            .expect("the normalization of ARS is always valid");
        policy
    }

    /// JSON text of the full state.
    pub fn to_json(&self) -> String {
        let file = ArsFile {
            format: FORMAT.into(),
            version: 1,
            config: self.config.clone(),
            policy: self.policy.to_file(),
            stats: self.stats.clone(),
            iteration: self.iteration,
        };
        serde_json::to_string_pretty(&file).expect("an ARS state always serializes")
    }

    /// The state saved by [`Self::to_json`], validated.
    pub fn from_json(text: &str) -> Result<Self> {
        let file: ArsFile = serde_json::from_str(text).map_err(|e| MelpError::Invalid {
            name: "ARS state",
            message: e.to_string(),
        })?;
        Self::from_file(file).map_err(|e| rename(e, "ARS state"))
    }

    fn from_file(file: ArsFile) -> Result<Self> {
        if file.format != FORMAT || file.version != 1 {
            return Err(MelpError::Invalid {
                name: "ARS state",
                message: format!(
                    "expected format {FORMAT:?} version 1, got {:?} version {}",
                    file.format, file.version
                ),
            });
        }
        let mut ars = Self::new(SparseLinearPolicy::from_file(file.policy)?, file.config)?;
        length(
            "ARS state stats",
            file.stats.dim(),
            ars.policy.n_observations(),
        )?;
        file.stats.validate("ARS state stats")?;
        ars.stats = file.stats;
        ars.iteration = file.iteration;
        Ok(ars)
    }

    /// Writes the full state atomically to `path`, after checking that the
    /// file reads back as this state: a file that cannot be loaded never
    /// replaces the last good checkpoint.
    pub fn save(&self, path: &Path) -> Result<()> {
        let json = self.to_json();
        if Self::from_json(&json).as_ref() != Ok(self) {
            return Err(MelpError::Invalid {
                name: "ARS state",
                message: "the state does not survive a round trip through JSON; not saved".into(),
            });
        }
        io::write_atomic(path, &json)
    }

    /// Restores a state written by [`Self::save`]; it continues bit for bit.
    pub fn load(path: &Path) -> Result<Self> {
        let text = io::read(path)?;
        Self::from_file(io::parse(path, &text)?).map_err(|e| io::invalid(path, e))
    }
}

/// `error` about the argument `name` (the name a caller knows it by).
fn rename(error: MelpError, name: &'static str) -> MelpError {
    MelpError::Invalid {
        name,
        message: error.to_string(),
    }
}

fn population_std(values: &[f64]) -> f64 {
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    (values.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DMatrix;

    fn policy() -> SparseLinearPolicy {
        let names = |p: &str, n: usize| (0..n).map(|i| format!("{p}{i}")).collect();
        let mask = DMatrix::from_fn(2, 4, |r, c| (r + c) % 2 == 0 || c == 3);
        SparseLinearPolicy::new(DMatrix::zeros(2, 4), mask, names("s", 4), names("a", 2)).unwrap()
    }

    fn config(version: ArsVersion) -> ArsConfig {
        ArsConfig {
            version,
            n_directions: 6,
            top_directions: 3,
            step_size: 0.05,
            noise: 0.1,
            seed: 7,
            unnormalized: vec![3],
        }
    }

    /// A toy objective: reach a target matrix.
    fn returns_of(weights: &[f64], n: usize) -> Vec<f64> {
        let target = [1.0, 0.0, -1.0, 0.5, 0.0, 2.0, 0.0, -0.5];
        weights
            .chunks(8)
            .take(2 * n)
            .map(|w| {
                -w.iter()
                    .zip(target)
                    .map(|(a, b)| (a - b).powi(2))
                    .sum::<f64>()
            })
            .collect()
    }

    fn run(ars: &mut Ars, iterations: usize) {
        for _ in 0..iterations {
            let weights = ars.ask().unwrap();
            let r = returns_of(&weights, ars.config().n_directions);
            let mut stats = RunningStats::new(4);
            stats
                .push(&[1.0, ars.iteration() as f64, -2.0, 1.0])
                .unwrap();
            stats.push(&[0.5, 2.0, 0.0, 1.0]).unwrap();
            ars.tell(&r, Some(&stats)).unwrap();
        }
    }

    #[test]
    fn ars_improves_a_quadratic_and_keeps_masked_out_entries() {
        let mut ars = Ars::new(policy(), config(ArsVersion::V1)).unwrap();
        let start = returns_of(&ars.policy().to_file().weights.concat(), 1)[0];
        run(&mut ars, 200);
        let end = returns_of(&ars.policy().to_file().weights.concat(), 1)[0];
        assert!(end > start * 0.2, "{start} -> {end}");
        let p = ars.policy();
        for r in 0..2 {
            for c in 0..4 {
                if !p.mask()[(r, c)] {
                    assert_eq!(p.weights()[(r, c)], 0.0);
                }
            }
        }
    }

    #[test]
    fn save_restore_mid_run_continues_identically() {
        let mut a = Ars::new(policy(), config(ArsVersion::V2)).unwrap();
        run(&mut a, 5);
        let mut b = Ars::from_json(&a.to_json()).unwrap();
        assert_eq!(a, b);
        run(&mut a, 5);
        run(&mut b, 5);
        assert_eq!(a, b);
    }

    #[test]
    fn merged_statistics_equal_sequential_pushes() {
        let rows: Vec<[f64; 3]> = (0..50)
            .map(|i| [i as f64, (i * i) as f64 * 0.1, (i as f64).sin()])
            .collect();
        let mut sequential = RunningStats::new(3);
        rows.iter().for_each(|r| sequential.push(r).unwrap());
        let mut merged = RunningStats::new(3);
        for chunk in rows.chunks(7) {
            let mut part = RunningStats::new(3);
            chunk.iter().for_each(|r| part.push(r).unwrap());
            merged.merge(&part).unwrap();
        }
        assert_eq!(merged.count, sequential.count);
        for i in 0..3 {
            assert!(
                (merged.mean[i] - sequential.mean[i]).abs()
                    <= 1e-12 * sequential.mean[i].abs().max(1.0)
            );
            assert!(
                (merged.m2[i] - sequential.m2[i]).abs() <= 1e-10 * sequential.m2[i].abs().max(1.0)
            );
        }
    }

    #[test]
    fn gaussian_draws_have_unit_variance() {
        let draws: Vec<f64> = (0..20_000).map(|i| gaussian(1, 2, 3, i)).collect();
        let mean = draws.iter().sum::<f64>() / draws.len() as f64;
        let var = draws.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / draws.len() as f64;
        assert!(
            mean.abs() < 0.03 && (var - 1.0).abs() < 0.05,
            "{mean} {var}"
        );
    }

    #[test]
    fn overflowing_observations_and_returns_are_rejected_and_change_nothing() {
        let mut ars = Ars::new(policy(), config(ArsVersion::V2)).unwrap();
        run(&mut ars, 2);
        let before = ars.clone();
        let mut huge = RunningStats::new(4);
        huge.push(&[1e308, -1e308, 1e308, 0.0]).unwrap();
        huge.push(&[-1e308, 1e308, -1e308, 0.0]).unwrap_err();
        assert_eq!(huge.count, 1, "a failed push must not count");
        let error = ars.tell(&[0.0; 12], Some(&huge)).unwrap_err();
        assert!(error.to_string().contains("observations"), "{error}");
        assert_eq!(ars, before);
        let mut returns = [0.0; 12];
        returns[0] = 1e308;
        returns[6] = -1e308;
        let error = ars.tell(&returns, None).unwrap_err();
        assert!(error.to_string().contains("returns"), "{error}");
        assert_eq!(ars, before);
        run(&mut ars, 1);
        let path = std::env::temp_dir().join(format!("melp-ars-test-{}.json", std::process::id()));
        ars.save(&path).unwrap();
        assert_eq!(Ars::load(&path).unwrap(), ars);
        let _ = std::fs::remove_file(&path);
    }

    #[test]
    fn sizes_from_input_are_bounded() {
        let many = ArsConfig {
            n_directions: MAX_DIRECTIONS + 1,
            top_directions: 1,
            ..config(ArsVersion::V1)
        };
        let message = Ars::new(policy(), many).unwrap_err().to_string();
        assert!(
            message.contains("n_directions") && message.contains("100000"),
            "{message}"
        );
        let wide = ArsConfig {
            n_directions: MAX_ASK_VALUES / 16 + 1,
            top_directions: 1,
            ..config(ArsVersion::V1)
        };
        let message = Ars::new(policy(), wide).unwrap_err().to_string();
        assert!(message.contains("n_directions"), "{message}");
        assert!(RunningStats::checked(MAX_DIMENSION + 1).is_err());
        assert!(RunningStats::checked(3).is_ok());
    }

    #[test]
    fn a_saved_state_with_bad_statistics_does_not_load() {
        let ars = Ars::new(policy(), config(ArsVersion::V2)).unwrap();
        let mut document: serde_json::Value = serde_json::from_str(&ars.to_json()).unwrap();
        document["stats"]["count"] = 2.into();
        document["stats"]["m2"][1] = (-1.0).into();
        let message = Ars::from_json(&document.to_string())
            .unwrap_err()
            .to_string();
        assert!(message.contains("stats"), "{message}");
    }

    #[test]
    fn bad_config_and_returns_are_rejected() {
        let bad = ArsConfig {
            top_directions: 9,
            ..config(ArsVersion::V1)
        };
        assert!(Ars::new(policy(), bad)
            .unwrap_err()
            .to_string()
            .contains("top_directions"));
        let mut ars = Ars::new(policy(), config(ArsVersion::V1)).unwrap();
        assert!(ars
            .tell(&[0.0; 3], None)
            .unwrap_err()
            .to_string()
            .contains("returns"));
        let mut r = vec![0.0; 12];
        r[4] = f64::NAN;
        assert!(ars
            .tell(&r, None)
            .unwrap_err()
            .to_string()
            .contains("returns"));
    }
}
