"""Batched model quantities for model-based controllers, computed by MuJoCo itself.

:class:`DynamicsProbe` evaluates, for each path's state, the joint-space mass matrix ``M``, the
bias forces ``b = C qdot + G`` (``qfrc_bias``), the gravity torque ``G`` (``b`` at zero
velocity), and, for an equality constraint (weld or connect) between two bodies, the constraint
Jacobian ``J`` of the bodies' relative motion and the velocity product ``Jdot qdot``.  Nothing
is hand-derived: every number comes from MuJoCo's kinematics (``mj_forward``, ``mj_fullM``,
``mj_jac``, ``mj_jacDot``, ``mj_jacSubtreeCom``) on a scratch ``MjData``.

The constraint Jacobian is the relative twist of the two welded bodies at the second body's
origin: rows ``[v1(p) - v2(p); w1 - w2]`` (a connect: the first three).  It spans the same row
space as MuJoCo's ``efc_J`` rows of the equality (whose rotational rows are scaled differently),
and ``J qacc + Jdot qdot = 0`` is the exact acceleration-level constraint.
"""

from __future__ import annotations

import mujoco
import numpy as np

from .errors import PostureError


class DynamicsProbe:
    """Evaluate ``M``, ``b``, ``G``, ``J``, ``Jdot qdot`` per path with a scratch ``MjData``.

    Parameters
    ----------
    model
        Compiled model.
    equality
        Name of a weld or connect equality between two bodies, or None.
    """

    def __init__(self, model: mujoco.MjModel, equality: str | None = None) -> None:
        self.model = model
        self.data = mujoco.MjData(model)
        self.nv = model.nv
        self._full = np.zeros((model.nv, model.nv))
        self._jp2 = np.zeros((3, model.nv))
        self._jr2 = np.zeros((3, model.nv))
        self._com = np.zeros((3, model.nv))
        self.total_mass = float(model.body_subtreemass[0])
        self.gravity = np.array(model.opt.gravity, dtype=float)
        self.eq_id = -1
        self.n_rows = 0
        if equality is not None:
            eq = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_EQUALITY, equality)
            if eq < 0:
                raise PostureError(f"equality {equality!r} is not in the model")
            kind = int(model.eq_type[eq])
            if kind not in (int(mujoco.mjtEq.mjEQ_WELD), int(mujoco.mjtEq.mjEQ_CONNECT)):
                raise PostureError(f"equality {equality!r} must be a weld or a connect")
            if int(model.eq_objtype[eq]) != int(mujoco.mjtObj.mjOBJ_BODY):
                raise PostureError(f"equality {equality!r} must join two bodies (not sites)")
            self.eq_id = eq
            self.body1 = int(model.eq_obj1id[eq])
            self.body2 = int(model.eq_obj2id[eq])
            self.n_rows = 6 if kind == int(mujoco.mjtEq.mjEQ_WELD) else 3

    def evaluate(self, qpos: np.ndarray, qvel: np.ndarray) -> dict[str, np.ndarray]:
        """Quantities for each row of ``qpos`` (n, nq) and ``qvel`` (n, nv).

        Returns
        -------
        dict with ``M`` (n, nv, nv), ``bias`` (n, nv), ``gravity`` (n, nv) [``G``: the bias at zero
        velocity], and with an equality ``J`` (n, rows, nv) and ``jdot_v`` (n, rows).
        """
        m, d = self.model, self.data
        n, nv, rows = qpos.shape[0], self.nv, self.n_rows
        out = {"M": np.empty((n, nv, nv)), "bias": np.empty((n, nv)),
               "gravity": np.empty((n, nv))}
        if rows:
            jac = np.empty((n, 6, nv))
            jdot = np.empty((6, nv))
            jdot2 = np.empty((6, nv))
            out["jdot_v"] = np.empty((n, rows))
        scale = -self.total_mass * self.gravity
        for i in range(n):
            d.qpos[:] = qpos[i]
            d.qvel[:] = qvel[i]
            mujoco.mj_fwdPosition(m, d)
            mujoco.mj_fwdVelocity(m, d)
            mujoco.mj_fullM(m, d, out["M"][i])
            out["bias"][i] = d.qfrc_bias
            mujoco.mj_jacSubtreeCom(m, d, self._com, 0)
            # G = -sum_i m_i J_i^T g = -M_total J_com^T g
            out["gravity"][i] = scale @ self._com
            if rows:
                point = d.xpos[self.body2]
                ji = jac[i]
                mujoco.mj_jac(m, d, ji[:3], ji[3:], point, self.body1)
                mujoco.mj_jac(m, d, self._jp2, self._jr2, point, self.body2)
                ji[:3] -= self._jp2
                ji[3:] -= self._jr2
                mujoco.mj_jacDot(m, d, jdot[:3], jdot[3:], point, self.body1)
                mujoco.mj_jacDot(m, d, jdot2[:3], jdot2[3:], point, self.body2)
                jdot -= jdot2
                out["jdot_v"][i] = (jdot @ d.qvel)[:rows]
        if rows:
            out["J"] = jac[:, :rows]
        return out

    def equality_force(self, qpos: np.ndarray, qvel: np.ndarray, ctrl: np.ndarray
                       ) -> np.ndarray:
        """MuJoCo's constraint forces (``efc_force``) of the equality for one state and control."""
        m, d = self.model, self.data
        d.qpos[:], d.qvel[:], d.ctrl[:] = qpos, qvel, ctrl
        mujoco.mj_forward(m, d)
        rows = (d.efc_type == int(mujoco.mjtConstraint.mjCNSTR_EQUALITY)) & (d.efc_id == self.eq_id)
        return d.efc_force[rows].copy()
