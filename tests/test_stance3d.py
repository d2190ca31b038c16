"""The MJCF stance3d model against Hou et al.'s own equations: D-H frames (Table 1, eqs 2-3),
inertia matrix (19)-(21), gravity (22), constraints (7)-(15), range (18); and manifold_pd (39)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

import posture_mj as pm
from posture_mj.analytic import stance3d as ref
from posture_mj.dynamics import DynamicsProbe
from posture_mj.models import stance3d as st

T = ref.PAPER_TO_MUJOCO


@pytest.fixture(scope="module")
def stance():
    return pm.load_model("stance3d")


@pytest.fixture(scope="module")
def geom(stance):
    return st.stance_geometry(stance)


def _set(model, data, q):
    data.qpos[:] = 0
    data.qpos[model.coordinates.qpos_ids] = q
    mujoco.mj_forward(model.mjmodel, data)


def test_geometry_defaults_and_winter_check(stance, geom):
    assert geom.e == pytest.approx(0.06)
    assert 2 * geom.d == pytest.approx(0.2032)
    assert 2 * geom.d_l == pytest.approx(0.1742)
    assert geom.beta0 == pytest.approx(np.arcsin((0.1016 - 0.0871) / geom.h_l))
    h = 1.721
    assert geom.h_l == pytest.approx(0.491 * h)
    # Winter's thigh-CoM to shank-CoM distance vs Table 2's 42.41 cm
    winter = (0.567 * 0.245 + 0.433 * 0.246) * h
    assert winter == pytest.approx(0.4241, rel=0.01)
    assert geom.h_cl == pytest.approx(0.491 * h - (0.433 * 0.245 * h + 0.12387), abs=1e-4)
    assert geom.h_cu == pytest.approx(0.626 * 0.288 * h)
    other = pm.load_model("stance3d", stature=1.80, upper_com=0.35)
    assert other.derived["h_l"] == pytest.approx(0.491 * 1.80)
    assert other.derived["h_cu"] == pytest.approx(0.35)
    with pytest.raises(pm.PostureError, match="stance_width > hip_width"):
        pm.load_model("stance3d", stance_width=0.1)


def test_xml_file_is_the_default_subject(stance):
    raw = mujoco.MjModel.from_xml_path(str(stance.definition.path))
    for field in ("body_mass", "body_ipos", "body_inertia", "body_iquat", "body_pos",
                  "jnt_axis", "eq_data", "eq_solref", "eq_solimp", "dof_armature"):
        np.testing.assert_allclose(getattr(raw, field), getattr(stance.mjmodel, field),
                                   atol=1e-12, err_msg=field)


def test_joint_frames_are_the_dh_frames_of_table1(stance, geom):
    m = stance.mjmodel
    d = mujoco.MjData(m)
    rng = np.random.default_rng(1)
    for _ in range(20):
        q = rng.uniform(-0.6, 0.6, 6)  # open-chain kinematics: any q
        _set(stance, d, q)
        for side in ("l", "r"):
            frames = ref.frames(q, geom, side)
            for name, (rot, origin) in zip(("alpha", "beta_bar", "beta"), frames, strict=True):
                j = m.joint(f"{name}_{side}").id
                np.testing.assert_allclose(d.xanchor[j], T @ origin, atol=1e-12)
                np.testing.assert_allclose(d.xaxis[j], T @ rot[:, 2], atol=1e-12)
    # the +-pi/2 twist of F_f: z_f points backwards on the left, forwards on the right
    _set(stance, d, np.zeros(6))
    np.testing.assert_allclose(d.xaxis[m.joint("beta_bar_l").id], [-1, 0, 0], atol=1e-15)
    np.testing.assert_allclose(d.xaxis[m.joint("beta_bar_r").id], [1, 0, 0], atol=1e-15)


def test_tree_mass_matrix_is_eq21_with_half_upper_bodies(stance, geom):
    m = stance.mjmodel
    d = mujoco.MjData(m)
    _set(stance, d, np.zeros(6))
    inert = st.segment_inertias(geom)
    leg = {s: T.T @ inert[f"leg_{s}"] @ T for s in "lr"}
    upper = T.T @ inert["upper"] @ T
    dofs = stance.coordinates.dof_ids
    full = np.zeros((m.nv, m.nv))
    rng = np.random.default_rng(2)
    lm, um = stance.derived["leg_mass"], stance.derived["upper_mass"]
    assert m.body("pelvis_l").mass == pytest.approx(um / 2)
    assert m.body("pelvis_r").mass == pytest.approx(um / 2)
    for _ in range(30):
        q = rng.uniform(-0.6, 0.6, 6)
        _set(stance, d, q)
        mujoco.mj_fullM(m, d, full)
        paper = ref.mass_matrix(q, geom, lm, um, leg, upper)
        np.testing.assert_allclose(full[np.ix_(dofs, dofs)], paper, rtol=1e-10,
                                   atol=1e-12 * np.abs(paper).max())
        np.testing.assert_allclose(d.qfrc_bias[dofs], ref.gravity_torque(q, geom, lm, um),
                                   rtol=1e-10, atol=1e-10)


def test_eq5_misprint_puts_the_upper_body_off_the_midline(geom):
    q = np.zeros(6)
    (_, _), (_, _), (r3, o3) = ref.frames(q, geom, "l")
    printed = o3 + r3 @ ref.upper_com_in_fh(geom, printed=True)
    fixed = o3 + r3 @ ref.upper_com_in_fh(geom)
    assert fixed[2] == pytest.approx(0.0, abs=1e-15)  # Z (lateral) = midline
    assert fixed[0] == pytest.approx(o3[0] + geom.h_cu)  # h_cu above the hip line
    assert abs(printed[2]) == pytest.approx(geom.h_cu * np.cos(geom.beta0) * np.sin(geom.beta0))


def test_explicit_constraints_solve_the_loop_equations(geom):
    lo, hi = ref.free_range(geom)
    assert lo < -0.5 and hi > 0.5
    rng = np.random.default_rng(3)
    for _ in range(200):
        a, b = rng.uniform(-1.2, 1.2), rng.uniform(0.95 * lo, 0.95 * hi)
        q = ref.manifold_q(a, b, geom)
        np.testing.assert_allclose(ref.closure_residuals(q, geom), 0, atol=1e-12)
    np.testing.assert_allclose(ref.manifold_q(0.0, 0.0, geom), 0, atol=1e-15)  # home -> q = 0


def test_printed_eq15_takes_the_wrong_branch_below_minus_14_degrees(geom):
    edge = geom.beta0 - np.arcsin(2 * geom.d / geom.h_l)
    for b in (edge + 0.02, edge - 0.02):
        fixed = ref.manifold_q(0.1, b, geom)
        printed = ref.manifold_q(0.1, b, geom, printed=True)
        assert np.abs(ref.closure_residuals(fixed, geom)).max() < 1e-12
        if b > edge:
            np.testing.assert_allclose(printed, fixed, atol=1e-12)
        else:
            assert printed[3] - fixed[3] == pytest.approx(-np.pi)
            assert np.abs(ref.closure_residuals(printed, geom)).max() > 0.1


def _violation(traj, geom, cap_deg=45.0):
    """Max deviation from (12)-(15) until a joint angle first exceeds ``cap_deg``.

    A fall beyond 45 deg is long lost; there the joint speeds exceed 3 rad/s and the soft
    closure's error grows past 1e-5 rad (quiet-stance sway stays below 10 deg)."""
    s = traj.state[0]
    inside = np.abs(s[:, :6]).max(axis=1) < np.radians(cap_deg)
    n = int(np.argmin(inside)) if not inside.all() else len(inside)
    worst = max(np.abs(ref.manifold_q(s[k, 0], s[k, 2], geom) - s[k, :6]).max()
                for k in range(n))
    return worst, n


@pytest.mark.parametrize("p1", [(5.0, 0.0), (0.0, 5.0), (5.0, -5.0)])
def test_free_fall_stays_on_the_constraint_manifold(stance, geom, p1):
    x0 = ref.manifold_state(*np.radians(p1), geom)
    traj = pm.simulate(stance, "passive", duration=1.2, initial_state=x0, sample_rate=500,
                       progress=False)
    worst, n = _violation(traj, geom)
    print(f"free fall from {p1} deg: max violation of (12)-(15) {worst:.2e} rad "
          f"over {n} samples")
    assert n > 200 and worst < 1e-5


def test_fall_couples_ap_and_ml_sway(stance, geom):
    """Fig. 10: an AP-only initial sway induces ML sway during a free fall, and vice versa."""
    for p1, other in (((0.05, 0.0), 2), ((0.0, 0.05), 0)):
        traj = pm.simulate(stance, "passive", duration=0.6, initial_state=ref.manifold_state(
            *p1, geom), progress=False)
        induced = np.abs(traj.state[0, :, other])
        assert induced[-1] > 1e-5 and induced[-1] > 10 * induced[5]


def _weld_forces(model, traj):
    probe = DynamicsProbe(model.mjmodel, "pelvis_closure")
    return np.array([np.linalg.norm(probe.equality_force(traj.qpos[0, k], traj.qvel[0, k],
                                                          traj.ctrl[0, k]))
                     for k in range(traj.n_samples)])


def test_manifold_pd_balances_and_eliminates_the_constraint_force(stance, geom):
    x0 = ref.manifold_state(np.radians(5), -np.radians(5), geom)
    pd = pm.simulate(stance, "manifold_pd", duration=10.0, initial_state=x0, sample_rate=50,
                     progress=False)
    joint = pm.simulate(stance, "joint_pd", duration=10.0, initial_state=x0, sample_rate=50,
                        controller_params={"joints": ["alpha_l", "beta_bar_l"]}, progress=False)
    f_pd, f_joint = _weld_forces(stance, pd), _weld_forces(stance, joint)
    print(f"max |weld force|: manifold_pd {f_pd.max():.3e}, joint_pd {f_joint.max():.3e} "
          f"(ratio {f_pd.max() / f_joint.max():.2e})")
    assert f_pd.max() < 0.01 * f_joint.max()
    final = pd.state[0, -1]
    assert np.abs(final[:6]).max() < np.radians(0.05)  # back home
    worst, n = _violation(pd, geom)
    assert n == pd.n_samples and worst < 1e-5
    lo, hi = ref.free_range(geom)
    assert (pd.state[0, :, 2] > lo).all() and (pd.state[0, :, 2] < hi).all()  # range (18)
    tau = dict(zip(pd.force_names, pd.forces[0, -1], strict=True))
    # AP ankle torques vanish; ML ankle and hip torques settle at non-zero constants
    assert abs(tau["tau_alpha_l"]) < 0.05 and abs(tau["tau_alpha_r"]) < 0.05
    for name in ("tau_beta_bar_l", "tau_beta_bar_r", "tau_beta_l", "tau_beta_r"):
        assert abs(tau[name]) > 5.0
        late = pd.column(name)[0, -50:]
        assert np.ptp(late) < 1e-3 * abs(tau[name])


def test_manifold_pd_is_batched_and_handles_a_moving_platform(stance, geom):
    x0 = np.stack([ref.manifold_state(a, b, geom) for a, b in ((0.05, -0.05), (0.02, 0.04))])
    sig = pm.perturbations.Sinusoid(1.0, 0.8, axes="platform_x") + pm.perturbations.Sinusoid(
        0.5, 1.3, axes="platform_y")
    both = pm.simulate(stance, "manifold_pd", duration=1.0, n_paths=2, initial_state=x0,
                       perturbation=sig,
                       sample_rate=100, progress=False)
    one = pm.simulate(stance, "manifold_pd", duration=1.0, initial_state=x0[1],
                      perturbation=sig, sample_rate=100, progress=False)
    np.testing.assert_allclose(both.qpos[1], one.qpos[0], rtol=0, atol=1e-12)
    assert np.abs(both.base_pos).max() > 0.05  # the platform moved
    joint = pm.simulate(stance, "joint_pd", duration=1.0, initial_state=x0[1], perturbation=sig,
                        sample_rate=100, progress=False,
                        controller_params={"joints": ["alpha_l", "beta_bar_l"]})
    f_pd, f_joint = _weld_forces(stance, one), _weld_forces(stance, joint)
    assert f_pd.max() < 0.01 * f_joint.max()


def test_manifold_pd_lyapunov_function_does_not_increase(stance, geom):
    """v of eq. (35) along the controlled run (dv/dt = -p1dot' Kd p1dot)."""
    ctrl = pm.controllers.make("manifold_pd", stance)
    x0 = ref.manifold_state(np.radians(5), -np.radians(5), geom)
    traj = pm.simulate(stance, ctrl, duration=3.0, initial_state=x0, sample_rate=100,
                       progress=False)
    state = pm.controllers.SimState(0.0, traj.qpos[0], traj.qvel[0], None,
                                    np.zeros(traj.n_samples, int), None)
    out = ctrl.torques(0.0, state)
    kin = 0.5 * np.einsum("ni,nij,nj->n", out["p1dot"], out["M1"], out["p1dot"])
    v = kin + 0.5 * np.einsum("ni,ij,nj->n", out["p1"], ctrl.kp, out["p1"])
    assert v[-1] < 0.01 * v[0]
    assert np.diff(v).max() <= 1e-9 * v[0]


def test_delayed_control_is_applied_late(stance, geom):
    inner = pm.controllers.make("manifold_pd", stance)
    late = pm.controllers.Delayed(pm.controllers.make("manifold_pd", stance), 0.05)
    x0 = ref.manifold_state(0.05, -0.05, geom)
    a = pm.simulate(stance, inner, duration=0.2, initial_state=x0, sample_rate=1000,
                    progress=False)
    b = pm.simulate(stance, late, duration=0.2, initial_state=x0, sample_rate=1000,
                    progress=False)
    np.testing.assert_allclose(b.ctrl[0, :50], np.tile(a.ctrl[0, 0], (50, 1)))
    assert not np.allclose(b.qpos[0, -1], a.qpos[0, -1])


def test_hou_reproduction_quick(tmp_path):
    """`posture-mj reproduce hou --quick`: figures exist and the qualitative outcomes hold."""
    from posture_mj import reproductions

    res = reproductions.run("hou", tmp_path, quick=True)
    for name in res["figures"]:
        assert (tmp_path / name).read_bytes()[:4] == b"\x89PNG"
    assert (tmp_path / "results.json").is_file()
    f67 = res["fig6_7"]
    assert max(abs(v) for v in f67["final_angles_deg"].values()) < 0.05
    tau = f67["final_torques_Nm"]
    assert abs(tau["tau_alpha_l"]) < 0.1 and abs(tau["tau_alpha_r"]) < 0.1
    assert min(abs(tau[k]) for k in ("tau_beta_bar_l", "tau_beta_bar_r", "tau_beta_l",
                                     "tau_beta_r")) > 5
    assert res["constraint_force"]["ratio"] < 0.01
    assert 0.02 < res["fig9"]["critical_delay_s"] < 1.0
    assert not res["fig9"]["shown"]["0.000"]["lost"]
    assert all(abs(v["induced_final_deg"]) > 1e-3 for v in res["fig10"].values())
    assert res["lyapunov"]["non_increasing"]
    assert 0 < res["sec5_4"]["M1_ratio_min"] <= res["sec5_4"]["M1_ratio_max"]


def test_solver_and_explicit_methods_give_the_same_torques(stance, geom):
    rng = np.random.default_rng(5)
    x = np.stack([ref.manifold_state(*rng.uniform(-0.15, 0.15, 2), geom,
                                     *rng.uniform(-0.3, 0.3, 2)) for _ in range(4)])
    qpos = np.zeros((4, stance.mjmodel.nq))
    qvel = np.zeros((4, stance.mjmodel.nv))
    qpos[:, stance.coordinates.qpos_ids] = x[:, :6]
    qvel[:, stance.coordinates.dof_ids] = x[:, 6:]
    acc = rng.normal(0, 1.0, (4, 2))
    state = pm.controllers.SimState(0.3, qpos, qvel, None, np.arange(4), acc)
    fast = pm.controllers.make("manifold_pd", stance).solver_torques(0.3, state)
    explicit = pm.controllers.make("manifold_pd", stance, method="explicit").torques(
        0.3, state)["tau"]
    np.testing.assert_allclose(fast, explicit, rtol=0, atol=1e-4)
    # F1' tau is exactly the PD law of eq. (37) for both
    out = pm.controllers.make("manifold_pd", stance, method="explicit").torques(0.3, state)
    f1t_tau = np.einsum("nji,nj->ni", out["F1"], fast)
    np.testing.assert_allclose(f1t_tau, out["u1"], atol=1e-8)
    with pytest.raises(pm.PostureError, match="method"):
        pm.controllers.make("manifold_pd", stance, method="magic")


def test_solver_torques_are_the_same_bits_serial_and_batched(stance, geom):
    """One MjData loop (small batches) and the private Batch (large) give identical torques,
    so a path's trajectory does not depend on how many paths run beside it."""
    from posture_mj_controllers import manifold_pd

    rng = np.random.default_rng(11)
    n = 5
    x = np.stack([ref.manifold_state(*rng.uniform(-0.15, 0.15, 2), geom,
                                     *rng.uniform(-0.3, 0.3, 2)) for _ in range(n)])
    qpos = np.zeros((n, stance.mjmodel.nq))
    qvel = np.zeros((n, stance.mjmodel.nv))
    qpos[:, stance.coordinates.qpos_ids] = x[:, :6]
    qvel[:, stance.coordinates.dof_ids] = x[:, 6:]
    acc = rng.normal(0, 1.0, (n, 2))
    ctrl = pm.controllers.make("manifold_pd", stance, disturbance_amplitude=3.0)
    state = pm.controllers.SimState(0.3, qpos, qvel, None, np.arange(n), acc)
    assert n > manifold_pd.SERIAL_PATHS
    batched = ctrl.solver_torques(0.3, state)
    for i in range(n):
        one = pm.controllers.SimState(0.3, qpos[i:i + 1], qvel[i:i + 1], None, np.array([i]),
                                      acc[i:i + 1])
        ctrl.reset(1)
        np.testing.assert_array_equal(ctrl.solver_torques(0.3, one)[0], batched[i])
    # and whole rollouts: path 1 alone equals path 1 among three
    x0 = x[:3, :]
    three = pm.simulate(stance, duration=0.05, n_paths=3, initial_state=x0, progress=False)
    alone = pm.simulate(stance, duration=0.05, paths=[1], initial_state=x0[1], progress=False)
    np.testing.assert_array_equal(alone.qpos[0], three.qpos[1])
    np.testing.assert_array_equal(alone.ctrl[0], three.ctrl[1])


def test_initial_states_off_the_manifold_are_refused(stance, geom):
    good = ref.manifold_state(0.05, -0.05, geom, 0.1, 0.2)
    pm.simulate(stance, "passive", duration=0.01, initial_state=good, progress=False)
    bad = good.copy()
    bad[1] += 0.01  # alpha_r != alpha_l violates (12)
    with pytest.raises(pm.PostureError, match=r"violate the constraints \(12\)-\(15\)"):
        pm.simulate(stance, "passive", duration=0.01, initial_state=bad, progress=False)
    lo, _ = ref.free_range(geom)
    with pytest.raises(pm.PostureError, match=r"outside the admissible range \(18\)"):
        pm.simulate(stance, "passive", duration=0.01, progress=False,
                    initial_state=np.r_[0, 0, lo - 0.1, 0, 0, 0, np.zeros(6)])
    spin = good.copy()
    spin[7] += 0.5  # alpha_r rate without alpha_l
    with pytest.raises(pm.PostureError, match="not tangent"):
        pm.simulate(stance, "passive", duration=0.01, initial_state=spin, progress=False)
