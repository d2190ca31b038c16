"""``joint_pd``: plain joint-space PD with optional gravity compensation.

``tau = G(q) - Kp (q_j - q_ref) - Kd qdot_j`` on the chosen joints, ``G`` (MuJoCo's bias force at
zero velocity) on all coordinate joints when ``gravity_compensation``.  The reference
controller against which ``manifold_pd``'s elimination of constraint forces is measured: it
balances a closed chain but lets the constraint (internal) torques act.

=========================  ============================================  ======================
parameter                  meaning                                       default
=========================  ============================================  ======================
``joints``                 joints with PD feedback                       all coordinate joints
``kp``, ``kd``             per joint (scalar: same for all)              300 N m/rad, 100 N m s
``setpoint``               ``q_ref`` per feedback joint (rad)            0
``gravity_compensation``   add ``G(q)``                                  True
=========================  ============================================  ======================
"""

from __future__ import annotations

from typing import Any

import numpy as np

from posture_mj.controllers import Controller, SimState, register
from posture_mj.dynamics import DynamicsProbe
from posture_mj.errors import PostureError


@register("joint_pd")
class JointPD(Controller):
    """Joint PD (plus gravity compensation) on a model's coordinate joints."""

    name = "joint_pd"

    def __init__(self, model: Any, joints: Any = None, kp: Any = 300.0, kd: Any = 100.0,
                 setpoint: Any = 0.0, gravity_compensation: bool = True) -> None:
        super().__init__(model)
        coords = model.coordinates
        names = list(coords.joints)
        joints = tuple(joints or names)
        unknown = [j for j in joints if j not in names]
        if unknown:
            raise PostureError(f"joint_pd joints {unknown} are not coordinate joints; "
                               f"allowed: {', '.join(names)}")
        self.joints = joints
        idx = np.array([names.index(j) for j in joints])
        self._qpos = coords.qpos_ids[idx]
        self._dofs = coords.dof_ids[idx]
        self._all_dofs = coords.dof_ids
        n = len(joints)
        self.kp, self.kd, self.setpoint = (
            np.broadcast_to(np.asarray(v, dtype=float), (n,)).copy()
            for v in (kp, kd, setpoint))
        if not all(np.isfinite(v).all() for v in (self.kp, self.kd, self.setpoint)):
            raise PostureError("joint_pd gains and setpoint must be finite")
        self.gravity_compensation = bool(gravity_compensation)
        self.probe = DynamicsProbe(model.mjmodel) if self.gravity_compensation else None
        order = list(model.joint_actuators)
        self._columns = np.array([order.index(a) for a in coords.actuator_ids])
        self._fb_columns = self._columns[idx]
        self._gear = coords.gear
        self._fb_gear = coords.gear[idx]

    def __call__(self, t: float, state: SimState) -> np.ndarray:
        n = state.qpos.shape[0]
        out = np.zeros((n, self.n_controls))
        if self.probe is not None:
            g = self.probe.evaluate(state.qpos, state.qvel)["gravity"]
            out[:, self._columns] = g[:, self._all_dofs] / self._gear
        error = state.qpos[:, self._qpos] - self.setpoint
        fb = -self.kp * error - self.kd * state.qvel[:, self._dofs]
        out[:, self._fb_columns] += fb / self._fb_gear
        return out

    def describe(self) -> dict[str, Any]:
        return {"name": self.name, "joints": list(self.joints), "kp": self.kp.tolist(),
                "kd": self.kd.tolist(), "setpoint": self.setpoint.tolist(),
                "gravity_compensation": self.gravity_compensation}
