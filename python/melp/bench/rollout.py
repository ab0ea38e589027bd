"""Rollout benchmark: closed-loop batched rollouts against raw batch stepping.

Measured in one run, on the same model, number of simulations and threads
(steps = physics steps of 0.5 ms):

* ``raw``: ``mujoco.batch.Batch.step`` with constant (zero) controls from the
  standing state — the physics alone;
* ``closed_loop``: :class:`melp.rollout.BatchRollout` — physics plus, every
  control step, the whole phase controller in one Rust call — with the
  warm-start policy (the robot hops);
* ``python_env``: the single ``melp/DigitHop-v0`` environment stepped in a
  Python loop (one simulation) with the same policy;
* the peak resident memory of a process that runs a 64-simulation rollout.

The closed loop and raw stepping simulate different motions (hopping against
collapsing), so their physics costs differ a little; the share of the closed
loop's time spent outside ``Batch.step`` (controller and Python) is the
controller's cost on the same motion.
"""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import time

import gymnasium as gym
import mujoco
import mujoco.batch
import numpy as np

from melp.policy import DIGIT_WARM_START, SparseLinearPolicy
from melp.rollout import BatchRollout

NSIM = 64
CONTROL_STEPS = 300  # 0.3 s: every simulation is still running at the end
REPEATS = 3


def hopping_policy() -> np.ndarray:
    """The shipped warm start (:data:`melp.policy.DIGIT_WARM_START`): the
    closed loop and the Python loop hop, as in training."""
    return SparseLinearPolicy.load(DIGIT_WARM_START).weights


def _best(fn) -> float:
    """Best of :data:`REPEATS` runs (s), the ``timeit`` convention."""
    times = []
    for _ in range(REPEATS):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def peak_memory_mib(nsim: int = 64) -> float:
    """Peak RSS (MiB) of a fresh process running an ``nsim`` batched rollout."""
    code = (
        "import resource, numpy as np\n"
        "from melp.rollout import BatchRollout\n"
        "from melp.bench.rollout import hopping_policy\n"
        f"r = BatchRollout(nsim={nsim})\n"
        f"r.run(np.stack([hopping_policy()] * {nsim}), max_steps=100)\n"
        "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return int(out.stdout.split()[-1]) / 1024.0  # ru_maxrss is in KiB on Linux


def run(nsim: int = NSIM, threads: int | None = None) -> dict:
    threads = threads or os.cpu_count() or 1
    rollout = BatchRollout(nsim=nsim, nthread=threads)
    world = rollout.world
    substeps = world.substeps
    weights = np.stack([hopping_policy()] * nsim)

    batch = mujoco.batch.Batch(world.model, nsim, threads)
    qpos, qvel = batch.bind("qpos"), batch.bind("qvel")

    def raw():
        batch.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
        qpos[:], qvel[:] = world.initial_qpos, world.initial_qvel
        for _ in range(CONTROL_STEPS):
            batch.step(nstep=substeps)

    lengths, physics = [], [0.0]
    step_physics = rollout.simulations.step

    def timed_step(ids, nstep):  # the closed loop's physics, to split its time
        start = time.perf_counter()
        unstable = step_physics(ids, nstep)
        physics[0] += time.perf_counter() - start
        return unstable

    rollout.simulations.step = timed_step

    def closed_loop():
        physics[0] = 0.0
        start = time.perf_counter()
        result = rollout.run(weights, max_steps=CONTROL_STEPS)
        lengths.append(int(result.lengths.sum()))
        overhead.append(1.0 - physics[0] / (time.perf_counter() - start))

    overhead: list[float] = []

    env = gym.make("melp/DigitHop-v0").unwrapped
    policy = SparseLinearPolicy(hopping_policy())

    def python_env():
        observation, _ = env.reset(seed=0)
        for _ in range(CONTROL_STEPS):
            observation, *_ = env.step(policy.act(observation))

    raw_s = _best(raw)
    closed_s = _best(closed_loop)
    env_s = _best(python_env)
    raw_steps = nsim * CONTROL_STEPS * substeps / raw_s
    closed_steps = lengths[-1] * substeps / closed_s
    env_steps = CONTROL_STEPS * substeps / env_s
    return {
        "nsim": nsim,
        "threads": threads,
        "control_steps": CONTROL_STEPS,
        "substeps": substeps,
        "raw_steps_per_s": raw_steps,
        "closed_loop_steps_per_s": closed_steps,
        "python_env_steps_per_s": env_steps,
        "closed_loop_over_raw": closed_steps / raw_steps,
        "closed_loop_controller_share": min(overhead),
        "closed_loop_over_python_env": closed_steps / env_steps,
        "peak_memory_64_sims_mib": peak_memory_mib(64),
        "this_process_peak_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
    }


def table(r: dict) -> str:
    return "\n".join(
        [
            f"Rollouts: {r['nsim']} simulations, {r['threads']} threads, "
            f"{r['control_steps']} control steps of {r['substeps']} physics steps",
            f"  raw Batch.step (constant ctrl)  {r['raw_steps_per_s']:12,.0f} steps/s",
            f"  closed-loop batched rollout     {r['closed_loop_steps_per_s']:12,.0f} steps/s",
            f"  single env, Python loop         {r['python_env_steps_per_s']:12,.0f} steps/s",
            f"  closed loop / raw               {r['closed_loop_over_raw']:12.2f}",
            f"  closed loop time outside physics {r['closed_loop_controller_share']:11.1%}",
            f"  closed loop / Python env        {r['closed_loop_over_python_env']:12.2f} x",
            f"  peak memory, 64 simulations     {r['peak_memory_64_sims_mib']:12.0f} MiB",
        ]
    )
