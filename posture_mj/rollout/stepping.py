"""How a lane's simulations are held and stepped.

A lane's paths live in ``n_sim`` simulations of ``R`` replicas each (:mod:`.packing`):

- :func:`open_simulations` holds them: one ``MjData`` (:class:`SingleSimulation`) for a lone
  simulation stepped every physics step, else a :class:`mujoco.batch.Batch`;
- :class:`StateRows` gives the lane per-path ``(n_rows, nq)`` / ``(n_rows, nv)`` states:
  live views of the simulations' rows where the memory allows, else copies refreshed before
  every control update and sample;
- a stepper advances the simulations from one event (sample or control update) to the next:
  :class:`EveryStep` (one physics step per event) or :class:`Segments` (several steps per
  event as one ``Batch.rollout`` in C, repeated step by step for a simulation in which MuJoCo
  warned, so that a diverging replica does not cut its neighbours' segment short).

Each stepper reads its inputs from a drive (:mod:`.inputs`) and skips the simulations in which
no path is left (:class:`~.status.PathStatus`).
"""

from __future__ import annotations

import copy
from typing import Any, Protocol

import mujoco
import mujoco.batch
import numpy as np

from ..errors import PostureError
from .status import PathStatus

#: The state of a simulation a rollout segment can be repeated from (the engine's models have
#: no activations, mocap bodies or user data; ``act`` is kept for models that do; the native
#: path adds ``plugin_state``).
_SNAPSHOT = ("time", "qpos", "qvel", "act", "qacc_warmstart")

#: Kinds of simulation holder (:func:`open_simulations`).
SIMULATION_KINDS = ("single", "batch")


class SingleSimulation:
    """What a lane uses of :class:`mujoco.batch.Batch` (``reset``, ``bind``, ``forward``,
    ``step``), for one simulation stepped at every physics step on the calling thread: one
    ``MjData`` and ``mj_step`` (which releases the GIL), without the batch's state-row copies
    and thread pool (a single stance3d path runs about 10% faster).  Bound fields are live
    ``(1, ...)`` views of the ``MjData``; ``mj_step`` computes what ``Batch.step`` computes
    (the same integration state, bit-identical trajectories: ``tests/test_stepping.py``).
    Controllers see it as ``SimState.batch``.
    """

    nsim = 1
    nthread = 1

    def __init__(self, model: mujoco.MjModel) -> None:
        self.model = model
        self.data = mujoco.MjData(model)

    def reset(self) -> None:
        mujoco.mj_resetData(self.model, self.data)
        mujoco.mj_forward(self.model, self.data)

    def bind(self, name: str) -> np.ndarray:
        field = getattr(self.data, name)
        if not isinstance(field, np.ndarray):
            raise PostureError(f"SingleSimulation binds array fields only, not {name!r}")
        return field[None]

    def forward(self) -> None:
        mujoco.mj_forward(self.model, self.data)

    def step(self, ids: Any = None) -> None:
        if ids is None or len(ids):
            mujoco.mj_step(self.model, self.data)

    def get_model(self, sim: int = 0) -> mujoco.MjModel:
        """A copy of the simulation's model (as :meth:`mujoco.batch.Batch.get_model`)."""
        self._check_sim(sim)
        return copy.copy(self.model)

    def get_data(self, sim: int = 0) -> mujoco.MjData:
        """A copy of the simulation's ``MjData`` (as :meth:`mujoco.batch.Batch.get_data`)."""
        self._check_sim(sim)
        return copy.copy(self.data)

    @staticmethod
    def _check_sim(sim: int) -> None:
        if sim != 0:
            raise PostureError(f"a SingleSimulation has simulation 0 only, not {sim}")


Simulations = mujoco.batch.Batch | SingleSimulation


def choose_simulations(nsim: int, seg: int) -> str:
    """``"single"`` (one ``MjData``) for one simulation stepped every physics step, else
    ``"batch"``."""
    return "single" if nsim == 1 and seg == 1 else "batch"


def open_simulations(mjm: mujoco.MjModel, nsim: int, n_threads: int, kind: str) -> Simulations:
    """``nsim`` simulations of ``mjm``, reset: a :class:`SingleSimulation` (``kind="single"``,
    one simulation only) or a batch of ``min(n_threads, nsim)`` threads."""
    if kind == "single":
        if nsim != 1:
            raise PostureError(f"one MjData holds one simulation, not {nsim}")
        sims: Simulations = SingleSimulation(mjm)
    else:
        sims = mujoco.batch.Batch(mjm, nsim=nsim, nthread=int(min(n_threads, nsim)))
    sims.reset()
    return sims


def warning_stats(sims: Simulations, sim: int) -> list[tuple[int, int]]:
    """``(lastinfo, number)`` per MuJoCo warning kind of simulation ``sim``."""
    if isinstance(sims, SingleSimulation):
        return [(int(w.lastinfo), int(w.number)) for w in sims.data.warning]
    return [(int(a), int(b)) for a, b in sims.warning[sim]]


def clear_warnings(sims: Simulations, sim: int) -> None:
    """Zero the warning counters of simulation ``sim`` (MuJoCo reports each kind once)."""
    if isinstance(sims, SingleSimulation):
        for w in sims.data.warning:
            w.number, w.lastinfo = 0, 0
    else:
        sims.warning[sim] = 0


class StateRows:
    """The lane's per-path states over its simulations' rows.

    ``q3``/``v3`` are live ``(n_sim, R, nq/nv)`` views of the simulations' state; ``qpos`` /
    ``qvel`` are ``(n_rows, ...)`` per-path arrays: live views too with one path per
    simulation or one simulation, else copies that :meth:`refresh` updates.
    """

    def __init__(self, sims: Simulations, nsim: int, replicas: int,
                 home: tuple[np.ndarray, np.ndarray]) -> None:
        qpos, qvel = sims.bind("qpos"), sims.bind("qvel")
        self.q3 = qpos.reshape(nsim, replicas, -1)
        self.v3 = qvel.reshape(nsim, replicas, -1)
        self.replicas = replicas
        self.home_q, self.home_v = home
        n_rows = nsim * replicas
        self.live = replicas == 1 or nsim == 1
        if self.live:
            self.qpos, self.qvel = self.q3.reshape(n_rows, -1), self.v3.reshape(n_rows, -1)
            if not (np.shares_memory(self.qpos, self.q3) and np.shares_memory(self.qvel, self.v3)):
                raise PostureError("internal: the batch's state rows are not contiguous")
        else:
            self.qpos, self.qvel = np.empty((n_rows, self.q3.shape[2])), np.empty(
                (n_rows, self.v3.shape[2]))

    def write(self, qpos0: np.ndarray, qvel0: np.ndarray) -> None:
        """Initial states of the paths; padding replicas at home."""
        pad = self.q3.shape[0] * self.replicas - len(qpos0)
        self.q3[...] = np.concatenate([qpos0, np.repeat(self.home_q, pad, 0)]).reshape(
            self.q3.shape)
        self.v3[...] = np.concatenate([qvel0, np.repeat(self.home_v, pad, 0)]).reshape(
            self.v3.shape)

    def refresh(self) -> None:
        """Copy the simulations' states into the per-path arrays (copies only)."""
        if not self.live:
            np.copyto(self.qpos.reshape(self.q3.shape), self.q3)
            np.copyto(self.qvel.reshape(self.v3.shape), self.v3)

    def park(self, row: int) -> None:
        """Put the replica of path row ``row`` at home (a stopped path)."""
        r = self.replicas
        self.q3[row // r, row % r] = self.home_q[0]
        self.v3[row // r, row % r] = self.home_v[0]


class Drive(Protocol):
    """What a stepper needs of a lane's inputs (:mod:`.inputs`)."""

    control_spec: int
    rows3: np.ndarray | None  # None: nothing to feed (all three)
    seg_control: np.ndarray | None
    seg_rows: np.ndarray | None

    def step(self, j: int) -> None: ...

    def segment(self, j: int, seg: int) -> None: ...


class EveryStep:
    """One physics step per event: the drive writes step ``j``'s inputs, then ``mj_step`` /
    ``Batch.step`` of the simulations that still carry a path."""

    def __init__(self, sims: Simulations, drive: Drive, status: PathStatus) -> None:
        self.sims, self.drive, self.status = sims, drive, status

    def advance(self, j: int) -> None:
        self.drive.step(j)
        stepping = self.status.stepping
        if stepping is None:
            self.sims.step()
        elif len(stepping):
            self.sims.step(stepping)


class Segments:
    """``seg`` physics steps per event as one ``Batch.rollout`` in C.

    A rollout stops a simulation whose warning counters rise (a diverging replica); such a
    simulation is stepped again from its saved state one step at a time, as at the physics
    rate, so its other replicas continue unaffected and every layout gives the same numbers.
    ``redone`` counts those repeated simulation segments.
    """

    def __init__(self, sims: Simulations, drive: Drive, status: PathStatus, seg: int,
                 dt: float, extra: tuple[str, ...] = ()) -> None:
        self.sims, self.drive, self.status, self.seg, self.dt = sims, drive, status, seg, dt
        self.sim_time = sims.bind("time")
        #: ``extra``: further state to restore (``plugin_state`` of the native path).
        self.snapshot = {f: sims.bind(f) for f in _SNAPSHOT + tuple(extra)}
        self.saved = {f: np.empty_like(a) for f, a in self.snapshot.items()}
        self.all_sims = np.arange(sims.nsim)
        self.redone = 0

    def advance(self, j: int) -> None:
        stepping, seg, drive = self.status.stepping, self.seg, self.drive
        if stepping is not None and not len(stepping):
            return
        drive.segment(j, seg)
        for f, a in self.snapshot.items():
            np.copyto(self.saved[f], a)
        control = drive.seg_control  # None: a drive with nothing to feed (the native plugin
        if control is not None and stepping is not None:  # writes every force itself)
            control = control[stepping]
        self.sims.rollout(seg, control=control, record=(), ids=stepping,
                          control_spec=int(drive.control_spec))
        sims = self.all_sims if stepping is None else stepping
        late = self.sim_time[sims] < self.saved["time"][sims] + (seg - 0.5) * self.dt
        for sim in sims[late]:
            self._redo(int(sim))

    def _redo(self, sim: int) -> None:
        """Step simulation ``sim`` through the segment again from its saved state."""
        self.redone += 1
        for f, a in self.snapshot.items():
            a[sim] = self.saved[f][sim]
        for k in range(self.seg):
            if self.drive.seg_rows is not None:
                self.drive.rows3[sim] = self.drive.seg_rows[sim, k]
            self.sims.step([sim])
