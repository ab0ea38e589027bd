"""``python -m melp.play``: run one controller once and look at it.

    python -m melp.play --controller initial --command 0.1,0,0 --seconds 10 \\
        --video run.mp4 --plot run.png --log run.npz --heatmap policy.png

Without ``--video`` and with a display it replays the run in MuJoCo's viewer
in real time; with ``--video`` it renders headless (``import melp`` selects
OSMesa when there is no display) from a camera that follows the robot from the
side, over a checker floor under a sky. ``--plot`` draws the paper's Figs. 4–6
for the run, ``--heatmap`` its Fig. 3 (the policy matrix, trainable entries
marked ``*``). Progress goes to stderr; bad input is one line on stderr and
exit code 2, before anything runs or is written.

Rules that matter:

* The run is a :class:`melp.rollout.BatchRollout` of one simulation, seeded
  like ``env.reset(seed=N)``; the same arguments give the same run.
* ``--log out.npz`` holds, per control step (T rows, ``dt`` = the control step):

  | key | shape | meaning |
  |---|---|---|
  | ``time`` | (T,) | time since the start (s) |
  | ``qpos``, ``qvel`` | (T, nq), (T, nv) | MuJoCo's state after the step (base: world frame) |
  | ``phase`` | (T,) int8 | the controller's phase: 1 flight, 0 stance |
  | ``airborne`` | (T,) bool | its estimate of the feet off the ground (flight, soles risen) |
  | ``contact`` | (T,) bool | the simulator's: any contact (False = flight) |
  | ``command`` | (T, 3) | by ``--schedule``: heading m/s, lateral m/s, heading yaw rad |
  | ``observation`` | (T, 14) | the policy's observation (eq. 4) |
  | ``controller``, ``law``, ``source`` | () str | the controller as named, its law, its file |
  | ``model`` | () str | the Digit model: ``embedded`` or the XML path given |
  | ``options`` | () str | the world options, JSON |
  | ``weights``, ``mask`` | (14, 14) | the policy matrix (policies only) |
  | ``fell`` | () bool | the episode ended before ``--seconds`` |
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import threading
import time
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from melp._core import ACTION_NAMES, OBSERVATION_NAMES
from melp.digit import FOOT_SITES, build_spec
from melp.digit.controller import DEFAULT_CONFIG
from melp.digit.model import FLOOR_GEOM
from melp.digit.terrain import TERRAINS, apply_terrain, single_step_height, steps_height
from melp.eval.cli import OneLineParser, user_error
from melp.eval.controllers import Controller, resolve_controller
from melp.eval.metrics import touchdown_indices
from melp.eval.trials import attitude_from_quaternion
from melp.hopping import SCHEDULES, HopOptions, HopWorld
from melp.rollout import BatchRollout

VIDEO_FPS = 30
VIDEO_SIZE = (480, 848)  # height, width (multiples of 16 for H.264)
MIN_FLIGHT = 0.05  # s, as melp.eval's touchdowns
PROGRESS_EVERY = 2.0  # s of simulated time
VIEWER_CLOSE_S = 10.0  # s, the longest wait for the viewer to close its window


# --- the run -------------------------------------------------------------------


def world_options(args: argparse.Namespace) -> dict[str, Any]:
    options: dict[str, Any] = {
        "terrain": args.terrain, "slope_deg": args.slope_deg, "step_height": args.step_height,
        "push_force": args.push, "obs_noise": args.obs_noise, "max_seconds": args.seconds,
    }  # fmt: skip
    if args.model_path is not None:
        options["model_path"] = args.model_path
    return options


def simulate(controller: Controller, options: dict[str, Any], command: tuple[float, ...],
             seed: int, progress: bool = True,
             schedule: str = "constant") -> dict[str, Any]:  # fmt: skip
    """One run; the rollout's logs (T, ...) of simulation 0 plus contacts and labels."""
    rollout = BatchRollout(nsim=1, **controller.world_options(options))
    ncon = rollout.batch.bind("ncon")
    contact: list[bool] = []
    next_report = [PROGRESS_EVERY]
    wall = time.perf_counter()

    def on_step(report: dict, stepped: np.ndarray) -> None:
        contact.append(bool(ncon.reshape(1, -1)[0, 0] > 0))
        t = float(report["time"][0])
        if progress and t >= next_report[0]:
            next_report[0] += PROGRESS_EVERY
            print(f"[play] {t:.0f} / {options['max_seconds']:g} s simulated "
                  f"({time.perf_counter() - wall:.0f} s)", file=sys.stderr, flush=True)  # fmt: skip

    result = rollout.run(**controller.run_arguments(1), commands=[command], seeds=[seed],
                         schedule=schedule, log=True, on_step=on_step)  # fmt: skip
    logs = {k: v[:, 0] for k, v in result.logs.items()}
    # A contact is read one substep behind the state; close enough at 0.5 ms.
    logs["contact"] = np.array(contact, dtype=bool)
    logs["fell"] = bool(result.terminated[0])
    logs["dt"] = rollout.world.control_dt
    logs["schedule"] = schedule
    return logs


def save_log(path: Path, logs: dict[str, Any], controller: Controller,
             options: dict[str, Any]) -> None:  # fmt: skip
    record = {k: logs[k] for k in ("time", "qpos", "qvel", "phase", "airborne", "contact",
                                   "command", "observation", "fell")}  # fmt: skip
    record.update(controller=controller.name, law=controller.law, source=controller.source,
                  model=options.get("model_path") or "embedded",
                  options=json.dumps(options))  # fmt: skip
    if controller.policy is not None:
        record.update(weights=controller.policy.weights, mask=controller.policy.mask)
    np.savez_compressed(path, **record)


# --- video and viewer -------------------------------------------------------------


def render_model(options: dict[str, Any]) -> mujoco.MjModel:
    """The run's model with a sky, a checker floor and lights (same qpos layout)."""
    spec = build_spec(options.get("model_path"))
    apply_terrain(spec, options["terrain"], options["slope_deg"], options["step_height"])
    spec.add_texture(name="sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
                     builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT, rgb1=(0.45, 0.65, 0.9),
                     rgb2=(0.05, 0.1, 0.2), width=512, height=3072)  # fmt: skip
    spec.add_texture(name="checker", type=mujoco.mjtTexture.mjTEXTURE_2D,
                     builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER, rgb1=(0.32, 0.36, 0.42),
                     rgb2=(0.22, 0.25, 0.3), width=512, height=512,
                     mark=mujoco.mjtMark.mjMARK_EDGE, markrgb=(0.5, 0.55, 0.6))  # fmt: skip
    floor_material = spec.add_material(name="floor", texrepeat=(2.0, 2.0), texuniform=True,
                                       reflectance=0.0)  # fmt: skip
    floor_material.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "checker"
    for geom in spec.geoms:
        if geom.name == FLOOR_GEOM:
            geom.material, geom.rgba = "floor", (1.0, 1.0, 1.0, 1.0)
            if geom.type == mujoco.mjtGeom.mjGEOM_PLANE:
                geom.size = (0.0, 0.0, 0.25)  # infinite, grid spacing for the renderer
    spec.worldbody.add_light(pos=(0.0, -2.0, 4.0), dir=(0.1, 0.25, -1.0), castshadow=True,
                             diffuse=(0.7, 0.7, 0.7), specular=(0.2, 0.2, 0.2),
                             type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL)  # fmt: skip
    spec.visual.headlight.ambient = (0.35, 0.35, 0.35)
    spec.visual.headlight.diffuse = (0.4, 0.4, 0.4)
    spec.visual.quality.shadowsize = 2048
    spec.visual.global_.offwidth, spec.visual.global_.offheight = VIDEO_SIZE[1], VIDEO_SIZE[0]
    return spec.compile()


CAMERAS = {"low": (3.5, 5.0, 0.55), "high": (4.0, -12.0, 0.7)}
"""Side cameras (distance m, elevation deg, look-at height m above the base's
ground). ``low`` sits about 25 cm over the floor, looking up at the robot, so
that the feet in flight stand out against the far floor; ``high`` looks down
over the near edge of the steps and bumps, which would hide the feet."""


def ground_height(x: float, options: dict[str, Any]) -> float:
    """Height (m) of the terrain's surface at ``x`` (m) along the hopping direction."""
    if options["terrain"] == "slope":
        return x * math.tan(math.radians(options["slope_deg"]))
    if options["terrain"] == "steps":
        return steps_height(x, options["step_height"])
    if options["terrain"] == "single_step":
        return single_step_height(x, options["step_height"])
    return 0.0


def _follow(camera: mujoco.MjvCamera, base: np.ndarray, options: dict[str, Any]) -> None:
    """The side camera (from the robot's right), following the base over its ground."""
    low = options["terrain"] in ("flat", "slope")
    distance, elevation, height = CAMERAS["low" if low else "high"]
    camera.lookat[:] = (base[0], base[1], ground_height(base[0], options) + height)
    camera.distance, camera.azimuth, camera.elevation = distance, 90.0, elevation


def write_video(path: Path, logs: dict[str, Any], options: dict[str, Any]) -> int:
    """Renders the logged run to ``path`` (H.264 mp4); returns the frame count."""
    import imageio.v2 as imageio

    model = render_model(options)
    data = mujoco.MjData(model)
    every = max(1, round(1.0 / (VIDEO_FPS * logs["dt"])))
    frames = range(0, len(logs["time"]), every)
    camera = mujoco.MjvCamera()
    smoothed = logs["qpos"][0, :3].copy()
    renderer = mujoco.Renderer(model, *VIDEO_SIZE)
    try:
        with imageio.get_writer(path, fps=VIDEO_FPS, codec="libx264", quality=7,
                                macro_block_size=16) as writer:  # fmt: skip
            for n, k in enumerate(frames):
                data.qpos[:] = logs["qpos"][k]
                mujoco.mj_forward(model, data)
                smoothed += 0.2 * (logs["qpos"][k, :3] - smoothed)
                _follow(camera, smoothed, options)
                renderer.update_scene(data, camera=camera)
                writer.append_data(renderer.render())
                if n and n % (VIDEO_FPS * 5) == 0:
                    print(f"[play] video: {n} / {len(frames)} frames", file=sys.stderr, flush=True)
    finally:
        renderer.close()
    return len(frames)


def view(logs: dict[str, Any], options: dict[str, Any]) -> int:
    """Replays the run in MuJoCo's viewer in real time (until the window closes);
    returns the control steps shown."""
    from mujoco import viewer

    model = render_model(options)
    data = mujoco.MjData(model)
    shown = 0
    before = set(threading.enumerate())
    with viewer.launch_passive(model, data) as handle:
        start = time.perf_counter()
        for k, t in enumerate(logs["time"]):
            if not handle.is_running():
                break
            data.qpos[:] = logs["qpos"][k]
            mujoco.mj_forward(model, data)
            handle.sync()
            shown += 1
            time.sleep(max(0.0, t - (time.perf_counter() - start)))
    # The viewer's window thread destroys its window after the handle closes; an
    # exit before that (GLFW terminating under it) crashes the process.
    for thread in set(threading.enumerate()) - before:
        thread.join(timeout=VIEWER_CLOSE_S)
    return shown


# --- the paper's figures ------------------------------------------------------------


def _hop_table(logs: dict[str, Any], model: mujoco.MjModel) -> dict[str, np.ndarray]:
    """Per hop (touchdown to touchdown, from the simulator's contacts): hop-mean
    heading velocity, and the left foot's placement at touchdown (heading frame,
    relative to the base, m)."""
    dt = logs["dt"]
    tds = touchdown_indices(logs["contact"], dt, MIN_FLIGHT)
    data = mujoco.MjData(model)
    sole = model.site(FOOT_SITES["left"]).id
    placement = []
    for k in tds:
        data.qpos[:] = logs["qpos"][k]
        mujoco.mj_kinematics(model, data)
        yaw = logs["command"][k, 2]
        d = data.site_xpos[sole, :2] - logs["qpos"][k, :2]
        placement.append(math.cos(yaw) * d[0] + math.sin(yaw) * d[1])
    qpos = logs["qpos"]
    yaw = logs["command"][tds[:-1], 2]
    disp = qpos[tds[1:], :2] - qpos[tds[:-1], :2]
    period = np.diff(tds) * dt
    velocity = (np.cos(yaw) * disp[:, 0] + np.sin(yaw) * disp[:, 1]) / np.maximum(period, 1e-9)
    return {"touchdowns": tds, "velocity": velocity, "placement": np.array(placement)}


def _policy_foot_targets(logs: dict[str, Any], controller: Controller,
                         touchdowns: np.ndarray) -> np.ndarray | None:  # fmt: skip
    """The policy's flight foot target x (m, heading frame; eq. 10:
    ``S_xf a_9 + S_xf' a_10``) at the last flight step before each touchdown."""
    policy = controller.policy
    if policy is None:
        return None
    scale = DEFAULT_CONFIG["foot_scale"]
    obs = logs["observation"][np.maximum(touchdowns - 1, 0)]
    actions = ((obs - policy.observation_mean) / policy.observation_std) @ policy.weights.T
    return scale[0] * actions[:, 9] + scale[1] * actions[:, 10]


def write_plot(path: Path, logs: dict[str, Any], controller: Controller,
               options: dict[str, Any]) -> None:  # fmt: skip
    """Figs. 4 (tracking), 5 (phase portraits) and 6 (foot placement) of the run."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    model = _plain_model(options)
    t, qpos, qvel, command = logs["time"], logs["qpos"], logs["qvel"], logs["command"]
    hops = _hop_table(logs, model)
    tds = hops["touchdowns"]
    yaw_actual = attitude_from_quaternion(qpos[:, 3:7])[:, 2]
    c, s = np.cos(command[:, 2]), np.sin(command[:, 2])
    v_heading = c * qvel[:, 0] + s * qvel[:, 1]
    v_lateral = -s * qvel[:, 0] + c * qvel[:, 1]

    def hop_mean(axis: int) -> tuple[np.ndarray, np.ndarray]:
        if tds.size < 2:
            return np.zeros(0), np.zeros(0)
        yaw = command[tds[:-1], 2]
        d = qpos[tds[1:], :2] - qpos[tds[:-1], :2]
        along = np.cos(yaw) * d[:, 0] + np.sin(yaw) * d[:, 1]
        across = -np.sin(yaw) * d[:, 0] + np.cos(yaw) * d[:, 1]
        period = np.diff(tds) * logs["dt"]
        return t[tds[1:]], (along if axis == 0 else across) / period

    fig, axes = plt.subplots(2, 3, figsize=(16, 8.5), constrained_layout=True)
    vx, vy, yaw = (float(v) for v in command[0])
    schedule = logs.get("schedule", "constant")
    title = f"{controller.name} ({controller.law}), command ({vx:.3g} m/s, {vy:.3g} m/s, " \
            f"{yaw:.3g} rad)" + ("" if schedule == "constant" else f" by {schedule}") + \
            f", {options['terrain']}" + (", fell" if logs["fell"] else "")  # fmt: skip
    fig.suptitle(title)
    for ax, axis, actual, label in ((axes[0, 0], 0, v_heading, "heading"),
                                    (axes[0, 1], 1, v_lateral, "lateral")):  # fmt: skip
        ax.plot(t, actual, color="0.75", lw=0.6, label="base velocity")
        ht, hv = hop_mean(axis)
        ax.plot(ht, hv, "o-", ms=3, color="tab:blue", label="hop-mean velocity")
        ax.plot(t, command[:, axis], "--", color="tab:red", label="command")
        ax.set(xlabel="time (s)", ylabel=f"{label} velocity (m/s)",
               title=f"Fig. 4: {label} velocity tracking")  # fmt: skip
        ax.legend(loc="best", fontsize=8)
    ax = axes[0, 2]
    ax.plot(t, np.degrees(yaw_actual), color="tab:blue", label="torso yaw")
    ax.plot(t, np.degrees(command[:, 2]), "--", color="tab:red", label="command")
    ax.set(xlabel="time (s)", ylabel="heading yaw (deg)", title="Fig. 4: heading yaw")
    ax.legend(loc="best", fontsize=8)

    settled = t >= min(1.0, t[-1] / 2)
    for ax, joint in ((axes[1, 0], "hip-pitch"), (axes[1, 1], "knee")):
        for side, color in (("left", "tab:blue"), ("right", "tab:orange")):
            j = model.joint(f"{side}-{joint}")
            q, qd = qpos[:, j.qposadr[0]], qvel[:, j.dofadr[0]]
            ax.plot(q[settled], qd[settled], lw=0.5, color=color, label=side)
        ax.set(xlabel=f"{joint} angle (rad)", ylabel=f"{joint} velocity (rad/s)",
               title=f"Fig. 5: {joint} phase portrait (after the first second)")  # fmt: skip
        ax.legend(loc="best", fontsize=8)

    ax = axes[1, 2]
    if tds.size >= 2:
        ax.plot(hops["velocity"], hops["placement"][1:], "o", ms=4, color="tab:blue",
                label="measured at touchdown (left sole − base)")  # fmt: skip
        targets = _policy_foot_targets(logs, controller, tds)
        if targets is not None:
            ax.plot(hops["velocity"], targets[1:], "x", ms=5, color="tab:red",
                    label="policy target x (eq. 10)")  # fmt: skip
        ax.legend(loc="best", fontsize=8)
    else:
        ax.text(0.5, 0.5, "fewer than two hops", ha="center", transform=ax.transAxes)
    ax.set(xlabel="hop-mean heading velocity (m/s)", ylabel="foot placement x (m)",
           title="Fig. 6: foot placement per hop")  # fmt: skip
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _plain_model(options: dict[str, Any]) -> mujoco.MjModel:
    spec = build_spec(options.get("model_path"))
    apply_terrain(spec, options["terrain"], options["slope_deg"], options["step_height"])
    return spec.compile()


def write_heatmap(path: Path, controller: Controller) -> None:
    """Fig. 3: the policy matrix (symmetric log colour scale), ``*`` = trainable."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import SymLogNorm

    policy = controller.policy
    weights, mask = policy.weights, policy.mask
    limit = max(float(np.abs(weights).max()), 1e-3)
    fig, ax = plt.subplots(figsize=(9, 8), constrained_layout=True)
    image = ax.imshow(weights, cmap="RdBu_r",
                      norm=SymLogNorm(linthresh=1e-2, vmin=-limit, vmax=limit))  # fmt: skip
    for i, j in zip(*np.nonzero(mask), strict=True):
        ax.text(j, i, "*", ha="center", va="center", fontsize=14, color="k")
    ax.set_xticks(range(weights.shape[1]), policy.observation_names or OBSERVATION_NAMES,
                  rotation=60, ha="right")  # fmt: skip
    ax.set_yticks(range(weights.shape[0]), policy.action_names or ACTION_NAMES)
    ax.set(
        xlabel="observation (eq. 4)",
        ylabel="action (eq. 5)",
        title=f"Fig. 3: policy matrix of {controller.name} ({int(mask.sum())} trainable, *)",
    )
    fig.colorbar(image, ax=ax, label="weight (symmetric log scale)")
    fig.savefig(path, dpi=110)
    plt.close(fig)


# --- the command line ----------------------------------------------------------------


def _vector(name: str, text: str, size: int, labels: str) -> tuple[float, ...]:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) != size or not all(math.isfinite(v) for v in values):
        raise ValueError(f"{name} must be {size} finite numbers {labels}, got {text!r}")
    return values


def parser() -> argparse.ArgumentParser:
    p = OneLineParser(prog="python -m melp.play", description=__doc__.splitlines()[0],
                formatter_class=argparse.ArgumentDefaultsHelpFormatter)  # fmt: skip
    p.add_argument(
        "--controller", default="initial", help="initial, raibert, slip, trained or PATH.json"
    )
    p.add_argument(
        "--command",
        default="0,0,0",
        help="VX,VY,YAW: heading m/s, lateral m/s, heading yaw rad (negative: --command=-0.1,0,0)",
    )
    p.add_argument(
        "--schedule",
        default="constant",
        help=f"how the command evolves: one of {', '.join(SCHEDULES)} (melp.hopping.SCHEDULES)",
    )
    p.add_argument("--seconds", default="10", help="length of the run (s)")
    p.add_argument("--terrain", default="flat", help=f"one of {', '.join(TERRAINS)}")
    p.add_argument("--slope-deg", type=float, default=0.0, help="slope of --terrain slope")
    p.add_argument(
        "--step-height",
        type=float,
        default=0.05,
        help="step height of --terrain steps and single_step, bump height of rough (m)",
    )
    p.add_argument("--push", default="0,0,0", help="FX,FY,FZ on the base each stance (N, world)")
    p.add_argument("--obs-noise", type=float, default=0.0, help="observation noise std")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--model-path", default=None, help="Agility's digit-v3.xml")
    p.add_argument("--video", type=Path, help="write an mp4 (headless)")
    p.add_argument("--plot", type=Path, help="write Figs. 4-6 as a png")
    p.add_argument("--log", type=Path, help="write the per-step npz (keys in the docstring)")
    p.add_argument("--heatmap", type=Path, help="write Fig. 3 (the policy matrix) as a png")
    return p


def _check_output(name: str, path: Path | None, suffix: str) -> None:
    if path is None:
        return
    if path.suffix.lower() != suffix:
        raise ValueError(f"--{name} must end in {suffix}, got {str(path)!r}")
    if not path.resolve().parent.is_dir():
        raise ValueError(f"--{name}: directory {str(path.parent)!r} does not exist")


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        controller = resolve_controller(args.controller)
        command = _vector("--command", args.command, 3, "VX,VY,YAW")
        args.push = _vector("--push", args.push, 3, "FX,FY,FZ")
        try:
            args.seconds = float(args.seconds)
        except ValueError:
            raise ValueError(f"--seconds must be a number, got {args.seconds!r}") from None
        if not math.isfinite(args.seconds) or args.seconds <= 0:
            raise ValueError(f"--seconds must be a positive finite number, got {args.seconds}")
        if args.schedule not in SCHEDULES:
            raise ValueError(f"unknown schedule {args.schedule!r}; expected one of {SCHEDULES}")
        if args.terrain not in TERRAINS:
            raise ValueError(f"unknown terrain {args.terrain!r}; expected one of {TERRAINS}")
        for name, suffix in (("video", ".mp4"), ("plot", ".png"), ("log", ".npz"),
                             ("heatmap", ".png")):  # fmt: skip
            _check_output(name, getattr(args, name), suffix)
        if args.heatmap is not None and controller.policy is None:
            raise ValueError(f"--heatmap: controller {controller.name!r} has no policy matrix")
        if args.model_path is not None and not Path(args.model_path).is_file():
            raise ValueError(f"--model-path {args.model_path!r} does not exist")
        options = world_options(args)
        HopWorld(HopOptions.from_kwargs(**options))  # the world and its model, checked first
    except ValueError as error:
        return user_error("melp.play", error)

    if args.heatmap is not None:
        write_heatmap(args.heatmap, controller)
    outputs = (args.video, args.plot, args.log)
    viewer = args.video is None and bool(os.environ.get("DISPLAY"))
    if all(o is None for o in outputs) and not viewer:
        if args.heatmap is None:
            print("melp.play: no display: pass --video, --plot or --log to see the run",
                  file=sys.stderr)  # fmt: skip
        return 0
    print(f"[play] {controller.name} ({controller.source}), command {command}, "
          f"{args.seconds:g} s", file=sys.stderr)  # fmt: skip
    logs = simulate(controller, options, command, args.seed, progress=args.seconds > 3,
                    schedule=args.schedule)  # fmt: skip
    print(f"[play] {'fell after' if logs['fell'] else 'hopped for'} {logs['time'][-1]:.2f} s",
          file=sys.stderr)  # fmt: skip
    if args.log is not None:
        save_log(args.log, logs, controller, options)
    if args.plot is not None:
        write_plot(args.plot, logs, controller, options)
    if args.video is not None:
        frames = write_video(args.video, logs, options)
        print(f"[play] video: {frames} frames -> {args.video}", file=sys.stderr)
    elif viewer:
        shown = view(logs, options)
        print(f"[play] viewer: {shown} of {len(logs['time'])} control steps shown",
              file=sys.stderr)  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
