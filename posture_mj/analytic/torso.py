"""Chow & Jacobson's torso equations (8)-(10), the law (14)/(15)/(38) and the Liapunov function
(30) with its derivative along trajectories, written out as the paper prints them.

Units: any consistent system (the tests use SI; the paper uses ft, slug, s).  Angles in rad.
Symbols: ``A = I0 + M rho^2``, ``mu = 1 - I2 / A``, ``c0 = M rho / A`` (eq 9); ``gdd`` and
``hdd`` are the base accelerations ``g''(t)`` (vertical, up) and ``h''(t)`` (along the paper's z,
which points to the right); ``fdd`` is ``f''(t)`` (forward).  The paper sets ``f'' = 0``
(eq 11, where ``f''`` is misprinted as ``f'``) and so has no ``fdd`` term; the terms here with
``fdd`` follow from the same Lagrangian (5)-(7) (the generalised force of the inertial force
``-M f''`` on the CoM of eq 1) and vanish for ``fdd = 0``.

Derivative of V.  Along (9) under (14) the derivative of V (30) is exactly::

    dV/dt = c0 theta' [g0 (1 - 2 sat(theta theta')) theta + g'' sin(theta) cos(psi)]
          + c0 psi'   [g0 (1 - 2 sat(psi psi')) psi     + g'' sin(psi) cos(theta)]
          - k (theta'^2 + psi'^2) - c0 h'' cos(psi) psi'

(plus ``(1 - gamma) c0 g (theta theta' + psi psi')`` when V (30) is used with the law (38)).
With ``g'' = g0 sin(2 pi t)`` the first two lines are I1 and I2 of (35) and are <= 0 because
``|sin x| <= |x|`` (Table 2's sign cases).  The paper prints (34)/(35) with ``theta'`` where
``theta`` belongs in the on-off terms (``-2 c0 g0 sat(theta theta') theta' + c0 g0 theta'``)
and "Note 1" as ``|theta'| >= |sin theta|``: a misprint, the printed I1 is not the derivative of
(30) (:func:`printed_i1` keeps it; ``tests/test_torso.py`` shows the difference).  The lateral
term ``-c0 h'' cos(psi) psi'`` is not sign-definite: the proof (and eq 16) drop ``h``.

Eq (16) (closed loop) also prints the base terms as ``c0 g0 sin(2 pi t) sin(theta)`` and
``c0 g0 sin(2 pi t) sin(psi)``, without the ``cos(psi)`` / ``cos(theta)`` factors that (9) and
(34) carry.  We keep the factors of (9) (they are what the Lagrangian and MuJoCo give); the
simplified model here is (9) with ``h'' = 0`` under the law (14).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class TorsoParameters:
    """Mass ``M``, base-to-CoM distance ``rho``, principal moments ``I0`` (transverse) and
    ``I2`` (long axis) about the CoM, gravity ``g``."""

    M: float
    rho: float
    I0: float
    I2: float
    g: float

    @classmethod
    def from_derived(cls, derived: dict[str, float]) -> TorsoParameters:
        """From ``load_model("torso").derived`` (SI)."""
        return cls(derived["M"], derived["rho"], derived["I0"], derived["I2"], derived["g"])

    @property
    def A(self) -> float:
        """``A = I0 + M rho^2`` (eq 5)."""
        return self.I0 + self.M * self.rho**2

    @property
    def mu(self) -> float:
        """Form factor ``mu = 1 - I2 / A`` (eq 9)."""
        return 1.0 - self.I2 / self.A

    @property
    def c0(self) -> float:
        """``c0 = M rho / A`` (eq 9; Table 1 misprints it as ``M / A``)."""
        return self.M * self.rho / self.A


def accelerations_eq9(x, u, gdd, hdd, p: TorsoParameters, fdd=0.0) -> np.ndarray:
    """``(..., 2)`` angular accelerations ``(theta'', psi'')`` of the nonrotation model, eq (9).

    Parameters
    ----------
    x
        ``(..., 4)`` state ``(theta, psi, theta', psi')`` (eq 10's ``x1..x4``).
    u
        ``(..., 2)`` controls ``u1 = M_theta / A``, ``u2 = M_psi / A`` (eq 10).
    gdd, hdd, fdd
        Base accelerations (vertical, lateral along the paper's z, forward); broadcast.
    p
        Parameters.
    """
    x = np.asarray(x, dtype=float)
    u = np.asarray(u, dtype=float)
    th, ps, thd, psd = x[..., 0], x[..., 1], x[..., 2], x[..., 3]
    mu, c0 = p.mu, p.c0
    geff = p.g + np.asarray(gdd)
    fdd = np.asarray(fdd)
    thdd = (mu * np.sin(2 * ps) * thd * psd + c0 * geff * np.sin(th) * np.cos(ps)
            - c0 * fdd * np.cos(th) * np.cos(ps) + u[..., 0]) / (1.0 - mu * np.sin(ps) ** 2)
    psdd = (-0.5 * mu * np.sin(2 * ps) * thd**2 + c0 * geff * np.sin(ps) * np.cos(th)
            - c0 * np.asarray(hdd) * np.cos(ps) + c0 * fdd * np.sin(th) * np.sin(ps) + u[..., 1])
    return np.stack([thdd, psdd], axis=-1)


def state_derivative_eq10(x, u, gdd, hdd, p: TorsoParameters, fdd=0.0) -> np.ndarray:
    """``(..., 4)`` right-hand side ``f(x, u; t)`` of the first-order form (10)."""
    x = np.asarray(x, dtype=float)
    acc = accelerations_eq9(x, u, gdd, hdd, p, fdd)
    return np.concatenate([x[..., 2:4], acc], axis=-1)


def mass_matrix_eq8(psi, p: TorsoParameters) -> np.ndarray:
    """``(..., 3, 3)`` coefficients of ``(theta'', psi'', phi'')`` on the left of eq (8)
    (rows: the theta, psi and phi equations)."""
    s = np.sin(np.asarray(psi, dtype=float))
    c = np.cos(psi)
    out = np.zeros(np.shape(s) + (3, 3))
    out[..., 0, 0] = p.A * c**2 + p.I2 * s**2
    out[..., 0, 2] = out[..., 2, 0] = -p.I2 * s
    out[..., 1, 1] = p.A
    out[..., 2, 2] = p.I2
    return out


def rhs_eq8(q, qd, torques, gdd, hdd, p: TorsoParameters, fdd=0.0) -> np.ndarray:
    """``(..., 3)`` right-hand sides of eq (8) (theta, psi, phi rows), with the generalised
    moments ``torques = (M_theta, M_psi, M_phi)``."""
    q = np.asarray(q, dtype=float)
    qd = np.asarray(qd, dtype=float)
    torques = np.asarray(torques, dtype=float)
    th, ps = q[..., 0], q[..., 1]
    thd, psd, phd = qd[..., 0], qd[..., 1], qd[..., 2]
    mrho = p.M * p.rho
    geff = p.g + np.asarray(gdd)
    fdd = np.asarray(fdd)
    r_th = ((p.A - p.I2) * np.sin(2 * ps) * thd * psd + p.I2 * np.cos(ps) * phd * psd
            + mrho * geff * np.cos(ps) * np.sin(th) - mrho * fdd * np.cos(th) * np.cos(ps)
            + torques[..., 0])
    r_ps = (-0.5 * (p.A - p.I2) * np.sin(2 * ps) * thd**2 - p.I2 * np.cos(ps) * thd * phd
            + mrho * geff * np.cos(th) * np.sin(ps) - mrho * np.asarray(hdd) * np.cos(ps)
            + mrho * fdd * np.sin(th) * np.sin(ps) + torques[..., 1])
    r_ph = p.I2 * np.cos(ps) * thd * psd + torques[..., 2]
    return np.stack(np.broadcast_arrays(r_th, r_ps, r_ph), axis=-1)


def accelerations_eq8(q, qd, torques, gdd, hdd, p: TorsoParameters, fdd=0.0) -> np.ndarray:
    """``(..., 3)`` accelerations ``(theta'', psi'', phi'')`` solving eq (8) for angles ``q``,
    rates ``qd`` (``(..., 3)`` each, order theta, psi, phi) and moments ``torques``."""
    m = mass_matrix_eq8(np.asarray(q)[..., 1], p)
    return np.linalg.solve(m, rhs_eq8(q, qd, torques, gdd, hdd, p, fdd)[..., None])[..., 0]


def sat(z) -> np.ndarray:
    """The on-off function of eq (15): 1 where ``z >= 0``, else 0."""
    return (np.asarray(z) >= 0.0).astype(float)


def onoff_law(x, omega1, omega2, k, c0, g, g0, gamma=1.0) -> np.ndarray:
    """``(..., 2)`` controls ``(u1, u2)`` of eq (14) (``gamma = 1``) or (38)::

        u1 = -k theta' - gamma c0 g theta - [omega1^2 + 2 c0 g0 sat(theta theta')] theta
        u2 = -k psi'   - gamma c0 g psi   - [omega2^2 + 2 c0 g0 sat(psi psi')] psi

    ``u = M / A`` (eq 10): multiply by ``A`` for the moments.
    """
    x = np.asarray(x, dtype=float)
    th, ps, thd, psd = x[..., 0], x[..., 1], x[..., 2], x[..., 3]
    u1 = -k * thd - gamma * c0 * g * th - (omega1**2 + 2 * c0 * g0 * sat(th * thd)) * th
    u2 = -k * psd - gamma * c0 * g * ps - (omega2**2 + 2 * c0 * g0 * sat(ps * psd)) * ps
    return np.stack([u1, u2], axis=-1)


def liapunov(x, p: TorsoParameters, omega1, omega2, g0, gamma=1.0) -> np.ndarray:
    """The Liapunov function V of eq (30) (``gamma = 1``), or V' of eq (39) for the law (38)::

        V = (omega1^2 + c0 g0) theta^2 / 2 + (omega2^2 + c0 g0) psi^2 / 2
            + (1 - mu sin^2 psi) theta'^2 / 2 + psi'^2 / 2
            + c0 g [gamma (theta^2 + psi^2) / 2 + cos theta cos psi - 1]

    in units of ``u`` times rad (1/s^2): ``A V`` is an energy.
    """
    x = np.asarray(x, dtype=float)
    th, ps, thd, psd = x[..., 0], x[..., 1], x[..., 2], x[..., 3]
    c0, c0g = p.c0, p.c0 * p.g
    return (0.5 * (omega1**2 + c0 * g0) * th**2 + 0.5 * (omega2**2 + c0 * g0) * ps**2
            + 0.5 * (1 - p.mu * np.sin(ps) ** 2) * thd**2 + 0.5 * psd**2
            + c0g * (0.5 * gamma * (th**2 + ps**2) + np.cos(th) * np.cos(ps) - 1.0))


def liapunov_rate_terms(x, gdd, hdd, p: TorsoParameters, k, g0,
                        gamma_law=1.0, gamma_v=1.0) -> dict[str, np.ndarray]:
    """Parts of ``dV/dt`` along trajectories of (9) under the law (38) (see the module notes).

    Parameters
    ----------
    x
        ``(..., 4)`` states.
    gdd, hdd
        The base accelerations acting at those states (vertical ``g''``, lateral ``h''``).
    k, g0
        The law's damping and on-off amplitude (V uses the same ``g0``).
    gamma_law, gamma_v
        ``gamma`` of the law (38) and of V' (39); the paper's V (30) has ``gamma_v = 1``.

    Returns
    -------
    dict
        ``I1``, ``I2``, ``I3`` of (35) (with ``g''`` for ``g0 sin(2 pi t)``), ``lateral``
        (``-c0 h'' cos psi psi'``), ``cancellation`` (``(gamma_v - gamma_law) c0 g (theta theta'
        + psi psi')``, 0 when V matches the law) and their sum ``total``.
    """
    x = np.asarray(x, dtype=float)
    th, ps, thd, psd = x[..., 0], x[..., 1], x[..., 2], x[..., 3]
    c0 = p.c0
    gdd = np.asarray(gdd, dtype=float)
    i1 = c0 * thd * (g0 * (1.0 - 2.0 * sat(th * thd)) * th + gdd * np.sin(th) * np.cos(ps))
    i2 = c0 * psd * (g0 * (1.0 - 2.0 * sat(ps * psd)) * ps + gdd * np.sin(ps) * np.cos(th))
    i3 = -k * (thd**2 + psd**2)
    lateral = -c0 * np.asarray(hdd) * np.cos(ps) * psd
    cancel = (gamma_v - gamma_law) * c0 * p.g * (th * thd + ps * psd)
    total = i1 + i2 + i3 + lateral + cancel
    return {"I1": i1, "I2": i2, "I3": i3, "lateral": lateral, "cancellation": cancel,
            "total": total}


def liapunov_rate(x, gdd, hdd, p: TorsoParameters, k, g0, gamma_law=1.0,
                  gamma_v=1.0) -> np.ndarray:
    """``dV/dt`` along trajectories of (9) under the law (38): the ``total`` of
    :func:`liapunov_rate_terms` (eqs 32-35, corrected; see the module notes)."""
    return liapunov_rate_terms(x, gdd, hdd, p, k, g0, gamma_law, gamma_v)["total"]


def liapunov_gradient(x, p: TorsoParameters, omega1, omega2, g0, gamma=1.0) -> np.ndarray:
    """``(..., 4)`` partial derivatives of V (eq 33) with respect to (theta, psi, theta', psi')."""
    x = np.asarray(x, dtype=float)
    th, ps, thd, psd = x[..., 0], x[..., 1], x[..., 2], x[..., 3]
    c0, c0g, mu = p.c0, p.c0 * p.g, p.mu
    d_th = (omega1**2 + c0 * g0) * th + c0g * (gamma * th - np.sin(th) * np.cos(ps))
    d_ps = ((omega2**2 + c0 * g0) * ps + c0g * (gamma * ps - np.sin(ps) * np.cos(th))
            - 0.5 * mu * np.sin(2 * ps) * thd**2)
    return np.stack([d_th, d_ps, (1 - mu * np.sin(ps) ** 2) * thd, psd], axis=-1)


def printed_i1(x, t, p: TorsoParameters, g0) -> np.ndarray:
    """I1 of eq (35) exactly as printed (``theta'`` where ``theta`` belongs; see the notes)."""
    x = np.asarray(x, dtype=float)
    th, ps, thd = x[..., 0], x[..., 1], x[..., 2]
    return p.c0 * g0 * thd * (-2 * sat(th * thd) * thd + thd
                              + np.sin(2 * np.pi * t) * np.cos(ps) * np.sin(th))


def simulate_closed_loop(x0, duration, dt, p: TorsoParameters, law: dict, gdd, hdd,
                         record_every: int = 1) -> np.ndarray:
    """Integrate (10) under the law (38) with MuJoCo's scheme (semi-implicit Euler: rates
    first, then angles with the new rates; control and base accelerations at the step start).

    Parameters
    ----------
    x0
        ``(n, 4)`` initial states.
    duration, dt
        Simulated time and step (s).
    law
        Keyword arguments of :func:`onoff_law` except ``x`` (``omega1, omega2, k, c0, g, g0``,
        optional ``gamma``); values scalar or ``(n,)``.
    gdd, hdd
        Callables ``t -> acceleration`` (vectorised over ``t``) of the base.
    record_every
        Keep every this many steps.

    Returns
    -------
    numpy.ndarray
        ``(n_records, n, 4)`` states at steps ``0, record_every, ...``.
    """
    x = np.array(x0, dtype=float)
    n_steps = round(duration / dt)
    out = np.empty(((n_steps + record_every - 1) // record_every,) + x.shape)
    for j in range(n_steps):
        t = j * dt
        if j % record_every == 0:
            out[j // record_every] = x
        acc = accelerations_eq9(x, onoff_law(x, **law), gdd(t), hdd(t), p)
        rates = x[:, 2:4] + dt * acc
        x = np.concatenate([x[:, 0:2] + dt * rates, rates], axis=1)
    return out
