#!/usr/bin/env python
"""Rendering speed per OpenGL backend: frames per second at 640 x 480 (default).

Usage: python scripts/bench_render.py [--frames 60] [--width 640 --height 480]
       [--model dip_platform] [--backend egl --backend osmesa] [--json out/bench_render.json]

Each backend runs in its own process (the backend is fixed when mujoco is imported).  Per
backend it reports frames per second of ``PostureRenderer.render`` at quality ``fast`` with and
without overlays and at quality ``high`` with overlays, and of the whole ``save_video`` (fast:
resampling, rendering, overlays, H.264 encoding).  CPU time per frame (all threads of the
process) is printed too: it is the steadier figure on a shared machine.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def child(args: argparse.Namespace) -> dict:
    from posture_mj.render_backend import mujoco_backend, select_backend

    select_backend(args.backend[0])
    import posture_mj as pm
    from posture_mj import render

    model = pm.load_model(args.model)
    duration = args.frames / 30.0
    traj = pm.simulate(model, duration=duration, n_paths=1, seed=1,
                       perturbation=render.default_perturbation(model), progress=False)
    q = render.resample_qpos(model, traj, 0, render.frame_times(0.0, duration, 30.0))
    out: dict = {"backend": mujoco_backend(), "model": args.model,
                 "size": f"{args.width}x{args.height}", "frames": len(q)}
    cases = (("fast_overlays", "fast", True), ("fast_plain", "fast", False),
             ("high_overlays", "high", True))
    for key, quality, overlays in cases:
        with render.PostureRenderer(model, width=args.width, height=args.height,
                                    overlays=overlays, quality=quality) as r:
            r.render(q[0], time=0.0)
            start, cpu = time.perf_counter(), time.process_time()
            for i, qi in enumerate(q):
                r.render(qi, time=i / 30.0)
            out[key] = len(q) / (time.perf_counter() - start)
            out[key + "_cpu_ms"] = 1e3 * (time.process_time() - cpu) / len(q)
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        render.save_video(traj, Path(tmp) / "bench.mp4", 0, width=args.width,
                          height=args.height, fps=30.0)
        out["save_video_fps"] = len(q) / (time.perf_counter() - start)
    return out


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--backend", action="append", default=None,
                   help="egl or osmesa (repeatable; default both)")
    p.add_argument("--frames", type=int, default=60, help="frames per measurement (60)")
    p.add_argument("--width", type=int, default=640)
    p.add_argument("--height", type=int, default=480)
    p.add_argument("--model", default="dip_platform")
    p.add_argument("--json", default=None, help="write the results to this JSON file")
    p.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.child:
        print(json.dumps(child(args)))
        return 0
    results = []
    for backend in args.backend or ["egl", "osmesa"]:
        cmd = [sys.executable, __file__, "--child", "--backend", backend, "--frames",
               str(args.frames), "--width", str(args.width), "--height", str(args.height),
               "--model", args.model]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            print(f"{backend}: failed: {proc.stderr.strip().splitlines()[-1]}")
            continue
        results.append(json.loads(proc.stdout.strip().splitlines()[-1]))
    print(f"frames per second ({args.model}, {args.width}x{args.height}, {args.frames} "
          f"frames; CPU ms per frame in brackets, all threads)")
    print(f"{'backend':8s} {'fast+overlays':>20s} {'fast plain':>20s} {'high+overlays':>20s} "
          f"{'save_video fast':>16s}")
    for r in results:
        cells = [f"{r[k]:6.1f} ({r[k + '_cpu_ms']:5.0f} ms)"
                 for k in ("fast_overlays", "fast_plain", "high_overlays")]
        print(f"{r['backend']:8s} " + " ".join(f"{c:>20s}" for c in cells)
              + f" {r['save_video_fps']:16.1f}")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(results, indent=2) + "\n")
    return 0 if results else 1


if __name__ == "__main__":
    sys.exit(main())
