"""The ``posture-mj`` command line.

Bad input prints one line ``posture-mj: error: ...`` and exits with status 2 (``--debug`` shows
the traceback instead).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from .errors import PostureError, key_values


def _cmd_models(args: argparse.Namespace) -> int:
    from .models import available_models, model_definition

    for name in available_models():
        d = model_definition(name)
        print(f"{name:16s} {d.summary}")
        if args.verbose:
            print(f"    largest dt {d.max_dt_for(d.defaults):g} s: {d.max_dt_reason}")
            for k, v in d.defaults.items():
                p = d.parameters.get(k)
                if p is None:
                    print(f"    {k} = {v:g}")
                    continue
                unit = "" if p.unit == "-" else f" {p.unit}"
                zero = f"; 0: {p.zero}" if p.zero else ""
                print(f"    {k + ' = ' + format(v, 'g') + unit:32s} range {p.range_text:30s} "
                      f"{p.meaning}{zero}")
            for k, allowed in d.extra.get("choices", {}).items():
                print(f"    {k} = {allowed[0]!r}  (one of: {', '.join(map(repr, allowed))})")
    if args.verbose:
        print("Ranges: adult subjects (sources in the model cards); outside them load_model "
              "refuses unless check_ranges=False (--model-param check_ranges=false).")
    return 0


def _cmd_controllers(args: argparse.Namespace) -> int:
    from . import controllers
    from .native import build

    built = "built" if build.is_built() else "not built yet: builds on first use"
    noise = ("the controller and white platform noise drawn in the step" if build.noise_built()
             else "the noise drawn by the engine")
    for name in controllers.available():
        factory = controllers._REGISTRY[name]
        doc = (factory.__doc__ or "").strip().splitlines()
        print(f"{name:16s} {doc[0] if doc else ''}")
        if hasattr(factory, "native_spec"):
            print(f"{'':16s} native path: yes ({built})")
    print(f"native plugin: {build.library_path()} ({built}; {noise})")
    return 0


def _perturbation(args: argparse.Namespace):
    """The sum of ``--sigma-w``, every ``--perturbation`` and ``--perturbation-file``."""
    from .perturbations import WhiteNoise, parse_perturbation

    parts = []
    if args.sigma_w:
        parts.append(WhiteNoise(args.sigma_w))
    given = args.perturbation
    for text in [given] if isinstance(given, str) else given or ():
        parts.append(parse_perturbation(text))
    if getattr(args, "perturbation_file", None):
        from .perturbations import Displacement

        parts.append(Displacement.from_csv(args.perturbation_file))
    if not parts:
        return None
    total = parts[0]
    for p in parts[1:]:
        total = total + p
    return total


def column_units(model: Any) -> dict[str, str]:
    """Unit of every paper state and force column of ``model``: rad, rad/s, N m for
    coordinates made of hinges; m, m/s, N for slides; "" for a mix."""
    import mujoco

    c = model.coordinates
    m = model.mjmodel
    out: dict[str, str] = {}
    for i, name in enumerate(c.coordinate_names):
        kinds = {int(m.jnt_type[m.joint(j).id]) for j, w in zip(c.joints, c.matrix[i], strict=True)
                 if w}
        hinge = kinds == {int(mujoco.mjtJoint.mjJNT_HINGE)}
        slide = kinds == {int(mujoco.mjtJoint.mjJNT_SLIDE)}
        unit = "rad" if hinge else "m" if slide else ""
        out[name] = unit
        out[name + "dot"] = unit + "/s" if unit else ""
        out[c.force_names[i]] = "N m" if hinge else "N" if slide else ""
    return out


def _peak_text(name: str, value: float, unit: str) -> str:
    extra = f" ({value * 180.0 / 3.141592653589793:.3g} deg)" if unit == "rad" else ""
    return f"|{name}| {value:.4g}{' ' + unit if unit else ''}{extra}"


def run_simulation(args: argparse.Namespace, out: Path) -> dict[str, Any]:
    """Simulate as the ``simulate`` command does; write the trajectory, summary and figure."""
    from .models import load_model
    from .plotting import plot_trajectory
    from .rollout.engine import simulate

    model = load_model(args.model, **key_values(args.model_param, "--model-param"))
    cparams = key_values(args.controller_param, "--controller-param")
    if args.sigma_v is not None:
        cparams["noise_std"] = args.sigma_v
    controller: Any = args.controller
    delay = getattr(args, "delay", None)
    if delay:  # the Delayed wrapper around the controller made by name
        from .controllers import Delayed, make

        controller = Delayed(make(controller or model.default_controller, model,
                                  **cparams), delay)
        cparams = {}
    start = time.perf_counter()
    traj = simulate(
        model,
        controller,
        duration=args.duration,
        dt=args.dt,
        n_paths=args.n_paths,
        seed=args.seed,
        perturbation=_perturbation(args),
        sample_rate=args.sample_rate,
        control_rate=args.control_rate,
        n_threads=args.threads,
        fall_angle=True if args.fall_angle is None else args.fall_angle,
        controller_params=cparams or None,
        progress=False if args.quiet else None,
        initial_state=_initial_state(args),
        warn_ended=False,  # the summary below reports paths that ended early
    )
    wall = time.perf_counter() - start
    out.mkdir(parents=True, exist_ok=True)
    traj_path = traj.save(out / "trajectory.npz")
    fig = plot_trajectory(traj, out / f"{model.name}.png")
    n_steps = round(traj.metadata["duration"] / traj.metadata["dt"])
    summary = traj.summary()
    summary.update({
        "wall_time_s": wall,
        "us_per_path_step": 1e6 * wall / (n_steps * traj.n_paths),
        "controller": traj.metadata["controller"],
        "perturbation": traj.metadata["perturbation"],
        "seed": traj.metadata["seed"],
        "dt": traj.metadata["dt"],
        "files": {"trajectory": traj_path.name, "figure": fig.name},
        "units": column_units(model),
    })
    from .atomic import write_text

    write_text(out / "summary.json", json.dumps(summary, indent=2) + "\n")  # atomic
    return summary


def _initial_state(args: argparse.Namespace) -> Any:
    """``--initial-state`` (paper state) or ``--initial-qpos`` / ``--initial-qvel`` (MuJoCo
    state), as ``simulate``'s ``initial_state``."""
    state = getattr(args, "initial_state", None)
    qpos, qvel = getattr(args, "initial_qpos", None), getattr(args, "initial_qvel", None)
    if state is not None and (qpos is not None or qvel is not None):
        raise PostureError("give --initial-state (paper state) or --initial-qpos/--initial-qvel "
                           "(MuJoCo state), not both")
    if state is not None:
        return _floats(state, "--initial-state")
    out = {}
    if qpos is not None:
        out["qpos"] = _floats(qpos, "--initial-qpos")
    if qvel is not None:
        out["qvel"] = _floats(qvel, "--initial-qvel")
    return out or None


def _cmd_simulate(args: argparse.Namespace) -> int:
    out = Path(args.out)
    summary = run_simulation(args, out)
    if not args.quiet:
        cols = summary["columns"]
        units = summary.get("units", {})
        peaks = ", ".join(_peak_text(k, v["max_abs"], units.get(k, "")) for k, v in cols.items()
                          if not k.endswith("dot"))
        print(f"{summary['model']}: {summary['n_paths']} paths x {summary['duration']:g} s in "
              f"{summary['wall_time_s']:.1f} s ({summary['us_per_path_step']:.2f} us/path-step)")
        print(f"  peak {peaks}")
        if summary["ended_early"]:
            kinds = ", ".join(f"{k}: {v}" for k, v in summary["ended_early"].items())
            print(f"  ended early: {summary['n_paths'] - summary['n_completed']} path(s) "
                  f"({kinds}; end_time / end_reason in the trajectory)")
        print(f"  wrote {out / 'trajectory.npz'}, {out / 'summary.json'}, "
              f"{out / summary['files']['figure']}")
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    from .render_backend import select_backend

    backend = select_backend(None)  # before anything imports mujoco
    out = Path(args.out)
    print("posture-mj demo: double inverted pendulum on a noisy platform "
          "(Askarian & van den Bogert, sigma_w = 0.4, sigma_v = 0.5)")
    sim = argparse.Namespace(
        model="dip_platform", controller=None, duration=20.0, dt=None, n_paths=8, seed=1,
        sigma_w=0.4, sigma_v=None, perturbation=None, sample_rate=100.0, control_rate=None,
        threads=None, model_param=None, controller_param=None, quiet=args.quiet,
        fall_angle=None, initial_state=None, initial_qpos=None, initial_qvel=None, delay=None)
    sim_out = out / "dip_platform"
    summary = run_simulation(sim, sim_out)
    th = summary["columns"]
    print(f"  {summary['n_paths']} paths x {summary['duration']:g} s in "
          f"{summary['wall_time_s']:.1f} s; peak |theta1| = {th['theta1']['max_abs']:.3f} rad, "
          f"|theta2| = {th['theta2']['max_abs']:.3f} rad")
    print(f"  wrote {sim_out}/trajectory.npz, summary.json, dip_platform.png")
    from .posturography.cli import demo_lab  # lab protocol: multisine platform, FRF vs theory

    start, lab = time.perf_counter(), out / "lab"
    frf = demo_lab(lab, quiet=True)["frf"]["platform"]["theta1"]
    print(f"lab example: DIP on a multisine platform ({len(frf['frequencies_hz'])} frequencies, "
          f"{time.perf_counter() - start:.1f} s); wrote {lab}/posturography.json, bode.png "
          "(sway FRF against the linearised model), stabilogram.png, cop_com.png")
    from .models import available_models
    from .render import save_video

    print(f"videos ({backend}): each model, {DEMO_VIDEO['duration']:g} s with its default "
          f"controller under the model's render perturbation")
    for name in available_models():
        start = time.perf_counter()
        traj = _simulate_for_render(name, duration=DEMO_VIDEO["duration"], seed=1, n_paths=1,
                                    quiet=True)
        video = save_video(traj, out / f"{name}.mp4", 0, width=DEMO_VIDEO["width"],
                           height=DEMO_VIDEO["height"], fps=DEMO_VIDEO["fps"], camera="side")
        print(f"  wrote {video} ({time.perf_counter() - start:.1f} s)")
    return 0


#: Size and length of the demo videos.
DEMO_VIDEO = {"duration": 5.0, "width": 480, "height": 360, "fps": 25.0}


def _simulate_for_render(name: str, *, duration: float, seed: int, n_paths: int,
                         quiet: bool, controller: str | None = None,
                         perturbation: Any = None):
    """Simulate a model for a video: its default controller, the model's render perturbation."""
    from .models import load_model
    from .render import default_perturbation
    from .rollout.engine import simulate

    model = load_model(name)
    if perturbation is None:
        perturbation = default_perturbation(model)
    return simulate(model, controller, duration=duration, n_paths=n_paths, seed=seed,
                    perturbation=perturbation, progress=False if quiet else None)


def _floats(text: str, what: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise PostureError(f"{what} must be comma-separated numbers, got {text!r}") from None
    if not values:
        raise PostureError(f"{what} must list at least one number, got {text!r}")
    return values


def _cmd_render(args: argparse.Namespace) -> int:
    from .render_backend import check_name, select_backend

    check_name(args.backend)
    stills = _floats(args.still, "--still") if args.still is not None else None
    backend = select_backend(args.backend)  # before anything imports mujoco
    from . import render
    from .trajectory import Trajectory

    source = args.source
    is_file = source.endswith(".npz") or Path(source).is_file()
    out = Path(args.out) if args.out else Path("out/render") / (
        f"{Path(source).stem}.mp4" if is_file else f"{source}.mp4")
    if stills is None:
        render.check_output(out, render.VIDEO_SUFFIXES)
    even = stills is None and out.suffix.lower() == ".mp4"
    quality = args.quality or ("high" if stills is not None else "fast")
    render.check_quality(quality)
    view = {"width": args.width, "height": args.height, "camera": args.camera,
            "overlays": not args.no_overlays, "columns": args.columns, "quality": quality}
    if is_file:
        _refuse_simulation_options(args)
        traj = Trajectory.load(source)
    else:
        from .models import load_model

        model = load_model(source)
        render.check_camera(model, args.camera)
        render.check_size(args.width, args.height, even=even)
        n_paths = args.n_paths
        if n_paths is None:
            wanted = [p for p in args.path.split(",") if p.strip().isdigit()]
            n_paths = max([int(p) + 1 for p in wanted] or [1])
        perturbation = None
        if args.perturbation or args.sigma_w:
            perturbation = _perturbation(args)
        traj = _simulate_for_render(source, duration=args.duration, seed=args.seed,
                                    n_paths=n_paths, quiet=True, controller=args.controller,
                                    perturbation=perturbation)
    start = time.perf_counter()
    if stills is not None:
        if args.start is not None or args.end is not None:
            raise PostureError("--start/--end select a video's time span; with --still give "
                               "the times of the stills")
        files = render.save_stills(traj, stills, out, args.path, **view)
        what = ", ".join(str(f) for f in files)
    else:
        files = [render.save_video(traj, out, args.path, fps=args.fps, start=args.start,
                                   end=args.end, **view)]
        what = str(files[0])
    print(f"wrote {what} ({backend}, {time.perf_counter() - start:.1f} s)")
    return 0


#: ``render`` options that only apply when the source is a model name, with their defaults.
_SIMULATION_OPTIONS = {"duration": 5.0, "seed": 0, "n_paths": None, "controller": None,
                       "sigma_w": 0.0, "perturbation": None}


def _refuse_simulation_options(args: argparse.Namespace) -> None:
    """A trajectory file is rendered as recorded: options that would simulate are refused."""
    given = [f"--{k.replace('_', '-')}" for k, default in _SIMULATION_OPTIONS.items()
             if getattr(args, k, default) != default]
    if given:
        raise PostureError(f"{', '.join(given)} only appl{'ies' if len(given) == 1 else 'y'} "
                           "when rendering a model name; a "
                           "trajectory file is rendered as recorded (use --start/--end to pick "
                           "a time span)")


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from . import reproductions

    if args.out is None:
        args.out = f"out/reproduce/{args.name}"
    results = reproductions.run(args.name, args.out, quick=args.quick, fresh=args.fresh,
                                keep_checkpoint=args.keep_checkpoint,
                                options={"lab_pipeline": args.lab_pipeline})
    print(f"reproduce {args.name}: wrote {args.out}/results.json and "
          f"{len(results.get('figures', []))} figure(s)")
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    from .bench import run_benchmarks

    run_benchmarks(quick=args.quick, json_path=args.json, n_threads=args.threads)
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="posture-mj",
        description="MuJoCo standing-balance models, controllers and batched rollouts.",
    )
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("models", help="list the models")
    p.add_argument("-v", "--verbose", action="store_true", help="show the parameters")
    p.set_defaults(func=_cmd_models)

    p = sub.add_parser("controllers", help="list the controllers (built-in and plugins)")
    p.set_defaults(func=_cmd_controllers)

    p = sub.add_parser("simulate", help="simulate a model; write trajectory.npz, summary.json, PNG")
    p.add_argument("model", help="model name (see `posture-mj models`)")
    p.add_argument("--controller", default=None, help="controller name (default: the paper's)")
    p.add_argument("--duration", type=float, default=10.0, help="simulated time, s (10)")
    p.add_argument("--dt", type=float, default=None, help="physics step, s (model default)")
    p.add_argument("--n-paths", type=int, default=8, help="number of paths (8)")
    p.add_argument("--seed", type=int, default=0, help="random seed (0)")
    p.add_argument("--sigma-w", type=float, default=0.0,
                   help="white-noise platform acceleration, m s^-2 sqrt(Hz) (0)")
    p.add_argument("--sigma-v", type=float, default=None,
                   help="controller noise on the generalised forces, N m sqrt(s) "
                        "(controller default)")
    p.add_argument("--perturbation", action="append", default=None, metavar="KIND:KEY=VALUE,...",
                   help="base signal; repeat or join with '+' to add signals. Displacements "
                        "(m): 'ramp_hold:distance=0.05,ramp_time=0.5,start=0.5', "
                        "'multisine:amplitudes=0.005 0.004,frequencies=0.1 0.2', "
                        "'prts:amplitude=0.04,step_time=0.25', "
                        "'band_noise:rms=0.01,f_lo=0.1,f_hi=2'; accelerations (m/s^2): "
                        "'white:sigma=0.4', 'sine:amplitude=1,frequency=0.5', "
                        "'step:amplitude=1,time=2', 'ramp:amplitude=1,start=1,stop=2'; "
                        "axes=NAME picks base joints (see docs/posturography.md)")
    p.add_argument("--perturbation-file", default=None, metavar="CSV",
                   help="platform displacement record (m): a CSV with a header row, a 'time' "
                        "column (s) and one column per base joint it moves (e.g. 'platform', "
                        "or 'platform_x' and 'platform_y'); added to the other signals")
    p.add_argument("--sample-rate", type=float, default=100.0, help="recording rate, Hz (100)")
    p.add_argument("--fall-angle", type=float, default=None,
                   help="stop a path when a paper angle exceeds this, rad "
                        "(default: the model's criterion, pi/2)")
    p.add_argument("--control-rate", type=float, default=None,
                   help="controller rate, Hz (physics rate)")
    p.add_argument("--threads", type=int, default=None, help="threads (all CPUs)")
    p.add_argument("--initial-state", default=None, metavar="X1,X2,...",
                   help="initial paper state, rad and rad/s, e.g. '0.05,0,0.03,0' for the DIP "
                        "(theta1, theta1dot, theta2, theta2dot); default: the home keyframe")
    p.add_argument("--initial-qpos", default=None, metavar="Q1,Q2,...",
                   help="initial MuJoCo qpos (all joints, model order) instead of a paper state")
    p.add_argument("--initial-qvel", default=None, metavar="V1,V2,...",
                   help="initial MuJoCo qvel (all dofs, model order)")
    p.add_argument("--delay", type=float, default=None, metavar="SECONDS",
                   help="feedback delay: the controller's output acts this late (Delayed)")
    p.add_argument("--model-param", action="append", metavar="KEY=VALUE",
                   help="model parameter, e.g. body_mass=70 (repeatable)")
    p.add_argument("--controller-param", action="append", metavar="KEY=VALUE",
                   help="controller parameter, JSON value, e.g. "
                        "'gains=[[950,185,175,50],[45,60,290,26]]' (repeatable)")
    p.add_argument("--out", default="out/simulate", help="output folder (out/simulate)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar or report")
    p.set_defaults(func=_cmd_simulate)

    p = sub.add_parser("demo", help="the quick-start job: simulations, figures and one video "
                                    "per model under out/")
    p.add_argument("--out", default="out", help="output folder (out)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_demo)

    p = sub.add_parser("render", help="render a trajectory or a model's simulation: MP4/GIF "
                                      "video or PNG stills (headless)")
    p.add_argument("source", metavar="MODEL_OR_TRAJECTORY",
                   help="a trajectory .npz, or a model name (simulated first with its default "
                        "controller)")
    p.add_argument("--out", default=None,
                   help="video file .mp4 or .gif (out/render/NAME.mp4); with --still, the PNGs "
                        "are named OUTSTEM_tTIMEs.png")
    p.add_argument("--camera", default="side",
                   help="a camera of the model (every model has front and side), or track: follows "
                        "the CoM (side)")
    p.add_argument("--backend", default=None,
                   help="OpenGL backend: egl or osmesa (default: MUJOCO_GL, else egl, else "
                        "osmesa)")
    p.add_argument("--path", default="0",
                   help="path index, comma list for a grid side by side, or all (0)")
    p.add_argument("--fps", type=float, default=30.0, help="frames per second (30)")
    p.add_argument("--width", type=int, default=640, help="width of each view, pixels (640)")
    p.add_argument("--height", type=int, default=480, help="height of each view, pixels (480)")
    p.add_argument("--still", default=None, metavar="T1,T2,...",
                   help="write PNG stills at these times (s) instead of a video")
    p.add_argument("--columns", type=int, default=None, help="grid columns (ceil(sqrt(n)))")
    p.add_argument("--quality", default=None,
                   help="fast (no antialiasing) or high (the model's 4x antialiasing); "
                        "default: fast for videos, high for stills")
    p.add_argument("--no-overlays", action="store_true",
                   help="no CoM, support, platform or text overlays")
    p.add_argument("--start", type=float, default=None,
                   help="start of the video, s (the trajectory's start)")
    p.add_argument("--end", type=float, default=None,
                   help="end of the video, s (the trajectory's end)")
    g = p.add_argument_group("when MODEL_OR_TRAJECTORY is a model name")
    g.add_argument("--duration", type=float, default=5.0, help="simulated time, s (5)")
    g.add_argument("--seed", type=int, default=0, help="random seed (0)")
    g.add_argument("--n-paths", type=int, default=None, help="paths to simulate (as --path needs)")
    g.add_argument("--controller", default=None, help="controller (the model's default)")
    g.add_argument("--sigma-w", type=float, default=0.0,
                   help="white-noise base acceleration, m s^-2 sqrt(Hz)")
    g.add_argument("--perturbation", action="append", default=None,
                   help="base signal as for simulate, repeatable (default: the model's render "
                        "perturbation, a gentle sinusoidal push)")
    p.set_defaults(func=_cmd_render)

    p = sub.add_parser("reproduce", help="reproduce a paper's simulations (figures + results.json)")
    p.add_argument("name", help="reproduction name (e.g. hou, chow, askarian)")
    p.add_argument("--quick", action="store_true", help="shorter runs with the same outcomes")
    p.add_argument("--out", default=None, help="output folder (out/reproduce/NAME)")
    p.add_argument("--fresh", action="store_true",
                   help="hou, chow: discard the checkpoint of an interrupted run (OUT/.checkpoint) "
                        "and start afresh (default: resume from it; askarian resumes from "
                        "OUT/sweeps, delete that to start afresh)")
    p.add_argument("--keep-checkpoint", action="store_true",
                   help="hou, chow: keep OUT/.checkpoint after the results are written (a rerun "
                        "then only analyses and plots)")
    p.add_argument("--lab-pipeline", default=None,
                   choices=["end", "interval", "id_backward", "id_central"],
                   help="askarian: the lab measurement pipeline of Fig. 3 beside the ideal one "
                        "(end when the engine has force_sampling, else id_backward)")
    p.set_defaults(func=_cmd_reproduce)

    p = sub.add_parser("bench", help="rollout benchmarks against peers (us per path-step)")
    p.add_argument("--quick", action="store_true", help="short runs (about a minute)")
    p.add_argument("--json", default=None, help="write the results to this JSON file")
    p.add_argument("--threads", type=int, default=None, help="threads for the engine (all CPUs)")
    p.set_defaults(func=_cmd_bench)

    from .identification.cli import add_parser as add_identify_parser

    add_identify_parser(sub)  # posture-mj identify direct|indirect TRAJECTORY.npz
    from .posturography.cli import add_parser as add_analyze_parser

    add_analyze_parser(sub)  # posture-mj analyze TRAJECTORY.npz
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except PostureError as exc:
        if args.debug:
            raise
        print(f"posture-mj: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # output piped into a reader that stopped (| head): not an error
        sys.stderr.close()
        return 0
    except KeyboardInterrupt as exc:
        detail = str(exc)  # checkpoint.Interrupted: what is saved, how to resume
        print(f"posture-mj: interrupted{': ' + detail if detail else ''}", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
