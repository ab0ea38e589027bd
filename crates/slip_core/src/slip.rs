//! The Spring-Loaded Inverted Pendulum (SLIP) template model.
//!
//! A point mass `m` on a massless spring leg of rest length `l0` and
//! stiffness `k`. Frame: the sagittal plane, `x` forward and `z` up, origin
//! at the stance foot. A Cartesian state is `[x, xdot, z, zdot]` of the centre
//! of mass (COM) relative to the foot, in m and m/s.
//!
//! Stance integrates the polar dynamics of the MELP paper, eqs. (1)–(2)
//! (with the square on `theta'` that the paper lost), with the leg angle
//! `theta` measured from the vertical, positive when the COM is ahead of the
//! foot (`x = r sin(theta)`, `z = r cos(theta)`):
//!
//! ```text
//! m r'' - m r theta'^2 + m g cos(theta) - k (l0 - r) = 0
//! m r^2 theta'' + 2 m r r' theta' - m g r sin(theta) = 0
//! ```
//!
//! Liftoff is the instant the leg returns to its rest length while
//! extending (`r = l0`, `r' > 0`). Flight is ballistic and closed-form.
//!
//! # Bounds
//! Work and memory are bounded whatever the input: a stance takes at most
//! [`MAX_STANCE_STEPS`] solver steps (then it is reported as
//! [`Failure::NoLiftoff`]); a hop reference holds at most
//! [`MAX_REFERENCE_SAMPLES`] rows, a batch of them [`MAX_BATCH_SAMPLES`] in
//! all (beyond, an error naming `dt`; a `dt` too fine to sample
//! `min(t_max, spring_period / 2)` within the bound is rejected before any
//! integration). The batch functions
//! and [`fixed_points`] stop early with [`MelpError::Interrupted`] once their
//! [`Interrupt`] is raised. A result that would leave the range of `f64`
//! (an apex higher than 1.8e308 m, ...) is an error naming the input, never
//! an infinity or a NaN passed off as an answer.

use crate::error::{at_most, finite, positive, Interrupt, MelpError, Result};
use crate::ode::{DenseStep, Dop853, Tolerances};
use nalgebra::Vector4;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::sync::atomic::{AtomicUsize, Ordering};

/// COM state relative to the stance foot: `[x, xdot, z, zdot]` (m, m/s).
pub type CartesianState = [f64; 4];

/// Accepted solver steps one stance may take, the default and the largest
/// [`StanceOptions::max_steps`] (a stance that never lifts off, such as a
/// hopper at rest on its spring, ends as [`Failure::NoLiftoff`] here even
/// before `t_max`): under 0.1 s of work.
pub const MAX_STANCE_STEPS: usize = 50_000;

/// Rows one [`HopReference`] may hold (`touchdown_time / dt + 1`, and
/// `t_max / dt` while the stance lasts): 56 MB.
pub const MAX_REFERENCE_SAMPLES: usize = 1_000_000;

/// Rows all the references of one [`hop_reference_batch`] may hold: 560 MB.
pub const MAX_BATCH_SAMPLES: usize = 10_000_000;

/// Physical parameters of the SLIP model (SI units).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SlipParams {
    /// Point mass `m` (kg).
    pub mass: f64,
    /// Rest length of the leg `l0` (m).
    pub leg_length: f64,
    /// Leg stiffness `k` (N/m).
    pub stiffness: f64,
    /// Gravitational acceleration `g` (m/s², pointing down).
    pub gravity: f64,
}

impl SlipParams {
    /// Validated parameters: each must be finite and > 0.
    /// The spring rate `k / m` must be a finite, positive `f64` too (no
    /// overflow or underflow), or the stance dynamics cannot be evaluated.
    pub fn new(mass: f64, leg_length: f64, stiffness: f64, gravity: f64) -> Result<Self> {
        let params = Self {
            mass: positive("mass", mass)?,
            leg_length: positive("leg_length", leg_length)?,
            stiffness: positive("stiffness", stiffness)?,
            gravity: positive("gravity", gravity)?,
        };
        let rate = stiffness / mass;
        if !(rate.is_finite() && rate > 0.0 && params.spring_period() > 0.0) {
            return Err(MelpError::Invalid {
                name: "stiffness",
                message: format!(
                    "stiffness / mass = {stiffness} / {mass} must be a finite, positive f64"
                ),
            });
        }
        Ok(params)
    }

    /// Re-checks parameters built field by field.
    pub fn validate(&self) -> Result<()> {
        Self::new(self.mass, self.leg_length, self.stiffness, self.gravity).map(|_| ())
    }

    /// Period of the undamped spring-mass oscillation, `2 pi sqrt(m/k)` (s).
    pub fn spring_period(&self) -> f64 {
        2.0 * std::f64::consts::PI * (self.mass / self.stiffness).sqrt()
    }

    /// Time derivative of the polar stance state `[r, theta, r', theta']`.
    fn stance_rhs(&self, y: &Vector4<f64>) -> Vector4<f64> {
        let (r, theta, r_dot, theta_dot) = (y[0], y[1], y[2], y[3]);
        let (sin, cos) = theta.sin_cos();
        let g = self.gravity;
        Vector4::new(
            r_dot,
            theta_dot,
            r * theta_dot * theta_dot - g * cos
                + self.stiffness / self.mass * (self.leg_length - r),
            (g * sin - 2.0 * r_dot * theta_dot) / r,
        )
    }

    /// COM acceleration `[xddot, zddot]` (m/s²) in stance at position `(x, z)`.
    pub fn stance_acceleration(&self, x: f64, z: f64) -> [f64; 2] {
        let r = x.hypot(z);
        let push = self.stiffness / self.mass * (self.leg_length - r) / r;
        [push * x, push * z - self.gravity]
    }
}

/// Total mechanical energy (J) of a COM state: kinetic + gravitational
/// (zero at the foot's height) + the elastic energy of the leg while it is
/// compressed (`r < l0`; the leg cannot pull).
pub fn energy(params: &SlipParams, state: &CartesianState) -> f64 {
    let [x, x_dot, z, z_dot] = *state;
    let compression = (params.leg_length - x.hypot(z)).max(0.0);
    0.5 * params.mass * (x_dot * x_dot + z_dot * z_dot)
        + params.mass * params.gravity * z
        + 0.5 * params.stiffness * compression * compression
}

/// [`energy`] of each state, after checking that all are finite; an energy
/// beyond the range of `f64` is an error naming `states`.
pub fn energies(params: &SlipParams, states: &[CartesianState]) -> Result<Vec<f64>> {
    params.validate()?;
    for (i, state) in states.iter().enumerate() {
        finite("states", state).map_err(|e| in_row(i, e))?;
    }
    states
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let e = energy(params, s);
            if e.is_finite() {
                Ok(e)
            } else {
                Err(in_row(i, out_of_range("states", "the energy")))
            }
        })
        .collect()
}

/// The error of a result that does not fit an `f64` although the input does.
fn out_of_range(name: &'static str, what: &str) -> MelpError {
    MelpError::Invalid {
        name,
        message: format!("{what} leaves the range of f64 (magnitude above 1.8e308)"),
    }
}

/// Polar stance state `[r, theta, r', theta']` of a Cartesian state.
fn to_polar(state: &CartesianState) -> Vector4<f64> {
    let [x, x_dot, z, z_dot] = *state;
    let r = x.hypot(z);
    Vector4::new(
        r,
        x.atan2(z),
        (x * x_dot + z * z_dot) / r,
        (z * x_dot - x * z_dot) / (r * r),
    )
}

/// Cartesian state `[x, xdot, z, zdot]` of a polar stance state.
fn to_cartesian(y: &Vector4<f64>) -> CartesianState {
    let (r, theta, r_dot, theta_dot) = (y[0], y[1], y[2], y[3]);
    let (sin, cos) = theta.sin_cos();
    [
        r * sin,
        r_dot * sin + r * theta_dot * cos,
        r * cos,
        r_dot * cos - r * theta_dot * sin,
    ]
}

/// Options of a stance integration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StanceOptions {
    /// Relative and absolute local error tolerances of the integrator.
    pub tolerances: Tolerances,
    /// Stance longer than this (s) is reported as [`Failure::NoLiftoff`].
    pub t_max: f64,
    /// The leg has collapsed when `r <= collapse_ratio * l0`.
    pub collapse_ratio: f64,
    /// Stance that takes more accepted solver steps than this is reported
    /// as [`Failure::NoLiftoff`]; at most [`MAX_STANCE_STEPS`].
    pub max_steps: usize,
}

impl Default for StanceOptions {
    fn default() -> Self {
        Self {
            tolerances: Tolerances {
                rtol: 1e-10,
                atol: 1e-12,
            },
            t_max: 5.0,
            collapse_ratio: 0.05,
            max_steps: MAX_STANCE_STEPS,
        }
    }
}

impl StanceOptions {
    /// Default options with the given tolerances.
    pub fn with_tolerances(rtol: f64, atol: f64) -> Self {
        Self {
            tolerances: Tolerances { rtol, atol },
            ..Self::default()
        }
    }

    fn validate(&self) -> Result<()> {
        positive("rtol", self.tolerances.rtol)?;
        positive("atol", self.tolerances.atol)?;
        positive("t_max", self.t_max)?;
        positive("collapse_ratio", self.collapse_ratio)?;
        at_most(
            "max_steps",
            "max_steps",
            self.max_steps as f64,
            MAX_STANCE_STEPS,
        )?;
        if self.collapse_ratio >= 1.0 {
            return Err(MelpError::InvalidValue {
                name: "collapse_ratio",
                requirement: "< 1",
                value: self.collapse_ratio,
            });
        }
        Ok(())
    }
}

/// Why a SLIP phase did not complete. A property of the motion, not an
/// invalid input: reported as a value, never a panic.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Failure {
    /// The leg compressed to `r <= collapse_ratio * l0`.
    LegCollapsed,
    /// The COM reached the ground (`z <= 0`) during stance.
    ComBelowGround,
    /// No liftoff within `t_max`.
    NoLiftoff,
    /// The flight never reaches the requested touchdown height.
    NoTouchdown,
    /// The integrator could not keep the error within tolerance.
    IntegrationFailed,
}

impl Failure {
    /// A snake_case name (`"leg_collapsed"`, ...).
    pub fn name(&self) -> &'static str {
        match self {
            Failure::LegCollapsed => "leg_collapsed",
            Failure::ComBelowGround => "com_below_ground",
            Failure::NoLiftoff => "no_liftoff",
            Failure::NoTouchdown => "no_touchdown",
            Failure::IntegrationFailed => "integration_failed",
        }
    }
}

/// A physical outcome: the value, or why the motion failed.
pub type Outcome<T> = std::result::Result<T, Failure>;

/// The end of a stance phase.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StanceEnd {
    /// COM state at liftoff, relative to the foot.
    pub liftoff: CartesianState,
    /// Time from touchdown to liftoff (s).
    pub duration: f64,
}

/// A stance phase with the solver's accepted steps.
#[derive(Debug, Clone, PartialEq)]
pub struct StanceTrajectory {
    /// Times of the accepted steps (s since touchdown), from 0 to liftoff.
    pub t: Vec<f64>,
    /// COM states at `t`, relative to the foot.
    pub states: Vec<CartesianState>,
    /// Liftoff, or the failure and the time (s) it was detected.
    pub end: std::result::Result<StanceEnd, (Failure, f64)>,
}

/// Checks a touchdown state: finite, COM above the foot, leg not longer
/// than its rest length (1e-9 relative slack, clamped).
fn validate_touchdown(params: &SlipParams, state: &CartesianState) -> Result<()> {
    finite("touchdown_state", state)?;
    if state[2] <= 0.0 {
        return Err(MelpError::Invalid {
            name: "touchdown_state",
            message: format!(
                "the COM must be above the foot (z > 0), got z = {}",
                state[2]
            ),
        });
    }
    let r = state[0].hypot(state[2]);
    if r > params.leg_length * (1.0 + 1e-9) {
        return Err(MelpError::Invalid {
            name: "touchdown_state",
            message: format!(
                "leg length {r} at touchdown exceeds the rest length leg_length = {}",
                params.leg_length
            ),
        });
    }
    Ok(())
}

/// Polar stance states with their times (s since touchdown).
type Timed = Vec<(f64, Vector4<f64>)>;

/// What [`integrate_stance`] records besides the end of stance.
#[derive(Debug, Default)]
struct Recording {
    /// Accepted step times and polar states.
    steps: Option<Timed>,
    /// Uniform samples `(t, polar state)` at `t = i * dt`, `i = 0, 1, ...`.
    grid: Option<(f64, Timed)>,
    /// Set when `grid` reached [`MAX_REFERENCE_SAMPLES`]: the integration
    /// stopped there.
    grid_full: bool,
}

/// Integrates one stance phase from a validated touchdown state, locating
/// liftoff to machine precision: a root of `r - l0` on the dense output,
/// refined by Newton iterations on exact single steps from the start of the
/// step in which it lies.
fn integrate_stance(
    params: &SlipParams,
    touchdown: &CartesianState,
    options: &StanceOptions,
    recording: &mut Recording,
) -> std::result::Result<StanceEnd, (Failure, f64)> {
    let l0 = params.leg_length;
    let mut y0 = to_polar(touchdown);
    y0[0] = y0[0].min(l0);
    if let Some(steps) = recording.steps.as_mut() {
        steps.push((0.0, y0));
    }
    if let Some((_, samples)) = recording.grid.as_mut() {
        samples.push((0.0, y0));
    }
    if y0[0] == l0 && y0[2] > 0.0 {
        return Ok(StanceEnd {
            liftoff: *touchdown,
            duration: 0.0,
        });
    }
    let max_step = params.spring_period() / 8.0;
    let rhs = |y: &Vector4<f64>| params.stance_rhs(y);
    let mut solver = Dop853::new(rhs, y0, options.tolerances, max_step);
    for _ in 0..options.max_steps {
        if solver.step().is_err() {
            return Err((Failure::IntegrationFailed, solver.t));
        }
        // Liftoff inside the step: r crosses l0 upwards between its ends, or
        // (a grazing liftoff) r peaks above l0 inside it.
        let crossed = solver.y[0] >= l0 && solver.y_old[0] <= l0;
        let peaked = !crossed && solver.y_old[2] > 0.0 && solver.y[2] <= 0.0;
        let needs_dense = crossed || peaked || recording.grid.is_some();
        let dense = needs_dense.then(|| solver.dense());
        let bracket_end = match &dense {
            Some(_) if crossed => Some(solver.t),
            Some(d) if peaked => {
                let t_peak = radial_peak(d, solver.t_old, solver.t);
                (d.eval(t_peak)[0] >= l0).then_some(t_peak)
            }
            _ => None,
        };
        let liftoff =
            bracket_end.map(|hi| locate_liftoff(&solver, dense.as_ref().unwrap(), l0, hi));
        let t_end = liftoff.map_or(solver.t, |(t, _)| t);
        if let Some((dt, samples)) = recording.grid.as_mut() {
            let dense = dense.as_ref().unwrap();
            let mut i = samples.len();
            while (i as f64) * *dt <= t_end {
                if i == MAX_REFERENCE_SAMPLES {
                    recording.grid_full = true;
                    return Err((Failure::NoLiftoff, solver.t));
                }
                let t = i as f64 * *dt;
                samples.push((t, dense.eval(t)));
                i += 1;
            }
        }
        if let Some((t, y)) = liftoff {
            if !(t.is_finite() && y.iter().all(|v| v.is_finite())) {
                return Err((Failure::IntegrationFailed, solver.t));
            }
            if y[0] * y[1].cos() <= 0.0 {
                return Err((Failure::ComBelowGround, t));
            }
            if let Some(steps) = recording.steps.as_mut() {
                steps.push((t, y));
            }
            return Ok(StanceEnd {
                liftoff: to_cartesian(&y),
                duration: t,
            });
        }
        if let Some(steps) = recording.steps.as_mut() {
            steps.push((solver.t, solver.y));
        }
        let y = &solver.y;
        if y[0] <= options.collapse_ratio * l0 {
            return Err((Failure::LegCollapsed, solver.t));
        }
        if y[0] * y[1].cos() <= 0.0 {
            return Err((Failure::ComBelowGround, solver.t));
        }
        if solver.t > options.t_max {
            return Err((Failure::NoLiftoff, solver.t));
        }
    }
    Err((Failure::NoLiftoff, solver.t))
}

/// The time in `[lo, hi]` where the interpolated radial velocity, positive
/// at `lo` and not at `hi`, vanishes (bisection).
fn radial_peak(dense: &DenseStep<4>, mut lo: f64, mut hi: f64) -> f64 {
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if dense.eval(mid)[2] > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// The liftoff time and polar state in `[t_old, hi]` of the last accepted
/// step, where `r - l0` goes from `<= 0` to `>= 0`.
fn locate_liftoff<F>(
    solver: &Dop853<F, 4>,
    dense: &DenseStep<4>,
    l0: f64,
    hi: f64,
) -> (f64, Vector4<f64>)
where
    F: Fn(&Vector4<f64>) -> Vector4<f64>,
{
    // Safeguarded Newton on the interpolant, bracketed by [lo, hi].
    let (mut lo, mut hi) = (solver.t_old, hi);
    let mut t = hi;
    for _ in 0..100 {
        let y = dense.eval(t);
        let g = y[0] - l0;
        if g >= 0.0 {
            hi = t;
        } else {
            lo = t;
        }
        let newton = t - g / y[2];
        let next = if newton > lo && newton < hi {
            newton
        } else {
            0.5 * (lo + hi)
        };
        let done = (next - t).abs() <= 1e-15 * t.abs().max(1.0) || hi - lo <= 1e-15;
        t = next;
        if done {
            break;
        }
    }
    // Newton on exact steps from the start of the step: r(t) = l0 to
    // machine precision.
    let mut y = solver.step_from_old(t - solver.t_old);
    for _ in 0..4 {
        let correction = (y[0] - l0) / y[2];
        // A grazing liftoff (r' ~ 0) is already as close as Newton can get.
        if !correction.is_finite() || correction.abs() <= 1e-16 || correction.abs() > 1e-6 {
            break;
        }
        t -= correction;
        y = solver.step_from_old(t - solver.t_old);
    }
    (t, y)
}

/// The stance phase from `touchdown_state` to liftoff, with every accepted
/// solver step.
pub fn stance(
    params: &SlipParams,
    touchdown_state: &CartesianState,
    options: &StanceOptions,
) -> Result<StanceTrajectory> {
    params.validate()?;
    options.validate()?;
    validate_touchdown(params, touchdown_state)?;
    let mut recording = Recording {
        steps: Some(Vec::new()),
        ..Recording::default()
    };
    let end = integrate_stance(params, touchdown_state, options, &mut recording);
    let (t, states): (Vec<f64>, Vec<CartesianState>) = recording
        .steps
        .unwrap_or_default()
        .iter()
        .map(|(t, y)| (*t, to_cartesian(y)))
        .unzip();
    if !states.iter().flatten().all(|v| v.is_finite()) {
        return Err(out_of_range("touchdown_state", "the stance"));
    }
    Ok(StanceTrajectory { t, states, end })
}

/// The liftoff state and stance duration only (no trajectory kept).
pub fn stance_end(
    params: &SlipParams,
    touchdown_state: &CartesianState,
    options: &StanceOptions,
) -> Result<Outcome<StanceEnd>> {
    params.validate()?;
    options.validate()?;
    validate_touchdown(params, touchdown_state)?;
    Ok(stance_outcome(params, touchdown_state, options))
}

/// Ballistic flight: the COM state `t` seconds after liftoff.
pub fn flight_state(params: &SlipParams, liftoff: &CartesianState, t: f64) -> CartesianState {
    let [x, x_dot, z, z_dot] = *liftoff;
    let g = params.gravity;
    [
        x + x_dot * t,
        x_dot,
        z + z_dot * t - 0.5 * g * t * t,
        z_dot - g * t,
    ]
}

/// Time (s after liftoff) of the flight apex: 0 when the COM leaves the
/// ground already descending.
pub fn flight_apex_time(params: &SlipParams, liftoff: &CartesianState) -> f64 {
    liftoff[3].max(0.0) / params.gravity
}

/// Time (s after liftoff) at which the falling COM reaches height `z` (m),
/// or [`Failure::NoTouchdown`] if the flight never comes down to it.
pub fn flight_time_to_height(
    params: &SlipParams,
    liftoff: &CartesianState,
    z: f64,
) -> Outcome<f64> {
    let (z0, z_dot, g) = (liftoff[2], liftoff[3], params.gravity);
    let discriminant = z_dot * z_dot + 2.0 * g * (z0 - z);
    if discriminant < 0.0 {
        return Err(Failure::NoTouchdown);
    }
    let t = (z_dot + discriminant.sqrt()) / g;
    if t >= 0.0 {
        Ok(t)
    } else {
        Err(Failure::NoTouchdown)
    }
}

/// Where the flight of a hop reference ends.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FlightEnd {
    /// When the falling COM is back at its touchdown height (a symmetric hop).
    TouchdownHeight,
    /// When the falling COM reaches `l0 cos(angle)`: the next touchdown with
    /// the leg at `angle` (rad, from the vertical, positive foot behind).
    TouchdownAngle(f64),
}

/// A sampled stance + flight reference trajectory, all in the frame of the
/// stance foot, for the controller to track during one hop.
#[derive(Debug, Clone, PartialEq)]
pub struct HopReference {
    /// Sampling period (s).
    pub dt: f64,
    /// Rows `[t, x, xdot, xddot, z, zdot, zddot]` at `t = i * dt` from
    /// touchdown (s, m, m/s, m/s²), up to the next touchdown.
    pub samples: Vec<[f64; 7]>,
    /// Liftoff time (s since touchdown).
    pub liftoff_time: f64,
    /// Time of the flight apex (s since touchdown).
    pub apex_time: f64,
    /// Time of the next touchdown (s since touchdown).
    pub touchdown_time: f64,
    /// COM state at liftoff.
    pub liftoff_state: CartesianState,
    /// COM state at the next touchdown (relative to the stance foot).
    pub touchdown_state: CartesianState,
    /// Why the hop is incomplete, if it is: `samples` then end where the
    /// motion failed and the event times that were not reached are NaN.
    pub failure: Option<Failure>,
}

impl HopReference {
    /// A reference that holds `samples` (at least one row) and reaches none
    /// of the events: their times and states are NaN.
    pub fn unfinished(dt: f64, samples: Vec<[f64; 7]>, failure: Option<Failure>) -> Self {
        Self {
            dt,
            samples,
            liftoff_time: f64::NAN,
            apex_time: f64::NAN,
            touchdown_time: f64::NAN,
            liftoff_state: [f64::NAN; 4],
            touchdown_state: [f64::NAN; 4],
            failure,
        }
    }

    /// The reference row at `t` (s since touchdown), linearly interpolated
    /// between samples and held at the last sample beyond the end.
    pub fn at(&self, t: f64) -> [f64; 7] {
        let last = self.samples.len() - 1;
        let position = (t / self.dt).max(0.0);
        let i = (position.floor() as usize).min(last);
        if i == last {
            return self.samples[last];
        }
        let w = position - i as f64;
        let (a, b) = (&self.samples[i], &self.samples[i + 1]);
        std::array::from_fn(|j| a[j] + w * (b[j] - a[j]))
    }
}

fn reference_row(params: &SlipParams, t: f64, state: &CartesianState, in_stance: bool) -> [f64; 7] {
    let [x, x_dot, z, z_dot] = *state;
    let [x_ddot, z_ddot] = if in_stance {
        params.stance_acceleration(x, z)
    } else {
        [0.0, -params.gravity]
    };
    [t, x, x_dot, x_ddot, z, z_dot, z_ddot]
}

/// The hop reference from a touchdown state: stance, then flight until
/// `flight_end`, sampled every `dt` seconds.
pub fn hop_reference(
    params: &SlipParams,
    touchdown_state: &CartesianState,
    dt: f64,
    flight_end: FlightEnd,
    options: &StanceOptions,
) -> Result<HopReference> {
    params.validate()?;
    options.validate()?;
    validate_touchdown(params, touchdown_state)?;
    positive("dt", dt)?;
    if let FlightEnd::TouchdownAngle(angle) = flight_end {
        validate_angle("touchdown_angle", angle)?;
    }
    // A stance lasts about half a spring period: a dt too fine for that many
    // samples is rejected before any integration.
    at_most(
        "dt",
        "samples of min(t_max, spring_period / 2) at dt",
        options.t_max.min(0.5 * params.spring_period()) / dt,
        MAX_REFERENCE_SAMPLES,
    )?;
    let mut recording = Recording {
        grid: Some((dt, Vec::new())),
        ..Recording::default()
    };
    let end = integrate_stance(params, touchdown_state, options, &mut recording);
    if recording.grid_full {
        return Err(MelpError::Invalid {
            name: "dt",
            message: format!(
                "the stance needs more than MAX_REFERENCE_SAMPLES = {MAX_REFERENCE_SAMPLES} \
                 samples at dt = {dt:e}; raise dt or lower t_max"
            ),
        });
    }
    let mut samples: Vec<[f64; 7]> = recording
        .grid
        .map(|(_, grid)| grid)
        .unwrap_or_default()
        .iter()
        .map(|(t, y)| reference_row(params, *t, &to_cartesian(y), true))
        .collect();
    let stance_end = match end {
        Ok(end) => end,
        Err((failure, _)) => {
            let reference = HopReference::unfinished(dt, samples, Some(failure));
            return check_reference(reference);
        }
    };
    let mut reference = HopReference::unfinished(dt, Vec::new(), None);
    let liftoff = stance_end.liftoff;
    reference.liftoff_time = stance_end.duration;
    reference.liftoff_state = liftoff;
    reference.apex_time = stance_end.duration + flight_apex_time(params, &liftoff);
    let touchdown_height = match flight_end {
        FlightEnd::TouchdownHeight => touchdown_state[2],
        FlightEnd::TouchdownAngle(angle) => params.leg_length * angle.cos(),
    };
    match flight_time_to_height(params, &liftoff, touchdown_height) {
        Ok(flight_time) => {
            let touchdown_time = stance_end.duration + flight_time;
            if !touchdown_time.is_finite() {
                return Err(out_of_range("touchdown_state", "the flight time"));
            }
            at_most(
                "dt",
                "samples (touchdown_time / dt + 1)",
                touchdown_time / dt + 1.0,
                MAX_REFERENCE_SAMPLES,
            )?;
            let mut i = samples.len();
            while (i as f64) * dt <= touchdown_time {
                let t = i as f64 * dt;
                let state = flight_state(params, &liftoff, t - stance_end.duration);
                samples.push(reference_row(params, t, &state, false));
                i += 1;
            }
            reference.touchdown_time = touchdown_time;
            reference.touchdown_state = flight_state(params, &liftoff, flight_time);
        }
        Err(failure) => reference.failure = Some(failure),
    }
    reference.samples = samples;
    check_reference(reference)
}

/// `Ok(reference)` when every number it holds is finite, apart from the NaN
/// of the events a failed hop does not reach.
fn check_reference(reference: HopReference) -> Result<HopReference> {
    let events_reached = reference.failure.is_none();
    let finite_samples = reference.samples.iter().flatten().all(|v| v.is_finite());
    let finite_events = !events_reached
        || [
            reference.liftoff_time,
            reference.apex_time,
            reference.touchdown_time,
        ]
        .iter()
        .chain(&reference.liftoff_state)
        .chain(&reference.touchdown_state)
        .all(|v| v.is_finite());
    if finite_samples && finite_events {
        Ok(reference)
    } else {
        Err(out_of_range("touchdown_state", "the hop"))
    }
}

fn validate_angle(name: &'static str, angle: f64) -> Result<()> {
    if angle.is_finite() && angle.abs() < std::f64::consts::FRAC_PI_2 {
        Ok(())
    } else {
        Err(MelpError::InvalidValue {
            name,
            requirement: "finite with |angle| < pi/2",
            value: angle,
        })
    }
}

/// The state of a SLIP hopper at the apex of its flight.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Apex {
    /// Forward speed `xdot` (m/s).
    pub speed: f64,
    /// COM height above the ground (m).
    pub height: f64,
}

/// The apex-to-apex return map: from an apex, fall to touchdown with the leg
/// at `touchdown_angle` (rad from the vertical, positive when the COM is
/// ahead of the foot; a forward hop lands with a negative angle), stance,
/// and fly to the next apex.
pub fn return_map(
    params: &SlipParams,
    apex: &Apex,
    touchdown_angle: f64,
    options: &StanceOptions,
) -> Result<Outcome<Apex>> {
    params.validate()?;
    options.validate()?;
    validate_return_map_inputs(apex, touchdown_angle)?;
    checked_apex(return_map_unchecked(params, apex, touchdown_angle, options))
}

/// The next apex, unless it leaves the range of `f64`.
fn checked_apex(next: Outcome<Apex>) -> Result<Outcome<Apex>> {
    match next {
        Ok(apex) if !(apex.speed.is_finite() && apex.height.is_finite()) => {
            Err(out_of_range("apex_height", "the next apex"))
        }
        next => Ok(next),
    }
}

fn validate_return_map_inputs(apex: &Apex, touchdown_angle: f64) -> Result<()> {
    finite("speed", &[apex.speed])?;
    positive("apex_height", apex.height)?;
    validate_angle("touchdown_angle", touchdown_angle)
}

fn return_map_unchecked(
    params: &SlipParams,
    apex: &Apex,
    touchdown_angle: f64,
    options: &StanceOptions,
) -> Outcome<Apex> {
    let l0 = params.leg_length;
    let (sin, cos) = touchdown_angle.sin_cos();
    let fall = apex.height - l0 * cos;
    if fall < 0.0 {
        return Err(Failure::NoTouchdown);
    }
    let touchdown = [
        l0 * sin,
        apex.speed,
        l0 * cos,
        -(2.0 * params.gravity * fall).sqrt(),
    ];
    let mut recording = Recording::default();
    let end = integrate_stance(params, &touchdown, options, &mut recording).map_err(|(f, _)| f)?;
    let [_, x_dot, z, z_dot] = end.liftoff;
    let rise = z_dot.max(0.0);
    Ok(Apex {
        speed: x_dot,
        height: z + rise * rise / (2.0 * params.gravity),
    })
}

/// Touchdown angles (rad, ascending) of the period-one gaits through the
/// apex `(speed, apex_height)`: the roots of `speed'(angle) - speed`, found
/// by scanning `samples` angles over the feasible range and refining each
/// sign change to 1e-12 rad. Energy is conserved, so equal speed means the
/// same apex height too. A foot-placement look-up table is this function
/// over a grid of speeds.
///
/// Up to `201 + 200 × roots` return maps: `interrupt` is checked before each.
pub fn fixed_points(
    params: &SlipParams,
    speed: f64,
    apex_height: f64,
    options: &StanceOptions,
    interrupt: &Interrupt,
) -> Result<Vec<f64>> {
    params.validate()?;
    options.validate()?;
    finite("speed", &[speed])?;
    positive("apex_height", apex_height)?;
    let apex = Apex {
        speed,
        height: apex_height,
    };
    let residual = |angle: f64| {
        if interrupt.check().is_err() {
            return f64::NAN;
        }
        return_map_unchecked(params, &apex, angle, options)
            .map_or(f64::NAN, |next| next.speed - speed)
    };
    // Feasible angles: the foot reaches the ground (l0 cos(angle) <= height).
    let limit = std::f64::consts::FRAC_PI_2 * (1.0 - 1e-6);
    let min_abs = (apex_height / params.leg_length).min(1.0).acos();
    const SAMPLES: usize = 201;
    let grid: Vec<f64> = (0..SAMPLES)
        .map(|i| -limit + 2.0 * limit * i as f64 / (SAMPLES - 1) as f64)
        .filter(|angle| angle.abs() >= min_abs)
        .collect();
    let values: Vec<f64> = grid.iter().map(|&a| residual(a)).collect();
    interrupt.check()?;
    let mut roots = Vec::new();
    for i in 0..grid.len() {
        if values[i] == 0.0 {
            roots.push(grid[i]);
        }
        if i + 1 < grid.len() && values[i] * values[i + 1] < 0.0 {
            roots.push(illinois(
                &residual,
                grid[i],
                grid[i + 1],
                values[i],
                values[i + 1],
            ));
        }
    }
    // Equal speed means equal apex height only when the flight rises after
    // liftoff; keep the true fixed points of the (speed, height) map.
    interrupt.check()?;
    roots.retain(|&angle| {
        return_map_unchecked(params, &apex, angle, options)
            .is_ok_and(|next| (next.height - apex_height).abs() <= 1e-6 * apex_height.max(1.0))
    });
    Ok(roots)
}

/// A root of `f` in `[a, b]` (with `f(a) f(b) < 0`) by the Illinois variant
/// of regula falsi, to 1e-12 in the argument.
fn illinois(f: &impl Fn(f64) -> f64, mut a: f64, mut b: f64, mut fa: f64, mut fb: f64) -> f64 {
    let mut side = 0;
    for _ in 0..200 {
        let c = (a * fb - b * fa) / (fb - fa);
        let fc = f(c);
        if !fc.is_finite() || (b - a).abs() < 1e-12 || fc == 0.0 {
            return c;
        }
        if fc * fb > 0.0 {
            b = c;
            fb = fc;
            if side == -1 {
                fa *= 0.5;
            }
            side = -1;
        } else {
            a = c;
            fa = fc;
            if side == 1 {
                fb *= 0.5;
            }
            side = 1;
        }
    }
    0.5 * (a + b)
}

/// The parameter set of item `i` of a batch: one set for all, or one each.
fn broadcast<'a>(
    params: &'a [SlipParams],
    n: usize,
) -> Result<impl Fn(usize) -> &'a SlipParams + Sync> {
    if params.len() != 1 && params.len() != n {
        return Err(MelpError::Shape {
            name: "params",
            expected: format!("1 or {n} parameter sets"),
            found: format!("{}", params.len()),
        });
    }
    for p in params {
        p.validate()?;
    }
    let single = params.len() == 1;
    Ok(move |i: usize| if single { &params[0] } else { &params[i] })
}

/// Tags an error of batch item `i` with its row.
fn in_row(i: usize, error: MelpError) -> MelpError {
    match error {
        MelpError::Invalid { name, message } => MelpError::Invalid {
            name,
            message: format!("row {i}: {message}"),
        },
        other => MelpError::Invalid {
            name: other.name().unwrap_or("batch"),
            message: format!("row {i}: {other}"),
        },
    }
}

/// The end of a stance from a validated touchdown state.
fn stance_outcome(
    params: &SlipParams,
    touchdown: &CartesianState,
    options: &StanceOptions,
) -> Outcome<StanceEnd> {
    integrate_stance(params, touchdown, options, &mut Recording::default()).map_err(|(f, _)| f)
}

/// [`stance_end`] over a batch, in parallel on the current rayon pool.
/// Item `i` is independent of the others and of the thread count, so the
/// result is bit-identical to [`stance_batch_serial`]. `interrupt` is
/// checked before each item.
pub fn stance_batch(
    params: &[SlipParams],
    touchdown_states: &[CartesianState],
    options: &StanceOptions,
    interrupt: &Interrupt,
) -> Result<Vec<Outcome<StanceEnd>>> {
    let param = validate_stance_batch(params, touchdown_states, options)?;
    touchdown_states
        .par_iter()
        .enumerate()
        .map(|(i, td)| {
            interrupt.check()?;
            Ok(stance_outcome(param(i), td, options))
        })
        .collect()
}

/// The serial loop that [`stance_batch`] parallelises.
pub fn stance_batch_serial(
    params: &[SlipParams],
    touchdown_states: &[CartesianState],
    options: &StanceOptions,
    interrupt: &Interrupt,
) -> Result<Vec<Outcome<StanceEnd>>> {
    let param = validate_stance_batch(params, touchdown_states, options)?;
    touchdown_states
        .iter()
        .enumerate()
        .map(|(i, td)| {
            interrupt.check()?;
            Ok(stance_outcome(param(i), td, options))
        })
        .collect()
}

fn validate_stance_batch<'a>(
    params: &'a [SlipParams],
    touchdown_states: &[CartesianState],
    options: &StanceOptions,
) -> Result<impl Fn(usize) -> &'a SlipParams + Sync> {
    options.validate()?;
    let param = broadcast(params, touchdown_states.len())?;
    for (i, td) in touchdown_states.iter().enumerate() {
        validate_touchdown(param(i), td).map_err(|e| in_row(i, e))?;
    }
    Ok(param)
}

/// [`hop_reference`] over a batch, in parallel (bit-identical to a loop);
/// the references hold at most [`MAX_BATCH_SAMPLES`] rows in all.
/// `interrupt` is checked before each item.
pub fn hop_reference_batch(
    params: &[SlipParams],
    touchdown_states: &[CartesianState],
    dt: f64,
    flight_end: FlightEnd,
    options: &StanceOptions,
    interrupt: &Interrupt,
) -> Result<Vec<HopReference>> {
    let param = validate_stance_batch(params, touchdown_states, options)?;
    let total = AtomicUsize::new(0);
    touchdown_states
        .par_iter()
        .enumerate()
        .map(|(i, td)| {
            interrupt.check()?;
            let reference =
                hop_reference(param(i), td, dt, flight_end, options).map_err(|e| in_row(i, e))?;
            let rows = reference.samples.len();
            let so_far = total.fetch_add(rows, Ordering::Relaxed) + rows;
            at_most(
                "dt",
                "samples of the whole batch",
                so_far as f64,
                MAX_BATCH_SAMPLES,
            )?;
            Ok(reference)
        })
        .collect()
}

/// [`return_map`] over a batch of apexes and touchdown angles, in parallel
/// (bit-identical to a loop).
/// `interrupt` is checked before each item.
pub fn return_map_batch(
    params: &[SlipParams],
    apexes: &[Apex],
    touchdown_angles: &[f64],
    options: &StanceOptions,
    interrupt: &Interrupt,
) -> Result<Vec<Outcome<Apex>>> {
    options.validate()?;
    if apexes.len() != touchdown_angles.len() {
        return Err(MelpError::Shape {
            name: "touchdown_angles",
            expected: format!("({},)", apexes.len()),
            found: format!("({},)", touchdown_angles.len()),
        });
    }
    let param = broadcast(params, apexes.len())?;
    for (i, (apex, angle)) in apexes.iter().zip(touchdown_angles).enumerate() {
        validate_return_map_inputs(apex, *angle).map_err(|e| {
            // The batch's arguments are the plural of the single one's.
            let name = match e.name() {
                Some("speed") => "speeds",
                Some("apex_height") => "apex_heights",
                _ => "touchdown_angles",
            };
            MelpError::Invalid {
                name,
                message: format!("row {i}: {e}"),
            }
        })?;
    }
    apexes
        .par_iter()
        .zip(touchdown_angles)
        .enumerate()
        .map(|(i, (apex, angle))| {
            interrupt.check()?;
            checked_apex(return_map_unchecked(param(i), apex, *angle, options))
                .map_err(|e| in_row(i, e))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> SlipParams {
        SlipParams::new(47.9, 1.0, 12_000.0, 9.81).unwrap()
    }

    fn touchdown(angle: f64, speed: f64, sink: f64) -> CartesianState {
        [angle.sin(), speed, angle.cos(), -sink]
    }

    #[test]
    fn stance_conserves_energy_and_lifts_off_at_rest_length() {
        let p = params();
        let td = touchdown(-0.2, 1.0, 0.5);
        let trajectory = stance(&p, &td, &StanceOptions::default()).unwrap();
        let end = trajectory.end.unwrap();
        let (e0, e1) = (energy(&p, &td), energy(&p, &end.liftoff));
        assert!(((e1 - e0) / e0).abs() < 1e-9, "{e0} -> {e1}");
        let r = end.liftoff[0].hypot(end.liftoff[2]);
        assert!((r - p.leg_length).abs() < 1e-13, "r = {r}");
        assert!(end.duration > 0.0 && trajectory.t.last() == Some(&end.duration));
    }

    #[test]
    fn mirrored_touchdown_gives_mirrored_liftoff() {
        let p = params();
        let td = touchdown(-0.25, 1.2, 0.3);
        let mirrored = [-td[0], -td[1], td[2], td[3]];
        let a = stance_end(&p, &td, &StanceOptions::default())
            .unwrap()
            .unwrap();
        let b = stance_end(&p, &mirrored, &StanceOptions::default())
            .unwrap()
            .unwrap();
        let expected = [-a.liftoff[0], -a.liftoff[1], a.liftoff[2], a.liftoff[3]];
        for (x, y) in b.liftoff.iter().zip(expected) {
            assert!((x - y).abs() < 1e-12);
        }
    }

    #[test]
    fn time_reversed_liftoff_returns_to_touchdown() {
        let p = params();
        let td = touchdown(-0.2, 0.8, 0.6);
        let end = stance_end(&p, &td, &StanceOptions::default())
            .unwrap()
            .unwrap();
        let [x, x_dot, z, z_dot] = end.liftoff;
        let reversed = stance_end(&p, &[-x, x_dot, z, -z_dot], &StanceOptions::default())
            .unwrap()
            .unwrap();
        let expected = [-td[0], td[1], td[2], -td[3]];
        for (a, b) in reversed.liftoff.iter().zip(expected) {
            assert!(
                (a - b).abs() < 1e-8,
                "{:?} vs {:?}",
                reversed.liftoff,
                expected
            );
        }
        assert!((reversed.duration - end.duration).abs() < 1e-9);
    }

    #[test]
    fn soft_leg_collapses_and_is_reported() {
        let p = SlipParams::new(50.0, 1.0, 100.0, 9.81).unwrap();
        let end = stance_end(&p, &touchdown(0.0, 0.0, 2.0), &StanceOptions::default()).unwrap();
        assert!(matches!(
            end,
            Err(Failure::LegCollapsed) | Err(Failure::ComBelowGround)
        ));
    }

    #[test]
    fn bad_inputs_are_errors_naming_the_argument() {
        let p = params();
        assert!(SlipParams::new(-1.0, 1.0, 1.0, 9.81)
            .unwrap_err()
            .to_string()
            .contains("mass"));
        assert!(SlipParams::new(1.0, f64::NAN, 1.0, 9.81)
            .unwrap_err()
            .to_string()
            .contains("leg_length"));
        let below = stance(&p, &[0.0, 0.0, -0.1, 0.0], &StanceOptions::default()).unwrap_err();
        assert!(below.to_string().contains("touchdown_state"));
        let bad_rtol = stance(
            &p,
            &touchdown(0.0, 0.0, 1.0),
            &StanceOptions::with_tolerances(0.0, 1e-12),
        );
        assert!(bad_rtol.unwrap_err().to_string().contains("rtol"));
        let bad_dt = hop_reference(
            &p,
            &touchdown(0.0, 0.0, 1.0),
            0.0,
            FlightEnd::TouchdownHeight,
            &StanceOptions::default(),
        );
        assert!(bad_dt.unwrap_err().to_string().contains("dt"));
    }

    #[test]
    fn hop_reference_is_periodic_for_a_fixed_point() {
        let p = params();
        let (speed, height) = (1.0, 1.05);
        let never = Interrupt::default();
        let angles = fixed_points(&p, speed, height, &StanceOptions::default(), &never).unwrap();
        assert!(!angles.is_empty());
        for angle in angles {
            let next = return_map(
                &p,
                &Apex { speed, height },
                angle,
                &StanceOptions::default(),
            )
            .unwrap()
            .unwrap();
            assert!((next.speed - speed).abs() < 1e-8, "angle {angle}: {next:?}");
            assert!((next.height - height).abs() < 1e-8);
        }
    }

    #[test]
    fn hop_reference_samples_stance_then_flight() {
        let p = params();
        let td = touchdown(-0.2, 1.0, 0.5);
        let dt = 1e-3;
        let reference = hop_reference(
            &p,
            &td,
            dt,
            FlightEnd::TouchdownHeight,
            &StanceOptions::default(),
        )
        .unwrap();
        assert!(reference.failure.is_none());
        assert!(
            reference.liftoff_time < reference.apex_time
                && reference.apex_time < reference.touchdown_time
        );
        for (i, row) in reference.samples.iter().enumerate() {
            assert_eq!(row[0], i as f64 * dt);
        }
        let last = reference.samples.last().unwrap();
        assert!(reference.touchdown_time - last[0] < dt);
        assert!((reference.touchdown_state[2] - td[2]).abs() < 1e-12);
        let end = stance_end(&p, &td, &StanceOptions::default())
            .unwrap()
            .unwrap();
        assert_eq!(end.liftoff, reference.liftoff_state);
    }

    #[test]
    fn a_tiny_dt_is_an_error_naming_dt_and_the_bound() {
        let td = [-0.199, 1.0, 0.9798, -0.5];
        let opts = StanceOptions::default();
        let error = hop_reference(&params(), &td, 1e-12, FlightEnd::TouchdownHeight, &opts)
            .unwrap_err()
            .to_string();
        assert!(error.contains("dt") && error.contains("1000000"), "{error}");
        // A flight too long to sample: the flight bound names dt as well.
        let slow = SlipParams::new(47.9, 1.0, 12_000.0, 1e-6).unwrap();
        let error = hop_reference(&slow, &td, 1e-3, FlightEnd::TouchdownHeight, &opts)
            .unwrap_err()
            .to_string();
        assert!(error.contains("dt") && error.contains("1000000"), "{error}");
    }

    #[test]
    fn a_stance_that_never_lifts_off_ends_within_the_step_bound() {
        // At rest below the rest length: the mass bounces on its spring forever.
        let p = params();
        let opts = StanceOptions {
            t_max: 1e300,
            max_steps: 1000,
            ..StanceOptions::default()
        };
        let trajectory = stance(&p, &[0.0, 0.0, 0.99, 0.0], &opts).unwrap();
        assert!(matches!(trajectory.end, Err((Failure::NoLiftoff, _))));
        assert_eq!(trajectory.t.len(), 1001);
        let too_many = StanceOptions {
            max_steps: MAX_STANCE_STEPS + 1,
            ..opts
        };
        let error = stance(&p, &[0.0, 0.0, 0.99, 0.0], &too_many).unwrap_err();
        assert!(error.to_string().contains("max_steps"), "{error}");
    }

    #[test]
    fn results_beyond_f64_are_errors_not_infinities() {
        let p = params();
        let error = energies(&p, &[[0.0, 1e200, 0.5, 0.0]]).unwrap_err();
        assert!(error.to_string().contains("states"), "{error}");
        assert!(SlipParams::new(1e-300, 1.0, 1e300, 9.81).is_err());
        let beyond = Apex {
            speed: 1.0,
            height: f64::INFINITY,
        };
        let error = checked_apex(Ok(beyond)).unwrap_err();
        assert!(error.to_string().contains("apex_height"), "{error}");
        assert_eq!(
            checked_apex(Err(Failure::NoTouchdown)),
            Ok(Err(Failure::NoTouchdown))
        );
    }

    #[test]
    fn a_raised_interrupt_stops_a_batch() {
        let p = [params()];
        let states = vec![touchdown(-0.2, 1.0, 0.5); 16];
        let interrupt = Interrupt::default();
        interrupt.raise();
        let opts = StanceOptions::default();
        assert_eq!(
            stance_batch(&p, &states, &opts, &interrupt),
            Err(MelpError::Interrupted)
        );
        assert_eq!(
            fixed_points(&p[0], 1.0, 1.05, &opts, &interrupt),
            Err(MelpError::Interrupted)
        );
    }

    #[test]
    fn batch_equals_serial_bitwise() {
        let p = [params()];
        let states: Vec<_> = (0..64)
            .map(|i| touchdown(-0.3 + 0.01 * i as f64, 0.5 + 0.01 * i as f64, 0.4))
            .collect();
        let opts = StanceOptions::default();
        let never = Interrupt::default();
        let serial = stance_batch_serial(&p, &states, &opts, &never).unwrap();
        for threads in [1, 2, 3] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let parallel = pool
                .install(|| stance_batch(&p, &states, &opts, &never))
                .unwrap();
            for (a, b) in serial.iter().zip(&parallel) {
                let (a, b) = (a.unwrap(), b.unwrap());
                assert_eq!(a.duration.to_bits(), b.duration.to_bits());
                for (x, y) in a.liftoff.iter().zip(b.liftoff) {
                    assert_eq!(x.to_bits(), y.to_bits());
                }
            }
        }
    }
}
