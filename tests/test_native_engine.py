"""``simulate(..., native=...)``: the native path in the engine (posture_mj.rollout.nativepath).

The native path gives the same bits as the Python path (every stepping mode of the reference
cases, per-row gains, per-path on-off parameters, control-rate holds, falls and user stops),
is bit-reproducible across batch sizes, threads, replicas and lanes, and falls back to Python
(with the reason in the metadata) where it cannot run.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from reference_cases import FIELDS, cases

import posture_mj as pm
from posture_mj.controllers import Delayed, make
from posture_mj.native import build
from posture_mj.perturbations import Sinusoid, WalkingBase, WhiteNoise
from posture_mj_controllers.state_feedback import DIP_GAINS_C1, StateFeedback

pytestmark = pytest.mark.filterwarnings("ignore::posture_mj.errors.PostureWarning")


@pytest.fixture(scope="module", autouse=True)
def plugin():
    ok, why = build.ensure()
    if not ok:
        pytest.skip(why)


def _run(native, **kw):
    kw = dict(kw)
    model = kw.pop("model")
    controller = kw.pop("controller", None)
    return pm.simulate(model, controller, progress=False, native=native, **kw)


def _same(a, b, fields=FIELDS):
    for f in fields:
        assert np.array_equal(getattr(a, f), getattr(b, f), equal_nan=True), f
    assert a.end_reason == b.end_reason


NATIVE_CASES = sorted(n for n in cases() if n != "stance3d_platform")  # manifold_pd: Python


@pytest.mark.parametrize("name", NATIVE_CASES)
def test_native_equals_python_bit_for_bit(name):
    kw = cases()[name]
    py, nat = _run(False, **kw), _run(True, **kw)
    assert nat.metadata["native"] is True and py.metadata["native"] is False
    assert py.metadata["native_reason"] == "native=False"
    _same(py, nat)


def test_native_five_seconds_within_the_issue_bound():
    """DIP state_feedback and torso onoff_pd on the walking base: <= 1e-9 rad over 5 s."""
    for kw in (dict(model="dip_platform", controller="state_feedback", duration=5.0,
                    perturbation=WhiteNoise(0.4), n_paths=2, seed=11),
               dict(model="torso", controller="onoff_pd", duration=5.0, n_paths=2, seed=4,
                    perturbation=WalkingBase(track_positions=True))):
        py, nat = _run(False, **kw), _run(True, **kw)
        assert np.abs(py.state - nat.state).max() <= 1e-9
        _same(py, nat)


def test_rows_and_per_path_parameters():
    """state_feedback_rows (gains by batch row) and onoff_pd with per-path gains."""
    gains = np.stack([DIP_GAINS_C1, DIP_GAINS_C1 * 1.1, DIP_GAINS_C1 * 0.95])
    kw = dict(model="dip_platform", controller="state_feedback_rows", duration=1.0,
              controller_params={"gains": gains}, paths=[2, 2, 2], n_paths=3,
              perturbation=WhiteNoise(0.4), seed=5, control_rate=200.0)
    _same(_run(False, **kw), _run(True, **kw))
    kw = dict(model="torso", controller="onoff_pd", duration=1.0, n_paths=3, seed=2,
              controller_params={"omega1": [6.0, 6.3, 5.5], "k": [2.0, 0.0, 1.0]},
              perturbation=WalkingBase(track_positions=True))
    nat = _run(True, **kw)
    assert nat.metadata["native"]
    _same(_run(False, **kw), nat)


@pytest.mark.parametrize("model,inner,delay,rate", [
    ("dip_platform", "state_feedback", 0.05, None),     # 500 updates of delay, physics rate
    ("dip_platform", "state_feedback", 0.0123, 200.0),  # not a multiple of the period
    ("dip_platform", "state_feedback", 0.3, 50.0),      # paths fall: parked delay lines
    ("torso", "onoff_pd", 0.1, 100.0)])
def test_delayed_runs_natively_with_the_python_bits(model, inner, delay, rate):
    """``Delayed`` keeps its queue in the plugin state: the Python path's bits, and the
    delay changes the motion."""
    m = pm.load_model(model)
    pert = WhiteNoise(0.4) if model == "dip_platform" else WalkingBase(track_positions=True)
    kw = dict(model=m, duration=1.5, seed=3, control_rate=rate, perturbation=pert, n_paths=3)
    py = _run(False, controller=Delayed(make(inner, m), delay), **kw)
    nat = _run(None, controller=Delayed(make(inner, m), delay), **kw)
    assert nat.metadata["native"] is True, nat.metadata["native_reason"]
    _same(py, nat)
    undelayed = _run(True, controller=make(inner, m), **kw)
    assert not np.array_equal(undelayed.qpos, nat.qpos, equal_nan=True)
    if delay == 0.3:
        assert any(r.startswith("fell") for r in nat.end_reason)


@pytest.mark.parametrize("layout", [dict(replicas=1, n_threads=1),
                                    dict(replicas=3, n_threads=2),
                                    dict(replicas=6, n_threads=1),
                                    dict(lanes=2, n_threads=2, replicas=2)])
def test_native_bits_do_not_depend_on_layout(layout):
    base = dict(model="dip_platform", controller="state_feedback", duration=0.5,
                perturbation=WhiteNoise(0.4), seed=9, control_rate=500.0)
    ref = _run(True, n_paths=6, replicas=1, n_threads=1, **base)
    got = _run(True, n_paths=6, **layout, **base)
    _same(ref, got)
    alone = _run(True, paths=[4], n_paths=1, **base)  # one path, one MjData
    for f in ("qpos", "qvel", "ctrl"):
        assert np.array_equal(getattr(alone, f)[0], getattr(ref, f)[4]), f


def test_delayed_bits_do_not_depend_on_layout_and_survive_a_redo(rollout):
    """The delay line is per replica and part of the snapshot: the same bits in every layout,
    and a diverging neighbour (its segment redone step by step) changes no other row."""
    dip = pm.load_model("dip_platform")
    base = dict(model=dip, duration=0.5, perturbation=WhiteNoise(0.4), seed=9,
                control_rate=500.0)

    def delayed():
        return Delayed(make("state_feedback", dip), 0.02)

    ref = _run(True, controller=delayed(), n_paths=6, replicas=1, n_threads=1, **base)
    assert ref.metadata["native"] is True
    for layout in (dict(replicas=3, n_threads=2), dict(replicas=2, n_threads=1),
                   dict(replicas=6, n_threads=1)):  # a controller object runs in one lane
        _same(ref, _run(True, controller=delayed(), n_paths=6, **layout, **base))
    gains = np.stack([DIP_GAINS_C1, -50 * DIP_GAINS_C1, DIP_GAINS_C1])
    rows = Delayed(make("state_feedback_rows", dip, gains=gains), 0.02)
    nat, r = rollout(dip, controller=rows, duration=2.0, paths=[0, 1, 2], n_paths=3,
                     perturbation=WhiteNoise(0.4), seed=5, fall_angle=False, replicas=3,
                     n_threads=1, progress=False, native=True)
    assert r.lanes[0].stepper.redone >= 1 and nat.end_reason[1].startswith("unstable")
    alone = _run(True, model=dip, controller=Delayed(make("state_feedback", dip), 0.02),
                 duration=2.0, paths=[2], n_paths=1, perturbation=WhiteNoise(0.4), seed=5,
                 fall_angle=False)
    assert np.array_equal(alone.qpos[0], nat.qpos[2])


def test_diverging_replica_does_not_disturb_its_neighbours(rollout):
    """A row with destabilising gains diverges inside a Batch.rollout segment; the segment is
    redone step by step from its snapshot (with the plugin state) and the other rows keep
    the bits they have alone."""
    gains = np.stack([DIP_GAINS_C1, -50 * DIP_GAINS_C1, DIP_GAINS_C1])
    kw = dict(model="dip_platform", controller="state_feedback_rows", duration=2.0,
              controller_params={"gains": gains}, paths=[0, 1, 2], n_paths=3,
              perturbation=WhiteNoise(0.4), seed=5, fall_angle=False, replicas=3,
              n_threads=1, progress=False, native=True)
    nat, r = rollout(kw.pop("model"), **kw)
    assert r.lanes[0].stepper.redone >= 1  # the segment was repeated step by step
    assert nat.end_reason[1].startswith("unstable") and nat.end_reason[0] == "completed"
    for row, path in ((0, 0), (2, 2)):
        alone = _run(True, model="dip_platform", controller="state_feedback", duration=2.0,
                     paths=[path], n_paths=1, perturbation=WhiteNoise(0.4), seed=5,
                     fall_angle=False)
        assert np.array_equal(alone.qpos[0], nat.qpos[row])


def test_fallbacks_are_explicit():
    dip = pm.load_model("dip_platform")
    kw = dict(duration=0.05, progress=False)
    delayed = Delayed(make("passive", dip), 0.01)  # a delay of a law without a native path
    tr = pm.simulate(dip, delayed, **kw)
    assert tr.metadata["native"] is False
    assert "'passive' has no native path" in tr.metadata["native_reason"]
    with pytest.raises(pm.PostureError, match="native=True, but controller"):
        pm.simulate(dip, Delayed(make("passive", dip), 0.01), native=True, **kw)
    twice = Delayed(Delayed(make("state_feedback", dip), 0.01), 0.01)
    tr = pm.simulate(dip, twice, **kw)
    assert tr.metadata["native"] is False and "no native form" in tr.metadata["native_reason"]
    tr = pm.simulate(dip, "state_feedback", force_sampling="end", **kw)
    assert tr.metadata["native"] is False and "force_sampling" in tr.metadata["native_reason"]

    class Saturated(StateFeedback):  # a different law with the parent's native_spec
        def __call__(self, t, state):
            return np.clip(super().__call__(t, state), -10, 10)

    tr = pm.simulate(dip, Saturated(dip), **kw)
    assert tr.metadata["native"] is False and "redefines __call__" in \
        tr.metadata["native_reason"]
    tr = pm.simulate(dip, "passive", **kw)
    assert tr.metadata["native"] is False
    tr = pm.simulate(dip, "state_feedback", **kw)
    assert tr.metadata["native"] is True and tr.metadata["native_reason"] == "native"
    with pytest.raises(pm.PostureError, match="native must be None, True or False"):
        pm.simulate(dip, "state_feedback", native="yes", **kw)


def test_cli_controllers_shows_the_native_paths(capsys):
    from posture_mj.cli import main

    assert main(["controllers"]) == 0
    out = capsys.readouterr().out.splitlines()
    for name in ("state_feedback", "state_feedback_rows", "onoff_pd"):
        i = next(k for k, line in enumerate(out) if line.split()[0] == name)
        assert "native path: yes (built)" in out[i + 1]
    i = next(k for k, line in enumerate(out) if line.split()[0] == "passive")
    assert "native path" not in out[i + 1]
    assert out[-1].startswith("native plugin: ")
    assert out[-1].endswith("(built; the controller and white platform noise drawn in the step)")


def test_layout_mirrors_the_python_path():
    """Plain joint motors: applied mode; the controller noise in the step when the law drives
    exactly the joint actuators (else the engine draws it, in actuator mode); other
    actuators: actuator mode."""
    from types import SimpleNamespace

    from posture_mj.rollout.nativepath import in_layout

    dip = pm.load_model("dip_platform")
    ctrl = make("state_feedback", dip)
    law, b = ctrl.native_spec(dip.default_dt), ctrl.noise_matrix(dip.default_dt)
    assert (in_layout(law, dip, b).mode, in_layout(law, dip, b).noise) == ("applied", 2)
    assert (in_layout(law, dip, None).mode, in_layout(law, dip, None).noise) == ("applied", 0)
    subset = type(law)(law.law, law.actuators[:1], law.params)
    assert (in_layout(subset, dip, b).mode, in_layout(subset, dip, b).noise) == ("actuator", 0)
    geared = dip.mjmodel.__copy__()
    geared.actuator_gainprm[0, 0] = 2.0  # not a plain motor: MuJoCo's actuators
    other = SimpleNamespace(mjmodel=geared, joint_actuators=dip.joint_actuators)
    assert (in_layout(law, other, b).mode, in_layout(law, other, b).noise) == ("actuator", 2)
    quiet = dip.mjmodel.__copy__()
    quiet.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_SENSOR)  # no sensor stage
    other = SimpleNamespace(mjmodel=quiet, joint_actuators=dip.joint_actuators)
    assert (in_layout(law, other, b).mode, in_layout(law, other, b).noise) == ("actuator", 2)
    # the platform in the step: exactly WhiteNoise, in applied mode
    assert in_layout(law, dip, b, perturbation=WhiteNoise(0.4)).platform == 1
    assert in_layout(law, dip, None, perturbation=WhiteNoise(0.4)).platform == 1
    assert in_layout(law, dip, b, perturbation=Sinusoid(1.0, 0.5)).platform == 0
    assert in_layout(law, dip, b, perturbation=None).platform == 0

    class Louder(WhiteNoise):  # a subclass may draw otherwise: the engine draws it
        pass

    assert in_layout(law, dip, b, perturbation=Louder(0.4)).platform == 0
    assert in_layout(law, dip, b, applied=False, perturbation=WhiteNoise(0.4)).platform == 0
    # accelerations that could overflow: the engine draws them (and names the first bad step)
    assert in_layout(law, dip, b, perturbation=WhiteNoise(1e300)).platform == 1
    assert in_layout(law, dip, b, perturbation=WhiteNoise(1e306)).platform == 0
    for sigma in (1e306, 1e307):
        errors = []
        for native in (False, True):
            with pytest.raises(pm.PostureError, match="non-finite base acceleration") as e:
                _run(native, model="dip_platform", controller="state_feedback", duration=0.3,
                     n_paths=3, seed=2, perturbation=WhiteNoise(sigma), replicas=2,
                     fall_angle=False)
            errors.append(str(e.value))
        assert errors[0] == errors[1]


def test_engine_drawn_noise_when_the_plugin_has_none(monkeypatch):
    """A plugin built without numpy's ziggurat: the engine draws the noise into ``ctrl``
    (actuator mode), still with the Python path's bits."""
    from posture_mj.rollout import packing

    monkeypatch.setattr(build, "noise_built", lambda: False)
    packing._CACHE.clear()
    kw = dict(model="dip_platform", controller="state_feedback", duration=0.3, n_paths=3,
              seed=2, perturbation=WhiteNoise(0.4))
    _same(_run(False, **kw), _run(True, **kw))


def test_dip_lanes_run_applied_with_the_noise_in_the_step(rollout):
    """The DIP's plain motors: the lane steps applied mode with the controller noise and the
    platform's white noise drawn by the plugin (nothing drawn in Python, no input fed), and
    still gives the Python path's bits (base accelerations included),
    also for streams whose SFC64 words read as signalling NaNs when stored as doubles
    (seed 2, path 4739)."""
    kw = dict(controller="state_feedback", duration=0.2, perturbation=WhiteNoise(0.4),
              seed=2, paths=[4739, 4743, 5191], n_paths=3)
    nat, r = rollout("dip_platform", native=True, progress=False, **kw)
    lane = r.lanes[0]
    assert (lane.law.mode, lane.law.noise, lane.inputs.noise_in_step) == ("applied", 2, True)
    # the platform's white noise too: the engine feeds nothing (Batch.rollout, no control)
    assert (lane.law.platform, lane.inputs.platform_in_step) == (1, True)
    assert lane.drive.seg_control is None and np.abs(nat.base_acc).max() > 1.0
    words = lane.inputs.ctrl_streams.words().view(np.float64)
    assert np.isnan(words).any()  # the regression case: NaN bit patterns survive
    _same(_run(False, model="dip_platform", **kw), nat)


def test_law_actuators_that_are_not_plain_motors_run_in_python():
    """The plugin writes its actuators' forces itself, bypassing MuJoCo's gain, bias and
    limits: a law actuator with another gain falls back to Python, with the reason."""
    dip = pm.load_model("dip_platform")
    dip.mjmodel.actuator_gainprm[int(dip.joint_actuators[0]), 0] = 2.0
    tr = pm.simulate(dip, "state_feedback", duration=0.02, progress=False)
    assert tr.metadata["native"] is False
    assert "must be plain joint motors" in tr.metadata["native_reason"]
