"""Hou et al.'s 3D stance model written out from the paper: D-H kinematics (Table 1, eqs 2-6),
the constraints (7)-(11) and their explicit solution (12)-(15), the admissible range (18), and
the inertia matrix of eqs (19)-(21).

Frames: the paper's reference frame F_0 has X up, Y anterior, Z left; ``PAPER_TO_MUJOCO`` maps
its coordinates to MuJoCo's (x anterior, y left, z up).  Joint vector order of eq. (1):
``q = [alpha_l, alpha_r, beta_bar_l, beta_bar_r, beta_l, beta_r]``.

Choices where the paper is ambiguous or wrong (each tested in ``tests/test_stance3d.py``):

* eq. (5) drops a term: the printed upper-body CoM ``[h_cu c0 + d_l s0, -d_l c0, 0]`` in F_h
  lies ``h_cu c0 s0`` off the sagittal midline.  The intended CoM, on the midline ``h_cu``
  above the hip line, is ``[h_cu c0 + d_l s0, h_cu s0 - d_l c0, 0]`` (``upper_com_in_fh``;
  ``printed=True`` gives the printed one).
* eq. (19) lists a rotational term with ``I_1`` (frame F_a) besides ``I_2``: a rigid leg has one
  angular velocity, ``omega_2``; F_a is an intermediate frame of the two-axis ankle and carries
  no mass, so ``I_1 = 0``.
* eq. (20) refers ``I_3`` to a frame aligned with ``F_h^u``; ``F_h^l`` and ``F_h^r`` differ by
  ``2 beta0`` at home, so the two chain expressions would not describe one body.  The tensor is
  taken in the upper body's anatomical (upright at home) frame in both chains.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: ``v_mujoco = PAPER_TO_MUJOCO @ v_paper`` (paper X up, Y anterior, Z left).
PAPER_TO_MUJOCO = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])

#: Index of each angle of eq. (1) in q.
Q_INDEX = {"alpha_l": 0, "alpha_r": 1, "beta_bar_l": 2, "beta_bar_r": 3, "beta_l": 4, "beta_r": 5}
JOINT_NAMES = tuple(Q_INDEX)


@dataclass(frozen=True)
class StanceGeometry:
    """Lengths (m): foot height ``e``, half stance width ``d``, half hip distance ``d_l``, leg
    length ``h_l`` (ankle to hip), leg CoM from the ankle ``h_cl``, upper-body CoM above the hip
    line ``h_cu``."""

    e: float
    d: float
    d_l: float
    h_l: float
    h_cl: float
    h_cu: float

    @property
    def beta0(self) -> float:
        """Home obliquity of the legs, ``asin((d - d_l) / h_l)``."""
        return float(np.arcsin((self.d - self.d_l) / self.h_l))


def dh_rotation(alpha: float, theta: float) -> np.ndarray:
    """``R_i`` of eq. (2) (modified D-H: twist ``alpha`` about x, then ``theta`` about z)."""
    ca, sa, ct, st = np.cos(alpha), np.sin(alpha), np.cos(theta), np.sin(theta)
    return np.array([[ct, -st, 0.0], [st * ca, ct * ca, -sa], [st * sa, ct * sa, ca]])


def dh_offset(a: float, alpha: float, d: float) -> np.ndarray:
    """``rho_i`` of eq. (2)."""
    return np.array([a, -d * np.sin(alpha), d * np.cos(alpha)])


def dh_table(q: np.ndarray, g: StanceGeometry, side: str
             ) -> list[tuple[float, float, float, float]]:
    """Rows ``(a_i, alpha_i, d_i, theta_i)`` of Table 1 for side ``"l"`` or ``"r"``."""
    sign = 1.0 if side == "l" else -1.0
    a, bb, b = (q[Q_INDEX[f"{n}_{side}"]] for n in ("alpha", "beta_bar", "beta"))
    return [(g.e, 0.0, sign * g.d, a), (0.0, sign * np.pi / 2, 0.0, bb - g.beta0),
            (g.h_l, 0.0, 0.0, b)]


def frames(q: np.ndarray, g: StanceGeometry, side: str) -> list[tuple[np.ndarray, np.ndarray]]:
    """``(R_bar_i, rho_bar_i)`` of F_a, F_f, F_h in F_0, eq. (3)."""
    rot, pos = np.eye(3), np.zeros(3)
    out = []
    for a, alpha, d, theta in dh_table(np.asarray(q, float), g, side):
        pos = pos + rot @ dh_offset(a, alpha, d)
        rot = rot @ dh_rotation(alpha, theta)
        out.append((rot, pos))
    return out


def upper_com_in_fh(g: StanceGeometry, printed: bool = False) -> np.ndarray:
    """Upper-body CoM in F_h^u, eq. (5) (corrected unless ``printed``; see the module notes).

    The same coordinates serve both sides: F_h^r is the mirror image of F_h^l."""
    s0, c0 = np.sin(g.beta0), np.cos(g.beta0)
    lateral = -g.d_l * c0 + (0.0 if printed else g.h_cu * s0)
    return np.array([g.h_cu * c0 + g.d_l * s0, lateral, 0.0])


def com_positions(q: np.ndarray, g: StanceGeometry, side: str) -> tuple[np.ndarray, np.ndarray]:
    """Leg CoM ``p_f^u`` and upper-body CoM ``p_h^u`` in F_0, eq. (6)."""
    (_, _), (r2, o2), (r3, o3) = frames(q, g, side)
    return o2 + r2 @ np.array([g.h_cl, 0.0, 0.0]), o3 + r3 @ upper_com_in_fh(g)


def closure_residuals(q: np.ndarray, g: StanceGeometry) -> np.ndarray:
    """Residuals of the loop constraints (7)-(9) and (11) (zero on the manifold)."""
    (_, _), (_, _), (rl, ol) = frames(q, g, "l")
    (_, _), (_, _), (rr, or_) = frames(q, g, "r")
    s0, c0 = np.sin(g.beta0), np.cos(g.beta0)
    rho_h = np.array([2 * g.d_l * s0, -2 * g.d_l * c0, 0.0])  # eq. (10)
    return np.r_[rl[:, 0] @ rr[:, 0] - np.cos(2 * g.beta0),
                 rl[:, 1] @ rr[:, 1] - np.cos(np.pi - 2 * g.beta0),
                 rl[:, 2] @ rr[:, 2] - np.cos(np.pi),
                 ol + rl @ rho_h - or_]


def explicit_constraints(alpha_l, beta_bar_l, g: StanceGeometry, printed: bool = False):
    """``(alpha_r, beta_r, beta_l, beta_bar_r)`` from the free coordinates, eqs (12)-(17).

    Eq. (15)'s ``tan^-1(c / (a0 + s))`` is the angle of the point ``(a0 + s, c)``; with the
    principal value (``printed=True``) it is off by pi once ``a0 + s < 0``, i.e. for
    ``beta_bar_l < beta0 - asin(2 d / h_l)`` (about -13 deg), inside the range (18).  The default
    uses the four-quadrant ``atan2(c, a0 + s)``.  (In eq. (14) ``c > 0`` over the whole range,
    so its ``tan^-1`` is unambiguous.)
    """
    d, dl, hl, b0 = g.d, g.d_l, g.h_l, g.beta0
    b0_ = np.sqrt(d * hl) / (2 * dl)
    b1 = (dl**2 + d**2) / (d * hl)
    b2 = (hl**2 + 4 * d**2) / (4 * d * hl)
    b3 = np.sqrt(d / hl)
    b4 = (hl**2 + 2 * d**2 - 2 * dl**2) / (2 * d * hl)
    a0 = 2 * d / hl
    s, c = np.sin(beta_bar_l - b0), np.cos(beta_bar_l - b0)
    beta_l = (np.arctan((a0 + s) / c) - np.arcsin(b0_ * (b1 + s) / np.sqrt(b2 + s))
              - beta_bar_l)
    angle = np.arctan(c / (a0 + s)) if printed else np.arctan2(c, a0 + s)
    beta_bar_r = angle - np.arcsin(b3 * (b4 + s) / np.sqrt(b2 + s)) + b0
    beta_r = -beta_l - beta_bar_r - beta_bar_l
    return alpha_l, beta_r, beta_l, beta_bar_r


def manifold_q(alpha_l, beta_bar_l, g: StanceGeometry, printed: bool = False) -> np.ndarray:
    """The full q of eq. (1) on the constraint manifold, from the free coordinates."""
    alpha_r, beta_r, beta_l, beta_bar_r = explicit_constraints(alpha_l, beta_bar_l, g, printed)
    return np.array([alpha_l, alpha_r, beta_bar_l, beta_bar_r, beta_l, beta_r])


def free_range(g: StanceGeometry) -> tuple[float, float]:
    """Admissible interval of ``beta_bar_l``, eq. (18)."""
    d, dl, hl, b0 = g.d, g.d_l, g.h_l, g.beta0
    lo = b0 - np.arcsin((dl**2 + dl * hl + d**2) / (d * hl + 2 * d * dl))
    hi = b0 + np.arcsin((dl**2 + dl * hl - d**2) / (d * hl))
    return float(lo), float(hi)


def chain_jacobians(q: np.ndarray, g: StanceGeometry, side: str
                    ) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Linear and angular velocity Jacobians (3 x 6, F_0) of the leg CoM and the upper-body CoM
    of one chain, eq. (4): revolute joint k adds ``z_k x (p - o_k)`` and ``z_k``."""
    fr = frames(q, g, side)
    p_leg, p_up = com_positions(q, g, side)
    cols = [Q_INDEX[f"{n}_{side}"] for n in ("alpha", "beta_bar", "beta")]
    out = {}
    for name, point, n_joints in (("leg", p_leg, 2), ("upper", p_up, 3)):
        jv, jw = np.zeros((3, 6)), np.zeros((3, 6))
        for k in range(n_joints):
            rot, origin = fr[k]
            z = rot[:, 2]
            jv[:, cols[k]] = np.cross(z, point - origin)
            jw[:, cols[k]] = z
        out[name] = (jv, jw)
    return out


def mass_matrix(q: np.ndarray, g: StanceGeometry, leg_mass: float, upper_mass: float,
                leg_inertia_home: dict[str, np.ndarray], upper_inertia_home: np.ndarray
                ) -> np.ndarray:
    """``M(q) = M_l(q) + M_r(q)`` of eq. (21): both legs plus half the upper body per chain.

    ``leg_inertia_home[side]`` and ``upper_inertia_home`` are the CoM inertia tensors in F_0
    coordinates at the home pose; they rotate with F_f^u and F_h^u (``I_1 = 0``, see notes).
    """
    q = np.asarray(q, float)
    zero = np.zeros(6)
    total = np.zeros((6, 6))
    for side in ("l", "r"):
        jac = chain_jacobians(q, g, side)
        now, home = frames(q, g, side), frames(zero, g, side)
        for name, mass, inertia, k in (("leg", leg_mass, leg_inertia_home[side], 1),
                                       ("upper", 0.5 * upper_mass, 0.5 * upper_inertia_home, 2)):
            rel = now[k][0] @ home[k][0].T  # rotation of the segment since home
            world = rel @ inertia @ rel.T
            jv, jw = jac[name]
            total += mass * jv.T @ jv + jw.T @ world @ jw
    return total


def gravity_torque(q: np.ndarray, g: StanceGeometry, leg_mass: float, upper_mass: float,
                   gravity: float = 9.81) -> np.ndarray:
    """``G(q) = dP/dq`` of eqs (22)/(25) with ``g_0 = [g, 0, 0]`` (X up)."""
    g0 = np.array([gravity, 0.0, 0.0])
    total = np.zeros(6)
    for side in ("l", "r"):
        jac = chain_jacobians(np.asarray(q, float), g, side)
        total += leg_mass * jac["leg"][0].T @ g0 + 0.5 * upper_mass * jac["upper"][0].T @ g0
    return total


def manifold_basis(alpha_l: float, beta_bar_l: float, g: StanceGeometry, h: float = 1e-6
                   ) -> np.ndarray:
    """``F1 = dq/dp1`` (6 x 2) of the explicit constraints, by central differences."""
    cols = []
    for da, db in ((h, 0.0), (0.0, h)):
        cols.append((manifold_q(alpha_l + da, beta_bar_l + db, g)
                     - manifold_q(alpha_l - da, beta_bar_l - db, g)) / (2 * h))
    return np.stack(cols, axis=1)


def manifold_state(alpha_l: float, beta_bar_l: float, g: StanceGeometry,
                   dalpha_l: float = 0.0, dbeta_bar_l: float = 0.0) -> np.ndarray:
    """Stacked state ``[q, qdot]`` (12) on the manifold from free coordinates and rates."""
    q = manifold_q(alpha_l, beta_bar_l, g)
    qd = manifold_basis(alpha_l, beta_bar_l, g) @ np.array([dalpha_l, dbeta_bar_l])
    return np.r_[q, qd]
