"""Segment inertial data (Chandler et al. 1975, as printed by Hou et al. Tables 2-3) and the
assembly of rigid segments, eqs (40)-(43) of Hou et al.

Units: the tables print kg, cm and kg cm^2; everything here is SI (kg, m, kg m^2).

Chandler's segment frame, as the printed data use it
---------------------------------------------------
``x`` anterior, ``y`` to the subject's right, ``z`` inferior (distal): the right arm's CoM lies at
``y = +21.92 cm``, the shank's CoM 42.41 cm along ``+z`` from the thigh's, and the arms' CoM
15.75 cm below the torso's.  The leg data are a right leg; the left leg is its mirror image about
the sagittal plane, which flips the signs of the products of inertia that involve ``y``.

Printed values that do not follow from the component rows (``tests/test_anthropometry.py``)
-------------------------------------------------------------------------------------------
Table 3, "Combined": mass 42.41 kg (the rows add to 44.68 kg); CoM z = 2.49 cm (2.36 cm with the
true mass; 2.49 = 105.53 kg cm / 42.41 kg); I_xx = 28022.01 and I_yy = 24382.46 kg cm^2 (these
follow from the wrong CoM; 28021.28 and 24381.72 about the true CoM); I_zz = 7304.34 kg cm^2 (the
rows give 7364.34: a digit slip).  Table 3, "Left arm with hand": its I_xz = +15.67 and
I_yz = +3.78 are not the mirror image of the right arm (-15.67 and -3.78); the printed Combined
products (-679.81, -458.77) are what the correct mirror image gives, so the left arm used here is
the mirrored right arm.  Table 2 is consistent throughout.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

CM = 0.01
KG_CM2 = 1e-4

#: Mirror about the sagittal plane in Chandler's frame (flip y, the lateral axis).
MIRROR_Y = np.diag([1.0, -1.0, 1.0])


def tensor(ixx: float, ixy: float, ixz: float, iyy: float, iyz: float, izz: float) -> np.ndarray:
    """Symmetric inertia tensor from its six printed elements (as printed: ``I_xy`` etc. are the
    tensor's off-diagonal entries)."""
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]], dtype=float)


@dataclass(frozen=True)
class Segment:
    """A rigid segment: mass (kg), CoM (m) and inertia tensor about the CoM (kg m^2), both in
    the frame of the table it comes from."""

    mass: float
    com: np.ndarray
    inertia: np.ndarray

    def mirrored(self) -> Segment:
        """The mirror image about the sagittal plane (y -> -y)."""
        return Segment(self.mass, MIRROR_Y @ self.com, MIRROR_Y @ self.inertia @ MIRROR_Y)

    def scaled(self, factor: float) -> Segment:
        """The same segment with mass and inertia times ``factor`` (a half upper body: 0.5)."""
        return Segment(self.mass * factor, self.com.copy(), self.inertia * factor)


def _seg(mass: float, com_cm: Sequence[float], inertia_kgcm2: np.ndarray) -> Segment:
    return Segment(mass, np.asarray(com_cm, float) * CM, inertia_kgcm2 * KG_CM2)


# ---- Table 2: legs (frame of the thigh) -----------------------------------------------------
THIGH = _seg(6.52, [0, 0, 0], tensor(1224.61, 15.55, -62.64, 1250.19, 75.07, 268.43))
SHANK = _seg(2.69, [0, 0, 42.41], tensor(393.54, 3.60, 7.40, 390.37, 6.76, 29.54))
PRINTED_LEG = _seg(9.21, [0, 0, 12.39], tensor(5043.28, 19.15, -55.24, 5065.69, 81.83, 297.97))

# ---- Table 3: upper body (frame of the torso) ----------------------------------------------
TORSO_HEAD = _seg(37.98, [0, 0, 0],
                  tensor(21172.01, -2687.27, -648.47, 20744.19, -458.77, 4071.38))
RIGHT_ARM = _seg(3.35, [0, 21.92, 15.75], tensor(1108.61, 1.85, -15.67, 1112.37, 3.78, 36.85))
PRINTED_LEFT_ARM = _seg(3.35, [0, -21.92, 15.75],
                        tensor(1108.61, -1.85, 15.67, 1112.37, 3.78, 36.85))
PRINTED_UPPER_BODY = _seg(42.41, [0, 0, 2.49],
                          tensor(28022.01, -2687.27, -679.81, 24382.46, -458.77, 7304.34))


def skew(r: np.ndarray) -> np.ndarray:
    """``Omega(r)`` of eq. (43): ``Omega(r) v = r x v``."""
    x, y, z = r
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def assemble(parts: Sequence[tuple[Segment, np.ndarray, np.ndarray]]) -> Segment:
    """Combine rigid segments into one, eqs (40)-(43).

    Parameters
    ----------
    parts
        ``(segment, R, p)``: the segment's data in its own frame ``F_v``, and the rotation ``R``
        and origin ``p`` of ``F_v`` in the common frame (eq. 40 composes them along a chain).

    Returns
    -------
    Segment
        Total mass (41), CoM (41) and inertia tensor about the combined CoM (42) in the common
        frame: the CoM of each part is ``p + R com`` and (42) is applied about the total CoM.
    """
    masses = np.array([s.mass for s, _, _ in parts])
    coms = np.array([np.asarray(p) + np.asarray(r) @ s.com for s, r, p in parts])
    total = masses.sum()
    com = (masses[:, None] * coms).sum(axis=0) / total
    inertia = np.zeros((3, 3))
    for (seg, rot, _), m, c in zip(parts, masses, coms, strict=True):
        r = np.asarray(rot)
        w = skew(c - com)
        inertia += r @ seg.inertia @ r.T + m * w.T @ w
    return Segment(float(total), com, inertia)


def leg() -> Segment:
    """The combined right leg (thigh + shank) in the thigh frame (Table 2, "Combined")."""
    eye = np.eye(3)
    return assemble([(THIGH, eye, np.zeros(3)), (SHANK, eye, np.zeros(3))])


def upper_body() -> Segment:
    """The upper body (torso with head + both arms with hands) in the torso frame; the left arm
    is the mirrored right arm (see the module docstring)."""
    eye = np.eye(3)
    zero = np.zeros(3)
    return assemble([(TORSO_HEAD, eye, zero), (RIGHT_ARM, eye, zero),
                     (RIGHT_ARM.mirrored(), eye, zero)])
