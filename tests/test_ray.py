"""Tests of the Ray backend of melp.train: same bits as the local backend, faults.

One local Ray instance (2 CPUs, no dashboard) serves the module; runs are tiny
(2 directions, 1 evaluation episode, 0.3 s episodes, 2 iterations) and use
ARS V2, so the observation statistics cross the wire and are merged too.
CLI runs join that instance with ``--address``. Without ``ray`` installed,
only the tests of the merge and of the install hint run.
"""

from __future__ import annotations

import io
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from melp.train import Trainer, initial_checkpoint, load_config
from melp.train.backend import IterationRunner, merge_shares
from melp.train.checkpoint import CHECKPOINT, Checkpoint

TINY = {"iterations": 2, "episode_seconds": 0.3, "directions": 2, "top": 1,
        "eval_episodes": 1, "tensorboard": False, "version": "v2"}  # fmt: skip
TINY_FLAGS = ["--episode-seconds", "0.3", "--directions", "2", "--top", "1", "--eval-episodes",
              "1", "--no-tensorboard", "--version", "v2"]  # fmt: skip


def tiny_config(**changes):
    return load_config(overrides={**TINY, **changes})


def train(out: Path, log=None, **changes) -> Trainer:
    trainer = Trainer.start(tiny_config(**changes), out, ["test"], log=log or io.StringIO())
    try:
        trainer.train()
    finally:
        trainer.close()
    return trainer


def cli(*args: str, **kwargs) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "melp.train", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kwargs)  # fmt: skip


@pytest.fixture(scope="module")
def ray_address():
    """The address of a local Ray instance with 2 CPUs, shut down after the module."""
    ray = pytest.importorskip("ray")
    context = ray.init(num_cpus=2, include_dashboard=False, logging_level="ERROR",
                       log_to_driver=False)  # fmt: skip
    yield context.address_info["gcs_address"]
    ray.shutdown()


@pytest.fixture(scope="module")
def local_run(tmp_path_factory) -> Path:
    """The TINY run on the local backend: the bytes every Ray run must end with."""
    out = tmp_path_factory.mktemp("local") / "run"
    train(out)
    return out


def test_shares_of_any_split_merge_to_the_one_batch_result():
    config = tiny_config(directions=3)  # 7 episodes
    ars = initial_checkpoint(config).ars
    scale = initial_checkpoint(config).scale
    runner = IterationRunner(config, scale, threads=1)
    whole = merge_shares([runner.run(ars, range(config.nsim))], config.nsim)
    for blocks in (
        [[0, 1, 2], [3, 4, 5, 6]],
        [[0, 1], [2, 3], [4, 5], [6]],
        [[0], [1, 2, 3, 4, 5, 6]],
    ):
        shares = [runner.run(ars, block) for block in reversed(blocks)]  # any arrival order
        merged = merge_shares(shares, config.nsim)
        for name in ("returns", "lengths", "terminated", "diverged", "touchdowns",
                     "observations_seen"):  # fmt: skip
            assert np.array_equal(getattr(merged, name), getattr(whole, name)), name
    assert whole.observations_seen.shape == (config.nsim + whole.lengths.sum(), 14)
    with pytest.raises(ValueError, match="cover episodes"):
        merge_shares([runner.run(ars, [0, 1])], config.nsim)
    with pytest.raises(ValueError, match="indices"):
        runner.run(ars, [2, 1])


def test_without_ray_the_backend_says_how_to_install_it(tmp_path):
    out = str(tmp_path / "run")
    code = ("import sys; sys.modules['ray'] = None; from melp.train.__main__ import main; "
            f"sys.exit(main(['--backend', 'ray', '--out', {out!r}]))")  # fmt: skip
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1 and 'pip install -e ".[ray]"' in result.stderr
    assert not (tmp_path / "run").exists()


def test_ray_with_one_two_and_three_workers_gives_the_local_policy_bytes(
    tmp_path, ray_address, local_run
):
    reference = (local_run / "policy.json").read_bytes()
    state = Checkpoint.from_json((local_run / CHECKPOINT).read_text()).ars.to_json()
    for workers in (1, 2, 3):
        out = tmp_path / f"ray{workers}"
        trainer = train(out, backend="ray", workers=workers)
        assert len(trainer.backend.blocks) == workers
        assert (out / "policy.json").read_bytes() == reference, workers
        assert Checkpoint.from_json((out / CHECKPOINT).read_text()).ars.to_json() == state


def test_a_killed_worker_is_replaced_and_the_result_is_unchanged(tmp_path, ray_address, local_run):
    log = io.StringIO()
    trainer = Trainer.start(tiny_config(backend="ray", workers=2), tmp_path / "run", ["test"],
                            log=log)  # fmt: skip
    try:
        pool = trainer.backend.pool
        pool.die_once = 1  # worker 1 kills its process mid-iteration, before it answers
        trainer.iterate()
        assert trainer.retries == 1
        os.kill(pool.pids()[0], signal.SIGKILL)  # worker 0 killed from outside, between
        trainer.iterate()
        assert trainer.retries == 2
    finally:
        trainer.close()
    assert (tmp_path / "run" / "policy.json").read_bytes() == \
        (local_run / "policy.json").read_bytes()  # fmt: skip
    assert log.getvalue().count("re-run on a new actor") == 2
    assert "| retries 2 |" in log.getvalue().splitlines()[-1]


def test_resume_across_backends_gives_the_same_bytes(tmp_path, ray_address, local_run):
    train(tmp_path / "a", iterations=1)  # local, then Ray
    trainer = Trainer.resume(tmp_path / "a", ["test"], log=io.StringIO(), iterations=2,
                             backend="ray", address=ray_address, workers=2)  # fmt: skip
    try:
        trainer.train()
    finally:
        trainer.close()
    train(tmp_path / "b", iterations=1, backend="ray", workers=3)  # Ray, then local
    trainer = Trainer.resume(tmp_path / "b", ["test"], log=io.StringIO(), iterations=2,
                             backend="local")  # fmt: skip
    trainer.train()
    trainer.close()
    reference = (local_run / "policy.json").read_bytes()
    assert (tmp_path / "a" / "policy.json").read_bytes() == reference
    assert (tmp_path / "b" / "policy.json").read_bytes() == reference


def test_ctrl_c_stops_the_workers_and_leaves_a_resumable_checkpoint(tmp_path, ray_address):
    import ray

    out = tmp_path / "run"
    flags = [*TINY_FLAGS, "--episode-seconds", "2", "--iterations", "4"]
    process = cli("--out", str(out), *flags, "--backend", "ray", "--address", ray_address,
                  "--workers", "2")  # fmt: skip
    for line in process.stderr:  # SIGINT once the first iteration is committed
        if line.startswith("it 1/4"):
            process.send_signal(signal.SIGINT)
            break
    _, stderr = process.communicate(timeout=300)
    assert process.returncode == 130, stderr
    assert "interrupted; checkpoint of iteration" in stderr
    done = Checkpoint.from_json((out / CHECKPOINT).read_text()).iteration
    assert 1 <= done < 4
    deadline = time.monotonic() + 60  # the workers' CPUs come back to the cluster
    while ray.available_resources().get("CPU", 0) < 2 and time.monotonic() < deadline:
        time.sleep(0.5)
    assert ray.available_resources().get("CPU", 0) == 2
    resumed = subprocess.run([sys.executable, "-m", "melp.train", "--resume", str(out),
                              "--backend", "local"], capture_output=True, text=True)  # fmt: skip
    assert resumed.returncode == 0, resumed.stderr
    reference = tmp_path / "reference"
    train(reference, episode_seconds=2.0, iterations=4)
    assert (out / "policy.json").read_bytes() == (reference / "policy.json").read_bytes()


def test_an_unreachable_cluster_is_a_one_line_error_naming_it(tmp_path):
    pytest.importorskip("ray")
    process = cli("--out", str(tmp_path / "run"), *TINY_FLAGS, "--backend", "ray",
                  "--address", "127.0.0.1:9")  # fmt: skip
    _, stderr = process.communicate(timeout=300)
    assert process.returncode == 2, stderr
    assert stderr.count("\n") == 1 and "127.0.0.1:9" in stderr, stderr
    assert not (tmp_path / "run").exists()


def test_a_cluster_without_cpus_is_a_one_line_error(ray_address, monkeypatch):
    import ray

    from melp.cluster import ClusterError, WorkerPool

    monkeypatch.setattr(ray, "cluster_resources", lambda: {"memory": 1e9})
    with pytest.raises(ClusterError, match="has no workers"):
        WorkerPool(IterationRunner, (tiny_config(), None), address="")
    assert ray.is_initialized()  # a pool that joined a running instance leaves it running


def test_eval_trials_on_ray_give_the_local_records(ray_address):
    from melp.cluster import WorkerPool
    from melp.eval.controllers import resolve_controller
    from melp.eval.trials import Trial, TrialRunner, run_trials

    controller = resolve_controller("initial")
    trials = [Trial.make((v, 0.0, 0.0), world, seed=s) for v in (0.0, 0.1) for s in (0, 1)
              for world in (None, {"push_force": (10.0, 0.0, 0.0)})]  # fmt: skip
    local = run_trials(controller, trials, seconds=0.3, progress=None)
    with WorkerPool(TrialRunner, address="", workers=2) as pool:
        remote = run_trials(controller, trials, seconds=0.3, progress=None, pool=pool)
    for a, b in zip(local, remote, strict=True):
        assert a.trial == b.trial and a.steps == b.steps and a.fell == b.fell
        assert np.array_equal(a.position, b.position) and np.array_equal(a.contact, b.contact)


def test_eval_on_an_unreachable_cluster_is_a_one_line_error():
    pytest.importorskip("ray")
    result = subprocess.run([sys.executable, "-m", "melp.eval", "--backend", "ray", "--address",
                             "127.0.0.1:9"], capture_output=True, text=True)  # fmt: skip
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1 and "127.0.0.1:9" in result.stderr, result.stderr
