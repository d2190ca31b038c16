"""User-facing errors.

Every mistake a user can make with a parameter, a name or a file raises :class:`PostureError`
with one line saying what is wrong and what is allowed.  The CLI prints that line and exits 2.
"""

from __future__ import annotations

from collections.abc import Iterable


class PostureError(ValueError):
    """Bad input: the message says what is wrong and what is allowed."""


def unknown_name(kind: str, name: object, available: Iterable[str]) -> PostureError:
    """Error for a name that is not one of ``available`` (models, controllers, ...)."""
    names = ", ".join(sorted(available)) or "(none)"
    return PostureError(f"unknown {kind} {name!r}; available: {names}")


def check_positive(name: str, value: object) -> float:
    """Return ``value`` as a float if it is a finite number > 0, else raise a clear error."""
    if isinstance(value, (str, bytes, bool)):
        raise PostureError(f"{name} must be a positive number, got {value!r}")
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise PostureError(f"{name} must be a positive number, got {value!r}") from None
    if not (v > 0.0 and v < float("inf")):
        raise PostureError(f"{name} must be a finite number > 0, got {value!r}")
    return v


def check_rate_divides(name: str, rate: float, dt: float) -> int:
    """Number of physics steps per period of ``rate``; the period must be a multiple of dt."""
    rate = check_positive(name, rate)
    steps = 1.0 / (rate * dt)
    n = round(steps)
    if n < 1 or abs(steps - n) > 1e-9 * max(1.0, steps):
        raise PostureError(
            f"{name} = {rate:g} Hz does not divide the physics rate {1.0 / dt:g} Hz "
            f"(dt = {dt:g} s); allowed: {1.0 / dt:g} Hz divided by a whole number"
        )
    return n
