"""Our metrics beside the paper's Table I, as Markdown.

    from melp.eval.table import markdown_table
    print(markdown_table({"initial": metrics, "raibert": metrics_raibert}))

Rules that matter:

* :data:`PAPER` holds the figures of Soni et al., "MELP: Model Embedded Linear
  Policies for Robust Bipedal Hopping", Table I (MuJoCo), per column, plus the
  trained policy's figures stated in the text of section III.A (lateral
  velocity, steps, torso ranges, hop height at 0 m/s).
* Each controller is set beside the paper's column for it: ``initial`` beside
  "Initial Policy", ``raibert`` and ``slip`` beside the baselines, and
  ``trained`` or a policy file beside "Trained Policy".
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

CITATION = (
    'Soni et al., "MELP: Model Embedded Linear Policies for Robust Bipedal Hopping", '
    "Table I (MuJoCo); entries marked † are from the text of its section III.A."
)
PAPER: dict[str, dict[str, Any]] = {
    "raibert": {"max_velocity_mps": 0.3, "push_forward_40N_s": 3.0, "push_lateral_30N_s": 2.0,
                "max_pitch_deg": 6.0, "max_incline_deg": 2.0, "max_decline_deg": 4.0},
    "slip": {"max_velocity_mps": 0.3, "push_forward_40N_s": 5.0, "push_lateral_30N_s": 2.0,
             "max_pitch_deg": 6.0, "max_incline_deg": 7.0, "max_decline_deg": 7.0},
    "initial": {"max_velocity_mps": 0.2, "push_forward_40N_s": 1.0, "push_lateral_30N_s": 3.0,
                "max_pitch_deg": 8.0, "max_incline_deg": 5.0, "max_decline_deg": 7.0},
    "trained": {"max_velocity_mps": 0.5, "push_forward_40N_s": "perpetual",
                "push_lateral_30N_s": 14.0, "max_pitch_deg": 2.5, "max_incline_deg": 11.0,
                "max_decline_deg": 11.0, "max_lateral_mps": "0.05 †",
                "max_step_height_m": "0.07 †",
                "max_single_step_height_m": "0.07 †", "roll_range_deg": "(-1, 1) †",
                "pitch_range_deg": "(-5, 7) †", "yaw_range_deg": "(-1, 1) †",
                "hop_height_m": "0.04 †"},
}  # fmt: skip
PAPER_COLUMN = {"initial": "initial", "raibert": "raibert", "slip": "slip"}
"""The paper's column for a controller name; anything else is a trained policy."""
PAPER_TITLE = {"initial": "Initial Policy", "raibert": "Raibert's Controller",
               "slip": "SLIP Controller", "trained": "Trained Policy"}  # fmt: skip

ROWS: tuple[tuple[str, str], ...] = (
    ("max_velocity_mps", "max heading velocity, perpetual (m/s)"),
    ("push_forward_40N_s", "time to fall, 40 N forward push each stance (s)"),
    ("push_lateral_30N_s", "time to fall, 30 N sideways push each stance (s)"),
    ("max_pitch_deg", "max torso pitch, 0–0.2 m/s (deg)"),
    ("max_incline_deg", "max incline (deg)"),
    ("max_decline_deg", "max decline (deg)"),
    ("max_lateral_mps", "max lateral velocity, both signs (m/s)"),
    ("max_step_height_m", "max step height, 30-step staircase (m)"),
    ("max_single_step_height_m", "max step height, one step (m)"),
    ("heading_tracking_rms_mps", "heading velocity tracking RMS, ramp 0→0.2 (m/s)"),
    ("lateral_tracking_rms_mps", "lateral velocity tracking RMS, ±0.05 (m/s)"),
    ("yaw_tracking_rms_rad", "heading yaw tracking RMS (rad)"),
    ("turn_tracking_rms_rad", "heading yaw RMS, 0→90° turn at 0.2 m/s (rad)"),
    ("drift_in_place_mps", "drift at a 0 m/s command (m/s)"),
    ("roll_range_deg", "torso roll range (deg)"),
    ("pitch_range_deg", "torso pitch range (deg)"),
    ("yaw_range_deg", "torso yaw range about the command (deg)"),
    ("hop_height_m", "hop height (foot clearance) at 0 m/s (m)"),
    ("hop_period_s", "hop period at 0 m/s (s)"),
    ("peak_joint_speed_rad_s", "peak joint speed, 0–0.2 m/s (rad/s)"),
    ("peak_motor_power_w", "peak motor power, 0–0.2 m/s (W)"),
)
TRANSFER_ROW = "transfer {name}: survival (s) / heading RMS (m/s)"
TRANSFER_KEYS = ("_survival_s", "_perpetual", "_heading_rms_mps")
"""The endings of a transfer row's keys (``transfer_<name><ending>``)."""


def format_value(value: Any, perpetual: bool | None = None) -> str:
    """A metric for the table; None is "—"; a survival time with
    ``perpetual`` set reads "perpetual"."""
    if perpetual:
        return "perpetual"
    if value is None:
        return "—"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.3g}" if abs(value) < 1000 else f"{value:.0f}"
    if isinstance(value, (list, tuple)):
        return "(" + ", ".join(format_value(v) for v in value) + ")"
    if isinstance(value, Mapping):
        defined = {k: v for k, v in value.items() if v is not None}
        if not defined:
            return "—"
        joint = max(defined, key=lambda k: defined[k])
        return f"{format_value(defined[joint])} ({joint})"
    return str(value)


def survival_value(metrics: Mapping[str, Any], key: str, perpetual_key: str | None) -> str:
    """A survival cell: "perpetual" when ``perpetual_key`` says so, "not perpetual" when
    it alone was measured and says not, else the seconds of ``key``."""
    perpetual = None if perpetual_key is None else metrics.get(perpetual_key)
    if perpetual is False and metrics.get(key) is None:
        return "not perpetual"
    return format_value(metrics.get(key), perpetual)


def markdown_table(results: Mapping[str, Mapping[str, Any]]) -> str:
    """One row per metric that a controller has (all of them from a whole evaluation);
    per controller, our value and the paper's."""
    header = ["metric"]
    for name in results:
        column = PAPER_COLUMN.get(name, "trained")
        header += [f"{name} (ours)", f"paper: {PAPER_TITLE[column]}"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]

    def row(label: str, cells: list[str]) -> None:
        lines.append("| " + " | ".join([label, *cells]) + " |")

    for key, label in ROWS:
        perpetual_key = key[:-2] + "_perpetual" if key.endswith("N_s") else None
        if not any(key in metrics or perpetual_key in metrics for metrics in results.values()):
            continue
        cells = []
        for name, metrics in results.items():
            paper = PAPER[PAPER_COLUMN.get(name, "trained")].get(key)
            cells += [survival_value(metrics, key, perpetual_key), format_value(paper)]
        row(label, cells)
    names = sorted({k.removeprefix("transfer_").removesuffix(suffix)
                    for m in results.values() for k in m for suffix in TRANSFER_KEYS
                    if k.startswith("transfer_") and k.endswith(suffix)},
                   key=lambda n: (n != "nominal", n))  # fmt: skip
    for transfer in names:
        cells = []
        for metrics in results.values():
            survival = survival_value(metrics, f"transfer_{transfer}_survival_s",
                                      f"transfer_{transfer}_perpetual")  # fmt: skip
            rms = format_value(metrics.get(f"transfer_{transfer}_heading_rms_mps"))
            cells += [f"{survival} / {rms}", "—"]
        row(TRANSFER_ROW.format(name=transfer), cells)
    return "\n".join(lines) + "\n\n" + CITATION + "\n"
