"""A lane's inputs: held controls plus a block of additive controls, and how they reach MuJoCo.

:class:`ControlInputs` holds the controller's output (``held``, zero-order hold between control
updates) and, per block of physics steps, the additive controls drawn at once: the prescribed
base accelerations times :attr:`PrescribedBase.scale` (platform stream) and the controller's
white noise ``B xi`` (controller stream).  Step ``j`` of the block applies
``ctrl = held + add[j]``.

Two drives apply them, chosen once per lane:

- :class:`ActuatorDrive`: through ``ctrl`` and MuJoCo's actuation stage;
- :class:`JointForceDrive`: for plain joint motors (:func:`.packing.direct_joint_forces`),
  the generalised forces ``gear * ctrl`` written into ``qfrc_applied`` with the actuation
  stage off (the same products MuJoCo forms).  With gear 1 on every joint actuator (the base
  columns of ``held`` are zero) ``held + gear add`` equals ``gear (held + add)`` exactly, so
  the block is scaled to forces once per block and a step costs one add (``prescale``).
"""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import numpy as np

from ..controllers import Controller
from ..errors import PostureError
from ..models import PostureModel
from ..perturbations import Perturbation
from . import streams
from .linalg import apply_matrix, columns
from .packing import DirectForces
from .status import HUGE


class ControlInputs:
    """Held controls ``(n_rows, nu)`` and the additive block ``(block, n_rows, nu)`` of a
    lane's ``n`` paths (``n_rows - n`` padding replicas get none)."""

    def __init__(self, model: PostureModel, controller: Controller, dt: float,
                 perturbation: Perturbation | None, seed: int, path_ids: np.ndarray,
                 block: int, nsim: int, replicas: int, noise_in_step: bool = False,
                 platform_in_step: bool = False) -> None:
        self.model, self.dt, self.perturbation = model, dt, perturbation
        self.path_ids = path_ids
        n, n_rows, nu = len(path_ids), nsim * replicas, model.mjmodel.nu
        self.n = n
        base = model.base
        self.base_cols = columns(base.actuator_ids)
        self.joint_cols = columns(model.joint_actuators)
        self.noise_b = noise_matrix(controller, dt, len(model.joint_actuators))
        #: The native plugin draws the controller noise itself (``noise_b`` goes into its
        #: state; :class:`.nativepath.NativeDrive`): nothing to draw here.
        self.noise_in_step = noise_in_step and self.noise_b is not None
        #: The plugin draws the platform's white noise too: the lane reads each sample's base
        #: acceleration back into ``acc`` and ``add`` (:meth:`platform_sample`).
        self.platform_in_step = platform_in_step and perturbation is not None
        self.platform_streams = streams.PathStreams(seed, path_ids, streams.PLATFORM)
        self.ctrl_streams = streams.PathStreams(seed, path_ids, streams.CONTROLLER)
        self.add = np.zeros((block, n_rows, nu))
        self.acc = np.zeros((block, n, base.n))
        self.held = np.zeros((n_rows, nu))
        self.add4 = self.add.reshape(block, nsim, replicas, nu)
        self.held3 = self.held.reshape(nsim, replicas, nu)
        self.bounded = _bound_check(self.held.reshape(-1))

    def draw(self, start: int, nb: int, dead: np.ndarray | None) -> None:
        """Base accelerations and controller noise of steps ``start .. start + nb - 1``
        (rows ``dead`` get none)."""
        # every block writes the same columns of the same rows (base columns with a
        # perturbation, joint columns with noise drawn here, the lane's rows); the others
        # and the padding rows are never written: they stay zero without zeroing the block
        n, add = self.n, self.add
        if self.perturbation is not None and not self.platform_in_step:
            base = self.model.base
            t_block = (start + np.arange(nb)) * self.dt
            self.acc[:nb] = self.perturbation.acceleration(
                t_block, self.dt, base.names, self.platform_streams, self.path_ids)
            if not np.isfinite(self.acc[:nb]).all():
                self._blame_perturbation(t_block)
            self._base_controls(slice(0, nb), self.acc[:nb])
        if self.noise_b is not None and not self.noise_in_step:
            xi = self.ctrl_streams.standard_normal(nb, self.noise_b.shape[1])
            if isinstance(self.joint_cols, slice):  # straight into the (zeroed) joint columns
                apply_matrix(xi, self.noise_b, out=add[:nb, :n, self.joint_cols])
            else:
                add[:nb, :n, self.joint_cols] = apply_matrix(xi, self.noise_b)
        if dead is not None:
            add[:nb, dead] = 0.0

    def platform_sample(self, j: int, acc: np.ndarray) -> None:
        """Step ``j``'s base accelerations drawn in the step (``(n_rows, n_base)``) as the
        block would hold them: ``acc[j]`` and the base controls in ``add[j]``."""
        self.acc[j] = acc[:self.n]
        self._base_controls(j, self.acc[j])

    def _base_controls(self, steps: int | slice, acc: np.ndarray) -> None:
        """``add[steps]``'s base columns: ``PrescribedBase.controls`` of ``acc``."""
        base, rows = self.model.base, slice(0, self.n)
        if isinstance(self.base_cols, slice):  # straight into the block
            np.multiply(acc, base.scale, out=self.add[steps, rows, self.base_cols])
        else:
            self.add[steps, rows, self.base_cols] = base.controls(acc)

    def _blame_perturbation(self, t_block: np.ndarray) -> None:
        bad = ~np.isfinite(self.acc[:len(t_block)]).all(axis=(1, 2))
        t = float(t_block[int(np.argmax(bad))])
        raise PostureError(f"perturbation {self.perturbation!r} gives a non-finite base "
                           f"acceleration at t = {t:.6g} s; check its parameters")

    def check_output(self, u: object, name: str) -> np.ndarray:
        """A controller's output as ``(n, n_joint_actuators)`` floats, or one clear error."""
        want = (self.n, len(self.model.joint_actuators))
        a = np.asarray(u)
        if a.shape != want or a.dtype.kind not in "fiu":
            names = ", ".join(self.model.actuator_names[i] for i in self.model.joint_actuators)
            raise PostureError(
                f"controller {name!r} returned controls of shape {a.shape} and dtype {a.dtype}; "
                f"expected floats of shape {want}: one row per path, one column per joint "
                f"actuator ({names})")
        return a.astype(float, copy=False)

    def park(self, dead: np.ndarray) -> None:
        """No controls, noise or base motion for the rows ``dead``."""
        self.held[dead] = 0.0
        self.add[:, dead] = 0.0


def noise_matrix(controller: Controller, dt: float, n_joint: int) -> np.ndarray | None:
    """The controller's noise matrix ``B`` (``(n_joint, k)``), None when it has none."""
    noise_b = controller.noise_matrix(dt)
    if noise_b is None:
        return None
    noise_b = np.asarray(noise_b, dtype=float)
    if noise_b.ndim != 2 or noise_b.shape[0] != n_joint:
        raise PostureError(f"controller noise matrix must have {n_joint} rows")
    return noise_b if noise_b.any() else None


def _bound_check(u: np.ndarray) -> Callable[[], bool]:
    """A test that every entry of ``u`` is finite and below ``HUGE``: one dot product (NaN,
    inf and |u| >= HUGE all fail it), which OpenBLAS runs on this thread up to 10000 entries;
    beyond that max/min (BLAS threads would spin on the cores MuJoCo steps on)."""
    if u.size <= 10000:
        return lambda: bool(np.dot(u, u) < HUGE * HUGE)
    return lambda: bool(u.max() < HUGE and u.min() > -HUGE)


class ActuatorDrive:
    """Controls through MuJoCo's actuators: ``ctrl = held + add[j]``."""

    control_spec = int(mujoco.mjtState.mjSTATE_CTRL)

    def __init__(self, sims: object, inputs: ControlInputs, seg: int) -> None:
        self.inputs = inputs
        nsim, replicas, nu = inputs.held3.shape
        #: ``(n_sim, R, nu)`` live inputs of the simulations.
        self.rows3 = sims.bind("ctrl").reshape(nsim, replicas, nu)  # type: ignore[attr-defined]
        #: One segment's controls: ``(n_sim, seg, R, nu)`` and as ``Batch.rollout`` takes them.
        self.seg_rows = np.zeros((nsim, seg, replicas, nu))
        self.seg_control = self.seg_rows.reshape(nsim, seg, replicas * nu)

    def prepare(self, nb: int) -> None:
        """After a block is drawn (nothing to prepare)."""

    def park(self, dead: np.ndarray) -> None:
        """After rows ended (nothing of their own to clear)."""

    def step(self, j: int) -> None:
        np.add(self.inputs.add4[j], self.inputs.held3, out=self.rows3)

    def segment(self, j: int, seg: int) -> None:
        inputs = self.inputs
        np.add(inputs.add4[j:j + seg].transpose(1, 0, 2, 3), inputs.held3[:, None],
               out=self.seg_rows)


class JointForceDrive:
    """Plain joint motors as generalised forces ``gear * ctrl`` in ``qfrc_applied`` (MuJoCo's
    actuation stage off); ``prescale`` (None: when every joint actuator has gear 1) scales
    the block once instead of every step."""

    control_spec = int(mujoco.mjtState.mjSTATE_QFRC_APPLIED)

    def __init__(self, sims: object, inputs: ControlInputs, seg: int, direct: DirectForces,
                 joint_actuators: np.ndarray, prescale: bool | None = None) -> None:
        self.inputs = inputs
        self.dofs, self.gear = direct
        nsim, replicas, nu = inputs.held3.shape
        qfrc = sims.bind("qfrc_applied")  # type: ignore[attr-defined]
        nv = qfrc.shape[1] // replicas
        self.rows3 = qfrc.reshape(nsim, replicas, nv)
        self.target = self.rows3[..., self.dofs]
        self.seg_control = np.zeros((nsim, seg, replicas * nv))
        self.seg_rows = self.seg_control.reshape(nsim, seg, replicas, nv)
        if prescale is None:
            prescale = bool((self.gear[joint_actuators] == 1.0).all())
        self.prescaled = prescale
        if prescale:  # the block in forces
            self.add_f = np.zeros_like(inputs.add)
            self.add_f4 = self.add_f.reshape(inputs.add4.shape)
            self.seg_target = self.seg_rows[..., self.dofs]
        else:  # one step's / one segment's controls, then times gear
            self.c_step = np.zeros((nsim, replicas, nu))
            self.seg_ctrl = np.zeros((nsim, seg, replicas, nu))

    def prepare(self, nb: int) -> None:
        if self.prescaled:
            np.multiply(self.inputs.add[:nb], self.gear, out=self.add_f[:nb])

    def park(self, dead: np.ndarray) -> None:
        if self.prescaled:
            self.add_f[:, dead] = 0.0

    def step(self, j: int) -> None:
        if self.prescaled:
            np.add(self.add_f4[j], self.inputs.held3, out=self.target)
        else:
            np.add(self.inputs.add4[j], self.inputs.held3, out=self.c_step)
            np.multiply(self.c_step, self.gear, out=self.target)

    def segment(self, j: int, seg: int) -> None:
        held3 = self.inputs.held3[:, None]
        if self.prescaled:
            np.add(self.add_f4[j:j + seg].transpose(1, 0, 2, 3), held3, out=self.seg_target)
        else:
            np.add(self.inputs.add4[j:j + seg].transpose(1, 0, 2, 3), held3, out=self.seg_ctrl)
            np.multiply(self.seg_ctrl, self.gear, out=self.seg_rows[..., self.dofs])
