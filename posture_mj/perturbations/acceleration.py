"""Prescribed base *accelerations*: white noise (the papers' Brownian platform), sines, steps,
ramps and user samples.  Overview: :mod:`posture_mj.perturbations`."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import PostureError
from .signal import Axes, Perturbation, _ax, _Deterministic, _resolve_axes


@dataclass(frozen=True)
class WhiteNoise(Perturbation):
    """White-noise acceleration: ``N(0, sigma) / sqrt(dt)`` per physics step and base joint.

    This is the Euler-Maruyama discretisation of a white-noise acceleration of intensity
    ``sigma`` (m s^-2 sqrt(Hz)): the platform velocity is then a Brownian motion with
    ``Var[v(t)] = sigma^2 t``.  ``sigma`` is a scalar or one value per driven base joint.

    It is the papers' "Brownian platform" (Askarian & van den Bogert, Sec. 2.3), and it is not
    what a laboratory platform does: the displacement is the integral of a random walk,

        ``x(t) = sigma int_0^t B(s) ds``,  ``Var[x(t)] = sigma^2 t^3 / 3``,

    so the platform wanders without bound: its RMS distance from the start is
    ``sigma sqrt(t^3 / 3)`` (the median ``|x|`` is 0.674 times that).  For the papers'
    ``sigma = 0.4``: 7.3 m after 10 s, 38 m after 30 s, 231 m after 100 s (median 4.9, 26,
    156 m); for ``sigma = 0.01``: 0.18, 0.95, 5.8 m.  The per-step acceleration has the RMS
    ``sigma / sqrt(dt)``, 40 m/s^2 at ``sigma = 0.4`` and ``dt = 1e-4`` s.  The body's
    dynamics only see the acceleration, so the papers' results are unaffected, but a
    displacement-based outcome (a centre-of-pressure record, a platform-to-sway FRF) needs a
    lab signal: :class:`~posture_mj.perturbations.BandLimitedNoise` (a random displacement with
    a given RMS in a frequency band), :class:`~posture_mj.perturbations.PRTS` or
    :class:`~posture_mj.perturbations.Multisine`.
    """

    sigma: float | Sequence[float]
    axes: Axes = None
    stochastic = True

    def check(self, base_names, n_paths, dt, duration):
        axes = _resolve_axes(self.axes, base_names)
        sigma = np.broadcast_to(np.asarray(self.sigma, dtype=float), axes.shape)
        if not (np.isfinite(sigma).all() and (sigma >= 0).all()):
            raise PostureError(f"white-noise sigma must be finite and >= 0, got {self.sigma!r}")

    def step_scale(self, dt: float, base_names: Sequence[str]) -> np.ndarray:
        """Per base joint, the factor of the standard normal variate drawn per step:
        ``sigma / sqrt(dt)`` on the driven axes, 0 elsewhere (also the native plugin's,
        which draws the same variates in the step: :mod:`posture_mj.rollout.nativepath`)."""
        axes = _resolve_axes(self.axes, base_names)
        sigma = np.broadcast_to(np.asarray(self.sigma, dtype=float), axes.shape)
        scale = np.zeros(len(base_names))
        scale[axes] = sigma / np.sqrt(dt)
        return scale

    def acceleration(self, t, dt, base_names, streams, paths):
        xi = streams.standard_normal(len(t), len(base_names))
        xi *= self.step_scale(dt, base_names)  # in place: the same products, no copies
        return xi

    def describe(self):
        return {"type": "white_noise", "sigma": np.asarray(self.sigma).tolist(), "axes": _ax(self)}


@dataclass(frozen=True)
class Sinusoid(_Deterministic):
    """``amplitude sin(2 pi frequency t + phase)``."""

    amplitude: float
    frequency: float
    phase: float = 0.0
    axes: Axes = None

    def _value(self, t):
        return self.amplitude * np.sin(2 * np.pi * self.frequency * t + self.phase)

    def describe(self):
        return {"type": "sinusoid", "amplitude": self.amplitude, "frequency": self.frequency,
                "phase": self.phase, "axes": _ax(self)}


@dataclass(frozen=True)
class SumOfSines(_Deterministic):
    """``sum_k amplitudes[k] sin(2 pi frequencies[k] t + phases[k])``."""

    amplitudes: Sequence[float]
    frequencies: Sequence[float]
    phases: Sequence[float] | None = None
    axes: Axes = None

    def check(self, base_names, n_paths, dt, duration):
        super().check(base_names, n_paths, dt, duration)
        n = len(self.amplitudes)
        if len(self.frequencies) != n or (self.phases is not None and len(self.phases) != n):
            raise PostureError("sum of sines needs as many frequencies (and phases) as amplitudes")

    def _value(self, t):
        a = np.asarray(self.amplitudes, float)
        f = np.asarray(self.frequencies, float)
        ph = np.zeros_like(a) if self.phases is None else np.asarray(self.phases, float)
        return (a * np.sin(2 * np.pi * f * t[:, None] + ph)).sum(axis=1)

    def describe(self):
        return {"type": "sum_of_sines", "amplitudes": list(self.amplitudes),
                "frequencies": list(self.frequencies),
                "phases": None if self.phases is None else list(self.phases), "axes": _ax(self)}


@dataclass(frozen=True)
class Step(_Deterministic):
    """``amplitude`` from ``time`` on, 0 before."""

    amplitude: float
    time: float = 0.0
    axes: Axes = None

    def _value(self, t):
        return np.where(t >= self.time, self.amplitude, 0.0)

    def describe(self):
        return {"type": "step", "amplitude": self.amplitude, "time": self.time, "axes": _ax(self)}


@dataclass(frozen=True)
class Ramp(_Deterministic):
    """0 before ``start``, linear to ``amplitude`` at ``stop``, ``amplitude`` after."""

    amplitude: float
    start: float
    stop: float
    axes: Axes = None

    def check(self, base_names, n_paths, dt, duration):
        super().check(base_names, n_paths, dt, duration)
        if not self.stop > self.start:
            raise PostureError(f"ramp stop ({self.stop}) must be after its start ({self.start})")

    def _value(self, t):
        return self.amplitude * np.clip((t - self.start) / (self.stop - self.start), 0.0, 1.0)

    def describe(self):
        return {"type": "ramp", "amplitude": self.amplitude, "start": self.start,
                "stop": self.stop, "axes": _ax(self)}


class Samples(Perturbation):
    """User samples of the base acceleration at ``rate`` Hz, linearly interpolated.

    ``values`` has shape ``(T,)`` (one base joint or all alike), ``(T, n_axes)`` or
    ``(n_paths, T, n_axes)`` (one signal per path); sample ``k`` is at ``t = k / rate``, and the
    samples must cover the whole simulation.
    """

    def __init__(self, values: np.ndarray, rate: float, axes: Axes = None) -> None:
        v = np.asarray(values, dtype=float)
        if v.ndim == 1:
            v = v[None, :, None]
        elif v.ndim == 2:
            v = v[None]
        if v.ndim != 3 or v.shape[1] < 2 or not np.isfinite(v).all():
            raise PostureError(
                "sampled perturbation must be finite with shape (T,), (T, n_axes) or "
                f"(n_paths, T, n_axes) and T >= 2; got shape {np.shape(values)}"
            )
        self.values = v
        self.rate = float(rate)
        self.axes = axes

    def check(self, base_names, n_paths, dt, duration):
        axes = _resolve_axes(self.axes, base_names)
        if self.values.shape[2] not in (1, len(axes)):
            raise PostureError(f"sampled perturbation has {self.values.shape[2]} axes, the model "
                               f"drives {len(axes)} ({', '.join(base_names)})")
        if self.values.shape[0] not in (1, n_paths):
            raise PostureError(f"sampled perturbation has {self.values.shape[0]} paths, "
                               f"the simulation {n_paths}")
        covered = (self.values.shape[1] - 1) / self.rate
        if covered + 1e-12 < duration - dt:
            raise PostureError(f"sampled perturbation covers {covered:g} s, the simulation "
                               f"needs {duration:g} s")

    def acceleration(self, t, dt, base_names, streams, paths):
        axes = _resolve_axes(self.axes, base_names)
        pos = np.asarray(t) * self.rate
        k = np.clip(np.floor(pos).astype(int), 0, self.values.shape[1] - 2)
        w = (pos - k)[:, None, None]
        v = self.values if self.values.shape[0] == 1 else self.values[paths]
        seg = (1.0 - w) * v[:, k].transpose(1, 0, 2) + w * v[:, k + 1].transpose(1, 0, 2)
        out = np.zeros((len(t), seg.shape[1], len(base_names)))
        out[:, :, axes] = seg
        return out

    def describe(self):
        return {"type": "samples", "rate": self.rate, "shape": list(self.values.shape),
                "axes": _ax(self)}
