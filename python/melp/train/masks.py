"""Which policy entries ARS may change: the trainable masks.

    from melp.train.masks import trainable_mask, PHYSICAL

    mask = trainable_mask("physical")        # (14, 14) bool, rows = actions
    PHYSICAL["foot_y_residual"]              # {"roll": "...reason...", ...}

Rules that matter:

* In the spirit of the paper's Fig. 3, an entry is trainable only where the
  observation physically drives the action; every entry of :data:`PHYSICAL`
  carries its reason. The warm start's 27 non-zeros are all in it.
* Every entry respects the left–right mirror: an action and an observation of
  the same parity (``melp._core.ACTION_PARITY`` / ``OBSERVATION_PARITY``), so
  the right leg's mirrored command stays the mirror image of the left's.
  Lateral actions therefore never see the bias or a sagittal error.
* ``"warm_start"`` is the mask stored in :data:`melp.policy.DIGIT_WARM_START`
  (its 27 non-zeros): the narrowest choice.
"""

from __future__ import annotations

import numpy as np

from melp._core import ACTION_NAMES, OBSERVATION_NAMES
from melp.policy import DIGIT_WARM_START, SparseLinearPolicy

PHYSICAL: dict[str, dict[str, str]] = {
    # Stance, frontal plane: the stance hip roll holds the torso level and
    # moves the pelvis over the foot.
    "hip_roll_p": {
        "roll": "stance hip roll torque rights the torso's roll",
        "y_error": "rolling the stance hip shifts the pelvis sideways (lateral position)",
        "ydot_error": "it also accelerates the base sideways: lateral velocity tracking",
    },
    "hip_roll_v": {
        "roll_rate": "damping of torso roll",
        "ydot_error": "damping of the lateral velocity error",
    },
    # Stance, sagittal plane: hip pitch balances the torso against the leg,
    # the knee extends the leg along the SLIP's vertical motion.
    "hip_pitch_p": {
        "pitch": "stance hip pitch torque rights the torso's pitch",
        "x_error": "hip pitch swings the leg under the base: fore-aft COM tracking",
        "z_error": "hip and knee together set the leg length (the warm start uses both)",
        "hop_velocity_error": "a stance push-off bias that corrects the mean hop velocity",
        "bias": "a constant torque offset (gravity of the torso about the hip)",
    },
    "hip_pitch_v": {
        "pitch_rate": "damping of torso pitch",
        "xdot_error": "fore-aft velocity tracking of the SLIP reference",
    },
    "knee_p": {
        "z_error": "the knee extends the leg: vertical tracking of the SLIP height",
        "bias": "a constant knee torque carrying the body weight",
    },
    "knee_v": {
        "zdot_error": "vertical velocity tracking of the SLIP reference (its energy)",
    },
    "knee_lateral": {
        "roll": "a knee torque difference between the legs levels the pelvis",
        "roll_rate": "damping of that roll correction",
        "ydot_error": "unequal leg pushes accelerate the base sideways",
    },
    # Stance, ankles: the feet move the centre of pressure.
    "toe_pitch": {
        "pitch": "ankle pitch moves the centre of pressure fore-aft under a pitching torso",
        "x_error": "a centre-of-pressure shift toward the SLIP's fore-aft position",
        "xdot_error": "toe push-off against a fore-aft velocity error",
        "bias": "the ankle's neutral pitch offset",
    },
    "toe_roll": {
        "roll": "ankle roll keeps the foot flat under a rolling torso",
        "roll_rate": "damping of that ankle correction",
        "y_error": "a lateral centre-of-pressure shift toward the SLIP's lateral position",
    },
    # Flight: foot placement (Raibert-like) and heading.
    "foot_x": {
        "nominal_foot_x": "the neutral point 0.5 xdot T_s: touchdown where the hop is symmetric",
        "bias": "a fixed touchdown offset of the foot under the base",
    },
    "foot_x_residual": {
        "pitch": "placing the foot ahead/behind counters torso pitch at the next stance",
        "pitch_rate": "the same, anticipating the pitch motion",
        "x_error": "foot placement corrects the fore-aft position error",
        "xdot_error": "foot placement is the main lever on forward velocity",
        "hop_velocity_error": "and on the mean velocity of the hop (speeding up or slowing down)",
    },
    "foot_y_residual": {
        "roll": "a wider or narrower touchdown catches a rolling torso",
        "roll_rate": "the same, anticipating the roll motion",
        "y_error": "lateral foot placement corrects the lateral position error",
        "ydot_error": "and is the main lever on lateral velocity",
    },
    "hip_yaw": {
        "yaw_error": "the hip yaw target in flight turns the body toward the heading command",
    },
    "stiffness": {
        "bias": "the SLIP stiffness, from the constant only (the paper: independent of the state)",
    },
}
"""Trainable entries, action → observation → why (38 entries)."""


def physical_mask() -> np.ndarray:
    """(14, 14) bool: the entries of :data:`PHYSICAL`."""
    mask = np.zeros((len(ACTION_NAMES), len(OBSERVATION_NAMES)), dtype=bool)
    for action, observations in PHYSICAL.items():
        for observation in observations:
            mask[ACTION_NAMES.index(action), OBSERVATION_NAMES.index(observation)] = True
    return mask


def trainable_mask(name: str) -> np.ndarray:
    """The (14, 14) bool mask called ``name``: ``"physical"`` or ``"warm_start"``."""
    if name == "physical":
        return physical_mask()
    if name == "warm_start":
        return SparseLinearPolicy.load(DIGIT_WARM_START).mask
    raise ValueError(f"mask must be 'physical' or 'warm_start', got {name!r}")
