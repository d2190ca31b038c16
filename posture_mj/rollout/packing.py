"""Batch layouts: many paths as replicas of the model inside one ``MjModel``.

Stepping ``R`` independent copies of a small model as separate kinematic trees of one
``MjModel`` costs far less per copy than ``R`` separate ``MjData`` (one ``mj_step`` call, one
state row, contiguous memory).  The engine puts ``n_paths`` paths into ``n_sim`` simulations of
``R`` replicas each and steps them with ``mujoco.batch.Batch``.

Bit-identity: a tree's dynamics in MuJoCo use only that tree's dofs (no contacts; the models
here have none), so a replica computes exactly what the single model computes;
``tests/test_engine.py`` checks that every layout gives identical trajectories.  Models with
equality constraints are not replicated (the constraint solver works on all trees at once, so
its iterations could couple them).

Replica ``r`` is the model's spec attached with the prefix ``r{r}/`` (replica 0 keeps the
original names; the others carry no geoms, cameras, lights, sites or materials: the models'
geoms are visual only and the physics comes from explicit inertials), so its qpos, qvel, ctrl
and body ids are those of the model plus ``r`` times the model's sizes (checked when a layout is
built). MuJoCo's automatic reset is disabled in replicated models: a reset would restart every
replica of the simulation, not just the one that diverged; the engine detects and stops diverged
paths itself.
"""

from __future__ import annotations

import copy
import math
import threading
from typing import Any

import mujoco
import numpy as np

from ..errors import PostureError

_CACHE: dict[tuple[Any, ...], mujoco.MjModel] = {}
_CACHE_LOCK = threading.RLock()  # threads of a sweep may build layouts together
#: Replicated models kept (the most recently used).
CACHE_SIZE = 32
#: Most replicas in one simulation: building a replicated model grows quadratically with the
#: count (MjSpec attach: 0.7 s for 250, 6 s for 1000), and beyond a few hundred paths one
#: simulation per thread gains nothing.
MAX_REPLICAS = 256


def can_replicate(model: Any) -> bool:
    """Whether ``model``'s paths may share a simulation (no equality constraints)."""
    return model.mjmodel.neq == 0


def choose_replicas(model: Any, n_paths: int, n_threads: int) -> int:
    """Replicas per simulation: on one thread all the paths in one simulation (its state
    arrays are then live per-path views, no copies), else about two simulations per thread
    (for balance); at most ``MAX_REPLICAS`` (then equal simulations of fewer)."""
    if not can_replicate(model):
        return 1
    if n_threads == 1:
        sims = 1
    elif n_paths < 2 * n_threads:
        return 1
    else:
        sims = 2 * n_threads
    sims = max(sims, math.ceil(n_paths / MAX_REPLICAS))
    return math.ceil(n_paths / sims)


def skip_absent_stages(m: mujoco.MjModel) -> int:
    """Disable the pipeline stages ``m`` has nothing for; returns the flags added.

    Springs and dampers (no joint stiffness, damping or tendons, and no gravity compensation or
    fluid forces, which MuJoCo computes in the same stage) and the constraint stage (no
    equality, limit, friction loss, contact or pair) then cost nothing: about 8% of a DIP
    step.  A disabled stage with nothing to compute changes no number, so trajectories are
    bit-identical to the unmodified model (``tests/test_engine.py``); a model with any such
    element keeps the stage.
    """
    d = mujoco.mjtDisableBit
    flags = 0
    # MuJoCo's passive stage also computes gravity compensation and fluid forces, and skips
    # all of it when springs and dampers are both disabled: keep it for such models
    other_passive = m.ngravcomp or m.opt.density > 0 or m.opt.viscosity > 0
    if not other_passive and m.ntendon == 0 and not m.jnt_stiffness.any():
        flags |= int(d.mjDSBL_SPRING)
    if not other_passive and m.ntendon == 0 and not m.dof_damping.any():
        flags |= int(d.mjDSBL_DAMPER)
    contacts = m.npair or bool(((m.geom_contype | m.geom_conaffinity) != 0).any())
    if (m.neq == 0 and m.ntendon == 0 and not m.jnt_limited.any()
            and not m.dof_frictionloss.any() and not contacts):
        flags |= int(d.mjDSBL_CONSTRAINT)
    added = flags & ~int(m.opt.disableflags)
    m.opt.disableflags |= flags
    return added


def _spec(model: Any, physics_only: bool = False) -> mujoco.MjSpec:
    spec = model.spec()
    if physics_only:  # replicas are never rendered: drop what only the renderer needs
        for kind in ("geoms", "cameras", "lights", "sites", "materials", "textures", "keys"):
            for element in list(getattr(spec, kind)):
                spec.delete(element)
    return spec


def replicated_model(model: Any, replicas: int, plugin: Any = None) -> mujoco.MjModel:
    """``model`` with ``replicas`` copies as separate trees (cached per model and count);
    ``plugin`` (a :class:`posture_mj.native.NativeLaw`): the copies' actuators of the law
    driven by one instance of the native feedback plugin, one group per copy."""
    if replicas == 1 and plugin is None:
        return model.mjmodel
    if replicas > 1 and not can_replicate(model):
        raise PostureError(f"model {model.name!r} has equality constraints and cannot be "
                           "replicated; use replicas=1")
    key = (model.name, tuple(sorted((k, str(v)) for k, v in model.params.items())), replicas,
           None if plugin is None else (plugin.law, plugin.actuators, plugin.slots, plugin.mode,
                                        plugin.noise, plugin.platform))
    with _CACHE_LOCK:  # one build per key, also when threads ask together
        if key in _CACHE:
            _CACHE[key] = _CACHE.pop(key)  # most recently used last
            return _CACHE[key]
        rep = _build_replicated(model, replicas, plugin)
        _CACHE[key] = rep
        while len(_CACHE) > CACHE_SIZE:
            del _CACHE[next(iter(_CACHE))]
        return rep


def _build_replicated(model: Any, replicas: int, plugin: Any = None) -> mujoco.MjModel:
    """Compile ``model`` with ``replicas`` copies and check the layout contract."""
    parent = _spec(model)
    roots = [b for b in parent.worldbody.bodies]
    for k in list(parent.keys):
        parent.delete(k)
    for r in range(1, replicas):
        child = _spec(model, physics_only=True)
        for body in roots:
            parent.worldbody.add_frame().attach_body(child.body(body.name), f"r{r}/", "")
    if plugin is not None:  # one instance for all replicas, a group of actuators per replica
        from ..native import add_plugin

        names = [mujoco.mj_id2name(model.mjmodel, mujoco.mjtObj.mjOBJ_ACTUATOR, int(a))
                 for a in plugin.actuators]
        add_plugin(parent, plugin, groups=replicas,
                   actuators=[("" if r == 0 else f"r{r}/") + name
                              for r in range(replicas) for name in names])
    parent.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
    rep = parent.compile()
    base = model.mjmodel
    sizes = ("nq", "nv", "nu", "nbody")
    if any(getattr(rep, s) - (0 if s != "nbody" else 1)
           != replicas * (getattr(base, s) - (0 if s != "nbody" else 1)) for s in sizes):
        raise PostureError(f"replicating {model.name!r} did not give {replicas} copies")
    for r in (1, replicas - 1) if replicas > 1 else ():  # the layout contract: offsets are
        # r times the sizes
        for j in range(base.njnt):
            name = mujoco.mj_id2name(base, mujoco.mjtObj.mjOBJ_JOINT, j)
            jr = mujoco.mj_name2id(rep, mujoco.mjtObj.mjOBJ_JOINT, f"r{r}/{name}")
            if rep.jnt_qposadr[jr] != base.jnt_qposadr[j] + r * base.nq:
                raise PostureError(f"replica {r} of {model.name!r} is not laid out in order")
        for a in range(base.nu):
            name = mujoco.mj_id2name(base, mujoco.mjtObj.mjOBJ_ACTUATOR, a)
            if mujoco.mj_name2id(rep, mujoco.mjtObj.mjOBJ_ACTUATOR, f"r{r}/{name}") != (
                    a + r * base.nu):
                raise PostureError(f"replica {r} of {model.name!r} is not laid out in order")
    if plugin is not None:  # one instance drives every replica's actuators of the law
        want = np.full(replicas * base.nu, -1)
        for r in range(replicas):
            want[np.asarray(plugin.actuators) + r * base.nu] = 0
        if not np.array_equal(rep.actuator_plugin, want) or rep.nplugin != 1:
            raise PostureError(f"the native plugin of {model.name!r} does not drive its "
                               "actuators in every replica")
    return rep


DirectForces = tuple[slice, np.ndarray]


def rollout_model(model: Any, replicas: int, dt: float | None = None,
                  direct_forces: bool = True,
                  plugin: Any = None) -> tuple[mujoco.MjModel, DirectForces | None]:
    """A copy of ``model`` with ``replicas`` copies, prepared as the engine steps it: time step
    ``dt``, MuJoCo's automatic reset off (it would restart every replica; the engine stops
    diverged paths itself), the stages it has nothing for skipped, and for plain joint motors
    (unless ``direct_forces`` is False) the actuation stage off; returns it and
    :func:`direct_joint_forces` of the model (None when the actuators are used).  ``plugin``
    (a :class:`posture_mj.native.NativeLaw`): with the native feedback plugin on its
    actuators; the actuation stage is then used in its ``"actuator"`` mode and off in its
    ``"applied"`` mode (the plugin writes ``qfrc_applied`` itself, the engine the others)."""
    m = copy.copy(replicated_model(model, replicas, plugin))
    if dt is not None:
        m.opt.timestep = dt
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
    skip_absent_stages(m)
    direct = direct_joint_forces(model.mjmodel) if direct_forces and plugin is None else None
    applied = plugin is not None and plugin.mode == "applied"
    if applied and direct_joint_forces(model.mjmodel) is None:
        raise PostureError(f"the applied native mode needs plain joint motors; {model.name!r} "
                           "has other actuators")
    if direct is not None or applied:  # the engine writes gear * ctrl into qfrc_applied
        m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_ACTUATION)
    return m, direct


def plain_motors(m: mujoco.MjModel) -> np.ndarray:
    """Per actuator: a plain motor on a hinge or slide joint, whose force is exactly ``gear
    ctrl`` on that joint's dof (fixed gain 1, no bias, dynamics, limits, clamping, armature,
    damping, delay or plugin, one control input, a scalar gear; the joint without an
    actuator force limit)."""
    joint = int(mujoco.mjtTrn.mjTRN_JOINT)
    hinge_or_slide = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
    joints = np.where(m.actuator_trntype == joint, m.actuator_trnid[:, 0], 0)
    return ((m.actuator_trntype == joint)
            & (m.actuator_dyntype == int(mujoco.mjtDyn.mjDYN_NONE))
            & (m.actuator_gaintype == int(mujoco.mjtGain.mjGAIN_FIXED))
            & (m.actuator_biastype == int(mujoco.mjtBias.mjBIAS_NONE))
            & (m.actuator_gainprm[:, 0] == 1.0)
            & ~m.actuator_ctrllimited.astype(bool) & ~m.actuator_forcelimited.astype(bool)
            & (m.actuator_armature == 0) & (m.actuator_damping == 0)
            & ~m.actuator_dampingpoly.reshape(m.nu, -1).any(axis=1)
            & (m.actuator_delay == 0) & (m.actuator_plugin < 0) & (m.actuator_ctrlnum == 1)
            & ~m.actuator_gear[:, 1:].any(axis=1)
            & np.isin(m.jnt_type[joints], hinge_or_slide)
            & ~m.jnt_actfrclimited[joints].astype(bool)
            & ~m.actuator_ctrlspec.reshape(m.nu, -1).any(axis=1))


def direct_joint_forces(m: mujoco.MjModel) -> DirectForces | None:
    """``(dofs, gear)`` when every actuator of ``m`` is a plain motor on its own hinge or slide
    joint (without an actuator force range on the joint): then actuator ``a`` adds
    ``gear[a] * ctrl[a]`` to ``qfrc_actuator[dofs][a]`` and nothing else, and the engine
    writes those generalised forces into ``qfrc_applied`` itself, with MuJoCo's actuation
    stage disabled (about a fifth of a DIP step: transmission, actuator forces and their
    sparse map).  None when any actuator does more (dynamics, gains other than 1, bias,
    limits, damping, armature, delay, gravity compensation, a tendon or site transmission)
    or the dofs are not one increasing run; the engine then uses ``ctrl``.

    Same numbers: MuJoCo computes ``force = gain ctrl + 0`` with ``gain = 1`` and
    ``qfrc_actuator = 0 + moment force`` with ``moment = gear``, each rounding exactly as the
    single product ``gear ctrl``; and adds ``qfrc_applied`` and ``qfrc_actuator`` (one of
    them zero) to the same smooth force (``tests/test_engine.py`` replays the engine's controls
    through the actuated model bit for bit).
    """
    nu = m.nu
    if nu == 0 or m.opt.disableflags & int(mujoco.mjtDisableBit.mjDSBL_ACTUATION):
        return None
    if m.opt.disableactuator or m.nplugin or m.jnt_actgravcomp.any():
        return None
    if not plain_motors(m).all() or not np.array_equal(m.actuator_ctrladr, np.arange(nu)):
        return None
    joints = m.actuator_trnid[:, 0]
    dofs = m.jnt_dofadr[joints]
    if not np.array_equal(dofs, np.arange(dofs[0], dofs[0] + nu)):
        return None
    return slice(int(dofs[0]), int(dofs[0]) + nu), m.actuator_gear[:, 0].copy()
