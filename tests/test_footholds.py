"""Tests of melp.digit.footholds: where the soles land against the risers of
the steps and single_step terrains, from MuJoCo's state."""

from __future__ import annotations

import numpy as np
import pytest

from melp.digit import load_model, standing_state
from melp.digit.footholds import Footholds, footholds, hops_table, main
from melp.digit.terrain import RISERS, STEP_RISERS
from melp.eval.controllers import resolve_controller
from melp.eval.trials import Trial, run_trials


def _holds(time_s, heel_x, toe_x, risers=STEP_RISERS) -> Footholds:
    """Touchdowns where only the soles matter: the base still and level."""
    n = len(time_s)
    return Footholds(np.asarray(time_s), np.asarray(heel_x), np.asarray(toe_x),
                     np.zeros(n), np.zeros(n), np.zeros((n, 2)), risers)  # fmt: skip


def test_a_sole_across_a_riser_a_toe_at_one_and_the_risers_passed() -> None:
    assert STEP_RISERS[:3] == pytest.approx((0.5, 0.9, 1.3))
    holds = _holds(
        time_s=[1.0, 1.3, 1.6, 1.9],
        heel_x=[[0.26, 0.20], [0.40, 0.30], [0.55, 0.95], [11.9, 12.0]],
        toe_x=[[0.495, 0.435], [0.635, 0.50], [0.785, 1.185], [12.135, 12.235]],
    )
    assert holds.riser_gap_m[0] == pytest.approx([0.005, 0.065])
    assert holds.riser_gap_m[1, 1] == 0.0  # the toe right at the riser
    assert np.isinf(holds.riser_gap_m[3]).all()  # past the last riser (12.1 m)
    assert holds.toe_at_riser.tolist() == [True, True, False, False]
    # The left sole of the second touchdown lies across 0.5 m; a toe at it is not across.
    assert holds.across_riser.tolist() == [False, True, False, True]
    assert holds.risers_passed == 29  # the rearmost heel at 11.9 m, before the last riser
    first_three = _holds(holds.time_s[:3], holds.heel_x[:3], holds.toe_x[:3])
    assert first_three.risers_passed == 1  # the heels at 0.55 and 0.95 m
    assert _holds(np.zeros(0), np.zeros((0, 2)), np.zeros((0, 2))).risers_passed == 0


def test_the_single_step_has_one_riser_where_the_staircase_has_its_first() -> None:
    assert RISERS == {"steps": STEP_RISERS, "single_step": (0.5,)}
    holds = _holds(time_s=[1.0, 1.3], heel_x=[[0.26, 0.40], [0.7, 0.8]],
                   toe_x=[[0.495, 0.635], [0.935, 1.035]], risers=(0.5,))  # fmt: skip
    assert holds.riser_gap_m[0] == pytest.approx([0.005, np.inf])
    assert np.isinf(holds.riser_gap_m[1]).all()  # no riser at 0.9 m: past the only one
    assert holds.toe_at_riser.tolist() == [True, False]
    assert holds.across_riser.tolist() == [True, False]
    assert holds.risers_passed == 1


def test_touchdowns_are_first_contacts_after_a_flight_and_soles_are_their_corners() -> None:
    model = load_model()
    qpos, _ = standing_state(model)
    steps, dt = 1000, 1e-3
    contact = np.ones((steps, 1, 2), dtype=bool)
    contact[200:400] = False  # a flight of 0.2 s, landing at 0.4 s
    contact[600:620] = False  # shorter than min_flight_s
    contact[700:800, :, 1] = False  # one sole still touching: no flight
    logs = {"qpos": np.tile(qpos, (steps, 1, 1)), "foot_contact": contact}
    holds = footholds(logs, model, dt)
    assert holds.time_s == pytest.approx([0.4])
    # Standing at the origin, each sole lies flat, 0.235 m long, around the base.
    assert (holds.toe_x - holds.heel_x)[0] == pytest.approx([0.235, 0.235], abs=0.01)
    assert (holds.heel_x < 0.0).all() and (holds.toe_x > 0.0).all()
    for bad, message in [({"qpos": logs["qpos"]}, "log=True"), (logs, "sim")]:
        with pytest.raises(ValueError, match=message):
            footholds(bad, model, dt, sim=1)
    with pytest.raises(ValueError, match="dt"):
        footholds(logs, model, 0.0)
    for min_flight_s in (0.0, -0.1, float("nan")):
        with pytest.raises(ValueError, match="min_flight_s"):
            footholds(logs, model, dt, min_flight_s=min_flight_s)
    with pytest.raises(ValueError, match="terrain must be one of .* got 'flat'"):
        footholds(logs, model, dt, terrain="flat")  # no risers
    assert footholds(logs, model, dt, terrain="single_step").risers == (0.5,)


def test_each_hop_runs_from_its_touchdown_to_the_next_with_the_bases_velocity_and_pitch() -> None:
    model = load_model()
    qpos, _ = standing_state(model)
    steps, dt = 1000, 1e-3
    contact = np.ones((steps, 1, 2), dtype=bool)
    contact[200:400] = False  # landings at 0.4 s and 0.7 s
    contact[600:700] = False
    logs = {"qpos": np.tile(qpos, (steps, 1, 1)), "foot_contact": contact}
    time_s = np.arange(steps) * dt
    logs["qpos"][:, 0, 0] = np.where(time_s < 0.7, 0.2 * time_s, 0.14 - 0.5 * (time_s - 0.7))
    half = np.radians(np.where((time_s > 0.5) & (time_s < 0.6), 12.0, -3.0)) / 2.0
    logs["qpos"][:, 0, 3:7] = np.stack([np.cos(half), 0 * half, np.sin(half), 0 * half], axis=1)
    holds = footholds(logs, model, dt)
    assert holds.time_s == pytest.approx([0.4, 0.7])
    assert holds.base_x == pytest.approx([0.08, 0.14])
    # 0.4 → 0.7 s at 0.2 m/s; then to the log's last step at −0.5 m/s
    assert holds.hop_velocity_mps == pytest.approx([0.2, -0.5])
    assert holds.hop_pitch_deg == pytest.approx(np.array([[-3.0, 12.0], [-3.0, -3.0]]))
    table = hops_table(holds)
    assert "| 0.40 | 0.080 | 0.20 | -3.0 … 12.0 |  |  |" in table, table
    assert table.count("\n") == 3  # the header, its rule and two touchdowns
    last = footholds({k: v[:701] for k, v in logs.items()}, model, dt)  # lands on the last step
    assert np.isnan(last.hop_velocity_mps[-1]) and "| 0.70 | 0.140 | – |" in hops_table(last)


@pytest.mark.parametrize(
    "argv, message",
    [(["--seeds", "1,x"], "--seeds"), (["--seeds", "-1"], "--seeds"),
     (["--step-height", "0"], "step_height"), (["--step-height", "nan"], "step_height"),
     (["--commands", "fast"], "--commands"), (["--controller", "lava"], "lava"),
     (["--seconds", "401"], "at most 1200 s"),  # 3 seeds: every step of them is logged
     (["--commands", "0,0.1", "--seconds", "601"], "at most 1200 s")],
)  # fmt: skip
def test_the_command_line_answers_bad_input_with_one_line_and_exit_code_2(
    argv, message, capsys
) -> None:
    assert main(["--seconds", "1", *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: ") and message in err, err


@pytest.mark.parametrize(
    "argv", [["--step-height", "abc"], ["--seconds", "soon"], ["--bogus"], ["--terrain", "stairs"]]
)  # fmt: skip
def test_malformed_options_are_one_line_and_exit_code_2(argv, capsys) -> None:
    """The parser the melp.digit diagnostics share (as melp.cli's commands)."""
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and err.count("\n") == 1 and "error:" in err, err


@pytest.mark.slow
def test_a_single_step_row_is_the_evaluations_trial(capsys) -> None:
    """The shipped policy over a 5 cm single step (``melp.eval`` climbs 4 cm): it
    passes the riser, then falls when the evaluation's trial does."""
    assert main(["--terrain", "single_step", "--step-height", "0.05", "--seeds", "0",
                 "--seconds", "10"]) == 0  # fmt: skip
    out = capsys.readouterr().out
    assert out.startswith("single_step of 0.050 m, one riser at x = 0.5 m"), out
    row = next(line.split("|") for line in out.splitlines() if line.startswith("| 0.10 |"))
    world = {"terrain": "single_step", "step_height": 0.05}
    record = run_trials(resolve_controller("trained"),
                        [Trial.make((0.1, 0.0, 0.0), world, "constant", 0)], 10.0,
                        progress=None)[0]  # fmt: skip
    assert record.fell and float(row[3]) == round(record.duration, 2)
    assert int(row[4]) == 1, out  # over the riser before the fall


@pytest.mark.slow
def test_a_row_is_the_evaluations_step_trial(capsys) -> None:
    """The shipped policy on 3 cm steps (``melp.eval`` climbs 2 cm): each row
    survives as long as the evaluation's trial of that seed."""
    assert main(["--step-height", "0.03", "--seeds", "0,1", "--seconds", "10"]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    rows = [line.split("|") for line in out if line.startswith("| 0.10 |")]
    assert [row[2].strip() for row in rows] == ["0", "1"]
    trials = [Trial.make((0.1, 0.0, 0.0), {"terrain": "steps", "step_height": 0.03}, "constant", s)
              for s in (0, 1)]  # fmt: skip
    records = run_trials(resolve_controller("trained"), trials, 10.0, progress=None)
    assert [float(row[3]) for row in rows] == [round(r.duration, 2) for r in records]
    assert all(r.fell for r in records)
    assert all(int(row[5]) > 0 and int(row[4]) >= 2 for row in rows), out  # it meets risers
