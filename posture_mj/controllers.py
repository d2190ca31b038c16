"""Controller plugins: the batched controller protocol and the registry.

Protocol
--------
A controller computes the controls of **all paths at once** from arrays of their states.  It
subclasses :class:`Controller` (or provides the same attributes):

``__init__(model, **params)``
    Build for a loaded :class:`~posture_mj.models.PostureModel`; bad parameters raise
    :class:`~posture_mj.errors.PostureError`.
``reset(n_paths)``
    Called once before a rollout.
``__call__(t, state) -> ndarray (n_paths, len(model.joint_actuators))``
    Controls of the joint actuators (not the prescribed base) for the current
    :class:`SimState`.  Must not keep references to ``state``'s arrays (they are live views).
``noise_matrix(dt) -> ndarray (n_actuators, k) or None``
    Optional white control noise: each physics step the engine adds ``B @ xi`` to the controls,
    ``xi ~ N(0, I_k)`` drawn per path from its controller stream.  For a white noise of
    intensity ``sigma`` (units sqrt(s) times the control's) ``B`` contains ``sigma / sqrt(dt)``.
    The noise is added at every physics step even when the controller runs slower.
``describe() -> dict``
    JSON-serialisable name and parameters for metadata.
``splittable`` (class attribute, default True)
    Whether the engine may split the paths among lanes (:mod:`posture_mj.rollout.lane`): each lane
    builds its own instance from the name and parameters and calls it with its own rows only.
    False for a controller whose parameters belong to row positions of the whole batch
    (``state_feedback_rows``); such a controller always runs in one lane.

Registry
--------
``make(name, model, **params)`` builds a controller; ``available()`` lists the names.  Built-in
controllers (package ``posture_mj_controllers``, folder ``controllers/``) register in code with
:func:`register`; third-party packages declare an entry point in the group
``posture_mj.controllers`` (``name = "package.module:factory"``).  The core never imports a
particular controller: it imports the built-in package and the entry points when first asked.
"""

from __future__ import annotations

import importlib
import threading
from collections.abc import Callable
from dataclasses import dataclass, replace
from importlib import metadata
from typing import Any

import numpy as np

from .errors import PostureError, unknown_name

ENTRY_POINT_GROUP = "posture_mj.controllers"
BUILTIN_PACKAGE = "posture_mj_controllers"

Factory = Callable[..., "Controller"]
_REGISTRY: dict[str, Factory] = {}
_loaded = False
_load_lock = threading.RLock()  # threads of a sweep may make the first controller together


@dataclass
class SimState:
    """What a controller sees at a control update (arrays are live, do not keep them).

    Attributes
    ----------
    t : float
        Simulation time (s).
    qpos, qvel : numpy.ndarray
        ``(n_paths, nq)`` and ``(n_paths, nv)`` MuJoCo states of all paths.
    batch : mujoco.batch.Batch or posture_mj.rollout.stepping.SingleSimulation
        The batch being stepped (a lane's), for model-based controllers that need ``M``,
        ``J`` ... (``batch.forward()`` then bound derived fields).  A lone simulation stepped
        every physics step is a ``SingleSimulation`` (one ``MjData``: ``reset``, ``bind``,
        ``forward``, ``step``, ``get_data``, ``get_model``).  With plain joint motors the
        engine applies their forces through ``qfrc_applied``
        (:func:`posture_mj.rollout.packing.direct_joint_forces`): the batch's ``ctrl``,
        ``actuator_force`` and ``qfrc_actuator`` are then zero.
    paths : numpy.ndarray
        Global path indices of the rows (for per-path parameters).
    base_acc : numpy.ndarray or None
        ``(n_paths, n_base)`` prescribed base accelerations over the coming step (known
        inputs for model-based controllers), or None.
    """

    t: float
    qpos: np.ndarray
    qvel: np.ndarray
    batch: Any
    paths: np.ndarray
    base_acc: np.ndarray | None = None


class Controller:
    """Base class of batched controllers (see the module docstring for the protocol)."""

    name: str = "controller"
    #: Whether a rollout may split the paths among lanes (see the module docstring).
    splittable: bool = True

    def __init__(self, model: Any) -> None:
        self.model = model

    @property
    def n_controls(self) -> int:
        return len(self.model.joint_actuators)

    def reset(self, n_paths: int) -> None:  # noqa: B027  (optional hook)
        """Prepare for a rollout of ``n_paths`` paths."""

    def __call__(self, t: float, state: SimState) -> np.ndarray:
        raise NotImplementedError

    def noise_matrix(self, dt: float) -> np.ndarray | None:
        """Per-step white control noise ``B`` (see the module docstring), or None."""
        return None

    def describe(self) -> dict[str, Any]:
        return {"name": self.name}


class Delayed(Controller):
    """A controller whose output acts ``delay`` seconds late: ``u(t) = inner(t - delay)``.

    Models feedback delays (neural transmission, muscle activation), e.g. the delayed control
    ``tau_bar(t - t0)`` of Hou et al. Sec. 5.3.  The inner law is evaluated on the current
    state at every control update and its output queued; before ``delay`` has elapsed the
    output computed at ``t = 0`` is applied (a constant initial history, as for a body held at
    its initial state before the start).  ``delay`` should be a multiple of the control period.
    """

    def __init__(self, inner: Controller, delay: float) -> None:
        from .errors import check_positive

        super().__init__(inner.model)
        self.inner = inner
        self.delay = 0.0 if delay == 0 else check_positive("delay", delay)
        self.name = f"{getattr(inner, 'name', 'controller')}+delay"
        self._queue: list[tuple[float, np.ndarray]] = []

    def reset(self, n_paths: int) -> None:
        self.inner.reset(n_paths)
        self._queue = []

    def __call__(self, t: float, state: SimState) -> np.ndarray:
        self._queue.append((t, np.array(self.inner(t, state))))
        due = t - self.delay + 1e-9
        while len(self._queue) > 1 and self._queue[1][0] <= due:
            self._queue.pop(0)
        return self._queue[0][1]

    def noise_matrix(self, dt: float) -> np.ndarray | None:
        return self.inner.noise_matrix(dt)

    def native_spec(self, dt: float) -> Any:
        """The inner law's native form with this delay: the plugin keeps the queue in its
        state (``posture_mj/native/feedback.c``); None when the inner law has none."""
        spec = getattr(self.inner, "native_spec", None)
        law = None if spec is None else spec(dt)
        if law is None or law.delay:  # a delay of a delayed law: the Python path
            return None
        return replace(law, delay=self.delay)

    def describe(self) -> dict[str, Any]:
        return {"name": self.name, "delay": self.delay, "inner": self.inner.describe()}


def register(name: str) -> Callable[[Factory], Factory]:
    """Decorator registering a controller factory (class or function) under ``name``."""

    def deco(factory: Factory) -> Factory:
        if name in _REGISTRY and _REGISTRY[name] is not factory:
            raise PostureError(f"controller {name!r} is already registered")
        _REGISTRY[name] = factory
        return factory

    return deco


def _load_plugins() -> None:
    global _loaded
    if _loaded:
        return
    with _load_lock:  # another thread sees the registry only once it is complete
        if _loaded:
            return
        importlib.import_module(BUILTIN_PACKAGE)
        for ep in metadata.entry_points(group=ENTRY_POINT_GROUP):
            if ep.name in _REGISTRY:
                continue  # a built-in (or an earlier plugin) keeps its name
            try:
                factory = ep.load()
            except Exception as exc:  # a broken plugin must not break the others
                import warnings

                warnings.warn(f"controller plugin {ep.name!r} failed to load: {exc}",
                              stacklevel=2)
                continue
            _REGISTRY[ep.name] = factory
        _loaded = True


def available() -> list[str]:
    """Names accepted by :func:`make`."""
    _load_plugins()
    return sorted(_REGISTRY)


def make(name: str, model: Any, **params: Any) -> Controller:
    """Build the controller ``name`` for ``model`` with ``params``."""
    _load_plugins()
    if name not in _REGISTRY:
        raise unknown_name("controller", name, _REGISTRY)
    try:
        ctrl = _REGISTRY[name](model, **params)
    except TypeError as exc:
        raise PostureError(f"bad parameters for controller {name!r}: {exc}") from None
    if getattr(ctrl, "name", None) in (None, "controller"):
        ctrl.name = name
    return ctrl


def resolve(model: Any, controller: Any, params: dict[str, Any] | None) -> Controller:
    """A controller given by name (made with ``params``) or as an object (``params`` must then
    be empty); one clear error otherwise."""
    from .errors import PostureError

    if isinstance(controller, str):
        return make(controller, model, **(params or {}))
    if params:
        raise PostureError("controller_params only apply when the controller is given by name")
    if not callable(controller):
        raise PostureError(f"controller must be a name or a Controller, got {type(controller)}")
    return controller


def zero_order_hold_steps(rate: float | None, dt: float) -> int:
    """Physics steps per control update (``rate`` None: every step)."""
    from .errors import check_rate_divides

    return 1 if rate is None else check_rate_divides("control_rate", rate, dt)


__all__ = [
    "ENTRY_POINT_GROUP",
    "Controller",
    "Delayed",
    "SimState",
    "available",
    "make",
    "register",
]
