"""melp.eval: every metric from the quick run, its parts, and its answers to bad input."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from checks import user_error
from melp.eval import METRIC_KEYS, EvalConfig, evaluate, markdown_table, resolve_controller
from melp.eval.__main__ import main
from melp.eval.metrics import majority, median, touchdown_indices
from melp.hopping import HopOptions, HopWorld
from melp.policy import DIGIT_WARM_START, SparseLinearPolicy
from melp.rollout import BatchRollout

TINY = EvalConfig(seconds=3.0, window=1.5, seeds=1, velocities=(0.0, 0.1), laterals=(0.05,),
                  max_slope_deg=1, max_step_cm=1)  # fmt: skip


# --- bad input: one line on stderr, exit 2, nothing written -------------------------


def _bad(argv: list[str], capsys, tmp_path: Path, needle: str) -> None:
    out = tmp_path / "out"
    err = user_error(main, [*argv, "--out", str(out)], capsys)
    assert needle in err, err
    assert not out.exists()


@pytest.fixture
def policy_files(tmp_path: Path) -> dict[str, Path]:
    corrupt = tmp_path / "corrupt.json"
    corrupt.write_text('{"format": "melp-sparse-linear-policy", "weights": [[1, 2')
    wrong = tmp_path / "wrong_shape.json"
    SparseLinearPolicy(np.zeros((3, 5)), np.ones((3, 5), bool)).save(wrong)
    options = tmp_path / "bad_options.json"
    policy = SparseLinearPolicy.load(DIGIT_WARM_START)
    policy.set_controller_options({**policy.controller_options,
                                   "observation_speed_gains": [0.0] * 13})  # fmt: skip
    policy.save(options)
    return {"corrupt": corrupt, "wrong": wrong, "options": options,
            "missing": tmp_path / "missing.json"}  # fmt: skip


def test_unknown_controller_is_a_one_line_error(capsys, tmp_path):
    _bad(["--controllers", "initial,nonsense"], capsys, tmp_path, "unknown controller 'nonsense'")


@pytest.mark.parametrize(
    ("which", "needle"),
    [("missing", "does not exist"), ("corrupt", "is not a policy file"),
     ("wrong", "has shape (3, 5), expected (14, 14)"),
     ("options", "records a bad controller option: controller.observation_speed_gains")],
)  # fmt: skip
def test_bad_policy_files_are_one_line_errors(which, needle, policy_files, capsys, tmp_path):
    """Refused before any controller's trials run (``initial`` comes first)."""
    _bad(["--controllers", f"initial,{policy_files[which]}"], capsys, tmp_path, needle)


def test_bad_seeds_and_unknown_flags_are_one_line_errors(capsys, tmp_path):
    _bad(["--seeds", "0"], capsys, tmp_path, "seeds must be a positive integer")
    _bad(["--seconds", "nan"], capsys, tmp_path, "seconds must be a positive number")
    _bad(["--frobnicate"], capsys, tmp_path, "unrecognized arguments")
    _bad(["--model-path", str(tmp_path / "nowhere.xml")], capsys, tmp_path, "does not exist")
    not_a_model = tmp_path / "broken.xml"
    not_a_model.write_text("<mujoco><worldbody><body")
    _bad(["--model-path", str(not_a_model)], capsys, tmp_path, "melp.eval: error:")


def test_trained_resolves_to_the_shipped_policy_or_says_there_is_none(
    capsys, tmp_path, monkeypatch
):
    import melp.policy

    controller = resolve_controller("trained")
    assert controller.law == "melp" and controller.source == str(melp.policy.DIGIT_TRAINED)
    monkeypatch.setattr(melp.policy, "DIGIT_TRAINED", tmp_path / "none.json")
    _bad(["--controllers", "trained"], capsys, tmp_path, "ships no trained policy")


@pytest.mark.parametrize("name", ["raibert", "slip"])
def test_baselines_resolve_to_their_law(name):
    controller = resolve_controller(name)
    assert controller.law == name and controller.world_options() == {"law": name}
    assert controller.run_arguments(4) == {"weights": None}


def test_a_policy_file_s_controller_options_come_with_it_under_the_caller_s(tmp_path):
    policy = SparseLinearPolicy.load(DIGIT_WARM_START)
    policy.set_controller_options({"hip_yaw_in_stance": "neutral", "leg_kd": [8.0, 8.0, 8.0]})
    policy.save(tmp_path / "turning.json")
    controller = resolve_controller(str(tmp_path / "turning.json"))
    assert controller.world_options() == {"controller": policy.controller_options}
    mine = controller.world_options({"max_seconds": 2.0, "controller": {"leg_kd": [9.0] * 3}})
    recorded_and_mine = {"hip_yaw_in_stance": "neutral", "leg_kd": [9.0] * 3}
    assert mine == {"max_seconds": 2.0, "controller": recorded_and_mine}
    initial = resolve_controller("initial")  # the warm start records its options too
    recorded = SparseLinearPolicy.load(DIGIT_WARM_START).controller_options
    assert recorded == {"command_acceleration": 0.1}
    expected = {"max_seconds": 2.0, "controller": recorded}
    assert initial.world_options({"max_seconds": 2.0}) == expected


# --- the parts ----------------------------------------------------------------------


def test_a_skip_inside_a_stance_starts_no_hop():
    # stance, 40 ms flight, stance, 10 ms skip, stance, 60 ms flight, stance (1 ms steps)
    contact = np.concatenate([np.ones(100), np.zeros(40), np.ones(100), np.zeros(10),
                              np.ones(100), np.zeros(60), np.ones(50)]).astype(bool)  # fmt: skip
    assert touchdown_indices(contact, 0.001, 0.03).tolist() == [140, 410]


def test_seed_aggregation_is_majority_and_median():
    assert majority([True, True, False]) and not majority([True, False])
    assert median([1.0, 3.0, 2.0]) == 2.0
    assert median([1.0, None, 3.0]) == 2.0
    assert median([1.0, None, None]) is None


def test_transfer_options_change_the_physics_only():
    nominal = HopWorld(HopOptions())
    fine = HopWorld(HopOptions(timestep=0.001))
    assert fine.model.opt.timestep == 0.001 and fine.substeps == 1
    heavy = HopWorld(HopOptions(mass_scale=1.1))
    assert np.allclose(heavy.model.body_mass, 1.1 * nominal.model.body_mass)
    assert heavy._controller_model.body_mass.sum() == pytest.approx(nominal.model.body_mass.sum())
    slippery = HopWorld(HopOptions(floor_friction=0.5))
    assert slippery.model.geom("ground").friction[0] == 0.5
    assert HopWorld(HopOptions(actuation_delay=0.002)).delay_steps == 2
    for bad in ({"actuation_delay": 0.0015}, {"mass_scale": -1.0}, {"floor_friction": 0.0},
                {"timestep": float("nan")}):  # fmt: skip
        with pytest.raises(ValueError, match=next(iter(bad))):
            HopWorld(HopOptions(**bad))


def test_actuation_delay_holds_the_controls_back():
    weights = SparseLinearPolicy.load(DIGIT_WARM_START).weights[None]
    applied = {}
    for delay in (0.0, 0.002):
        rollout = BatchRollout(nsim=1, actuation_delay=delay, max_seconds=0.02)
        ctrl = rollout.batch.bind("ctrl")
        seen = []
        rollout.run(weights, on_step=lambda report, stepped, c=ctrl, s=seen: s.append(c.copy()))
        applied[delay] = np.concatenate(seen)
    # The first two steps hold the first action; then the undelayed sequence, 2 steps late.
    np.testing.assert_array_equal(applied[0.002][:3], applied[0.0][[0, 0, 0]])
    assert not np.array_equal(applied[0.002][3:6], applied[0.0][3:6])


@pytest.fixture(scope="module")
def tiny_initial() -> dict:
    """The warm start's whole evaluation under TINY."""
    return evaluate(resolve_controller("initial"), TINY, progress=lambda _: None)


def test_a_tiny_evaluation_yields_every_metric_and_a_table(tiny_initial):
    metrics = tiny_initial
    assert set(metrics) == set(METRIC_KEYS)
    assert 0.0 < metrics["hop_period_s"] < 1.0, metrics
    # One seed: the signed drift is the drift's own vector.
    heading, lateral = metrics["drift_in_place_velocity_mps"]
    assert np.hypot(heading, lateral) == pytest.approx(metrics["drift_in_place_mps"], abs=2e-4)
    assert metrics["push_forward_40N_s"] <= TINY.seconds
    table = markdown_table({"initial": metrics})
    assert "| max incline (deg) |" in table and "Soni et al." in table
    json.dumps(metrics)


@pytest.mark.parametrize(
    "subset",
    [["max_decline_deg"], ["max_single_step_height_m"],
     ["max_pitch_deg", "drift_in_place_mps", "drift_in_place_velocity_mps",
      "peak_motor_power_w"],
     ["push_lateral_30N_s", "turn_tracking_rms_rad", "lateral_tracking_rms_mps",
      "transfer_mass_1.1_perpetual", "max_velocity_mps"]],
    ids=["a terrain sweep", "the single step", "slow and in place", "one of each"],
)  # fmt: skip
def test_a_subset_of_metrics_gives_the_whole_evaluation_s_values_from_fewer_trials(
    subset, tiny_initial, monkeypatch
):
    import melp.eval.metrics as metrics_module

    ran = []

    def counted(controller, trials, **kwargs):
        ran.extend(trials)
        return run_trials(controller, trials, **kwargs)

    run_trials = metrics_module.run_trials
    monkeypatch.setattr(metrics_module, "run_trials", counted)
    metrics = evaluate(resolve_controller("initial"), TINY, progress=lambda _: None,
                       metrics=list(reversed(subset)))  # fmt: skip
    assert list(metrics) == [k for k in METRIC_KEYS if k in subset]  # in METRIC_KEYS order
    assert metrics == {k: tiny_initial[k] for k in subset}
    if subset == ["max_decline_deg"]:
        assert {dict(t.world)["slope_deg"] for t in ran} == {-1.0}  # the sweep's trials only
    if subset == ["max_single_step_height_m"]:
        assert {(dict(t.world)["terrain"], dict(t.world)["step_height"]) for t in ran} \
            == {("single_step", 0.01)}  # fmt: skip
    table = markdown_table({"initial": metrics})
    assert ("max torso pitch" in table) == ("max_pitch_deg" in subset)
    assert "max incline" not in table
    assert ("transfer mass_1.1:" in table) == ("transfer_mass_1.1_perpetual" in subset)


def test_the_table_shows_a_push_or_transfer_row_from_any_of_its_keys():
    table = markdown_table({"x": {"transfer_mass_1.1_perpetual": True,
                                  "push_lateral_30N_perpetual": False,
                                  "transfer_delay_2ms_heading_rms_mps": 0.05}})  # fmt: skip
    assert "| transfer mass_1.1: survival (s) / heading RMS (m/s) | perpetual / — | — |" in table
    assert "| transfer delay_2ms: survival (s) / heading RMS (m/s) | — / 0.05 | — |" in table
    assert "| time to fall, 30 N sideways push each stance (s) | not perpetual | 14 |" in table
    assert "40 N forward push" not in table and "transfer nominal" not in table


@pytest.mark.parametrize(
    ("metrics", "needle"),
    [(["max_speed"], "unknown metric(s) ['max_speed']"), ([], "names no metric"),
     (["max_pitch_deg", "max_pitch_deg"], "names a metric twice"),
     ("max_pitch_deg", "must be a list of metric names"), (5, "must be a list of metric names")],
)  # fmt: skip
def test_bad_metric_selections_are_refused_by_name(metrics, needle):
    with pytest.raises(ValueError, match=re.escape(needle)):
        evaluate(resolve_controller("initial"), TINY, metrics=metrics)


def test_bad_metrics_flags_are_one_line_errors(capsys, tmp_path):
    _bad(["--metrics", "max_pitch_deg,max_speed"], capsys, tmp_path, "unknown metric(s)")
    _bad(["--metrics", " , "], capsys, tmp_path, "names no metric")


def test_a_turn_that_falls_is_not_tracked(tmp_path):
    falling = SparseLinearPolicy.load(DIGIT_WARM_START)
    falling.set_weights(np.zeros((14, 14)))  # no stiffness, no balance: down within a second
    falling.save(tmp_path / "falling.json")
    metrics = evaluate(resolve_controller(str(tmp_path / "falling.json")), TINY,
                       progress=lambda _: None)  # fmt: skip
    assert metrics["turn_tracking_rms_rad"] is None
    assert metrics["push_forward_40N_perpetual"] is False  # it fell everywhere


@pytest.mark.slow
def test_quick_json_on_one_controller_yields_every_metric(tmp_path):
    out = tmp_path / "eval"
    run = subprocess.run(
        [sys.executable, "-m", "melp.eval", "--controllers", "initial", "--quick", "--json",
         "--out", str(out)],
        capture_output=True, text=True, timeout=900, check=False,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr[-2000:]
    results = json.loads(run.stdout)
    assert set(results) == {"initial"}
    assert set(results["initial"]) == set(METRIC_KEYS)
    assert "[eval initial]" in run.stderr  # progress on stderr
    assert (out / "table.md").read_text().startswith("| metric |")
    record = json.loads((out / "results.json").read_text())
    assert record["controllers"] == results
    assert record["config"]["mujoco_version"] == mujoco.__version__  # what made the figures
    assert record["config"]["code_version"].startswith("melp ")


def test_attitude_is_read_from_the_base_quaternion():
    import mujoco

    from melp.eval.trials import attitude_from_quaternion

    rpy = np.array([0.1, -0.2, 0.3])
    quat = np.zeros(4)
    mujoco.mju_euler2Quat(quat, rpy[::-1], "zyx")  # intrinsic z-y-x: yaw, pitch, roll
    np.testing.assert_allclose(attitude_from_quaternion(quat), rpy, atol=1e-12)


def test_hop_velocity_is_the_displacement_per_hop_in_the_commanded_heading_frame():
    from melp.eval.metrics import hops, window_velocity
    from melp.eval.trials import Trial, TrialRecord

    dt, period, steps = 0.001, 400, 8000  # hops of 0.4 s: 0.3 s stance, 0.1 s flight
    t = np.arange(steps)
    yaw = np.pi / 2  # heading along +y
    position = np.zeros((steps, 3))
    position[:, 0], position[:, 1] = -0.02 * t * dt, 0.2 * t * dt  # 0.2 m/s ahead, 0.02 right
    record = TrialRecord(
        trial=Trial(), dt=dt, steps=steps, max_steps=steps, fell=False, diverged=False,
        position=position, attitude=np.zeros((steps, 3)),
        command=np.tile([0.2, 0.0, yaw], (steps, 1)), contact=(t % period) < 300,
        clearance=np.where((t % period) < 300, 0.0, 0.05),
        joint_speed_peaks=np.zeros((80, 6)), motor_power_peaks=np.zeros((80, 6)),
    )  # fmt: skip
    config = EvalConfig(seconds=8.0, window=4.0, seeds=1)
    h = hops(record, config)
    np.testing.assert_allclose(h.period, 0.4)
    np.testing.assert_allclose(h.velocity, np.tile([0.2, 0.02], (len(h.period), 1)), atol=1e-9)
    np.testing.assert_allclose(h.clearance, 0.05)
    np.testing.assert_allclose(window_velocity(record, config), [0.2, 0.02], atol=1e-9)
