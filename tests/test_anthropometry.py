"""Segment assembly, eqs (40)-(43), against Hou et al.'s Tables 2 and 3 (Chandler et al. 1975)."""

from __future__ import annotations

import numpy as np
import pytest

from posture_mj import anthropometry as a

KG_CM2 = 1e-4


def test_leg_assembly_reproduces_table2_combined_row():
    leg = a.leg()
    printed = a.PRINTED_LEG
    assert leg.mass == pytest.approx(printed.mass, abs=0.005)
    np.testing.assert_allclose(leg.com, printed.com, atol=0.005 * a.CM)  # printed to 0.01 cm
    np.testing.assert_allclose(leg.inertia, printed.inertia, atol=0.005 * KG_CM2)


def test_upper_body_assembly_against_table3():
    upper = a.upper_body()
    printed = a.PRINTED_UPPER_BODY
    # consistent with the component rows: the three products of inertia
    for i, j in ((0, 1), (0, 2), (1, 2)):
        assert upper.inertia[i, j] == pytest.approx(printed.inertia[i, j], abs=0.005 * KG_CM2)
    # NOT consistent (named here, explained in posture_mj.anthropometry):
    assert upper.mass == pytest.approx(37.98 + 2 * 3.35)  # 44.68 kg
    assert printed.mass == pytest.approx(42.41)  # misprinted total
    assert upper.com[2] == pytest.approx(2 * 3.35 * 15.75 / 44.68 * a.CM)  # 2.36 cm
    assert printed.com[2] == pytest.approx(2 * 3.35 * 15.75 / 42.41 * a.CM, abs=0.005 * a.CM)
    # I_xx, I_yy printed about the misprinted CoM 2.49 cm: reproduce that, then the true values
    shifted = upper.inertia.copy()
    dz = printed.com[2] - upper.com[2]
    shifted[0, 0] += upper.mass * dz**2
    shifted[1, 1] += upper.mass * dz**2
    for k in (0, 1):
        assert shifted[k, k] == pytest.approx(printed.inertia[k, k], abs=0.02 * KG_CM2)
        assert abs(upper.inertia[k, k] - printed.inertia[k, k]) > 0.5 * KG_CM2
    # I_zz: the rows give 7364.34; 7304.34 is printed (a digit slip)
    assert upper.inertia[2, 2] == pytest.approx(7364.34 * KG_CM2, abs=0.005 * KG_CM2)
    assert printed.inertia[2, 2] == pytest.approx(7304.34 * KG_CM2)


def test_printed_left_arm_is_not_the_mirror_image_of_the_right_arm():
    mirrored = a.RIGHT_ARM.mirrored()
    np.testing.assert_allclose(mirrored.com, a.PRINTED_LEFT_ARM.com)
    assert mirrored.inertia[0, 1] == pytest.approx(a.PRINTED_LEFT_ARM.inertia[0, 1])  # I_xy
    # the printed I_xz and I_yz have the wrong sign ...
    assert mirrored.inertia[0, 2] == pytest.approx(-a.PRINTED_LEFT_ARM.inertia[0, 2])
    assert mirrored.inertia[1, 2] == pytest.approx(-a.PRINTED_LEFT_ARM.inertia[1, 2])
    # ... and the printed Combined row was computed with the correct mirror image
    with_printed = a.assemble([(s, np.eye(3), np.zeros(3)) for s in
                               (a.TORSO_HEAD, a.RIGHT_ARM, a.PRINTED_LEFT_ARM)])
    assert with_printed.inertia[0, 2] != pytest.approx(a.PRINTED_UPPER_BODY.inertia[0, 2],
                                                       abs=1 * KG_CM2)


def test_assembly_is_frame_covariant():
    """Rotating every part's frame and position rotates the combined tensor (eqs 40-42)."""
    rng = np.random.default_rng(0)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    q *= np.sign(np.linalg.det(q))
    parts = [(a.THIGH, np.eye(3), np.zeros(3)), (a.SHANK, np.eye(3), np.zeros(3))]
    rotated = [(s, q @ r, q @ p) for s, r, p in parts]
    base, rot = a.assemble(parts), a.assemble(rotated)
    np.testing.assert_allclose(rot.inertia, q @ base.inertia @ q.T, atol=1e-12)
    np.testing.assert_allclose(rot.com, q @ base.com, atol=1e-12)
