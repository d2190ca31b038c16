#!/usr/bin/env python
"""Render the model-card preview images ``models/<name>.png`` (side and front cameras).

Usage: MUJOCO_GL=egl python scripts/make_previews.py [MODEL ...]
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import mediapy  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

import posture_mj as pm  # noqa: E402
from posture_mj.analytic.stance3d import manifold_state  # noqa: E402
from posture_mj.models.stance3d import stance_geometry  # noqa: E402

#: A slightly swayed pose per model so the joints are visible (paper state).
POSES = {"dip_platform": lambda model: [0.08, 0.0, 0.15, 0.0],
         "torso": lambda model: [0.25, 0.15, 0.4, 0.0, 0.0, 0.0],  # theta fwd, psi right, phi
         # on the closed chain's manifold: alpha_l = 8 deg forward, beta_bar_l = 8 deg
         "stance3d": lambda model: manifold_state(0.14, 0.14, stance_geometry(model))}


def preview(name: str, out: Path) -> Path:
    model = pm.load_model(name)
    m = model.mjmodel
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "home"))
    if name in POSES:
        q, _ = model.coordinates.joint_state(np.array(POSES[name](model)))
        d.qpos[model.coordinates.qpos_ids] = q
    mujoco.mj_forward(m, d)
    with mujoco.Renderer(m, 480, 480) as renderer:
        frames = []
        for cam in ("side", "front"):
            renderer.update_scene(d, camera=cam)
            frames.append(renderer.render())
    path = out / f"{name}.png"
    mediapy.write_image(path, np.concatenate(frames, axis=1))
    return path


if __name__ == "__main__":
    names = sys.argv[1:] or pm.available_models()
    root = Path(__file__).resolve().parents[1] / "models"
    for n in names:
        print("wrote", preview(n, root))
