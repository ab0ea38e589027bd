"""Terrains for the hopping world, edited into a Digit ``MjSpec`` before compiling.

    spec = build_spec()                       # melp.digit.build_spec
    apply_terrain(spec, "slope", slope_deg=5)
    model = spec.compile()

All terrains keep the ground at z = 0 under the start position (the origin);
the standing state of :func:`melp.digit.standing_state` stands on the floor
plane (on a slope: the soles level, the lowest edge of each on the slope).
The robot hops along +x.

| terrain | what                                                                |
|---------|---------------------------------------------------------------------|
| flat    | the plane z = 0                                                     |
| slope   | the plane z = x tan(slope_deg); positive = uphill along +x          |
| steps   | flat, then 30 up-steps of ``step_height`` (m), 0.4 m deep, from 0.5 m |
|         | to 12.5 m, and 10 m more of flat top (to 22.5 m; the floor beyond)  |
| single_step | flat, then one up-step of ``step_height`` (m) at 0.5 m, its top |
|         | running to 22.5 m (the floor beyond): the paper's step disturbance  |
| rough   | random bumps up to ``step_height`` (m) (height field), flat within 0.5 m |
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from .model import FLOOR_GEOM

TERRAINS = ("flat", "slope", "steps", "single_step", "rough")

STEP_DEPTH = 0.4  # m
STEP_COUNT = 30
STEP_START = 0.5  # m ahead of the origin
STEP_TOP_LENGTH = 10.0  # m the last step's top runs on past its 0.4 m tread
STEPS_END = STEP_START + STEP_COUNT * STEP_DEPTH + STEP_TOP_LENGTH  # m, the top's far end
STEP_RISERS = tuple(STEP_START + k * STEP_DEPTH for k in range(STEP_COUNT))
"""x (m) of each riser of ``steps``, the first at ``STEP_START``."""
RISERS = {"steps": STEP_RISERS, "single_step": (STEP_START,)}
"""x (m) of the risers of each terrain with risers, in order along +x."""
ROUGH_EXTENT = 10.0  # m, half-size of the rough patch
ROUGH_CELLS = 200  # per side
ROUGH_FLAT_RADIUS = 0.5  # m


def steps_height(x: float, step_height: float) -> float:
    """Height (m) of the ``steps`` terrain's surface at ``x`` (m) along +x."""
    if x >= STEPS_END:
        return 0.0
    step = math.floor((x - STEP_START) / STEP_DEPTH)
    return step_height * min(max(step + 1, 0), STEP_COUNT)


def single_step_height(x: float, step_height: float) -> float:
    """Height (m) of the ``single_step`` terrain's surface at ``x`` (m) along +x."""
    return step_height if STEP_START <= x < STEPS_END else 0.0


def slope_quat(slope_deg: float) -> tuple[float, float, float, float]:
    """The floor plane's orientation (w, x, y, z) for the plane z = x tan(slope_deg):
    its normal rotated about y so that the height rises along +x."""
    half = math.radians(-slope_deg) / 2.0
    return (math.cos(half), 0.0, math.sin(half), 0.0)


def _floor(spec: mujoco.MjSpec) -> mujoco.MjsGeom:
    for geom in spec.geoms:
        if geom.name == FLOOR_GEOM:
            return geom
    raise ValueError(f"the model has no floor geom {FLOOR_GEOM!r}")


def _add_block(
    spec: mujoco.MjSpec, floor: mujoco.MjsGeom, name: str, start: float, depth: float, height: float
) -> None:
    """A box on the floor from x = ``start`` to ``start + depth`` (m), 4 m wide and
    ``height`` (m) high, touching the robot as the floor does."""
    spec.worldbody.add_geom(
        name=name, type=mujoco.mjtGeom.mjGEOM_BOX,
        size=(depth / 2, 2.0, height / 2), pos=(start + depth / 2, 0.0, height / 2),
        contype=floor.contype, conaffinity=floor.conaffinity, condim=floor.condim,
        friction=floor.friction, priority=floor.priority, solref=floor.solref,
        rgba=(0.35, 0.35, 0.4, 1.0),
    )  # fmt: skip


def apply_terrain(
    spec: mujoco.MjSpec,
    terrain: str = "flat",
    slope_deg: float = 0.0,
    step_height: float = 0.05,
    seed: int = 0,
) -> mujoco.MjSpec:
    """Edits the floor of ``spec`` (in place) into ``terrain``; returns ``spec``."""
    if terrain not in TERRAINS:
        raise ValueError(f"terrain must be one of {TERRAINS}, got {terrain!r}")
    if not math.isfinite(slope_deg) or abs(slope_deg) >= 45.0:
        raise ValueError(f"slope_deg must be finite with |slope_deg| < 45, got {slope_deg}")
    if not math.isfinite(step_height) or not 0.0 < step_height <= 0.5:
        raise ValueError(f"step_height must be in (0, 0.5] m, got {step_height}")
    floor = _floor(spec)
    if terrain == "slope":
        floor.quat = slope_quat(slope_deg)
    elif terrain == "steps":
        # The steps end further ahead than a 30 s trial at 0.4 m/s goes, and
        # the flat top beyond them keeps a faster hopper from falling off an end.
        for i in range(STEP_COUNT):
            depth = STEP_DEPTH + (STEP_TOP_LENGTH if i == STEP_COUNT - 1 else 0.0)
            _add_block(spec, floor, f"step-{i}", STEP_START + i * STEP_DEPTH, depth,
                       (i + 1) * step_height)  # fmt: skip
    elif terrain == "single_step":
        # One riser where the staircase's first is, and a top as long as its whole run.
        _add_block(spec, floor, "single-step", STEP_START, STEPS_END - STEP_START, step_height)
    elif terrain == "rough":
        rng = np.random.default_rng(seed)
        n = ROUGH_CELLS
        heights = rng.uniform(0.0, 1.0, (n, n))
        axis = np.linspace(-ROUGH_EXTENT, ROUGH_EXTENT, n)
        near = np.hypot(*np.meshgrid(axis, axis)) < ROUGH_FLAT_RADIUS
        heights[near] = 0.0
        spec.add_hfield(
            name="rough", size=(ROUGH_EXTENT, ROUGH_EXTENT, step_height, 0.1),
            nrow=n, ncol=n, userdata=heights.ravel().tolist(),
        )  # fmt: skip
        floor.type = mujoco.mjtGeom.mjGEOM_HFIELD
        floor.hfieldname = "rough"
    return spec
