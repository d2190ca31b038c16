"""Batched headless rollouts: :func:`simulate`.

Path of data through one rollout (see ARCHITECTURE.md):

1. the model is loaded (``load_model``) and its time step set to ``dt``;
2. a :class:`mujoco.batch.Batch` holds the ``n_paths`` simulations; its ``qpos``, ``qvel`` and
   ``ctrl`` are bound once as live ``(n_paths, ...)`` arrays;
3. per block of physics steps, the prescribed base accelerations (perturbation, per-path
   platform stream) and the controller's white noise (per-path controller stream) are drawn at
   once into a ``(steps, n_paths, nu)`` array of additive controls;
4. per event (sample or control update): at a sample the state is recorded and checked
   (non-finite/huge, fall criterion, user ``stop``: such paths are stopped and parked); at a
   control update the controller maps the batch state to joint controls (held until the next
   update; a non-finite or huge output stops its path before MuJoCo sees it); then the steps to
   the next event run with ``ctrl = held + block[k]``: one ``batch.step()`` per physics step,
   or one ``batch.rollout`` in C when events are several steps apart, on the batch's threads
   with the GIL released; MuJoCo's warnings are captured meanwhile;
5. the records become a :class:`~posture_mj.trajectory.Trajectory`, with the paper's
   coordinates computed through the model's coordinate map.

Every path's random numbers depend only on ``(seed, path)``, and every operation on a path's
data is elementwise or fixed-order, so a path's trajectory is bit-identical whatever the
number of paths, the thread count or the chunking.
"""

from __future__ import annotations

import copy
import math
import os
import sys
from collections.abc import Callable, Sequence
from typing import Any

import mujoco
import mujoco.batch
import numpy as np

from . import streams
from .controllers import Controller, SimState, make, zero_order_hold_steps
from .errors import PostureError, check_positive, check_rate_divides
from .layout import choose_replicas, replicated_model, skip_absent_stages
from .linalg import apply_matrix, columns
from .mjwarnings import CapturedWarnings
from .models import PostureModel, load_model
from .perturbations import Perturbation
from .progress import Progress
from .trajectory import Trajectory

#: Physics steps drawn and stepped per block (rounded to whole sample/control periods).
BLOCK_STEPS = 2000

#: The state of a simulation a rollout segment can be repeated from (the engine's models have
#: no activations, mocap bodies, plugins or user data; ``act`` is kept for models that do).
_SNAPSHOT = ("time", "qpos", "qvel", "act", "qacc_warmstart")

#: ``Trajectory.end_reason`` of a path that ran the whole duration.
COMPLETED = "completed"
#: ``Trajectory.end_reason`` of a path MuJoCo reset (non-finite or huge state or controls).
UNSTABLE = "unstable: non-finite or huge state"
#: States beyond this magnitude count as diverged (MuJoCo's own bound, mjMAXVAL).
HUGE = 1e10


def versions() -> dict[str, str]:
    """Versions of the packages a result depends on (stored in metadata)."""
    from . import __version__

    return {
        "posture_mj": __version__,
        "mujoco": mujoco.__version__,
        "numpy": np.__version__,
        "python": sys.version.split()[0],
    }


def _resolve_controller(
    model: PostureModel, controller: Controller | str | None, params: dict[str, Any] | None
) -> Controller:
    if controller is None:
        controller = model.default_controller
    if isinstance(controller, str):
        return make(controller, model, **(params or {}))
    if params:
        raise PostureError("controller_params only apply when the controller is given by name")
    if not callable(controller):
        raise PostureError(f"controller must be a name or a Controller, got {type(controller)}")
    return controller


def _initial_rows(
    model: PostureModel, initial_state: Any, n_paths: int,
    base_state: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """qpos (n, nq) and qvel (n, nv) of every path at t = 0.

    Order: the ``home`` keyframe, then ``base_state`` (the perturbation's initial base joint
    positions and velocities, :meth:`Perturbation.initial_base_state`), then ``initial_state``.
    """
    m = model.mjmodel
    data = mujoco.MjData(m)
    key = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "home")
    if key >= 0:
        mujoco.mj_resetDataKeyframe(m, data, key)
    qpos = np.tile(data.qpos, (n_paths, 1))
    qvel = np.tile(data.qvel, (n_paths, 1))
    if base_state is not None:
        qpos[:, model.base.qpos_ids] = base_state[0]
        qvel[:, model.base.dof_ids] = base_state[1]
    if initial_state is None:
        return qpos, qvel
    coords = model.coordinates
    if isinstance(initial_state, dict):
        extra = set(initial_state) - {"qpos", "qvel"}
        if extra:
            raise PostureError(f"initial_state dict takes 'qpos' and 'qvel', got {sorted(extra)}")
        for name, target in (("qpos", qpos), ("qvel", qvel)):
            if name in initial_state:
                v = np.asarray(initial_state[name], dtype=float)
                if v.shape not in (target.shape[1:], target.shape):
                    raise PostureError(f"initial {name} must have shape {target.shape[1:]} or "
                                       f"{target.shape}, got {v.shape}")
                target[:] = v
    else:
        x = np.asarray(initial_state, dtype=float)
        ns = 2 * coords.n
        if x.shape not in ((ns,), (n_paths, ns)):
            raise PostureError(
                f"initial_state must be a paper state {list(coords.state_names)} of shape "
                f"({ns},) or ({n_paths}, {ns}), got shape {x.shape}"
            )
        q, qd = coords.joint_state(np.broadcast_to(x, (n_paths, ns)))
        qpos[:, coords.qpos_ids] = q
        qvel[:, coords.dof_ids] = qd
    if not (np.isfinite(qpos).all() and np.isfinite(qvel).all()):
        raise PostureError("initial_state must be finite")
    return qpos, qvel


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
    fall_angle: float | bool | None = True,
    stop: Callable[[float, SimState], np.ndarray] | None = None,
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
        :mod:`posture_mj.layout`); None chooses (1 for models with equality constraints).
        Results do not depend on it.

    Returns
    -------
    Trajectory
    """
    model = load_model(model)
    seed = streams.check_seed(seed)
    if paths is None:
        if isinstance(n_paths, bool) or not isinstance(n_paths, (int, np.integer)) or n_paths < 1:
            raise PostureError(f"n_paths must be an integer >= 1, got {n_paths!r}")
        path_ids = np.arange(int(n_paths))
    else:
        path_ids = np.asarray(paths, dtype=int).reshape(-1)
        if path_ids.size < 1 or (path_ids < 0).any():
            raise PostureError("paths must be a non-empty list of non-negative integers")
    n = path_ids.size
    dt = model.default_dt if dt is None else check_positive("dt", dt)
    duration = check_positive("duration", duration)
    n_steps = round(duration / dt)
    if n_steps < 1 or abs(n_steps * dt - duration) > 1e-9 * duration:
        raise PostureError(f"duration {duration:g} s is not a whole number of steps dt = {dt:g} s")
    sample_every = check_rate_divides("sample_rate", sample_rate, dt)
    if n_steps % sample_every:
        raise PostureError(
            f"duration {duration:g} s is not a whole number of sample periods "
            f"({1.0 / sample_rate:g} s)"
        )
    ctrl_every = zero_order_hold_steps(control_rate, dt)
    if fall_angle is True:
        fall_angle = float(model.fall_angle)
    elif fall_angle is False or fall_angle is None:
        fall_angle = None
    else:
        fall_angle = check_positive("fall_angle", fall_angle)
    if stop is not None and not callable(stop):
        raise PostureError(f"stop must be a callable stop(t, state) -> bool array, got {stop!r}")
    if n_threads is None:
        n_threads = os.cpu_count() or 1
    if isinstance(n_threads, bool) or not isinstance(n_threads, (int, np.integer)) or n_threads < 1:
        raise PostureError(f"n_threads must be an integer >= 1, got {n_threads!r}")

    ctrl_obj = _resolve_controller(model, controller, controller_params)
    base = model.base
    if perturbation is not None:
        if base.n == 0:
            raise PostureError(f"model {model.name!r} has no prescribed base to perturb")
        perturbation.check(base.names, n, dt, duration)

    if replicas is None:
        replicas = choose_replicas(model, n, int(n_threads))
    elif isinstance(replicas, bool) or not isinstance(replicas, (int, np.integer)) or replicas < 1:
        raise PostureError(f"replicas must be an integer >= 1, got {replicas!r}")
    replicas = int(min(replicas, n))
    nsim = -(-n // replicas)
    n_rows = nsim * replicas  # paths plus padding replicas in the last simulation
    mjm = copy.copy(replicated_model(model, int(replicas)))
    mjm.opt.timestep = dt
    # a reset would restart every replica of a simulation: the engine stops diverged paths
    mjm.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
    skip_absent_stages(mjm)  # no springs, dampers or constraints: skip their stages
    base_state = None if perturbation is None else perturbation.initial_base_state(base.names, dt)
    qpos0, qvel0 = _initial_rows(model, initial_state, n, base_state)
    if model.definition.check_state is not None:
        model.definition.check_state(model, qpos0, qvel0)
    nq, nv, nu = model.mjmodel.nq, model.mjmodel.nv, model.mjmodel.nu
    home_q, home_v = _initial_rows(model, None, 1)

    batch = mujoco.batch.Batch(mjm, nsim=nsim, nthread=int(min(n_threads, nsim)))
    batch.reset()
    # live (n_sim, replicas, ...) views of the batch's state rows
    q3 = batch.bind("qpos").reshape(nsim, replicas, nq)
    v3 = batch.bind("qvel").reshape(nsim, replicas, nv)
    c3 = batch.bind("ctrl").reshape(nsim, replicas, nu)
    q3[...] = np.concatenate([qpos0, np.repeat(home_q, n_rows - n, 0)]).reshape(q3.shape)
    v3[...] = np.concatenate([qvel0, np.repeat(home_v, n_rows - n, 0)]).reshape(v3.shape)
    warns = CapturedWarnings(nv, nu)
    with warns:
        batch.forward()
    if replicas == 1:  # one path per simulation: the bound arrays are the per-path arrays
        qpos, qvel = q3.reshape(n_rows, nq), v3.reshape(n_rows, nv)
    else:  # copies refreshed before the controller and the records read them
        qpos, qvel = np.empty((n_rows, nq)), np.empty((n_rows, nv))

    def refresh() -> None:
        if replicas > 1:
            np.copyto(qpos.reshape(q3.shape), q3)
            np.copyto(qvel.reshape(v3.shape), v3)

    joint_act = model.joint_actuators
    # column selections as slices where they are contiguous (views instead of fancy copies)
    base_cols, joint_cols = columns(base.actuator_ids), columns(joint_act)
    ctrl_obj.reset(n)
    noise_b = ctrl_obj.noise_matrix(dt)
    if noise_b is not None:
        noise_b = np.asarray(noise_b, dtype=float)
        if noise_b.ndim != 2 or noise_b.shape[0] != len(joint_act):
            raise PostureError(f"controller noise matrix must have {len(joint_act)} rows")
        if not noise_b.any():
            noise_b = None
    platform_streams = streams.PathStreams(seed, path_ids, streams.PLATFORM)
    ctrl_streams = streams.PathStreams(seed, path_ids, streams.CONTROLLER)

    n_samples = n_steps // sample_every
    # records in the Trajectory's [path, sample, ...] layout from the start (no transposes)
    rec_qpos = np.empty((n, n_samples, nq))
    rec_qvel = np.empty((n, n_samples, nv))
    rec_ctrl = np.empty((n, n_samples, nu))
    rec_acc = np.zeros((n, n_samples, base.n))

    period = math.lcm(sample_every, ctrl_every)
    block = max(period, (BLOCK_STEPS // period) * period)
    add = np.zeros((block, n_rows, nu))
    acc = np.zeros((block, n, base.n))
    held = np.zeros((n_rows, nu))
    held_flat = held.reshape(-1)
    add4, held3 = add.reshape(block, nsim, replicas, nu), held.reshape(nsim, replicas, nu)
    state = SimState(t=0.0, qpos=qpos[:n], qvel=qvel[:n], batch=batch, paths=path_ids)
    bar = Progress(n_steps, f"simulate {model.name} x{n}", enabled=progress)
    end_step = np.full(n, n_steps)  # the step at which a path was stopped
    dead = np.zeros(n_rows, bool)
    dead[n:] = True  # padding replicas carry no path
    any_dead = bool(dead.any())
    stepping: np.ndarray | None = None if n_rows == n else np.arange(nsim)

    coords = model.coordinates
    reasons = [COMPLETED] * n
    end_time = np.full(n, n_steps * dt)  # when each path was seen to fall or diverge
    kept_sample = np.zeros(n, bool)  # the sample at end_time recorded (state, no control)
    angle_cols = [coords.state_names.index(c) for c in coords.coordinate_names]
    angle_joints = columns(coords.qpos_ids)
    angle_gain = float(np.abs(coords.matrix).sum(axis=1).max())

    def watch(step: int) -> None:
        """Stop paths whose state is non-finite or huge (MuJoCo's automatic reset is off) or,
        with ``fall_angle``, whose paper angles passed it: their replica is parked at home with
        zero controls; records end at the failing sample (a fall's sample is kept)."""
        rows_q, rows_v = qpos[:n], qvel[:n]
        # fast path (no path ends): all states finite and below HUGE, and a bound on every
        # paper angle, (max row sum of |P|) * max |joint angle|, below fall_angle
        if stop is None and (rows_q.max() < HUGE and rows_q.min() > -HUGE
                             and rows_v.max() < HUGE and rows_v.min() > -HUGE):
            if fall_angle is None:
                return
            joints = rows_q[:, angle_joints]
            if angle_gain * max(joints.max(), -joints.min()) * (1 + 1e-9) < fall_angle:
                return
        bad = ~(np.isfinite(rows_q).all(1) & np.isfinite(rows_v).all(1)
                & (np.abs(rows_q) < HUGE).all(1) & (np.abs(rows_v) < HUGE).all(1)) & ~dead[:n]
        fell = np.zeros(n, bool)
        by_user = np.zeros(n, bool)
        if stop is not None:
            state.t = step * dt
            mask = np.asarray(stop(state.t, state), dtype=bool).reshape(-1)
            if mask.shape != (n,):
                raise PostureError(f"stop criterion must return {n} booleans, got {mask.shape}")
            by_user = mask & ~bad & ~dead[:n]
        if fall_angle is not None:
            with np.errstate(invalid="ignore"):
                angles = np.abs(coords.paper_state(rows_q, rows_v)[:, angle_cols])
                fell = (angles > fall_angle).any(1) & ~bad & ~dead[:n]
        fell |= by_user
        if not (bad.any() or fell.any()):
            return

        def why(i: int) -> str:
            if by_user[i]:
                return f"stopped by criterion at t = {step * dt:.6g} s"
            if fell[i]:
                worst = int(np.argmax(angles[i]))
                return (f"fell: |{coords.coordinate_names[worst]}| > {fall_angle:.4g} rad at "
                        f"t = {step * dt:.6g} s")
            said = warns.about_replica(i % replicas)
            return UNSTABLE if said is None else f"{UNSTABLE} (MuJoCo: {said})"

        rows = np.nonzero(bad | fell)[0]
        end_paths(step, rows, why, fell[rows])

    def check_controls(step: int) -> None:
        """Stop paths whose controller output is non-finite or huge before MuJoCo sees it:
        MuJoCo zeroes the controls of a whole simulation, so of every replica, when one is
        bad.  The step's state is kept (a sample then records it, with no control)."""
        rows = np.nonzero(~(np.abs(held[:n]) < HUGE).all(1) & ~dead[:n])[0]
        msg = f"unstable: controller output non-finite or huge at t = {step * dt:.6g} s"
        end_paths(step, rows, lambda i: msg, np.full(len(rows), step % sample_every == 0))

    def end_paths(step: int, rows: np.ndarray, why: Callable[[int], str],
                  kept: np.ndarray) -> None:
        """End paths ``rows`` at ``step``: their replicas are parked at home with zero
        controls; records end at that step (``kept``: the step's sample is kept, without its
        control, which was not applied)."""
        nonlocal stepping, any_dead
        if not len(rows):
            return
        for i, keep in zip(rows, kept, strict=True):
            end_step[i] = min(step + 1 if keep else step, n_steps)
            end_time[i] = step * dt
            kept_sample[i] = keep
            reasons[i] = why(int(i))
            q3[i // replicas, i % replicas] = home_q[0]
            v3[i // replicas, i % replicas] = home_v[0]
        dead[rows] = True
        any_dead = True
        held[dead] = 0.0
        add[:, dead] = 0.0  # parked replicas get no noise or base motion
        refresh()
        live = ~dead.reshape(nsim, replicas).all(1)
        stepping = None if live.all() else np.nonzero(live)[0]

    # physics steps between events (samples, control updates): stepped in C by one rollout
    seg = math.gcd(sample_every, ctrl_every)
    if mjm.nmocap or mjm.nuserdata or mjm.npluginstate:
        seg = 1  # state a snapshot would miss: no rollouts
    ctl = np.empty((nsim, seg, replicas * nu))
    ctl4 = ctl.reshape(nsim, seg, replicas, nu)
    sim_time = batch.bind("time")
    snapshot = {f: batch.bind(f) for f in _SNAPSHOT}  # the state a rollout starts from
    saved = {f: np.empty_like(a) for f, a in snapshot.items()}

    def advance(j: int) -> None:
        """Steps ``j .. j + seg - 1`` of the block as one ``Batch.rollout`` (controls
        ``held + add``).  A rollout stops a simulation whose warning counters rise (a
        diverging replica); such a simulation is stepped again from its saved state one
        ``mj_step`` at a time, as at the physics rate, so its other replicas continue
        unaffected and every layout gives the same numbers."""
        if stepping is not None and not len(stepping):
            return
        np.add(add4[j:j + seg].transpose(1, 0, 2, 3), held3[:, None], out=ctl4)
        for f, a in snapshot.items():
            np.copyto(saved[f], a)
        sims = np.arange(nsim) if stepping is None else stepping
        batch.rollout(seg, control=ctl if stepping is None else ctl[stepping], record=(),
                      ids=stepping)
        for sim in sims[sim_time[sims] < saved["time"][sims] + (seg - 0.5) * dt]:
            for f, a in snapshot.items():
                a[sim] = saved[f][sim]
            for k in range(seg):
                c3[sim] = ctl4[sim, k]
                batch.step([int(sim)])

    with warns:  # MuJoCo's instability warnings: kept and quoted in end_reason, not printed
        for start in range(0, n_steps, block):
            nb = min(block, n_steps - start)
            t_block = (start + np.arange(nb)) * dt
            add[:nb] = 0.0
            if perturbation is not None:
                acc[:nb] = perturbation.acceleration(t_block, dt, base.names, platform_streams,
                                                     path_ids)
                add[:nb, :n, base_cols] = base.controls(acc[:nb])
            if noise_b is not None:
                xi = ctrl_streams.standard_normal(nb, noise_b.shape[1])
                if isinstance(joint_cols, slice):  # straight into the (zeroed) joint columns
                    apply_matrix(xi, noise_b, out=add[:nb, :n, joint_cols])
                else:
                    add[:nb, :n, joint_cols] = apply_matrix(xi, noise_b)
            if any_dead:
                add[:nb, dead] = 0.0
            for j in range(0, nb, seg):
                step = start + j
                sample = step % sample_every == 0
                control = step % ctrl_every == 0
                if replicas > 1 and (sample or control):
                    refresh()
                if sample:
                    s = step // sample_every
                    rec_qpos[:, s] = qpos[:n]
                    rec_qvel[:, s] = qvel[:n]
                    watch(step)
                if control:
                    state.t = step * dt
                    state.base_acc = acc[j]
                    u = ctrl_obj(state.t, state)
                    held[:n, joint_cols] = u
                    if any_dead:
                        held[dead] = 0.0
                    if not np.dot(held_flat, held_flat) < HUGE * HUGE:  # NaN, inf, huge
                        check_controls(step)
                if sample:
                    np.add(held[:n], add[j, :n], out=rec_ctrl[:, s])
                    rec_acc[:, s] = acc[j]
                if seg > 1:
                    advance(j)
                    continue
                np.add(add4[j], held3, out=c3)
                if stepping is None:
                    batch.step()
                elif len(stepping):
                    batch.step(stepping)
            bar.update(nb)
        bar.close()
        refresh()
        watch(n_steps)
    ended = np.array([r != COMPLETED for r in reasons])
    for i in np.nonzero(ended)[0]:  # records from the failing step on are not physics
        first = -(-end_step[i] // sample_every)
        for rec in (rec_qpos, rec_qvel, rec_ctrl, rec_acc):
            rec[i, first:] = np.nan
        if kept_sample[i] and first:  # the sample's control was not applied
            rec_ctrl[i, first - 1] = np.nan

    coords = model.coordinates
    qp, qv, cu = rec_qpos, rec_qvel, rec_ctrl
    metadata = {
        **model.describe(),
        "controller": ctrl_obj.describe(),
        "perturbation": None if perturbation is None else perturbation.describe(),
        "seed": seed,
        "dt": dt,
        "duration": duration,
        "sample_rate": float(sample_rate),
        "control_rate": None if control_rate is None else float(control_rate),
        "n_paths": n,
        "mujoco_warnings": warns.count,
        "versions": versions(),
    }
    return Trajectory(
        model=model.name,
        time=np.arange(n_samples) * (sample_every * dt),
        paths=path_ids.copy(),
        qpos=qp,
        qvel=qv,
        ctrl=cu,
        base_acc=rec_acc,
        base_pos=qp[:, :, base.qpos_ids],
        state=coords.paper_state(qp, qv),
        forces=coords.forces_from_ctrl(cu),
        final_qpos=np.where(ended[:, None], np.nan, qpos[:n]),
        final_qvel=np.where(ended[:, None], np.nan, qvel[:n]),
        end_time=end_time,
        end_reason=tuple(reasons),
        joint_names=model.joint_names,
        actuator_names=model.actuator_names,
        state_names=coords.state_names,
        force_names=coords.force_names,
        base_names=base.names,
        metadata=metadata,
    )
