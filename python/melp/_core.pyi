"""Type stubs of the Rust extension ``melp._core`` (see melp.slip, melp.policy, melp.ars).

Every function and method raises ``ValueError`` naming the argument for bad
input (non-finite or out-of-range values, wrong shapes, dtypes or types,
integers out of range, sizes above their bounds); a Rust panic, a bug,
is a ``ValueError`` too ("internal error in melp._core"), never a
``PanicException``. The batch functions and ``fixed_points`` stop on Ctrl-C
(``KeyboardInterrupt``).
"""

from collections.abc import Mapping, Sequence
from os import PathLike
from typing import Any, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

__version__: str

FloatArray = NDArray[np.float64]

# ---------------------------------------------------------------- melp.slip

class SlipParams:
    """SLIP parameters (SI): mass (kg), leg_length (m), stiffness (N/m), gravity (m/s²)."""

    def __init__(
        self, mass: float, leg_length: float, stiffness: float, gravity: float = 9.81
    ) -> None: ...
    @property
    def mass(self) -> float: ...
    @property
    def leg_length(self) -> float: ...
    @property
    def stiffness(self) -> float: ...
    @property
    def gravity(self) -> float: ...

class StanceResult:
    @property
    def t(self) -> FloatArray:
        """(n,) accepted step times, s since touchdown."""
    @property
    def states(self) -> FloatArray:
        """(n, 4) COM states [x, xdot, z, zdot] relative to the foot."""
    @property
    def liftoff(self) -> FloatArray:
        """(4,) COM state at liftoff (NaN on failure)."""
    @property
    def duration(self) -> float:
        """Stance duration, s (the failure time on failure)."""
    @property
    def failure(self) -> str | None: ...

class HopReference:
    @property
    def dt(self) -> float: ...
    @property
    def samples(self) -> FloatArray:
        """(n, 7) rows [t, x, xdot, xddot, z, zdot, zddot]."""
    @property
    def t(self) -> FloatArray: ...
    @property
    def x(self) -> FloatArray: ...
    @property
    def xdot(self) -> FloatArray: ...
    @property
    def xddot(self) -> FloatArray: ...
    @property
    def z(self) -> FloatArray: ...
    @property
    def zdot(self) -> FloatArray: ...
    @property
    def zddot(self) -> FloatArray: ...
    @property
    def liftoff_time(self) -> float: ...
    @property
    def apex_time(self) -> float: ...
    @property
    def touchdown_time(self) -> float: ...
    @property
    def liftoff_state(self) -> FloatArray: ...
    @property
    def touchdown_state(self) -> FloatArray: ...
    @property
    def failure(self) -> str | None: ...
    def at(self, t: float) -> FloatArray:
        """(7,) reference row at t (s since touchdown), linearly interpolated."""
    def __len__(self) -> int: ...

def stance(
    params: SlipParams,
    touchdown_state: ArrayLike,
    rtol: float = 1e-10,
    atol: float = 1e-12,
    t_max: float = 5.0,
) -> StanceResult:
    """Failure "no_liftoff" after t_max (s) or 50,000 solver steps (< 0.1 s)."""

def stance_batch(
    params: SlipParams | Sequence[SlipParams],
    touchdown_states: ArrayLike,
    rtol: float = 1e-10,
    atol: float = 1e-12,
    t_max: float = 5.0,
    threads: int | None = None,
) -> tuple[FloatArray, FloatArray]:
    """(liftoff_states (B, 4), durations (B,)); NaN rows where stance failed."""

@overload
def energy(params: SlipParams, states: Sequence[float]) -> float: ...
@overload
def energy(params: SlipParams, states: ArrayLike) -> float | FloatArray: ...
def hop_reference(
    params: SlipParams,
    touchdown_state: ArrayLike,
    dt: float,
    touchdown_angle: float | None = None,
    rtol: float = 1e-10,
    atol: float = 1e-12,
    t_max: float = 5.0,
) -> HopReference:
    """At most 1,000,000 samples (stance and flight at dt), else ValueError naming dt."""

def hop_reference_batch(
    params: SlipParams | Sequence[SlipParams],
    touchdown_states: ArrayLike,
    dt: float,
    touchdown_angle: float | None = None,
    rtol: float = 1e-10,
    atol: float = 1e-12,
    t_max: float = 5.0,
    threads: int | None = None,
) -> list[HopReference]:
    """hop_reference for each row of touchdown_states (B, 4), in parallel;
    at most 10,000,000 samples in all."""

def return_map(
    params: SlipParams,
    speed: float,
    apex_height: float,
    touchdown_angle: float,
    rtol: float = 1e-10,
    atol: float = 1e-12,
) -> tuple[float, float]:
    """(next apex speed m/s, next apex height m); NaN on failure."""

def return_map_batch(
    params: SlipParams | Sequence[SlipParams],
    speeds: ArrayLike,
    apex_heights: ArrayLike,
    touchdown_angles: ArrayLike,
    rtol: float = 1e-10,
    atol: float = 1e-12,
    threads: int | None = None,
) -> tuple[FloatArray, FloatArray]: ...
def fixed_points(
    params: SlipParams,
    speed: float,
    apex_height: float,
    rtol: float = 1e-10,
    atol: float = 1e-12,
) -> FloatArray:
    """Touchdown angles (rad, ascending) of period-one gaits through the apex."""

# -------------------------------------------------------------- melp.policy

class SparseLinearPolicy:
    def __init__(
        self,
        weights: ArrayLike,
        mask: ArrayLike | None = None,
        observation_names: Sequence[str] | None = None,
        action_names: Sequence[str] | None = None,
    ) -> None: ...
    @property
    def shape(self) -> tuple[int, int]: ...
    @property
    def n_observations(self) -> int: ...
    @property
    def n_actions(self) -> int: ...
    @property
    def weights(self) -> FloatArray: ...
    @property
    def mask(self) -> NDArray[np.bool_]: ...
    @property
    def observation_names(self) -> list[str]: ...
    @property
    def action_names(self) -> list[str]: ...
    @property
    def observation_mean(self) -> FloatArray: ...
    @property
    def observation_std(self) -> FloatArray: ...
    def act(self, observation: ArrayLike) -> FloatArray: ...
    def parameters(self) -> FloatArray: ...
    def add_to_parameters(self, delta: ArrayLike) -> None: ...
    def set_weights(self, weights: ArrayLike) -> None: ...
    def set_normalization(self, mean: ArrayLike, std: ArrayLike) -> None: ...
    @property
    def controller_options(self) -> dict[str, Any]:
        """Options of the controller the policy was trained with, by name (empty: defaults)."""
    def set_controller_options(self, options: dict[str, Any]) -> None: ...
    def save(self, path: str | PathLike[str]) -> None: ...
    @staticmethod
    def load(path: str | PathLike[str]) -> SparseLinearPolicy: ...
    def to_json(self) -> str: ...
    @staticmethod
    def from_json(text: str) -> SparseLinearPolicy: ...

def act_batch(
    weights: ArrayLike,
    observations: ArrayLike,
    mean: ArrayLike | None = None,
    std: ArrayLike | None = None,
    threads: int | None = None,
) -> FloatArray:
    """(B, n_actions) actions of B policies (B, n_actions, n_obs) on (B, n_obs)."""

# ----------------------------------------------------------------- melp.ars

class RunningStats:
    def __init__(self, dim: int) -> None:
        """0 <= dim <= 2**20 components."""
    def push(self, observations: ArrayLike) -> None:
        """(dim,) or (n, dim); on error (including statistics overflowing f64) nothing is added."""
    def merge(self, other: RunningStats) -> None: ...
    @property
    def count(self) -> int: ...
    @property
    def mean(self) -> FloatArray: ...
    @property
    def variance(self) -> FloatArray: ...

class ARS:
    def __init__(
        self,
        policy: SparseLinearPolicy,
        n_directions: int = 8,
        top_directions: int | None = None,
        step_size: float = 0.02,
        noise: float = 0.03,
        version: str = "v2",
        seed: int = 0,
        unnormalized: Sequence[str | int] = (),
    ) -> None:
        """1 <= n_directions <= 100,000 and 2 n_directions n_actions n_observations <= 2**24;
        1 <= top_directions <= n_directions; 0 <= seed < 2**64."""
    def ask(self) -> FloatArray:
        """(2N, n_actions, n_observations): W + noise δ_k, then W − noise δ_k."""
    @property
    def normalization(self) -> tuple[FloatArray, FloatArray]: ...
    def tell(
        self, returns: ArrayLike, observations: RunningStats | ArrayLike | None = None
    ) -> dict[str, Any]:
        """Validates first: on error (including a mean, std, step or statistics that overflow
        f64) the state is unchanged."""
    @property
    def policy(self) -> SparseLinearPolicy: ...
    @property
    def iteration(self) -> int: ...
    @property
    def stats(self) -> RunningStats: ...
    @property
    def config(self) -> dict[str, Any]: ...
    def save(self, path: str | PathLike[str]) -> None:
        """Atomic; refuses a state that would not load back, so a good file is never replaced."""
    @staticmethod
    def load(path: str | PathLike[str]) -> ARS: ...
    def to_json(self) -> str: ...
    @staticmethod
    def from_json(text: str) -> ARS: ...

# ------------------------------------------------------ melp.digit.kinematics

class LegKinematics:
    """Digit's left leg as a serial chain in the base frame; ``side="right"`` mirrors it."""

    def __init__(
        self,
        positions: ArrayLike,
        quaternions: ArrayLike,
        axes: ArrayLike,
        sole: ArrayLike,
        tarsus: ArrayLike,
        ranges: ArrayLike,
    ) -> None:
        """(8, 3) body positions, (8, 4) quaternions (w, x, y, z), (8, 3) hinge axes,
        (3,) sole site, tarsus(knee) polynomial coefficients, (4, 2) joint ranges."""
    def foot_position(self, q: ArrayLike, side: str = "left") -> FloatArray:
        """(3,) sole position (m, base frame) at q = [hip_roll, hip_yaw, hip_pitch, knee]."""
    def inverse(
        self, target: ArrayLike, hip_yaw: float, guess: ArrayLike, side: str = "left"
    ) -> tuple[FloatArray, float, bool]:
        """(q (4,), residual (m), converged) putting the sole at target (m, base frame)."""
    def tarsus_angle(self, knee: float) -> tuple[float, float]:
        """(tarsus, d tarsus / d knee) of the left leg (rad)."""
    @property
    def ranges(self) -> FloatArray:
        """(4, 2) [lo, hi] of hip roll, hip yaw, hip pitch, knee (rad), left leg."""

class AnkleTransmission:
    """Toe (pitch, roll) to toe-A/B motor joint targets, a 2-D polynomial (left ankle)."""

    def __init__(
        self, coefficients: ArrayLike, pitch_range: ArrayLike, roll_range: ArrayLike
    ) -> None: ...
    def motor_targets(self, pitch: float, roll: float, side: str = "left") -> tuple[float, float]:
        """(toe_A, toe_B) motor joint targets (rad) for toe pitch and roll (rad)."""
    @property
    def degree(self) -> int: ...
    @property
    def coefficients(self) -> FloatArray: ...
    @property
    def pitch_range(self) -> tuple[float, float]: ...
    @property
    def roll_range(self) -> tuple[float, float]: ...

# ------------------------------------------------------- melp.digit.controller

OBSERVATION_NAMES: list[str]
ACTION_NAMES: list[str]
OBSERVATION_PARITY: list[float]
"""Sign of each observation under the left–right mirror (−1: lateral)."""
ACTION_PARITY: list[float]
"""Sign of each action under the left–right mirror (−1: lateral)."""
MIRROR_POLAR_SIGN: list[float]
"""(x, y, z) signs of a polar vector (position, velocity) under the mirror: (1, −1, 1)."""
MIRROR_AXIAL_SIGN: list[float]
"""(x, y, z) signs of an axial vector (angular velocity, quaternion vector part): (−1, 1, −1)."""
MIRROR_HINGE_SIGN: float
"""A right hinge's angle over its mirrored left twin's (−1); motor torques alike."""
MAX_NSIM: int
"""Most simulations of one BatchController."""
MAX_CONTROL_DT: float
"""Longest control period (s)."""
MAX_COMMAND_ACCELERATION: float
"""Largest controller option ``command_acceleration`` (m/s²)."""
MAX_FLIGHT_FOOT_LIFT: float
"""Largest controller option ``flight_foot_lift`` (m)."""
MAX_OBSERVATION_SPEED_GAIN: float
"""Largest magnitude (s/m) of an entry of the controller option ``observation_speed_gains``."""
MAX_VELOCITY_TRIM_LIMIT: float
"""Largest magnitude (m/s) of either bound of the controller option ``velocity_trim_limits``."""
MAX_ANKLE_DEGREE: int
"""Highest total degree of the ankle polynomial."""

def ankle_monomials(pitch: ArrayLike, roll: ArrayLike, degree: int) -> FloatArray:
    """(n, (degree+1)(degree+2)/2) monomials of the ankle polynomial at (n,) samples, in
    the order of AnkleTransmission: for k = 0..degree, pitch**(k-j) * roll**j, j = 0..k."""

def default_controller_config() -> dict[str, Any]:
    """The default phase-controller constants (lists for the arrays)."""

def controller_config(overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The defaults with ``overrides``, checked: an unknown name, a wrong type or a value
    out of its domain is a ValueError naming the option (``controller.<name>``). The
    baselines' groups (``raibert``, ``slip_tracking``, their ``balance``) merge name by
    name over the tuned defaults; ``law`` is "melp", "raibert" or "slip"."""

def check_episode_options(options: Mapping[str, Any], name: str = "options") -> None:
    """Checks obs_noise, randomize_scales, torque_limit_scale, seed (all optional)."""

class BatchController:
    """The MELP phase controller of ``nsim`` Digit simulations (see melp.digit.controller).

    Structured inputs are dicts (lists of dicts), converted field by field: an error
    names the option by its path. Reports are dicts of (nsim, ...) arrays: observation
    (nsim, 14), reward, terminated, diverged, flight (bool: the law's phase), airborne
    (bool: flight with the soles known off the ground), touchdowns, base_velocity (nsim,
    3), reference (nsim, 7), time, command (nsim, 3).
    """

    def __init__(
        self,
        layout: Mapping[str, Any],
        legs: LegKinematics,
        ankle: AnkleTransmission,
        nsim: int,
        config: Mapping[str, Any] | None = None,
    ) -> None:
        """``layout``: the RobotLayout (melp.digit.controller.robot_layout); ``config``:
        controller constants to override; 1 <= nsim <= MAX_NSIM."""
    @property
    def nsim(self) -> int: ...
    @property
    def config(self) -> dict[str, Any]:
        """The constants in force."""
    def reset(
        self,
        sims: Sequence[int],
        qpos: ArrayLike,
        qvel: ArrayLike,
        schedules: Sequence[Mapping[str, Any]],
        options: Sequence[Mapping[str, Any]],
    ) -> dict[str, NDArray[Any]]:
        """Starts episodes in ``sims`` (one CommandSchedule and one EpisodeOptions
        dict each, missing fields at their defaults); returns their first reports."""
    def set_command(
        self, sim: int, heading_velocity: float, lateral_velocity: float, heading_yaw: float
    ) -> None: ...
    def observe(
        self, qpos: ArrayLike, qvel: ArrayLike, diverged: NDArray[np.bool_] | None = None
    ) -> dict[str, NDArray[Any]]:
        """Reports after a control period; ``diverged`` (nsim,) marks the simulations
        the simulator found unstable (their episodes end as diverged)."""
    def act(self, actions: ArrayLike) -> FloatArray:
        """(nsim, nu) motor controls for (nsim, 14) actions."""
    def act_policy(
        self, weights: ArrayLike, mean: ArrayLike | None = None, std: ArrayLike | None = None
    ) -> FloatArray: ...
    def step_policy(
        self,
        qpos: ArrayLike,
        qvel: ArrayLike,
        weights: ArrayLike,
        mean: ArrayLike | None = None,
        std: ArrayLike | None = None,
        diverged: NDArray[np.bool_] | None = None,
    ) -> tuple[dict[str, NDArray[Any]], FloatArray]: ...
    def act_law(self) -> FloatArray:
        """(nsim, nu) motor controls of the baseline law in force (config ``law``
        "raibert" or "slip") from the last observed state; ValueError under "melp"."""
    def step_law(
        self, qpos: ArrayLike, qvel: ArrayLike, diverged: ArrayLike | None = None
    ) -> tuple[dict[str, NDArray[Any]], FloatArray]:
        """``observe`` (with the same ``diverged`` mask) then ``act_law`` in one
        parallel call: ``(reports, ctrl)``."""
