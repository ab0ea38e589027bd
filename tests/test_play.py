"""melp.play: headless outputs (mp4, png, npz) and its answers to bad input."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from checks import user_error
from melp.play import main
from melp.policy import SparseLinearPolicy


def _outputs(tmp_path: Path) -> dict[str, Path]:
    return {name: tmp_path / f"run.{ext}" for name, ext in
            (("video", "mp4"), ("plot", "png"), ("log", "npz"))}  # fmt: skip


def _flags(outputs: dict[str, Path]) -> list[str]:
    return [arg for name, path in outputs.items() for arg in (f"--{name}", str(path))]


def test_play_writes_a_video_plots_and_a_log_headless(tmp_path, capsys):
    outputs = _outputs(tmp_path)
    heatmap = tmp_path / "policy.png"
    code = main(["--controller", "initial", "--command", "0.1,0,0", "--seconds", "1.0",
                 "--heatmap", str(heatmap), *_flags(outputs)])  # fmt: skip
    assert code == 0, capsys.readouterr().err
    video = outputs["video"].read_bytes()
    assert len(video) > 10_000 and video[4:8] == b"ftyp"  # an MP4 container
    for png in (outputs["plot"], heatmap):
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    log = np.load(outputs["log"])
    steps = len(log["time"])
    assert steps == 1000 and np.isclose(log["time"][-1], 1.0)
    assert log["qpos"].shape[0] == log["qvel"].shape[0] == steps
    assert log["command"].shape == (steps, 3) and np.allclose(log["command"][:, 0], 0.1)
    assert set(np.unique(log["phase"])) <= {0, 1} and log["contact"].dtype == bool
    assert log["airborne"].dtype == bool and not np.any(log["airborne"] & (log["phase"] == 0))
    assert str(log["controller"]) == "initial" and str(log["model"]) == "embedded"
    assert log["weights"].shape == (14, 14)


@pytest.fixture
def policy_files(tmp_path: Path) -> dict[str, Path]:
    corrupt = tmp_path / "corrupt.json"
    corrupt.write_text("not json at all")
    wrong = tmp_path / "wrong_shape.json"
    SparseLinearPolicy(np.zeros((14, 13)), np.ones((14, 13), bool)).save(wrong)
    broken = tmp_path / "broken.xml"
    broken.write_text("<mujoco><worldbody><body")
    return {"corrupt": corrupt, "wrong": wrong, "missing": tmp_path / "missing.json",
            "broken": broken}  # fmt: skip


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--controller", "nonsense"], "unknown controller 'nonsense'"),
        (["--terrain", "lava"], "unknown terrain 'lava'"),
        (["--schedule", "spin"], "unknown schedule 'spin'"),
        (["--command", "0.1,0"], "--command must be 3 finite numbers"),
        (["--command", "a,b,c"], "--command must be 3 finite numbers"),
        (["--command", "0.1,nan,0"], "--command must be 3 finite numbers"),
        (["--push", "40,0"], "--push must be 3 finite numbers"),
        (["--push", "40;0;0"], "--push must be 3 finite numbers"),
        (["--seconds", "-1"], "--seconds must be a positive finite number"),
        (["--seconds", "nan"], "--seconds must be a positive finite number"),
        (["--seconds", "soon"], "--seconds must be a number"),
        (["--slope-deg", "60", "--terrain", "slope"], "slope_deg"),
        (["--controller", "corrupt"], "is not a policy file"),
        (["--controller", "wrong"], "has shape (14, 13), expected (14, 14)"),
        (["--controller", "missing"], "does not exist"),
        (["--model-path", "broken"], "XML"),
    ],
)  # fmt: skip
def test_bad_input_is_one_line_exit_2_and_writes_nothing(argv, needle, policy_files, tmp_path,
                                                         capsys):  # fmt: skip
    argv = [str(policy_files[a]) if a in policy_files and i and argv[i - 1].startswith("--")
            else a for i, a in enumerate(argv)]  # fmt: skip
    outputs = _outputs(tmp_path)
    err = user_error(main, [*argv, *_flags(outputs)], capsys)
    assert needle in err, err
    assert not any(p.exists() for p in outputs.values())


def test_a_schedule_drives_the_logged_command(tmp_path):
    log = tmp_path / "turn.npz"
    argv = ["--controller", "raibert", "--command", "0.1,0,0", "--schedule", "quasi_static_turn",
            "--seconds", "2", "--log", str(log)]  # fmt: skip
    assert main(argv) == 0
    command = np.load(log)["command"]
    assert np.all(command[:, 0] == 0.1)
    np.testing.assert_allclose(command[-1, 2], np.pi / 2 * 2.0 / 20.0, atol=1e-3)  # 2 s of 20


def test_with_a_display_play_replays_the_run_in_mujocos_viewer_and_exits_cleanly(tmp_path):
    # Three runs: before play joined the viewer's window thread, about half the
    # runs crashed (or hung) at exit while the window was being destroyed.
    xvfb = shutil.which("xvfb-run")
    if xvfb is None:
        missing = "no xvfb-run to give the viewer a display (apt-get install xvfb xauth)"
        if os.environ.get("MELP_REQUIRE_RENDERING"):
            pytest.fail(missing)
        pytest.skip(missing)
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    for _ in range(3):
        done = subprocess.run(
            [xvfb, "-a", "-s", "-screen 0 1280x720x24", sys.executable, "-m", "melp.play",
             "--controller", "raibert", "--seconds", "0.5"],
            capture_output=True, text=True, timeout=60, cwd=tmp_path, env=env,
        )  # fmt: skip
        assert done.returncode == 0, done.stderr
        assert "[play] viewer: 500 of 500 control steps shown" in done.stderr, done.stderr
    assert not list(tmp_path.iterdir()), "the viewer writes nothing"
