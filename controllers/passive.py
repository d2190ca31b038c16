"""``passive``: zero joint torques, the uncontrolled plant (base motion still prescribed)."""

from __future__ import annotations

import numpy as np

from posture_mj.controllers import Controller, SimState, register


@register("passive")
class Passive(Controller):
    """Applies no joint torque; useful to check the plant and its prescribed base alone."""

    name = "passive"

    def __call__(self, t: float, state: SimState) -> np.ndarray:
        return np.zeros((state.qpos.shape[0], self.n_controls))
