"""The training configuration: the shipped ``default.toml``, a user file, overrides.

    from melp.train.config import load_config

    config = load_config("my.toml", {"seed": 3, "iterations": 50})
    config.directions, config.heading_velocity        # 8, (0.0, 0.2)
    text = config.to_toml()                           # reads back to the same config

Rules that matter:

* Every key and its default is in ``default.toml`` beside this file, with its
  meaning; a key it does not list is a ``ValueError``, and so is a value of the
  wrong type or out of range (the message names the key).
* Precedence: defaults < the ``--config`` file < command-line overrides.
* :meth:`TrainConfig.to_toml` writes every key, so a run directory's
  ``config.toml`` reproduces the run with ``--config``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

from melp._core import (
    MAX_COMMAND_ACCELERATION,
    MAX_FLIGHT_FOOT_LIFT,
    OBSERVATION_NAMES,
)
from melp.digit.controller import DEFAULT_CONFIG as DEFAULT_CONTROLLER
from melp.digit.controller import (
    FLIGHT_RESIDUALS,
    HIP_YAW_IN_STANCE,
    REWARD_FORMS,
    controller_config,
)
from melp.digit.terrain import TERRAINS

DEFAULT_CONFIG_PATH = Path(__file__).with_name("default.toml")
VERSIONS = ("v1", "v2")
SEARCH_SCALES = ("relative", "absolute")
MASK_NAMES = ("physical", "warm_start")
BACKENDS = ("local", "ray")
CONTROL_DT: float = DEFAULT_CONTROLLER["control_dt"]  # s, the control period training uses
CONTROLLER_KEYS = ("hip_yaw_in_stance", "command_acceleration", "flight_foot_lift",
                   "flight_residual", "leg_kp", "leg_kd", "jump_height", "observation_speed_gains",
                   "velocity_trim_gain", "velocity_trim_limits")  # fmt: skip
"""The keys that are controller options, recorded in a run's policy files when not the default."""


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """One training run's settings; see ``default.toml`` for each field."""

    seed: int
    iterations: int
    threads: int
    tensorboard: bool
    backend: str
    address: str
    workers: int
    snapshot_every: int
    directions: int
    top: int
    step_size: float
    noise: float
    version: str
    search_scale: str
    scale_floor: float
    mask: str
    initial_policy: str
    eval_episodes: int
    episode_seconds: float
    heading_velocity: tuple[float, float]
    lateral_velocity: tuple[float, float]
    velocity_ramp_probability: float
    quasi_static_yaw: bool
    turn_probability: float
    zero_command_probability: float
    shared_episodes: bool
    obs_noise: float
    randomize_scales: float
    torque_limit_min: float
    push_forward_max: float
    push_lateral_max: float
    mass_scale: tuple[float, float]
    initial_speed_std: float
    terrain: str
    slope_deg: float
    step_height: float
    slope_probability: float
    slope_range: tuple[float, float]
    slope_in_place: bool
    model_path: str
    timestep: float
    reward_weights: tuple[float, float, float, float]
    reward_form: str
    hip_yaw_in_stance: str
    command_acceleration: float
    flight_foot_lift: float
    flight_residual: str
    leg_kp: tuple[float, float, float]
    leg_kd: tuple[float, float, float]
    jump_height: tuple[float, float]
    observation_speed_gains: tuple[float, ...]
    velocity_trim_gain: float
    velocity_trim_limits: tuple[float, float]

    def __post_init__(self) -> None:
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            object.__setattr__(self, field.name, _checked_type(field.name, field.type, value))
        self._check_ranges()

    def _check_ranges(self) -> None:
        def need(ok: bool, name: str, requirement: str) -> None:
            if not ok:
                raise ValueError(f"{name} must be {requirement}, got {getattr(self, name)!r}")

        need(self.seed >= 0, "seed", ">= 0")
        need(self.iterations >= 1, "iterations", ">= 1")
        need(self.threads >= 0, "threads", ">= 0 (0: one per core)")
        need(self.backend in BACKENDS, "backend", f"one of {BACKENDS}")
        need(self.workers >= 0, "workers", ">= 0 (0: one per CPU of the cluster)")
        need(self.snapshot_every >= 0, "snapshot_every", ">= 0 (0: no snapshots)")
        need(self.directions >= 1, "directions", ">= 1")
        need(0 <= self.top <= self.directions, "top", f"in [0, directions = {self.directions}]")
        need(self.step_size > 0, "step_size", "> 0")
        need(self.noise > 0, "noise", "> 0")
        need(self.version in VERSIONS, "version", f"one of {VERSIONS}")
        need(self.search_scale in SEARCH_SCALES, "search_scale", f"one of {SEARCH_SCALES}")
        need(self.scale_floor > 0, "scale_floor", "> 0")
        need(self.mask in MASK_NAMES, "mask", f"one of {MASK_NAMES}")
        need(self.eval_episodes >= 0, "eval_episodes", ">= 0")
        need(self.episode_seconds > 0, "episode_seconds", "> 0 s")
        for name in ("heading_velocity", "lateral_velocity"):
            lo, hi = getattr(self, name)
            need(lo <= hi, name, "[lo, hi] with lo <= hi")
        need(0.0 <= self.velocity_ramp_probability <= 1.0, "velocity_ramp_probability", "in [0, 1]")
        need(0.0 <= self.turn_probability <= 1.0, "turn_probability", "in [0, 1]")
        need(0.0 <= self.zero_command_probability <= 1.0, "zero_command_probability", "in [0, 1]")
        need(self.obs_noise >= 0, "obs_noise", ">= 0")
        need(0.0 <= self.randomize_scales < 1.0, "randomize_scales", "in [0, 1)")
        need(0.0 < self.torque_limit_min <= 1.0, "torque_limit_min", "in (0, 1]")
        need(self.push_forward_max >= 0, "push_forward_max", ">= 0 N")
        need(self.push_lateral_max >= 0, "push_lateral_max", ">= 0 N")
        lo, hi = self.mass_scale
        need(0.0 < lo <= hi <= 10.0, "mass_scale", "[lo, hi] with 0 < lo <= hi <= 10")
        need(0.0 <= self.initial_speed_std <= 1.0, "initial_speed_std", "in [0, 1] m/s")
        need(self.terrain in TERRAINS, "terrain", f"one of {TERRAINS}")
        need(-45.0 < self.slope_deg < 45.0, "slope_deg", "in (-45, 45) deg")
        need(0.0 < self.step_height <= 0.5, "step_height", "in (0, 0.5] m")
        need(0.0 <= self.slope_probability <= 1.0, "slope_probability", "in [0, 1]")
        need(self.slope_probability == 0.0 or self.terrain == "flat", "slope_probability",
             '0 unless terrain = "flat" (the slopes replace the flat floor)')  # fmt: skip
        lo, hi = self.slope_range
        need(-45.0 < lo <= hi < 45.0, "slope_range", "[lo, hi] deg with -45 < lo <= hi < 45")
        steps = round(CONTROL_DT / self.timestep) if self.timestep > 0 else 0
        need(
            self.timestep == 0.0
            or (steps >= 1 and math.isclose(steps * self.timestep, CONTROL_DT)),
            "timestep",
            "0 (the model's) or a divisor of the 1 ms control step",
        )
        need(all(w > 0 for w in self.reward_weights), "reward_weights", "four numbers > 0")
        need(self.reward_form in REWARD_FORMS, "reward_form", f"one of {REWARD_FORMS}")
        need(self.hip_yaw_in_stance in HIP_YAW_IN_STANCE, "hip_yaw_in_stance",
             f"one of {HIP_YAW_IN_STANCE}")  # fmt: skip
        need(0.0 <= self.command_acceleration <= MAX_COMMAND_ACCELERATION, "command_acceleration",
             f"in [0, {MAX_COMMAND_ACCELERATION:g}] m/s^2 (0: none)")  # fmt: skip
        need(0.0 <= self.flight_foot_lift <= MAX_FLIGHT_FOOT_LIFT, "flight_foot_lift",
             f"in [0, {MAX_FLIGHT_FOOT_LIFT:g}] m (0: none)")  # fmt: skip
        need(self.flight_residual in FLIGHT_RESIDUALS, "flight_residual",
             f"one of {FLIGHT_RESIDUALS}")  # fmt: skip
        for name in ("leg_kp", "leg_kd"):
            need(all(g > 0 for g in getattr(self, name)), name,
                 "three numbers > 0 (hip roll, hip pitch, knee)")  # fmt: skip
        need(len(self.observation_speed_gains) == len(OBSERVATION_NAMES),
             "observation_speed_gains", f"{len(OBSERVATION_NAMES)} numbers (s/m, one per "
             "observation)")  # fmt: skip
        # the controller's own bounds, named as it names them
        controller_config(
            {
                "jump_height": list(self.jump_height),
                "observation_speed_gains": list(self.observation_speed_gains),
                "velocity_trim_gain": self.velocity_trim_gain,
                "velocity_trim_limits": list(self.velocity_trim_limits),
            }
        )
        for name in ("initial_policy", "model_path"):
            path = getattr(self, name)
            need(path == "" or Path(path).is_file(), name, '"" or an existing file')

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> TrainConfig:
        """A config from defaults updated by ``values``; unknown keys are errors."""
        unknown = sorted(set(values) - set(_DEFAULTS))
        if unknown:
            raise ValueError(f"unknown config key(s) {unknown}; known: {sorted(_DEFAULTS)}")
        return cls(**{**_DEFAULTS, **values})

    def replace(self, **changes: Any) -> TrainConfig:
        return TrainConfig.from_mapping({**self.to_dict(), **changes})

    def to_dict(self) -> dict[str, Any]:
        """JSON/TOML-ready values (tuples as lists)."""
        return {
            k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(self).items()
        }

    def to_toml(self) -> str:
        """Every key in TOML; ``load_config`` of it gives this config back exactly."""
        lines = ["# melp.train configuration (every key; see melp/train/default.toml)"]
        for key, value in self.to_dict().items():
            lines.append(f"{key} = {_toml_value(value)}")
        return "\n".join(lines) + "\n"

    @property
    def controller_options(self) -> dict[str, Any]:
        """The controller options of this run that differ from the controller's defaults:
        what its policy files record (``SparseLinearPolicy.controller_options``) and
        ``melp.eval``/``melp.play`` then run them with."""
        values = self.to_dict()
        return {k: values[k] for k in CONTROLLER_KEYS if values[k] != DEFAULT_CONTROLLER[k]}

    @property
    def top_directions(self) -> int:
        """b: ``top``, or every direction when ``top`` is 0."""
        return self.top or self.directions

    @property
    def nsim(self) -> int:
        """Simulations of one iteration: 2 per direction plus the evaluation episodes."""
        return 2 * self.directions + self.eval_episodes


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)  # repr round-trips floats; finite by validation
    if isinstance(value, str):
        return json.dumps(value)  # a TOML basic string
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {value!r} as TOML")


_FLOAT_TUPLES = {"tuple[float, float]": "two numbers",
                 "tuple[float, float, float]": "three numbers",
                 "tuple[float, float, float, float]": "four numbers"}  # fmt: skip


def _checked_type(name: str, annotation: str, value: Any) -> Any:
    """``value`` as the field's type; a mismatch is a ValueError naming ``name``."""
    if annotation == "bool":
        if not isinstance(value, bool):
            raise ValueError(f"{name} must be true or false, got {value!r}")
        return value
    if annotation == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"{name} must be an integer, got {value!r}")
        return value
    if annotation == "float":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"{name} must be a number, got {value!r}")
        if not math.isfinite(value):
            raise ValueError(f"{name} must be finite, got {value!r}")
        return float(value)
    if annotation == "str":
        if not isinstance(value, str):
            raise ValueError(f"{name} must be a string, got {value!r}")
        return value
    if annotation in _FLOAT_TUPLES:
        if not isinstance(value, (list, tuple)) or len(value) != annotation.count("float"):
            raise ValueError(f"{name} must be {_FLOAT_TUPLES[annotation]}, got {value!r}")
        return tuple(_checked_type(name, "float", v) for v in value)
    if annotation == "tuple[float, ...]":
        if not isinstance(value, (list, tuple)):
            raise ValueError(f"{name} must be a list of numbers, got {value!r}")
        return tuple(_checked_type(name, "float", v) for v in value)
    raise TypeError(f"no check for {annotation}")  # pragma: no cover


def read_toml(path: str | Path) -> dict[str, Any]:
    """The table of a TOML file; a missing or malformed file is a ValueError."""
    path = Path(path)
    try:
        with path.open("rb") as f:
            return tomllib.load(f)
    except FileNotFoundError:
        raise ValueError(f"config file {str(path)!r} does not exist") from None
    except (OSError, UnicodeDecodeError) as error:
        raise ValueError(f"cannot read config file {str(path)!r}: {error}") from None
    except tomllib.TOMLDecodeError as error:
        raise ValueError(f"config file {str(path)!r} is not valid TOML: {error}") from None


def load_config(
    path: str | Path | None = None, overrides: Mapping[str, Any] | None = None
) -> TrainConfig:
    """Defaults, updated by the file at ``path`` (if any), then by ``overrides``."""
    values = read_toml(path) if path is not None else {}
    unknown = sorted(set(values) - set(_DEFAULTS))
    if unknown:
        raise ValueError(
            f"unknown config key(s) {unknown} in {str(path)!r}; known: {sorted(_DEFAULTS)}"
        )
    return TrainConfig.from_mapping({**values, **(overrides or {})})


_DEFAULTS: dict[str, Any] = read_toml(DEFAULT_CONFIG_PATH)
if set(_DEFAULTS) != {f.name for f in dataclasses.fields(TrainConfig)}:  # pragma: no cover
    raise RuntimeError("default.toml and TrainConfig disagree on the keys")
