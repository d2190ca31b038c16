"""Registered controllers as policies of the posture suite environments.

:class:`ControllerPolicy` runs any controller of :mod:`posture_mj.controllers` (built-in or a
plugin) on an environment of :mod:`posture_mj.suite`: ``action = policy(time_step)``, the
signature of ``dm_control.viewer.launch(env, policy)``.

At each call the environment's full physics state is copied into a one-simulation
:class:`mujoco.batch.Batch` of the environment's own compiled model, and the controller is
called exactly as the engine calls it, ``controller(t, SimState(t, qpos (1, nq), qvel (1, nv),
batch, paths=[0], base_acc (1, n_base)))``, so model-based controllers can ``batch.forward()``
and read ``M``, ``J``, ... of the current state, and know the prescribed base acceleration of
the coming step.  Its joint controls are turned into the task's action
(divided by the torque limits for ``[-1, 1]`` actions, clipped to the limits).

The controller's own white noise (``noise_matrix``) is not used: in these environments noise is
the task's (``quiet_stance`` adds the paper's ``sigma_v`` noise to whatever the agent commands).
"""

from __future__ import annotations

from typing import Any

import mujoco
import mujoco.batch
import numpy as np

from ..controllers import Controller, SimState, make
from ..errors import PostureError
from .common import PosturePhysics, PostureTask

#: State fields copied from the environment into the controller's batch.
_STATE_FIELDS = ("qpos", "qvel", "act", "ctrl", "qacc_warmstart", "time")


class ControllerPolicy:
    """A controller of the registry acting in a posture suite environment.

    Parameters
    ----------
    env
        An environment of :func:`posture_mj.suite.load` (or ``dm_control.suite.load`` after
        :func:`posture_mj.suite.register`).
    controller
        A registered controller name, a :class:`~posture_mj.controllers.Controller` built for
        ``env.physics.posture_model``, or None for the model's paper controller
        (``state_feedback`` for the DIP).
    **params
        Parameters of a controller given by name.

    Examples
    --------
    >>> env = suite.load("posture_dip", "balance", task_kwargs={"random": 0})
    >>> policy = ControllerPolicy(env)            # the paper's state_feedback, K of (C-1)
    >>> ts = env.reset()
    >>> while not ts.last():
    ...     ts = env.step(policy(ts))
    """

    def __init__(self, env: Any, controller: Controller | str | None = None,
                 **params: Any) -> None:
        physics, task = env.physics, env.task
        if not isinstance(physics, PosturePhysics) or not isinstance(task, PostureTask):
            raise PostureError("ControllerPolicy needs an environment of posture_mj.suite "
                               f"(got physics {type(physics).__name__}, task "
                               f"{type(task).__name__})")
        self.env = env
        self.model = physics.posture_model
        if controller is None:
            controller = self.model.default_controller
        if isinstance(controller, str):
            controller = make(controller, self.model, **params)
        elif params:
            raise PostureError("controller parameters only apply to a controller given by name")
        if not callable(controller):
            raise PostureError(f"controller must be a name or a Controller, got "
                               f"{type(controller).__name__}")
        self.controller = controller
        self._batch = mujoco.batch.Batch(self.model.mjmodel, nsim=1, nthread=1)
        self._batch.reset()
        self._views = {name: self._batch.bind(name) for name in _STATE_FIELDS}
        self._state = SimState(t=0.0, qpos=self._views["qpos"], qvel=self._views["qvel"],
                               batch=self._batch, paths=np.zeros(1, dtype=int))
        self._started = False

    def reset(self) -> None:
        """Start a new episode (called by ``__call__`` on a first time step)."""
        self.controller.reset(1)
        self._started = True

    def controls(self) -> np.ndarray:
        """The controller's joint-actuator controls for the environment's current state."""
        data = self.env.physics.data
        if self.env.physics.model.ptr is not self.model.mjmodel:
            raise PostureError("the environment's model changed; make a new ControllerPolicy")
        for name, view in self._views.items():
            view[0] = getattr(data, name)
        self._batch.forward()
        self._state.t = float(data.time)
        # the base acceleration of the coming step, a known input (SimState.base_acc)
        upcoming = self.env.task.upcoming_base_acceleration
        self._state.base_acc = None if upcoming is None else upcoming[None, :]
        u = np.asarray(self.controller(self._state.t, self._state), dtype=float)
        n = len(self.model.joint_actuators)
        if u.shape != (1, n):
            raise PostureError(f"controller returned shape {u.shape}, expected (1, {n})")
        return u[0].copy()

    def __call__(self, time_step: Any) -> np.ndarray:
        """The action for ``time_step`` (the environment's state is read from its physics)."""
        if not self._started or (time_step is not None and time_step.first()):
            self.reset()
        return self.env.task.action_from_controls(self.env.physics, self.controls())


def zero_policy(env: Any):
    """Policy commanding zero torque (the uncontrolled plant)."""
    shape = env.action_spec().shape

    def policy(time_step: Any) -> np.ndarray:
        return np.zeros(shape)

    return policy


def uniform_random_policy(env: Any, seed: int | None = None):
    """Policy drawing actions uniformly within the action bounds (as dm_control's tests)."""
    spec = env.action_spec()
    rng = np.random.RandomState(seed)

    def policy(time_step: Any) -> np.ndarray:
        return rng.uniform(spec.minimum, spec.maximum)

    return policy


def episode_return(env: Any, policy: Any) -> tuple[float, int]:
    """Run one episode; returns (sum of rewards, number of steps)."""
    ts = env.reset()
    total, steps = 0.0, 0
    while not ts.last():
        ts = env.step(policy(ts))
        total += ts.reward
        steps += 1
    return total, steps
