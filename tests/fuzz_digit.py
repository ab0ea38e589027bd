"""Fuzz targets of the Digit side: the hopping options, the batched rollouts,
the gymnasium environment, the Rust phase controller and its constants,
driven by :mod:`fuzz_runner` in a subprocess.

Cases mix plausible inputs (so that the calls reach the physics and the
controller) with hostile ones: NaN, infinities, zeros, the extremes of f64,
negative and huge integers, wrong shapes, dtypes and types, unknown options.
Checks: an observation or a reward is finite unless its simulation is flagged
diverged or terminated, and a call that fails changes nothing (the objects
fuzzed are compared with a twin that saw only the calls that succeeded).

Each target process builds its model once (about a second) and reuses it;
episodes last :data:`EPISODE_SECONDS`, so no call runs more than 20 control
steps. MuJoCo writes its warnings to ``MUJOCO_LOG.TXT`` in the working
directory: the child runs in a temporary one.
"""

from __future__ import annotations

import dataclasses
import functools
import os
import tempfile
from typing import Any

import gymnasium as gym
import numpy as np
from hypothesis import strategies as st

import melp.envs  # noqa: F401 (registers melp/DigitHop-v0)
from fuzz_runner import (
    WRONG_TYPES,
    BadResult,
    Target,
    hostile_arrays,
    hostile_ints,
    hostile_scalars,
)
from melp import _core
from melp.digit.controller import (
    FLIGHT_RESIDUALS,
    HIP_YAW_IN_STANCE,
    REWARD_FORMS,
    controller_config,
    make_controller,
)
from melp.hopping import LAWS, SCHEDULES, HopOptions, HopWorld
from melp.rollout import BatchRollout

#: Names an error may use besides the keyword arguments of a case.
ARGUMENT_NAMES = (
    "controller",
    "options",
    "schedules",
    "qpos",
    "qvel",
    "weights",
    "mean",
    "std",
    "diverged",
    "actions",
    "action",
    "command",
    "schedule",
    "seeds",
    "seed",
    "sims",
    "sim",
    "nsim",
    "nthread",
    "max_steps",
    "heading_velocity",
    "lateral_velocity",
    "heading_yaw",
    "control_dt",
    "timestep",
    "actuation_delay",
    "obs_noise",
    "torque_limit_scale",
    "pushes",
)

#: Episode length (s) of the rollouts and environments fuzzed: 20 control steps.
EPISODE_SECONDS = 0.02
NSIM = 2
DEFAULT_CONFIG = _core.default_controller_config()


def finite(values: Any) -> bool:
    return bool(np.all(np.isfinite(np.asarray(values, dtype=np.float64))))


def sometimes(default: Any, hostile: st.SearchStrategy[Any]) -> st.SearchStrategy[Any]:
    """The default half of the time, else a hostile value."""
    return st.one_of(st.just(default), hostile)


def named(error: Exception) -> bool:
    """Whether ``error`` names an argument (of :data:`ARGUMENT_NAMES`)."""
    return any(name in str(error) for name in ARGUMENT_NAMES)


def _in_scratch_directory() -> None:
    os.chdir(tempfile.mkdtemp(prefix="melp-fuzz-digit-"))


# ---------------------------------------------------------------- strategies


def config_value(default: Any) -> st.SearchStrategy[Any]:
    """A hostile value for a controller constant whose default is ``default``."""
    if isinstance(default, bool):
        return st.one_of(st.booleans(), st.sampled_from(WRONG_TYPES + [1, 0.5]))
    if isinstance(default, (int, float)):
        scale = max(1.0, abs(float(default)) * 4)
        return st.one_of(st.just(default), hostile_scalars(-scale, scale))
    if isinstance(default, str):
        # The valid names of the enum options, among hostile ones.
        names = [*LAWS, *HIP_YAW_IN_STANCE, *FLIGHT_RESIDUALS, *REWARD_FORMS]
        return st.sampled_from([default, "", *names, "nope", None, 1.0])
    if isinstance(default, list):
        shape = np.asarray(default, dtype=np.float64).shape
        scale = max(1.0, float(np.max(np.abs(default), initial=1.0)) * 4)
        return st.one_of(st.just(default), hostile_arrays(shape, -scale, scale))
    if isinstance(default, dict):
        return st.one_of(
            st.just(default), controller_overrides(default), st.sampled_from(WRONG_TYPES)
        )
    return st.sampled_from(WRONG_TYPES)


def controller_overrides(defaults: dict[str, Any]) -> st.SearchStrategy[dict[str, Any]]:
    """A few constants of ``defaults`` set to hostile values, sometimes an unknown one."""
    keys = sorted(k for k in defaults if k != "law")
    one = st.sampled_from(keys).flatmap(lambda k: st.tuples(st.just(k), config_value(defaults[k])))
    unknown = st.tuples(st.sampled_from(["kp", "", "control-dt", "Law"]), hostile_scalars())
    return st.lists(st.one_of(one, one, one, unknown), max_size=3).map(dict)


def command_values() -> st.SearchStrategy[Any]:
    return st.one_of(
        st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3),
        hostile_arrays((3,), -2.0, 2.0),
    )


SCHEDULE_NAMES = sometimes("constant", st.sampled_from([*SCHEDULES, "ramp", "", None, 3]))

#: HopOptions by name: plausible values, hostile ones, unknown names.
HOP_OPTIONS = {
    "terrain": st.sampled_from(["flat", "slope", "steps", "rough", "moon", "", None, 1.0]),
    "slope_deg": hostile_scalars(-60.0, 60.0),
    "step_height": hostile_scalars(-0.1, 1.0),
    "push_force": st.one_of(st.just((5.0, 0.0, 0.0)), hostile_arrays((3,), -1e3, 1e3)),
    "obs_noise": hostile_scalars(-0.1, 1.0),
    "randomize_scales": hostile_scalars(-0.1, 1.0),
    "torque_limit_scale": hostile_scalars(-0.5, 3.0),
    "max_seconds": hostile_scalars(-1.0, 1e4),
    "terrain_seed": hostile_ints(0, 2**40),
    "controller": st.one_of(controller_overrides(DEFAULT_CONFIG), st.sampled_from(WRONG_TYPES)),
    "timestep": st.one_of(st.none(), hostile_scalars(1e-6, 1e-2), st.just(2.5e-4)),
    "mass_scale": hostile_scalars(-1.0, 3.0),
    "floor_friction": st.one_of(st.none(), hostile_scalars(-1.0, 3.0)),
    "actuation_delay": st.one_of(st.just(0.002), hostile_scalars(-0.01, 0.1)),
    "law": st.sampled_from(["melp", "raibert", "slip", "MELP", "", None, 0]),
    "colour": hostile_scalars(),
}


#: An option's error names the option.
ARGUMENT_NAMES += (*HOP_OPTIONS, *DEFAULT_CONFIG)


def hop_options(max_size: int = 3) -> st.SearchStrategy[dict[str, Any]]:
    """A few options set, the rest at their defaults."""
    names = sorted(HOP_OPTIONS)
    return st.lists(st.sampled_from(names), max_size=max_size, unique=True).flatmap(
        lambda chosen: st.fixed_dictionaries({k: HOP_OPTIONS[k] for k in chosen})
    )


# ---------------------------------------------------------------- options


def hop_options_from_kwargs(case: dict[str, Any]) -> Any:
    options = HopOptions.from_kwargs(**case["options"])
    numbers = [options.slope_deg, options.step_height, *options.push_force, options.max_seconds]
    if not finite(numbers):
        raise BadResult(f"accepted non-finite options {options}")
    return options


def controller_config_of(case: dict[str, Any]) -> Any:
    config = controller_config(case["overrides"])
    if set(config) != set(DEFAULT_CONFIG):
        raise BadResult(f"the constants changed names: {sorted(set(config) ^ set(DEFAULT_CONFIG))}")
    return config


def check_config(result: Any, case: dict[str, Any]) -> str | None:
    def numbers(value: Any) -> list[float]:
        if isinstance(value, dict):
            return [x for v in value.values() for x in numbers(v)]
        if isinstance(value, (list, tuple)):
            return [x for v in value for x in numbers(v)]
        return [float(value)] if isinstance(value, (int, float)) else []

    values = numbers(result)
    return None if finite(values) else "non-finite constants accepted"


# ---------------------------------------------------------------- rollouts


@functools.cache
def shared_rollout() -> BatchRollout:
    """One rollout per target process (compiling the model takes a second)."""
    _in_scratch_directory()
    return BatchRollout(NSIM, max_seconds=EPISODE_SECONDS)


def reference_run(rollout: BatchRollout) -> tuple[bytes, ...]:
    """A short fixed run, as bytes: equal before and after a failed call."""
    result = rollout.run(np.zeros((NSIM, 14, 14)), max_steps=3, seeds=[7, 8])
    return tuple(np.asarray(v).tobytes() for v in (result.returns, result.lengths, result.diverged))


def new_rollout(case: dict[str, Any]) -> Any:
    """BatchRollout construction: hostile nsim, nthread and options."""
    _in_scratch_directory()
    options = {"max_seconds": EPISODE_SECONDS, **case["options"]}
    rollout = BatchRollout(case["nsim"], case["nthread"], **options)
    if rollout.nsim != case["nsim"] or rollout.world.max_steps < 1:
        raise BadResult(f"nsim {rollout.nsim}, max_steps {rollout.world.max_steps}")
    return rollout.nsim


@functools.cache
def shared_reference() -> tuple[bytes, ...]:
    """:func:`reference_run` of the shared rollout before any hostile call."""
    return reference_run(shared_rollout())


def rollout_run(case: dict[str, Any]) -> Any:
    """One run with hostile arguments; a failed run leaves the rollout as it was."""
    rollout = shared_rollout()
    reference = shared_reference()
    try:
        result = rollout.run(**case)
    except (ValueError, TypeError):
        if reference_run(rollout) != reference:
            raise BadResult("a failed run changed the next run's result") from None
        raise
    steps = case.get("max_steps") or rollout.world.max_steps
    ended = result.diverged | result.terminated
    if not np.all(np.isfinite(result.returns) | ended):
        raise BadResult(f"non-finite returns {result.returns} of running simulations")
    if not finite(result.observations_seen) and not result.diverged.any():
        raise BadResult("non-finite observations with no simulation diverged")
    if np.any(result.lengths > steps) or np.any(result.lengths < 0):
        raise BadResult(f"lengths {result.lengths} for max_steps {steps}")
    return result.returns


WEIGHTS = st.one_of(
    st.just(np.zeros((NSIM, 14, 14))),
    st.floats(-1.0, 1.0).map(lambda v: np.full((NSIM, 14, 14), v)),
    st.sampled_from([1e6, 1e300, -1e300]).map(lambda v: np.full((NSIM, 14, 14), v)),
    hostile_arrays((NSIM, 14, 14), -1e3, 1e3),
)
RUN_CASES = st.fixed_dictionaries(
    {"weights": WEIGHTS, "max_steps": sometimes(5, hostile_ints(1, 25))},
    optional={
        "mean": hostile_arrays((14,), -1e300, 1e300),
        "std": st.one_of(st.just(np.full(14, 1e-300)), hostile_arrays((14,), 1e-300, 1e3)),
        "commands": st.one_of(
            st.lists(command_values(), min_size=NSIM, max_size=NSIM),
            hostile_arrays((NSIM, 3), -1e3, 1e3),
        ),
        "schedule": st.one_of(SCHEDULE_NAMES, st.lists(SCHEDULE_NAMES, max_size=NSIM + 1)),
        "seeds": st.one_of(
            st.lists(hostile_ints(0, 2**64 - 1), min_size=NSIM, max_size=NSIM),
            st.sampled_from(WRONG_TYPES[:5]),
        ),
        "torque_limit_scales": st.one_of(
            hostile_arrays((NSIM,), -1.0, 2.0), st.sampled_from(WRONG_TYPES[:5])
        ),
        "pushes": st.one_of(hostile_arrays((NSIM, 3), -1e3, 1e3), st.sampled_from(WRONG_TYPES[:5])),
    },
)


# ---------------------------------------------------------------- the environment


@functools.cache
def shared_env() -> gym.Env:
    _in_scratch_directory()
    return gym.make("melp/DigitHop-v0", max_seconds=EPISODE_SECONDS)


def make_env(case: dict[str, Any]) -> Any:
    """gym.make with hostile options, then one reset and one step."""
    _in_scratch_directory()
    env = gym.make("melp/DigitHop-v0", **{"max_seconds": EPISODE_SECONDS, **case["options"]})
    observation, _ = env.reset(seed=0)
    observation, reward, terminated, _, info = env.step(np.zeros(14))
    if not (finite(observation) and np.isfinite(reward)) and not (terminated or info["diverged"]):
        raise BadResult(f"non-finite observation or reward {reward} of a running episode")
    return observation


def env_episode(case: dict[str, Any]) -> Any:
    """reset with hostile seeds and commands, then hostile actions; a failed reset
    or step leaves the simulation as it was."""
    env = shared_env()
    base = env.unwrapped
    env.reset(seed=0)
    before = (base.np_random.bit_generator.state, base.data.qpos.copy(), base.data.time)
    try:
        observation, info = env.reset(seed=case["seed"], options=case["reset_options"])
    except (ValueError, TypeError):
        after = (base.np_random.bit_generator.state, base.data.qpos, base.data.time)
        if (
            before[0] != after[0]
            or not np.array_equal(before[1], after[1])
            or before[2] != after[2]
        ):
            raise BadResult("a failed reset changed the environment") from None
        observation, info = env.reset(seed=0)
    if not finite(observation):
        raise BadResult("non-finite first observation")
    for action in case["actions"]:
        before = (base.data.qpos.copy(), base.data.qvel.copy(), base.data.time)
        try:
            observation, reward, terminated, truncated, info = env.step(action)
        except (ValueError, TypeError) as error:
            if not named(error):
                raise  # counted as unnamed_error
            after = (base.data.qpos, base.data.qvel, base.data.time)
            if not all(np.array_equal(a, b) for a, b in zip(before, after, strict=True)):
                raise BadResult("a failed step moved the simulation") from None
            continue
        ended = terminated or info["diverged"]
        if not (finite(observation) and np.isfinite(reward)) and not ended:
            raise BadResult(f"non-finite observation or reward {reward} of a running episode")
        if terminated or truncated:
            break
    return observation


ACTIONS = st.one_of(
    st.lists(st.floats(-10.0, 10.0), min_size=14, max_size=14).map(np.array),
    st.sampled_from([1e6, 1e300, -1e300, np.nan]).map(lambda v: np.full(14, v)),
    hostile_arrays((14,), -1e3, 1e3),
)
ENV_CASES = st.fixed_dictionaries(
    {
        "seed": sometimes(0, st.one_of(st.none(), hostile_ints(0, 2**64 - 1))),
        "reset_options": st.one_of(
            st.fixed_dictionaries(
                {}, optional={"command": command_values(), "schedule": SCHEDULE_NAMES}
            ),
            st.sampled_from([None, {"commands": [0, 0, 0]}, {"command": None}]),
        ),
        "actions": st.lists(ACTIONS, min_size=1, max_size=6),
    }
)


# ---------------------------------------------------------------- the controller


@functools.cache
def shared_world() -> HopWorld:
    _in_scratch_directory()
    return HopWorld(HopOptions(max_seconds=EPISODE_SECONDS))


#: Digit's position and velocity sizes (the model's nq, nv).
DIGIT_NQ, DIGIT_NV = 61, 54


@dataclasses.dataclass(frozen=True)
class Standing:
    """A plausible state argument: the standing ``qpos`` (or a zero ``qvel``)
    plus ``scale`` × a fixed unit noise, made when the call runs."""

    which: str
    scale: float

    def array(self, world: HopWorld) -> np.ndarray:
        rest = world.initial_qpos if self.which == "qpos" else world.initial_qvel
        noise = np.random.default_rng(0).standard_normal((NSIM, rest.size))
        return rest + self.scale * noise


def twin_controllers() -> tuple[_core.BatchController, _core.BatchController, HopWorld]:
    world = shared_world()
    return (*(make_controller(world.model, NSIM, world.options.controller) for _ in "ab"), world)


def controller_calls(case: dict[str, Any]) -> Any:
    """A sequence of hostile controller calls on a controller and, where they
    succeed, on its twin: the twins must then report the same bits, so a failed
    call changed nothing; reports are finite or their simulation is ended."""
    fuzzed, twin, world = twin_controllers()
    qpos = np.broadcast_to(world.initial_qpos, (NSIM, world.model.nq)).copy()
    qvel = np.zeros((NSIM, world.model.nv))
    start = ([0, 1], qpos, qvel, [world.schedule((0.3, 0.0, 0.0), seed=s) for s in (1, 2)],
             [world.episode_options(s) for s in (3, 4)])  # fmt: skip
    for controller in (fuzzed, twin):
        controller.reset(*start)
    first_failure: Exception | None = None
    for method, drawn in case["calls"]:
        args = tuple(a.array(world) if isinstance(a, Standing) else a for a in drawn)
        try:
            result = getattr(fuzzed, method)(*args)
        except (ValueError, TypeError) as error:
            if not named(error):
                raise  # counted as unnamed_error
            first_failure = first_failure or error
            continue
        twin_result = getattr(twin, method)(*args)
        _same(result, twin_result, method)
        report = result[0] if isinstance(result, tuple) else result
        if isinstance(report, dict):
            ended = report["terminated"] | report["diverged"]
            rows = np.isfinite(report["observation"]).all(axis=1) & np.isfinite(report["reward"])
            if not np.all(rows | ended):
                raise BadResult(f"{method}: non-finite report of a running simulation")
        if isinstance(result, tuple) or (isinstance(result, np.ndarray) and result.ndim == 2):
            ctrl = result[1] if isinstance(result, tuple) else result
            if not finite(ctrl):
                raise BadResult(f"{method}: non-finite controls")
    _same(fuzzed.observe(qpos, qvel), twin.observe(qpos, qvel), "observe after the calls")
    if first_failure is not None:  # the outcome is the first failure's (named) error
        raise first_failure
    return None


def _same(a: Any, b: Any, method: str) -> None:
    if isinstance(a, tuple):
        for x, y in zip(a, b, strict=True):
            _same(x, y, method)
    elif isinstance(a, dict):
        for key in a:
            if np.asarray(a[key]).tobytes() != np.asarray(b[key]).tobytes():
                raise BadResult(
                    f"{method}: {key} differs from the twin's (a failed call changed it)"
                )
    elif a is not None and np.asarray(a).tobytes() != np.asarray(b).tobytes():
        raise BadResult(f"{method}: differs from the twin's (a failed call changed it)")


def _controller_args() -> dict[str, st.SearchStrategy[tuple]]:
    """The arguments of each method: hostile ones, often plausible."""
    world_nq, world_nv = DIGIT_NQ, DIGIT_NV

    def state(n: int) -> st.SearchStrategy[Any]:
        near = st.builds(Standing, st.just("qpos" if n == world_nq else "qvel"),
                         st.sampled_from([0.0, 0.01, 0.1, 1.0]))  # fmt: skip
        return st.one_of(near, near, hostile_arrays((NSIM, n), -1e3, 1e3))

    mask = st.one_of(
        st.none(),
        st.lists(st.booleans(), min_size=NSIM, max_size=NSIM).map(np.array),
        hostile_arrays((NSIM,), 0.0, 1.0),
    )
    weights = st.one_of(
        st.just(np.zeros((NSIM, 14, 14))), hostile_arrays((NSIM, 14, 14), -1e300, 1e300)
    )
    optional14 = st.one_of(st.none(), hostile_arrays((14,), -1e300, 1e300))
    schedule = st.one_of(
        st.builds(lambda c: HopWorld.schedule((c, 0.0, 0.0)), st.floats(-1, 1)),
        st.fixed_dictionaries({}, optional={
            "initial": st.fixed_dictionaries({}, optional={
                "heading_velocity": hostile_scalars(), "heading_yaw": hostile_scalars()}),
            "velocity_step": hostile_scalars(), "velocity_period": hostile_scalars(),
            "yaw_period": hostile_scalars(), "seed": hostile_ints(0, 2**64), "x": st.just(1)}),
        st.sampled_from(WRONG_TYPES),
    )  # fmt: skip
    options = st.one_of(
        st.fixed_dictionaries({}, optional={
            "obs_noise": hostile_scalars(0, 1), "randomize_scales": hostile_scalars(0, 1),
            "torque_limit_scale": hostile_scalars(0, 3), "seed": hostile_ints(0, 2**64)}),
        st.sampled_from(WRONG_TYPES),
    )  # fmt: skip
    sims = st.one_of(
        st.just([0, 1]), st.just([1]), st.lists(hostile_ints(0, 3), max_size=3),
        st.sampled_from(WRONG_TYPES),
    )  # fmt: skip
    return {
        "observe": st.tuples(state(world_nq), state(world_nv), mask),
        "act": st.tuples(hostile_arrays((NSIM, 14), -1e300, 1e300)),
        "act_policy": st.tuples(weights, optional14, optional14),
        "step_policy": st.tuples(
            state(world_nq), state(world_nv), weights, optional14, optional14, mask
        ),
        "step_law": st.tuples(state(world_nq), state(world_nv), mask),
        "act_law": st.just(()),
        "set_command": st.tuples(
            hostile_ints(0, 2), hostile_scalars(), hostile_scalars(), hostile_scalars()
        ),
        "reset": st.tuples(
            sims,
            state(world_nq),
            state(world_nv),
            st.lists(schedule, max_size=3),
            st.lists(options, max_size=3),
        ),
    }


CONTROLLER_ARGS = _controller_args()
#: The BatchController methods the controller target calls.
CONTROLLER_METHODS = set(CONTROLLER_ARGS)
CONTROLLER_CALL = st.sampled_from(sorted(CONTROLLER_ARGS)).flatmap(
    lambda method: st.tuples(st.just(method), CONTROLLER_ARGS[method])
)


CONTROLLER_CASES = st.fixed_dictionaries(
    {"calls": st.lists(CONTROLLER_CALL, min_size=1, max_size=5)}
)


# ---------------------------------------------------------------- targets

TARGETS = [
    Target(
        "hopping.HopOptions",
        st.fixed_dictionaries({"options": hop_options(4)}),
        hop_options_from_kwargs,
        known_cases=(
            {"options": {"controller": {"control_dt": float("nan")}}},
            {"options": {"controller": {"control_dt": 1e6}}},
            {"options": {"max_seconds": 1e300}},
            {"options": {"push_force": (float("inf"), 0.0, 0.0)}},
            # math.isfinite raised OverflowError on an int too large for a float.
            {"options": {"step_height": 10**400}},
            {"options": {"mass_scale": -(10**400)}},
        ),
    ),
    Target(
        "digit.controller.controller_config",
        st.fixed_dictionaries(
            {
                "overrides": st.one_of(
                    controller_overrides(DEFAULT_CONFIG), st.sampled_from(WRONG_TYPES)
                )
            }
        ),
        controller_config_of,
        check_config,
        known_cases=(
            {"overrides": {"control_dt": float("nan")}},
            {"overrides": {"law": "nope"}},
            # Converted by dict() before the core's check: a message naming nothing.
            {"overrides": "1.0"},
            {"overrides": object()},
            {"overrides": []},
        ),
    ),
    Target(
        "rollout.BatchRollout",
        st.fixed_dictionaries(
            {
                "nsim": sometimes(1, hostile_ints(1, 3)),
                "nthread": sometimes(0, hostile_ints(0, 2)),
                "options": hop_options(2),
            }
        ),
        new_rollout,
        interruptible=True,  # compiling the model takes about a second
        known_cases=(
            {"nsim": 2**63, "nthread": 0, "options": {}},
            {"nsim": -1, "nthread": 0, "options": {}},
            {"nsim": 1, "nthread": 10**30, "options": {}},
            {"nsim": 1, "nthread": 0, "options": {"timestep": 1e-9}},
        ),
    ),
    Target(
        "rollout.BatchRollout.run",
        RUN_CASES,
        rollout_run,
        setup=shared_reference,
        known_cases=(
            {"weights": np.full((NSIM, 14, 14), 1e300), "max_steps": 5},
            {"weights": np.zeros((NSIM, 14, 14)), "std": np.full(14, 1e-300), "max_steps": 5},
            {"weights": np.zeros((NSIM, 14, 14)), "max_steps": 2**63},
            # TypeErrors naming nothing, from numpy's conversion.
            {"weights": np.zeros((NSIM, 14, 14)), "max_steps": 2, "commands": object()},
            {"weights": [[object()]], "max_steps": 2},
        ),
    ),
    Target(
        "envs.DigitHop-v0.make",
        st.fixed_dictionaries({"options": hop_options(2)}),
        make_env,
        interruptible=True,  # compiling the model takes about a second
    ),
    Target(
        "envs.DigitHop-v0.reset_step",
        ENV_CASES,
        env_episode,
        setup=shared_env,
        known_cases=(
            {"seed": 0, "reset_options": {}, "actions": [np.full(14, 1e300)] * 3},
            # A failed reset re-seeded the generator.
            {"seed": 0, "reset_options": {"command": [np.nan, 0, 0]}, "actions": [np.zeros(14)]},
            {"seed": None, "reset_options": {"command": None}, "actions": [np.zeros(14)]},
            # gymnasium's own error (not a ValueError) for a bad seed; an unnamed
            # ValueError for an action that is not numbers.
            {"seed": -1, "reset_options": {}, "actions": [b"x", np.zeros(14)]},
            {"seed": np.int64(3), "reset_options": {}, "actions": [object(), "1.0"]},
        ),
    ),
    Target(
        "_core.BatchController.methods",
        CONTROLLER_CASES,
        controller_calls,
        setup=twin_controllers,
        known_cases=(
            # Checked after observing: the failed step had ended both episodes.
            {
                "calls": [
                    (
                        "step_policy",
                        (
                            Standing("qpos", 0.0),
                            Standing("qvel", 0.0),
                            np.zeros((NSIM, 14, 14)),
                            np.full(14, np.inf),
                            None,
                            np.ones(NSIM, dtype=bool),
                        ),
                    )
                ]
            },
            {
                "calls": [
                    (
                        "step_policy",
                        (
                            Standing("qpos", 0.0),
                            Standing("qvel", 0.0),
                            np.zeros((NSIM, 14, 14)),
                            None,
                            -np.ones(14),
                            None,
                        ),
                    )
                ]
            },
            {"calls": [("set_command", (1, np.nan, 0.0, 0.0)), ("act_law", ())]},
        ),  # fmt: skip
    ),
]
