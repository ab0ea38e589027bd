"""Tests of the phase machine against MuJoCo's own contacts (melp.digit.contacts):
the warm-start policy hopping at 0–0.3 m/s, with the controller's phase logged
beside the soles' contact flags, and the measuring functions themselves.

Figures of the shipped warm start over 15 s at 0, 0.1, 0.2, 0.3 m/s
(``python -m melp.digit.contacts``; ``--paper`` for the paper's detection):
false touchdowns 0, 0, 0, 0 (paper: 0, 0, 1, 1); agreement 0.976, 0.987, 0.982,
0.986 (paper: 0.964, 0.971, 0.962, 0.954); median delay 3, 3, 3, 3 ms (paper:
8, 6, 6, 6 ms); survival 15, 15, 6.8, 5.3 s (paper: 15, 15, 12.4, 5.9 s). The
feet still skip off the ground inside a stance (3.7 % of the stance steps at
0 m/s are airborne): a rebound after the landing and a skip late in the
stance, which the phase keeps inside that stance. The bounds below sit a little
outside the measured figures. The controller's phase is the ``airborne`` log
(the feet off the ground once the soles rise after a liftoff); the baselines'
(``--controller raibert``, ``slip``): agreement 0.972–0.982 and 0.977–0.985,
no false touchdown, median delay 3–4 ms.
"""

from __future__ import annotations

import gymnasium
import mujoco
import numpy as np
import pytest

from checks import STAGE_8_SHIPPED
from melp.digit import FOOT_BODIES, load_model, standing_state
from melp.digit.contacts import (
    FootContacts,
    SoleForces,
    longest_airborne_compression,
    phase_agreement,
)
from melp.digit.controller import DEFAULT_CONFIG, PAPER_PHASE_DETECTION
from melp.eval.controllers import resolve_controller
from melp.hopping import HopOptions, HopWorld
from melp.policy import DIGIT_WARM_START, SparseLinearPolicy
from melp.rollout import BatchRollout

DT = DEFAULT_CONFIG["control_dt"]  # s
SECONDS = 15.0


def warm_start_episodes(commands, seconds=SECONDS, controller=None):
    """The warm start, with its controller options under ``controller``, at each
    heading velocity: per command, the phase log, the contact log (both cut at
    the episode's end) and the episode length (s)."""
    warm_start = resolve_controller("initial")
    n = len(commands)
    options = warm_start.world_options({"max_seconds": seconds, "controller": controller or {}})
    result = BatchRollout(nsim=n, **options).run(
        **warm_start.run_arguments(n), commands=[(v, 0.0, 0.0) for v in commands], log=True
    )
    logs = result.logs
    return [
        (logs["airborne"][:length, b], logs["foot_contact"][:length, b], length * DT)
        for b, length in enumerate(result.lengths)
    ]


@pytest.fixture(scope="module")
def at_0_2():
    return warm_start_episodes([0.2])[0]


def test_no_touchdown_in_mid_air_at_0_2_mps(at_0_2) -> None:
    flight, touching, seconds = at_0_2
    result = phase_agreement(flight, touching, DT)
    assert result.touchdowns >= 5, (result, seconds)
    assert result.false_touchdowns == 0, result
    assert result.agreement >= 0.97, result
    assert result.median_delay_s <= 0.005, result


def test_the_papers_spring_only_detection_touches_down_in_mid_air_at_0_2_mps() -> None:
    flight, touching, _ = warm_start_episodes([0.2], controller=PAPER_PHASE_DETECTION)[0]
    result = phase_agreement(flight, touching, DT)
    assert result.false_touchdowns >= 1, result
    assert result.median_delay_s > 0.005, result


SLOW_COMMANDS = (0.0, 0.1, 0.3)
AGREEMENT_COMMANDS = (0.0, 0.1, 0.2, 0.3)


@pytest.mark.slow
@pytest.mark.parametrize("law", ["raibert", "slip"])
def test_the_baselines_phase_agrees_with_the_contacts_at_every_command(law: str) -> None:
    """The issue's targets, 15 s at 0–0.3 m/s: no touchdown in mid-air, one
    within 5 ms of the first contact, 97 % of the steps in the physical phase
    (measured: Raibert 0.972–0.982, SLIP tracking 0.977–0.985)."""
    n = len(AGREEMENT_COMMANDS)
    rollout = BatchRollout(nsim=n, law=law, max_seconds=SECONDS)
    result = rollout.run(commands=[(v, 0.0, 0.0) for v in AGREEMENT_COMMANDS], log=True)
    assert not result.terminated.any(), result.lengths
    for b, command in enumerate(AGREEMENT_COMMANDS):
        airborne, touching = result.logs["airborne"][:, b], result.logs["foot_contact"][:, b]
        measured = phase_agreement(airborne, touching, DT)
        assert measured.false_touchdowns == 0, (command, measured)
        assert measured.median_delay_s <= 0.005, (command, measured)
        assert measured.agreement >= 0.97, (command, measured)
        law_phase = phase_agreement(result.logs["flight"][:, b], touching, DT)
        assert law_phase.agreement < measured.agreement, (command, law_phase, measured)


def test_the_airborne_estimate_changes_no_motion_and_follows_the_liftoff() -> None:
    """``airborne`` is the law's flight less its first steps (the soles still
    on the ground); with ``airborne_time = 0`` (the paper's) it is the law's
    flight exactly, and the run is the same bit for bit either way."""
    runs = {}
    for name, options in (("default", {}), ("paper", {"airborne_time": 0.0})):
        rollout = BatchRollout(nsim=1, law="raibert", max_seconds=2.0, controller=options)
        runs[name] = rollout.run(commands=[(0.1, 0.0, 0.0)], log=True).logs
    default, paper = runs["default"], runs["paper"]
    assert np.array_equal(default["qpos"], paper["qpos"])
    assert np.array_equal(default["flight"], paper["flight"])
    assert np.array_equal(paper["airborne"], paper["flight"])
    flight, airborne = default["flight"][:, 0], default["airborne"][:, 0]
    assert not np.any(airborne & ~flight)
    late = int(np.sum(flight & ~airborne))
    assert 0 < late <= 20 * np.sum(np.diff(flight.astype(int)) == 1) + 20, late


@pytest.mark.parametrize("options", [{"airborne_time": -0.01}, {"airborne_time": 2.0},
                                     {"airborne_sole_speed": float("nan")}])  # fmt: skip
def test_bad_airborne_options_are_refused_by_name(options) -> None:
    from melp.digit.controller import controller_config

    with pytest.raises(ValueError, match=next(iter(options))):
        controller_config(options)


@pytest.fixture(scope="module")
def slow_episodes():
    """The warm start at SLOW_COMMANDS, one batched rollout, by command."""
    return dict(zip(SLOW_COMMANDS, warm_start_episodes(SLOW_COMMANDS), strict=True))


@pytest.mark.slow
@pytest.mark.parametrize("command", SLOW_COMMANDS)
def test_no_touchdown_in_mid_air_and_a_prompt_one_at_every_command(slow_episodes, command) -> None:
    flight, touching, seconds = slow_episodes[command]
    result = phase_agreement(flight, touching, DT)
    assert result.false_touchdowns == 0, result
    assert result.median_delay_s <= 0.005, result
    if command <= 0.1:  # the warm start hops on at 0 and 0.1 m/s (and falls at 0.3)
        assert seconds == pytest.approx(SECONDS), seconds
    assert result.agreement >= 0.97, result


@pytest.mark.slow
def test_a_skip_late_in_a_stance_does_not_start_a_new_hop(slow_episodes) -> None:
    # At 0 m/s each stance has a skip: the feet leave the ground for ~25 ms
    # while the base is still below its touchdown height, and land again.
    # Every touchdown must come after a real flight (>= 0.1 s without contact).
    flight, touching, _ = slow_episodes[0.0]
    contact = touching.any(axis=1)
    touchdowns = np.flatnonzero(flight[:-1] & ~flight[1:]) + 1
    airborne = np.r_[False, ~contact, False].astype(np.int8)
    starts, ends = np.flatnonzero(np.diff(airborne) == 1), np.flatnonzero(np.diff(airborne) == -1)
    skips = np.sum((ends - starts) * DT < 0.05)
    assert skips >= 10, "the warm start no longer skips: this test proves nothing"
    for k in touchdowns:
        before = ends <= k
        spell = (ends[before][-1] - starts[before][-1]) * DT
        assert spell >= 0.1, f"touchdown at {k * DT:.3f} s after {spell * 1e3:.0f} ms in the air"


# --- the controller's view of the feet --------------------------------------------


def _in_flight_5_cm_up(config: dict):
    """A controller of ``config`` just lifted off and in flight 5 cm above the
    ground, falling, its left spring compressed by 20 mrad: the controller,
    that state (qpos, qvel)."""
    world = HopWorld(HopOptions())
    model = world.model
    shins = [model.jnt_qposadr[model.joint(f"{side}-shin").id] for side in ("left", "right")]
    controller = HopWorld(HopOptions(controller=config)).controller(nsim=1)
    qpos, qvel = world.initial_qpos.copy(), world.initial_qvel.copy()
    qpos[shins] = 0.0
    world.reset_controller(controller, [0], qpos[None], qvel[None],
                           [world.schedule((0.0, 0.0, 0.0))], [0])  # fmt: skip
    qvel[2] = 0.5  # rising: liftoff once the stance is old enough
    for k in range(1, 100):
        qpos[2] = world.initial_qpos[2] + 0.5 * k * DT  # ends 5 cm up
        controller.observe(qpos[None], qvel[None])
    qvel[2] = -0.5
    qpos[shins[0]] = -0.02
    return controller, qpos, qvel


def test_a_compressed_spring_with_the_soles_high_above_the_ground_is_no_landing() -> None:
    outcomes = {}
    for name, config in (("default", {}), ("paper", PAPER_PHASE_DETECTION)):
        controller, qpos, qvel = _in_flight_5_cm_up(config)
        report = controller.observe(qpos[None], qvel[None])
        outcomes[name] = bool(report["flight"][0]), int(report["touchdowns"][0])
    assert outcomes == {"default": (True, 0), "paper": (False, 1)}, outcomes


def test_a_spring_that_stays_compressed_high_above_the_ground_lands_on_a_step_up() -> None:
    controller, qpos, qvel = _in_flight_5_cm_up({})
    steps = round(DEFAULT_CONFIG["sustained_time"] / DT)
    flight = [bool(controller.observe(qpos[None], qvel[None])["flight"][0])
              for _ in range(steps + 1)]  # fmt: skip
    assert flight == [True] * (steps - 1) + [False, False]
    never, qpos, qvel = _in_flight_5_cm_up({"sustained_time": 10.0})
    assert all(never.observe(qpos[None], qvel[None])["flight"][0] for _ in range(2 * steps))


def test_sole_corners_are_the_bottom_corners_of_the_foot_box() -> None:
    from melp.digit.model import sole_corners

    model = load_model()
    data = mujoco.MjData(model)
    data.qpos[:], _ = standing_state(model)
    mujoco.mj_kinematics(model, data)
    for side in ("left", "right"):
        body = model.body(FOOT_BODIES[side]).id
        corners = data.xpos[body] + sole_corners(side) @ data.xmat[body].reshape(3, 3).T
        geom = int(np.flatnonzero(model.geom_bodyid == body)[0])
        signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
        rotation = data.geom_xmat[geom].reshape(3, 3)
        box = data.geom_xpos[geom] + (signs * model.geom_size[geom]) @ rotation.T
        distances = np.linalg.norm(corners[:, None] - box[None], axis=2).min(axis=1)
        np.testing.assert_allclose(distances, 0.0, atol=1e-12, err_msg=side)
        assert corners[:, 2].min() == pytest.approx(0.0, abs=2e-3), side  # standing on z = 0
    with pytest.raises(ValueError, match="side must be one of"):
        sole_corners("middle")


# --- the measuring instrument -------------------------------------------------------


def test_foot_contacts_see_soles_on_the_ground_and_none_in_the_air() -> None:
    model = load_model()
    feet = FootContacts(model)
    data = mujoco.MjData(model)
    qpos, _ = standing_state(model)
    qpos[2] -= 0.002  # the soles pressed 2 mm into the floor (standing, they graze it)
    data.qpos[:] = qpos
    np.testing.assert_array_equal(feet.flags(qpos), [True, True])
    raised = qpos.copy()
    raised[2] += 0.05
    np.testing.assert_array_equal(feet.flags(raised), [False, False])
    both = feet.flags(np.stack([qpos, raised]))
    np.testing.assert_array_equal(both, [[True, True], [False, False]])
    assert data.ncon == 0 and np.array_equal(data.qpos, qpos), "the caller's data was written"
    with pytest.raises(ValueError, match="qpos must have shape"):
        feet.flags(qpos[:-1])
    with pytest.raises(ValueError, match="qpos must be finite"):
        feet.flags(np.full(model.nq, np.nan))


def test_foot_contacts_are_mujocos_contacts_of_the_state_in_env_and_batch() -> None:
    # mj_forward on a copy of the state lists MuJoCo's contacts; the single
    # environment and a batch of one log the same flags for the same seed.
    env = gymnasium.make("melp/DigitHop-v0", max_seconds=1.0)
    model, data = env.unwrapped.model, env.unwrapped.data
    feet, scratch = FootContacts(model), mujoco.MjData(model)
    foot_bodies = [model.body(FOOT_BODIES[side]).id for side in ("left", "right")]
    policy = SparseLinearPolicy.load(DIGIT_WARM_START)
    observation, _ = env.reset(seed=0)
    logged = []
    while True:
        observation, _, terminated, truncated, _ = env.step(policy.act(observation))
        flags = feet.flags(data.qpos)
        scratch.qpos[:], scratch.qvel[:] = data.qpos, data.qvel
        mujoco.mj_forward(model, scratch)
        bodies = {(model.geom_bodyid[c.geom1], model.geom_bodyid[c.geom2])
                  for c in scratch.contact[: scratch.ncon]}  # fmt: skip
        expected = [(0, b) in bodies or (b, 0) in bodies for b in foot_bodies]
        np.testing.assert_array_equal(flags, expected, err_msg=f"step {len(logged)}")
        logged.append(flags)
        if terminated or truncated:
            break
    env.close()
    logged = np.array(logged)
    assert logged.all(axis=1).any() and not logged.any(axis=1).all(), "no flight in 1 s"
    _, batch_flags, _ = warm_start_episodes([0.0], seconds=1.0)[0]
    np.testing.assert_array_equal(batch_flags, logged)


def test_sole_forces_are_zero_in_the_air_and_carry_the_weight_over_hops() -> None:
    model = load_model()
    feet, data = FootContacts(model), mujoco.MjData(model)
    qpos, _ = standing_state(model)
    data.qpos[:] = qpos
    data.qpos[2] += 0.05  # the soles 5 cm above the floor
    mujoco.mj_forward(model, data)
    np.testing.assert_array_equal(feet.normal_forces(data), [0.0, 0.0])
    data.qpos[2] -= 0.052  # pressed 2 mm into the floor
    mujoco.mj_forward(model, data)
    before = [data.qpos.copy(), data.qacc.copy(), data.efc_force.copy()]
    assert np.all(feet.normal_forces(data) > 0.0)
    after = [data.qpos, data.qacc, data.efc_force]
    for field_before, field_after in zip(before, after, strict=True):
        np.testing.assert_array_equal(field_after, field_before, "normal_forces wrote the data")
    for bad in (None, qpos, mujoco.MjData(mujoco.MjModel.from_xml_string("<mujoco/>"))):
        with pytest.raises(ValueError, match="data must be an MjData of this model"):
            feet.normal_forces(bad)
    # Over 3 s of Raibert hopping in place the soles' mean force is the weight plus
    # the base's change of vertical momentum over the time (impulse = that change).
    rollout = BatchRollout(nsim=1, max_seconds=3.0, law="raibert")
    forces = SoleForces(rollout)
    result = rollout.run(commands=[(0.0, 0.0, 0.0)], on_step=forces, log=True)
    world = rollout.world.model
    mass, seconds = mujoco.mj_getTotalmass(world), 3.0
    weight = mass * -world.opt.gravity[2]
    log = forces.log()
    assert log.shape == result.logs["foot_contact"].shape
    assert np.all(log[~result.logs["foot_contact"]] == 0.0), "force without a contact"
    impulse = mass * result.logs["qvel"][-1, 0, 2] / seconds
    assert log.sum(axis=2).mean() == pytest.approx(weight + impulse, rel=0.03)


def _synthetic(pattern: str) -> np.ndarray:
    return np.array([c == "1" for c in pattern])


def test_a_controller_in_step_with_the_contacts_agrees_fully() -> None:
    touching = _synthetic("1" * 30 + "0" * 40 + "1" * 30 + "0" * 40 + "1" * 10)
    result = phase_agreement(~touching, touching, DT)
    assert result.agreement == 1.0 and result.false_touchdowns == 0
    assert result.touchdowns == 2 and np.array_equal(result.delays_s, [0.0, 0.0])
    assert result.stance_airborne == 0.0 and result.flight_touching == 0.0


def test_the_longest_airborne_compression_counts_only_steps_in_the_air() -> None:
    touching = _synthetic("1" * 10 + "0" * 20 + "1" * 10)
    compression = np.zeros((40, 2))
    compression[5:18, 0] = 0.02  # 8 steps in the air, from a stance
    compression[20:26, 1] = 0.02  # 6 steps in the air
    compression[26:29, 1] = 0.005  # below the threshold
    compression[32:40, 1] = 0.05  # on the ground
    assert longest_airborne_compression(compression, touching, 0.01) == 8
    assert longest_airborne_compression(compression, np.stack([touching] * 2, axis=1), 0.01) == 8
    assert longest_airborne_compression(compression, touching, 0.004) == 9
    assert longest_airborne_compression(np.zeros((40, 2)), touching, 0.01) == 0


def test_late_and_mid_air_touchdowns_are_measured_as_such() -> None:
    # Contact: stance, flight, landing at 70, flight, landing at 140.
    touching = _synthetic("1" * 30 + "0" * 40 + "1" * 30 + "0" * 40 + "1" * 30)
    # The controller: touchdown at 73 (3 steps late), at 120 (in mid-air),
    # liftoff at 140, touchdown at 150 (10 steps late).
    flight = _synthetic("0" * 30 + "1" * 43 + "0" * 27 + "1" * 20 + "0" * 20 + "1" * 10 + "0" * 20)
    result = phase_agreement(flight, touching, DT)
    assert result.touchdowns == 3
    assert result.false_touchdowns == 1, "the touchdown 20 steps into the second flight"
    np.testing.assert_allclose(result.delays_s, [3 * DT, 10 * DT])
    assert result.median_delay_s == pytest.approx(6.5 * DT)
    assert result.agreement == pytest.approx(np.mean(flight == ~touching))
    assert result.agreement == pytest.approx(1 - (3 + 20 + 10) / 170)
    assert result.stance_airborne == pytest.approx(20 / np.sum(~flight))
    assert result.flight_touching == pytest.approx((3 + 10) / np.sum(flight))


def test_a_flicker_of_the_contact_does_not_restart_the_delay_clock() -> None:
    touching = _synthetic("1" * 30 + "0" * 40 + "11011" + "1" * 25)
    flight = _synthetic("0" * 30 + "1" * 45 + "0" * 25)
    result = phase_agreement(flight, touching, DT)
    np.testing.assert_allclose(result.delays_s, [5 * DT])


@pytest.mark.parametrize(
    ("flight", "touching", "dt", "match"),
    [
        (np.zeros(5), np.zeros(5, bool), DT, "flight must be a"),
        (np.zeros(5, bool), np.zeros(4, bool), DT, "touching must be a bool array"),
        (np.zeros(5, bool), np.zeros((5, 3), bool), DT, "touching must be a bool array"),
        (np.zeros(5, bool), np.zeros(5, bool), 0.0, "dt must be a positive number"),
        (np.zeros(5, bool), np.zeros(5, bool), float("nan"), "dt must be a positive number"),
        (np.zeros(0, bool), np.zeros(0, bool), DT, "the logs are empty"),
    ],
)
def test_bad_logs_are_value_errors(flight, touching, dt, match) -> None:
    with pytest.raises(ValueError, match=match):
        phase_agreement(flight, touching, dt)


@pytest.mark.parametrize(
    "argv",
    [
        ["--commands", "0,fast"],
        ["--commands", "nan"],
        ["--seconds", "-1"],
        ["--controller", "lava"],
        ["--controller", "missing.json"],
        ["--seconds", "301"],  # 4 commands: more simulated seconds than a diagnostic logs
    ],
)
def test_the_command_line_answers_bad_input_with_one_line_and_exit_code_2(argv, capsys) -> None:
    from melp.digit.contacts import main

    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: "), err


def test_the_command_line_measures_a_baseline(capsys) -> None:
    from melp.digit.contacts import main

    assert main(["--controller", "raibert", "--commands", "0,0.2", "--seconds", "1"]) == 0
    rows = capsys.readouterr().out.strip().splitlines()
    assert len(rows) == 4 and "flight touching" in rows[0] and "flight-touching force" in rows[0]
    assert [row.split("|")[1].strip() for row in rows[2:]] == ["0.00", "0.20"]
    assert "law-phase agreement" in rows[0]
    assert all(row.split("|")[10].strip() == "1.00" for row in rows[2:]), rows  # survived 1 s


def test_a_command_acceleration_changes_the_motion_but_not_the_reported_command() -> None:
    """``command_acceleration`` rate-limits the command the law follows (the Rust
    tests check the ramp itself); 0, the default, is the command as given."""
    logs = {}
    for rate in (None, 0.0, 0.1):
        options = {} if rate is None else {"command_acceleration": rate}
        rollout = BatchRollout(nsim=1, law="raibert", max_seconds=1.0, controller=options)
        logs[rate] = rollout.run(commands=[(0.2, 0.05, 0.1)], log=True).logs
    assert np.array_equal(logs[None]["qpos"], logs[0.0]["qpos"])
    assert not np.array_equal(logs[None]["qpos"], logs[0.1]["qpos"])
    np.testing.assert_array_equal(logs[0.1]["command"], logs[None]["command"])
    user_command = np.broadcast_to([0.2, 0.05, 0.1], (1000, 3))
    np.testing.assert_allclose(logs[0.1]["command"][:, 0], user_command, rtol=1e-6)


@pytest.mark.parametrize("rate", [-0.1, float("nan"), float("inf"), 1e4])
def test_bad_command_accelerations_are_refused_by_name(rate) -> None:
    from melp.digit.controller import controller_config

    with pytest.raises(ValueError, match="command_acceleration"):
        controller_config({"command_acceleration": rate})


def test_observation_speed_gains_scale_what_the_policy_sees_with_the_commanded_speed() -> None:
    """``observation_speed_gains`` multiplies each observation by ``max(0, 1 + g |v|)``,
    ``v`` the commanded heading velocity (the Rust tests check in place and the clamp).
    Raibert's law acts without the policy, so the motion stays the same bit for bit and
    the observations differ by the factors alone."""
    from melp._core import OBSERVATION_NAMES

    gains = np.zeros(len(OBSERVATION_NAMES))
    gains[OBSERVATION_NAMES.index("roll_rate")] = 2.0
    gains[OBSERVATION_NAMES.index("yaw_error")] = -0.5
    logs = {}
    for name, options in (("plain", {}), ("scheduled", {"observation_speed_gains": list(gains)})):
        rollout = BatchRollout(nsim=1, law="raibert", max_seconds=1.0, controller=options)
        logs[name] = rollout.run(commands=[(0.3, 0.0, 0.1)], log=True).logs
    assert np.array_equal(logs["plain"]["qpos"], logs["scheduled"]["qpos"])
    plain, scheduled = logs["plain"]["observation"], logs["scheduled"]["observation"]
    assert np.abs(plain[..., OBSERVATION_NAMES.index("roll_rate")]).max() > 0.01
    np.testing.assert_allclose(scheduled, plain * (1.0 + 0.3 * gains), rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize(
    ("gains", "needle"),
    [([0.0] * 13, "sequence of 14"), ([0.0, 11.0] + [0.0] * 12, "the gain on pitch must be"),
     ([float("nan")] * 14, "the gain on roll must be"), (1.0, "must be a sequence")],
    ids=["13 entries", "too large", "nan", "a number"],
)  # fmt: skip
def test_bad_observation_speed_gains_are_refused_by_name(gains, needle) -> None:
    from melp.digit.controller import controller_config

    with pytest.raises(ValueError, match=f"observation_speed_gains.*{needle}"):
        controller_config({"observation_speed_gains": gains})


@pytest.mark.parametrize(
    "options",
    [{"velocity_trim_gain": -0.1}, {"velocity_trim_gain": 2.0},
     {"velocity_trim_gain": float("nan")}, {"velocity_trim_limits": [0.05, 0.1]},
     {"velocity_trim_limits": [-0.1, -0.05]}, {"velocity_trim_limits": [-0.5, 0.1]},
     {"velocity_trim_limits": [-0.1, float("inf")]}, {"velocity_trim_limits": [-0.1]}],
    ids=["negative gain", "gain > 1", "nan gain", "lowest > 0", "highest < 0", "too low",
         "infinite", "one bound"],
)  # fmt: skip
def test_bad_velocity_trims_are_refused_by_name(options) -> None:
    from melp.digit.controller import controller_config

    with pytest.raises(ValueError, match=next(iter(options))):
        controller_config(options)


def test_a_flight_foot_lift_raises_the_soles_in_flight() -> None:
    """``flight_foot_lift`` raises the flight's sole target mid-flight (the Rust
    tests check its profile): the shipped policy's soles, in MuJoCo, clear the
    ground higher in each hop in place; 0, the default, is the paper's flight."""
    from melp.eval.metrics import EvalConfig, hops
    from melp.eval.trials import Trial, run_trials

    config = EvalConfig(seconds=5.0, window=3.0)
    clearance = {}
    for lift in (0.0, 0.05):
        (record,) = run_trials(resolve_controller("trained"), [Trial.make()], seconds=5.0,
                               base_options={"controller": {"flight_foot_lift": lift}},
                               progress=None)  # fmt: skip
        assert not record.fell
        clearance[lift] = float(np.median(hops(record, config).clearance))
    assert clearance[0.05] > clearance[0.0] + 0.01, clearance


def test_stiffer_flight_hip_roll_gains_narrow_the_torso_roll() -> None:
    """The flight hip-roll PD of the policy shipped until stage 9 (``leg_kp``,
    ``leg_kd``: 1500 N m/rad and 20 N m s/rad, in its file's controller options, with
    its knee's at 450 and 10; the shipped policy has the same) keeps its torso's roll
    within the paper's +-1 deg, in MuJoCo, where the controller's default gains
    (300 and 8 on every leg joint) let it roll past 1 deg (measured: 0.74 and
    0.52 deg against 1.04 and 1.07 deg, 5 s at 0 and 0.2 m/s, after the first second;
    before the sideways push's stance roll weights: 0.24 and 0.53 against 1.19 and 1.91;
    the shipped policy, stage 9's: 0.56 and 0.37 against 0.78 and 1.04)."""
    from melp.eval.trials import Trial, run_trials

    controller = resolve_controller(str(STAGE_8_SHIPPED))
    for policy in (controller.policy, resolve_controller("trained").policy):
        assert policy.controller_options["leg_kp"] == [1500.0, 300.0, 450.0]
    default = {"leg_kp": DEFAULT_CONFIG["leg_kp"], "leg_kd": DEFAULT_CONFIG["leg_kd"]}
    peaks = {}
    for name, options in (("own", None), ("default", {"controller": default})):
        records = run_trials(controller, [Trial.make((v, 0.0, 0.0)) for v in (0.0, 0.2)],
                             seconds=5.0, base_options=options, progress=None)  # fmt: skip
        assert not any(r.fell for r in records), name
        peaks[name] = [np.degrees(np.abs(r.attitude[round(1.0 / r.dt) : r.steps, 0]).max())
                       for r in records]  # fmt: skip
    assert max(peaks["own"]) < 1.0 < min(peaks["default"]), peaks


@pytest.mark.parametrize("residual", ["late", "", "Ramped", 1.0, None])
def test_bad_flight_residuals_are_refused_by_name(residual) -> None:
    from melp.digit.controller import FLIGHT_RESIDUALS, controller_config

    assert FLIGHT_RESIDUALS == ("stepped", "ramped")
    assert controller_config({})["flight_residual"] == "stepped"  # eq. (10), the paper's
    with pytest.raises(ValueError, match="flight_residual"):
        controller_config({"flight_residual": residual})


@pytest.mark.parametrize("lift", [-0.01, float("nan"), float("inf"), 0.5])
def test_bad_flight_foot_lifts_are_refused_by_name(lift) -> None:
    from melp.digit.controller import controller_config

    with pytest.raises(ValueError, match="flight_foot_lift"):
        controller_config({"flight_foot_lift": lift})
