//! The MELP phase controller of Digit over a batch of simulations
//! ([`BatchController`]), each simulation independent and stepped in
//! parallel (rayon).
//!
//! Every control step:
//! 1. [`BatchController::observe`] reads the state (`qpos`, `qvel` of the
//!    MuJoCo model), updates the phase ([`crate::phase`]), re-plans the SLIP
//!    hop reference at every touchdown ([`crate::reference`]), and reports
//!    the observation, reward and termination ([`crate::observation`]);
//! 2. [`BatchController::act`] (an action per simulation) or
//!    [`BatchController::act_policy`] (a policy matrix per simulation) turns
//!    the action into motor controls ([`crate::control`]); under a baseline
//!    law ([`Law`]) [`BatchController::act_law`] does, from the state alone.

use crate::ankle::AnkleTransmission;
use crate::baseline::HopMemory;
use crate::config::{ControllerConfig, Law};
use crate::control;
use crate::frames::Base;
use crate::kinematics::LegKinematics;
use crate::layout::RobotLayout;
use crate::observation::{self, StepReport};
use crate::phase::{self, Phase};
use crate::simulation::Simulation;
use crate::slip_tracking::TouchdownTable;
use crate::spaces::{N_ACT, N_OBS};
use crate::task::{Command, CommandSchedule, EpisodeOptions};
use rayon::prelude::*;
use slip_core::error::{finite, length, positive, MelpError, Result};
use slip_core::policy::weighted_sum;

/// Largest `|weight|` and `|mean|` of a policy, and (below) its smallest
/// `std`. Observations are bounded (a state past the divergence test ends
/// the episode), so with these every action is finite: a step that observes
/// and then acts cannot fail between the two and leave the episodes
/// advanced ([`BatchController::check_policy`] runs first).
pub const MAX_POLICY_MAGNITUDE: f64 = 1e100;
/// Smallest normalization `std` of a policy (see [`MAX_POLICY_MAGNITUDE`]).
pub const MIN_POLICY_STD: f64 = 1e-100;

/// Most simulations in one [`BatchController`] (each holds its state and a
/// hop reference: see [`crate::config::MIN_REFERENCE_DT`] for its size).
pub const MAX_NSIM: usize = 4096;

/// The phase controller of a batch of Digit simulations.
pub struct BatchController {
    config: ControllerConfig,
    layout: RobotLayout,
    legs: LegKinematics,
    ankle: AnkleTransmission,
    /// The SLIP-tracking law's touchdown angles (built for that law only).
    touchdown_table: Option<TouchdownTable>,
    sims: Vec<Simulation>,
}

impl BatchController {
    /// A controller for `nsim` simulations; call [`Self::reset`] before use.
    pub fn new(
        config: ControllerConfig,
        layout: RobotLayout,
        legs: LegKinematics,
        ankle: AnkleTransmission,
        nsim: usize,
    ) -> Result<Self> {
        config.validate()?;
        layout.validate()?;
        if !(1..=MAX_NSIM).contains(&nsim) {
            return Err(MelpError::Invalid {
                name: "nsim",
                message: format!("must be in [1, {MAX_NSIM}], got {nsim}"),
            });
        }
        let sim = Simulation::idle(&config, &layout);
        let touchdown_table = match config.law {
            Law::Slip => Some(TouchdownTable::new(
                &config.slip_tracking,
                layout.mass,
                layout.gravity,
            )?),
            _ => None,
        };
        Ok(Self {
            config,
            layout,
            legs,
            ankle,
            touchdown_table,
            sims: vec![sim; nsim],
        })
    }

    pub fn nsim(&self) -> usize {
        self.sims.len()
    }

    pub fn config(&self) -> &ControllerConfig {
        &self.config
    }

    pub fn layout(&self) -> &RobotLayout {
        &self.layout
    }

    fn check_state(&self, qpos: &[f64], qvel: &[f64], n: usize) -> Result<()> {
        length("qpos", qpos.len(), n * self.layout.nq)?;
        length("qvel", qvel.len(), n * self.layout.nv)
    }

    /// Starts an episode in each simulation of `sims` from its state
    /// (`qpos`, `qvel`: one row per listed simulation), treating the start as
    /// a touchdown. Returns the first observations.
    pub fn reset(
        &mut self,
        sims: &[usize],
        qpos: &[f64],
        qvel: &[f64],
        schedules: &[CommandSchedule],
        options: &[EpisodeOptions],
    ) -> Result<Vec<StepReport>> {
        self.check_state(qpos, qvel, sims.len())?;
        length("schedules", schedules.len(), sims.len())?;
        length("options", options.len(), sims.len())?;
        let mut seen = vec![false; self.sims.len()];
        for &i in sims {
            if i >= self.sims.len() || std::mem::replace(&mut seen[i], true) {
                return Err(MelpError::Invalid {
                    name: "sims",
                    message: format!(
                        "index {i} out of range or repeated (nsim = {})",
                        self.sims.len()
                    ),
                });
            }
        }
        for (s, o) in schedules.iter().zip(options) {
            s.validate()?;
            o.validate()?;
        }
        finite("qpos", qpos)?;
        finite("qvel", qvel)?;
        let (nq, nv) = (self.layout.nq, self.layout.nv);
        let mut reports = Vec::with_capacity(sims.len());
        for (row, &i) in sims.iter().enumerate() {
            let sim = &mut self.sims[i];
            sim.qpos.copy_from_slice(&qpos[row * nq..(row + 1) * nq]);
            sim.qvel.copy_from_slice(&qvel[row * nv..(row + 1) * nv]);
            sim.time = 0.0;
            sim.steps = 0;
            sim.done = false;
            sim.diverged = false;
            sim.touchdowns = 0;
            sim.schedule = schedules[row];
            sim.schedule_start = 0.0;
            sim.untrimmed = Command::default();
            sim.velocity_trim = 0.0;
            sim.follow_command(&self.config);
            sim.options = options[row];
            sim.scale_factors = options[row].scale_factors();
            sim.action = [0.0; N_ACT];
            sim.action[13] = self.config.initial_stiffness / self.config.stiffness_scale;
            sim.hop_velocity = 0.0;
            sim.ik_guess = [[0.0; 4]; 2];
            sim.hop = HopMemory::default();
            let base = Base::from_state(&sim.qpos, &sim.qvel);
            let feet = sim.feet_world(&self.legs, &self.layout, &base);
            let soles = sim.sole_heights(&self.legs, &self.layout, &base);
            let ground = soles[0].min(soles[1]);
            sim.phase = Phase::Stance;
            phase::touchdown(&self.config, &self.layout, sim, &base, &feet, ground, true);
            sim.liftoff_foot_x = [0.0; 2];
            reports.push(observation::observe(
                &self.config,
                &self.layout,
                sim,
                &base,
                false,
            ));
        }
        Ok(reports)
    }

    /// Replaces the command of one simulation from now on (held constant);
    /// the law reaches it at `command_acceleration` from the command it
    /// follows now.
    pub fn set_command(&mut self, sim: usize, command: Command) -> Result<()> {
        let schedule = CommandSchedule::constant(command);
        schedule.validate()?;
        let n = self.sims.len();
        let s = self.sims.get_mut(sim).ok_or_else(|| MelpError::Invalid {
            name: "sim",
            message: format!("index {sim} out of range (nsim = {n})"),
        })?;
        s.schedule = schedule;
        s.schedule_start = s.time;
        Ok(())
    }

    /// Reads the state of every simulation after a control period of
    /// physics: updates the phase, re-plans at touchdown, and reports the
    /// observation, reward and termination. `diverged[i]` says that the
    /// simulator found simulation `i` unstable during that period (MuJoCo
    /// then resets it, so its state is no evidence): its episode ends as
    /// diverged, as it does when its state is non-finite or exploding
    /// (`|qpos| > 1e3`, `|qvel| > 1e4`). Simulations whose episode has ended
    /// are left alone (their report repeats the last observation with zero
    /// reward).
    pub fn observe(
        &mut self,
        qpos: &[f64],
        qvel: &[f64],
        diverged: &[bool],
    ) -> Result<Vec<StepReport>> {
        let n = self.sims.len();
        self.check_state(qpos, qvel, n)?;
        length("diverged", diverged.len(), n)?;
        let (nq, nv) = (self.layout.nq, self.layout.nv);
        let (config, legs, layout) = (&self.config, &self.legs, &self.layout);
        Ok(self
            .sims
            .par_iter_mut()
            .zip(qpos.par_chunks(nq))
            .zip(qvel.par_chunks(nv))
            .zip(diverged.par_iter())
            .map(|(((sim, qpos), qvel), &unstable)| {
                if sim.done {
                    return observation::frozen(sim);
                }
                sim.steps += 1;
                sim.time = sim.steps as f64 * config.control_dt;
                let exploded =
                    |v: &[f64], bound: f64| v.iter().any(|x| !x.is_finite() || x.abs() > bound);
                if unstable || exploded(qpos, 1e3) || exploded(qvel, 1e4) {
                    sim.done = true;
                    sim.diverged = true;
                    let mut report = observation::frozen(sim);
                    report.terminated = true;
                    report.diverged = true;
                    return report;
                }
                sim.qpos.copy_from_slice(qpos);
                sim.qvel.copy_from_slice(qvel);
                sim.follow_command(config);
                let base = Base::from_state(&sim.qpos, &sim.qvel);
                phase::update(config, legs, layout, sim, &base);
                observation::observe(config, layout, sim, &base, true)
            })
            .collect())
    }

    /// Motor controls (`nsim × nu`) for the given actions (`nsim × 14`,
    /// the policy's output for the left leg). Ended simulations get zeros.
    /// MELP law only.
    pub fn act(&mut self, actions: &[f64]) -> Result<Vec<f64>> {
        self.require_law(true)?;
        length("actions", actions.len(), self.sims.len() * N_ACT)?;
        for (i, a) in actions.chunks(N_ACT).enumerate() {
            if !self.sims[i].done {
                finite("actions", a)?;
            }
        }
        self.controls("actions", |i, _| {
            Some(std::array::from_fn(|j| actions[i * N_ACT + j]))
        })
    }

    /// Motor controls with each simulation's own policy: `weights` holds
    /// `nsim` row-major 14 × 14 matrices, applied to `(s - mean) / std`. A
    /// policy whose action is not finite is an error naming `weights`, and
    /// changes nothing. MELP law only.
    pub fn act_policy(&mut self, weights: &[f64], mean: &[f64], std: &[f64]) -> Result<Vec<f64>> {
        self.check_policy(weights, mean, std)?;
        self.controls("weights", |i, observation| {
            let w = &weights[i * N_ACT * N_OBS..(i + 1) * N_ACT * N_OBS];
            Some(std::array::from_fn(|r| {
                weighted_sum(&w[r * N_OBS..(r + 1) * N_OBS], observation, mean, std)
            }))
        })
    }

    /// `Ok` when `act_policy` takes these arguments (the law is MELP, the
    /// sizes fit, `|weights|` and `|mean|` are at most
    /// [`MAX_POLICY_MAGNITUDE`], `std` at least [`MIN_POLICY_STD`]);
    /// otherwise an error naming the argument. Changes nothing.
    pub fn check_policy(&self, weights: &[f64], mean: &[f64], std: &[f64]) -> Result<()> {
        self.require_law(true)?;
        length("weights", weights.len(), self.sims.len() * N_ACT * N_OBS)?;
        length("mean", mean.len(), N_OBS)?;
        length("std", std.len(), N_OBS)?;
        for (name, values) in [("weights", weights), ("mean", mean)] {
            finite(name, values)?;
            if let Some(v) = values.iter().find(|v| v.abs() > MAX_POLICY_MAGNITUDE) {
                return Err(MelpError::Invalid {
                    name,
                    message: format!(
                        "must be at most {MAX_POLICY_MAGNITUDE:e} in magnitude, got {v:e}"
                    ),
                });
            }
        }
        for &s in std {
            positive("std", s)?;
            if s < MIN_POLICY_STD {
                return Err(MelpError::Invalid {
                    name: "std",
                    message: format!("must be at least {MIN_POLICY_STD:e}, got {s:e}"),
                });
            }
        }
        Ok(())
    }

    /// Motor controls (`nsim × nu`) of a baseline law (`config.law` Raibert
    /// or SLIP tracking), from the last observed state alone. Ended
    /// simulations get zeros.
    pub fn act_law(&mut self) -> Result<Vec<f64>> {
        self.require_law(false)?;
        self.controls("law", |_, _| None)
    }

    /// `Ok` when the law in force takes actions (MELP) if `actions`, or
    /// none (a baseline) if not; otherwise an error naming `law`.
    pub fn require_law(&self, actions: bool) -> Result<()> {
        let melp = self.config.law == Law::Melp;
        if melp == actions {
            return Ok(());
        }
        Err(MelpError::Invalid {
            name: "law",
            message: if melp {
                "the MELP law needs actions: use act or act_policy".into()
            } else {
                format!(
                    "the {:?} law takes no actions: use act_law",
                    self.config.law
                )
                .to_lowercase()
            },
        })
    }

    /// The actions of the running simulations (`action_of(i, observation)`;
    /// `None`: a baseline law's, which takes none), checked finite (an error
    /// names `source`), then their motor controls.
    fn controls(
        &mut self,
        source: &'static str,
        action_of: impl Fn(usize, &[f64; N_OBS]) -> Option<[f64; N_ACT]> + Sync,
    ) -> Result<Vec<f64>> {
        let actions: Vec<Option<[f64; N_ACT]>> = self
            .sims
            .par_iter()
            .enumerate()
            .map(|(i, sim)| {
                if sim.done {
                    None
                } else {
                    action_of(i, &sim.observation)
                }
            })
            .collect();
        let bad = |a: &Option<[f64; N_ACT]>| a.is_some_and(|a| a.iter().any(|v| !v.is_finite()));
        if let Some(i) = actions.iter().position(bad) {
            return Err(MelpError::Invalid {
                name: source,
                message: format!("the action of simulation {i} is not finite"),
            });
        }
        let nu = self.layout.nu;
        let mut ctrl = vec![0.0; self.sims.len() * nu];
        let (config, legs, ankle, layout) = (&self.config, &self.legs, &self.ankle, &self.layout);
        let table = self.touchdown_table.as_ref();
        ctrl.par_chunks_mut(nu)
            .zip(self.sims.par_iter_mut())
            .zip(actions.par_iter())
            .for_each(|((ctrl, sim), action)| {
                if sim.done {
                    return;
                }
                if let Some(action) = action {
                    sim.action = *action;
                }
                control::control(config, legs, ankle, layout, table, sim, ctrl);
            });
        Ok(ctrl)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::{ankle, controller, layout, legs, standing, start, NU};

    fn running_pair() -> (BatchController, Vec<f64>, Vec<f64>) {
        let mut c = controller(2);
        let (q, v) = standing();
        start(&mut c, &[&q, &q], &[&v, &v], &[Command::default(); 2]);
        (c, [q.clone(), q].concat(), [v.clone(), v].concat())
    }

    #[test]
    fn the_diverged_mask_ends_only_that_simulation_for_good() {
        let (mut c, q, v) = running_pair();
        let reports = c.observe(&q, &v, &[false, true]).unwrap();
        assert!(!reports[0].terminated && !reports[0].diverged);
        assert!(reports[1].terminated && reports[1].diverged && reports[1].reward == 0.0);
        let reports = c.observe(&q, &v, &[false, false]).unwrap();
        assert!(reports[1].diverged, "sticky");
        assert!(!reports[0].terminated);
        // A non-finite or exploding state diverges too.
        let (mut c, mut q, v) = running_pair();
        q[2] = f64::NAN;
        let reports = c.observe(&q, &v, &[false, false]).unwrap();
        assert!(reports[0].diverged && !reports[1].diverged);
        assert!(c.observe(&q, &v, &[false]).is_err(), "mask length");
    }

    #[test]
    fn a_policy_that_could_give_a_non_finite_action_is_refused_and_changes_nothing() {
        let (mut c, q, v) = running_pair();
        c.observe(&q, &v, &[false, false]).unwrap();
        let good = vec![0.0; 2 * N_ACT * N_OBS];
        let mut huge = good.clone();
        huge[N_ACT * N_OBS + 13] = 1e308; // bias column of sim 1, row 0
        let (mean, std) = (vec![0.0; N_OBS], vec![1.0; N_OBS]);
        let before = c.sims[1].action;
        let error = c.act_policy(&huge, &mean, &std).unwrap_err().to_string();
        assert!(
            error.contains("weights") && error.contains("at most"),
            "{error}"
        );
        let tiny_std = vec![1e-300; N_OBS];
        let error = c
            .act_policy(&good, &mean, &tiny_std)
            .unwrap_err()
            .to_string();
        assert!(
            error.contains("std") && error.contains("at least"),
            "{error}"
        );
        assert_eq!(c.sims[1].action, before);
        // At the bounds every action is finite.
        let largest = vec![MAX_POLICY_MAGNITUDE; 2 * N_ACT * N_OBS];
        let smallest_std = vec![MIN_POLICY_STD; N_OBS];
        let mean = vec![MAX_POLICY_MAGNITUDE; N_OBS];
        let ctrl = c.act_policy(&largest, &mean, &smallest_std).unwrap();
        assert!(ctrl.iter().all(|u| u.is_finite()));
        assert_eq!(
            c.act_policy(&good, &[0.0; N_OBS], &std).unwrap().len(),
            2 * NU
        );
    }

    #[test]
    fn bad_batches_and_resets_name_the_argument() {
        for nsim in [0, MAX_NSIM + 1] {
            let error =
                BatchController::new(ControllerConfig::default(), layout(), legs(), ankle(), nsim)
                    .err()
                    .unwrap()
                    .to_string();
            assert!(error.contains("nsim"), "{error}");
        }
        let (mut c, q, v) = running_pair();
        let schedules = [CommandSchedule::default(); 2];
        let options = [EpisodeOptions::default(); 2];
        for sims in [[0, 0], [0, 2]] {
            let error = c.reset(&sims, &q, &v, &schedules, &options).unwrap_err();
            assert!(error.to_string().contains("sims"), "{error}");
        }
        let fast = CommandSchedule::constant(Command {
            heading_velocity: 100.0,
            ..Command::default()
        });
        let error = c
            .reset(&[0, 1], &q, &v, &[fast, fast], &options)
            .unwrap_err();
        assert!(error.to_string().contains("heading_velocity"), "{error}");
        assert!(
            c.reset(&[0], &q, &v, &schedules[..1], &options[..1])
                .is_err(),
            "qpos rows"
        );
        // Failed resets changed nothing: both still run.
        let reports = c.observe(&q, &v, &[false, false]).unwrap();
        assert!(reports.iter().all(|r| !r.terminated && r.time > 0.0));
    }
}
