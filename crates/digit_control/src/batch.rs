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
        if nsim == 0 {
            return Err(MelpError::InvalidValue {
                name: "nsim",
                requirement: ">= 1",
                value: 0.0,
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
            sim.options = options[row];
            sim.scale_factors = options[row].scale_factors();
            sim.action = [0.0; N_ACT];
            sim.action[13] = self.config.initial_stiffness / self.config.stiffness_scale;
            sim.hop_velocity = 0.0;
            sim.ik_guess = [[0.0; 4]; 2];
            sim.hop = HopMemory::default();
            let base = Base::from_state(&sim.qpos, &sim.qvel);
            let feet = sim.feet_world(&self.legs, &self.layout, &base);
            sim.phase = Phase::Stance;
            phase::touchdown(&self.config, &self.layout, sim, &base, &feet, true);
            sim.liftoff_foot_x = [0.0; 2];
            reports.push(observation::observe(&self.config, sim, &base, false));
        }
        Ok(reports)
    }

    /// Replaces the command of one simulation from now on (held constant).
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
    /// observation, reward and termination. Simulations whose episode has
    /// ended are left alone (their report repeats the last observation
    /// with zero reward).
    pub fn observe(&mut self, qpos: &[f64], qvel: &[f64]) -> Result<Vec<StepReport>> {
        let n = self.sims.len();
        self.check_state(qpos, qvel, n)?;
        let (nq, nv) = (self.layout.nq, self.layout.nv);
        let (config, legs, layout) = (&self.config, &self.legs, &self.layout);
        Ok(self
            .sims
            .par_iter_mut()
            .zip(qpos.par_chunks(nq))
            .zip(qvel.par_chunks(nv))
            .map(|((sim, qpos), qvel)| {
                if sim.done {
                    return observation::frozen(sim);
                }
                sim.steps += 1;
                sim.time = sim.steps as f64 * config.control_dt;
                let exploded =
                    |v: &[f64], bound: f64| v.iter().any(|x| !x.is_finite() || x.abs() > bound);
                if exploded(qpos, 1e3) || exploded(qvel, 1e4) {
                    sim.done = true;
                    sim.diverged = true;
                    let mut report = observation::frozen(sim);
                    report.terminated = true;
                    report.diverged = true;
                    return report;
                }
                sim.qpos.copy_from_slice(qpos);
                sim.qvel.copy_from_slice(qvel);
                let base = Base::from_state(&sim.qpos, &sim.qvel);
                phase::update(config, legs, layout, sim, &base);
                observation::observe(config, sim, &base, true)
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
        Ok(self.controls(|i, _| Some(std::array::from_fn(|j| actions[i * N_ACT + j]))))
    }

    /// Motor controls with each simulation's own policy: `weights` holds
    /// `nsim` row-major 14 × 14 matrices, applied to `(s - mean) / std`.
    /// MELP law only.
    pub fn act_policy(&mut self, weights: &[f64], mean: &[f64], std: &[f64]) -> Result<Vec<f64>> {
        self.require_law(true)?;
        length("weights", weights.len(), self.sims.len() * N_ACT * N_OBS)?;
        finite("weights", weights)?;
        length("mean", mean.len(), N_OBS)?;
        length("std", std.len(), N_OBS)?;
        finite("mean", mean)?;
        for &s in std {
            positive("std", s)?;
        }
        Ok(self.controls(|i, observation| {
            let w = &weights[i * N_ACT * N_OBS..(i + 1) * N_ACT * N_OBS];
            Some(std::array::from_fn(|r| {
                weighted_sum(&w[r * N_OBS..(r + 1) * N_OBS], observation, mean, std)
            }))
        }))
    }

    /// Motor controls (`nsim × nu`) of a baseline law (`config.law` Raibert
    /// or SLIP tracking), from the last observed state alone. Ended
    /// simulations get zeros.
    pub fn act_law(&mut self) -> Result<Vec<f64>> {
        self.require_law(false)?;
        Ok(self.controls(|_, _| None))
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

    fn controls(
        &mut self,
        action_of: impl Fn(usize, &[f64; N_OBS]) -> Option<[f64; N_ACT]> + Sync,
    ) -> Vec<f64> {
        let nu = self.layout.nu;
        let mut ctrl = vec![0.0; self.sims.len() * nu];
        let (config, legs, ankle, layout) = (&self.config, &self.legs, &self.ankle, &self.layout);
        let table = self.touchdown_table.as_ref();
        ctrl.par_chunks_mut(nu)
            .zip(self.sims.par_iter_mut())
            .enumerate()
            .for_each(|(i, (ctrl, sim))| {
                if sim.done {
                    return;
                }
                if let Some(action) = action_of(i, &sim.observation) {
                    sim.action = action;
                }
                control::control(config, legs, ankle, layout, table, sim, ctrl);
            });
        ctrl
    }
}
