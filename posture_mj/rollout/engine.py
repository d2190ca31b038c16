"""Batched headless rollouts: :func:`simulate`, a short recipe over :mod:`posture_mj.rollout`.

1. the arguments are checked into a :class:`~.request.RolloutRequest` (:mod:`.request`);
2. the paths are split into lanes (:mod:`.lane`), each with its own simulations, controller
   instance and per-path random streams, run concurrently (:func:`~.lane.run_lanes`) while
   MuJoCo's warnings are captured (:mod:`.mjwarnings`);
3. the lanes' records become a :class:`~posture_mj.trajectory.Trajectory`, with the paper's
   coordinates computed through the model's coordinate map.

Every path's random numbers depend only on ``(seed, path)`` and every operation on a path's
data is elementwise or fixed-order, so a path's trajectory is bit-identical whatever the
number of paths, lanes, replicas, threads or the chunking (``tests/test_reference.py`` pins
the bits; ``tests/test_engine.py`` compares layouts).
"""

from __future__ import annotations

import threading
import warnings
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from ..controllers import Controller, SimState
from ..errors import PostureError, PostureWarning
from ..models import PostureModel
from ..perturbations import Perturbation
from ..progress import Progress
from ..provenance import versions
from ..trajectory import COMPLETED, UNSTABLE_CONTROL, Trajectory
from .lane import Lane, LaneOptions, run_lanes, split
from .mjwarnings import CapturedWarnings
from .request import RolloutRequest, make_request

__all__ = ["Rollout", "simulate"]


def simulate(
    model: PostureModel | str,
    controller: Controller | str | None = None,
    *,
    duration: float,
    dt: float | None = None,
    n_paths: int = 1,
    seed: int = 0,
    perturbation: Perturbation | None = None,
    initial_state: Any = None,
    sample_rate: float = 100.0,
    control_rate: float | None = None,
    n_threads: int | None = None,
    paths: Sequence[int] | None = None,
    controller_params: dict[str, Any] | None = None,
    progress: bool | None = None,
    replicas: int | None = None,
    lanes: int | None = None,
    fall_angle: float | bool | None = True,
    stop: Callable[[float, SimState], np.ndarray] | None = None,
    force_sampling: str = "start",
    warn_ended: bool = True,
    native: bool | None = None,
) -> Trajectory:
    """Simulate ``n_paths`` closed-loop paths of ``model`` at once.

    Parameters
    ----------
    model
        A :class:`PostureModel` or a registered model name.
    controller
        A controller, a registered controller name, or None for the model's paper controller.
    duration
        Simulated time (s); a whole number of sample periods.
    dt
        Physics time step (s); default: the model's (1e-4 s for ``dip_platform``).
    n_paths
        Number of paths (independent noise realisations).
    seed
        Non-negative integer; path ``i`` uses streams seeded by ``(seed, i)`` only.
    perturbation
        Prescribed base acceleration (:mod:`posture_mj.perturbations`); None: base at rest.
    initial_state
        Paper state (``(n_state,)`` or ``(n_paths, n_state)``), a dict with ``qpos``/``qvel``,
        or None for the ``home`` keyframe.
    sample_rate
        Recording rate (Hz, default 100 as in the papers); must divide the physics rate.
    control_rate
        Controller update rate (Hz; zero-order hold in between); None: every physics step.
        Control noise stays per physics step.
    n_threads
        Threads of the batch (default: all CPUs); results do not depend on it.
    paths
        Global path indices (default ``range(n_paths)``), used by chunked studies.
    controller_params
        Parameters for a controller given by name.
    progress
        Show a progress bar (None: only on a terminal).
    fall_angle
        Stop a path when one of its paper angles exceeds this (rad); True (default): the
        model's criterion (``model.fall_angle``, the papers' pi/2); False or None: only
        diverged paths are stopped.  Stopped paths are recorded in ``Trajectory.end_time`` /
        ``end_reason``; the others continue unaffected.  Checked at every sample.
    stop
        Optional user criterion ``stop(t, state) -> (n_paths,) bool``, checked at every sample
        on the live paths; paths it marks stop with the reason ``"stopped by criterion"``.
    replicas
        Paths per simulation (copies of the model as separate trees of one ``MjModel``,
        :mod:`posture_mj.rollout.packing`); None chooses (1 for models with equality constraints).
        Results do not depend on it.
    lanes
        Groups of paths stepped concurrently, each by its own batch in its own thread, so
        that one lane's Python (controller, noise, records) runs while MuJoCo steps the
        other's (:mod:`posture_mj.rollout.lane`); None chooses (2 for large batches on two or more
        threads when the controller is given by name and no ``stop`` is given, else 1).  Each
        lane builds its own controller, so ``lanes > 1`` needs the controller by name (and
        one that is ``splittable``); with ``lanes > 1`` ``stop`` is called per lane, from the
        lane's thread, with that lane's paths.  Results do not depend on it.
    force_sampling
        Which control is stored with the state at ``t_k`` (:mod:`posture_mj.rollout.records`):
        ``"start"`` (default) the one applied over the step from ``t_k``, ``"end"`` the one
        applied over the step that ended at ``t_k``, ``"interval"`` the mean over the sample
        interval that ended at ``t_k`` (what a lab's torque channel gives; the direct
        approach is then biased towards the plant inverse, docs/identification.md).
    warn_ended
        Emit one :class:`~posture_mj.errors.PostureWarning` with the counts of the paths that
        ended early, by kind (default); False for callers that read ``end_reason``
        themselves (the indirect approach, whose candidate gains may diverge).
    native
        Run the controller's law inside MuJoCo's step as the ``posture_mj.feedback``
        plugin (:mod:`posture_mj.native`, docs/native.md): None (default) when the
        controller has a native path and the plugin is available (built on first use), True
        to require it (a :class:`~posture_mj.errors.PostureError` says why not), False for
        the Python path.  ``metadata["native"]`` says which ran, ``metadata["native_reason"]``
        why.

    Returns
    -------
    Trajectory
    """
    request = make_request(
        model, controller, duration=duration, dt=dt, n_paths=n_paths, seed=seed,
        perturbation=perturbation, initial_state=initial_state, sample_rate=sample_rate,
        control_rate=control_rate, n_threads=n_threads, paths=paths,
        controller_params=controller_params, progress=progress, replicas=replicas,
        lanes=lanes, fall_angle=fall_angle, stop=stop, force_sampling=force_sampling,
        native=native)
    if not isinstance(warn_ended, bool):
        raise PostureError(f"warn_ended must be True or False, got {warn_ended!r}")
    return Rollout(request).run(warn_stacklevel=2 if warn_ended else None)


def _warn_ended(traj: Trajectory, stacklevel: int) -> None:
    """One :class:`PostureWarning` with the counts of the paths that ended early, by kind,
    and when the first of each kind ended."""
    ended = [(r, t) for r, t in zip(traj.end_reason, traj.end_time, strict=True)
             if r != COMPLETED]
    if not ended:
        return
    kinds: dict[str, list[float]] = {}
    for reason, t in ended:
        kind = ("bad controller output" if reason.startswith(UNSTABLE_CONTROL)
                else reason.split(":")[0].split(" (")[0].split(" at t =")[0])
        kinds.setdefault(kind, []).append(float(t))
    parts = [f"{len(ts)} {kind}, first at t = {min(ts):.6g} s" for kind, ts in kinds.items()]
    warnings.warn(PostureWarning(
        f"{len(ended)} of {traj.n_paths} paths ended early ({'; '.join(parts)}); see "
        "Trajectory.end_reason"), stacklevel=stacklevel)


class Rollout:
    """The lanes of one checked request; :meth:`run` steps them and returns the Trajectory
    (the lanes stay inspectable afterwards)."""

    def __init__(self, request: RolloutRequest, options: LaneOptions | None = None) -> None:
        self.request = req = request
        model, n = req.model, req.n_paths
        nq, nv, nu = model.mjmodel.nq, model.mjmodel.nv, model.mjmodel.nu
        # records in the Trajectory's [path, sample, ...] layout from the start (no transposes)
        s = req.n_samples
        self.records = {"qpos": np.empty((n, s, nq)), "qvel": np.empty((n, s, nv)),
                        "ctrl": np.empty((n, s, nu)), "acc": np.zeros((n, s, model.base.n))}
        self.warns = CapturedWarnings()
        self.abort = threading.Event()
        options = LaneOptions() if options is None else options
        lane_threads = max(1, req.n_threads // req.lanes)
        self.lanes = [
            Lane(req, rows, req.controller if k == 0 else req.new_controller(), lane_threads,
                 {f: a[rows] for f, a in self.records.items()}, self.warns, self.abort,
                 options)
            for k, rows in enumerate(split(n, req.lanes))]

    def run(self, warn_stacklevel: int | None = 1) -> Trajectory:
        """Step the lanes; the Trajectory.  ``warn_stacklevel``: where the warning about
        paths that ended early points (1: the caller of ``run``, 2: its caller; None: no
        warning)."""
        req = self.request
        bar = Progress(req.n_steps, f"simulate {req.model.name} x{req.n_paths}",
                       enabled=req.progress)
        try:
            with self.warns:  # MuJoCo's instability warnings: quoted in end_reason, not printed
                run_lanes(self.lanes, bar, self.abort)
        finally:
            bar.close()
        self._blank_ended()
        traj = self._trajectory()
        if warn_stacklevel is not None:
            _warn_ended(traj, warn_stacklevel + 2)
        return traj

    def _blank_ended(self) -> None:
        """Records from a stopped path's failing step on are not physics: NaN."""
        every, rec = self.request.sample_every, self.records
        ended = np.concatenate([lane.status.ended() for lane in self.lanes])
        end_step = np.concatenate([lane.status.end_step for lane in self.lanes])
        kept = np.concatenate([lane.status.kept_sample for lane in self.lanes])
        for i in np.nonzero(ended)[0]:
            first = -(-end_step[i] // every)
            for arr in rec.values():
                arr[i, first:] = np.nan
            if kept[i] and first:  # the sample's control was not applied
                rec["ctrl"][i, first - 1] = np.nan

    def _trajectory(self) -> Trajectory:
        req, model, rec = self.request, self.request.model, self.records
        coords, base = model.coordinates, model.base
        finals = [lane.final_state() for lane in self.lanes]
        metadata = {
            **model.describe(),
            "controller": req.controller.describe(),
            "perturbation": None if req.perturbation is None else req.perturbation.describe(),
            "seed": req.seed, "dt": req.dt, "duration": req.duration,
            "sample_rate": req.sample_rate, "control_rate": req.control_rate,
            "force_sampling": req.force_sampling, "n_paths": req.n_paths,
            "mujoco_warnings": self.warns.count, "versions": versions(),
            "native": all(lane.law is not None for lane in self.lanes),
            "native_reason": self.lanes[0].native_reason,
        }
        return Trajectory(
            model=model.name,
            time=np.arange(req.n_samples) * (req.sample_every * req.dt),
            paths=req.path_ids.copy(), qpos=rec["qpos"], qvel=rec["qvel"], ctrl=rec["ctrl"],
            base_acc=rec["acc"], base_pos=rec["qpos"][:, :, base.qpos_ids],
            state=coords.paper_state(rec["qpos"], rec["qvel"]),
            forces=coords.forces_from_ctrl(rec["ctrl"]),
            final_qpos=np.concatenate([f[0] for f in finals]),
            final_qvel=np.concatenate([f[1] for f in finals]),
            end_time=np.concatenate([lane.status.end_time for lane in self.lanes]),
            end_reason=tuple(r for lane in self.lanes for r in lane.status.reasons),
            joint_names=model.joint_names, actuator_names=model.actuator_names,
            state_names=coords.state_names, force_names=coords.force_names,
            base_names=base.names, metadata=metadata,
        )
