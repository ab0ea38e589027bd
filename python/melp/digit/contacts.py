"""Which feet touch the ground, from MuJoCo's own collision detection, and how
well a controller's stance/flight phase agrees with it.

    from melp.digit.contacts import FootContacts, phase_agreement

    feet = FootContacts(model)                  # the soles and the ground of this model
    touching = feet.flags(data.qpos)            # (2,) bool: left, right sole on the ground
    forces = feet.normal_forces(data)           # (2,) N, after mj_forward(model, data)
    ...                                         # per control step: log flight, touching
    result = phase_agreement(flight, touching, dt=0.001)
    result.agreement, result.false_touchdowns, result.median_delay_s

Rules that matter:

* A foot touches the ground when MuJoCo's collision detection, run at the
  given ``qpos``, finds an active contact between a geom of its toe-roll body
  and a geom of the world body (the floor, a slope, the steps or the height
  field of every terrain). The flags are computed on a private ``MjData``:
  the caller's data is never written, so measuring cannot change a run.
* ``phase_agreement`` takes per-control-step logs of one episode:
  ``flight[k]`` (the controller's phase after step ``k``) and ``touching[k]``
  (the flags of the same state, (T,) or (T, 2)). The physical phase is flight
  when no foot touches. A touchdown is a step where the controller goes from
  flight to stance; it is false when no foot touches then. Its delay is
  counted from the first contact after the last real flight, a spell of at
  least ``min_flight_s`` without contact (so a 1 ms flicker of the contact
  does not restart the clock).
* It is the same measurement for every controller (MELP, Raibert,
  SLIP-tracking): it only reads logs.
* The table's controller phase is the phase machine's ``airborne`` log: its
  flight once the soles are seen to clear the ground after a liftoff
  (``airborne_sole_speed``). The law's own flight (the ``flight`` log) starts
  at the liftoff, 6–8 ms before the feet leave (its retraction is what lifts
  them); the table's ``law-phase agreement`` is measured on it.
* :meth:`FootContacts.normal_forces` is the ground's normal force on each sole
  (MuJoCo's contact forces) and :class:`SoleForces` records it through a
  batched rollout: it tells a sole that still pushes on the ground from one
  merely grazing it. The table's ``flight-touching force`` is the median force on the
  soles over the steps the controller calls flight while a sole touches.
* :func:`longest_airborne_compression` is the longest a shin spring stays
  compressed with no foot on the ground (the table's last column, at the
  controller's ``sustained_deflection``): the margin of the touchdown test that
  recognises a landing on a step up by a compression sustained ``sustained_time``.

``python -m melp.digit.contacts [--controller initial] [--commands 0,0.1,0.2,0.3]
[--seconds 15] [--paper]`` prints these figures for a controller (default the
shipped warm start; ``raibert``, ``slip``, ``trained`` or a policy file;
``--paper``: with the paper's phase detection,
:data:`melp.digit.controller.PAPER_PHASE_DETECTION`).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from collections.abc import Callable, Iterator
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from melp.cli import ArgumentParser

from .model import FOOT_BODIES, SIDES, SPRING_JOINTS

if TYPE_CHECKING:
    from melp.rollout import BatchRollout


class FootContacts:
    """Per-foot contact flags of a Digit model (either model, any terrain)."""

    def __init__(self, model: mujoco.MjModel):
        try:
            bodies = [model.body(FOOT_BODIES[side]).id for side in SIDES]
        except KeyError:
            raise ValueError(f"the model has no foot bodies {list(FOOT_BODIES.values())}") from None
        self.model = model
        self._data = mujoco.MjData(model)
        self._foot_of_body = {body: leg for leg, body in enumerate(bodies)}
        self._ground = set(np.flatnonzero(model.geom_bodyid == 0).tolist())
        if not self._ground:
            raise ValueError("the model has no ground geom (no geom on the world body)")

    def flags(self, qpos: np.ndarray) -> np.ndarray:
        """(2,) bool: whether the left and right soles touch the ground at
        ``qpos`` (nq,); ``qpos`` may also be (n, nq), giving (n, 2)."""
        qpos = np.asarray(qpos, dtype=np.float64)
        nq = self.model.nq
        if qpos.ndim not in (1, 2) or qpos.shape[-1] != nq:
            raise ValueError(f"qpos must have shape ({nq},) or (n, {nq}), got {qpos.shape}")
        if not np.all(np.isfinite(qpos)):
            raise ValueError("qpos must be finite")
        if qpos.ndim == 2:
            return np.stack([self.flags(q) for q in qpos]) if len(qpos) else np.zeros((0, 2), bool)
        m, d = self.model, self._data
        d.qpos[:] = qpos
        mujoco.mj_kinematics(m, d)
        mujoco.mj_collision(m, d)
        touching = np.zeros(2, dtype=bool)
        for leg, _ in self._sole_contacts(d):
            touching[leg] = True
        return touching

    def normal_forces(self, data: mujoco.MjData) -> np.ndarray:
        """(2,) N: the normal force the ground exerts on the left and right soles
        in ``data``, an ``MjData`` of this model after ``mj_forward`` (or
        ``mj_step``): the sum of MuJoCo's contact forces (``mj_contactForce``)
        over the contacts :meth:`flags` counts. Reads ``data`` only."""
        if not isinstance(data, mujoco.MjData) or data.qpos.shape != (self.model.nq,):
            raise ValueError(f"data must be an MjData of this model (nq = {self.model.nq}), "
                             f"got {type(data).__name__}")  # fmt: skip
        forces, wrench = np.zeros(2), np.zeros(6)
        for leg, index in self._sole_contacts(data):
            mujoco.mj_contactForce(self.model, data, index, wrench)
            forces[leg] += wrench[0]  # the contact frame's first axis is the normal
        return forces

    def _sole_contacts(self, data: mujoco.MjData) -> Iterator[tuple[int, int]]:
        """(leg, contact index) of each active contact between a sole and the ground."""
        m = self.model
        for index, contact in enumerate(data.contact[: data.ncon]):
            if contact.exclude != 0:
                continue
            for geom, other in ((contact.geom1, contact.geom2), (contact.geom2, contact.geom1)):
                leg = self._foot_of_body.get(int(m.geom_bodyid[geom]))
                if leg is not None and int(other) in self._ground:
                    yield leg, index


class SoleForces:
    """The ground's normal force on each sole of every simulation of a
    :class:`melp.rollout.BatchRollout`, after each control step: pass it as
    ``run(on_step=...)``, then :meth:`log` is (T, B, 2) N, aligned with the
    rollout's logs (zero once a simulation has ended). Each state is copied out
    of the batch (``get_data``) and ``mj_forward`` run on the copy, with the
    controls just applied: measuring cannot change the run."""

    def __init__(self, rollout: BatchRollout):
        self._rollout = rollout
        self._feet = FootContacts(rollout.world.model)
        self._data = mujoco.MjData(rollout.world.model)
        self._rows: list[np.ndarray] = []

    def __call__(self, report: dict, stepped: np.ndarray) -> None:
        model, data = self._feet.model, self._data
        row = np.zeros((self._rollout.nsim, 2))
        for sim in np.flatnonzero(stepped):
            self._rollout.batch.get_data(int(sim), data)
            mujoco.mj_forward(model, data)
            row[sim] = self._feet.normal_forces(data)
        self._rows.append(row)

    def log(self) -> np.ndarray:
        """(T, B, 2): the forces (N) recorded so far, left and right sole."""
        return np.stack(self._rows) if self._rows else np.zeros((0, self._rollout.nsim, 2))


@dataclasses.dataclass(frozen=True)
class PhaseAgreement:
    """How a controller's phase log agrees with the feet's contacts."""

    agreement: float
    """Fraction of control steps whose phase is the physical one (flight when
    no foot touches, stance otherwise)."""
    touchdowns: int
    """Flight-to-stance changes of the controller."""
    false_touchdowns: int
    """Touchdowns with no foot touching the ground (in mid-air)."""
    delays_s: np.ndarray
    """Delay (s) of each true touchdown after the first contact of its landing."""
    stance_airborne: float
    """Fraction of the controller's stance steps with no foot touching."""
    flight_touching: float
    """Fraction of the controller's flight steps with a foot touching."""

    @property
    def median_delay_s(self) -> float:
        """Median of :attr:`delays_s` (s); NaN without a true touchdown."""
        return float(np.median(self.delays_s)) if self.delays_s.size else math.nan


def phase_agreement(
    flight: np.ndarray, touching: np.ndarray, dt: float, min_flight_s: float = 0.02
) -> PhaseAgreement:
    """Agreement, false touchdowns and touchdown delays of one episode's logs.

    ``flight``: (T,) bool, the controller's phase after each control step;
    ``touching``: (T,) or (T, 2) bool, the feet's contact flags of the same
    states (:meth:`FootContacts.flags`); ``dt``: the control period (s);
    ``min_flight_s``: the shortest spell without contact that counts as a
    flight when timing a landing (s; 20 ms: longer than the contact's
    flickers, shorter than any hop's flight).
    """
    flight = np.asarray(flight)
    touching = np.asarray(touching)
    if flight.ndim != 1 or flight.dtype != bool:
        raise ValueError(f"flight must be a (T,) bool array, got {flight.dtype} {flight.shape}")
    if touching.dtype != bool or touching.shape not in ((len(flight),), (len(flight), 2)):
        raise ValueError(
            f"touching must be a bool array of shape ({len(flight)},) or ({len(flight)}, 2), "
            f"got {touching.dtype} {touching.shape}"
        )
    for name, value in (("dt", dt), ("min_flight_s", min_flight_s)):
        if isinstance(value, bool) or not isinstance(value, (int, float)) \
                or not math.isfinite(value) or value <= 0:  # fmt: skip
            raise ValueError(f"{name} must be a positive number of seconds, got {value!r}")
    if len(flight) == 0:
        raise ValueError("the logs are empty")
    contact = touching.any(axis=1) if touching.ndim == 2 else touching
    touchdowns = np.flatnonzero(flight[:-1] & ~flight[1:]) + 1
    false = touchdowns[~contact[touchdowns]]
    landings = _landings(contact, max(1, round(min_flight_s / dt)))
    delays = []
    for k in touchdowns[contact[touchdowns]]:
        earlier = landings[landings <= k]
        if earlier.size:
            delays.append((k - earlier[-1]) * dt)
    stance = ~flight
    return PhaseAgreement(
        agreement=float(np.mean(flight == ~contact)),
        touchdowns=int(touchdowns.size),
        false_touchdowns=int(false.size),
        delays_s=np.asarray(delays, dtype=float),
        stance_airborne=float(np.mean(~contact[stance])) if stance.any() else 0.0,
        flight_touching=float(np.mean(contact[flight])) if flight.any() else 0.0,
    )


def _runs(flags: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """First step and one past the last step of each run of True in ``flags`` (T,)."""
    edges = np.diff(np.r_[False, flags, False].astype(np.int8))
    return np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)


def flight_spells(contact: np.ndarray, min_flight: int) -> tuple[np.ndarray, np.ndarray]:
    """The first step and the landing step (the first contact after it) of each
    spell of at least ``min_flight`` steps without contact (``contact``: (T,)
    bool) that ends in a landing."""
    starts, ends = _runs(~contact)  # ends: the first contact after the spell
    long = (ends - starts >= min_flight) & (ends < len(contact))
    return starts[long], ends[long]


def check_logs(logs: dict, keys: tuple[str, ...], dt: float, sim: int,
               min_flight_s: float) -> None:  # fmt: skip
    """ValueError unless ``logs`` (of ``BatchRollout.run(log=True)``) hold
    ``keys``, ``dt`` and ``min_flight_s`` are positive numbers of seconds and
    ``sim`` is one of their simulations."""
    missing = sorted(set(keys) - set(logs))
    if missing:
        raise ValueError(f"logs lack {missing}: pass the logs of BatchRollout.run(log=True)")
    for name, value in (("dt", dt), ("min_flight_s", min_flight_s)):
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be a positive number of seconds, got {value}")
    nsim = np.shape(logs[keys[0]])[1]
    if not 0 <= sim < nsim:
        raise ValueError(f"sim must be in [0, {nsim}), got {sim}")


def _landings(contact: np.ndarray, min_flight: int) -> np.ndarray:
    """Steps of first contact after a spell of at least ``min_flight`` steps
    without contact."""
    return flight_spells(contact, min_flight)[1]


def longest_airborne_compression(compression: np.ndarray, touching: np.ndarray,
                                 threshold: float) -> int:  # fmt: skip
    """The longest run of steps (T,) in which a shin spring is compressed past
    ``threshold`` (rad) while no foot touches the ground: ``compression`` is
    (T, 2) rad, ``touching`` (T,) or (T, 2) bool. A landing on a step up is
    recognised by a compression sustained longer than any such run
    (``sustained_deflection`` for ``sustained_time`` of the controller)."""
    contact = touching.any(axis=1) if touching.ndim == 2 else touching
    longest = 0
    for leg in range(compression.shape[1]):
        starts, ends = _runs((compression[:, leg] > threshold) & ~contact)
        if starts.size:
            longest = max(longest, int(np.max(ends - starts)))
    return longest


def agreement_table(commands: list[float], seconds: float, controller: str = "initial",
                    config: dict | None = None) -> str:  # fmt: skip
    """A Markdown table of :func:`phase_agreement` for ``controller`` (a name or
    policy file of :func:`melp.eval.controllers.resolve_controller`) at each
    heading velocity (m/s), one batched rollout of ``seconds``, with the
    controller options ``config``; its last column is
    :func:`longest_airborne_compression` at the ``sustained_deflection``."""
    from melp._core import MIRROR_HINGE_SIGN
    from melp.eval.controllers import resolve_controller
    from melp.rollout import BatchRollout

    chosen = resolve_controller(controller)
    n = len(commands)
    rollout = BatchRollout(
        nsim=n, **chosen.world_options({"max_seconds": seconds, "controller": config or {}})
    )
    forces = SoleForces(rollout)
    result = rollout.run(**chosen.run_arguments(n), commands=[(v, 0.0, 0.0) for v in commands],
                         log=True, on_step=forces)  # fmt: skip
    dt, sole_forces = rollout.world.control_dt, forces.log().sum(axis=2)
    model = rollout.world.model
    shins = [model.joint(SPRING_JOINTS[side]).qposadr[0] for side in SIDES]
    sign = np.array([1.0, MIRROR_HINGE_SIGN])  # loading is negative in the left leg
    threshold = rollout.world.options.controller["sustained_deflection"]  # as run
    rows = ["| command (m/s) | agreement | law-phase agreement | false touchdowns | touchdowns "
            "| median delay (ms) "
            "| stance airborne | flight touching | flight-touching force (N, median) "
            "| survived (s) | mean x velocity (m/s) | longest airborne compression (ms) |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for b, command in enumerate(commands):
        length = int(result.lengths[b])
        flight = result.logs["airborne"][:length, b]
        touching = result.logs["foot_contact"][:length, b]
        r = phase_agreement(flight, touching, dt)
        law = phase_agreement(result.logs["flight"][:length, b], touching, dt)
        loaded = sole_forces[:length, b][flight & touching.any(axis=1)]
        x = result.logs["base_position"][:length, b, 0]
        compression = -sign * result.logs["qpos"][:length, b][:, shins]
        compressed_aloft = longest_airborne_compression(compression, touching, threshold) * dt
        rows.append(f"| {command:.2f} | {r.agreement:.3f} | {law.agreement:.3f} "
                    f"| {r.false_touchdowns} | {r.touchdowns} "
                    f"| {1e3 * r.median_delay_s:.1f} | {r.stance_airborne:.3f} "
                    f"| {r.flight_touching:.3f} | {np.median(loaded) if loaded.size else 0.0:.0f} "
                    f"| {length * dt:.2f} | {(x[-1] - x[0]) / (length * dt):+.3f} "
                    f"| {1e3 * compressed_aloft:.0f} |")  # fmt: skip
    return "\n".join(rows)


def diagnostic_parser(prog: str, description: str, commands: str,
                      controller: str) -> argparse.ArgumentParser:  # fmt: skip
    """The options the diagnostics of ``melp.digit`` share: ``--commands``
    (heading velocities, m/s), ``--seconds`` and ``--controller``, with these
    defaults; :func:`run_diagnostic` checks them. A malformed or unknown
    option is one line on stderr and exit code 2 (:class:`melp.cli.ArgumentParser`)."""
    parser = ArgumentParser(prog=prog, description=description)
    parser.add_argument("--commands", default=commands,
                        help="heading velocities, m/s (default: %(default)s)")  # fmt: skip
    parser.add_argument("--seconds", type=float, default=15.0,
                        help="episode length, s (default: %(default)s)")  # fmt: skip
    parser.add_argument("--controller", default=controller,
                        help="initial (the warm start), trained, raibert, slip or a policy "
                             "PATH.json (default: %(default)s)")  # fmt: skip
    return parser


MAX_LOGGED_SECONDS = 1200.0
"""The most simulated seconds, summed over its episodes, that a diagnostic
runs: it logs every control step's state (about 1 kB per step and episode)."""


def check_logged_seconds(episodes: int, seconds: float) -> None:
    """ValueError when ``episodes`` episodes of ``seconds`` each would log more
    than :data:`MAX_LOGGED_SECONDS`."""
    if episodes * seconds > MAX_LOGGED_SECONDS:
        raise ValueError(f"{episodes} episodes of {seconds:g} s are {episodes * seconds:g} "
                         f"simulated s to log; a diagnostic logs at most "
                         f"{MAX_LOGGED_SECONDS:g} s")  # fmt: skip


def run_diagnostic(parser: argparse.ArgumentParser, argv: list[str] | None,
                   table: Callable[[argparse.Namespace, list[float]], str]) -> int:  # fmt: skip
    """Prints ``table(args, commands)`` for the parsed ``argv``, an episode per
    command of at most :data:`MAX_LOGGED_SECONDS` in all; bad input (and any
    ``ValueError`` of the table) is one line on stderr and exit code 2."""
    args = parser.parse_args(argv)
    try:
        commands = [float(v) for v in args.commands.split(",")]
    except ValueError:
        commands = []
    if not commands or not all(math.isfinite(v) for v in commands):
        print(f"error: --commands must be numbers separated by commas, got {args.commands!r}",
              file=sys.stderr)  # fmt: skip
        return 2
    if not (math.isfinite(args.seconds) and args.seconds > 0):
        print(f"error: --seconds must be a positive number, got {args.seconds}", file=sys.stderr)
        return 2
    try:
        check_logged_seconds(len(commands), args.seconds)
        print(table(args, commands))
    except ValueError as error:
        print(f"error: {str(error).splitlines()[0]}", file=sys.stderr)
        return 2
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = diagnostic_parser("python -m melp.digit.contacts",
                               "Phase agreement, false touchdowns and touchdown delay of a "
                               "controller.", "0,0.1,0.2,0.3", "initial")  # fmt: skip
    parser.add_argument("--paper", action="store_true",
                        help="the paper's phase detection (PAPER_PHASE_DETECTION)")  # fmt: skip

    def table(args: argparse.Namespace, commands: list[float]) -> str:
        from melp.digit.controller import PAPER_PHASE_DETECTION

        config = PAPER_PHASE_DETECTION if args.paper else {}
        return agreement_table(commands, args.seconds, args.controller, config)

    return run_diagnostic(parser, argv, table)


if __name__ == "__main__":
    sys.exit(main())
