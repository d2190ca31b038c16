"""Unit conversions: the one place where the papers' non-SI units become SI.

Everything inside posture-mj is SI (m, kg, s, N, rad).  Chow & Jacobson (1971/72) work in the
British gravitational system (feet, slugs, pounds-force, seconds, with ``g = 32.2 ft/s^2``);
their numbers are converted here and nowhere else.

Exact definitions: 1 ft = 0.3048 m (international foot), 1 lbf = 0.45359237 kg x 9.80665 m/s^2
(standard gravity), 1 slug = 1 lbf s^2 / ft.
"""

from __future__ import annotations

#: One foot in metres (exact).
FOOT = 0.3048
#: One inch in metres (exact).
INCH = FOOT / 12.0
#: One pound-force in newtons (exact: avoirdupois pound times standard gravity).
POUND_FORCE = 0.45359237 * 9.80665
#: One slug in kilograms (1 lbf s^2/ft = 14.5939029... kg).
SLUG = POUND_FORCE / FOOT
#: One slug ft^2 (moment of inertia) in kg m^2.
SLUG_FOOT2 = SLUG * FOOT**2
#: One ft/s (speed) in m/s.
FOOT_PER_SECOND = FOOT
#: One ft/s^2 (acceleration) in m/s^2.
FOOT_PER_SECOND2 = FOOT
#: One 1/ft (e.g. Chow & Jacobson's c0 = M rho / A) in 1/m.
PER_FOOT = 1.0 / FOOT
#: The gravitational acceleration Chow & Jacobson use, 32.2 ft/s^2 (= 9.81456 m/s^2), in m/s^2.
G_CHOW_JACOBSON = 32.2 * FOOT_PER_SECOND2


def feet(value: float) -> float:
    """Length in metres of ``value`` feet."""
    return value * FOOT


def slugs(value: float) -> float:
    """Mass in kilograms of ``value`` slugs."""
    return value * SLUG


def slug_feet2(value: float) -> float:
    """Moment of inertia in kg m^2 of ``value`` slug ft^2."""
    return value * SLUG_FOOT2


def to_feet(value: float) -> float:
    """Length in feet of ``value`` metres."""
    return value / FOOT


def to_slugs(value: float) -> float:
    """Mass in slugs of ``value`` kilograms."""
    return value / SLUG


def to_slug_feet2(value: float) -> float:
    """Moment of inertia in slug ft^2 of ``value`` kg m^2."""
    return value / SLUG_FOOT2
