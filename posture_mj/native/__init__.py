"""Native (in-step) feedback: the ``posture_mj.feedback`` MuJoCo plugin.

The plugin (``feedback.c``) computes ``actuator_force = ctrl + u`` for the joint actuators it
drives (or, in its applied mode, ``qfrc_applied = gear (ctrl + u)`` on their joints), with
``u`` a state-feedback law evaluated inside MuJoCo's step and held for ``hold`` physics steps,
plus optionally the controller and platform noise drawn in the step (docstring of
``feedback.c``; build and cache: :mod:`.build`; the engine's use: :mod:`posture_mj.rollout.lane`;
[docs/native.md](../../docs/native.md)).

A controller offers a native path by a method ``native_spec(dt) -> NativeLaw | None``; the
core knows no particular controller, only this description:

- ``law``: ``"linear"`` (``u = G z + c``, ``z = (q, qdot)`` of the driven joints) or
  ``"onoff"`` (Chow & Jacobson's eqs 14/15/38);
- ``actuators``: the model's actuator ids the plugin drives, ascending (the plugin orders an
  instance's actuators by id, and ``z`` follows that order);
- ``params``: the law's numbers (:func:`linear_params`, :func:`onoff_params`), shared
  ``(n_params,)`` or one row per path ``(m, n_params)`` indexed by ``index``: ``"row"`` (the
  path's position in the batch) or ``"path"`` (its global path number);
- ``delay``: seconds by which the output acts late (``posture_mj.controllers.Delayed``; a
  delay line in the plugin state of ``slots`` entries, which the engine sizes from the
  control period with :meth:`NativeLaw.for_control_period`).

The engine then chooses how the lane's model carries it (:meth:`NativeLaw.in_layout`):

- ``mode``: ``"actuator"`` (``actuator_force = ctrl + u`` in the actuation stage) or
  ``"applied"`` (``qfrc_applied = gear (ctrl + u)`` in the position-sensor stage, with
  MuJoCo's actuation stage off, as the Python path steps plain joint motors);
- ``noise``: standard normal variates per step of the controller noise ``B xi`` that the
  plugin draws itself (0: none, or the engine draws it into ``ctrl``);
- ``platform``: base joints whose white-noise acceleration
  (:class:`~posture_mj.perturbations.WhiteNoise`) the plugin draws itself and applies as
  base forces (applied mode only; 0: the engine feeds the base forces).

The engine writes each path's parameters and the hold into its replica's plugin state, so one
compiled model serves every gain and control rate.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

PLUGIN_NAME = "posture_mj.feedback"
LAWS = ("linear", "onoff")
#: How the plugin applies its output (config ``mode``).
MODES = ("actuator", "applied")
#: Most actuators per group and noise variates per step (``MAX_N`` of feedback.c).
MAX_N = 32
#: Scalars of the on-off law before its matrices (order of feedback.c).
ONOFF_SCALARS = ("omega1", "omega2", "k", "g0", "gamma", "c0", "gravity", "inertia",
                 "phi_stiffness", "phi_damping")


@dataclass(frozen=True)
class NativeLaw:
    """A controller's law as the plugin computes it (see the module docstring)."""

    law: str
    actuators: tuple[int, ...]
    params: np.ndarray
    index: str = "shared"
    delay: float = 0.0
    slots: int = 0
    mode: str = "actuator"
    noise: int = 0
    platform: int = 0

    def in_layout(self, mode: str, noise: int, platform: int = 0) -> NativeLaw:
        """This law as a lane's model carries it (``mode``, ``noise``, ``platform``: module
        docstring)."""
        if mode not in MODES or noise < 0 or platform < 0 or (platform and mode != "applied"):
            raise ValueError(f"mode must be one of {MODES}, noise >= 0 and platform >= 0 "
                             "(> 0 in applied mode only)")
        return replace(self, mode=mode, noise=int(noise), platform=int(platform))

    def for_control_period(self, period: float) -> NativeLaw:
        """This law with its delay line sized for updates every ``period`` seconds: the
        updates of one delay plus two (plus one as margin), none without a delay."""
        slots = int(self.delay // period) + 3 if self.delay > 0 else 0
        return replace(self, slots=slots)

    @property
    def n(self) -> int:
        return len(self.actuators)

    @property
    def n_params(self) -> int:
        return n_params(self.law, self.n)

    def rows(self, path_ids: np.ndarray, rows: slice) -> np.ndarray:
        """``(n, n_params)`` parameters of a lane's paths (global ids ``path_ids``, batch
        rows ``rows``)."""
        p = np.asarray(self.params, dtype=float)
        n = len(path_ids)
        if self.index == "shared":
            return np.broadcast_to(p, (n, p.shape[-1]))
        if self.index == "row":
            return p[rows]
        return p[np.asarray(path_ids)]


def n_params(law: str, n: int) -> int:
    return 2 * n * n + n if law == "linear" else len(ONOFF_SCALARS) + n * n + n


def delay_offset(law: str, n: int) -> int:
    """Where a group's delay line starts in its state (after ``u``, the hold, the params)."""
    return n + 1 + n_params(law, n)


def noise_offset(law: str, n: int, slots: int = 0) -> int:
    """Where a group's noise block starts in its state (after the delay line)."""
    return delay_offset(law, n) + (4 + slots * (1 + n) if slots > 0 else 0)


def platform_offset(law: str, n: int, slots: int = 0, noise: int = 0) -> int:
    """Where a group's platform block starts in its state (after the noise block)."""
    return noise_offset(law, n, slots) + (5 + n * noise + n if noise > 0 else 0)


def state_size(law: str, n: int, slots: int = 0, noise: int = 0, platform: int = 0) -> int:
    """Plugin state per group (replica): held ``u`` (n), the hold, the parameters; with a
    delay line (``slots`` > 0) the delay, the last update's step, the queue's count and head
    and ``slots`` entries ``[t, u]``; with in-step noise (``noise`` = m > 0) the step last
    drawn, the SFC64 generator's four 64-bit words (stored bit for bit), ``B`` (n x m) and
    this step's ``f = B xi`` (n); with the platform in the step (``platform`` = nb > 0) the
    step last drawn, the platform stream's four words and per base joint ``[offset of its
    actuator from the group's first law actuator, sigma / sqrt(dt), PrescribedBase.scale,
    this step's acceleration]``."""
    return platform_offset(law, n, slots, noise) + (5 + 4 * platform if platform > 0 else 0)


def linear_params(gain: np.ndarray, offset: np.ndarray) -> np.ndarray:
    """Parameters of ``u = G z + c`` (``gain`` ``(n, 2n)``, ``offset`` ``(n,)``)."""
    return np.concatenate([np.asarray(gain, float).ravel(), np.asarray(offset, float)])


def onoff_params(scalars: dict[str, float], p_transpose: np.ndarray,
                 gear: np.ndarray) -> np.ndarray:
    """Parameters of the on-off law: the scalars of :data:`ONOFF_SCALARS`, ``P^T`` (joint
    torques from paper moments) and the actuators' gears."""
    return np.concatenate([[float(scalars[k]) for k in ONOFF_SCALARS],
                           np.asarray(p_transpose, float).ravel(), np.asarray(gear, float)])


def add_plugin(spec, law: NativeLaw, instance: str = "posture_mj_feedback",
               config_params: bool = False, hold: int = 1, groups: int = 1,
               actuators: list[str] | None = None) -> None:
    """Give ``spec`` (an ``MjSpec``) the plugin: one instance driving ``law.actuators`` (or
    the actuators named ``actuators``: ``groups`` groups of ``law.n``, in id order, each with
    its own state).  ``config_params``: the law's (shared) parameters and ``hold`` in the
    instance config (a self-contained model); else zero parameters and hold 1, which the
    engine overwrites in the plugin state per path."""
    spec.activate_plugin(PLUGIN_NAME)
    inst = spec.add_plugin(name=instance, plugin_name=PLUGIN_NAME, active=True)
    config = {"n": str(law.n), "law": law.law, "groups": str(int(groups))}
    if law.slots:
        config["slots"] = str(int(law.slots))
    if law.mode != "actuator":
        config["mode"] = law.mode
    if law.noise:
        config["noise"] = str(int(law.noise))
    if law.platform:
        config["platform"] = str(int(law.platform))
    if config_params:
        if law.index != "shared":
            raise ValueError("per-path parameters cannot go into one instance config")
        config["params"] = " ".join(repr(float(v)) for v in np.asarray(law.params).ravel())
        config["hold"] = str(int(hold))
        if law.slots:
            config["delay"] = repr(float(law.delay))
    inst.config = config
    targets = [spec.actuators[int(a)] for a in law.actuators] if actuators is None else \
        [spec.actuator(name) for name in actuators]
    for act in targets:
        act.plugin.plugin_name = PLUGIN_NAME
        act.plugin.name = instance
        act.plugin.active = True


def available() -> bool:
    """Whether the plugin is (built and) loaded in this process; builds it on first call."""
    from .build import ensure

    return ensure()[0]


__all__ = ["LAWS", "MAX_N", "MODES", "PLUGIN_NAME", "NativeLaw", "add_plugin", "available",
           "delay_offset", "linear_params", "noise_offset", "onoff_params", "platform_offset",
           "state_size"]
