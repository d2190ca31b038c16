"""A lane's native path: the controller's law inside MuJoCo's step (:mod:`posture_mj.native`).

:func:`native_law` decides, once per lane, whether the lane runs its controller as the
``posture_mj.feedback`` actuator plugin, and why not when it does not (the reason goes into
``Trajectory.metadata["native_reason"]``).  On the native path the lane's rollout model
carries one plugin instance with a group of actuators per replica, :class:`NativeDrive`
writes each path's parameters and the hold (``ctrl_every``) into its group's plugin state
and feeds only the additive
inputs (base accelerations and controller noise) as ``ctrl``, and the lane steps whole sample
intervals as ``Batch.rollout`` segments: Python runs per sample, not per step.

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
from ..native import LAWS, NativeLaw, state_size
from .inputs import ControlInputs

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


class NativeDrive:
    """Additive inputs as ``ctrl`` (the plugin adds its feedback) and the plugin's state:
    ``(n_rows, state)`` rows of ``[u, hold, params]``, one group per replica."""

    control_spec = int(mujoco.mjtState.mjSTATE_CTRL)

    def __init__(self, sims: Any, inputs: ControlInputs, seg: int, law: NativeLaw,
                 params: np.ndarray, hold: int) -> None:
        self.inputs, self.law = inputs, law
        nsim, replicas, nu = inputs.held3.shape
        self.rows3 = sims.bind("ctrl").reshape(nsim, replicas, nu)
        self.seg_rows = np.zeros((nsim, seg, replicas, nu))
        self.seg_control = self.seg_rows.reshape(nsim, seg, replicas * nu)
        size = state_size(law.law, law.n, law.slots)
        state = sims.bind("plugin_state")
        if state.shape[1] != replicas * size:
            raise PostureError("internal: the native plugin state is not one group per "
                               "replica")
        #: ``(n_sim, R, size)`` live view of the instances' states.
        self.state3 = state.reshape(nsim, replicas, size)
        if not np.shares_memory(self.state3, state):
            raise PostureError("internal: the plugin state is not a view")
        rows = np.zeros((nsim * replicas, size))  # padding replicas: no feedback
        k, np_ = law.n, law.n_params
        rows[:, k] = hold
        rows[:len(params), k + 1:k + 1 + np_] = params
        if law.slots:  # the delay line: its delay, an empty queue
            rows[:, k + 1 + np_] = law.delay
            rows[:, k + 2 + np_] = -1.0
        self.state3[...] = rows.reshape(self.state3.shape)
        self.cols = np.asarray(law.actuators)

    def prepare(self, nb: int) -> None:
        """After a block is drawn (nothing to prepare)."""

    def park(self, dead: np.ndarray) -> None:
        """Ended rows: no feedback (parameters, held output and any delay line zero)."""
        k = self.law.n
        mask = np.asarray(dead).reshape(self.state3.shape[:2])
        self.state3[mask, :k] = 0.0
        self.state3[mask, k + 1:] = 0.0

    def feedback(self) -> np.ndarray:
        """``(n_rows, n)`` held feedback (valid after a forward at the current step)."""
        return self.state3[..., :self.law.n].reshape(-1, self.law.n)

    def step(self, j: int) -> None:
        np.copyto(self.rows3, self.inputs.add4[j])

    def segment(self, j: int, seg: int) -> None:
        np.copyto(self.seg_rows, self.inputs.add4[j:j + seg].transpose(1, 0, 2, 3))


__all__ = ["NATIVE_CHOICES", "NativeDrive", "native_law"]
