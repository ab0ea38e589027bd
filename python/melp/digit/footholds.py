"""Where the soles land on the ``steps`` or ``single_step`` terrain, from MuJoCo's
state: at each touchdown, each sole's heel and toe against the risers, and how
the base moves in the hop that follows.

    from melp.digit.footholds import Footholds, episode_footholds, footholds, footholds_table

    holds = footholds(result.logs, model, dt, sim=0)   # after BatchRollout.run(log=True)
    holds.toe_at_riser                                 # (touchdowns,) bool
    holds.hop_velocity_mps                             # (touchdowns,) m/s
    episodes = episode_footholds([0.1], [0, 1, 2], seconds=30.0, step_height=0.04)
    print(footholds_table([0.1], [0, 1, 2], seconds=30.0, step_height=0.04))

Rules that matter:

* A touchdown is the first step with a sole touching the ground after a
  spell of at least ``min_flight_s`` with none (MuJoCo's contacts, the
  rollout's ``foot_contact`` log, as in :mod:`melp.digit.contacts`).
* A sole's heel and toe are the smallest and largest world x of its four
  corners (:func:`melp.digit.model.sole_corners`) at that step; the robot
  climbs along +x, the risers standing at :data:`melp.digit.terrain.RISERS`
  (the staircase's 30, or the single step's one).
* A sole lands *across a riser* when a riser's x lies between its heel and
  toe: part of it on the tread below, part on the step's corner. Its toe
  lands *at a riser* when the next riser ahead of it is at most
  :data:`RISER_CONTACT_M` away: in the next flight that toe starts against
  the riser.
* A touchdown's *hop* runs from it to the next touchdown (the last one's, to
  the episode's end): its velocity is the base's mean world-x velocity over
  it, and its pitch the base's smallest and largest pitch in it (positive
  leaning forward, the attitude of :func:`melp.eval.trials.attitude_from_quaternion`).
* The episodes are :mod:`melp.eval`'s step trials: the terrain ``steps`` (or
  ``single_step``) of ``step_height``, a heading command, and seed ``s`` with
  its initial speed (:func:`melp.eval.trials.initial_qvels`), so that a row is
  the trial that ``max_step_height_m`` (or ``max_single_step_height_m``) runs
  at that height and seed.

``python -m melp.digit.footholds [--controller trained] [--commands 0.1]
[--seeds 0,1,2] [--step-height 0.04] [--terrain steps] [--seconds 30]
[--hops]`` prints, per command and seed, how long the robot hopped, how many
risers it passed, how many of its touchdowns landed a sole across a riser or a
toe at one, its fastest hop and its pitch. With ``--hops`` a table per episode
follows, a row per touchdown.
"""

from __future__ import annotations

import dataclasses
import sys

import mujoco
import numpy as np

from .contacts import (
    check_logged_seconds,
    check_logs,
    diagnostic_parser,
    flight_spells,
    run_diagnostic,
)
from .model import FOOT_BODIES, SIDES, sole_corners
from .terrain import RISERS, STEP_RISERS

RISER_CONTACT_M = 0.01
"""A toe this close behind a riser (m) at a touchdown lands *at* it."""


@dataclasses.dataclass(frozen=True)
class Footholds:
    """The touchdowns of one episode; per touchdown, and per sole (left, right)."""

    time_s: np.ndarray
    """(n,) when each touchdown happens (s from the episode's start)."""
    heel_x: np.ndarray
    """(n, 2) the sole's rearmost x (m, world)."""
    toe_x: np.ndarray
    """(n, 2) the sole's foremost x (m, world)."""
    base_x: np.ndarray
    """(n,) the base's x (m, world)."""
    hop_velocity_mps: np.ndarray
    """(n,) the base's mean x velocity over the hop that the touchdown starts (m/s, world)."""
    hop_pitch_deg: np.ndarray
    """(n, 2) the base's smallest and largest pitch over that hop (deg, forward positive)."""
    risers: tuple[float, ...] = STEP_RISERS
    """x (m, world) of the terrain's risers, in order along +x."""

    @property
    def riser_gap_m(self) -> np.ndarray:
        """(n, 2) from the toe to the next riser ahead of it (m; inf past the last)."""
        risers = np.asarray(self.risers)
        ahead = np.searchsorted(risers, self.toe_x, side="left")
        gap = np.full(self.toe_x.shape, np.inf)
        inside = ahead < len(risers)
        gap[inside] = risers[ahead[inside]] - self.toe_x[inside]
        return gap

    @property
    def across_riser(self) -> np.ndarray:
        """(n,) bool: a sole lands with a riser between its heel and toe."""
        risers = np.asarray(self.risers)
        below_toe = np.searchsorted(risers, self.toe_x, side="left")
        below_heel = np.searchsorted(risers, self.heel_x, side="right")
        return (below_toe > below_heel).any(axis=1)

    @property
    def toe_at_riser(self) -> np.ndarray:
        """(n,) bool: a toe lands within :data:`RISER_CONTACT_M` behind a riser."""
        return (self.riser_gap_m <= RISER_CONTACT_M).any(axis=1)

    @property
    def risers_passed(self) -> int:
        """The risers behind both heels at the last touchdown (0 with none)."""
        if not len(self.time_s):
            return 0
        return int(np.searchsorted(np.asarray(self.risers), self.heel_x[-1].min(), side="right"))


def footholds(logs: dict, model: mujoco.MjModel, dt: float, sim: int = 0,
              length: int | None = None, min_flight_s: float = 0.05,
              terrain: str = "steps") -> Footholds:  # fmt: skip
    """The touchdowns of simulation ``sim`` of a ``BatchRollout.run(log=True)``'s
    ``logs`` (its first ``length`` control steps of ``dt`` s; default: all), on
    ``terrain`` (``steps`` or ``single_step``: whose risers)."""
    from melp.eval.trials import attitude_from_quaternion

    risers = _risers(terrain)
    check_logs(logs, ("qpos", "foot_contact"), dt, sim, min_flight_s)

    qpos = logs["qpos"][:length, sim]
    touching = np.asarray(logs["foot_contact"][:length, sim]).any(axis=1)
    _, landings = flight_spells(touching, round(min_flight_s / dt))
    data = mujoco.MjData(model)
    feet = [model.body(FOOT_BODIES[side]).id for side in SIDES]
    corners = [sole_corners(side) for side in SIDES]
    heel, toe = np.zeros((len(landings), 2)), np.zeros((len(landings), 2))
    for row, step in enumerate(landings):
        data.qpos[:] = qpos[step]
        mujoco.mj_kinematics(model, data)
        for k, (foot, corner) in enumerate(zip(feet, corners, strict=True)):
            x = (data.xpos[foot] + corner @ data.xmat[foot].reshape(3, 3).T)[:, 0]
            heel[row, k], toe[row, k] = x.min(), x.max()
    pitch_deg = np.degrees(attitude_from_quaternion(qpos[:, 3:7])[:, 1])
    ends = np.append(landings[1:], len(qpos) - 1)[: len(landings)].astype(int)
    velocity, pitch = np.full(len(landings), np.nan), np.zeros((len(landings), 2))
    for row, (start, end) in enumerate(zip(landings, ends, strict=True)):
        if end > start:
            velocity[row] = (qpos[end, 0] - qpos[start, 0]) / ((end - start) * dt)
        span = pitch_deg[start : end + 1]
        pitch[row] = span.min(), span.max()
    return Footholds(landings * dt, heel, toe, qpos[landings, 0], velocity, pitch, risers)


def _risers(terrain: str) -> tuple[float, ...]:
    if terrain not in RISERS:
        raise ValueError(f"terrain must be one of {tuple(RISERS)}, got {terrain!r:.40}")
    return RISERS[terrain]


def episode_footholds(commands: list[float], seeds: list[int], seconds: float,
                      step_height: float, controller: str = "trained",
                      terrain: str = "steps") -> list[tuple[Footholds, float]]:  # fmt: skip
    """The touchdowns of ``controller`` (a name or policy file of
    :func:`melp.eval.controllers.resolve_controller`) and the seconds it
    survived, per heading velocity (m/s) and seed, in that order: one batched
    rollout of ``seconds`` on ``terrain`` (``steps`` or ``single_step``) of
    ``step_height`` (m), of at most :data:`melp.digit.contacts.MAX_LOGGED_SECONDS`
    in all."""
    from melp.eval.controllers import resolve_controller
    from melp.eval.trials import initial_qvels
    from melp.rollout import BatchRollout

    runs = [(command, seed) for command in commands for seed in seeds]
    _risers(terrain)
    check_logged_seconds(len(runs), seconds)
    chosen = resolve_controller(controller)
    world = {"max_seconds": seconds, "terrain": terrain, "step_height": step_height}
    rollout = BatchRollout(nsim=len(runs), **chosen.world_options(world))
    run_seeds = [seed for _, seed in runs]
    result = rollout.run(**chosen.run_arguments(len(runs)),
                         commands=[(command, 0.0, 0.0) for command, _ in runs],
                         seeds=run_seeds, initial_qvel=initial_qvels(rollout, run_seeds),
                         log=True)  # fmt: skip
    model, dt = rollout.world.model, rollout.world.control_dt
    lengths = [int(length) for length in result.lengths]
    return [(footholds(result.logs, model, dt, sim=b, length=length, terrain=terrain),
             length * dt) for b, length in enumerate(lengths)]  # fmt: skip


def footholds_table(commands: list[float], seeds: list[int], seconds: float,
                    step_height: float, controller: str = "trained",
                    terrain: str = "steps", hops: bool = False) -> str:  # fmt: skip
    """A Markdown table of :func:`episode_footholds`, a row per episode; with
    ``hops``, then a table per episode, a row per touchdown (:func:`hops_table`)."""
    risers = _risers(terrain)
    where = (f"risers at x = {risers[0]:.1f} m + {risers[1] - risers[0]:.1f} m k"
             if len(risers) > 1 else f"one riser at x = {risers[0]:.1f} m")  # fmt: skip
    rows = [f"{terrain} of {step_height:.3f} m, {where}", "",
            "| command (m/s) | seed | survived (s) | risers passed | touchdowns "
            "| a sole across a riser | a toe at a riser | the last toes at a riser (s) "
            "| fastest hop (m/s) | pitch (°) |",
            "|---|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    episodes = episode_footholds(commands, seeds, seconds, step_height, controller, terrain)
    runs = [(command, seed) for command in commands for seed in seeds]
    for (command, seed), (holds, survived) in zip(runs, episodes, strict=True):
        last = ", ".join(f"{t:.2f}" for t in holds.time_s[holds.toe_at_riser][-3:]) or "–"
        speeds = holds.hop_velocity_mps[np.isfinite(holds.hop_velocity_mps)]
        fastest = f"{speeds.max():.2f}" if len(speeds) else "–"
        pitch = "–"
        if len(holds.time_s):
            pitch = _degrees(holds.hop_pitch_deg[:, 0].min(), holds.hop_pitch_deg[:, 1].max())
        rows.append(f"| {command:.2f} | {seed} | {survived:.2f} | {holds.risers_passed} "
                    f"| {len(holds.time_s)} | {int(holds.across_riser.sum())} "
                    f"| {int(holds.toe_at_riser.sum())} | {last} "
                    f"| {fastest} | {pitch} |")  # fmt: skip
    rows += ["", f"a toe at a riser: within {RISER_CONTACT_M * 100:.0f} cm behind it at the "
                 "touchdown; a hop: from a touchdown to the next, the base's mean x velocity "
                 "and its pitch (forward positive) over it (MuJoCo's soles, contacts and "
                 "base)"]  # fmt: skip
    if hops:
        for (command, seed), (holds, survived) in zip(runs, episodes, strict=True):
            rows += ["", f"command {command:.2f} m/s, seed {seed}, survived {survived:.2f} s",
                     "", hops_table(holds)]  # fmt: skip
    return "\n".join(rows)


def hops_table(holds: Footholds) -> str:
    """A Markdown table of one episode's touchdowns: when, the base's x, the hop
    that follows (its velocity and pitch), and whether a sole lands across a
    riser or a toe at one."""
    rows = ["| touchdown (s) | base x (m) | hop velocity (m/s) | hop pitch (°) "
            "| a sole across a riser | a toe at a riser |",
            "|---|---|---|---|---|---|"]  # fmt: skip
    for k, time_s in enumerate(holds.time_s):
        velocity = holds.hop_velocity_mps[k]
        rows.append(f"| {time_s:.2f} | {holds.base_x[k]:.3f} "
                    f"| {'–' if np.isnan(velocity) else f'{velocity:.2f}'} "
                    f"| {_degrees(*holds.hop_pitch_deg[k])} "
                    f"| {'yes' if holds.across_riser[k] else ''} "
                    f"| {'yes' if holds.toe_at_riser[k] else ''} |")  # fmt: skip
    return "\n".join(rows)


def _degrees(low: float, high: float) -> str:
    return f"{low:.1f} … {high:.1f}"


def _seeds(text: str) -> list[int]:
    try:
        seeds = [int(v) for v in text.split(",")]
    except ValueError:
        seeds = []
    if not seeds or min(seeds) < 0:
        raise ValueError(f"--seeds must be non-negative integers separated by commas, got {text!r}")
    return seeds


def main(argv: list[str] | None = None) -> int:
    parser = diagnostic_parser("python -m melp.digit.footholds",
                               "Where the soles land against the risers of the steps "
                               "or single_step terrain.",
                               "0.1", "trained")  # fmt: skip
    parser.set_defaults(seconds=30.0)
    parser.add_argument("--seeds", default="0,1,2",
                        help="episode seeds, as melp.eval's (default: %(default)s)")  # fmt: skip
    parser.add_argument("--step-height", type=float, default=0.04,
                        help="the steps' height, m (default: %(default)s)")  # fmt: skip
    parser.add_argument("--terrain", default="steps", choices=tuple(RISERS),
                        help="the 30-step staircase or one step "
                             "(default: %(default)s)")  # fmt: skip
    parser.add_argument("--hops", action="store_true",
                        help="then each episode's touchdowns, a row each")  # fmt: skip
    return run_diagnostic(parser, argv, lambda args, commands: footholds_table(
        commands, _seeds(args.seeds), args.seconds, args.step_height, args.controller,
        args.terrain, args.hops))  # fmt: skip


if __name__ == "__main__":
    sys.exit(main())
