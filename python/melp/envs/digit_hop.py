"""``melp/DigitHop-v0``: Digit hopping under the MELP phase controller."""

from __future__ import annotations

import weakref
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np

from melp import rendering
from melp._core import ACTION_NAMES, OBSERVATION_NAMES
from melp.hopping import HopLoop, HopOptions, HopWorld, SingleSimulation

RESET_OPTIONS = ("command", "schedule")


class DigitHopEnv(gym.Env):
    """Agility's Digit hopping in MuJoCo, driven through the MELP phase controller.

    ## Description
    The agent is the high-level Model Embedded Linear Policy of Soni et al.: every
    control step (1 ms) it sees the torso attitude and the errors to a SLIP
    reference trajectory, re-planned by the Rust core at every touchdown from the
    robot's state (eq. 3) and the stiffness the agent chooses, and outputs the
    14 actions of eq. (5). The phase controller (Rust) turns them into the 20
    motor torques: in stance, scaled torques for hip roll, hip pitch and knee
    (eqs. 6–7) and ankle targets through a fitted ankle transmission (eqs. 8–9);
    in flight, a foot trajectory (eqs. 10–12) tracked through leg inverse
    kinematics and joint PD; hip yaw by PD to its target; arms held by PD. The
    action is for the left leg; the right leg receives its mirror image (the
    lateral actions negated: the paper's F = ±1). Touchdown is detected from the
    shin spring's deflection on a leg whose sole is near the ground (from the
    leg's kinematics; ``controller=PAPER_PHASE_DETECTION`` of
    ``melp.digit.controller`` for the paper's spring-only test), liftoff when
    the base is back at its touchdown height.

    ## Action Space
    ``Box(-10, 10, (14,), float64)``, dimensionless (scaled by the controller):

    | index | name              | meaning                                          |
    |-------|-------------------|--------------------------------------------------|
    | 0, 1  | hip_roll_p, _v    | stance hip-roll torque, position / velocity part |
    | 2, 3  | hip_pitch_p, _v   | stance hip-pitch torque parts                    |
    | 4, 5  | knee_p, knee_v    | stance knee torque parts                         |
    | 6     | knee_lateral      | knee torque difference between legs (F = ±1)     |
    | 7, 8  | toe_pitch, _roll  | stance ankle targets relative to the ankle (rad) |
    | 9     | foot_x            | flight foot placement x (× S_xf = 20 → m)        |
    | 10    | foot_x_residual   | flight foot x residual (× S_xf' = 10 → m)        |
    | 11    | foot_y_residual   | flight foot y residual (× S_yf = 20 → m)         |
    | 12    | hip_yaw           | hip-yaw target (rad)                             |
    | 13    | stiffness         | SLIP stiffness (× 1e4 → N/m, clipped to [2e3, 1e5]) |

    ## Observation Space
    ``Box(-inf, inf, (14,), float64)``, eq. (4). Errors are desired − actual; the
    frame is the heading frame at the last touchdown, origin at the feet's
    midpoint; desired values come from the SLIP reference and the command.

    | index | name               | unit  |
    |-------|--------------------|-------|
    | 0, 1  | roll, pitch        | rad   |
    | 2, 3  | roll_rate, pitch_rate (base frame) | rad/s |
    | 4     | yaw_error          | rad   |
    | 5–7   | x_error, y_error, z_error | m |
    | 8–10  | xdot_error, ydot_error, zdot_error | m/s |
    | 11    | hop_velocity_error (command − mean velocity of the last hop) | m/s |
    | 12    | nominal_foot_x = 0.5 ẋ T_s | m |
    | 13    | bias (the constant 1) | – |

    ## Rewards
    Eq. (13): ``exp(-100 roll²) + exp(-100 pitch²) + exp(-30 yaw_error²) +
    exp(-10 hop_velocity_error²) + 0.2`` in flight (weights: controller option
    ``reward_weights``, ``flight_reward``). The controller option
    ``reward_form="velocity_gated"`` (reward shaping, not the paper's) pays
    ``k_4 (1 + k_1 + k_2 + k_3)`` instead of the kernels' sum ``k_1 + … + k_4``
    (roll, pitch, yaw error, hop velocity error, in that order), plus the same
    flight bonus: the attitude earns only as far as the hop velocity tracks
    the command.

    ## Starting State
    Standing on the nominal joint angles with the closed chains solved, soles level
    and touching the ground (on a slope, the lowest edge of each on it), at rest;
    the start counts as a touchdown (a SLIP hop is planned).

    ## Episode End
    Terminated when |roll| or |pitch| > 0.6 rad (``max_tilt``), when the base is
    less than 0.55 m above the feet's touchdown midpoint (``min_height``), or when
    the simulation diverges (``info["diverged"]``). Truncated after ``max_seconds``.

    ## Arguments
    ``gymnasium.make("melp/DigitHop-v0", **options)``:

    | option | type | default | meaning |
    |---|---|---|---|
    | model_path | str \\| None | None | Agility's ``digit-v3.xml`` (default: embedded model) |
    | terrain | str | "flat" | flat, slope, steps, single_step, rough (melp.digit.terrain) |
    | slope_deg | float | 0.0 | slope of "slope" (deg, positive = uphill along +x) |
    | step_height | float | 0.05 | height of "steps" and "single_step", bumps of "rough" (m) |
    | push_force | (fx, fy, fz) | (0, 0, 0) | force on the base during every stance (N, world) |
    | obs_noise | float | 0.0 | std of Gaussian noise on the observations (their units), in [0, 1] |
    | randomize_scales | float | 0.0 | controller scale factors × U[1−r, 1+r] per episode |
    | torque_limit_scale | float | 1.0 | motor torque limits × this, in (0, 1] |
    | max_seconds | float | 15.0 | episode length (s), in (0, 3600] |
    | terrain_seed | int | 0 | seed of the "rough" height field |
    | controller | dict | {} | controller constants to override (digit.controller.DEFAULT_CONFIG) |
    | law | str | "melp" | control law: "melp", "raibert" or "slip" (see below) |
    | render_mode | str \\| None | None | "rgb_array" (offscreen, headless), "human" (viewer) |

    A policy file records the controller options it was trained with
    (``SparseLinearPolicy.controller_options``, e.g. ``hip_yaw_in_stance``): pass
    them as ``controller=policy.controller_options`` to run it as trained.

    ``law="raibert"`` (Raibert's hopping controller) or ``law="slip"`` (task-space
    SLIP trajectory tracking) runs a hand-tuned baseline of the paper's Table I
    instead of the MELP phase controller: it **ignores the action** (``step`` still
    takes one of the action space), while observation, reward, phases and episode
    end are the same (``melp.hopping.LAWS``; gains: controller options ``raibert``,
    ``slip_tracking``).

    ``reset(options={"command": (vx, vy, yaw), "schedule": name})``: heading velocity
    (m/s), lateral velocity (m/s), heading yaw (rad), held or scheduled (one of
    ``melp.hopping.SCHEDULES``); ``env.unwrapped.set_command(vx, vy, yaw)`` changes
    it mid-episode. ``env.unwrapped.model`` / ``.data`` are the live MuJoCo objects.

    ## Version History
    * v0: initial version.
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 50}
    observation_names: tuple[str, ...] = tuple(OBSERVATION_NAMES)
    action_names: tuple[str, ...] = tuple(ACTION_NAMES)

    def __init__(
        self,
        model_path: str | None = None,
        terrain: str = "flat",
        slope_deg: float = 0.0,
        step_height: float = 0.05,
        push_force: tuple[float, float, float] = (0.0, 0.0, 0.0),
        obs_noise: float = 0.0,
        randomize_scales: float = 0.0,
        torque_limit_scale: float = 1.0,
        max_seconds: float = 15.0,
        terrain_seed: int = 0,
        controller: dict[str, Any] | None = None,
        law: str = "melp",
        render_mode: str | None = None,
        width: int = 640,
        height: int = 480,
        **unknown: Any,
    ):
        if unknown:
            raise ValueError(
                f"unknown options {sorted(unknown)} for melp/DigitHop-v0 (see DigitHopEnv)"
            )
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, "
                f"got {render_mode!r}"
            )
        self.world = HopWorld(HopOptions.from_kwargs(
            model_path=None if model_path is None else str(model_path), terrain=terrain,
            slope_deg=slope_deg, step_height=step_height, push_force=push_force,
            obs_noise=obs_noise, randomize_scales=randomize_scales,
            torque_limit_scale=torque_limit_scale, max_seconds=max_seconds,
            terrain_seed=terrain_seed, controller=controller or {}, law=law,
        ))  # fmt: skip
        self.model = self.world.model
        self.data = mujoco.MjData(self.model)
        self.controller = self.world.controller(nsim=1)
        self._loop = HopLoop(self.world, SingleSimulation(self.model, self.data), self.controller)
        self.render_mode = render_mode
        self.width, self.height = width, height
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (14,), np.float64)
        self.action_space = gym.spaces.Box(-10.0, 10.0, (14,), np.float64)
        self.metadata = {**self.metadata, "render_fps": round(1.0 / self.world.control_dt / 20)}
        self._report: dict[str, np.ndarray] | None = None
        self._ctrl: np.ndarray | None = None  # a baseline's next controls
        self._steps = 0
        self._renderer: mujoco.Renderer | None = None
        self._viewer = None

    # ------------------------------------------------------------------ API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        if seed is not None:
            if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
                raise ValueError(f"seed must be None or a non-negative integer, got {seed!r}")
            seed = int(seed)
        if options is not None and not isinstance(options, dict):
            raise ValueError(f"options must be None or a dict, got {options!r}")
        options = dict(options or {})
        unknown = sorted(set(options) - set(RESET_OPTIONS))
        if unknown:
            raise ValueError(f"unknown reset options {unknown}; known: {list(RESET_OPTIONS)}")
        # A failed reset changes nothing: the random generator is restored.
        rng, rng_seed = self._np_random, self._np_random_seed
        rng_state = None if rng is None else rng.bit_generator.state
        try:
            super().reset(seed=seed)
            command = options.get("command", (0.0, 0.0, 0.0))
            episode_seed = self.world.episode_seed(self.np_random)
            schedule = self.world.schedule(command, options.get("schedule", "constant"),
                                           episode_seed)  # fmt: skip
            self._report = self._loop.reset([schedule], [episode_seed])
        except (ValueError, TypeError):
            self._np_random, self._np_random_seed = rng, rng_seed
            if rng is not None:
                rng.bit_generator.state = rng_state
            raise
        self._ctrl = self._loop.first_controls() if self._loop.acts_alone else None
        self._steps = 0
        if self.render_mode == "human":
            self.render()
        return self._report["observation"][0].copy(), self._info()

    def step(self, action):
        try:
            action = np.asarray(action, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"action must be 14 numbers, got {action!r:.80}") from None
        if action.shape != (14,):
            raise ValueError(f"action must have shape (14,), got {action.shape}")
        if self._report is None:
            raise ValueError("call reset() before step()")
        if self._loop.acts_alone:  # a hand-tuned baseline: the action is ignored
            self._report, self._ctrl = self._loop.step(self._ctrl)
        else:
            self._report, _ = self._loop.step(self.controller.act(action[None]))
        self._steps += 1
        terminated = bool(self._report["terminated"][0])
        truncated = not terminated and self._steps >= self.world.max_steps
        if self.render_mode == "human":
            self.render()
        observation = self._report["observation"][0].copy()
        return observation, float(self._report["reward"][0]), terminated, truncated, self._info()

    def set_command(self, heading_velocity: float, lateral_velocity: float,
                    heading_yaw: float) -> None:  # fmt: skip
        """Holds a new command (m/s, m/s, rad) from now on."""
        self.controller.set_command(0, heading_velocity, lateral_velocity, heading_yaw)

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode")
            return None
        if self.render_mode == "human":
            if self._viewer is None:
                from mujoco import viewer

                self._viewer = viewer.launch_passive(self.model, self.data)
            self._viewer.sync()
            return None
        if self._renderer is None:
            rendering.require_backend()  # a clear error naming what to install
            self._renderer = mujoco.Renderer(self.model, self.height, self.width)
            # Free the GL context at exit, before Python tears OpenGL down.
            self._close_renderer = weakref.finalize(self, self._renderer.close)
        camera = mujoco.MjvCamera()
        camera.lookat[:] = self.data.qpos[:3]
        camera.distance, camera.azimuth, camera.elevation = 3.0, 90.0, -15.0
        self._renderer.update_scene(self.data, camera=camera)
        return self._renderer.render()

    def close(self) -> None:
        if self._renderer is not None:
            self._close_renderer()
            self._renderer = None
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None

    # -------------------------------------------------------------- details
    def _info(self) -> dict[str, Any]:
        r = self._report
        return {
            "phase": "flight" if r["flight"][0] else "stance",
            "touchdowns": int(r["touchdowns"][0]),
            "base_velocity": r["base_velocity"][0].copy(),
            "diverged": bool(r["diverged"][0]),
            "reference": r["reference"][0].copy(),
            "command": r["command"][0].copy(),
            "time": float(r["time"][0]),
        }
