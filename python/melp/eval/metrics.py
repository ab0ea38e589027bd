"""The metrics of ``melp.eval`` (Table I and more), from trial records.

    from melp.eval.metrics import EvalConfig, evaluate

    metrics = evaluate(resolve_controller("initial"), EvalConfig.quick())
    metrics["max_velocity_mps"], metrics["push_forward_40N_s"]

Rules that matter (docs/evaluation.md defines every metric and its trial):

* "Perpetually" means no fall in a trial of ``EvalConfig.seconds`` (30 s;
  10 s with ``--quick``), while hopping: at least ``min_hop_rate`` touchdowns
  per second in the last ``window`` seconds.
* A touchdown is the first contact after at least ``min_flight`` seconds
  without any contact (a shorter skip inside a stance starts no hop). A hop
  runs from one touchdown to the next; its mean velocity is the base's
  displacement over it, in the commanded heading frame.
* Samples of the first ``settle`` second, and of the last ``before_fall``
  second before a fall, are left out of attitudes, tracking errors and peaks.
* Aggregation over seeds, one rule: a pass/fail outcome passes when it passes
  for more than half of the seeds; a number is the median over the seeds (the
  seeds where it is undefined are left out; undefined for more than half of
  them gives ``None``). A sweep's value is the largest level that passes
  (``None`` when none does); slope and step sweeps stop at the first failure.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from melp.digit.controller import LEG_MOTOR_ORDER
from melp.digit.terrain import STEP_DEPTH, STEP_START

from .controllers import Controller
from .trials import BLOCK_STEPS, Trial, TrialRecord, run_trials

if TYPE_CHECKING:
    from melp.cluster import WorkerPool

PUSHES = {"push_forward_40N": (40.0, 0.0, 0.0), "push_lateral_30N": (0.0, 30.0, 0.0)}
"""Forces (N, world frame) on the base during every stance, at a 0 m/s command."""
TRANSFERS: dict[str, dict[str, Any]] = {
    "nominal": {},
    "timestep_1ms": {"timestep": 0.001},
    "mass_0.9": {"mass_scale": 0.9},
    "mass_1.1": {"mass_scale": 1.1},
    "friction_0.5": {"floor_friction": 0.5},
    "friction_1.5": {"floor_friction": 1.5},
    "delay_2ms": {"actuation_delay": 0.002},
    "obs_noise_0.01": {"obs_noise": 0.01},
}
"""The transfer rows (stand-ins for the paper's sim-to-sim test): world options."""
TRACKING_SCHEDULE = "velocity_ramp"
"""Heading tracking (and the transfer rows): 0 m/s, +0.1 m/s every 5 s up to 0.2 m/s."""
YAW_SCHEDULE = "quasi_static_yaw"
TURN_SCHEDULE, TURN_COMMAND = "quasi_static_turn", 0.2
"""The turn: heading yaw 0 → 90° over 20 s while hopping at 0.2 m/s (issue's target)."""
STEP_COMMAND = 0.1
"""Heading velocity (m/s) commanded on the steps."""
LATERAL_TRACKING_COMMAND = 0.05


def _levels(stop: float, step: float, start: float = 0.0) -> tuple[float, ...]:
    return tuple(round(start + i * step, 6) for i in range(round((stop - start) / step) + 1))


@dataclasses.dataclass(frozen=True)
class EvalConfig:
    """How long and how many trials; :meth:`quick` is the ≤ 5 min variant."""

    seconds: float = 30.0
    """Trial length (s): no fall in it is "perpetual"."""
    window: float = 10.0
    """The hop-mean velocity of a sweep is taken over the last ``window`` s."""
    seeds: int = 3
    settle: float = 1.0
    before_fall: float = 1.0
    tolerance: float = 0.05
    """A sweep level passes when its hop-mean velocity is this close (m/s)."""
    min_flight: float = 0.05
    min_hop_rate: float = 1.0
    velocities: tuple[float, ...] = _levels(0.8, 0.05)
    laterals: tuple[float, ...] = _levels(0.3, 0.05, 0.05)
    max_slope_deg: int = 20
    max_step_cm: int = 15
    pitch_velocity_max: float = 0.2
    """Attitudes, ranges and peaks come from the heading sweep up to this (m/s)."""

    @classmethod
    def quick(cls, **overrides: Any) -> EvalConfig:
        """10 s trials, one seed, sweeps up to 0.6 m/s and 0.2 m/s lateral."""
        quick = dict(seconds=10.0, window=5.0, seeds=1, velocities=_levels(0.6, 0.05),
                     laterals=_levels(0.2, 0.05, 0.05))  # fmt: skip
        return cls(**{**quick, **overrides})

    def __post_init__(self) -> None:
        if isinstance(self.seeds, bool) or not isinstance(self.seeds, int) or self.seeds < 1:
            raise ValueError(f"seeds must be a positive integer, got {self.seeds!r}")
        for name in ("seconds", "window", "settle", "tolerance", "min_flight"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number, got {value!r}")
        if self.window + self.settle > self.seconds:
            raise ValueError(f"window + settle ({self.window + self.settle} s) exceeds the "
                             f"trial length {self.seconds} s")  # fmt: skip


# --- one trial ----------------------------------------------------------------


def touchdown_indices(contact: np.ndarray, dt: float, min_flight: float) -> np.ndarray:
    """Indices of the touchdowns in a (T,) contact series sampled every ``dt`` s:
    the first contact after at least ``min_flight`` s without any (the start,
    standing, is no touchdown; a shorter skip inside a stance starts no hop)."""
    contact = np.asarray(contact, dtype=bool)
    starts = np.flatnonzero(contact[1:] & ~contact[:-1]) + 1  # contact begins
    flights = np.flatnonzero(~contact[1:] & contact[:-1]) + 1  # flight begins
    if starts.size == 0 or flights.size == 0:
        return starts[:0]
    last_flight = np.searchsorted(flights, starts) - 1  # the flight before each contact
    ok = last_flight >= 0
    length = starts - flights[np.maximum(last_flight, 0)]
    return starts[ok & (length >= round(min_flight / dt))]


def touchdowns(record: TrialRecord, min_flight: float) -> np.ndarray:
    """:func:`touchdown_indices` of a trial."""
    return touchdown_indices(record.contact, record.dt, min_flight)


def _per_seed(seeds: Sequence[int], fn: Callable[[int], Any]) -> list[Any]:
    """``fn(seed)`` for each of ``seeds``, in order."""
    return [fn(s) for s in seeds]


def valid_slice(record: TrialRecord, config: EvalConfig) -> slice:
    """The samples that count: after ``settle``, and before the last
    ``before_fall`` seconds if the trial fell."""
    lo = round(config.settle / record.dt)
    hi = record.steps - (round(config.before_fall / record.dt) if record.fell else 0)
    return slice(lo, max(lo, hi))


def _heading(vectors: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """(n, 2) world x-y vectors in the frame yawed by ``yaw`` (n,)."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.stack([c * vectors[:, 0] + s * vectors[:, 1],
                     -s * vectors[:, 0] + c * vectors[:, 1]], axis=1)  # fmt: skip


@dataclasses.dataclass
class Hops:
    """The hops of a trial inside its valid samples (arrays of one row per hop)."""

    start: np.ndarray  # touchdown index
    period: np.ndarray  # s
    velocity: np.ndarray  # (n, 2) hop-mean heading, lateral velocity (m/s)
    command: np.ndarray  # (n, 3) the command at the hop's touchdown
    clearance: np.ndarray  # the lower sole's highest point in the hop (m)


def hops(record: TrialRecord, config: EvalConfig) -> Hops:
    valid = valid_slice(record, config)
    tds = touchdowns(record, config.min_flight)
    tds = tds[(tds >= valid.start) & (tds < valid.stop)]
    first, last = tds[:-1], tds[1:]
    displacement = record.position[last, :2] - record.position[first, :2]
    period = (last - first) * record.dt
    command = record.command[first]
    velocity = _heading(displacement, command[:, 2]) / np.maximum(period, 1e-9)[:, None]
    clearance = np.array([record.clearance[a:b].max() for a, b in zip(first, last, strict=True)])
    return Hops(first, period, velocity, command, clearance.reshape(-1))


def window_velocity(record: TrialRecord, config: EvalConfig) -> np.ndarray | None:
    """Hop-mean (heading, lateral) velocity over the whole hops of the last
    ``window`` s of the valid samples; None when it hopped less than
    ``min_hop_rate`` per second there."""
    valid = valid_slice(record, config)
    lo = max(valid.start, valid.stop - round(config.window / record.dt))
    tds = touchdowns(record, config.min_flight)
    tds = tds[(tds >= lo) & (tds < valid.stop)]
    if tds.size < max(2, config.min_hop_rate * config.window):
        return None
    a, b = tds[0], tds[-1]
    displacement = record.position[b, :2] - record.position[a, :2]
    yaw = record.command[a, 2]
    return _heading(displacement[None], np.array([yaw]))[0] / ((b - a) * record.dt)


def tracks(record: TrialRecord, config: EvalConfig, axis: int) -> bool:
    """Hopped perpetually with the window's hop-mean velocity along ``axis``
    (0 heading, 1 lateral) within ``tolerance`` of the command."""
    if record.fell:
        return False
    velocity = window_velocity(record, config)
    return velocity is not None and abs(velocity[axis] - record.command[-1, axis]) \
        <= config.tolerance + 1e-9  # fmt: skip


def hopped_perpetually(record: TrialRecord, config: EvalConfig) -> bool:
    return not record.fell and window_velocity(record, config) is not None


def _wrap(angle: np.ndarray) -> np.ndarray:
    return (angle + np.pi) % (2.0 * np.pi) - np.pi


def _rms(values: np.ndarray) -> float | None:
    return float(np.sqrt(np.mean(np.square(values)))) if values.size else None


# --- aggregation over seeds ---------------------------------------------------


def majority(flags: Sequence[bool]) -> bool:
    """More than half of the seeds pass."""
    return 2 * sum(bool(f) for f in flags) > len(flags)


def median(values: Sequence[float | None]) -> float | None:
    """The median of the defined values; None if more than half are undefined."""
    defined = [float(v) for v in values if v is not None]
    if 2 * (len(values) - len(defined)) > len(values):
        return None
    return float(np.median(defined)) if defined else None


def _round(value: Any, digits: int = 4) -> Any:
    if isinstance(value, float):
        return round(value, digits)
    if isinstance(value, dict):
        return {k: _round(v, digits) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_round(v, digits) for v in value]
    return value


# --- the evaluation -------------------------------------------------------------


def evaluate(
    controller: Controller,
    config: EvalConfig | None = None,
    base_options: dict[str, Any] | None = None,
    progress: Callable[[str], None] | None = None,
    pool: WorkerPool | None = None,
    metrics: Sequence[str] | None = None,
) -> dict[str, Any]:
    """The metrics of ``controller`` (JSON-ready; see docs/evaluation.md): every one, or
    only those named in ``metrics`` (keys of :data:`METRIC_KEYS`), from only the trials
    they need, with the values the whole evaluation gives them. With ``pool`` the trials
    run on its Ray actors (:func:`melp.eval.trials.run_trials`)."""
    config = config or EvalConfig()
    keys = selected_metrics(metrics)
    need = {METRIC_TRIALS[k] for k in keys}
    seeds = range(config.seeds)
    kwargs = dict(seconds=config.seconds, base_options=base_options, label=controller.name,
                  pool=pool)  # fmt: skip
    if progress is not None:
        kwargs["progress"] = progress

    def trial(command=(0.0, 0.0, 0.0), world=None, schedule="constant", seed=0) -> Trial:
        return Trial.make(command, world, schedule, seed)

    slow = [v for v in config.velocities if v <= config.pitch_velocity_max + 1e-9]
    headings = [v for v in config.velocities
                if "heading" in need or ("slow" in need and v in slow)
                or ("in_place" in need and v == 0.0)]  # fmt: skip
    laterals = sorted({*config.laterals, LATERAL_TRACKING_COMMAND}) if "lateral" in need else []
    plan: dict[tuple, Trial] = {}
    for s in seeds:
        for v in headings:
            plan["heading", v, s] = trial((v, 0.0, 0.0), seed=s)
        for v in laterals:
            for sign in (1.0, -1.0):
                plan["lateral", sign * v, s] = trial((0.0, sign * v, 0.0), seed=s)
        if "yaw" in need:
            plan["yaw", s] = trial(schedule=YAW_SCHEDULE, seed=s)
        if "turn" in need:
            plan["turn", s] = trial((TURN_COMMAND, 0.0, 0.0), schedule=TURN_SCHEDULE, seed=s)
        if "push" in need:
            for name, force in PUSHES.items():
                plan[name, s] = trial(world={"push_force": force}, seed=s)
        if "transfer" in need:
            for name, world in TRANSFERS.items():
                plan["transfer", name, s] = trial(world=world, schedule=TRACKING_SCHEDULE, seed=s)
    plan_keys = list(plan)
    records = dict(zip(plan_keys, run_trials(controller, [plan[k] for k in plan_keys], **kwargs),
                       strict=True)) if plan else {}  # fmt: skip

    m: dict[str, Any] = {}
    per_seed = functools.partial(_per_seed, seeds)

    if "heading" in need:  # the heading velocity sweep
        passed = [
            v
            for v in config.velocities
            if majority(per_seed(lambda s, v=v: tracks(records["heading", v, s], config, 0)))
        ]
        m["max_velocity_mps"] = max(passed) if passed else None
        m["velocities_passed_mps"] = passed

    if "push" in need:  # pushes during every stance at 0 m/s
        for name in PUSHES:
            m[f"{name}_s"] = median(per_seed(lambda s, n=name: records[n, s].duration))
            m[f"{name}_perpetual"] = majority(per_seed(lambda s, n=name: not records[n, s].fell))

    if "slow" in need:  # attitude, ranges and peaks over the heading sweep up to 0.2 m/s
        _slow_metrics(m, records, config, slow, seeds)

    if "in_place" in need:  # hopping in place: drift, hop height and period
        in_place = [records["heading", 0.0, s] for s in seeds] if 0.0 in headings else []
        drift = [window_velocity(r, config) for r in in_place]
        m["drift_in_place_mps"] = median([None if d is None else float(np.hypot(*d))
                                          for d in drift])  # fmt: skip
        signed = [median([None if d is None else float(d[k]) for d in drift]) for k in (0, 1)]
        m["drift_in_place_velocity_mps"] = None if signed[0] is None else signed
        in_place_hops = [hops(r, config) for r in in_place]
        m["hop_height_m"] = median([float(np.median(h.clearance)) if h.clearance.size else None
                                    for h in in_place_hops])  # fmt: skip
        m["hop_period_s"] = median([float(np.median(h.period)) if h.period.size else None
                                    for h in in_place_hops])  # fmt: skip

    if "lateral" in need:  # the lateral sweep (both signs must pass) and tracking

        def both_signs_track(v: float) -> bool:
            return all(majority(per_seed(lambda s, g=g: tracks(records["lateral", g * v, s],
                                                              config, 1)))
                       for g in (1.0, -1.0))  # fmt: skip

        lateral = [v for v in config.laterals if both_signs_track(v)]
        m["max_lateral_mps"] = max(lateral) if lateral else None

        def lateral_rms(s: int) -> float | None:
            errors = []
            for sign in (1.0, -1.0):
                h = hops(records["lateral", sign * LATERAL_TRACKING_COMMAND, s], config)
                errors.append(h.velocity[:, 1] - h.command[:, 1])
            return _rms(np.concatenate(errors))

        m["lateral_tracking_rms_mps"] = median(per_seed(lateral_rms))

    def heading_rms(s: int, name: str = "nominal") -> float | None:
        h = hops(records["transfer", name, s], config)
        return _rms(h.velocity[:, 0] - h.command[:, 0])

    def yaw_rms(s: int, trial: str = "yaw") -> float | None:
        r = records[trial, s]
        valid = valid_slice(r, config)
        return _rms(_wrap(r.command[valid, 2] - r.attitude[valid, 2]))

    if "yaw" in need:
        m["yaw_tracking_rms_rad"] = median(per_seed(yaw_rms))
    if "turn" in need:  # the turn must be hopped through: a fall has not tracked it
        turned = [not records["turn", s].fell for s in seeds]
        m["turn_tracking_rms_rad"] = (
            median([yaw_rms(s, "turn") for s, ok in zip(seeds, turned, strict=True) if ok])
            if majority(turned) else None
        )  # fmt: skip

    if "transfer" in need:  # transfer rows: survival and heading tracking on the ramp
        m["heading_tracking_rms_mps"] = median(per_seed(heading_rms))
        for name in TRANSFERS:
            runs = [records["transfer", name, s] for s in seeds]
            m[f"transfer_{name}_survival_s"] = median([r.duration for r in runs])
            m[f"transfer_{name}_perpetual"] = majority([not r.fell for r in runs])
            m[f"transfer_{name}_heading_rms_mps"] = median(
                per_seed(lambda s, n=name: heading_rms(s, n))
            )

    # Terrain sweeps, one world per level, stopping at the first failure.
    def sweep(levels: Sequence[float], world: Callable[[float], dict], command: tuple,
              passes: Callable[[TrialRecord], bool]) -> float | None:  # fmt: skip
        best = None
        for level in levels:
            batch = [trial(command, world(level), seed=s) for s in seeds]
            if not majority([passes(r) for r in run_trials(controller, batch, **kwargs)]):
                break
            best = level
        return best

    slopes = range(1, config.max_slope_deg + 1)
    for key, sign in (("max_incline_deg", 1.0), ("max_decline_deg", -1.0)):
        if key in need:
            m[key] = sweep(
                slopes,
                lambda d, sign=sign: {"terrain": "slope", "slope_deg": sign * float(d)},
                (0.0, 0.0, 0.0),
                lambda r: hopped_perpetually(r, config),
            )
    first_step_edge = STEP_START + STEP_DEPTH

    def climbs(r: TrialRecord) -> bool:
        return hopped_perpetually(r, config) and r.position[:, 0].max() > first_step_edge

    heights = [round(0.01 * i, 2) for i in range(1, config.max_step_cm + 1)]
    for key, terrain in (("max_step_height_m", "steps"),
                         ("max_single_step_height_m", "single_step")):  # fmt: skip
        if key in need:
            m[key] = sweep(heights, lambda h, t=terrain: {"terrain": t, "step_height": h},
                           (STEP_COMMAND, 0.0, 0.0), climbs)  # fmt: skip
    return _round({k: m[k] for k in keys})


def _slow_metrics(m: dict[str, Any], records: dict[tuple, TrialRecord], config: EvalConfig,
                  slow: Sequence[float], seeds: range) -> None:  # fmt: skip
    """The torso's attitude (peak pitch, ranges) and the peak joint speeds and motor
    powers over the heading trials at ``slow`` velocities, into ``m``."""
    per_seed = functools.partial(_per_seed, seeds)

    def attitude(s: int) -> np.ndarray | None:
        rows = []
        for v in slow:
            r = records["heading", v, s]
            valid = valid_slice(r, config)
            a = r.attitude[valid].copy()
            a[:, 2] = _wrap(a[:, 2] - r.command[valid, 2])
            rows.append(a)
        rows = np.concatenate(rows) if rows else np.zeros((0, 3))
        return np.degrees(rows) if len(rows) else None

    attitudes = per_seed(attitude)
    m["max_pitch_deg"] = median([None if a is None else np.abs(a[:, 1]).max() for a in attitudes])
    for i, name in enumerate(("roll", "pitch", "yaw")):
        lo = median([None if a is None else a[:, i].min() for a in attitudes])
        hi = median([None if a is None else a[:, i].max() for a in attitudes])
        m[f"{name}_range_deg"] = None if lo is None or hi is None else [lo, hi]

    def peaks(s: int, field: str) -> np.ndarray | None:
        rows = []
        for v in slow:
            r = records["heading", v, s]
            valid = valid_slice(r, config)
            rows.append(getattr(r, field)[valid.start // BLOCK_STEPS : valid.stop // BLOCK_STEPS])
        rows = np.concatenate(rows)
        return rows.max(axis=0) if len(rows) else None

    for key, field in (("peak_joint_speed_rad_s", "joint_speed_peaks"),
                       ("peak_motor_power_w", "motor_power_peaks")):  # fmt: skip
        values = per_seed(lambda s, f=field: peaks(s, f))
        m[key] = {joint: median([None if p is None else p[j] for p in values])
                  for j, joint in enumerate(LEG_MOTOR_ORDER)}  # fmt: skip


def selected_metrics(metrics: Sequence[str] | None) -> list[str]:
    """The keys of ``metrics`` in :data:`METRIC_KEYS` order (all of them for None); an
    unknown, repeated or missing name is a ValueError naming it."""
    if metrics is None:
        return list(METRIC_KEYS)
    if isinstance(metrics, str) or not isinstance(metrics, Sequence) \
            or not all(isinstance(k, str) for k in metrics):  # fmt: skip
        raise ValueError(f"metrics must be a list of metric names, got {metrics!r:.80}")
    unknown = [k for k in metrics if k not in METRIC_TRIALS]
    if unknown:
        raise ValueError(f"unknown metric(s) {unknown}; known: {', '.join(METRIC_KEYS)}")
    if not metrics:
        raise ValueError("metrics names no metric")
    if len(set(metrics)) != len(metrics):
        raise ValueError(f"metrics names a metric twice: {list(metrics)}")
    return [k for k in METRIC_KEYS if k in metrics]


METRIC_KEYS = (
    "max_velocity_mps", "push_forward_40N_s", "push_forward_40N_perpetual",
    "push_lateral_30N_s", "push_lateral_30N_perpetual", "max_pitch_deg", "max_incline_deg",
    "max_decline_deg", "max_lateral_mps", "max_step_height_m", "max_single_step_height_m",
    "heading_tracking_rms_mps",
    "lateral_tracking_rms_mps", "yaw_tracking_rms_rad", "turn_tracking_rms_rad",
    "drift_in_place_mps", "drift_in_place_velocity_mps", "roll_range_deg",
    "pitch_range_deg", "yaw_range_deg", "hop_height_m", "hop_period_s", "peak_joint_speed_rad_s",
    "peak_motor_power_w", "velocities_passed_mps",
    *(f"transfer_{n}_{k}" for n in TRANSFERS for k in ("survival_s", "perpetual",
                                                       "heading_rms_mps")),
)  # fmt: skip
"""Every key :func:`evaluate` returns."""
METRIC_TRIALS: dict[str, str] = {
    "max_velocity_mps": "heading", "velocities_passed_mps": "heading",
    **dict.fromkeys(("push_forward_40N_s", "push_forward_40N_perpetual", "push_lateral_30N_s",
                     "push_lateral_30N_perpetual"), "push"),
    **dict.fromkeys(("max_pitch_deg", "roll_range_deg", "pitch_range_deg", "yaw_range_deg",
                     "peak_joint_speed_rad_s", "peak_motor_power_w"), "slow"),
    **dict.fromkeys(("drift_in_place_mps", "drift_in_place_velocity_mps", "hop_height_m",
                     "hop_period_s"), "in_place"),
    "max_lateral_mps": "lateral", "lateral_tracking_rms_mps": "lateral",
    "yaw_tracking_rms_rad": "yaw", "turn_tracking_rms_rad": "turn",
    "heading_tracking_rms_mps": "transfer",
    **{k: "transfer" for k in METRIC_KEYS if k.startswith("transfer_")},
    **{k: k for k in ("max_incline_deg", "max_decline_deg", "max_step_height_m",
                      "max_single_step_height_m")},
}  # fmt: skip
"""The trials each metric is measured from: ``heading`` the whole heading sweep,
``slow`` its commands up to ``pitch_velocity_max``, ``in_place`` its 0 m/s, and the
lateral sweep, the yaw and turn schedules, the pushes, the transfer rows and each
terrain sweep."""
