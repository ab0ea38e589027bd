"""Tests of melp.digit: the embedded Digit v3 model against Agility's, the
standing state, the hopping features and bad input.

The equivalence tests need Agility's ``digit-v3.xml``: set MELP_REFERENCE_DIGIT
to its path (absolute, or relative to the working directory or the repository
root). Without it they are skipped; with it they never skip.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from melp.digit import (
    BASE_SITE,
    FLOOR_GEOM,
    FOOT_BODIES,
    FOOT_SITES,
    IMU_SENSORS,
    JOINT_NAMES,
    LEG_JOINTS,
    MOTOR_NAMES,
    SIDES,
    SPRING_JOINTS,
    SPRING_SENSORS,
    add_hopping_features,
    build_digit_spec,
    build_spec,
    load_model,
    lowest_foot_point,
    standing_state,
)
from melp.digit.figures import LEFT_ARM, LEFT_LEG
from melp.digit.model import mirrored

N_CONFIGURATIONS = 25


@pytest.fixture(scope="module", params=["embedded", "reference"])
def any_model(request: pytest.FixtureRequest) -> mujoco.MjModel:
    return request.getfixturevalue("ours" if request.param == "embedded" else "reference")


def _names(model: mujoco.MjModel, objtype: mujoco.mjtObj, count: int) -> list[str]:
    return [mujoco.mj_id2name(model, objtype, i) or "" for i in range(count)]


def _random_qpos(model: mujoco.MjModel, rng: np.random.Generator) -> np.ndarray:
    """Random base pose, random ball-joint rotations, hinges uniform in range."""
    qpos = model.qpos0.copy()
    for j in range(model.njnt):
        adr = model.jnt_qposadr[j]
        kind = model.jnt_type[j]
        if kind == mujoco.mjtJoint.mjJNT_FREE:
            qpos[adr : adr + 3] = rng.uniform([-1.0, -1.0, 0.5], [1.0, 1.0, 1.5])
            qpos[adr + 3 : adr + 7] = _unit(rng.normal(size=4))
        elif kind == mujoco.mjtJoint.mjJNT_BALL:
            qpos[adr : adr + 4] = _unit(rng.normal(size=4))
        elif model.jnt_limited[j]:
            qpos[adr] = rng.uniform(*model.jnt_range[j])
        else:  # the shin springs
            qpos[adr] = rng.uniform(-0.3, 0.3)
    return qpos


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


# --- the embedded model on its own ----------------------------------------------


def test_embedded_model_has_digit_dimensions_and_figures(ours: mujoco.MjModel) -> None:
    assert (ours.nq, ours.nv, ours.nu, ours.neq) == (61, 54, 20, 6)
    assert ours.body_mass.sum() == pytest.approx(47.925414, abs=1e-6)
    assert ours.opt.timestep == 0.0005
    assert ours.opt.solver == mujoco.mjtSolver.mjSOL_NEWTON
    assert ours.opt.iterations == 50
    for side in SIDES:
        assert ours.jnt_stiffness[ours.joint(f"{side}-shin").id] == 6000.0
        assert ours.jnt_stiffness[ours.joint(f"{side}-heel-spring").id] == 4375.0
    assert _names(ours, mujoco.mjtObj.mjOBJ_JOINT, ours.njnt) == ["", *JOINT_NAMES]
    assert _names(ours, mujoco.mjtObj.mjOBJ_ACTUATOR, ours.nu) == list(MOTOR_NAMES)
    assert len(LEG_JOINTS["left"]) == 14


def test_mirroring_a_link_twice_gives_it_back() -> None:
    for link in LEFT_LEG + LEFT_ARM:
        assert mirrored(mirrored(link)) == link, link.name


def test_right_limbs_move_as_mirror_images_of_left_limbs(ours: mujoco.MjModel) -> None:
    """Left joints at random angles, right joints at the mirrored angles (hinges
    negated, ball rotations R -> S R S): every right body sits at the mirror
    image (y negated) of its left twin, the base being at the origin."""
    rng = np.random.default_rng(1)
    data = mujoco.MjData(ours)
    qpos = _random_qpos(ours, rng)
    qpos[0:7] = (0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)
    for left in (j for j in JOINT_NAMES if j.startswith("left-")):
        src = ours.joint(left).qposadr[0]
        dst = ours.joint(left.replace("left-", "right-", 1)).qposadr[0]
        if ours.joint(left).type == mujoco.mjtJoint.mjJNT_BALL:
            w, x, y, z = qpos[src : src + 4]
            qpos[dst : dst + 4] = (w, -x, y, -z)
        else:
            qpos[dst] = -qpos[src]
    data.qpos[:] = qpos
    mujoco.mj_kinematics(ours, data)
    flip = np.array([1.0, -1.0, 1.0])
    for b in range(ours.nbody):
        name = ours.body(b).name
        if name.startswith("left-"):
            twin = data.xpos[ours.body(name.replace("left-", "right-", 1)).id]
            np.testing.assert_allclose(twin, flip * data.xpos[b], atol=1e-12, err_msg=name)


# --- equivalence with Agility's model ----------------------------------------


def test_total_mass_matches_reference(ours: mujoco.MjModel, reference: mujoco.MjModel) -> None:
    mass, ref_mass = ours.body_mass.sum(), reference.body_mass.sum()
    assert mass == ref_mass, (mass, ref_mass)  # the same bits: the models are equivalent


def test_joint_and_motor_names_match_reference_in_order(
    ours: mujoco.MjModel, reference: mujoco.MjModel
) -> None:
    for objtype, count in (
        (mujoco.mjtObj.mjOBJ_JOINT, "njnt"),
        (mujoco.mjtObj.mjOBJ_ACTUATOR, "nu"),
        (mujoco.mjtObj.mjOBJ_BODY, "nbody"),
    ):
        assert _names(ours, objtype, getattr(ours, count)) == _names(
            reference, objtype, getattr(reference, count)
        )


def test_joint_motor_constraint_and_contact_figures_match_reference(
    ours: mujoco.MjModel, reference: mujoco.MjModel
) -> None:
    """The figures the dynamics use are those of the reference (to 1e-12)."""
    for field in (
        "body_parentid",
        "body_pos",
        "body_quat",
        "body_mass",
        "body_ipos",
        "body_iquat",
        "body_inertia",
        "jnt_type",
        "jnt_axis",
        "jnt_limited",
        "jnt_range",
        "jnt_stiffness",
        "jnt_solref",
        "qpos_spring",
        "dof_damping",
        "dof_frictionloss",
        "dof_armature",
        "eq_type",
        "eq_obj1id",
        "eq_obj2id",
        "eq_data",
        "eq_solref",
        "eq_solimp",
        "actuator_trnid",
        "actuator_gear",
        "actuator_ctrlrange",
        "actuator_ctrllimited",
        "actuator_gainprm",
        "actuator_biasprm",
    ):
        np.testing.assert_allclose(
            getattr(ours, field),
            getattr(reference, field),
            rtol=0,
            atol=1e-12,
            err_msg=field,
        )

    def colliding(model: mujoco.MjModel) -> np.ndarray:
        return np.flatnonzero(model.geom_contype | model.geom_conaffinity)

    mine, theirs = colliding(ours), colliding(reference)
    assert len(mine) == len(theirs)
    for field in (
        "geom_type",
        "geom_bodyid",
        "geom_size",
        "geom_pos",
        "geom_quat",
        "geom_contype",
        "geom_conaffinity",
        "geom_condim",
        "geom_priority",
        "geom_friction",
        "geom_solref",
        "geom_solimp",
        "geom_margin",
    ):
        np.testing.assert_allclose(
            getattr(ours, field)[mine],
            getattr(reference, field)[theirs],
            rtol=0,
            atol=1e-12,
            err_msg=field,
        )
    for option in (
        "timestep",
        "gravity",
        "solver",
        "iterations",
        "tolerance",
        "cone",
        "integrator",
        "impratio",
        "ls_iterations",
    ):
        assert np.all(getattr(ours.opt, option) == getattr(reference.opt, option)), option


def test_body_positions_and_mass_matrix_match_reference_at_random_configurations(
    ours: mujoco.MjModel, reference: mujoco.MjModel
) -> None:
    rng = np.random.default_rng(0)
    data, ref_data = mujoco.MjData(ours), mujoco.MjData(reference)
    ref_bodies = [reference.body(ours.body(b).name).id for b in range(ours.nbody)]
    mass, ref_mass = np.zeros((ours.nv, ours.nv)), np.zeros((ours.nv, ours.nv))
    worst_position, worst_mass = 0.0, 0.0
    for _ in range(N_CONFIGURATIONS):
        qpos = _random_qpos(reference, rng)
        data.qpos[:] = ref_data.qpos[:] = qpos
        mujoco.mj_forward(ours, data)
        mujoco.mj_forward(reference, ref_data)
        position_error = np.abs(data.xpos - ref_data.xpos[ref_bodies]).max()
        mujoco.mj_fullM(ours, data, mass)
        mujoco.mj_fullM(reference, ref_data, ref_mass)
        mass_error = np.linalg.norm(mass - ref_mass) / np.linalg.norm(ref_mass)
        # Equivalent models compute the same bits (measured: 0 and 0).
        assert position_error == 0.0, (position_error, qpos)
        assert mass_error == 0.0, (mass_error, qpos)
        worst_position = max(worst_position, position_error)
        worst_mass = max(worst_mass, mass_error)
    print(
        f"max body position error {worst_position:.3g} m, "
        f"max mass-matrix relative error {worst_mass:.3g}"
    )


def test_passive_drop_base_height_tracks_reference(
    ours: mujoco.MjModel, reference: mujoco.MjModel
) -> None:
    """1 s with zero ctrl from the reference's standing state: the base heights
    of the two models are the same bits (measured difference: 0)."""
    qpos, qvel = standing_state(reference)
    heights = []
    for model in (ours, reference):
        data = mujoco.MjData(model)
        data.qpos[:], data.qvel[:] = qpos, qvel
        height = np.empty(round(1.0 / model.opt.timestep))
        for step in range(height.size):
            mujoco.mj_step(model, data)
            height[step] = data.qpos[2]
        heights.append(height)
    difference = np.abs(heights[0] - heights[1]).max()
    print(f"max base-height difference over the drop {difference:.3g} m")
    assert difference == 0.0


# --- standing state ------------------------------------------------------------


def test_standing_state_closes_the_chains_and_sets_both_feet_flat_on_the_ground(
    any_model: mujoco.MjModel,
) -> None:
    model = any_model
    qpos, qvel = standing_state(model)
    data = mujoco.MjData(model)
    data.qpos[:], data.qvel[:] = qpos, qvel
    mujoco.mj_forward(model, data)

    equality = data.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY
    assert equality.sum() == 3 * model.neq
    violation = np.abs(data.efc_pos[equality]).max()
    print(f"closed-chain violation {violation:.3g} m")
    assert violation < 1e-12  # measured 1.3e-14 m

    assert np.all(qvel == 0.0)
    assert lowest_foot_point(model, data) == pytest.approx(0.0, abs=1e-9)
    for side in SIDES:
        foot = model.body(FOOT_BODIES[side]).id
        for g in np.flatnonzero(model.geom_bodyid == foot):
            if model.geom_contype[g] | model.geom_conaffinity[g]:
                corner_reach = np.abs(data.geom_xmat[g].reshape(3, 3)[2]) @ model.geom_size[g]
                lowest = data.geom_xpos[g, 2] - corner_reach
                assert 0.0 <= lowest + 1e-9 and lowest < 1e-3, (side, lowest)  # measured 0.68 mm
        sole_normal = data.site(FOOT_SITES[side]).xmat.reshape(3, 3)[:, 2]
        # measured 0.14 deg (left) and 0.09 deg (right)
        assert np.degrees(np.arccos(sole_normal[2])) < 0.25, (side, sole_normal)

    limited = np.flatnonzero(model.jnt_limited)
    angles = qpos[model.jnt_qposadr[limited]]
    low, high = model.jnt_range[limited].T
    assert np.all((low <= angles) & (angles <= high))


@pytest.mark.parametrize("slope_deg", [-12.0, -8.0, 8.0, 16.0])
def test_on_a_slope_the_standing_state_touches_the_ground_without_sinking_into_it(
    slope_deg: float,
) -> None:
    """The start used to put the lowest foot point at z = 0 on every terrain:
    12–36 mm inside the slopes of ±8° and −12°, which MuJoCo then threw the
    robot out of."""
    from melp.hopping import HopOptions, HopWorld

    world = HopWorld(HopOptions.from_kwargs(terrain="slope", slope_deg=slope_deg))
    model, data = world.model, mujoco.MjData(world.model)
    data.qpos[:] = world.initial_qpos
    mujoco.mj_forward(model, data)
    distances = [contact.dist for contact in data.contact[: data.ncon]]
    assert min(distances, default=0.0) > -1e-9, distances  # nothing inside the slope
    flat_qpos, _ = standing_state(load_model())
    assert np.array_equal(world.initial_qpos[7:], flat_qpos[7:])  # the same pose, raised
    assert 0.0 < world.initial_qpos[2] - flat_qpos[2] < 0.05


# --- hopping features ------------------------------------------------------------


def test_hopping_features_read_the_standing_state(any_model: mujoco.MjModel) -> None:
    model = any_model
    data = mujoco.MjData(model)
    data.qpos[:], data.qvel[:] = standing_state(model)
    mujoco.mj_forward(model, data)
    assert model.geom(FLOOR_GEOM).type == mujoco.mjtGeom.mjGEOM_PLANE
    np.testing.assert_allclose(data.sensor(IMU_SENSORS["quat"]).data, [1, 0, 0, 0])
    np.testing.assert_allclose(data.sensor(IMU_SENSORS["pos"]).data, data.qpos[0:3])
    np.testing.assert_allclose(data.sensor(IMU_SENSORS["gyro"]).data, 0.0)
    np.testing.assert_allclose(data.sensor(IMU_SENSORS["velocimeter"]).data, 0.0)
    assert data.sensor(IMU_SENSORS["accelerometer"]).data.shape == (3,)
    np.testing.assert_allclose(data.site(BASE_SITE).xpos, data.qpos[0:3])
    for side in SIDES:
        shin = model.joint(SPRING_JOINTS[side]).qposadr[0]
        assert data.sensor(SPRING_SENSORS[side]).data[0] == data.qpos[shin]
        # measured 0.89 mm (left) and 0.17 mm (right)
        assert data.site(FOOT_SITES[side]).xpos[2] == pytest.approx(0.0, abs=1.2e-3)


def test_hopping_features_add_a_floor_only_where_missing() -> None:
    spec = build_digit_spec()
    spec.delete(spec.geom(FLOOR_GEOM))
    model = add_hopping_features(spec).compile()
    assert model.geom(FLOOR_GEOM).type == mujoco.mjtGeom.mjGEOM_PLANE
    floors = build_spec().compile().geom_type == mujoco.mjtGeom.mjGEOM_PLANE
    assert floors.sum() == 1


# --- bad input ------------------------------------------------------------------


def test_missing_model_file_raises_value_error(tmp_path: Path) -> None:
    missing = tmp_path / "no-such-digit.xml"
    with pytest.raises(ValueError, match="no-such-digit.xml"):
        load_model(missing)


def test_model_lacking_a_required_joint_raises_value_error_naming_it(
    tmp_path: Path,
) -> None:
    spec = build_digit_spec()
    spec.delete(spec.joint("left-shin"))
    path = tmp_path / "digit-without-left-shin.xml"
    path.write_text(spec.to_xml())
    with pytest.raises(ValueError, match="left-shin"):
        load_model(path)
    with pytest.raises(ValueError, match="left-shin"):
        add_hopping_features(spec)
