"""posture-mj: MuJoCo models and batched controller plugins for standing-balance research.

Quick use::

    import posture_mj as pm
    model = pm.load_model("dip_platform")
    traj = pm.simulate(model, "state_feedback", duration=10, n_paths=100,
                       perturbation=pm.perturbations.WhiteNoise(0.4), seed=1)
    traj.column("theta1")      # (100, 1000) absolute leg angle, rad
"""

from __future__ import annotations

__version__ = "0.1.0"

from . import controllers, perturbations  # noqa: E402
from .engine import simulate  # noqa: E402
from .errors import PostureError  # noqa: E402
from .models import PostureModel, available_models, load_model  # noqa: E402
from .trajectory import Trajectory  # noqa: E402

__all__ = [
    "PostureError",
    "PostureModel",
    "Trajectory",
    "available_models",
    "controllers",
    "load_model",
    "perturbations",
    "simulate",
]
