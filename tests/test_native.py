"""The native feedback plugin (posture_mj.native): build, load, and the law inside MuJoCo.

MjModel level: the plugin's closed loop equals a plain Python closed loop of the same
controller with the same additive inputs (noise, base accelerations) to <= 1e-9 rad over 5 s,
through ``mujoco.rollout``, ``Batch.rollout`` (1 and 2 threads) and replicated models.
Engine level: ``tests/test_native_engine.py``.
"""

from __future__ import annotations

import ctypes
import os
import subprocess
import sys
import textwrap

import mujoco
import mujoco.batch
import mujoco.rollout
import numpy as np
import pytest

import posture_mj as pm
from posture_mj.controllers import SimState, make
from posture_mj.native import add_plugin, build, noise_offset
from posture_mj.perturbations import WalkingBase, WhiteNoise
from posture_mj.rollout import streams
from posture_mj.rollout.inputs import ControlInputs
from posture_mj.rollout.linalg import apply_matrix
from posture_mj.rollout.packing import replicated_model
from posture_mj.rollout.request import make_request

TOL = 1e-9  # rad (the bound; the plugin is in fact bit-identical here)
CTRL = int(mujoco.mjtState.mjSTATE_CTRL)
FULL = int(mujoco.mjtState.mjSTATE_FULLPHYSICS)


@pytest.fixture(scope="module", autouse=True)
def plugin():
    ok, why = build.ensure()
    if not ok:
        pytest.skip(why)


def _case(model_name, controller, perturbation, duration, seed=3, n_paths=1):
    """The request's initial rows, the controller, and the engine's additive inputs
    ``(steps, n_paths, nu)`` (noise + base accelerations, as a lane draws them)."""
    req = make_request(model_name, controller, duration=duration, perturbation=perturbation,
                       seed=seed, n_paths=n_paths, n_threads=1, progress=False)
    steps = req.n_steps
    inputs = ControlInputs(req.model, req.controller, req.dt, perturbation, seed,
                           req.path_ids, steps, n_paths, 1)
    inputs.draw(0, steps, None)
    return req, inputs.add.copy()


def _python_closed_loop(req, add, path=0):
    """qpos after every step of a plain mj_step loop calling the Python controller."""
    model, ctrl = req.model, req.controller
    mm = model.mjmodel.__copy__()
    mm.opt.timestep = req.dt
    d = mujoco.MjData(mm)
    d.qpos[:] = req.qpos0[path]
    d.qvel[:] = req.qvel0[path]
    ctrl.reset(1)
    cols = model.joint_actuators
    out = np.empty((len(add), mm.nq))
    for k in range(len(add)):
        state = SimState(t=k * req.dt, qpos=d.qpos[None], qvel=d.qvel[None], batch=None,
                         paths=np.array([path]))
        u = ctrl(state.t, state)
        d.ctrl[:] = add[k, path]
        d.ctrl[cols] = add[k, path, cols] + u[0]
        mujoco.mj_step(mm, d)
        out[k] = d.qpos
    return out


def _native_model(req, replicas=1):
    law = req.controller.native_spec(req.dt)
    if replicas == 1:
        spec = req.model.spec()
        add_plugin(spec, law, config_params=True)  # self-contained: the law in the config
        m = spec.compile()
    else:  # replicas: the engine's layout, parameters written into each instance's state
        m = replicated_model(req.model, replicas, plugin=law).__copy__()
    m.opt.timestep = req.dt
    return m, law


def test_attached_copies_drive_their_own_joints():
    """``attach`` copies an instance's config verbatim: a model with the plugin attached twice
    has two instances, each driving the joints of its own copy."""
    model = pm.load_model("dip_platform")
    law = make("state_feedback", model).native_spec(model.default_dt)
    parent = mujoco.MjSpec()
    for prefix in ("a/", "b/"):
        child = model.spec()
        add_plugin(child, law, config_params=True)
        for body in list(child.worldbody.bodies):
            parent.worldbody.add_frame().attach_body(child.body(body.name), prefix, "")
    m = parent.compile()
    assert m.nplugin == 2
    d = mujoco.MjData(m)
    d.qpos[model.mjmodel.nq + model.coordinates.qpos_ids[0]] = 0.01
    mujoco.mj_forward(m, d)
    f = d.actuator_force.reshape(2, -1)
    assert not f[0].any() and f[1, list(law.actuators)].all()


def _write_params(m, d, law, replicas):
    size = len(d.plugin_state) // replicas
    for r in range(replicas):
        d.plugin_state[r * size + law.n] = 1
        d.plugin_state[r * size + law.n + 1:(r + 1) * size] = law.params


def _state(m, req, replicas=1, path=0):
    d = mujoco.MjData(m)
    nq, nv = req.model.mjmodel.nq, req.model.mjmodel.nv
    for r in range(replicas):
        d.qpos[r * nq:(r + 1) * nq] = req.qpos0[path]
        d.qvel[r * nv:(r + 1) * nv] = req.qvel0[path]
    return d


CASES = {
    "dip_state_feedback": ("dip_platform", "state_feedback", WhiteNoise(0.4)),
    "torso_onoff_walking": ("torso", "onoff_pd", WalkingBase(track_positions=True)),
}


@pytest.fixture(scope="module", params=sorted(CASES))
def case(request):
    name, ctrl, pert = CASES[request.param]
    req, add = _case(name, ctrl, pert, duration=5.0)
    return req, add, _python_closed_loop(req, add)


def test_mujoco_rollout_equals_python_closed_loop(case):
    req, add, ref = case
    m, law = _native_model(req)
    d = _state(m, req)
    s0 = np.empty(mujoco.mj_stateSize(m, FULL))
    mujoco.mj_getState(m, d, s0, FULL)  # includes the plugin state (law from the config)
    state, _ = mujoco.rollout.rollout(m, d, s0[None], add[:, 0][None], control_spec=CTRL)
    qpos = state[0, :, 1:1 + m.nq]
    err = np.abs(qpos - ref).max()
    assert err <= TOL, err
    assert np.array_equal(qpos, ref)  # in fact the same bits


@pytest.mark.parametrize("nthread", [1, 2])
def test_batch_rollout_and_replicas_equal_python_closed_loop(case, nthread):
    req, add, ref = case
    replicas = 3
    m, law = _native_model(req, replicas)
    nu, nq = req.model.mjmodel.nu, req.model.mjmodel.nq
    batch = mujoco.batch.Batch(m, nsim=2, nthread=nthread)
    batch.reset()
    q = batch.bind("qpos").reshape(2, replicas, nq)
    v = batch.bind("qvel").reshape(2, replicas, -1)
    q[...] = req.qpos0[0]
    v[...] = req.qvel0[0]
    ps = batch.bind("plugin_state").reshape(2, replicas, -1)
    ps[..., law.n] = 1
    ps[..., law.n + 1:] = law.params
    control = np.tile(add[:, 0], (1, replicas))[None].repeat(2, axis=0)
    rec = batch.rollout(len(add), control=control, record=("qpos",), control_spec=CTRL)
    qpos = rec["qpos"].reshape(2, len(add), replicas, nq)
    err = np.abs(qpos - ref[None, :, None]).max()
    assert err <= TOL, err
    assert nu * replicas == m.nu


def test_delay_line_in_a_self_contained_model():
    """A model whose config carries the delay (``slots``, ``delay``): ``mujoco.rollout``
    equals the Python closed loop of ``Delayed`` bit for bit, and extra forwards at an update
    step queue nothing (the outputs are unchanged)."""
    from posture_mj.controllers import Delayed

    model = pm.load_model("dip_platform")
    delayed = Delayed(make("state_feedback", model), 0.02)
    req, add = _case("dip_platform", delayed, WhiteNoise(0.4), duration=1.0)
    ref = _python_closed_loop(req, add)
    law = req.controller.native_spec(req.dt).for_control_period(req.dt)
    assert law.delay == 0.02 and law.slots == int(0.02 // req.dt) + 3
    spec = req.model.spec()
    add_plugin(spec, law, config_params=True)
    m = spec.compile()
    m.opt.timestep = req.dt
    d = _state(m, req)
    s0 = np.empty(mujoco.mj_stateSize(m, FULL))
    mujoco.mj_getState(m, d, s0, FULL)
    state, _ = mujoco.rollout.rollout(m, d, s0[None], add[:, 0][None], control_spec=CTRL)
    assert np.array_equal(state[0, :, 1:1 + m.nq], ref)
    undelayed = _python_closed_loop(_case("dip_platform", "state_feedback", WhiteNoise(0.4),
                                          duration=1.0)[0], add)
    assert np.abs(undelayed - ref).max() > 1e-6  # the delay matters
    d = _state(m, req)
    for k in range(50):  # three forwards per step: the same motion
        d.ctrl[:] = add[k, 0]
        for _ in range(3):
            mujoco.mj_forward(m, d)
        mujoco.mj_step(m, d)
        assert np.array_equal(d.qpos, ref[k])


def test_hold_recomputes_every_hold_steps():
    """hold = 10: the feedback is the one of the state at the last multiple of 10 steps."""
    req, add = _case("dip_platform", "state_feedback", WhiteNoise(0.4), duration=0.01)
    m, law = _native_model(req)
    d = _state(m, req)
    d.plugin_state[law.n] = 10
    ctrl = req.controller
    held = None
    for k in range(len(add)):
        if k % 10 == 0:
            state = SimState(t=0.0, qpos=d.qpos[None].copy(), qvel=d.qvel[None].copy(),
                             batch=None, paths=np.array([0]))
            held = ctrl(0.0, state)[0]
        d.ctrl[:] = add[k, 0]
        mujoco.mj_forward(m, d)
        assert np.array_equal(d.plugin_state[:law.n], held)
        cols = np.asarray(law.actuators)
        assert np.array_equal(d.actuator_force[cols], add[k, 0, cols] + held)
        mujoco.mj_step(m, d)


def test_onoff_switches_on_theta_theta_dot():
    """The on-off term is on exactly when theta theta' >= 0 (eq 15), as in onoff_pd."""
    model = pm.load_model("torso")
    ctrl = make("onoff_pd", model)
    law = ctrl.native_spec(model.default_dt)
    spec = model.spec()
    add_plugin(spec, law, config_params=True)
    m = spec.compile()
    d = mujoco.MjData(m)
    cols = np.asarray(law.actuators)
    for th, thd in [(0.1, 0.2), (0.1, -0.2), (-0.1, -0.2), (0.0, 0.3), (-0.1, 0.0)]:
        mujoco.mj_resetData(m, d)
        d.qpos[model.coordinates.qpos_ids[:2]] = [th, -th]
        d.qvel[model.coordinates.dof_ids[:2]] = [thd, thd]
        mujoco.mj_forward(m, d)
        state = SimState(t=0.0, qpos=d.qpos[None], qvel=d.qvel[None], batch=None,
                         paths=np.array([0]))
        assert np.array_equal(d.actuator_force[cols], ctrl(0.0, state)[0])


def test_plugin_takes_joints_from_transmissions():
    """One instance, a group per replica: each group drives its own replica's joints, taken
    from the transmissions (a state set in replica 2 only moves replica 2's forces)."""
    model = pm.load_model("dip_platform")
    law = make("state_feedback", model).native_spec(model.default_dt)
    m = replicated_model(model, 3, plugin=law)
    d = mujoco.MjData(m)
    _write_params(m, d, law, 3)
    d.qpos[2 * model.mjmodel.nq + model.coordinates.qpos_ids[0]] = 0.01
    mujoco.mj_forward(m, d)
    f = d.actuator_force.reshape(3, -1)
    assert not f[:2].any() and f[2, list(law.actuators)].all()


# -- build, cache, load ---------------------------------------------------------------------

def _python(code, env):
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], env=env,
                          capture_output=True, text=True, timeout=300)


def test_build_cache_notice_and_concurrent_builders(tmp_path):
    """A fresh cache: two processes build at once (lock + atomic rename), one notice line
    in all, both load it; the library is keyed by mujoco version and source hash."""
    env = {**os.environ, "POSTURE_MJ_NATIVE_CACHE": str(tmp_path / "cache")}
    code = """
        from posture_mj.native import build
        ok, why = build.ensure()
        print(ok, build.loaded())
    """
    procs = [subprocess.Popen([sys.executable, "-c", textwrap.dedent(code)], env=env,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for _ in range(2)]
    outs = [p.communicate(timeout=300) for p in procs]
    for out, err in outs:
        assert out.startswith("True "), err
    notices = [line for _, err in outs for line in err.splitlines() if "building" in line]
    assert len(notices) == 1, notices
    key = f"{mujoco.__version__}-"
    (folder,) = (tmp_path / "cache").iterdir()
    assert folder.name.startswith(key)
    assert sorted(p.name for p in folder.iterdir()) == ["build.lock", build.LIBRARY]
    again = _python(code, env)  # cached: no notice
    assert again.stdout.startswith("True ") and "building" not in again.stderr


def test_no_compiler_falls_back_to_python(tmp_path):
    """No compiler: a clear reason, the Python path for native=None, an error for True."""
    env = {**os.environ, "POSTURE_MJ_NATIVE_CACHE": str(tmp_path / "empty"),
           "PATH": str(tmp_path), "CC": "", "POSTURE_MJ_CC": ""}
    code = """
        import posture_mj as pm
        from posture_mj.errors import PostureError
        tr = pm.simulate("dip_platform", duration=0.02, progress=False)
        print(tr.metadata["native"], "|", tr.metadata["native_reason"])
        try:
            pm.simulate("dip_platform", duration=0.02, progress=False, native=True)
        except PostureError as exc:
            print("error:", exc)
    """
    proc = _python(code, env)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert lines[0].startswith("False | native feedback plugin unavailable: no C compiler")
    assert lines[1].startswith("error: native=True, but native feedback plugin unavailable")


def test_version_mismatch_is_refused(monkeypatch):
    monkeypatch.setattr(build, "header_version", lambda: 1)
    with pytest.raises(pm.PostureError, match="does not match its headers"):
        build._build()


def test_second_load_is_guarded():
    """Loading again in the same process is a no-op (a second registration of another copy
    would be a MuJoCo FatalError)."""
    first = build.loaded()
    assert build.ensure() == (True, "")
    assert build.loaded() == first


def test_environment_switch_disables_the_native_path(tmp_path):
    env = {**os.environ, "POSTURE_MJ_NATIVE": "0"}
    code = """
        import posture_mj as pm
        tr = pm.simulate("dip_platform", duration=0.02, progress=False)
        print(tr.metadata["native"], "|", tr.metadata["native_reason"])
    """
    proc = _python(code, env)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == ("False | native feedback plugin unavailable: disabled by "
                                   "POSTURE_MJ_NATIVE=0")


def _noise_model(mode, noise=2):
    """DIP with ``state_feedback`` in the config, ``mode`` and ``noise`` variates per step."""
    model = pm.load_model("dip_platform")
    ctrl = make("state_feedback", model)
    law = ctrl.native_spec(model.default_dt).in_layout(mode, noise)
    spec = model.spec()
    add_plugin(spec, law, config_params=True)
    m = spec.compile()
    if mode == "applied":
        m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_ACTUATION)
    return model, ctrl, law, m


def _seed_noise(d, law, b, words):
    at = noise_offset(law.law, law.n, law.slots)
    d.plugin_state[at] = -1.0
    d.plugin_state[at + 1:at + 5] = words.view(np.float64)
    d.plugin_state[at + 5:at + 5 + b.size] = b.ravel()
    return at + 5 + b.size  # where f lies


def test_in_step_noise_is_numpys_variates_once_per_step():
    """The plugin's noise ``f = B xi`` is ``apply_matrix`` of the variates that numpy's
    ``Generator(SFC64).standard_normal`` gives for the same state, bit for bit, one draw per
    step number (three forwards per step change nothing); the force is ``ctrl + (u + f)``."""
    model, ctrl, law, m = _noise_model("actuator")
    b = ctrl.noise_matrix(model.default_dt)
    assert b.shape == (2, 2) and b[1, 0] == 0.0  # a skipped zero coefficient
    words = streams.PathStreams(5, [7], streams.CONTROLLER).words()[0]
    xi = streams.path_generator(5, 7, streams.CONTROLLER).standard_normal((300, 2))
    ref = apply_matrix(xi, b)
    d = mujoco.MjData(m)
    f_at = _seed_noise(d, law, b, words)
    cols = np.asarray(law.actuators)
    for k in range(300):
        d.ctrl[:] = 0.0
        for _ in range(3):
            mujoco.mj_forward(m, d)
        f = d.plugin_state[f_at:f_at + law.n]
        assert np.array_equal(f, ref[k]), k
        assert np.array_equal(d.actuator_force[cols], d.plugin_state[:law.n] + f)
        mujoco.mj_step(m, d)
    assert np.abs(d.qpos).max() > 1e-4  # the noise moved the pendulum


def test_inline_ziggurat_is_numpys_over_a_long_stream():
    """The plugin draws numpy's ziggurat fast path inline (its tables read back from numpy's
    function at load) and numpy's own function for the rest: 20000 steps (40000 variates, of
    which numpy's slow path takes about 0.7%) give numpy's bits; the fast path is on."""
    lib = ctypes.CDLL(str(build.library_path()))
    assert lib.posture_mj_feedback_fast_normal() == 1
    model, ctrl, law, m = _noise_model("actuator")
    b = np.array([[1.0, 0.0], [0.5, 2.0]])
    words = streams.PathStreams(11, [3], streams.CONTROLLER).words()[0]
    n = 20000
    ref = apply_matrix(streams.path_generator(11, 3, streams.CONTROLLER).standard_normal(
        (n, 2)), b)
    d = mujoco.MjData(m)
    f_at = _seed_noise(d, law, b, words)
    f = np.empty((n, law.n))
    for k in range(n):
        d.time = k * m.opt.timestep  # the step number the plugin draws for, without stepping
        mujoco.mj_forward(m, d)
        f[k] = d.plugin_state[f_at:f_at + law.n]
    assert np.array_equal(f, ref)


def test_applied_mode_equals_actuator_mode():
    """Applied mode (``qfrc_applied`` in the position-sensor stage, actuation off, the base
    force given as ``gear ctrl`` in ``qfrc_applied``) steps the same bits as actuator mode,
    with in-step noise, through ``mujoco.rollout``."""
    from posture_mj.rollout.packing import direct_joint_forces

    req, add = _case("dip_platform", "state_feedback", WhiteNoise(0.4), duration=1.0)
    runs = []
    for mode in ("actuator", "applied"):
        model, ctrl, law, m = _noise_model(mode)
        m.opt.timestep = req.dt
        d = _state(m, req)
        _seed_noise(d, law, ctrl.noise_matrix(req.dt),
                    streams.PathStreams(3, [0], streams.CONTROLLER).words()[0])
        s0 = np.empty(mujoco.mj_stateSize(m, FULL))
        mujoco.mj_getState(m, d, s0, FULL)
        base = np.zeros_like(add[:, 0])  # the base acceleration only (noise: in the step)
        base[:, model.base.actuator_ids] = add[:, 0, model.base.actuator_ids]
        if mode == "actuator":
            control, spec = base, CTRL
        else:
            dofs, gear = direct_joint_forces(model.mjmodel)
            qfrc = np.zeros((len(add), m.nv))
            qfrc[:, dofs] = gear * base
            control = np.concatenate([np.zeros_like(base), qfrc], axis=1)
            spec = CTRL | int(mujoco.mjtState.mjSTATE_QFRC_APPLIED)
        state, _ = mujoco.rollout.rollout(m, d, s0[None], control[None], control_spec=spec)
        runs.append(state[0, :, 1:1 + m.nq])
    assert np.abs(runs[0]).max() > 1e-3
    assert np.array_equal(runs[0], runs[1])


def test_in_step_platform_is_white_noise_with_its_bits_once_per_step():
    """The plugin's platform block: the base acceleration is ``WhiteNoise.acceleration`` of
    the path's platform stream, bit for bit, one draw per step number (three forwards per
    step change nothing), and the base force is ``gear * (acc * PrescribedBase.scale)``
    (the Python path's ``qfrc_applied``); a parked group (``s2`` zero) keeps drawing and
    applies no force; a config outside the allowed values is refused by name."""
    from posture_mj.native import platform_offset

    model = pm.load_model("dip_platform")
    ctrl = make("state_feedback", model)
    law = ctrl.native_spec(model.default_dt).in_layout("applied", 0, 1)
    spec = model.spec()
    add_plugin(spec, law, config_params=True)
    m = spec.compile()
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_ACTUATION)
    base, dt, noise = model.base, m.opt.timestep, WhiteNoise(0.4)
    paths = streams.PathStreams(5, [7], streams.PLATFORM)
    words = paths.words()[0]
    acc = noise.acceleration(np.arange(300) * dt, dt, base.names, paths, [7])[:, 0]
    d = mujoco.MjData(m)
    at = platform_offset(law.law, law.n, law.slots, law.noise)
    d.plugin_state[at] = -1.0
    d.plugin_state[at + 1:at + 5] = words.view(np.float64)
    a0 = int(base.actuator_ids[0])
    d.plugin_state[at + 5:at + 8] = [a0 - law.actuators[0], 0.4 / np.sqrt(dt), base.scale[0]]
    dof, gear = int(base.dof_ids[0]), m.actuator_gear[a0, 0]
    for k in range(300):
        for _ in range(3):
            mujoco.mj_forward(m, d)
        assert np.array_equal(d.plugin_state[at + 8:at + 9], acc[k]), k
        assert d.qfrc_applied[dof] == gear * (acc[k, 0] * base.scale[0])
        mujoco.mj_step(m, d)
    assert abs(d.qpos[base.qpos_ids[0]]) > 1e-4  # the platform moved
    d.plugin_state[at + 7] = 0.0  # parked
    before = d.plugin_state[at + 8]
    mujoco.mj_forward(m, d)
    assert d.plugin_state[at + 8] != before and d.qfrc_applied[dof] == 0.0
    for bad, why in ((dict(platform="40"), "config 'platform'"),
                     (dict(mode="actuator"), "needs mode 'applied'")):
        spec = model.spec()
        add_plugin(spec, law, config_params=True)
        spec.plugins[0].config = {**spec.plugins[0].config, **bad}
        if "mode" in bad:
            del spec.plugins[0].config["mode"]
        with pytest.raises(Exception, match=why):
            mujoco.MjData(spec.compile())


def test_a_numpy_without_its_random_library_builds_a_plugin_without_noise(tmp_path,
                                                                          monkeypatch):
    """Without ``libnpyrandom.a`` the source still compiles (no in-step noise; the engine
    then draws the noise itself)."""
    cc = build.compiler()
    if cc is None:
        pytest.skip("no C compiler")
    monkeypatch.setattr(build, "npyrandom", lambda: None)
    assert build.build_key(cc) == build.build_key(cc, noise=False)
    target = tmp_path / "plain.so"
    build._compile(cc, target)
    assert target.stat().st_size > 0


def test_applied_mode_counts_ctrl_once_with_actuation_on_and_warns_without_sensors():
    """Applied mode in a hand-written model: with MuJoCo's actuation left on the plugin's
    actuators get zero force (``ctrl`` acts once, through ``qfrc_applied``), so the motion is
    that of actuation off; with the sensor stage disabled ``init`` says there is no
    feedback."""
    runs = []
    for actuation in (True, False):
        model, ctrl, law, m = _noise_model("applied", noise=0)
        if actuation:
            m.opt.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_ACTUATION)
        d = mujoco.MjData(m)
        d.qpos[model.coordinates.qpos_ids[0]] = 0.02
        cols = np.asarray(law.actuators)
        for _ in range(200):
            d.ctrl[cols] = 0.5
            mujoco.mj_step(m, d)
        assert not d.actuator_force[cols].any()
        runs.append(d.qpos.copy())
    assert np.abs(runs[0]).max() > 1e-3 and np.array_equal(runs[0], runs[1])
    model, ctrl, law, m = _noise_model("applied", noise=0)
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
    said, before = [], mujoco.get_mju_user_warning()  # None, or dm_control's handler
    mujoco.set_mju_user_warning(said.append)
    try:
        mujoco.MjData(m)
    finally:
        mujoco.set_mju_user_warning(before)
    assert any("applied mode computes in the sensor stage" in w for w in said), said


def test_a_failed_noise_build_falls_back_to_a_plugin_without_noise(tmp_path):
    """If the link with numpy's ziggurat fails, the plugin is built without the in-step noise
    (one notice), the engine draws the noise itself with the same bits, and the next process
    reuses that build without trying again."""
    env = {**os.environ, "POSTURE_MJ_NATIVE_CACHE": str(tmp_path / "cache")}
    code = """
        from pathlib import Path
        import numpy as np
        import posture_mj as pm
        from posture_mj.native import build
        from posture_mj.perturbations import WhiteNoise
        real = build.npyrandom()
        build.npyrandom = lambda: (real[0], Path("/nonexistent/libnpyrandom.a"))
        print(build.ensure()[0], build.noise_built())
        kw = dict(duration=0.1, n_paths=2, perturbation=WhiteNoise(0.4), progress=False)
        a = pm.simulate("dip_platform", "state_feedback", native=True, **kw)
        b = pm.simulate("dip_platform", "state_feedback", native=False, **kw)
        print(np.array_equal(a.qpos, b.qpos) and np.array_equal(a.ctrl, b.ctrl))
    """
    first = _python(code, env)
    assert first.stdout.split() == ["True", "False", "True"], first.stderr
    assert "building the plugin without the in-step noise" in first.stderr
    again = _python(code, env)
    assert again.stdout.split() == ["True", "False", "True"], again.stderr
    assert "building" not in again.stderr
