"""Controller registry: built-ins, entry-point plugins, the batched protocol."""

from __future__ import annotations

import sys
import textwrap
from importlib import metadata

import numpy as np
import pytest

import posture_mj as pm
from posture_mj import controllers


def test_builtins_are_registered():
    names = controllers.available()
    assert {"state_feedback", "passive"} <= set(names)


def test_unknown_controller_lists_the_available_ones(dip):
    with pytest.raises(pm.PostureError, match="available: .*state_feedback"):
        controllers.make("nope", dip)
    with pytest.raises(pm.PostureError, match="bad parameters"):
        controllers.make("state_feedback", dip, gainz=1)


def test_entry_point_plugin_is_discovered(tmp_path, monkeypatch, dip):
    pkg = tmp_path / "my_plugin.py"
    pkg.write_text(textwrap.dedent("""
        import numpy as np
        from posture_mj.controllers import Controller

        class Stiff(Controller):
            '''Ankle-only stiffness (test plugin).'''
            name = "stiff"
            def __init__(self, model, k=1000.0):
                super().__init__(model)
                self.k = k
            def __call__(self, t, state):
                u = np.zeros((state.qpos.shape[0], self.n_controls))
                u[:, 0] = -self.k * state.qpos[:, 1]
                return u
    """))
    monkeypatch.syspath_prepend(str(tmp_path))
    ep = metadata.EntryPoint(name="stiff", value="my_plugin:Stiff",
                             group=controllers.ENTRY_POINT_GROUP)
    real = metadata.entry_points

    def fake(**kw):
        if kw.get("group") == controllers.ENTRY_POINT_GROUP:
            return metadata.EntryPoints([ep])
        return real(**kw)

    monkeypatch.setattr(controllers.metadata, "entry_points", fake)
    monkeypatch.setattr(controllers, "_loaded", False)
    monkeypatch.setattr(controllers, "_REGISTRY", dict(controllers._REGISTRY))
    assert "stiff" in controllers.available()
    c = controllers.make("stiff", dip, k=500.0)
    assert c.k == 500.0
    traj = pm.simulate(dip, c, duration=0.1, initial_state=[0.01, 0, 0.01, 0], progress=False)
    # the plugin's ankle torque is what the trajectory records
    np.testing.assert_allclose(traj.ctrl[0, :, 1], -500.0 * traj.qpos[0, :, 1])
    sys.modules.pop("my_plugin", None)


def test_state_feedback_is_minus_k_x_in_paper_coordinates(dip):
    k = np.arange(1.0, 9.0).reshape(2, 4)
    c = controllers.make("state_feedback", dip, gains=k, noise_std=0.0)
    rng = np.random.default_rng(2)
    x = rng.normal(size=(5, 4))
    q, qd = dip.coordinates.joint_state(x)
    qpos = np.zeros((5, 3))
    qvel = np.zeros((5, 3))
    qpos[:, 1:], qvel[:, 1:] = q, qd
    u = c(0.0, controllers.SimState(0.0, qpos, qvel, None, np.arange(5)))
    np.testing.assert_allclose(dip.coordinates.paper_forces(u), -(x @ k.T), rtol=1e-12)
    assert c.noise_matrix(1e-4) is None
    noisy = controllers.make("state_feedback", dip, noise_std=[0.5, 0.25])
    b = noisy.noise_matrix(1e-4)
    # ctrl noise = P^T diag(sigma) xi / sqrt(dt): T noise has std sigma / sqrt(dt)
    np.testing.assert_allclose(dip.coordinates.paper_forces(b.T).T, np.diag([50.0, 25.0]))


def test_state_feedback_setpoint(dip):
    ref = np.array([0.05, 0.0, 0.08, 0.0])
    traj = pm.simulate(dip, "state_feedback", duration=5.0, progress=False,
                       controller_params={"noise_std": 0.0, "setpoint": ref.tolist()})
    # with gravity the equilibrium is offset from the setpoint, but it leans the same way
    final = traj.state[0, -1]
    assert final[0] > 0.01 and final[2] > 0.01
    assert abs(final[1]) < 1e-3 and abs(final[3]) < 1e-3
