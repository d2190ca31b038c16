"""Rollout benchmarks: microseconds per path-step against the peers a user would otherwise use.

A *path-step* is one path advanced by one physics step.  All cases run in one process, one run,
on the same machine; each figure is the median of ``repeats`` runs, and the peer cases' runs
are interleaved (round robin), so that a machine whose speed drifts slows them alike and their
ratios stay meaningful.

Cases (DIP on a platform, ``state_feedback`` with K of (C-1), sigma_w = 0.4, sigma_v = 0.5):

(a) ``raw_mujoco``: open-loop MuJoCo stepping of the single model in C (``mujoco.rollout``),
    the floor of per-model stepping; ``raw_batch`` the same for N models in one
    ``mujoco.batch.Batch`` on all threads; ``raw_packed`` the engine's own layout (its lanes,
    paths as replicas, the stages it skips) stepped open loop, the floor of the engine's
    physics;
(b) ``engine``: :func:`posture_mj.simulate` with N paths, control at the physics rate and at
    1 kHz (noise always per physics step);
(c) ``naive_python``: a per-path Python loop of ``mj_step`` with numpy feedback and noise, as a
    MuJoCo user would write it;
(d) ``numpy_em``: the paper's vectorised Euler-Maruyama of (A-6) over the same N paths, with
    ``np.linalg.solve`` on each 2x2 system (``solve``) and with the explicit inverse
    (``closed_form``, hand-optimised);
(e) ``numba_em``: the closed-form scheme compiled with numba, when numba is installed (an honest
    specialised upper bound; numba is not a dependency);
(f) ``native``: the engine with the controller inside MuJoCo's step (``simulate(native=True)``,
    :mod:`posture_mj.native`; the (b) cases are the Python path, ``native=False``), for one
    path (against (a) ``raw_mujoco``, the same model stepped open loop in C) and for N paths
    (against (b) and (d)); ``raw_native`` is its physics floor: the native layout (the
    plugin's model, its lanes and replicas) stepped by ``Batch.rollout`` in the engine's
    segments with zero inputs, no draws and no records.  When the plugin cannot be built
    these cases are skipped.  Each N-path native case runs right after its Python-path peer
    in every round, and the ``paired`` ratios are the median of the rounds' ratios of those
    back-to-back runs (on a machine whose speed drifts within a round, the ratio of medians
    mixes phases).

Then one batch of the indirect approach (the base row and 8 finite-difference rows of
``state_feedback_rows``, noise off, 100 s of base data; 2 s with ``quick``) on the Python and
the native path.

Then the engine (Python path) for every model with its paper controller and noise (``dip_platform``:
``state_feedback``, sigma_w = 0.4, sigma_v = 0.5; ``stance3d``: ``manifold_pd``; ``torso``:
``onoff_pd`` on the walking base) for N in {1, 64, 500}, 1 and 2 threads, control at the physics
rate and decimated; the single-path stance3d 10 s figure (times faster than real time); and the
memory a 500-path x 100 s DIP study recorded at 100 Hz needs (measured on a shorter run in a
subprocess, scaled by the number of samples).
"""

from __future__ import annotations

import json
import os
import platform
import statistics
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import mujoco
import mujoco.batch
import mujoco.rollout
import numpy as np

from .analytic import dip_platform as ref
from .atomic import write_text
from .models import load_model
from .perturbations import WhiteNoise
from .provenance import versions
from .rollout.engine import simulate

K_C1 = np.array([[950.0, 185.0, 175.0, 50.0], [45.0, 60.0, 290.0, 26.0]])


def _median_time(fn: Callable[[], Any], repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def _raw_mujoco(model, n_steps: int) -> Callable[[], None]:
    m = model.mjmodel
    data = mujoco.MjData(m)
    state = np.zeros((1, mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_FULLPHYSICS)))
    mujoco.mj_getState(m, data, state[0], mujoco.mjtState.mjSTATE_FULLPHYSICS)

    def run() -> None:
        mujoco.rollout.rollout(m, data, state, nstep=n_steps)

    return run


def _raw_batch(model, n_paths: int, n_steps: int, n_threads: int) -> Callable[[], None]:
    b = mujoco.batch.Batch(model.mjmodel, nsim=n_paths, nthread=n_threads)
    b.reset()

    def run() -> None:
        for _ in range(n_steps):
            b.step()

    return run


def _layout_batches(model, n_paths: int, n_threads: int,
                    plugin: Any = None) -> list[mujoco.batch.Batch]:
    """One ``Batch`` per lane of the engine's layout (its lanes, replicas per simulation and
    skipped stages; with ``plugin``, the native path's model with the law's parameters in
    every replica's plugin state)."""
    from .rollout.lane import split
    from .rollout.packing import choose_replicas, rollout_model
    from .rollout.request import choose_lanes

    lanes = choose_lanes(model, n_paths, n_threads)
    lane_threads = max(1, n_threads // lanes)
    batches = []
    for rows in split(n_paths, lanes):  # as the engine splits
        n_lane = rows.stop - rows.start
        r = choose_replicas(model, n_lane, lane_threads)
        m, _ = rollout_model(model, r, plugin=plugin)
        nsim = -(-n_lane // r)
        b = mujoco.batch.Batch(m, nsim=nsim, nthread=min(lane_threads, nsim))
        b.reset()
        if plugin is not None:
            ps = b.bind("plugin_state").reshape(nsim, r, -1)
            ps[..., plugin.n] = 1.0
            ps[..., plugin.n + 1:] = plugin.params
        batches.append(b)
    return batches


def _in_lanes(batches: list[mujoco.batch.Batch],
              steps: Callable[[mujoco.batch.Batch], None]) -> Callable[[], None]:
    """``steps`` of every lane's batch, each lane in its own thread (as ``run_lanes``)."""
    import threading

    def run() -> None:
        threads = [threading.Thread(target=steps, args=(b,)) for b in batches[1:]]
        for t in threads:
            t.start()
        steps(batches[0])
        for t in threads:
            t.join()

    return run


def _raw_packed(model, n_paths: int, n_steps: int, n_threads: int) -> Callable[[], None]:
    """Open-loop stepping of the engine's own layout, the floor of the engine's physics: the
    lanes it would use (each a batch in its own thread), the replicas per simulation, the
    stages it skips (and the actuation stage, for plain joint motors), without control or
    noise."""
    def steps(b: mujoco.batch.Batch) -> None:
        for _ in range(n_steps):
            b.step()

    return _in_lanes(_layout_batches(model, n_paths, n_threads), steps)


def _raw_native(model, n_paths: int, n_steps: int, n_threads: int,
                seg: int) -> Callable[[], None] | None:
    """The native path's physics floor: its layout stepped in segments of ``seg`` steps."""
    if not _native_available():
        return None
    from .controllers import make
    from .rollout.nativepath import in_layout

    # the engine's layout for the law (applied mode for the DIP's plain motors), no noise
    law = in_layout(make("state_feedback", model).native_spec(model.default_dt), model, None)

    def steps(b: mujoco.batch.Batch) -> None:
        for _ in range(n_steps // seg):
            b.rollout(seg, record=())

    return _in_lanes(_layout_batches(model, n_paths, n_threads, law), steps)


def _naive_python(model, n_steps: int) -> Callable[[], None]:
    m = model.mjmodel
    d = mujoco.MjData(m)
    dt = m.opt.timestep
    rng = np.random.default_rng(0)
    p_mat = np.array([[1.0, 0.0], [1.0, 1.0]])  # theta = P q

    def run() -> None:
        mujoco.mj_resetData(m, d)
        for _ in range(n_steps):
            q = p_mat @ d.qpos[1:3]
            qd = p_mat @ d.qvel[1:3]
            x = np.array([q[0], qd[0], q[1], qd[1]])
            torque = -K_C1 @ x + rng.normal(0.0, 0.5, 2) / np.sqrt(dt)
            d.ctrl[1:3] = p_mat.T @ torque
            d.ctrl[0] = rng.normal(0.0, 0.4) / np.sqrt(dt)
            mujoco.mj_step(m, d)

    return run


def _numpy_em(model, n_paths: int, n_steps: int, solver: str) -> Callable[[], None]:
    p = ref.DipParameters.from_derived(model.derived)
    dt = model.default_dt

    def run() -> None:
        rng = np.random.default_rng(0)
        x = np.zeros((n_paths, 4))
        for _ in range(n_steps):
            w = rng.normal(0.0, 0.4, n_paths) / np.sqrt(dt)
            torque = -(x @ K_C1.T) + rng.normal(0.0, 0.5, (n_paths, 2)) / np.sqrt(dt)
            acc = ref.accelerations(x, torque, w, p, solver)
            x = x + dt * np.stack([x[:, 1], acc[:, 0], x[:, 3], acc[:, 1]], axis=1)

    return run


def _engine(model, n_paths: int, n_steps: int, n_threads: int,
            control_rate: float | None, native: bool = False) -> Callable[[], None] | None:
    """(b) the Python path; (f) with ``native`` (None when the plugin is unavailable)."""
    if native and not _native_available():
        return None
    duration = n_steps * model.default_dt

    def run() -> None:
        simulate(model, "state_feedback", duration=duration, n_paths=n_paths, seed=1,
                 perturbation=WhiteNoise(0.4), n_threads=n_threads, control_rate=control_rate,
                 sample_rate=100.0, progress=False, native=native)

    return run


def _sample_every(model) -> int:
    """Physics steps per 100 Hz sample at the model's default step (the native segments)."""
    return max(1, round(0.01 / model.default_dt))


def _native_available() -> bool:
    from .native.build import ensure

    return ensure()[0]


def _ia_batch(duration: float, native: bool, n_threads: int) -> Callable[[], None] | None:
    """One batch of the indirect approach: 9 rows of ``state_feedback_rows`` (the base gains
    and 8 forward-difference perturbations), noise off, on path 0's platform stream, as
    ``IndirectProblem.simulate`` runs it."""
    if native and not _native_available():
        return None
    from .controllers import make

    model = load_model("dip_platform")
    gains = np.stack([K_C1] + [K_C1 + 1e-3 * np.abs(K_C1).max() * np.eye(8)[i].reshape(2, 4)
                               for i in range(8)])

    def run() -> None:
        ctrl = make("state_feedback_rows", model, gains=gains, noise_std=0.0)
        simulate(model, ctrl, duration=duration, paths=[0] * 9, seed=1,
                 perturbation=WhiteNoise(0.4), sample_rate=100.0,
                 n_threads=min(n_threads, 9), progress=False, fall_angle=False,
                 warn_ended=False, native=native)

    return run


def machine_info() -> dict[str, Any]:
    return {
        "cpus": os.cpu_count(),
        "machine": platform.machine(),
        "processor": platform.processor(),
        "platform": platform.platform(),
        **versions(),
    }


def _numba_em(model, n_paths: int, n_steps: int,
              parallel: bool = False) -> Callable[[], None] | None:
    """(e): the closed-form scheme compiled with numba (``parallel``: paths over all cores with
    ``prange``); None when numba is not installed."""
    try:
        import numba  # type: ignore[import-not-found]
    except ImportError:
        return None
    h = ref.DipParameters.from_derived(model.derived).h()
    dt = model.default_dt
    k = K_C1

    @numba.njit(cache=False, fastmath=False, parallel=parallel)
    def loop(x, w, v, n_steps):  # pragma: no cover - compiled
        for i in numba.prange(x.shape[0]):  # paths are independent: whole paths per thread
            th1, d1, th2, d2 = x[i, 0], x[i, 1], x[i, 2], x[i, 3]
            for j in range(n_steps):
                t1 = -(k[0, 0] * th1 + k[0, 1] * d1 + k[0, 2] * th2 + k[0, 3] * d2) + v[j, i, 0]
                t2 = -(k[1, 0] * th1 + k[1, 1] * d1 + k[1, 2] * th2 + k[1, 3] * d2) + v[j, i, 1]
                c12 = np.cos(th1 - th2)
                s12 = np.sin(th1 - th2)
                r1 = t1 + h[5] * np.sin(th1) - h[3] * d2 * d2 * s12 - h[0] * np.cos(th1) * w[j, i]
                r2 = t2 + h[6] * np.sin(th2) + h[3] * d1 * d1 * s12 - h[1] * np.cos(th2) * w[j, i]
                det = h[2] * h[4] - (h[3] * c12) ** 2
                a1 = (h[4] * r1 - h[3] * c12 * r2) / det
                a2 = (h[2] * r2 - h[3] * c12 * r1) / det
                th1, d1, th2, d2 = th1 + dt * d1, d1 + dt * a1, th2 + dt * d2, d2 + dt * a2
            x[i, 0], x[i, 1], x[i, 2], x[i, 3] = th1, d1, th2, d2

    def run() -> None:
        rng = np.random.default_rng(0)
        x = np.zeros((n_paths, 4))
        block = 1000
        for start in range(0, n_steps, block):
            nb = min(block, n_steps - start)
            w = rng.normal(0.0, 0.4, (nb, n_paths)) / np.sqrt(dt)
            v = rng.normal(0.0, 0.5, (nb, n_paths, 2)) / np.sqrt(dt)
            loop(x, w, v, nb)

    loop(np.zeros((1, 4)), np.zeros((1, 1)), np.zeros((1, 1, 2)), 1)  # compile outside timing
    return run


def _model_case(name: str, n_paths: int, n_threads: int, decimated: bool,
                n_steps: int) -> tuple[Callable[[], None], int]:
    """The engine on ``name`` with its paper controller and noise; returns (run, path-steps)."""
    from .perturbations import WalkingBase

    model = load_model(name)
    dt = model.default_dt
    kw: dict[str, Any] = {}
    if name == "dip_platform":
        kw = {"perturbation": WhiteNoise(0.4), "control_rate": 1000.0 if decimated else None}
    elif name == "stance3d":
        from .analytic.stance3d import manifold_state
        from .models.stance3d import stance_geometry

        kw = {"initial_state": manifold_state(0.05, -0.05, stance_geometry(model)),
              "control_rate": 200.0 if decimated else None,
              "controller_params": {"disturbance_amplitude": 2.0}}
    elif name == "torso":
        kw = {"perturbation": WalkingBase(lateral=False), "initial_state": [0.3, -0.25, 0, 0],
              "control_rate": 100.0 if decimated else None}
        model = load_model("torso", self_rotation=False)
    sample = 100.0
    period = round(1.0 / (sample * dt))
    n_steps = max(period, (n_steps // period) * period)

    def run() -> None:
        simulate(model, None, duration=n_steps * dt, n_paths=n_paths, seed=1,
                 n_threads=n_threads, sample_rate=sample, progress=False, native=False, **kw)

    return run, n_steps * n_paths


def _stance3d_realtime(repeats: int, duration: float = 10.0) -> float:
    from .analytic.stance3d import manifold_state
    from .models.stance3d import stance_geometry

    model = load_model("stance3d")
    x0 = manifold_state(np.radians(5), -np.radians(5), stance_geometry(model))
    wall = _median_time(lambda: simulate(model, "manifold_pd", duration=duration,
                                         initial_state=x0, progress=False), repeats)
    return duration / wall


def _peak_rss(n_paths: int, duration: float) -> tuple[float, float]:
    """(peak resident MiB, trajectory MiB) of one DIP study in a fresh process."""
    import subprocess
    import sys

    # VmHWM, the high-water mark of this process's own memory: Linux keeps ru_maxrss across
    # exec, so it would report the (larger) parent this child was forked from
    code = (
        "import resource, posture_mj as pm;"
        "peak_kib = lambda: next((float(l.split()[1]) for l in open('/proc/self/status')"
        " if l.startswith('VmHWM:')), resource.getrusage(resource.RUSAGE_SELF).ru_maxrss);"
        f"t = pm.simulate('dip_platform', duration={duration}, n_paths={n_paths}, seed=1,"
        " perturbation=pm.perturbations.WhiteNoise(0.4), progress=False);"
        "peak = peak_kib();"
        "rec = sum(getattr(t, k).nbytes for k in ('qpos','qvel','ctrl','base_acc','base_pos',"
        "'state','forces'));"
        "print(peak, rec)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=900, check=True).stdout.split()
    return float(out[-2]) / 1024, float(out[-1]) / 2**20


def _memory(n_paths: int, duration: float) -> dict[str, float]:
    """Peak memory of a ``n_paths`` DIP study recorded at 100 Hz, measured at ``duration`` and
    twice that, extrapolated linearly to 100 s (the records grow with the samples)."""
    p1, r1 = _peak_rss(n_paths, duration)
    p2, r2 = _peak_rss(n_paths, 2 * duration)
    per_second = (r2 - r1) / duration  # the records grow linearly with the samples
    trajectory_100 = r1 + per_second * (100.0 - duration)
    # the peak is the fixed part (interpreter, model, batch, noise blocks) plus the records
    return {"paths": n_paths, "measured_durations_s": [duration, 2 * duration],
            "peak_rss_MiB": [p1, p2], "trajectory_MiB": [r1, r2],
            "estimated_peak_MiB_at_100s": max(p1 - r1, p2 - r2) + trajectory_100,
            "estimated_trajectory_MiB_at_100s": trajectory_100}


def _native_ratios(cases: dict[str, Any], n_paths: int, c: dict[str, float]) -> dict[str, float]:
    """The native path's ratios (issue #18's targets: one path <= 1.5 x raw MuJoCo; N paths
    <= 0.8 x the Python path and below the numpy Euler-Maruyama)."""
    def us(name: str) -> float | None:
        return cases.get(name, {}).get("us_per_path_step")

    one, many = us("(f) native (1 path)"), us(f"(f) native (N={n_paths}, control at physics rate)")
    many_1k = us(f"(f) native (N={n_paths}, control at 1 kHz)")
    py_one = us("(b) engine (1 path, Python path)")
    out: dict[str, float] = {}
    if py_one:
        out["engine 1 path (Python) / raw_mujoco"] = py_one / c["raw_mujoco"]
    if one and many and many_1k:
        out["native 1 path / raw_mujoco"] = one / c["raw_mujoco"]
        out["native / engine (Python path)"] = many / c["engine"]
        out["native 1 kHz / engine 1 kHz"] = many_1k / c["engine_1k"]
        out["native / numpy_em(solve)"] = many / c["numpy_em"]
        out["native / numpy_em(closed_form)"] = many / c["numpy_cf"]
        out["native / raw_packed"] = many / c["raw_packed"]
    if many and c.get("raw_native"):
        out["native / raw_native (its physics floor)"] = many / c["raw_native"]
        out["raw_native / engine (Python path)"] = c["raw_native"] / c["engine"]
    for rate, key in (("physics rate", "native / engine, paired"),
                      ("1 kHz", "native 1 kHz / engine 1 kHz, paired")):
        nat = cases.get(f"(f) native (N={n_paths}, control at {rate})", {})
        py = cases.get(f"(b) engine (N={n_paths}, control at {rate})", {})
        if nat.get("us_per_path_step_runs") and py.get("us_per_path_step_runs"):
            # the median of the rounds' ratios of two runs made back to back: a machine whose
            # speed drifts over minutes moves both alike
            out[key] = statistics.median(a / b for a, b in zip(
                nat["us_per_path_step_runs"], py["us_per_path_step_runs"], strict=True))
    return out


def _ia_cases(quick: bool, threads: int, echo: Callable[[str], None]) -> dict[str, Any]:
    """Seconds for one IA batch (9 rows) on the Python and the native path (one run each)."""
    duration = 2.0 if quick else 100.0
    runs = {"python": _ia_batch(duration, False, threads),
            "native": _ia_batch(duration, True, threads)}
    out: dict[str, Any] = {"duration_s": duration, "rows": 9}
    for k, fn in runs.items():  # one run each: the Python batch alone takes minutes
        if fn is not None:
            out[f"{k}_s"] = _median_time(fn, 1)
    if "native_s" in out:
        out["python / native"] = out["python_s"] / out["native_s"]
    echo(f"one IA batch (9 rows x {duration:g} s of base data): "
         + ", ".join(f"{k} {v:.2f} s" for k, v in out.items() if k.endswith("_s") and
                     k != "duration_s")
         + (f"; {out['python / native']:.1f} x faster natively" if "native_s" in out else ""))
    return out


def run_benchmarks(quick: bool = False, json_path: str | None = None,
                   n_threads: int | None = None, n_paths: int = 500,
                   echo: Callable[[str], None] = print) -> dict[str, Any]:
    """Run every case; print tables; optionally write JSON.  Returns the results."""
    model = load_model("dip_platform")
    threads = n_threads or os.cpu_count() or 1
    repeats = 1 if quick else 3
    steps = 100 if quick else 5000  # batched cases
    raw_steps = 2000 if quick else 100000
    naive_steps = 200 if quick else 5000
    cases: list[tuple[str, Callable[[], None] | None, int]] = [
        ("(a) raw_mujoco (1 model, C loop)", _raw_mujoco(model, raw_steps), raw_steps),
        (f"    raw_batch (N={n_paths} MjData, {threads} threads, open loop)",
         _raw_batch(model, n_paths, steps, threads), steps * n_paths),
        (f"    raw_packed (N={n_paths} as the engine packs them, open loop)",
         _raw_packed(model, n_paths, steps, threads), steps * n_paths),
        # each native case right after its Python-path peer: the paired ratios compare runs
        # made back to back (_native_ratios)
        (f"(b) engine (N={n_paths}, control at physics rate)",
         _engine(model, n_paths, steps, threads, None), steps * n_paths),
        (f"(f) native (N={n_paths}, control at physics rate)",
         _engine(model, n_paths, steps, threads, None, native=True), steps * n_paths),
        (f"(b) engine (N={n_paths}, control at 1 kHz)",
         _engine(model, n_paths, steps, threads, 1000.0), steps * n_paths),
        (f"(f) native (N={n_paths}, control at 1 kHz)",
         _engine(model, n_paths, steps, threads, 1000.0, native=True), steps * n_paths),
        ("(b) engine (1 path, Python path)", _engine(model, 1, raw_steps // 4, 1, None),
         raw_steps // 4),
        ("(f) native (1 path)", _engine(model, 1, raw_steps, 1, None, native=True), raw_steps),
        (f"    raw_native (N={n_paths}, the native layout open loop)",
         _raw_native(model, n_paths, steps, threads, _sample_every(model)), steps * n_paths),
        ("(c) naive_python (per-path mj_step loop)", _naive_python(model, naive_steps),
         naive_steps),
        (f"(d) numpy_em solve (N={n_paths}, the paper's way)",
         _numpy_em(model, n_paths, steps, "solve"), steps * n_paths),
        (f"(d) numpy_em closed_form (N={n_paths}, hand-optimised)",
         _numpy_em(model, n_paths, steps, "closed_form"), steps * n_paths),
        (f"(e) numba_em closed_form (N={n_paths}, 1 thread)", _numba_em(model, n_paths, steps),
         steps * n_paths),
        (f"(e) numba_em closed_form (N={n_paths}, parallel)",
         _numba_em(model, n_paths, steps, parallel=True), steps * n_paths),
    ]
    results: dict[str, Any] = {"machine": machine_info(), "n_paths": n_paths, "quick": quick,
                               "threads": threads, "repeats": repeats, "cases": {},
                               "models": {}}
    echo(f"posture-mj bench: us per path-step, median of {repeats} runs (peers: "
         f"{1 if quick else 2 * repeats + 1} interleaved rounds; "
         f"{'quick' if quick else 'full'}; {threads} threads)")
    echo("DIP on a platform, state_feedback + noise, against peers:")
    # repeats interleaved across the cases (round robin), so that every case samples the same
    # phases of a machine whose speed drifts: the ratios compare like with like
    runnable = [(name, fn, work) for name, fn, work in cases if fn is not None]
    for _, fn, _ in runnable:
        fn()  # warm up (allocations, caches, replicated-model compile)
    times: dict[str, list[float]] = {name: [] for name, _, _ in runnable}
    for _ in range(1 if quick else 2 * repeats + 1):  # 7 interleaved rounds in a full run
        for name, fn, _ in runnable:
            times[name].append(_median_time(fn, 1))
    for name, fn, work in cases:
        if fn is None:
            why = "numba not installed" if "numba" in name else "native plugin unavailable"
            results["cases"][name.strip()] = {"us_per_path_step": None, "note": why}
            echo(f"  {name:56s}   ({why})")
            continue
        us = 1e6 * statistics.median(times[name]) / work
        results["cases"][name.strip()] = {
            "us_per_path_step": us, "path_steps": work,
            "us_per_path_step_runs": [1e6 * t / work for t in times[name]]}
        echo(f"  {name:56s} {us:9.3f}")
    def label(case: str) -> str:  # "(b) engine (N=...)" -> "engine", "raw_batch (...)" -> ...
        words = case.split()
        return words[1] if words[0].startswith("(") else words[0]

    c = {label(k): v["us_per_path_step"] for k, v in results["cases"].items()
         if "1 kHz" not in k and "closed_form" not in k and "1 path" not in k
         and not k.startswith("(f)")}
    c["engine_1k"] = results["cases"][f"(b) engine (N={n_paths}, control at 1 kHz)"][
        "us_per_path_step"]
    c["numpy_cf"] = results["cases"][f"(d) numpy_em closed_form (N={n_paths}, hand-optimised)"][
        "us_per_path_step"]
    ratios = {
        "engine / raw_mujoco": c["engine"] / c["raw_mujoco"],
        "engine / raw_packed": c["engine"] / c["raw_packed"],
        "naive_python / engine": c["naive_python"] / c["engine"],
        "engine / numpy_em(solve)": c["engine"] / c["numpy_em"],
        "engine / numpy_em(closed_form)": c["engine"] / c["numpy_cf"],
        "engine 1 kHz / raw_mujoco": c["engine_1k"] / c["raw_mujoco"],
    }
    for label, key in (("1 thread", "numba_em"), ("parallel", "numba_par")):
        found = results["cases"].get(f"(e) numba_em closed_form (N={n_paths}, {label})", {})
        if found.get("us_per_path_step"):
            ratios[f"engine / {key}"] = c["engine"] / found["us_per_path_step"]
    ratios.update(_native_ratios(results["cases"], n_paths, c))
    results["ratios"] = ratios
    echo("ratios (same run):")
    for k, v in ratios.items():
        echo(f"  {k:40s} {v:8.2f}")

    results["ia_batch"] = _ia_cases(quick, threads, echo)

    echo("engine per model (paper controller and noise), us per path-step:")
    grid_n = (1, 8) if quick else (1, 64, 500)
    budget = {"dip_platform": 100 if quick else 3000, "stance3d": 20 if quick else 1000,
              "torso": 100 if quick else 3000}
    for name in ("dip_platform", "stance3d", "torso"):
        rows = {}
        for n in grid_n:
            for th in sorted({1, threads}):
                for dec in (False, True):
                    steps_n = budget[name] if n > 1 else 5 * budget[name]
                    fn, work = _model_case(name, n, th, dec, steps_n)
                    fn()
                    us = 1e6 * _median_time(fn, repeats) / work
                    key = f"N={n} threads={th} control={'decimated' if dec else 'physics'}"
                    rows[key] = us
                    echo(f"  {name:13s} {key:42s} {us:9.3f}")
        results["models"][name] = rows
    span = 2.0 if quick else 10.0
    rt = _stance3d_realtime(repeats, span)
    results["stance3d_single_path_times_real_time"] = {"duration_s": span, "factor": rt}
    echo(f"stance3d, 1 path, {span:g} s with manifold_pd at dt = 1 ms: {rt:.1f} x real time")
    mem = _memory(n_paths, 0.05 if quick else 4.0)
    results["memory"] = mem
    echo(f"memory, {n_paths} paths x 100 s recorded at 100 Hz: about "
         f"{mem['estimated_peak_MiB_at_100s']:.0f} MiB peak "
         f"({mem['estimated_trajectory_MiB_at_100s']:.0f} MiB of trajectory; measured "
         f"{mem['peak_rss_MiB'][0]:.0f} and {mem['peak_rss_MiB'][1]:.0f} MiB at "
         f"{mem['measured_durations_s'][0]:g} and {mem['measured_durations_s'][1]:g} s)")
    if json_path:
        path = Path(json_path)
        path.parent.mkdir(parents=True, exist_ok=True)
        write_text(path, json.dumps(results, indent=2) + "\n")  # atomic
        echo(f"wrote {path}")
    return results
