"""``posture-mj identify direct|indirect TRAJECTORY.npz``: gains from recorded closed loops.

Prints the gain matrix of each path (rows: forces, columns: states) and, with ``--json``,
writes the estimates as JSON (``-`` for standard output).  The indirect approach starts from
``--initial`` (a JSON matrix) or, by default, from the path's direct-approach estimate.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from ..errors import PostureError


def add_parser(sub: Any) -> argparse.ArgumentParser:
    """Add the ``identify`` subcommand to the CLI's subparsers."""
    p = sub.add_parser("identify", help="identify feedback gains from a trajectory .npz "
                                        "(direct or indirect approach)")
    p.add_argument("method", choices=["direct", "indirect"],
                   help="direct: K = -T X^+ per path; indirect: minimise cost (6)")
    p.add_argument("trajectory", help="trajectory .npz written by posture-mj simulate")
    p.add_argument("--path", type=int, default=None,
                   help="row of the trajectory (direct: all; indirect: 0)")
    p.add_argument("--initial", default=None,
                   help="indirect: initial gains, JSON matrix (default: the direct estimate)")
    p.add_argument("--no-velocities", action="store_true",
                   help="indirect: leave the velocities out of cost (6)")
    p.add_argument("--no-torques", action="store_true",
                   help="indirect: leave the torques out of cost (6)")
    p.add_argument("--max-batches", type=int, default=60,
                   help="indirect: budget of batch simulations (60)")
    p.add_argument("--json", default=None, metavar="FILE",
                   help="write the estimates as JSON to FILE ('-': standard output)")
    p.set_defaults(func=run)
    return p


def _matrix(k: Any, rows: tuple[str, ...], cols: tuple[str, ...]) -> str:
    head = " " * 6 + "".join(f"{c:>12s}" for c in cols)
    lines = [head] + [f"{r:6s}" + "".join(f"{v:12.4f}" for v in row)
                      for r, row in zip(rows, k, strict=True)]
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from ..trajectory import Trajectory
    from .direct import direct_gains

    traj = Trajectory.load(args.trajectory)
    out: dict[str, Any] = {"method": args.method, "trajectory": args.trajectory,
                           "state_names": list(traj.state_names),
                           "force_names": list(traj.force_names), "paths": []}
    if args.method == "direct":
        rows = None if args.path is None else [args.path]
        res = direct_gains(traj, paths=rows)
        for p, k in zip(res.paths, res.gains, strict=True):
            out["paths"].append({"path": int(p), "gains": k.tolist()})
        if len(res.gains) > 1:
            out["mean"] = res.mean().tolist()
            out["sd"] = res.std().tolist()
    else:
        from .indirect import CostOptions, IndirectProblem, indirect_gains

        row = 0 if args.path is None else args.path
        if args.initial is not None:
            try:
                k0 = np.array(json.loads(args.initial), dtype=float)
            except (json.JSONDecodeError, TypeError, ValueError):
                raise PostureError(f"--initial must be a JSON matrix, got {args.initial!r}") \
                    from None
        else:
            k0 = direct_gains(traj, paths=[row]).gains[0]
        prob = IndirectProblem(traj, row, options=CostOptions(
            velocities=not args.no_velocities, torques=not args.no_torques))
        res = indirect_gains(prob, k0, max_batches=args.max_batches)
        out["paths"].append({"path": int(traj.paths[row]), "gains": res.gains.tolist(),
                             "initial_gains": k0.tolist(), "cost": res.cost,
                             "initial_cost": res.initial_cost, "t_end": res.t_end,
                             "stop_reason": res.stop_reason, "success": res.success,
                             "message": res.message, "n_batches": res.n_batches})
    if args.json != "-":
        for e in out["paths"]:
            print(f"{args.method} approach, path {e['path']}:")
            print(_matrix(np.array(e["gains"]), traj.force_names, traj.state_names))
        if "mean" in out:
            print(f"mean over {len(out['paths'])} paths:")
            print(_matrix(np.array(out["mean"]), traj.force_names, traj.state_names))
    if args.json is not None:
        text = json.dumps(out, indent=2) + "\n"
        if args.json == "-":
            sys.stdout.write(text)
        else:
            from pathlib import Path

            Path(args.json).write_text(text)
    return 0
