"""Prescribed base accelerations: the platform signals of the papers' experiments.

A perturbation gives, for each physics step ``j`` (time ``t_j = j dt``, the start of the step),
the acceleration of every prescribed base joint (m/s^2 for slides, rad/s^2 for hinges) over
that step.  All signals share the same interface, so the engine treats them alike:

========================  ==================================================================
signal                    value at t (per base joint)
========================  ==================================================================
``WhiteNoise(sigma)``     ``N(0, sigma) / sqrt(dt)`` per step, independent per path: the
                          Brownian-increment acceleration of Askarian & van den Bogert
                          (``dW1``, Sec. 2.3); ``sigma`` in m s^-2 sqrt(Hz)
``Sinusoid(a, f, phi)``   ``a sin(2 pi f t + phi)``
``SumOfSines(a, f, phi)`` ``sum_k a_k sin(2 pi f_k t + phi_k)``
``Step(a, t0)``           ``a`` for ``t >= t0``, else 0
``Ramp(a, t0, t1)``       0 before ``t0``, linear to ``a`` at ``t1``, then ``a``
``Samples(v, rate)``      user samples at ``rate`` Hz, linearly interpolated; ``v`` of shape
                          ``(T,)``, ``(T, n_base)`` or ``(n_paths, T, n_base)``
========================  ==================================================================

Signals add: ``WhiteNoise(0.1) + Sinusoid(0.5, 1.0)``.  ``axes`` picks the base joints a signal
drives (names or indices; default all).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .errors import PostureError
from .streams import PathStreams

Axes = Sequence[int | str] | int | str | None


def _resolve_axes(axes: Axes, names: Sequence[str]) -> np.ndarray:
    if axes is None:
        return np.arange(len(names))
    items = [axes] if isinstance(axes, (int, str)) else list(axes)
    out = []
    for a in items:
        if isinstance(a, str):
            if a not in names:
                raise PostureError(f"unknown base joint {a!r}; available: {', '.join(names)}")
            out.append(list(names).index(a))
        elif 0 <= int(a) < len(names):
            out.append(int(a))
        else:
            raise PostureError(f"base axis {a!r} out of range 0..{len(names) - 1}")
    return np.array(out, dtype=int)


class Perturbation:
    """Base class of prescribed base accelerations."""

    #: Whether the signal draws from the per-path platform stream.
    stochastic: bool = False

    def __add__(self, other: Perturbation) -> Perturbation:
        return Sum((self, other))

    def check(self, base_names: Sequence[str], n_paths: int, dt: float, duration: float) -> None:
        """Raise :class:`PostureError` if the signal cannot drive this simulation."""

    def acceleration(
        self,
        t: np.ndarray,
        dt: float,
        base_names: Sequence[str],
        streams: PathStreams,
        paths: np.ndarray,
    ) -> np.ndarray:
        """Accelerations ``(len(t), len(paths) or 1, n_base)`` over the steps starting at ``t``."""
        raise NotImplementedError

    def describe(self) -> dict[str, Any]:
        """JSON-serialisable description for metadata."""
        raise NotImplementedError


@dataclass(frozen=True)
class Sum(Perturbation):
    """Sum of perturbations."""

    parts: tuple[Perturbation, ...]

    @property
    def stochastic(self) -> bool:  # type: ignore[override]
        return any(p.stochastic for p in self.parts)

    def check(self, base_names, n_paths, dt, duration):
        for p in self.parts:
            p.check(base_names, n_paths, dt, duration)

    def acceleration(self, t, dt, base_names, streams, paths):
        total = None
        for p in self.parts:
            a = p.acceleration(t, dt, base_names, streams, paths)
            total = a if total is None else total + a
        return total

    def describe(self):
        return {"type": "sum", "parts": [p.describe() for p in self.parts]}


class _Deterministic(Perturbation):
    axes: Axes

    def _value(self, t: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def check(self, base_names, n_paths, dt, duration):
        _resolve_axes(self.axes, base_names)

    def acceleration(self, t, dt, base_names, streams, paths):
        out = np.zeros((len(t), 1, len(base_names)))
        out[:, 0, _resolve_axes(self.axes, base_names)] = self._value(np.asarray(t))[:, None]
        return out


@dataclass(frozen=True)
class WhiteNoise(Perturbation):
    """White-noise acceleration: ``N(0, sigma) / sqrt(dt)`` per physics step and base joint.

    This is the Euler-Maruyama discretisation of a white-noise acceleration of intensity
    ``sigma`` (m s^-2 sqrt(Hz)): the platform velocity is then a Brownian motion with
    ``Var[v(t)] = sigma^2 t``.  ``sigma`` is a scalar or one value per driven base joint.
    """

    sigma: float | Sequence[float]
    axes: Axes = None
    stochastic = True

    def check(self, base_names, n_paths, dt, duration):
        axes = _resolve_axes(self.axes, base_names)
        sigma = np.broadcast_to(np.asarray(self.sigma, dtype=float), axes.shape)
        if not (np.isfinite(sigma).all() and (sigma >= 0).all()):
            raise PostureError(f"white-noise sigma must be finite and >= 0, got {self.sigma!r}")

    def acceleration(self, t, dt, base_names, streams, paths):
        axes = _resolve_axes(self.axes, base_names)
        xi = streams.standard_normal(len(t), len(base_names))
        out = np.zeros_like(xi)
        sigma = np.broadcast_to(np.asarray(self.sigma, dtype=float), axes.shape)
        out[:, :, axes] = xi[:, :, axes] * (sigma / np.sqrt(dt))
        return out

    def describe(self):
        return {"type": "white_noise", "sigma": np.asarray(self.sigma).tolist(), "axes": _ax(self)}


def _ax(p: Any) -> Any:
    return None if p.axes is None else np.asarray(p.axes).tolist()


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


def parse_perturbation(text: str) -> Perturbation:
    """Parse the CLI form ``kind:key=value,...`` (``white:sigma=0.4``, ``sine:amplitude=1,
    frequency=0.5``, ``step:amplitude=1,time=2``, ``ramp:amplitude=1,start=1,stop=2``);
    several signals are joined with ``+``."""
    kinds = {"white": WhiteNoise, "sine": Sinusoid, "step": Step, "ramp": Ramp}
    parts = []
    for item in text.split("+"):
        kind, _, rest = item.strip().partition(":")
        if kind not in kinds:
            raise PostureError(f"unknown perturbation {kind!r}; available: {', '.join(kinds)}")
        kwargs: dict[str, float] = {}
        for pair in filter(None, rest.split(",")):
            key, eq, value = pair.partition("=")
            try:
                kwargs[key.strip()] = float(value)
            except ValueError:
                raise PostureError(f"perturbation value {pair!r} is not key=number") from None
            if not eq:
                raise PostureError(f"perturbation value {pair!r} is not key=number")
        try:
            parts.append(kinds[kind](**kwargs))
        except TypeError as exc:
            raise PostureError(f"bad parameters for perturbation {kind!r}: {exc}") from None
    return parts[0] if len(parts) == 1 else Sum(tuple(parts))
