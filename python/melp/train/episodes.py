"""The episodes of one ARS iteration, and the batched rollout that runs them.

    from melp.train.episodes import EpisodeRollout, iteration_episodes

    episodes = iteration_episodes(config, iteration=7)    # 2N + E Episode
    rollout = EpisodeRollout(config)                      # one mujoco.batch for all
    result = rollout.run(weights, mean, std, episodes)    # melp.rollout.RolloutResult

Rules that matter:

* Episode ``k`` and ``N + k`` (direction ``k``'s + and − policies) are the same
  episode: same command, schedule, seed, torque limits and push. With
  ``shared_episodes`` every direction of an iteration runs the same episode,
  so ranking directions by max(r+, r−) compares like with like.
* The last ``E = eval_episodes`` episodes evaluate the current policy on the
  same episodes every iteration (heading velocities spread over the training
  range, no lateral command, no ramp, full torque, no push, the nominal
  mass, the run's terrain, from rest), so their return
  compares iterations.
* Every draw comes from ``numpy.random.default_rng([seed, iteration])``, and
  every episode draws every value whether its option is on or not (but those
  of the options added later, which are drawn only when on, so that older runs
  keep their episodes: turns and zero commands last, the mass scales from
  ``default_rng([seed, iteration, MASS_STREAM])``, the slopes and the initial
  speeds from their own streams likewise, which change no other draw): the
  episodes are a pure function of (seed, iteration, config), which is what
  makes a resumed run identical.
* :class:`EpisodeRollout` runs each episode with its own schedule, torque
  limit, push, mass scale, slope and initial velocity (the per-simulation
  arguments of :meth:`melp.rollout.BatchRollout.run`).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from melp.hopping import HopWorld
from melp.rollout import BatchRollout, RolloutResult
from melp.train.config import TrainConfig

EVAL_STREAM = 2**32  # the evaluation episodes' rng key, outside every iteration's
MASS_STREAM = 1  # the third key of the mass scales' rng, beside (seed, iteration)
SLOPE_STREAM = 2  # the third key of the slopes' rng
SPEED_STREAM = 3  # the third key of the initial speeds' rng


@dataclasses.dataclass(frozen=True)
class Episode:
    """One episode: its command, schedule (melp.hopping.SCHEDULES) and perturbations."""

    heading_velocity: float  # m/s
    lateral_velocity: float  # m/s
    schedule: str
    seed: int
    torque_limit_scale: float  # in (0, 1]
    push: tuple[float, float, float]  # N, world frame, on the base in every stance
    mass_scale: float = 1.0  # every body's mass and inertia x this (the controller's stay nominal)
    slope_deg: float = 0.0  # the floor's slope (deg, positive uphill along +x), standing on it
    initial_velocity: tuple[float, float] = (0.0, 0.0)  # m/s, the base's at the start, world x, y

    @property
    def command(self) -> tuple[float, float, float]:
        return (self.heading_velocity, self.lateral_velocity, 0.0)


def _schedule(ramp: bool, yaw: bool, turn: bool = False) -> str:
    """The name in melp.hopping.SCHEDULES of a ramped and/or turning command
    (``turn``: the evaluation's 90° turn, which takes neither)."""
    if turn:
        return "quasi_static_turn"
    if ramp:
        return "velocity_ramp_and_yaw" if yaw else "velocity_ramp"
    return "quasi_static_yaw" if yaw else "constant"


def _on_slope(episode: Episode, slope_deg: float, in_place: bool) -> Episode:
    """``episode`` on a slope, hopping in place (held, no ramp; the yaw schedule
    is kept) if ``in_place``."""
    if not in_place:
        return dataclasses.replace(episode, slope_deg=slope_deg)
    yaw = "yaw" in episode.schedule and "turn" not in episode.schedule
    return dataclasses.replace(episode, slope_deg=slope_deg, heading_velocity=0.0,
                               lateral_velocity=0.0, schedule=_schedule(False, yaw))  # fmt: skip


def training_episodes(config: TrainConfig, iteration: int) -> list[Episode]:
    """The ``directions`` training episodes of ``iteration`` (one per direction)."""
    rng = np.random.default_rng([config.seed, iteration])
    episodes = []
    for _ in range(config.directions):
        vx = rng.uniform(*config.heading_velocity)
        vy = rng.uniform(*config.lateral_velocity)
        ramp = rng.random() < config.velocity_ramp_probability
        seed = int(rng.integers(2**62))
        torque = 1.0 - (1.0 - config.torque_limit_min) * rng.random()
        fx = config.push_forward_max * rng.uniform(-1.0, 1.0)
        fy = config.push_lateral_max * rng.uniform(-1.0, 1.0)
        # Drawn only when asked for, so that runs without turns or zero-command
        # episodes keep their episodes.
        turn = config.turn_probability > 0 and rng.random() < config.turn_probability
        if config.zero_command_probability > 0 and rng.random() < config.zero_command_probability:
            vx = vy = 0.0  # hop in place: held, no ramp (the yaw schedule is kept)
            ramp = False
        schedule = _schedule(ramp, config.quasi_static_yaw, turn)
        episodes.append(Episode(float(vx), float(vy), schedule, seed, float(torque),
                                (float(fx), float(fy), 0.0)))  # fmt: skip
    if config.mass_scale != (1.0, 1.0):  # a stream of its own: the other draws stay as they are
        masses = np.random.default_rng([config.seed, iteration, MASS_STREAM])
        episodes = [dataclasses.replace(e, mass_scale=float(masses.uniform(*config.mass_scale)))
                    for e in episodes]  # fmt: skip
    if config.slope_probability > 0:  # a stream of its own too
        slopes = np.random.default_rng([config.seed, iteration, SLOPE_STREAM])
        draws = [(slopes.random(), slopes.uniform(*config.slope_range)) for _ in episodes]
        episodes = [_on_slope(e, float(s), config.slope_in_place)
                    if r < config.slope_probability else e
                    for e, (r, s) in zip(episodes, draws, strict=True)]  # fmt: skip
    if config.initial_speed_std > 0:  # and so do these
        speeds = np.random.default_rng([config.seed, iteration, SPEED_STREAM])
        episodes = [dataclasses.replace(e, initial_velocity=tuple(
                        float(v) for v in speeds.normal(0.0, config.initial_speed_std, 2)))
                    for e in episodes]  # fmt: skip
    return [episodes[0]] * config.directions if config.shared_episodes else episodes


def evaluation_episodes(config: TrainConfig) -> list[Episode]:
    """The ``eval_episodes`` fixed evaluation episodes (the same every iteration)."""
    n = config.eval_episodes
    rng = np.random.default_rng([config.seed, EVAL_STREAM])
    lo, hi = config.heading_velocity
    speeds = np.linspace(lo, hi, n) if n > 1 else np.full(n, 0.5 * (lo + hi))
    schedule = _schedule(False, config.quasi_static_yaw)
    return [Episode(float(v), 0.0, schedule, int(rng.integers(2**62)), 1.0, (0.0, 0.0, 0.0))
            for v in speeds]  # fmt: skip


def iteration_episodes(config: TrainConfig, iteration: int) -> list[Episode]:
    """All ``2N + E`` episodes of an iteration: + directions, − directions, evaluation."""
    train = training_episodes(config, iteration)
    return train + train + evaluation_episodes(config)


class EpisodeRollout:
    """One :class:`BatchRollout` of ``config.nsim`` simulations, episode by episode."""

    def __init__(self, config: TrainConfig, nsim: int | None = None):
        self.config = config
        self.rollout = BatchRollout(
            nsim=config.nsim if nsim is None else nsim,
            nthread=config.threads,
            model_path=config.model_path or None,
            terrain=config.terrain,
            slope_deg=config.slope_deg,
            step_height=config.step_height,
            obs_noise=config.obs_noise,
            randomize_scales=config.randomize_scales,
            max_seconds=config.episode_seconds,
            timestep=config.timestep or None,
            controller={
                "reward_weights": list(config.reward_weights),
                "reward_form": config.reward_form,
                **config.controller_options,
            },
        )
        self.world: HopWorld = self.rollout.world
        self.nsim = self.rollout.nsim

    def run(
        self,
        weights: np.ndarray,
        mean: np.ndarray | None,
        std: np.ndarray | None,
        episodes: list[Episode],
        max_steps: int | None = None,
    ) -> RolloutResult:
        """Runs ``episodes[b]`` with ``weights[b]`` (raw-observation weights, (B, 14, 14))."""
        if len(episodes) != self.nsim:
            raise ValueError(f"episodes must have {self.nsim} entries, got {len(episodes)}")
        return self.rollout.run(
            weights, mean, std,
            commands=[e.command for e in episodes],
            schedule=[e.schedule for e in episodes],
            seeds=[e.seed for e in episodes],
            torque_limit_scales=[e.torque_limit_scale for e in episodes],
            pushes=[e.push for e in episodes],
            mass_scales=[e.mass_scale for e in episodes],
            slopes_deg=[e.slope_deg for e in episodes] if self.config.slope_probability else None,
            initial_qvel=self._initial_qvel(episodes),
            max_steps=max_steps,
        )  # fmt: skip

    def _initial_qvel(self, episodes: list[Episode]) -> np.ndarray | None:
        """The standing state's velocity with each episode's initial base velocity
        (as melp.eval's trials add theirs); None when every episode starts at rest."""
        if all(e.initial_velocity == (0.0, 0.0) for e in episodes):
            return None
        return self.world.initial_qvels([e.initial_velocity for e in episodes])
