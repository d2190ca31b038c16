"""Askarian & van den Bogert's DIP equations (A-6)/(A-7) and the integrators they used.

Equations of motion in the paper's absolute angles ``theta1`` (leg) and ``theta2`` (trunk), with
platform acceleration ``W = xddot`` (eq. A-6)::

    h1 cos(th1) W + h3 th1'' + h4 cos(th1 - th2) th2'' - h6 sin(th1) + h4 th2'^2 sin(th1 - th2) = T1
    h2 cos(th2) W + h5 th2'' + h4 cos(th1 - th2) th1'' - h7 sin(th2) - h4 th1'^2 sin(th1 - th2) = T2

with the constants of (A-7).  The platform row (the force that moves the platform) follows from
the same Lagrangian (A-3)/(A-5): ``(m1 + m2) W + h1 (cos th1 th1'' - sin th1 th1'^2) +
h2 (cos th2 th2'' - sin th2 th2'^2) = F``.

Note on (B-8): the printed ``B`` matrix (the inverse mass matrix the Euler-Maruyama scheme
multiplies the torques by) has misprinted entries: ``h6`` for ``h5``, ``-h5 cos`` for
``-h4 cos`` and ``h4`` for ``h3``; the printed ``W`` and ``A`` vectors agree with (A-6).
:func:`printed_b_matrix` keeps the printed form so a test can show the difference; everything
else uses the inverse of the (A-6) mass matrix.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class DipParameters:
    """Segment parameters (SI): masses, lengths, CoM distances from the proximal joint, inertias
    about the CoM, gravity."""

    m1: float
    m2: float
    L1: float
    L2: float
    lc1: float
    lc2: float
    J1: float
    J2: float
    g: float = 9.81

    @classmethod
    def from_derived(cls, derived: dict[str, float]) -> DipParameters:
        """From ``load_model("dip_platform").derived``."""
        keys = ("m1", "m2", "L1", "L2", "lc1", "lc2", "J1", "J2", "g")
        return cls(**{k: derived[k] for k in keys})

    def h(self) -> np.ndarray:
        """``[h1, ..., h7]`` of eq. (A-7)."""
        m1, m2, L1, l1, l2 = self.m1, self.m2, self.L1, self.lc1, self.lc2
        return np.array([
            m1 * l1 + m2 * L1,
            m2 * l2,
            m1 * l1**2 + m2 * L1**2 + self.J1,
            m2 * l2 * L1,
            m2 * l2**2 + self.J2,
            (m1 * l1 + m2 * L1) * self.g,
            m2 * l2 * self.g,
        ])


def mass_matrix(th1: np.ndarray, th2: np.ndarray, p: DipParameters) -> np.ndarray:
    """``(..., 2, 2)`` coefficient matrix of ``[th1'', th2'']`` in (A-6)."""
    h = p.h()
    c12 = np.cos(np.asarray(th1) - th2)
    out = np.empty(np.shape(c12) + (2, 2))
    out[..., 0, 0] = h[2]
    out[..., 1, 1] = h[4]
    out[..., 0, 1] = out[..., 1, 0] = h[3] * c12
    return out


def platform_coupling(th1: np.ndarray, th2: np.ndarray, p: DipParameters) -> np.ndarray:
    """``(..., 2)`` coefficients of ``W`` in (A-6): ``[h1 cos th1, h2 cos th2]``."""
    h = p.h()
    return np.stack([h[0] * np.cos(th1), h[1] * np.cos(th2)], axis=-1)


def bias(th1, th2, dth1, dth2, p: DipParameters) -> np.ndarray:
    """``(..., 2)`` velocity and gravity terms of (A-6) (left-hand side, W = 0, T = 0)."""
    h = p.h()
    s12 = np.sin(np.asarray(th1) - th2)
    return np.stack([-h[5] * np.sin(th1) + h[3] * dth2**2 * s12,
                     -h[6] * np.sin(th2) - h[3] * dth1**2 * s12], axis=-1)


def accelerations(x: np.ndarray, torques: np.ndarray, w: np.ndarray, p: DipParameters,
                  solver: str = "closed_form") -> np.ndarray:
    """``(..., 2)`` angular accelerations from (A-6) for state ``x`` (``..., 4``), generalised
    forces ``torques`` (``..., 2``) and platform acceleration ``w`` (``...``).

    ``solver="solve"`` uses :func:`numpy.linalg.solve` on each 2x2 system (as one would
    transcribe the paper); ``"closed_form"`` the explicit inverse (the paper's B-8, corrected).
    """
    x = np.asarray(x)
    th1, dth1, th2, dth2 = x[..., 0], x[..., 1], x[..., 2], x[..., 3]
    coupling = platform_coupling(th1, th2, p) * np.asarray(w)[..., None]
    rhs = torques - bias(th1, th2, dth1, dth2, p) - coupling
    if solver == "solve":
        return np.linalg.solve(mass_matrix(th1, th2, p), rhs[..., None])[..., 0]
    h = p.h()
    c12 = np.cos(th1 - th2)
    det = h[2] * h[4] - (h[3] * c12) ** 2
    return np.stack([(h[4] * rhs[..., 0] - h[3] * c12 * rhs[..., 1]) / det,
                     (h[2] * rhs[..., 1] - h[3] * c12 * rhs[..., 0]) / det], axis=-1)


def printed_b_matrix(th1: float, th2: float, p: DipParameters) -> np.ndarray:
    """The ``B`` matrix of (B-8) exactly as printed (with its misprints; see module notes)."""
    h = p.h()
    c12 = np.cos(th1 - th2)
    det = h[4] * h[2] - h[3] ** 2 * c12**2  # a1 - a2 cos^2
    return np.array([[h[5] / det, -h[4] * c12 / det], [-h[4] * c12 / det, h[3] / det]])


def simulate_feedback(
    x0: np.ndarray,
    gains: np.ndarray,
    w: np.ndarray,
    torque_noise: np.ndarray,
    dt: float,
    p: DipParameters,
    scheme: str = "semi_implicit",
    solver: str = "closed_form",
    record_every: int = 1,
) -> tuple[np.ndarray, np.ndarray]:
    """Integrate (A-6) under ``T = -K X + v`` over ``n_steps`` for ``n_paths`` at once.

    Parameters
    ----------
    x0 : (n_paths, 4) initial paper states
    gains : (2, 4) feedback matrix K
    w : (n_steps, n_paths) platform acceleration per step
    torque_noise : (n_steps, n_paths, 2) additive generalised-force noise per step (N m)
    scheme : ``"explicit"`` Euler-Maruyama (eq. 5 / B-7) or ``"semi_implicit"`` (velocities
        first, then positions with the new velocities, as MuJoCo's Euler integrator)
    record_every : keep the state (and the forces applied from it) every this many steps

    Returns
    -------
    states : (n_records, n_paths, 4) at steps 0, record_every, ...
    forces : (n_records, n_paths, 2) the forces applied over those steps
    """
    x = np.array(x0, dtype=float)
    n_steps = w.shape[0]
    n_rec = (n_steps + record_every - 1) // record_every
    states = np.empty((n_rec,) + x.shape)
    forces = np.empty((n_rec, x.shape[0], 2))
    k = np.asarray(gains, dtype=float)
    for j in range(n_steps):
        t = -(x @ k.T) + torque_noise[j]
        if j % record_every == 0:
            states[j // record_every] = x
            forces[j // record_every] = t
        acc = accelerations(x, t, w[j], p, solver)
        if scheme == "explicit":
            x = x + dt * np.stack([x[:, 1], acc[:, 0], x[:, 3], acc[:, 1]], axis=1)
        elif scheme == "semi_implicit":
            v1 = x[:, 1] + dt * acc[:, 0]
            v2 = x[:, 3] + dt * acc[:, 1]
            x = np.stack([x[:, 0] + dt * v1, v1, x[:, 2] + dt * v2, v2], axis=1)
        else:
            raise ValueError(f"scheme must be 'explicit' or 'semi_implicit', got {scheme!r}")
    return states, forces
