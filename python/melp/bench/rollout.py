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

The loops run interleaved, :data:`REPEATS` times; each figure is the median
and range over the repeats, each ratio the median and range of the per-repeat
ratios (:mod:`melp.bench.timing`).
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

from melp.bench.timing import format_spread, measure, per_repeat_ratio, rates, spread
from melp.policy import DIGIT_WARM_START, SparseLinearPolicy
from melp.rollout import BatchRollout

NSIM = 64
CONTROL_STEPS = 300  # 0.3 s: every simulation is still running at the end
REPEATS = 7  # each repeat runs the three loops once: about 5 s on 2 cores


def hopping_policy() -> np.ndarray:
    """The shipped warm start (:data:`melp.policy.DIGIT_WARM_START`): the
    closed loop and the Python loop hop, as in training."""
    return SparseLinearPolicy.load(DIGIT_WARM_START).weights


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


def run(nsim: int = NSIM, threads: int | None = None, repeats: int = REPEATS) -> dict:
    """Times the three loops interleaved over ``repeats``; every figure is a
    :func:`melp.bench.timing.spread` (median, min, max over the repeats),
    ratios taken per repeat."""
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

    lengths: list[int] = []
    physics = [0.0]
    step_physics = rollout.simulations.step

    def timed_step(ids, nstep):  # the closed loop's physics, to split its time
        start = time.perf_counter()
        unstable = step_physics(ids, nstep)
        physics[0] += time.perf_counter() - start
        return unstable

    rollout.simulations.step = timed_step
    outside_physics: list[float] = []

    def closed_loop():
        physics[0] = 0.0
        start = time.perf_counter()
        result = rollout.run(weights, max_steps=CONTROL_STEPS)
        lengths.append(int(result.lengths.sum()))
        outside_physics.append(1.0 - physics[0] / (time.perf_counter() - start))

    env = gym.make("melp/DigitHop-v0").unwrapped
    policy = SparseLinearPolicy(hopping_policy())

    def python_env():
        observation, _ = env.reset(seed=0)
        for _ in range(CONTROL_STEPS):
            observation, *_ = env.step(policy.act(observation))

    times = measure(
        {"raw": raw, "closed_loop": closed_loop, "python_env": python_env}, repeats=repeats
    )
    if len(set(lengths)) != 1:
        raise RuntimeError(f"the closed loop is not deterministic: lengths {lengths}")
    raw_steps = rates(nsim * CONTROL_STEPS * substeps, times["raw"])
    closed_steps = rates(lengths[0] * substeps, times["closed_loop"])
    env_steps = rates(CONTROL_STEPS * substeps, times["python_env"])
    return {
        "nsim": nsim,
        "threads": threads,
        "control_steps": CONTROL_STEPS,
        "substeps": substeps,
        "repeats": repeats,
        "raw_steps_per_s": spread(raw_steps),
        "closed_loop_steps_per_s": spread(closed_steps),
        "python_env_steps_per_s": spread(env_steps),
        "closed_loop_over_raw": spread(per_repeat_ratio(closed_steps, raw_steps)),
        "closed_loop_controller_share": spread(outside_physics[1:]),  # [0]: the warm-up
        "closed_loop_over_python_env": spread(per_repeat_ratio(closed_steps, env_steps)),
        "peak_memory_64_sims_mib": peak_memory_mib(64),
        "this_process_peak_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
    }


def table(r: dict) -> str:
    rows = [  # label, key, format, unit
        ("raw Batch.step (constant ctrl)", "raw_steps_per_s", "{:,.0f}", "steps/s"),
        ("closed-loop batched rollout", "closed_loop_steps_per_s", "{:,.0f}", "steps/s"),
        ("single env, Python loop", "python_env_steps_per_s", "{:,.0f}", "steps/s"),
        ("closed loop / raw", "closed_loop_over_raw", "{:.2f}", ""),
        ("closed loop time outside physics", "closed_loop_controller_share", "{:.1%}", ""),
        ("closed loop / Python env", "closed_loop_over_python_env", "{:.2f}", "x"),
    ]
    lines = [
        f"Rollouts: {r['nsim']} simulations, {r['threads']} threads, "
        f"{r['control_steps']} control steps of {r['substeps']} physics steps; "
        f"median (min–max) of {r['repeats']} interleaved repeats"
    ]
    lines += [
        f"  {label:<33} {format_spread(r[key], fmt)} {unit}".rstrip()
        for label, key, fmt, unit in rows
    ]
    lines.append(f"  {'peak memory, 64 simulations':<33} {r['peak_memory_64_sims_mib']:.0f} MiB")
    return "\n".join(lines)
