"""A lane's native path: the controller's law inside MuJoCo's step (:mod:`posture_mj.native`).

:func:`native_law` decides, once per lane, whether the lane runs its controller as the
``posture_mj.feedback`` plugin, and why not when it does not (the reason goes into
``Trajectory.metadata["native_reason"]``).  On the native path the lane's rollout model
carries one plugin instance with a group of actuators per replica, :class:`NativeDrive`
writes each path's parameters and the hold (``ctrl_every``) into its group's plugin state
and feeds only the additive inputs, and the lane steps whole sample intervals as
``Batch.rollout`` segments: Python runs per sample, not per step.

:func:`in_layout` chooses how the model carries the law, mirroring the Python path:

- **applied** mode when every actuator is a plain joint motor and the model's sensor stage is
  on (the plugin runs there; the Python path then writes
  ``gear * ctrl`` into ``qfrc_applied`` with MuJoCo's actuation stage off,
  :func:`.packing.direct_joint_forces`): the plugin writes its joints' ``qfrc_applied`` in
  the position-sensor stage and the drive the base forces (``gear * add``); else
  **actuator** mode (``ctrl`` = the additive inputs, ``actuator_force = ctrl + u``);
- the controller noise ``B xi`` **in the step** when the law drives exactly the model's joint
  actuators (in their order) and the plugin was built with numpy's ziggurat: each path's
  controller stream (its SFC64 state words) goes into its group's state, and the plugin
  draws the same variates the Python path draws.  Otherwise (and then in actuator mode) the
  engine draws it into ``ctrl``;
- the platform's white noise **in the step** in applied mode when the perturbation is a
  :class:`~posture_mj.perturbations.WhiteNoise` and the plugin was built with numpy's
  ziggurat: each path's platform stream goes into its group's state and the plugin writes
  the base forces too, so the engine feeds no input at all (``Batch.rollout`` without
  ``control``); at a sample the lane reads the base acceleration back for the records.

At a sample the lane calls ``mj_forward`` (which recomputes the feedback where a control
update falls, exactly as the coming step will) and reads the held feedback ``u`` from the
plugin state: the recorded control is ``u + add``, the force applied over the step from
``t_k``, as on the Python path (``force_sampling="start"``).
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from ..controllers import Delayed
from ..errors import PostureError
from ..native import (
    LAWS,
    MAX_N,
    NativeLaw,
    delay_offset,
    noise_offset,
    platform_offset,
    state_size,
)
from ..perturbations import WhiteNoise
from .inputs import ControlInputs
from .packing import direct_joint_forces, plain_motors

#: ``simulate(native=...)`` values.
NATIVE_CHOICES = (None, True, False)


def _owner(cls: type, name: str) -> type | None:
    return next((c for c in cls.__mro__ if name in c.__dict__), None)


def _unfit(controller: Any) -> str | None:
    """Why ``controller`` (or the law a ``Delayed`` wraps) has no native law, or None."""
    name = getattr(controller, "name", type(controller).__name__)
    if getattr(controller, "native_spec", None) is None:
        return f"controller {name!r} has no native path"
    if _owner(type(controller), "__call__") is not _owner(type(controller), "native_spec"):
        return (f"controller {name!r} ({type(controller).__name__}) redefines __call__ "
                "without native_spec")
    if isinstance(controller, Delayed):
        return _unfit(controller.inner)
    return None


def _why_not(request: Any, controller: Any) -> tuple[NativeLaw | None, str]:
    """The lane's law, or None and the reason for the Python path."""
    name = getattr(controller, "name", type(controller).__name__)
    unfit = _unfit(controller)
    if unfit is not None:
        return None, unfit
    spec = controller.native_spec
    m = request.model.mjmodel
    if m.opt.integrator != int(mujoco.mjtIntegrator.mjINT_EULER):
        return None, "the native plugin is held over a step: Euler integrator only"
    if request.force_sampling != "start":
        return None, (f"force_sampling={request.force_sampling!r} records the control of "
                      "every step (Python path)")
    law = spec(request.dt)
    if law is None:
        return None, f"controller {name!r} has no native form for these parameters"
    if law.law not in LAWS or not law.actuators or max(law.actuators) >= m.nu \
            or list(law.actuators) != sorted(set(law.actuators)):
        raise PostureError(f"controller {name!r} gave an invalid native law {law!r}")
    if np.asarray(law.params).shape[-1] != law.n_params:
        raise PostureError(f"controller {name!r}: native law {law.law!r} of {law.n} "
                           f"actuators needs {law.n_params} parameters")
    if law.n > MAX_N:
        return None, f"the native plugin drives at most {MAX_N} actuators per path"
    if not plain_motors(m)[list(law.actuators)].all():
        return None, ("the native plugin writes its actuators' forces itself: they must be "
                      "plain joint motors (fixed gain 1, no bias, dynamics or limits)")
    if law.index == "path" and int(request.path_ids.max()) >= len(law.params):
        return None, f"controller {name!r} has per-path parameters for fewer paths"
    return law.for_control_period(request.ctrl_every * request.dt), "native"


def native_law(request: Any, controller: Any) -> tuple[NativeLaw | None, str]:
    """``(law, "native")`` when the lane runs natively, else ``(None, reason)``; with
    ``request.native`` True a reason is a :class:`PostureError`."""
    if request.native is False:
        return None, "native=False"
    law, reason = _why_not(request, controller)
    if law is not None:
        from ..native.build import ensure

        ok, why = ensure()
        if not ok:
            law, reason = None, why
    if law is None and request.native:
        raise PostureError(f"native=True, but {reason}")
    return law, reason


#: A bound on numpy's standard normal variates (its ziggurat's tail from a 53-bit uniform
#: stays below 14): with ``|sigma / sqrt(dt)| <= DBL_MAX / _XI_BOUND`` no in-step product
#: ``xi * sigma / sqrt(dt)`` overflows.
_XI_BOUND = 16.0


def in_layout(law: NativeLaw, model: Any, noise_b: np.ndarray | None,
              applied: bool = True, perturbation: Any = None,
              dt: float | None = None) -> NativeLaw:
    """``law`` with the lane's mode, in-step noise and in-step platform (module docstring);
    ``noise_b``: the controller's noise matrix (joint actuators x variates), None without
    noise; ``applied`` False: actuator mode (``LaneOptions.direct_forces=False``);
    ``perturbation``: the rollout's base perturbation, ``dt`` its time step (default: the
    model's).  A white noise so large that its accelerations could overflow stays with the
    engine, which stops the rollout at the first non-finite one with one clear error."""
    from ..native.build import noise_built

    in_step = noise_b is not None and noise_built() and noise_b.shape[1] <= MAX_N and \
        list(law.actuators) == [int(a) for a in model.joint_actuators]
    m = model.mjmodel
    sensors = not m.opt.disableflags & int(mujoco.mjtDisableBit.mjDSBL_SENSOR)  # the stage
    plain = applied and direct_joint_forces(m) is not None and sensors  # applied mode runs in
    mode = "applied" if plain and (noise_b is None or in_step) else "actuator"
    # exactly WhiteNoise (a subclass may draw otherwise), on a base the plugin can drive
    platform = 0
    if mode == "applied" and type(perturbation) is WhiteNoise and noise_built() and \
            0 < model.base.n <= MAX_N:
        s1 = perturbation.step_scale(model.default_dt if dt is None else dt, model.base.names)
        if (np.abs(s1) <= np.finfo(float).max / _XI_BOUND).all():
            platform = model.base.n
    return law.in_layout(mode, noise_b.shape[1] if in_step else 0, platform)


class NativeDrive:
    """The additive inputs the plugin does not draw itself (``ctrl`` in actuator mode, the
    base forces ``gear * add`` in ``qfrc_applied`` in applied mode, nothing with the
    platform in the step: ``seg_control`` None) and the plugin's state: ``(n_rows, state)``
    rows of ``[u, hold, params, delay line, noise block, platform block]``, one group per
    replica."""

    def __init__(self, sims: Any, inputs: ControlInputs, seg: int, law: NativeLaw,
                 params: np.ndarray, hold: int) -> None:
        self.inputs, self.law = inputs, law
        nsim, replicas, nu = inputs.held3.shape
        self.applied = law.mode == "applied"
        #: Nothing for the engine to feed: the plugin writes every force.
        self.silent = law.platform > 0
        if self.silent:
            self.control_spec, self.rows3 = 0, None
            self.seg_rows = self.seg_control = None
        elif self.applied:  # the base forces into qfrc_applied (the plugin writes its dofs)
            direct = direct_joint_forces(inputs.model.mjmodel)
            if direct is None:
                raise PostureError("internal: applied native mode without plain joint motors")
            self.dofs, self.gear = direct
            field, self.control_spec = "qfrc_applied", int(mujoco.mjtState.mjSTATE_QFRC_APPLIED)
            # only the base actuators' forces (the others: zero, the plugin writes them)
            cols = inputs.base_cols
            if isinstance(cols, slice) and cols.stop is not None:
                start = self.dofs.start
                self.dofs = slice(start + (cols.start or 0), start + cols.stop)
                self.gear, self.add_cols = self.gear[cols], cols
            else:
                self.add_cols = slice(None)
        else:
            field, self.control_spec = "ctrl", int(mujoco.mjtState.mjSTATE_CTRL)
        if not self.silent:
            live = sims.bind(field)
            width = live.shape[1] // replicas
            self.rows3 = live.reshape(nsim, replicas, width)
            self.seg_rows = np.zeros((nsim, seg, replicas, width))
            self.seg_control = self.seg_rows.reshape(nsim, seg, replicas * width)
        size = state_size(law.law, law.n, law.slots, law.noise, law.platform)
        state = sims.bind("plugin_state")
        if state.shape[1] != replicas * size:
            raise PostureError("internal: the native plugin state is not one group per "
                               "replica")
        #: ``(n_sim, R, size)`` live view of the instances' states.
        self.state3 = state.reshape(nsim, replicas, size)
        if not np.shares_memory(self.state3, state):
            raise PostureError("internal: the plugin state is not a view")
        rows = np.zeros((nsim * replicas, size))  # padding replicas: no feedback, no noise
        k, np_ = law.n, law.n_params
        rows[:, k] = hold
        rows[:len(params), k + 1:k + 1 + np_] = params
        if law.slots:  # the delay line: its delay, an empty queue
            at = delay_offset(law.law, k)
            rows[:, at] = law.delay
            rows[:, at + 1] = -1.0
        #: Where this step's in-step noise ``f`` lies in a group's state (None: no noise).
        self.f_at: int | None = None
        if law.noise:  # no step drawn, each path's controller stream, B, f = 0
            at = noise_offset(law.law, k, law.slots)
            rows[:, at] = -1.0
            words = inputs.ctrl_streams.words()  # the streams the Python path would draw
            rows[:len(words), at + 1:at + 5] = words.view(np.float64)
            b = np.asarray(inputs.noise_b, dtype=float)
            rows[:len(words), at + 5:at + 5 + b.size] = b.ravel()
            self.f_at = at + 5 + b.size
        #: Where the platform block starts in a group's state and this step's base
        #: accelerations lie in it (None: the engine draws them).
        self.platform_at: int | None = None
        self.acc_at: slice | None = None
        if law.platform:  # no step drawn, each path's platform stream, per base joint
            # [offset of its actuator from the group's first law actuator, s1, s2, acc]
            at = platform_offset(law.law, k, law.slots, law.noise)
            base = inputs.model.base
            rows[:, at] = -1.0
            words = inputs.platform_streams.words()
            rows[:len(words), at + 1:at + 5] = words.view(np.float64)
            s1 = inputs.perturbation.step_scale(inputs.dt, base.names)
            for b in range(law.platform):
                e = at + 5 + 4 * b
                rows[:, e] = int(base.actuator_ids[b]) - law.actuators[0]
                rows[:len(words), e + 1] = s1[b]  # padding replicas: no base motion
                rows[:, e + 2] = base.scale[b]
            self.platform_at, self.acc_at = at, slice(at + 8, at + 5 + 4 * law.platform, 4)
        self.state3[...] = rows.reshape(self.state3.shape)
        self.cols = np.asarray(law.actuators)

    def prepare(self, nb: int) -> None:
        """After a block is drawn (nothing to prepare)."""

    def park(self, dead: np.ndarray) -> None:
        """Ended rows: no feedback, no noise and no base force (parameters, held output, any
        delay line and noise block zero; the platform block's ``s2`` zero, its stream still
        drawn, so that the sample at which a path ends records the acceleration the Python
        path drew for it)."""
        k = self.law.n
        mask = np.asarray(dead).reshape(self.state3.shape[:2])
        self.state3[mask, :k] = 0.0
        if self.platform_at is None:
            self.state3[mask, k + 1:] = 0.0
        else:
            at = self.platform_at
            self.state3[mask, k + 1:at] = 0.0
            self.state3[mask, at + 7::4] = 0.0  # s2 of every base joint

    def feedback(self) -> np.ndarray:
        """``(n_rows, n)`` held feedback (valid after a forward at the current step)."""
        return self.state3[..., :self.law.n].reshape(-1, self.law.n)

    def noise(self) -> np.ndarray | None:
        """``(n_rows, n)`` this step's in-step noise ``f = B xi`` (valid after a forward at
        the current step), None when the engine draws the noise."""
        if self.f_at is None:
            return None
        return self.state3[..., self.f_at:self.f_at + self.law.n].reshape(-1, self.law.n)

    def platform_acc(self) -> np.ndarray | None:
        """``(n_rows, n_base)`` this step's base accelerations drawn in the step (valid after
        a forward at the current step), None when the engine draws them."""
        if self.acc_at is None:
            return None
        return self.state3[..., self.acc_at].reshape(-1, self.law.platform)

    def step(self, j: int) -> None:
        if self.silent:
            return
        if self.applied:
            np.multiply(self.inputs.add4[j][..., self.add_cols], self.gear,
                        out=self.rows3[..., self.dofs])
        else:
            np.copyto(self.rows3, self.inputs.add4[j])

    def segment(self, j: int, seg: int) -> None:
        if self.silent:
            return
        block = self.inputs.add4[j:j + seg].transpose(1, 0, 2, 3)
        if self.applied:  # joint dofs: zero here, written by the plugin
            np.multiply(block[..., self.add_cols], self.gear, out=self.seg_rows[..., self.dofs])
        else:
            np.copyto(self.seg_rows, block)


__all__ = ["NATIVE_CHOICES", "NativeDrive", "in_layout", "native_law"]
