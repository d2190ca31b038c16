"""Checkpoints, so that long studies lose nothing: the shared store
(:mod:`posture_mj.checkpoint`), its atomic writes (:mod:`posture_mj.atomic`) and the resumable
reproductions.

* the store: atomic units, restore without recomputing, manifest mismatch refused with what
  differs, stale temporaries and unreadable units, trajectories bit for bit;
* ``posture-mj reproduce chow --quick`` interrupted by Ctrl-C (SIGINT) and by ``kill -9``, then
  resumed: finished units are not recomputed (file mtimes, "restored" count) and results.json
  equals an uninterrupted run's;
* ``reproduce hou``: Ctrl-C keeps the finished simulations; its critical-delay bisection (the
  one sequential study) resumed after Ctrl-C takes the same steps and gives the same result;
* a checkpoint of another configuration (quick vs full, versions) is refused (exit 2).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import posture_mj as pm
import posture_mj_controllers
from posture_mj import reproductions
from posture_mj.atomic import atomic_path, atomic_write, save_npz, write_text
from posture_mj.checkpoint import CheckpointStore, Interrupted, source_fingerprint
from posture_mj.errors import PostureError
from posture_mj.models.definition import model_dir

CLI = [sys.executable, "-m", "posture_mj.cli"]


def _results(path: Path) -> dict:
    """results.json without the wall-clock time (the only field that differs between runs)."""
    d = json.loads(path.read_text())
    d.pop("wall_time_s", None)
    return d


# -- the store ---------------------------------------------------------------------------------

def test_store_saves_units_atomically_and_restores_them_without_recomputing(tmp_path):
    calls = []

    def unit(x):
        calls.append(x)
        return {"a": np.arange(3.0) * x, "flag": True}

    store = CheckpointStore(tmp_path, {"kind": "t", "n": 1})
    got = store.cached("u1", unit, 2.0)
    assert np.array_equal(got["a"], [0.0, 2.0, 4.0]) and bool(got["flag"])
    assert store.computed == ["u1"] and store.restored == [] and calls == [2.0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["manifest.json", "u1.npz"]
    mtime = (tmp_path / "u1.npz").stat().st_mtime_ns

    again = CheckpointStore(tmp_path, {"kind": "t", "n": 1})
    assert again.names() == ["u1"]
    got2 = again.cached("u1", unit, 2.0)
    assert calls == [2.0] and again.restored == ["u1"] and again.computed == []
    assert all(np.array_equal(got[k], got2[k]) and got[k].dtype == got2[k].dtype for k in got)
    assert (tmp_path / "u1.npz").stat().st_mtime_ns == mtime
    # a strided view comes back laid out as numpy.load gives it (reductions see the same bits)
    view = np.arange(24.0).reshape(4, 6)[:, ::2]
    computed = again.cached("view", lambda: {"v": view, "f": np.asfortranarray(view)})
    loaded = CheckpointStore(tmp_path, {"kind": "t", "n": 1}).cached("view", dict)
    for k in ("v", "f"):
        assert np.array_equal(computed[k], loaded[k])
        assert computed[k].flags.c_contiguous == loaded[k].flags.c_contiguous
        assert computed[k].flags.f_contiguous == loaded[k].flags.f_contiguous
    again.remove()
    assert not tmp_path.exists()


def test_store_refuses_another_manifest_saying_what_differs(tmp_path):
    CheckpointStore(tmp_path, {"quick": True, "versions": {"mujoco": "3.0"}}, what="run")
    with pytest.raises(PostureError, match=r"holds a different run .*quick: saved true, now "
                                           r"false; versions.mujoco: saved \"3.0\", now \"3.1\""):
        CheckpointStore(tmp_path, {"quick": False, "versions": {"mujoco": "3.1"}}, what="run")
    store = CheckpointStore(tmp_path, {"quick": False}, fresh=True)  # discards the old one
    assert json.loads((tmp_path / "manifest.json").read_text())["quick"] is False
    assert store.names() == []


def test_store_removes_stale_temporaries_and_recomputes_unreadable_units(tmp_path):
    CheckpointStore(tmp_path, {})
    (tmp_path / ".tmp-abc.npz").write_bytes(b"half a file")
    (tmp_path / "broken.npz").write_bytes(b"PK\x03\x04 truncated")
    store = CheckpointStore(tmp_path, {})
    assert not (tmp_path / ".tmp-abc.npz").exists()
    got = store.cached("broken", lambda: {"x": np.ones(2)})
    assert store.computed == ["broken"] and np.array_equal(got["x"], [1.0, 1.0])
    assert np.array_equal(CheckpointStore(tmp_path, {}).cached("broken", dict)["x"], [1.0, 1.0])
    for bad in ("", ".hidden", "a/b", "manifest"):
        with pytest.raises(PostureError, match="plain file stems"):
            store.cached(bad, dict)


def test_atomic_write_leaves_the_old_file_on_failure(tmp_path):
    target = tmp_path / "results.json"
    write_text(target, "old\n")
    with pytest.raises(RuntimeError), atomic_write(target, "w") as fh:
        fh.write("half")
        raise RuntimeError("killed")
    assert target.read_text() == "old\n"
    assert [p.name for p in tmp_path.iterdir()] == ["results.json"]
    save_npz(tmp_path / "a.npz", {"x": np.arange(2)})
    assert oct((tmp_path / "a.npz").stat().st_mode & 0o777) != oct(0o600)


def test_atomic_path_renames_on_success_and_removes_the_temporary_on_failure(tmp_path):
    """The by-name form (video encoder, PIL): same folder, same suffix, nothing left on error."""
    target = tmp_path / "sub" / "clip.mp4"
    with pytest.raises(RuntimeError), atomic_path(target, parents=True) as tmp:
        assert tmp.parent == target.parent and tmp.suffix == ".mp4"
        assert tmp.name.startswith(".tmp-")
        tmp.write_bytes(b"half")
        raise RuntimeError("encoder failed")
    assert list(target.parent.iterdir()) == []
    with atomic_path(target) as tmp:
        tmp.write_bytes(b"whole")
    assert target.read_bytes() == b"whole"
    assert [p.name for p in target.parent.iterdir()] == ["clip.mp4"]
    assert target.stat().st_mode & 0o777 != 0o600


def test_store_trajectory_units_are_bit_identical(tmp_path, dip):
    def run():
        return pm.simulate(dip, "state_feedback", duration=0.05, dt=1e-3, n_paths=2, seed=3,
                           perturbation=pm.perturbations.WhiteNoise(0.2), progress=False)

    a = CheckpointStore(tmp_path, {}).trajectory("t", run)
    store = CheckpointStore(tmp_path, {})
    b = store.trajectory("t", run)
    assert store.restored == ["t"]
    for name in ("time", "qpos", "qvel", "ctrl", "state", "forces", "base_acc", "end_time"):
        assert np.array_equal(getattr(a, name), getattr(b, name))
    assert a.state_names == b.state_names and a.end_reason == b.end_reason
    assert a.metadata == b.metadata


def test_source_fingerprint_is_stable():
    assert source_fingerprint() == source_fingerprint()
    assert len(source_fingerprint()) == 64


# -- reproductions -----------------------------------------------------------------------------

def _units(out: Path) -> dict[str, int]:
    d = out / reproductions.CHECKPOINT_DIR
    return {p.stem: p.stat().st_mtime_ns for p in d.glob("*.npz")
            if not p.name.startswith(".tmp-")} if d.is_dir() else {}


@pytest.fixture
def frozen_env(tmp_path):
    """Environment running a copy of the sources: the checkpoint's manifest holds a hash of the
    sources, and edits to the working tree while the test runs must not change it."""
    code = tmp_path / "code"
    pkg = Path(pm.__file__).parent
    ignore = shutil.ignore_patterns("__pycache__", "mjcf")
    shutil.copytree(pkg, code / "posture_mj", ignore=ignore)
    shutil.copytree(Path(posture_mj_controllers.__file__).parent,
                    code / "posture_mj_controllers", ignore=ignore)
    shutil.copytree(model_dir(), code / "posture_mj" / "mjcf", ignore=ignore)
    env = {**os.environ, "PYTHONPATH": str(code)}
    where = subprocess.run([sys.executable, "-c", "import posture_mj; print(posture_mj.__file__)"],
                           env=env, capture_output=True, text=True, check=True).stdout
    assert where.startswith(str(code)), where
    return env


def _sigint_default() -> None:
    """In the child: Ctrl-C as in a terminal, also when the tests run in a background job (whose
    children inherit an ignored SIGINT, and Python then installs no KeyboardInterrupt)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _start(out: Path, env: dict, *extra: str) -> subprocess.Popen:
    return subprocess.Popen(CLI + ["reproduce", "chow", "--quick", "--out", str(out), *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                            preexec_fn=_sigint_default)


def _wait_for_units(proc: subprocess.Popen, out: Path, n: int, timeout: float = 120) -> None:
    deadline = time.monotonic() + timeout
    while len(_units(out)) < n:
        if proc.poll() is not None:
            pytest.fail(f"the run ended before {n} units were saved: {proc.communicate()}")
        assert time.monotonic() < deadline, "no checkpoint unit appeared"
        time.sleep(0.02)


def test_reproduce_chow_resumes_after_ctrl_c_and_kill_9_bit_identically(tmp_path, frozen_env):
    env = frozen_env
    ref = tmp_path / "ref"
    reference = _start(ref, env)  # the uninterrupted run, alongside the interrupted ones
    out = tmp_path / "run"
    # Ctrl-C once the first unit is saved: exit 130 and a message saying a rerun resumes
    proc = _start(out, env)
    _wait_for_units(proc, out, 1)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "interrupted" in err and "run the same command again to resume" in err
    after_int = _units(out)
    assert len(after_int) >= 1 and not (out / "results.json").exists()
    # kill -9 once at least one more unit is saved (the first ones are restored, not rerun)
    proc = _start(out, env)
    _wait_for_units(proc, out, len(after_int) + 1)
    proc.kill()
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == -signal.SIGKILL
    assert f"({len(after_int)} finished unit(s) saved)" in err
    before = _units(out)
    assert all(before[k] == after_int[k] for k in after_int)  # not recomputed

    _, err = reference.communicate(timeout=300)
    assert reference.returncode == 0, err
    counts = re.search(r"(\d+) unit\(s\) restored from the checkpoint, (\d+) computed", err)
    assert counts and counts[1] == "0", err
    n_units = int(counts[2])  # main, eq10 reference, 3 variants, gamma sweep
    assert len(before) < n_units, "the run finished before it was killed"
    assert not (ref / reproductions.CHECKPOINT_DIR).exists()  # removed after results.json
    assert not list(ref.glob(".tmp-*"))

    # resume to the end, keeping the checkpoint to look at it
    proc = _start(out, env, "--keep-checkpoint")
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    assert f"{len(before)} unit(s) restored from the checkpoint, " \
           f"{n_units - len(before)} computed" in err
    final = _units(out)
    assert len(final) == n_units
    assert all(final[k] == before[k] for k in before)  # finished units were not recomputed
    assert _results(out / "results.json") == _results(ref / "results.json")
    assert sorted(p.name for p in out.glob("*.png")) == sorted(p.name for p in ref.glob("*.png"))
    assert not list(out.glob(".tmp-*"))


def test_hou_critical_delay_bisection_resumes_after_ctrl_c_bit_identically(tmp_path):
    """The one sequential study of ``reproduce hou``: each bisection step is a unit named by
    its delay, so a resumed bisection takes the same steps and loads the finished ones (3 s
    runs here instead of the reproduction's 10 s, to keep the test fast)."""
    from posture_mj.models.stance3d import stance_geometry
    from posture_mj.reproductions import hou

    model = pm.load_model("stance3d")
    x0 = hou._initial(stance_geometry(model))
    ref = CheckpointStore(tmp_path / "ref", {})
    expected = hou.critical_delay(model, x0, 3.0, ckpt=ref)
    assert expected[1] == len(ref.computed) >= 5

    store = CheckpointStore(tmp_path / "run", {})

    def ctrl_c_after_four(name, restored):
        if len(store.computed) == 4:
            raise KeyboardInterrupt

    store.on_unit = ctrl_c_after_four
    with pytest.raises(KeyboardInterrupt):
        hou.critical_delay(model, x0, 3.0, ckpt=store)
    saved = {p.stem: p.stat().st_mtime_ns for p in (tmp_path / "run").glob("*.npz")}
    assert sorted(saved) == sorted(ref.computed[:4])
    resumed = CheckpointStore(tmp_path / "run", {})
    assert hou.critical_delay(model, x0, 3.0, ckpt=resumed) == expected
    assert resumed.restored == ref.computed[:4] and resumed.computed == ref.computed[4:]
    assert all(p.stat().st_mtime_ns == saved[p.stem] for p in (tmp_path / "run").glob("*.npz")
               if p.stem in saved)


def test_reproduce_hou_ctrl_c_keeps_the_finished_simulations(tmp_path, monkeypatch):
    saves = []
    real_save = CheckpointStore.save

    def save_then_ctrl_c(self, name, arrays):
        real_save(self, name, arrays)
        saves.append(name)
        if len(saves) == 2:
            raise KeyboardInterrupt

    monkeypatch.setattr(CheckpointStore, "save", save_then_ctrl_c)
    with pytest.raises(Interrupted, match=r"reproduce hou: 2 finished unit\(s\) are saved in "
                                          r".*\.checkpoint; run the same command again"):
        reproductions.run("hou", tmp_path, quick=True)
    assert sorted(_units(tmp_path)) == sorted(saves) == ["fig6_clean", "fig6_disturbed"]
    assert not (tmp_path / "results.json").exists()
    manifest = json.loads((tmp_path / ".checkpoint" / "manifest.json").read_text())
    assert manifest["reproduction"] == "hou" and manifest["quick"] is True


def test_a_checkpoint_of_another_configuration_is_refused(tmp_path, capsys):
    from posture_mj.cli import main

    # a --quick run was interrupted here; the full run must not mix with it
    CheckpointStore(tmp_path / ".checkpoint", reproductions.checkpoint_manifest("chow", True))
    assert main(["reproduce", "chow", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and err.startswith("posture-mj: error: ")
    assert "quick: saved true, now false" in err and "--fresh" in err
    # other versions (or source code) are refused too
    manifest = tmp_path / ".checkpoint" / "manifest.json"
    m = json.loads(manifest.read_text())
    m["quick"] = False
    m["versions"]["mujoco"] = "0.0.1"
    manifest.write_text(json.dumps(m))
    assert main(["reproduce", "chow", "--out", str(tmp_path)]) == 2
    assert 'versions.mujoco: saved "0.0.1"' in capsys.readouterr().err
    assert not (tmp_path / "results.json").exists()
    assert main(["reproduce", "hou", "--quick", "--out", str(tmp_path)]) == 2
    assert "reproduction: saved \"chow\", now \"hou\"" in capsys.readouterr().err


def test_a_folder_in_use_by_another_process_is_refused_until_it_dies(tmp_path):
    """Two runs in one folder would write into each other's checkpoint: the second gets one
    error while the first lives; the lock dies with its process (even by kill -9)."""
    code = ("import sys, time; from posture_mj.checkpoint import CheckpointStore;"
            f"s = CheckpointStore({str(tmp_path)!r}, {{}}); print('ready', flush=True);"
            "time.sleep(60)")
    holder = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "ready"
        with pytest.raises(PostureError, match="is in use by another running run"):
            CheckpointStore(tmp_path, {})
    finally:
        holder.send_signal(signal.SIGKILL)
        holder.wait(timeout=30)
    store = CheckpointStore(tmp_path, {})  # the lock went with the killed process
    again = CheckpointStore(tmp_path, {})  # stores of one process share it
    store.close()
    again.close()
