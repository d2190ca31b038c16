"""Offscreen rendering (posture_mj.render): every model on both OpenGL backends, bad input.

The OpenGL backend is fixed per process when mujoco is imported, so the EGL cases run in this
process (the conftest imports posture_mj, which preselects EGL) and the OSMesa cases in a
subprocess that selects OSMesa first.  Clips are small (64 x 48, 10 fps) to stay fast.
"""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

import imageio_ffmpeg
import numpy as np
import pytest

import posture_mj as pm
from posture_mj import render, render_backend

MODELS = pm.available_models()
W, H, FPS = 64, 48, 10.0
TESTS = Path(__file__).resolve().parent


def _simulate(name: str, n_paths: int = 2, duration: float = 1.0) -> pm.Trajectory:
    model = pm.load_model(name)
    return pm.simulate(model, duration=duration, n_paths=n_paths, seed=3,
                       perturbation=render.default_perturbation(model), progress=False)


@pytest.fixture(scope="module")
def trajectories(tmp_path_factory) -> dict[str, Path]:
    """One 1 s, 2-path trajectory file per model."""
    folder = tmp_path_factory.mktemp("traj")
    return {name: _simulate(name).save(folder / f"{name}.npz") for name in MODELS}


@pytest.fixture(scope="module")
def dip_traj(trajectories) -> pm.Trajectory:
    return pm.Trajectory.load(trajectories["dip_platform"])


def read_video(path: Path) -> tuple[np.ndarray, tuple[int, int], int]:
    """Decoded frames (n, h, w, 3), size (w, h) and ffmpeg's frame count of a video file."""
    count, _ = imageio_ffmpeg.count_frames_and_secs(str(path))
    gen = imageio_ffmpeg.read_frames(str(path))
    meta = next(gen)
    w, h = meta["size"]
    frames = np.stack([np.frombuffer(b, np.uint8).reshape(h, w, 3) for b in gen])
    return frames, (w, h), count


def clip_report(traj_file: str, out_dir: str) -> dict:
    """Render a 1 s clip of path 0 twice (frames and MP4 files) and measure it.

    Runs in whichever process calls it, with that process's OpenGL backend.
    """
    traj = pm.Trajectory.load(traj_file)
    model = render.model_for(traj)
    out = Path(out_dir)
    kw = {"width": W, "height": H, "fps": FPS, "end": 1.0}
    a = render.render_trajectory(traj, 0, **kw)
    b = render.render_trajectory(traj, 0, **kw)
    first = render.save_video(traj, out / "a.mp4", 0, **kw)  # streams a third rendering
    second = render.write_video(out / "b.mp4", b, FPS)
    frames, size, count = read_video(first)
    times = render.frame_times(0.0, 1.0, FPS)
    q = render.resample_qpos(model, traj, 0, times)
    base = set(np.asarray(model.base.qpos_ids).tolist())
    body = [j for j in range(q.shape[1]) if j not in base]
    return {
        "backend": render_backend.mujoco_backend(),
        "shape": list(a.shape),
        "identical_frames": bool(np.array_equal(a, b)),
        "identical_files": first.read_bytes() == second.read_bytes(),
        "count": int(count),
        "decoded": int(frames.shape[0]),
        "size": list(size),
        "std": [float(f.std()) for f in frames],
        "distinct_colours": [int(len(np.unique(f.reshape(-1, 3), axis=0))) for f in frames],
        "frame_change": [float(np.abs(a[i + 1].astype(int) - a[i]).mean())
                         for i in range(len(a) - 1)],
        "body_motion": [float(np.abs(q[i + 1, body] - q[i, body]).max())
                        for i in range(len(q) - 1)],
        "files": sorted(p.name for p in out.iterdir()),
    }


def _subprocess_report(backend: str, traj_file: Path, out: Path) -> dict:
    code = (
        "import json, sys\n"
        "from posture_mj.render_backend import select_backend\n"
        f"select_backend({backend!r})\n"
        f"sys.path.insert(0, {str(TESTS)!r})\n"
        "import test_render\n"
        f"print(json.dumps(test_render.clip_report({str(traj_file)!r}, {str(out)!r})))\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("backend", render_backend.BACKENDS)
@pytest.mark.parametrize("name", MODELS)
def test_one_second_clip(name, backend, trajectories, tmp_path):
    if backend == render_backend.mujoco_backend():  # EGL unless MUJOCO_GL says otherwise
        report = clip_report(str(trajectories[name]), str(tmp_path))
    else:
        report = _subprocess_report(backend, trajectories[name], tmp_path)
    assert report["backend"] == backend
    n = int(1.0 * FPS)
    assert report["shape"] == [n, H, W, 3]
    assert report["count"] == n and report["decoded"] == n
    assert report["size"] == [W, H]
    assert min(report["std"]) > 10.0, "a frame is (nearly) blank"
    assert min(report["distinct_colours"]) > 50
    assert report["identical_frames"], "the same trajectory rendered twice differs"
    assert report["identical_files"], "save_video differs from the same frames encoded"
    # Where the body moves between two frames, the frames differ.
    moving = [c for c, m in zip(report["frame_change"], report["body_motion"], strict=True)
              if m > 1e-3]
    assert moving, "the body does not move in this clip; the test needs motion"
    assert min(moving) > 0.0
    assert report["files"] == ["a.mp4", "b.mp4"]  # no temporary file left


def test_frames_change_only_where_the_state_changes(dip_traj):
    static = dataclasses.replace(
        dip_traj, qpos=np.repeat(dip_traj.qpos[:, :1], dip_traj.n_samples, axis=1),
        final_qpos=dip_traj.qpos[:, 0].copy())
    frames = render.render_trajectory(static, 0, width=W, height=H, fps=FPS, overlays=False)
    assert all(np.array_equal(frames[0], f) for f in frames[1:])
    moving = render.render_trajectory(dip_traj, 0, width=W, height=H, fps=FPS, overlays=False)
    assert not np.array_equal(moving[0], moving[-1])
    # With overlays, the time stamp alone changes the frames of a still body.
    stamped = render.render_trajectory(static, 0, width=W, height=H, fps=FPS)
    assert not np.array_equal(stamped[0], stamped[1])


def test_time_base_is_resampled_not_frame_per_sample(dip_traj):
    model = render.model_for(dip_traj)
    assert len(render.frame_times(0.0, 1.0, 30.0)) == 30
    assert len(render.frame_times(0.0, 1.0, 7.0)) == 7
    frames = render.render_trajectory(dip_traj, 0, width=W, height=H, fps=7.0, overlays=False)
    assert frames.shape[0] == 7  # 1 s at 7 fps, from 100 Hz samples
    q = render.resample_qpos(model, dip_traj, 1, dip_traj.time[:5])
    np.testing.assert_array_equal(q, dip_traj.qpos[1, :5])
    mid = 0.5 * (dip_traj.time[3] + dip_traj.time[4])
    q = render.resample_qpos(model, dip_traj, 1, np.array([mid]))[0]
    np.testing.assert_allclose(q, 0.5 * (dip_traj.qpos[1, 3] + dip_traj.qpos[1, 4]), atol=1e-12)
    end = render.resample_qpos(model, dip_traj, 1, np.array([1.0]))[0]
    np.testing.assert_allclose(end, dip_traj.final_qpos[1], atol=1e-12)


def test_grid_of_paths_and_stills(dip_traj, tmp_path):
    frames = render.render_trajectory(dip_traj, [0, 1], width=W, height=H, fps=FPS)
    assert frames.shape == (10, H, 2 * W, 3)
    assert not np.array_equal(frames[5, :, :W], frames[5, :, W:])  # different paths
    files = render.save_stills(dip_traj, [0.25, 1.0], tmp_path / "still.png", "all",
                               width=W, height=H)
    assert [f.name for f in files] == ["still_t0.25s.png", "still_t1s.png"]
    from PIL import Image

    for f in files:
        with Image.open(f) as im:
            assert im.size == (2 * W, H)
            assert np.asarray(im).std() > 10.0


def test_cameras_tracking_and_gif(dip_traj, tmp_path):
    model = render.model_for(dip_traj)
    assert {"front", "side", "track"} <= set(render.camera_names(model))
    views = [render.render_trajectory(dip_traj, 0, width=W, height=H, fps=2.0, camera=c)[1]
             for c in ("front", "side", "track")]
    assert not np.array_equal(views[0], views[1]) and not np.array_equal(views[1], views[2])
    gif = render.save_video(dip_traj, tmp_path / "clip.gif", 0, width=W + 1, height=H, fps=5.0)
    frames, size, count = read_video(gif)
    assert count == 5 and size == (W + 1, H)  # odd sizes are fine for GIF


def test_quality_presets(dip_traj):
    kw = {"width": W, "height": H, "fps": 2.0, "end": 0.5}
    fast = render.render_trajectory(dip_traj, 0, **kw)
    high = render.render_trajectory(dip_traj, 0, quality="high", **kw)
    assert fast.shape == high.shape and not np.array_equal(fast, high)
    with pytest.raises(pm.PostureError, match="unknown quality 'ultra'; available: fast, high"):
        render.render_trajectory(dip_traj, 0, quality="ultra", **kw)


def test_live_recorder(tmp_path):
    import mujoco

    model = pm.load_model("dip_platform")
    m = model.mjmodel
    data = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, data, mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "home"))
    data.qpos[model.coordinates.qpos_ids[0]] = 0.05  # lean and fall, no controller
    m.opt.timestep = 1e-3
    with render.LiveRecorder(model, fps=10.0, width=W, height=H) as rec:
        rec.capture(data)  # t = 0
        while data.time < 0.5 - 1e-9:
            mujoco.mj_step(m, data)
            rec.capture(data)
        out = rec.save(tmp_path / "live.mp4")
    np.testing.assert_allclose(rec.times, [0.0, 0.1, 0.2, 0.3, 0.4, 0.5], atol=1e-9)
    _, size, count = read_video(out)
    assert count == 6 and size == (W, H)
    assert not np.array_equal(rec.frames[0], rec.frames[-1])


# -- bad input: one clear PostureError, no file ---------------------------------------------
def _no_output(folder: Path) -> None:
    assert [p.name for p in folder.iterdir()] == []


@pytest.mark.parametrize("kwargs, needle", [
    ({"camera": "top"}, "unknown camera 'top' for model 'dip_platform'; available: "),
    ({"width": 65}, "width 65 is odd; MP4 video (H.264, yuv420p) needs even frame sizes"),
    ({"height": 7}, "height must be a whole number of pixels in 16..4096"),
    ({"fps": 0}, "fps must be a finite number > 0"),
    ({"path": 5}, "path 5 out of range; this trajectory has 2 path(s): 0..1"),
    ({"path": [0, 1], "width": 33, "height": 47}, "the 2 x 1 grid frame is 66 x 47 pixels"),
    ({"start": 0.5, "end": 2.0}, "must lie in the trajectory's 0..1 s"),
])
def test_bad_video_arguments(dip_traj, tmp_path, kwargs, needle):
    args = {"width": W, "height": H, "fps": FPS, **kwargs}
    with pytest.raises(pm.PostureError) as exc:
        render.save_video(dip_traj, tmp_path / "v.mp4", args.pop("path", 0), **args)
    assert needle in str(exc.value) and "\n" not in str(exc.value)
    _no_output(tmp_path)


def test_bad_output_name_and_still_time(dip_traj, tmp_path):
    with pytest.raises(pm.PostureError, match=r"must end in \.mp4 or \.gif"):
        render.save_video(dip_traj, tmp_path / "v.avi")
    with pytest.raises(pm.PostureError, match=r"time 3 s is outside the trajectory \(0..1 s\)"):
        render.save_stills(dip_traj, [0.5, 3.0], tmp_path / "s.png", width=W, height=H)
    _no_output(tmp_path)


def test_trajectory_of_another_model(dip_traj, tmp_path):
    others = [n for n in MODELS if n != "dip_platform"]
    for other in others:
        with pytest.raises(pm.PostureError, match=rf"trajectory is of model 'dip_platform', "
                                                  rf"not '{other}'"):
            render.save_video(dip_traj, tmp_path / "v.mp4", model=other, width=W, height=H)
    renamed = dataclasses.replace(dip_traj, model="nomodel")
    with pytest.raises(pm.PostureError, match="unknown model 'nomodel'; available: "):
        render.save_video(renamed, tmp_path / "v.mp4", width=W, height=H)
    heavier = pm.load_model("dip_platform", body_mass=60.0)
    with pytest.raises(pm.PostureError, match=r"other parameters \(body_mass\)"):
        render.save_video(dip_traj, tmp_path / "v.mp4", model=heavier, width=W, height=H)
    cut = dataclasses.replace(dip_traj, qpos=dip_traj.qpos[:, :, :-1])
    with pytest.raises(pm.PostureError, match="qpos has shape"):
        render.save_video(cut, tmp_path / "v.mp4", width=W, height=H)
    _no_output(tmp_path)


def test_failure_while_writing_leaves_no_partial_file(dip_traj, tmp_path, monkeypatch):
    calls = {"n": 0}
    original = render.PostureRenderer.render

    def failing(self, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] > 3:
            raise pm.PostureError("simulated failure")
        return original(self, *args, **kwargs)

    monkeypatch.setattr(render.PostureRenderer, "render", failing)
    with pytest.raises(pm.PostureError, match="simulated failure"):
        render.save_video(dip_traj, tmp_path / "v.mp4", width=W, height=H, fps=FPS)
    assert calls["n"] == 4
    _no_output(tmp_path)


def test_backend_choice_and_errors():
    assert render_backend.choose(None, None, None) == "egl"
    assert render_backend.choose(None, "no EGL device", None) == "osmesa"
    assert render_backend.choose("osmesa", None, None) == "osmesa"
    with pytest.raises(pm.PostureError, match="unknown rendering backend 'vulkan'; "
                                              "available: egl, osmesa"):
        render_backend.select_backend("vulkan")
    missing = "the OSMesa library (libOSMesa.so, Debian package libosmesa6) is not installed"
    with pytest.raises(pm.PostureError) as exc:
        render_backend.choose("osmesa", None, missing)
    assert "libosmesa6" in str(exc.value) and "apt-get install -y libosmesa6" in str(exc.value)
    with pytest.raises(pm.PostureError) as exc:
        render_backend.choose(None, "EGL found no rendering device", missing)
    msg = str(exc.value)
    assert msg.startswith("no headless OpenGL backend works") and "libosmesa6" in msg
    assert "\n" not in msg
    # This process imported mujoco with its backend: another one cannot be selected now.
    other = "osmesa" if render_backend.mujoco_backend() == "egl" else "egl"
    with pytest.raises(pm.PostureError, match="already imported"):
        render_backend.select_backend(other)
    assert render_backend.egl_problem() is None and render_backend.osmesa_problem() is None


# -- command line ----------------------------------------------------------------------------
def _cli(*args, env=None):
    return subprocess.run([sys.executable, "-m", "posture_mj.cli", *args], capture_output=True,
                          text=True, timeout=300, env=env)


def test_package_import_is_lazy():
    code = ("import sys, posture_mj.cli, posture_mj.errors\n"
            "assert 'mujoco' not in sys.modules, 'mujoco imported'\n"
            "import posture_mj as pm\n"
            "assert 'mujoco' not in sys.modules\n"
            "pm.PostureError, pm.Trajectory, pm.perturbations\n"
            "assert pm.load_model and pm.simulate and pm.controllers and pm.available_models()\n"
            "import os; print(os.environ['MUJOCO_GL'])\n")
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=env, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "egl"


def test_cli_render_model_osmesa_and_stills(tmp_path, trajectories):
    assert "--still T1,T2,..." in _cli("render", "--help").stdout
    out = tmp_path / "dip.mp4"
    proc = _cli("render", "dip_platform", "--out", str(out), "--backend", "osmesa",
                "--duration", "0.5", "--fps", "10", "--width", str(W), "--height", str(H))
    assert proc.returncode == 0, proc.stderr
    assert "osmesa" in proc.stdout
    _, size, count = read_video(out)
    assert count == 5 and size == (W, H)
    proc = _cli("render", str(trajectories["dip_platform"]), "--still", "0.2,0.9", "--path",
                "0,1", "--out", str(tmp_path / "s.png"), "--width", str(W), "--height", str(H))
    assert proc.returncode == 0, proc.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dip.mp4", "s_t0.2s.png",
                                                          "s_t0.9s.png"]


@pytest.mark.parametrize("args, needle", [
    (["--camera", "top"], "unknown camera 'top' for model 'dip_platform'"),
    (["--backend", "vulkan"], "unknown rendering backend 'vulkan'; available: egl, osmesa"),
    (["--width", "65"], "width 65 is odd"),
    (["--out", "video.avi"], "must end in .mp4 or .gif"),
    (["--path", "7"], "path 7 out of range"),
    (["--still", "0.5,x"], "--still must be comma-separated numbers"),
])
def test_cli_bad_input_one_line_exit_2(tmp_path, trajectories, args, needle):
    out = ["--out", str(tmp_path / "v.mp4")] if "--out" not in args else []
    proc = _cli("render", str(trajectories["dip_platform"]), *out, *args)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], proc.stderr
    assert [p.name for p in tmp_path.iterdir()] == []
