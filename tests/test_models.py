"""Every registered model: loads, is named throughout, has a home keyframe and two cameras, and
steps under its paper controller without a single MuJoCo warning (Menagerie-style check)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

import posture_mj as pm

MODELS = pm.available_models()


def _unnamed(m: mujoco.MjModel) -> list[str]:
    out = []
    for kind, count in ((mujoco.mjtObj.mjOBJ_BODY, m.nbody), (mujoco.mjtObj.mjOBJ_JOINT, m.njnt),
                        (mujoco.mjtObj.mjOBJ_GEOM, m.ngeom), (mujoco.mjtObj.mjOBJ_ACTUATOR, m.nu),
                        (mujoco.mjtObj.mjOBJ_SITE, m.nsite), (mujoco.mjtObj.mjOBJ_CAMERA, m.ncam),
                        (mujoco.mjtObj.mjOBJ_EQUALITY, m.neq)):
        start = 1 if kind == mujoco.mjtObj.mjOBJ_BODY else 0  # the world body
        out += [f"{kind.name} {i}" for i in range(start, count)
                if not mujoco.mj_id2name(m, kind, i)]
    return out


@pytest.mark.parametrize("name", MODELS)
def test_model_card_conventions(name):
    model = pm.load_model(name)
    m = model.mjmodel
    assert not _unnamed(m)
    assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "home") >= 0
    cams = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_CAMERA, i) for i in range(m.ncam)}
    assert {"side", "front"} <= cams
    assert model.definition.path.is_file()


@pytest.mark.parametrize("name", MODELS)
def test_model_steps_without_warnings(name):
    model = pm.load_model(name)
    m = model.mjmodel
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "home"))
    ctrl = pm.controllers.make(model.default_controller, model)
    ctrl.reset(1)
    rng = np.random.default_rng(0)
    for step in range(2000):
        qpos, qvel = d.qpos[None].copy(), d.qvel[None].copy()
        state = pm.controllers.SimState(t=d.time, qpos=qpos, qvel=qvel, batch=None,
                                        paths=np.arange(1))
        d.ctrl[model.joint_actuators] = ctrl(d.time, state)[0]
        if model.base.n:
            d.ctrl[model.base.actuator_ids] = model.base.controls(
                0.5 * np.sin(0.01 * step) + rng.normal(0, 1, model.base.n))
        mujoco.mj_step(m, d)
    warnings = {mujoco.mjtWarning(i).name: d.warning[i].number for i in range(len(d.warning))
                if d.warning[i].number}
    assert not warnings, warnings
    assert np.isfinite(d.qpos).all()
