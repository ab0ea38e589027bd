"""Where an iteration's episodes run: in this process, or on Ray actors.

    from melp.train.backend import open_backend

    backend = open_backend(config, scale)        # config.backend: "local" or "ray"
    evaluation = backend.evaluate(ars)           # every episode of iteration ars.iteration
    evaluation.result                            # melp.rollout.RolloutResult, episode order
    evaluation.rollout_s, evaluation.transfer_s  # the split of its wall time
    backend.close()

The training loop calls ``evaluate`` and nothing else; both backends run
:class:`IterationRunner` — the local one on all ``2N + E`` episodes at once,
the Ray one on contiguous blocks of episode indices, one per actor
(:class:`melp.cluster.WorkerPool`) — and merge the results with
:func:`merge_shares`.

Rules that matter:

* What an iteration sends is the ARS state (``ARS.to_json``: the policy
  ``theta``, the normalizer, the iteration and the seed) and each actor's
  episode indices. An actor regenerates the 2N perturbed policies with
  ``ARS.ask`` (counter-based in (seed, iteration, direction); the core has
  no call for one direction by index, so it asks for all 2N, a few
  microseconds, and keeps its own) and the episodes with
  :func:`melp.train.episodes.iteration_episodes`. The search scale and the
  config are sent once, when the actor is built.
* What comes back per episode: return, length, the terminated, diverged
  flags and touchdowns; for ARS V2 also the observations the episodes saw,
  which :func:`merge_shares` puts back in the order one batch of every
  episode visits them (step by step, episodes by index within a step), so
  the normalizer gets the same bits however the episodes were split. (The
  core's ``RunningStats`` can be neither sent nor merged associatively bit
  for bit, so raw rows are what makes V2 split-invariant.)
* Same seed, same bits: an episode's result depends on its own policy,
  normalizer and episode only, not on which batch ran it, so the local
  backend and Ray with any number of actors give identical results.
"""

from __future__ import annotations

import dataclasses
import pickle
import time
from collections.abc import Sequence

import numpy as np

from melp.ars import ARS
from melp.rollout import RolloutResult
from melp.train.config import TrainConfig
from melp.train.episodes import EpisodeRollout, iteration_episodes

N_OBSERVATIONS = 14


@dataclasses.dataclass
class Share:
    """The results of some episodes of one iteration, from one runner."""

    indices: np.ndarray  # (m,) episode indices, ascending
    returns: np.ndarray  # (m,)
    lengths: np.ndarray  # (m,) control steps
    terminated: np.ndarray  # (m,) bool
    diverged: np.ndarray  # (m,) bool
    touchdowns: np.ndarray  # (m,)
    observations: np.ndarray | None  # rows seen, in this share's step-major order (V2 only)
    rollout_s: float  # wall time of the share's batched rollout (s)


@dataclasses.dataclass
class Evaluation:
    """Every episode of an iteration, merged, with where its wall time went."""

    result: RolloutResult  # in episode order; observations_seen empty for V1
    rollout_s: float  # the slowest share's batched rollout (s)
    transfer_s: float  # the rest of ``evaluate``: state out, results back, merge (s)
    sent_bytes: int  # pickled jobs of the iteration (B)
    received_bytes: int  # pickled shares (B)


class IterationRunner:
    """Runs any episodes of any iteration from an ARS state; one per process.

    ``threads`` overrides ``config.threads`` (a Ray actor uses 1). The batched
    rollout of each share size is built once and reused."""

    def __init__(self, config: TrainConfig, scale: np.ndarray, threads: int | None = None):
        self.config = config if threads is None else config.replace(threads=threads)
        self.scale = np.asarray(scale, dtype=np.float64)
        self._rollouts: dict[int, EpisodeRollout] = {}

    def rollout(self, nsim: int) -> EpisodeRollout:
        if nsim not in self._rollouts:
            self._rollouts[nsim] = EpisodeRollout(self.config, nsim=nsim)
        return self._rollouts[nsim]

    def control_dt(self, nsim: int) -> float:
        """The control period (s), once the rollout of ``nsim`` episodes is built."""
        return self.rollout(nsim).world.control_dt

    def run(self, ars: ARS | str, indices: Sequence[int]) -> Share:
        """Episodes ``indices`` (of the ``2N + E``) of iteration ``ars.iteration``."""
        ars = ARS.from_json(ars) if isinstance(ars, str) else ars
        config, n2 = self.config, 2 * self.config.directions
        indices = np.asarray(indices, dtype=np.int64)
        if indices.ndim != 1 or indices.size == 0 or np.any(np.diff(indices) <= 0) \
                or indices[0] < 0 or indices[-1] >= config.nsim:  # fmt: skip
            raise ValueError(f"indices must be ascending episode indices in [0, {config.nsim})")
        thetas = ars.ask()  # (2N, 14, 14) search space; + directions, then -
        current = ars.policy.weights * self.scale
        weights = np.stack([thetas[b] * self.scale if b < n2 else current for b in indices])
        mean, std = ars.normalization
        episodes = iteration_episodes(config, ars.iteration)
        start = time.perf_counter()
        result = self.rollout(indices.size).run(weights, mean, std,
                                                [episodes[b] for b in indices])  # fmt: skip
        rollout_s = time.perf_counter() - start
        return Share(indices=indices, returns=result.returns, lengths=result.lengths,
                     terminated=result.terminated, diverged=result.diverged,
                     touchdowns=result.touchdowns,
                     observations=result.observations_seen if config.version == "v2" else None,
                     rollout_s=rollout_s)  # fmt: skip


def _row_keys(share: Share) -> tuple[np.ndarray, np.ndarray]:
    """(step, episode index) of every observation row of ``share``: the initial
    observation of every episode (step 0), then at each step ``t >= 1`` one row
    per episode still running (``length >= t``), episodes in index order."""
    lengths = share.lengths
    steps = [np.zeros(lengths.size, dtype=np.int64)]
    sims = [np.arange(lengths.size)]
    for t in range(1, int(lengths.max(initial=0)) + 1):
        running = np.flatnonzero(lengths >= t)
        steps.append(np.full(running.size, t))
        sims.append(running)
    return np.concatenate(steps), share.indices[np.concatenate(sims)]


def merge_shares(shares: Sequence[Share], nsim: int) -> RolloutResult:
    """One result in episode order from shares covering episodes ``0..nsim-1``;
    observations in the order one batch of all episodes would have seen them."""
    shares = sorted(shares, key=lambda s: int(s.indices[0]))
    indices = np.concatenate([s.indices for s in shares])
    if not np.array_equal(indices, np.arange(nsim)):
        raise ValueError(f"the shares must cover episodes 0..{nsim - 1} once each")

    def cat(name: str) -> np.ndarray:
        return np.concatenate([getattr(s, name) for s in shares])

    observations = np.zeros((0, N_OBSERVATIONS))
    if all(s.observations is not None for s in shares):
        steps, episodes = zip(*(_row_keys(s) for s in shares), strict=True)
        rows = [s.observations for s in shares]
        if any(len(r) != len(k) for r, k in zip(rows, steps, strict=True)):
            raise RuntimeError("observations_seen must hold one row per episode and step")
        order = np.lexsort((np.concatenate(episodes), np.concatenate(steps)))
        observations = np.concatenate(rows)[order]
    return RolloutResult(returns=cat("returns"), lengths=cat("lengths"),
                         terminated=cat("terminated"), diverged=cat("diverged"),
                         touchdowns=cat("touchdowns"), observations_seen=observations)  # fmt: skip


class LocalBackend:
    """Every episode in one batched rollout in this process (``config.threads``)."""

    def __init__(self, config: TrainConfig, scale: np.ndarray):
        self.config = config
        self.runner = IterationRunner(config, scale)
        self.control_dt = self.runner.control_dt(config.nsim)
        self.retries = 0

    def evaluate(self, ars: ARS) -> Evaluation:
        start = time.perf_counter()
        share = self.runner.run(ars, range(self.config.nsim))
        result = merge_shares([share], self.config.nsim)
        wall = time.perf_counter() - start
        return Evaluation(result, share.rollout_s, wall - share.rollout_s, 0, 0)

    def close(self) -> None:
        pass


class RayBackend:
    """The episodes in contiguous blocks of indices, one block per Ray actor."""

    def __init__(self, config: TrainConfig, scale: np.ndarray):
        from melp.cluster import WorkerPool

        self.config = config
        self.pool = WorkerPool(IterationRunner, (config, np.asarray(scale), 1),
                               address=config.address, workers=config.workers,
                               most=config.nsim)  # fmt: skip
        self.blocks = [b.tolist() for b in np.array_split(np.arange(config.nsim),
                                                          self.pool.workers)]  # fmt: skip
        # Every actor builds its rollout now, before the first iteration's clock.
        self.control_dt = self.pool.map("control_dt", [(len(b),) for b in self.blocks])[0]
        self.last: Evaluation | None = None
        """The last iteration's evaluation (its timings and bytes)."""

    @property
    def retries(self) -> int:
        """Blocks re-run after an actor died, this session."""
        return self.pool.retries

    def evaluate(self, ars: ARS) -> Evaluation:
        start = time.perf_counter()
        state = ars.to_json()
        jobs = [(state, block) for block in self.blocks]
        shares = self.pool.map("run", jobs)
        result = merge_shares(shares, self.config.nsim)
        wall = time.perf_counter() - start
        rollout_s = max(s.rollout_s for s in shares)
        sent = sum(len(pickle.dumps(job)) for job in jobs)
        received = sum(len(pickle.dumps(s)) for s in shares)
        self.last = Evaluation(result, rollout_s, wall - rollout_s, sent, received)
        return self.last

    def close(self) -> None:
        self.pool.close()


Backend = LocalBackend | RayBackend


def open_backend(config: TrainConfig, scale: np.ndarray) -> Backend:
    """The backend ``config.backend`` names; a Ray cluster that cannot be used
    is a :class:`melp.cluster.ClusterError` (a ValueError)."""
    return RayBackend(config, scale) if config.backend == "ray" else LocalBackend(config, scale)
