"""Tests of ``melp/DigitHop-v0`` (melp.envs.DigitHopEnv), of the left–right
symmetry of Digit's state and motors (melp.digit.symmetry) and of the phase
controller under that symmetry.

Episodes are short (``max_seconds`` 0.05–1 s). Phases are forced by writing the
state: the whole robot thrown upward (base velocity only) leaves the ground,
which the controller reports as a liftoff once the base is above its touchdown
height, and lands again ballistically, which deflects the shin springs: a
touchdown. The controller itself is also driven without physics, by feeding
``observe`` a state of our choosing.
"""

from __future__ import annotations

import math
import warnings

import gymnasium
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import melp  # noqa: F401  (registers melp/DigitHop-v0, selects OSMesa when headless)
from melp import _core
from melp._core import (
    ACTION_NAMES,
    ACTION_PARITY,
    OBSERVATION_NAMES,
    OBSERVATION_PARITY,
    BatchController,
)
from melp.digit import FLOOR_GEOM, load_model, mirror_ctrl, mirror_state, standing_state
from melp.digit.controller import DEFAULT_CONFIG, make_controller, robot_layout
from melp.digit.kinematics import ankle_transmission, leg_kinematics
from melp.digit.terrain import STEPS_END, TERRAINS
from melp.hopping import (
    RAMP_PERIOD,
    RAMP_SPAN,
    RAMP_STEP,
    SCHEDULES,
    TURN_ANGLE,
    TURN_TIME,
    YAW_AMPLITUDE,
    YAW_PERIOD,
    HopOptions,
    HopWorld,
)
from melp.play import ground_height
from melp.policy import DIGIT_WARM_START, SparseLinearPolicy
from melp.rollout import BatchRollout

ENV_ID = "melp/DigitHop-v0"
DT = DEFAULT_CONFIG["control_dt"]  # s
MIN_PHASE = DEFAULT_CONFIG["min_phase_time"]  # s
G = 9.806  # m/s², the model's gravity
LAUNCH_SPEED = 1.5  # m/s, upward, of the whole robot in the scripted hop
STIFFNESS_ONLY = np.eye(14)[13]  # action: zero torques, SLIP stiffness 1e4 N/m


def make(**options) -> gymnasium.Env:
    return gymnasium.make(ENV_ID, **{"max_seconds": 0.2, **options})


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return load_model()


@pytest.fixture(scope="module")
def env() -> gymnasium.Env:
    environment = make(max_seconds=1.0)
    yield environment
    environment.close()


def _floor_contacts(env: gymnasium.Env) -> int:
    m, d = env.unwrapped.model, env.unwrapped.data
    floor = m.geom(FLOOR_GEOM).id
    return sum(floor in (c.geom1, c.geom2) for c in d.contact[: d.ncon])


def _scripted_hop(env: gymnasium.Env, max_steps: int = 600):
    """Reset, throw the robot upward at LAUNCH_SPEED and step with zero torques
    until the first touchdown plus 20 steps. Yields ``(info_before, info_after,
    floor_contacts_after)`` per step."""
    _, info = env.reset(seed=0)
    env.unwrapped.data.qvel[2] = LAUNCH_SPEED
    landed_at = None
    for k in range(max_steps):
        _, _, terminated, truncated, after = env.step(STIFFNESS_ONLY)
        yield info, after, _floor_contacts(env)
        info = after
        if landed_at is None and after["touchdowns"] > 0:
            landed_at = k
        if terminated or truncated or (landed_at is not None and k >= landed_at + 20):
            return


def _perturbed_state(model: mujoco.MjModel, seed: int, raise_by: float = 0.0):
    """The standing state with random joint offsets (±0.02 rad), ball joints turned
    by 0.02 rad, the base rolled, pitched, yawed and shifted, random velocities;
    shin springs at rest (below the touchdown deflection)."""
    rng = np.random.default_rng(seed)
    qpos, qvel = standing_state(model)
    for j in range(1, model.njnt):
        a = model.jnt_qposadr[j]
        if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE:
            qpos[a] += rng.uniform(-0.02, 0.02)
        elif model.jnt_type[j] == mujoco.mjtJoint.mjJNT_BALL:
            turn, out = np.zeros(4), np.zeros(4)
            mujoco.mju_axisAngle2Quat(turn, rng.normal(size=3), 0.02)
            mujoco.mju_mulQuat(out, qpos[a : a + 4], turn)
            qpos[a : a + 4] = out
    for side in ("left", "right"):
        qpos[model.joint(f"{side}-shin").qposadr[0]] = 0.0
    mujoco.mju_euler2Quat(qpos[3:7], rng.uniform(-0.08, 0.08, 3), "xyz")
    qpos[:3] += (rng.uniform(-0.05, 0.05), rng.uniform(-0.05, 0.05), raise_by)
    qvel[:] = rng.normal(0.0, 0.2, model.nv)
    return qpos, qvel


# --- the gymnasium interface -------------------------------------------------


def test_passes_gymnasiums_env_checker() -> None:
    environment = make()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # unbounded Box and non-normalized actions
        check_env(environment.unwrapped, skip_render_check=True)
    environment.close()


def test_passes_gymnasiums_env_checker_with_rendering_headless() -> None:
    environment = make(render_mode="rgb_array", width=64, height=48).unwrapped
    # "human" needs a display: check the headless mode only
    environment.metadata = {**environment.metadata, "render_modes": ["rgb_array"]}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check_env(environment, skip_render_check=False)
    environment.close()


def test_spaces_names_and_live_mujoco_objects(env: gymnasium.Env) -> None:
    u = env.unwrapped
    assert env.observation_space.shape == (14,) and env.action_space.shape == (14,)
    assert u.observation_names == tuple(OBSERVATION_NAMES) and len(u.observation_names) == 14
    assert u.action_names == tuple(ACTION_NAMES) and len(u.action_names) == 14
    assert len(set(u.observation_names)) == 14 and len(set(u.action_names)) == 14
    assert isinstance(u.model, mujoco.MjModel) and isinstance(u.data, mujoco.MjData)
    observation, _ = env.reset(seed=0)
    assert observation.shape == (14,) and observation[13] == 1.0  # the bias
    qpos = u.data.qpos.copy()
    env.step(STIFFNESS_ONLY)
    assert u.data.time == pytest.approx(DT, abs=1e-12), u.data.time
    assert not np.array_equal(u.data.qpos, qpos)
    env.step(STIFFNESS_ONLY)
    assert u.data.time == pytest.approx(2 * DT, abs=1e-12), u.data.time


def test_info_reports_phase_touchdowns_velocity_divergence_and_reference(
    env: gymnasium.Env,
) -> None:
    _, info = env.reset(seed=0)
    for _ in range(3):
        assert info["phase"] in ("stance", "flight"), info["phase"]
        assert isinstance(info["touchdowns"], int) and info["touchdowns"] >= 0
        assert info["diverged"] is False
        assert info["base_velocity"].shape == (3,)
        np.testing.assert_allclose(info["base_velocity"], env.unwrapped.data.qvel[:3], atol=0)
        assert info["reference"].shape == (7,) and np.all(np.isfinite(info["reference"]))
        assert info["command"].shape == (3,)
        _, _, _, _, info = env.step(STIFFNESS_ONLY)
    assert info["time"] == pytest.approx(3 * DT)


# --- commands and schedules ----------------------------------------------------


def test_reset_command_shows_in_info_and_set_command_changes_it(env: gymnasium.Env) -> None:
    _, info = env.reset(seed=0, options={"command": (0.3, -0.1, 0.2)})
    np.testing.assert_array_equal(info["command"], (0.3, -0.1, 0.2))
    _, _, _, _, info = env.step(STIFFNESS_ONLY)
    np.testing.assert_array_equal(info["command"], (0.3, -0.1, 0.2))
    env.unwrapped.set_command(-0.2, 0.05, -0.4)
    _, _, _, _, info = env.step(STIFFNESS_ONLY)
    np.testing.assert_array_equal(info["command"], (-0.2, 0.05, -0.4))
    _, info = env.reset(seed=0)
    np.testing.assert_array_equal(info["command"], (0.0, 0.0, 0.0))


@pytest.mark.parametrize("schedule", SCHEDULES)
def test_every_schedule_is_accepted_and_starts_at_the_command(
    env: gymnasium.Env, schedule: str
) -> None:
    _, info = env.reset(seed=1, options={"command": (0.1, 0.0, 0.3), "schedule": schedule})
    np.testing.assert_allclose(info["command"], (0.1, 0.0, 0.3), atol=1e-12)
    for _ in range(5):
        observation, reward, _, _, info = env.step(STIFFNESS_ONLY)
        assert np.all(np.isfinite(observation)) and math.isfinite(reward), schedule


def test_schedules_follow_the_curriculum_over_fifteen_seconds(model: mujoco.MjModel) -> None:
    """The controller fed a standing robot (no physics) for 15 s: velocity_ramp
    adds 0.1 m/s every 5 s up to 0.2 m/s above the start; quasi_static_yaw moves
    the heading yaw continuously within ±0.5 rad of its start; quasi_static_turn
    turns it steadily by 90° over 20 s; constant holds."""
    v0, yaw0 = 0.1, 0.3
    controller = make_controller(model, nsim=len(SCHEDULES))
    qpos, qvel = standing_state(model)
    n = len(SCHEDULES)
    schedules = [HopWorld.schedule((v0, 0.0, yaw0), s, seed=5) for s in SCHEDULES]
    controller.reset(list(range(n)), np.tile(qpos, (n, 1)), np.tile(qvel, (n, 1)),
                     schedules, [{}] * n)  # fmt: skip
    steps = round(15.5 / DT)
    qpos_n, qvel_n = np.tile(qpos, (n, 1)), np.tile(qvel, (n, 1))
    times, commands = np.zeros(steps), np.zeros((steps, n, 3))
    for k in range(steps):
        report = controller.observe(qpos_n, qvel_n)
        assert not report["terminated"].any(), k
        times[k], commands[k] = report["time"][0], report["command"]
    by_name = dict(zip(SCHEDULES, np.moveaxis(commands, 1, 0), strict=True))
    away = np.abs(times / RAMP_PERIOD - np.round(times / RAMP_PERIOD)) > 0.01
    ramp = v0 + RAMP_STEP * np.minimum(np.floor(times / RAMP_PERIOD), RAMP_SPAN / RAMP_STEP)
    for name, command in by_name.items():
        ramps, turns = "velocity_ramp" in name, "yaw" in name
        expected_v = ramp if ramps else np.full(steps, v0)
        np.testing.assert_allclose(command[away, 0], expected_v[away], atol=1e-12, err_msg=name)
        assert np.all(command[:, 1] == 0.0), name
        yaw = command[:, 2]
        if name == "quasi_static_turn":
            expected = yaw0 + TURN_ANGLE * np.minimum(times / TURN_TIME, 1.0)
            np.testing.assert_allclose(yaw, expected, atol=1e-12, err_msg=name)
        elif turns:
            assert np.ptp(yaw) > 0.05, (name, np.ptp(yaw))
            assert np.all(np.abs(yaw - yaw0) <= YAW_AMPLITUDE + 1e-12), name
            assert np.max(np.abs(np.diff(yaw))) < 2 * YAW_AMPLITUDE * DT / YAW_PERIOD * 1.01, name
        else:
            assert np.all(yaw == yaw0), name
    at = {t: int(round(t / DT)) - 1 for t in (4.9, 5.1, 9.9, 10.1, 15.4)}
    ramped = by_name["velocity_ramp"][:, 0]
    assert [round(ramped[k], 12) for k in at.values()] == [0.1, 0.2, 0.2, 0.3, 0.3], ramped[
        list(at.values())
    ]


# --- left–right symmetry -----------------------------------------------------------


def _body_mirror(model: mujoco.MjModel) -> np.ndarray:
    """Index of each body's mirror twin (left <-> right, others themselves)."""
    twins = []
    for b in range(model.nbody):
        name = model.body(b).name
        for a, c in (("left-", "right-"), ("right-", "left-")):
            if name.startswith(a):
                name = c + name[len(a) :]
                break
        twins.append(model.body(name).id)
    return np.array(twins)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_mirror_state_is_the_mirror_image_of_every_body(model: mujoco.MjModel, seed) -> None:
    """Random configuration and velocities: in the mirrored state every body sits at
    the mirror image (y -> -y) of its twin, with the mirrored orientation S R S, and
    moves with the mirrored velocity (linear S v, angular -S w); mirroring twice
    gives the same bits."""
    rng = np.random.default_rng(seed)
    qpos, qvel = model.qpos0.copy(), rng.normal(0.0, 1.0, model.nv)
    for j in range(model.njnt):
        a = model.jnt_qposadr[j]
        kind = model.jnt_type[j]
        if kind == mujoco.mjtJoint.mjJNT_FREE:
            qpos[a : a + 3] = rng.uniform(-1.0, 1.0, 3)
            a += 3
        if kind == mujoco.mjtJoint.mjJNT_HINGE:
            qpos[a] = rng.uniform(-0.5, 0.5)
        else:  # a random orientation
            q = rng.normal(size=4)
            qpos[a : a + 4] = q / np.linalg.norm(q)
    mqpos, mqvel = mirror_state(model, qpos, qvel)
    original, mirrored = mujoco.MjData(model), mujoco.MjData(model)
    for d, (p, v) in ((original, (qpos, qvel)), (mirrored, (mqpos, mqvel))):
        d.qpos[:], d.qvel[:] = p, v
        mujoco.mj_forward(model, d)
    S = np.diag([1.0, -1.0, 1.0])
    twin = _body_mirror(model)
    np.testing.assert_allclose(mirrored.xpos[twin], original.xpos @ S, rtol=0, atol=1e-9)
    rotations = original.xmat.reshape(-1, 3, 3)
    np.testing.assert_allclose(mirrored.xmat.reshape(-1, 3, 3)[twin], S @ rotations @ S,
                               rtol=0, atol=1e-9)  # fmt: skip
    for b in range(1, model.nbody):
        v, mv = np.zeros(6), np.zeros(6)  # (angular, linear) of the body frame, world axes
        mujoco.mj_objectVelocity(model, original, mujoco.mjtObj.mjOBJ_XBODY, b, v, 0)
        mujoco.mj_objectVelocity(model, mirrored, mujoco.mjtObj.mjOBJ_XBODY, twin[b], mv, 0)
        np.testing.assert_allclose(mv, np.r_[-S @ v[:3], S @ v[3:]], rtol=0, atol=1e-9,
                                   err_msg=model.body(b).name)  # fmt: skip
    back_qpos, back_qvel = mirror_state(model, mqpos, mqvel)
    assert np.array_equal(back_qpos, qpos) and np.array_equal(back_qvel, qvel)


def test_mirror_ctrl_gives_the_mirrored_joint_forces(model: mujoco.MjModel) -> None:
    """Random controls: the mirrored state under the mirrored controls gets the
    mirrored actuator forces (generalized forces map like velocities). (The
    accelerations are mirrored only to ~1e-6 relative: Agility's base is not
    exactly symmetric, its centre of mass is 0.2 mm off the x-z plane.)"""
    rng = np.random.default_rng(4)
    qpos, qvel = _perturbed_state(model, seed=4, raise_by=1.0)
    ctrl = rng.uniform(-1.0, 1.0, model.nu) * model.actuator_ctrlrange[:, 1]
    mqpos, mqvel = mirror_state(model, qpos, qvel)
    mctrl = mirror_ctrl(model, ctrl)
    assert np.array_equal(mirror_ctrl(model, mctrl), ctrl)
    forces = []
    for p, v, u in ((qpos, qvel, ctrl), (mqpos, mqvel, mctrl)):
        d = mujoco.MjData(model)
        d.qpos[:], d.qvel[:], d.ctrl[:] = p, v, u
        mujoco.mj_forward(model, d)
        forces.append(d.qfrc_actuator.copy())
    assert np.max(np.abs(forces[0])) > 10.0
    expected = mirror_state(model, qpos, forces[0])[1]
    np.testing.assert_allclose(forces[1], expected, rtol=0, atol=1e-9)
    for a in range(model.nu):  # each motor drives its twin's joint, with opposite sign
        twin = model.actuator(mirror_ctrl(model, np.eye(model.nu)[a]).nonzero()[0][0])
        assert twin.name.split("-", 1)[1] == model.actuator(a).name.split("-", 1)[1]
        assert twin.name != model.actuator(a).name


def test_mirror_functions_reject_wrong_shapes(model: mujoco.MjModel) -> None:
    qpos, qvel = standing_state(model)
    with pytest.raises(ValueError, match="qpos"):
        mirror_state(model, qpos[:-1], qvel)
    with pytest.raises(ValueError, match="qvel"):
        mirror_state(model, qpos, qvel[:-1])
    with pytest.raises(ValueError, match="ctrl"):
        mirror_ctrl(model, np.zeros(model.nu + 1))
    batch = mirror_state(model, np.stack([qpos, qpos]), np.stack([qvel, qvel]))[0]
    np.testing.assert_array_equal(batch[1], mirror_state(model, qpos, qvel)[0])


def _parity_respecting_policy(seed: int) -> np.ndarray:
    """A random W that commutes with the mirror: W[i, j] = 0 where the action and
    the observation have opposite parities."""
    rng = np.random.default_rng(seed)
    allowed = np.outer(ACTION_PARITY, OBSERVATION_PARITY) > 0
    weights = rng.normal(0.0, 0.3, (14, 14)) * allowed
    weights[13, 13] = 1.0
    return weights


def _mirror_pair_run(controller: BatchController, model: mujoco.MjModel, seed: int):
    """Simulation 0 gets a perturbed state, simulation 1 its mirror image (and the
    mirrored command); both act with the same parity-respecting policy. The
    controller is fed (no physics) 10 steps of the perturbed state, then 60 steps
    of it raised by 3 cm and rising at 0.5 m/s: the base is above its touchdown
    height, so the controller lifts off once the stance is MIN_PHASE old.
    Returns per step: (phase flags, observations (2, 14), ctrl (2, nu))."""

    def with_mirror(qpos, qvel):
        mqpos, mqvel = mirror_state(model, qpos, qvel)
        return np.stack([qpos, mqpos]), np.stack([qvel, mqvel])

    standing = with_mirror(*_perturbed_state(model, seed))
    high, rising = _perturbed_state(model, seed, raise_by=0.03)
    rising[2] = 0.5
    airborne = with_mirror(high, rising)
    schedules = [HopWorld.schedule((0.2, 0.1, 0.05)), HopWorld.schedule((0.2, -0.1, -0.05))]
    weights = np.stack([_parity_respecting_policy(seed)] * 2)
    report = controller.reset([0, 1], *standing, schedules, [{}, {}])
    steps = [(report["flight"].copy(), report["observation"], controller.act_policy(weights))]
    for k in range(70):
        report = controller.observe(*(standing if k < 10 else airborne))
        steps.append((report["flight"].copy(), report["observation"],
                      controller.act_policy(weights)))  # fmt: skip
    return steps


def _check_mirrored(model, steps, motors) -> None:
    parity = np.asarray(OBSERVATION_PARITY)
    phases = set()
    for k, (flight, observation, ctrl) in enumerate(steps):
        assert flight[0] == flight[1], k
        phases.add("flight" if flight[0] else "stance")
        np.testing.assert_allclose(observation[1], parity * observation[0], rtol=0, atol=1e-9,
                                   err_msg=f"step {k}, observation")  # fmt: skip
        expected = mirror_ctrl(model, ctrl[0])[motors]
        np.testing.assert_allclose(ctrl[1][motors], expected, rtol=0, atol=1e-9,
                                   err_msg=f"step {k}, flight={flight[0]}, ctrl")  # fmt: skip
    assert phases == {"stance", "flight"}, phases


def _leg_and_arm_motors(model: mujoco.MjModel) -> tuple[list[int], list[int]]:
    layout = robot_layout(model)
    return [m for leg in layout["legs"] for m in leg["motors"]], list(layout["arm_motors"])


@pytest.mark.parametrize("seed", [0, 1])
def test_mirrored_state_gives_mirrored_observation_and_leg_commands(
    model: mujoco.MjModel, seed: int
) -> None:
    legs, _ = _leg_and_arm_motors(model)
    steps = _mirror_pair_run(make_controller(model, nsim=2), model, seed)
    _check_mirrored(model, steps, legs)


def test_mirrored_state_gives_mirrored_arm_commands(model: mujoco.MjModel) -> None:
    _, arms = _leg_and_arm_motors(model)
    steps = _mirror_pair_run(make_controller(model, nsim=2), model, seed=0)
    _check_mirrored(model, steps, arms)


# --- phases ------------------------------------------------------------------------


def test_scripted_hop_lifts_off_flies_and_touches_down_at_physical_times(
    env: gymnasium.Env,
) -> None:
    """The standing robot thrown upward at 1.5 m/s: stance at reset (no touchdown
    counted yet), liftoff as soon as the stance is MIN_PHASE old (the base is
    already above its touchdown height and rising, the feet off the ground),
    touchdown (counted) within 20 ms after the feet hit the ground, about one
    ballistic flight time 2 v / g = 0.31 s after the throw."""
    history = list(_scripted_hop(env))
    first_before = history[0][0]
    assert first_before["phase"] == "stance" and first_before["touchdowns"] == 0
    phases = [after["phase"] for _, after, _ in history]
    changes = [k for k in range(1, len(phases)) if phases[k] != phases[k - 1]]
    assert [phases[0]] + [phases[k] for k in changes] == ["stance", "flight", "stance"], changes
    liftoff, landing = changes
    t_liftoff, t_landing = history[liftoff][1]["time"], history[landing][1]["time"]
    assert MIN_PHASE - 1e-9 <= t_liftoff <= MIN_PHASE + 2 * DT, t_liftoff
    assert history[liftoff][2] == 0, "feet still on the ground at liftoff"
    assert all(after["touchdowns"] == 0 for _, after, _ in history[:landing])
    assert all(after["touchdowns"] == 1 for _, after, _ in history[landing:])
    first_contact = next(k for k in range(liftoff, len(history)) if history[k][2] > 0)
    assert first_contact <= landing <= first_contact + round(0.02 / DT), (first_contact, landing)
    ballistic = 2.0 * LAUNCH_SPEED / G
    assert abs(t_landing - ballistic) < 0.05, (t_landing, ballistic)
    assert history[landing][1]["reference"][0] == pytest.approx(0.0, abs=DT), "re-planned"


def test_shin_springs_mark_touchdown_only_when_they_compress(model: mujoco.MjModel) -> None:
    # After liftoff a shin spring swings past its rest angle the other way:
    # that extension must not count as a landing; a compression must.
    world = HopWorld(HopOptions())
    controller = world.controller(nsim=1)
    qpos, qvel = world.initial_qpos.copy(), world.initial_qvel.copy()
    shin = model.jnt_qposadr[model.joint("left-shin").id]  # left: compression < 0
    qpos[[shin, model.jnt_qposadr[model.joint("right-shin").id]]] = 0.0
    world.reset_controller(controller, [0], qpos[None], qvel[None],
                           [world.schedule((0.0, 0.0, 0.0))], [0])  # fmt: skip
    qvel[2] = 0.5  # the whole robot rising: liftoff once the stance is old enough
    phases = []
    for k in range(1, 100):
        qpos[2] = world.initial_qpos[2] + 0.5 * k * DT
        phases.append(bool(controller.observe(qpos[None], qvel[None])["flight"][0]))
    assert phases[-1], "no liftoff while rising with unloaded springs"
    qpos[2], qvel[2] = world.initial_qpos[2], -0.5  # back down, soles on the ground
    qpos[shin] = 2 * DEFAULT_CONFIG["touchdown_deflection"]  # extension swing
    report = controller.observe(qpos[None], qvel[None])
    assert report["flight"][0] and report["touchdowns"][0] == 0, "extension taken for a landing"
    qpos[shin] = -2 * DEFAULT_CONFIG["touchdown_deflection"]  # compression
    report = controller.observe(qpos[None], qvel[None])
    assert not report["flight"][0] and report["touchdowns"][0] == 1, "compression not a landing"


def test_liftoff_waits_for_the_springs_to_unload(model: mujoco.MjModel) -> None:
    world = HopWorld(HopOptions())
    controller = world.controller(nsim=1)
    qpos, qvel = world.initial_qpos.copy(), world.initial_qvel.copy()  # springs loaded
    world.reset_controller(controller, [0], qpos[None], qvel[None],
                           [world.schedule((0.0, 0.0, 0.0))], [0])  # fmt: skip
    qvel[2] = 0.5
    for k in range(1, 100):
        qpos[2] = world.initial_qpos[2] + 0.5 * k * DT
        report = controller.observe(qpos[None], qvel[None])
        assert not report["flight"][0], f"liftoff with loaded springs at step {k}"


def test_the_shipped_warm_start_policy_keeps_hopping_on_flat_ground() -> None:
    # A physical regression test of the whole controller: observation, SLIP
    # re-planning, stance torques, flight IK and PD, touchdown and liftoff.
    policy = SparseLinearPolicy.load(DIGIT_WARM_START)
    env = make(max_seconds=4.0)
    obs, info = env.reset(seed=0, options={"command": (0.0, 0.0, 0.0)})
    airborne, flights = False, 0  # flights: both feet off the ground, then landed
    while True:
        obs, _, terminated, truncated, info = env.step(policy.act(obs))
        no_contact = _floor_contacts(env) == 0
        flights += airborne and not no_contact
        airborne = no_contact
        if terminated or truncated:
            break
    assert truncated and not terminated, f"fell at t = {info['time']} s"
    assert flights >= 8 and info["touchdowns"] >= 8, (flights, info["touchdowns"])


def test_push_force_acts_on_the_base_only_during_stance() -> None:
    push = (20.0, -10.0, 5.0)
    environment = make(push_force=push, max_seconds=1.0)
    u = environment.unwrapped
    base = u.model.body("base").id
    seen = set()
    for before, _, _ in _scripted_hop(environment):
        xfrc = u.data.xfrc_applied
        expected = np.array(push) if before["phase"] == "stance" else np.zeros(3)
        seen.add(before["phase"])
        np.testing.assert_array_equal(xfrc[base, :3], expected, err_msg=before["phase"])
        assert not np.any(xfrc[base, 3:]) and not np.any(np.delete(xfrc, base, axis=0))
    assert seen == {"stance", "flight"}
    environment.close()


# --- single environment == batch of one ------------------------------------------


def _env_episode(policy: SparseLinearPolicy, seed: int, **options):
    environment = make(max_seconds=0.4, **options)
    observation, _ = environment.reset(seed=seed)
    observations, rewards = [], []
    while True:
        observation, reward, terminated, truncated, _ = environment.step(policy.act(observation))
        observations.append(observation)
        rewards.append(reward)
        if terminated or truncated:
            environment.close()
            return np.array(observations), np.array(rewards), terminated


@pytest.mark.parametrize("obs_noise", [0.0, 0.02])
def test_single_env_equals_a_batch_of_one_and_row_zero_of_a_batch_of_three(obs_noise) -> None:
    rng = np.random.default_rng(11)
    weights = rng.normal(0.0, 0.05, (14, 14))
    weights[13, 13] = 1.0
    seed = 7
    observations, rewards, terminated = _env_episode(SparseLinearPolicy(weights), seed,
                                                     obs_noise=obs_noise)  # fmt: skip
    T = len(rewards)
    one = BatchRollout(nsim=1, max_seconds=0.4, obs_noise=obs_noise)
    result = one.run(weights[None], log=True, seeds=[seed])
    assert result.lengths[0] == T and result.terminated[0] == terminated
    np.testing.assert_allclose(result.logs["observation"][:T, 0], observations, rtol=0, atol=1e-9)
    np.testing.assert_allclose(result.logs["reward"][:T, 0], rewards, rtol=0, atol=1e-9)
    assert result.returns[0] == pytest.approx(rewards.sum(), abs=1e-9)
    three = BatchRollout(nsim=3, max_seconds=0.4, obs_noise=obs_noise)
    batch = three.run(np.stack([weights, 0.5 * weights, 2.0 * weights]), log=True,
                      seeds=[seed, 1, 2])  # fmt: skip
    assert batch.lengths[0] == T
    np.testing.assert_allclose(batch.logs["observation"][:T, 0], observations, rtol=0, atol=1e-9)
    np.testing.assert_allclose(batch.logs["reward"][:T, 0], rewards, rtol=0, atol=1e-9)
    if obs_noise > 0:  # the seed matters: another seed gives other observations
        other = one.run(weights[None], log=True, seeds=[seed + 1])
        assert not np.allclose(other.logs["observation"][:5, 0], observations[:5])


# --- terrains --------------------------------------------------------------------


@pytest.mark.parametrize("terrain", TERRAINS)
def test_every_terrain_builds_and_steps(terrain: str) -> None:
    environment = make(terrain=terrain, slope_deg=5.0, max_seconds=0.05)
    m = environment.unwrapped.model
    observation, info = environment.reset(seed=0)
    steps, truncated = 0, False
    while not truncated:
        observation, reward, terminated, truncated, info = environment.step(STIFFNESS_ONLY)
        steps += 1
        assert not terminated and np.all(np.isfinite(observation)), (terrain, steps, info)
    assert steps == 50 and environment.unwrapped.data.time == pytest.approx(0.05)
    floor = m.geom(FLOOR_GEOM)
    kinds = {
        "flat": floor.type[0] == mujoco.mjtGeom.mjGEOM_PLANE and floor.quat[0] == 1.0,
        "slope": floor.type[0] == mujoco.mjtGeom.mjGEOM_PLANE and floor.quat[0] < 1.0,
        "steps": mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "step-0") >= 0,
        "single_step": mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "single-step") >= 0,
        "rough": floor.type[0] == mujoco.mjtGeom.mjGEOM_HFIELD and m.nhfield == 1,
    }
    assert kinds[terrain], terrain
    environment.close()


@pytest.mark.parametrize(("terrain", "top"), [("steps", 30 * 0.03), ("single_step", 0.03)])
def test_the_steps_rise_to_a_flat_top_with_no_drop_before_its_end(terrain, top) -> None:
    """Heights cast down onto the ``steps`` and ``single_step`` terrains (beside the
    robot, y = 1.5 m) are :func:`melp.play.ground_height`'s: 0 before the first edge,
    one step per 0.4 m (the staircase) or one step only, the top's height on to its
    end (x = 22.5 m), the floor beyond."""
    environment = make(terrain=terrain, step_height=0.03, max_seconds=0.01)
    m, d = environment.unwrapped.model, environment.unwrapped.data
    mujoco.mj_forward(m, d)
    options = {"terrain": terrain, "step_height": 0.03}
    geom = np.zeros(1, dtype=np.int32)
    heights = []
    for x in np.arange(0.11, STEPS_END + 1.0, 0.2):  # 1 cm off every edge (rays pass between boxes)
        distance = mujoco.mj_ray(m, d, np.array([x, 1.5, 10.0]), np.array([0.0, 0.0, -1.0]),
                                 None, 1, -1, geom)  # fmt: skip
        heights.append(10.0 - distance)
        assert heights[-1] == pytest.approx(ground_height(x, options), abs=1e-9), x
    assert max(heights) == pytest.approx(top) and heights[-1] == 0.0
    environment.close()


# --- bad input ---------------------------------------------------------------------


def test_unknown_option_name_is_a_value_error_naming_it() -> None:
    with pytest.raises(ValueError, match=r"unknown options \['terain'\]"):
        gymnasium.make(ENV_ID, terain="flat")


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"terrain": "lava"}, "terrain must be one of"),
        ({"max_seconds": -1.0}, r"max_seconds must be in \(0, 3600"),
        ({"max_seconds": float("nan")}, "max_seconds must be a finite number"),
        ({"torque_limit_scale": 0.0}, r"torque_limit_scale must be in \(0, 1\]"),
        ({"push_force": (1.0, 2.0)}, "push_force must be 3 finite numbers"),
        ({"push_force": (1.0, float("nan"), 2.0)}, "push_force must be 3 finite numbers"),
        ({"obs_noise": -0.1}, r"obs_noise: must be finite and in \[0, 1\], got -0.1"),
        ({"randomize_scales": 1.0}, r"randomize_scales must be in \[0, 1\)"),
        ({"render_mode": "bogus"}, "render_mode must be None or one of"),
        ({"controller": {"leg_kpp": [1, 2, 3]}}, "controller: unknown option 'leg_kpp'"),
        ({"controller": {"control_dt": 1e6}}, r"control_dt: must be finite and in \[0, 0.1\]"),
        ({"obs_noise": 1e300}, r"obs_noise: must be finite and in \[0, 1\]"),
        ({"obs_noise": "a"}, "HopOptions.obs_noise must be a number"),
        ({"model_path": "/no/such/digit-v3.xml"}, "Digit model file not found"),
    ],
)
def test_bad_options_are_value_errors_naming_the_problem(options, match) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # gymnasium warns about an unknown render_mode
        with pytest.raises(ValueError, match=match):
            gymnasium.make(ENV_ID, **options)


def test_a_model_lacking_a_digit_joint_is_a_value_error_naming_it(tmp_path) -> None:
    path = tmp_path / "not-digit.xml"
    path.write_text(
        '<mujoco><worldbody><body name="base"><freejoint/>'
        '<geom type="box" size="0.1 0.1 0.1"/></body></worldbody></mujoco>'
    )
    with pytest.raises(ValueError, match="missing joint 'left-hip-roll'"):
        gymnasium.make(ENV_ID, model_path=str(path))


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"colour": "red"}, r"unknown reset options \['colour'\]"),
        ({"schedule": "zigzag"}, "schedule must be one of"),
        ({"command": (0.1, 0.2)}, "command must be 3 numbers"),
        ({"command": (float("nan"), 0.0, 0.0)}, "command must be finite"),
        (
            {"command": (1e3, 0.0, 0.0)},
            r"command.heading_velocity: must be finite and in \[-10, 10\]",
        ),
    ],
)
def test_bad_reset_options_are_value_errors(env: gymnasium.Env, options, match) -> None:
    with pytest.raises(ValueError, match=match):
        env.reset(options=options)


@pytest.mark.parametrize(
    ("action", "match"),
    [
        (np.zeros(13), r"action must have shape \(14,\)"),
        (np.zeros((1, 14)), r"action must have shape \(14,\)"),
        (np.r_[np.zeros(13), np.nan], "actions must be finite"),
    ],
)
def test_bad_actions_are_value_errors(action, match) -> None:
    environment = make().unwrapped  # without the passive checker's own assertions
    environment.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        environment.step(action)
    environment.step(STIFFNESS_ONLY)  # still usable
    environment.close()


# --- structured inputs cross the FFI typed ------------------------------------------


def _bad_layout(model, path: tuple, value) -> dict:
    layout = robot_layout(model)
    target = layout
    for key in path[:-1]:
        target = target[key]
    target[path[-1]] = value
    return layout


@pytest.mark.parametrize(
    ("change", "match"),
    [
        (
            {"layout": ("legs", 0, "qpos", 3, -1)},
            r"layout.legs\[0\].qpos\[3\] must be a non-negative",
        ),
        ({"layout": ("mass", "heavy")}, "layout.mass must be a number, got 'heavy'"),
        ({"layout": ("gear", 2, True)}, r"layout.gear\[2\] must be a number, got True"),
        ({"layout": ("arm_qpos", [10**6] * 8)}, "layout.arm_qpos: index 1000000 out of range"),
        ({"config": {"control_dt": float("nan")}}, "control_dt must be finite and > 0, got NaN"),
        ({"config": {"leg_kp": [1.0, 2.0]}}, "controller.leg_kp must be a sequence of 3"),
        ({"config": {"kp": 1.0}}, "controller: unknown option 'kp'"),
        ({"nsim": -1}, "nsim must be a non-negative integer, got -1"),
    ],
)
def test_bad_controller_inputs_name_the_field(model: mujoco.MjModel, change, match) -> None:
    layout = robot_layout(model)
    if "layout" in change:
        layout = _bad_layout(model, change["layout"][:-1], change["layout"][-1])
    with pytest.raises(ValueError, match=match):
        BatchController(layout, leg_kinematics(model), ankle_transmission(model),
                        change.get("nsim", 1), change.get("config"))  # fmt: skip


@pytest.mark.parametrize(
    ("schedule", "options", "match"),
    [
        (
            {"initial": {"heading_velocity": "fast"}},
            {},
            r"schedules\[0\].initial.heading_velocity must be a number",
        ),
        (
            {"velocity_step": 0.1, "velocity_period": 0.0},
            {},
            "velocity_period must be finite and > 0",
        ),
        ({"seed": -3}, {}, r"schedules\[0\].seed must be an integer in \[0, 2\*\*64\)"),
        ({}, {"obs_noise": float("inf")}, r"obs_noise: must be finite and in \[0, 1\]"),
        ({}, {"noise": 0.1}, r"options\[0\]: unknown option 'noise'"),
        ({}, [], r"options\[0\] must be a dict"),
    ],
)
def test_bad_schedules_and_episode_options_name_the_field(
    model: mujoco.MjModel, schedule, options, match
) -> None:
    controller = make_controller(model, nsim=1)
    qpos, qvel = standing_state(model)
    with pytest.raises(ValueError, match=match):
        controller.reset([0], qpos[None], qvel[None], [schedule], [options])
    report = controller.reset([0], qpos[None], qvel[None], [{}], [{}])  # still usable
    assert not report["terminated"][0]


def test_the_configuration_round_trips_through_dicts() -> None:
    config = _core.controller_config({"control_dt": 2e-3, "leg_kp": (1, 2, 3)})
    assert config == {**DEFAULT_CONFIG, "control_dt": 2e-3, "leg_kp": [1.0, 2.0, 3.0]}
    assert _core.controller_config(config) == config
    assert _core.controller_config() == DEFAULT_CONFIG == _core.default_controller_config()


# --- divergence ----------------------------------------------------------------------


@pytest.mark.parametrize("corruption", ["nan_qpos", "huge_qvel", "huge_base_velocity"])
def test_a_diverging_simulation_terminates_with_diverged_set(
    env, corruption: str, tmp_path, monkeypatch
) -> None:
    monkeypatch.chdir(tmp_path)  # MuJoCo logs its instability warnings to MUJOCO_LOG.TXT
    env.reset(seed=0)
    env.step(STIFFNESS_ONLY)
    data = env.unwrapped.data
    if corruption == "nan_qpos":
        data.qpos[10] = np.nan
    elif corruption == "huge_qvel":
        data.qvel[:] = 1e12
    else:
        data.qvel[:3] = (0.0, 0.0, 1e6)
    observation, reward, terminated, truncated, info = env.step(STIFFNESS_ONLY)
    assert terminated and not truncated and info["diverged"] is True, (corruption, info)
    assert np.all(np.isfinite(observation)) and reward == 0.0, (observation, reward)


# --- rendering ---------------------------------------------------------------------


def test_rgb_array_render_is_an_image_of_the_robot() -> None:
    environment = make(render_mode="rgb_array", width=96, height=64)
    environment.reset(seed=0)
    image = environment.render()
    environment.close()
    assert image.shape == (64, 96, 3) and image.dtype == np.uint8, (image.shape, image.dtype)
    assert len(np.unique(image.reshape(-1, 3), axis=0)) > 10
