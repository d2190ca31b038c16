"""One lane of a rollout: a group of paths stepped by one set of simulations in one thread.

:func:`posture_mj.simulate` splits its paths into lanes (usually one; two on a multi-core
machine for large batches, :func:`~.request.choose_lanes`) and runs each in its own thread
(:func:`run_lanes`).  A lane owns its simulations, controller, random streams and bookkeeping
and writes its rows of the shared records; MuJoCo releases the GIL while it steps, so one
lane's Python runs while the other's physics is stepped.

A :class:`Lane` coordinates parts that each have one job, chosen once when it is built:

- :class:`~.stepping.StateRows` (the per-path states) over the simulations of
  :func:`~.stepping.open_simulations` (one ``MjData`` or a ``Batch``);
- :class:`~.inputs.ControlInputs` (held controls + additive block) and a drive that applies
  them (:class:`~.inputs.ActuatorDrive` or :class:`~.inputs.JointForceDrive`);
- a stepper (:class:`~.stepping.EveryStep` or :class:`~.stepping.Segments`);
- :class:`~.status.PathStatus` and :class:`~.status.Watch` (which paths run, the end
  criteria) and :class:`~.records.Recorder` (the samples).

:meth:`Lane.run` reads as the loop it is: per block draw the inputs; per event record and
watch (at samples), control (at control updates), step.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..controllers import Controller, SimState
from ..progress import Progress
from ..trajectory import UNSTABLE_CONTROL
from .inputs import ActuatorDrive, ControlInputs, JointForceDrive, noise_matrix
from .mjwarnings import CapturedWarnings, quote
from .nativepath import NativeDrive, in_layout, native_law
from .packing import choose_replicas, rollout_model
from .records import Recorder
from .request import RolloutRequest
from .status import HUGE, PathStatus, Watch
from .stepping import (
    EveryStep,
    Segments,
    StateRows,
    choose_simulations,
    clear_warnings,
    open_simulations,
    warning_stats,
)

#: Physics steps drawn and stepped per block (rounded to whole sample/control periods).
BLOCK_STEPS = 2000

@dataclass(frozen=True)
class LaneOptions:
    """Choices a lane otherwise makes itself (for tests and benchmarks; results do not
    depend on them): ``simulations`` ``"single"`` / ``"batch"``; ``direct_forces`` False to
    step through MuJoCo's actuators even for plain joint motors; ``prescale`` False to scale
    joint forces every step."""

    simulations: str | None = None
    direct_forces: bool | None = None
    prescale: bool | None = None


class Lane:
    """Rows ``rows`` of ``request``'s paths, stepped by ``n_threads`` threads and driven by
    ``controller``; records go into ``records`` (the lane's rows of the rollout's arrays)."""

    def __init__(self, request: RolloutRequest, rows: slice, controller: Controller,
                 n_threads: int, records: dict[str, np.ndarray], warns: CapturedWarnings,
                 abort: threading.Event, options: LaneOptions | None = None) -> None:
        self.request, self.ctrl_obj, self.warns, self.abort = request, controller, warns, abort
        options = LaneOptions() if options is None else options
        model = request.model
        self.path_ids = path_ids = request.path_ids[rows]
        self.n = n = len(path_ids)
        replicas = choose_replicas(model, n, n_threads) if request.replicas is None \
            else request.replicas
        self.replicas = replicas = int(min(replicas, n))
        nsim = -(-n // replicas)
        controller.reset(n)
        #: The native plugin's law (None: the controller runs in Python) and why.
        self.law, self.native_reason = native_law(request, controller)
        if self.law is not None:  # applied or actuator mode, noise in the step or not
            noise_b = noise_matrix(controller, request.dt, len(model.joint_actuators))
            self.law = in_layout(self.law, model, noise_b, options.direct_forces is not False,
                                 request.perturbation, request.dt)
        mjm, direct = rollout_model(model, replicas, request.dt,
                                    direct_forces=options.direct_forces is not False,
                                    plugin=self.law)
        # physics steps between events (samples, control updates): stepped in C by a rollout;
        # natively the plugin updates the control itself: events are the samples
        seg = request.sample_every if self.law is not None else \
            math.gcd(request.sample_every, request.ctrl_every)
        if mjm.nmocap or mjm.nuserdata or (mjm.npluginstate and self.law is None):
            seg = 1  # state a snapshot would miss: no rollouts
        self.seg = seg
        period = math.lcm(request.sample_every, request.ctrl_every)
        # whole periods of events, at most the run (events are multiples of seg, so any
        # multiple of seg keeps segments inside blocks; the numbers do not depend on it)
        self.block = min(max(period, (BLOCK_STEPS // period) * period),
                         -(-request.n_steps // seg) * seg)
        kind = options.simulations or choose_simulations(nsim, seg)
        self.sims = sims = open_simulations(mjm, nsim, n_threads, kind)
        self.states = StateRows(sims, nsim, replicas, model.home_state())
        self.states.write(request.qpos0[rows], request.qvel0[rows])
        self.inputs = ControlInputs(model, controller, request.dt, request.perturbation,
                                    request.seed, path_ids, self.block, nsim, replicas,
                                    noise_in_step=self.law is not None and self.law.noise > 0,
                                    platform_in_step=self.law is not None and
                                    self.law.platform > 0)
        if self.law is not None:  # parameters into the plugin state before the first forward
            self.drive: ActuatorDrive | JointForceDrive | NativeDrive = NativeDrive(
                sims, self.inputs, seg, self.law, self.law.rows(path_ids, rows),
                request.ctrl_every)
        else:
            self.drive = ActuatorDrive(sims, self.inputs, seg) if direct is None else \
                JointForceDrive(sims, self.inputs, seg, direct, model.joint_actuators,
                                options.prescale)
        with warns:
            sims.forward()
        self.sizes = {"nq": model.mjmodel.nq, "nv": model.mjmodel.nv, "nu": model.mjmodel.nu}
        self.status = PathStatus(n, nsim * replicas, replicas, request.n_steps, request.dt)
        self.stepper = EveryStep(sims, self.drive, self.status) if seg == 1 else \
            Segments(sims, self.drive, self.status, seg, request.dt,
                     extra=("plugin_state",) if mjm.npluginstate else ())
        self.watcher = Watch(model, request.fall_angle, request.stop)
        self.recorder = Recorder(records, n, request.force_sampling, request.sample_every)
        self.out_shape = (n, len(model.joint_actuators))
        self.state = SimState(t=0.0, qpos=self.states.qpos[:n], qvel=self.states.qvel[:n],
                              batch=sims, paths=path_ids)

    # -- the loop ---------------------------------------------------------------------------

    def run(self, bar: Progress | None = None) -> None:
        """Step the whole duration (MuJoCo's warnings are captured by the caller)."""
        req = self.request
        sample_every, ctrl_every, seg = req.sample_every, req.ctrl_every, self.seg
        refresh = None if self.states.live else self.states.refresh
        advance, track = self.stepper.advance, self.recorder.track
        inputs, native = self.inputs, self.law
        for start in range(0, req.n_steps, self.block):
            if self.abort.is_set():  # another lane failed: stop early
                return
            nb = min(self.block, req.n_steps - start)
            self.draw(start, nb)
            for j in range(0, nb, seg):
                step = start + j
                sample = step % sample_every == 0
                control = native is None and step % ctrl_every == 0
                if refresh is not None and (sample or control):
                    refresh()
                if sample:
                    if self.abort.is_set():  # another lane failed (or Ctrl-C)
                        return
                    self.sample(step)
                    if native is not None:
                        self.native_feedback(step, j)
                if control:
                    self.control(step, j)
                if sample:
                    self.recorder.inputs(step // sample_every, inputs.held, inputs.add[j],
                                         inputs.acc[j])
                if track is not None:
                    track(inputs.held, inputs.add[j:j + seg])
                advance(j)
            if bar is not None:
                bar.update(nb)
        self.states.refresh()
        self.watch(req.n_steps)

    def draw(self, start: int, nb: int) -> None:
        """The block's additive inputs (none for ended paths), prepared for the drive."""
        self.inputs.draw(start, nb, self.status.dead if self.status.any_dead else None)
        self.drive.prepare(nb)

    def sample(self, step: int) -> None:
        """Record the states of sample ``step // sample_every`` and check them."""
        self.recorder.states(step // self.request.sample_every, self.states.qpos, self.states.qvel)
        self.watch(step)

    def native_feedback(self, step: int, j: int) -> None:
        """The plugin's feedback at this sample as the held control (for the records):
        ``mj_forward`` computes it where a control update falls, as the coming step will; a
        non-finite or huge one stops its path here, as on the Python path (between samples
        such a path diverges alone and ends at the next sample)."""
        self.sims.forward()
        held, drive = self.inputs.held, self.drive
        held[:, drive.cols] = drive.feedback()  # type: ignore[union-attr]
        if self.status.any_dead:
            held[self.status.dead] = 0.0
        if not self.inputs.bounded():
            self.check_controls(step)
        acc = drive.platform_acc()  # type: ignore[union-attr]
        if acc is not None:  # the base acceleration drawn in the step, for the records
            self.inputs.platform_sample(j, acc)
            if self.status.any_dead:  # as ControlInputs.park: no base controls
                self.inputs.add[j, self.status.dead] = 0.0
        noise = drive.noise()  # type: ignore[union-attr]
        if noise is not None:  # in-step noise: the recorded control is u + f, as u + add
            held[:, drive.cols] += noise  # type: ignore[union-attr]

    def control(self, step: int, j: int) -> None:
        """The controller's output for the lane's states, held until the next update; a
        non-finite or huge output stops its path before MuJoCo sees it."""
        state, inputs, status = self.state, self.inputs, self.status
        state.t = step * self.request.dt
        state.base_acc = inputs.acc[j]
        u = self.ctrl_obj(state.t, state)
        if type(u) is not np.ndarray or u.shape != self.out_shape or u.dtype != np.float64:
            u = inputs.check_output(u, getattr(self.ctrl_obj, "name", type(self.ctrl_obj).__name__))
        inputs.held[:self.n, inputs.joint_cols] = u
        if status.any_dead:
            inputs.held[status.dead] = 0.0
        if not inputs.bounded():
            self.check_controls(step)

    # -- ending paths -----------------------------------------------------------------------

    def watch(self, step: int) -> None:
        """End the paths whose state diverged, fell or meets the user's ``stop``."""
        n = self.n
        if self.watcher.all_clear(self.states.qpos[:n], self.states.qvel[:n]):
            return
        r = self.replicas

        def quoted(i: int) -> str | None:  # MuJoCo's warning from the path's own simulation
            return quote(warning_stats(self.sims, i // r), i % r, self.sizes)

        rows, why, kept, diverged = self.watcher.find(step * self.request.dt, self.state,
                                                      self.status.dead, quoted)
        if not len(rows):
            return
        self.end_paths(step, rows, why, kept)
        # MuJoCo reports a kind of warning once per simulation: clear the counters of the
        # simulations whose paths diverged, so that a later divergence there is reported too
        for sim in np.unique(diverged // r):
            clear_warnings(self.sims, int(sim))

    def check_controls(self, step: int) -> None:
        """End the paths whose controller output is non-finite or huge (the step's state is
        kept: a sample then records it, with no control)."""
        n, held = self.n, self.inputs.held
        rows = np.nonzero(~(np.abs(held[:n]) < HUGE).all(1) & ~self.status.dead[:n])[0]
        msg = f"{UNSTABLE_CONTROL} at t = {step * self.request.dt:.6g} s"
        self.end_paths(step, rows, lambda i: msg,
                       np.full(len(rows), step % self.request.sample_every == 0))

    def end_paths(self, step: int, rows: np.ndarray, why: Callable[[int], str],
                  kept: np.ndarray) -> None:
        """End paths ``rows`` at ``step``: their replicas parked at home with zero inputs."""
        if not len(rows):
            return
        self.status.end(step, rows, why, kept)
        for i in rows:
            self.states.park(int(i))
        self.inputs.park(self.status.dead)
        self.drive.park(self.status.dead)
        self.states.refresh()

    def final_state(self) -> tuple[np.ndarray, np.ndarray]:
        """The lane's paths' ``qpos`` and ``qvel`` at the end (rows of stopped paths NaN)."""
        ended = self.status.ended()[:, None]
        return (np.where(ended, np.nan, self.states.qpos[:self.n]),
                np.where(ended, np.nan, self.states.qvel[:self.n]))


def split(n_paths: int, lanes: int) -> list[slice]:
    """The rows of each of ``lanes`` lanes: consecutive, sizes differing by at most one."""
    bounds = np.linspace(0, n_paths, lanes + 1).round().astype(int)
    return [slice(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:], strict=True)]


def run_lanes(lanes: list[Lane], bar: Progress, abort: threading.Event) -> None:
    """Run ``lanes`` concurrently, the first in this thread (it drives the progress bar), the
    others in threads of their own; the first error of any lane (or a Ctrl-C) is raised
    after all have stopped (the others stop at their next sample)."""
    errors: list[BaseException] = []

    def go(lane: Lane, progress: Progress | None) -> None:
        try:
            lane.run(progress)
        except BaseException as exc:  # re-raised in the caller
            errors.append(exc)
            abort.set()

    threads = [threading.Thread(target=go, args=(lane, None), daemon=True,
                                name=f"posture-mj lane {i + 1}")
               for i, lane in enumerate(lanes[1:])]
    started: list[threading.Thread] = []
    try:
        for t in threads:
            started.append(t)  # before start(): a Ctrl-C inside start() may leave it running
            t.start()
        go(lanes[0], bar)
        for t in started:
            t.join()
    except BaseException as exc:  # Ctrl-C while starting or waiting
        errors.append(exc)
    if errors:  # stop the other lanes (at their next sample) and wait for them; a further
        abort.set()  # Ctrl-C leaves at once
        for t in started:
            while t.is_alive():
                try:
                    t.join()
                except KeyboardInterrupt:
                    abort.set()
                    raise
    if errors:
        raise errors[0]


__all__ = ["BLOCK_STEPS", "Lane", "LaneOptions", "run_lanes", "split"]
