"""Rollout benchmarks: microseconds per path-step against the peers a user would otherwise use.

A *path-step* is one path advanced by one physics step.  All cases run in one process, one run,
on the same machine, so their ratios are meaningful even on a noisy machine; each figure is the
median of ``repeats`` runs.

Cases (DIP on a platform, ``state_feedback`` with K of (C-1), sigma_w = 0.4, sigma_v = 0.5):

(a) ``raw_mujoco``: open-loop MuJoCo stepping of the single model in C (``mujoco.rollout``),
    the floor of per-model stepping; ``raw_batch`` the same for N models in one
    ``mujoco.batch.Batch`` on all threads;
(b) ``engine``: :func:`posture_mj.simulate` with N paths, control at the physics rate and at
    1 kHz (noise always per physics step);
(c) ``naive_python``: a per-path Python loop of ``mj_step`` with numpy feedback and noise, as a
    MuJoCo user would write it;
(d) ``numpy_em``: the paper's vectorised Euler-Maruyama of (A-6) over the same N paths, with
    ``np.linalg.solve`` on each 2x2 system (``solve``) and with the explicit inverse
    (``closed_form``, hand-optimised).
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
from .engine import simulate, versions
from .models import load_model
from .perturbations import WhiteNoise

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
            control_rate: float | None) -> Callable[[], None]:
    duration = n_steps * model.default_dt

    def run() -> None:
        simulate(model, "state_feedback", duration=duration, n_paths=n_paths, seed=1,
                 perturbation=WhiteNoise(0.4), n_threads=n_threads, control_rate=control_rate,
                 sample_rate=100.0, progress=False)

    return run


def machine_info() -> dict[str, Any]:
    return {
        "cpus": os.cpu_count(),
        "machine": platform.machine(),
        "processor": platform.processor(),
        "platform": platform.platform(),
        **versions(),
    }


def run_benchmarks(quick: bool = False, json_path: str | None = None,
                   n_threads: int | None = None, n_paths: int = 500,
                   echo: Callable[[str], None] = print) -> dict[str, Any]:
    """Run every case; print a table; optionally write JSON.  Returns the results."""
    model = load_model("dip_platform")
    threads = n_threads or os.cpu_count() or 1
    repeats = 3
    steps = 1000 if quick else 5000  # batched cases
    raw_steps = 20000 if quick else 100000
    naive_steps = 1000 if quick else 5000
    cases: list[tuple[str, Callable[[], None], int]] = [
        ("raw_mujoco (1 model, C loop)", _raw_mujoco(model, raw_steps), raw_steps),
        (f"raw_batch (N={n_paths}, {threads} threads, open loop)",
         _raw_batch(model, n_paths, steps, threads), steps * n_paths),
        (f"engine (N={n_paths}, control at physics rate)",
         _engine(model, n_paths, steps, threads, None), steps * n_paths),
        (f"engine (N={n_paths}, control at 1 kHz)",
         _engine(model, n_paths, steps, threads, 1000.0), steps * n_paths),
        ("naive_python (per-path mj_step loop)", _naive_python(model, naive_steps), naive_steps),
        (f"numpy_em solve (N={n_paths}, paper's way)",
         _numpy_em(model, n_paths, steps, "solve"), steps * n_paths),
        (f"numpy_em closed_form (N={n_paths}, hand-optimised)",
         _numpy_em(model, n_paths, steps, "closed_form"), steps * n_paths),
    ]
    results: dict[str, Any] = {"machine": machine_info(), "n_paths": n_paths,
                               "threads": threads, "repeats": repeats, "cases": {}}
    echo(f"posture-mj bench: us per path-step, median of {repeats} "
         f"({'quick' if quick else 'full'}; {threads} threads)")
    for name, fn, work in cases:
        fn()  # warm up (allocations, caches)
        t = _median_time(fn, repeats)
        us = 1e6 * t / work
        results["cases"][name] = {"us_per_path_step": us, "path_steps": work}
        echo(f"  {name:52s} {us:9.3f}")
    c = {k.split(" ")[0] + (" 1k" if "1 kHz" in k else "") + (" cf" if "closed" in k else ""): v[
        "us_per_path_step"] for k, v in results["cases"].items()}
    ratios = {
        "engine / raw_mujoco": c["engine"] / c["raw_mujoco"],
        "engine / raw_batch": c["engine"] / c["raw_batch"],
        "naive_python / engine": c["naive_python"] / c["engine"],
        "engine / numpy_em(solve)": c["engine"] / c["numpy_em"],
        "engine / numpy_em(closed_form)": c["engine"] / c["numpy_em cf"],
        "engine 1kHz / raw_mujoco": c["engine 1k"] / c["raw_mujoco"],
    }
    results["ratios"] = ratios
    echo("ratios (same run):")
    for k, v in ratios.items():
        echo(f"  {k:40s} {v:8.2f}")
    if json_path:
        path = Path(json_path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(results, indent=2) + "\n")
        echo(f"wrote {path}")
    return results
