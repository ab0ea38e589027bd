//! Digit's MELP controller: everything that knows of the robot.
//!
//! - the policy's interface ([`spaces`]: observation and action names,
//!   mirror parities), the left–right mirror itself ([`mirror`]) and where
//!   the robot lives in MuJoCo's arrays ([`layout`]);
//! - the leg's kinematics and its inverse ([`kinematics`]) and the ankle
//!   transmission ([`ankle`]);
//! - the phase controller: its constants ([`config`]), the phase machine
//!   ([`phase`]), the SLIP hop reference re-planned at each touchdown
//!   ([`mod@reference`]), the observation ([`observation`]), the stance and
//!   flight laws ([`stance`], [`flight`]) joined by the control law
//!   ([`control`]), in the base and heading frames ([`frames`]);
//! - the two hand-tuned baselines of the paper's Table I, selected by
//!   [`Law`]: Raibert's hopping controller ([`raibert`]) and task-space
//!   SLIP trajectory tracking ([`slip_tracking`]), sharing [`baseline`];
//! - the task: commands and their schedules, per-episode randomisation,
//!   reward and termination ([`task`]);
//! - [`BatchController`]: all of it over a batch of simulations, in
//!   parallel ([`batch`]).
//!
//! Not here: the SLIP model, the integrator, the linear policy and ARS
//! (`slip_core`, which knows nothing of Digit), the simulator (MuJoCo, driven
//! from Python) and the Python bindings (`melp_py`). Units: SI, angles in
//! rad; frames as in [`frames`].

pub mod ankle;
pub mod baseline;
pub mod batch;
pub mod config;
pub mod control;
pub mod flight;
pub mod frames;
pub mod kinematics;
pub mod layout;
pub mod mirror;
pub mod observation;
pub mod phase;
pub mod raibert;
pub mod reference;
mod simulation;
pub mod slip_tracking;
pub mod spaces;
pub mod stance;
pub mod task;
#[cfg(test)]
mod testing;

pub use ankle::AnkleTransmission;
pub use batch::BatchController;
pub use config::{ControllerConfig, FlightResidual, HipYawInStance, Law, RewardForm};
pub use kinematics::{LegDescription, LegKinematics, Side};
pub use layout::{LegLayout, RobotLayout};
pub use observation::StepReport;
pub use phase::{Phase, TouchdownRule};
pub use reference::SlipOrigin;
pub use spaces::{
    ACTION_NAMES, ACTION_PARITY, N_ACT, N_OBS, OBSERVATION_NAMES, OBSERVATION_PARITY,
};
pub use task::{Command, CommandSchedule, EpisodeOptions};
