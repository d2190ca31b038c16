"""Reproduction of Askarian & van den Bogert's identification study (Secs. 2.3-5).

``posture-mj reproduce askarian [--quick] --out DIR`` writes ``fig3_direct_approach.png``,
``table3_da_vs_ia.png``, ``tables12_ia_cost_variants.png`` and ``results.json``.

Setting (Sec. 2.3, App. C): ``dip_platform`` (Table 4 with ``Lc1 = 0.553 L1``, g = 9.81), the law
(4) with the gains (C-1) (``K24 = 26``; Table 2 prints 35 as the true value, compared with 26
here), controller noise ``sigma_v = 0.5``, white-noise platform acceleration ``sigma_w``, records
at 100 Hz.  Every number is computed from simulations; the paper's values appear only as
comparison values (``PAPER_*``).

* **Fig. 3** (direct approach, Sec. 5.1): per-path ``K_hat = -T X^+`` over a grid of ``sigma_w``
  from 0 to 0.4 (resumable sweep, :func:`posture_mj.identification.run_sweep`), mean and 95% CI
  over paths against the true gains, under two measurement pipelines of the same paths: the
  *ideal* one (each sampled state paired with the torque applied from it on, which its noise
  has not yet moved: unbiased at every level) and a *lab* one (``lab_pipeline``, CLI
  ``--lab-pipeline``: ``end``, the torque of the physics step that ended at the sample, when
  the engine has ``force_sampling``; otherwise ``id_backward``, inverse dynamics of the
  sampled kinematics with backward differences; also ``interval``, ``id_central``), whose
  torque noise has already moved the state: biased towards the plant inverse, as the paper
  reports, by the linear-theory limit ``K_b(sigma_w)``
  (:mod:`posture_mj.identification.theory`) drawn beside the means.  Path ``p`` uses the same
  standard-normal draws at every level (common random numbers), which the paper does not
  specify.
* **Table 3** (``sigma_w = 0.01``): DA over the level's paths (mean, SD *and* SE: the paper's
  "Mean +- SD" for N = 500 matches the SE) against the IA.
* **Tables 1-2** (``sigma_w = 0.4``): IA with the cost variants (all terms, velocities excluded,
  torques excluded, both excluded); gain mean +- SD over paths and the RMS of the reconstruction
  by the mean gains against one base data set (Table 1).

Settings the paper leaves unstated, and the choices made (both are reported where they matter):

* whether the IA base data contained controller noise: the IA is run on noise-free base data
  (then the true gains reproduce it exactly) *and* on base data with ``sigma_v = 0.5`` (the
  simulation of the IA has no noise, as the paper says);
* the initial guesses of the IA: ``K (1 + 0.2 U(-1, 1))`` per path;
* ``f_c`` of stop criterion 3: 1e6;
* the IA time step: the paper's 100 s base data, at a coarser step than the DA's (see
  ``results.json["protocol"]``), because the IA's 200 optimisations each simulate some 5-40
  batches of 9 rows x 100 s; the IA simulates at the same step as its base data, so the true
  gains reproduce noise-free base data exactly at any step.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from . import register

TRUE_GAINS = np.array([[950.0, 185.0, 175.0, 50.0], [45.0, 60.0, 290.0, 26.0]])
GAIN_NAMES = [f"K{i + 1}{j + 1}" for i in range(2) for j in range(4)]
SIGMA_V = 0.5

#: Paper, Table 3 (sigma_w = 0.01): IA (N = 20) and DA (N = 500) "Mean +- SD".
PAPER_TABLE3 = {
    "IA_mean": [951.21, 183.23, 172.16, 50.20, 45.43, 61.74, 289.10, 25.52],
    "IA_sd": [1.57, 2.00, 3.14, 1.16, 2.66, 4.46, 2.68, 1.16],
    "DA_mean": [938.44, 165.54, 165.82, 46.31, 55.62, 71.03, 297.41, 25.89],
    "DA_sd_as_printed": [12.22, 5.96, 5.23, 16.04, 12.92, 6.85, 5.18, 1.93],
}
#: Paper, Table 2 (sigma_w = 0.4, N = 20): mean, SD per cost variant (true K24 printed as 35).
PAPER_TABLE2 = {
    "exclude_velocities": {
        "mean": [953.21, 183.62, 169.23, 48.63, 46.11, 59.32, 287.46, 34.40],
        "sd": [8.41, 3.31, 14.08, 5.77, 2.95, 1.29, 4.96, 2.10]},
    "exclude_torques": {
        "mean": [954.72, 182.72, 165.27, 47.48, 46.82, 59.06, 286.14, 33.88],
        "sd": [10.91, 4.74, 19.68, 7.61, 3.94, 1.74, 6.84, 2.68]},
    "exclude_both": {
        "mean": [956.78, 181.92, 162.68, 46.68, 47.32, 58.77, 285.14, 33.66],
        "sd": [12.56, 5.50, 22.85, 8.54, 4.56, 2.01, 7.92, 2.99]},
}
#: The true values Table 2's means are printed against (K24 = 35 there; (C-1): 26).
PAPER_TABLE2_TRUE = np.array([950.0, 185.0, 175.0, 50.0, 45.0, 60.0, 290.0, 35.0])
#: Paper, Table 1 (sigma_w = 0.4): RMS of the reconstruction per cost variant.
PAPER_TABLE1 = {
    "exclude_velocities": {"theta1": 0.0002, "theta1dot": 0.0004, "theta2": 0.0003,
                           "theta2dot": 0.0008, "T1": 0.2569, "T2": 0.1102},
    "exclude_torques": {"theta1": 0.0002, "theta1dot": 0.0006, "theta2": 0.0003,
                        "theta2dot": 0.0008, "T1": 0.3500, "T2": 0.1229},
    "exclude_both": {"theta1": 0.0003, "theta1dot": 0.0009, "theta2": 0.0004,
                     "theta2dot": 0.0010, "T1": 0.4948, "T2": 0.1672},
}

#: IA cost variants: name -> (velocities, torques) in cost (6).
VARIANTS = {
    "all_terms": (True, True),
    "exclude_velocities": (False, True),
    "exclude_torques": (True, False),
    "exclude_both": (False, False),
}


@dataclass(frozen=True)
class Protocol:
    """Sizes of one run (``QUICK`` for tests, ``FULL`` the paper's DA protocol)."""

    da_sigmas: tuple[float, ...]
    da_paths: int
    da_duration: float
    da_dt: float
    da_chunk: int
    ia_paths: int
    ia_duration: float
    ia_dt: float
    ia_initial_rel: float = 0.2
    ia_max_batches: int = 40
    seed: int = 2016
    workers: int = 2
    note: str = ""


FULL = Protocol(
    da_sigmas=(0.0, 0.01) + tuple(round(0.02 * i, 10) for i in range(1, 21)),
    da_paths=100, da_duration=100.0, da_dt=1e-4, da_chunk=50,
    ia_paths=20, ia_duration=100.0, ia_dt=1e-3,
    note=("paper's DA protocol (100 s, dt 1e-4, 100 paths per level) on 22 levels (0, 0.01, "
          "0.02 .. 0.4 in steps of 0.02) instead of the paper's 401 (0.001 steps); Table 3's "
          "DA over the 100 paths of the 0.01 level (paper: 500); IA on the paper's 20 paths "
          "with 100 s base data, at dt 1e-3 (paper: 0.1 ms; the authors' MATLAB: 2^-11 s)"),
)
QUICK = Protocol(
    da_sigmas=(0.0, 0.01, 0.05, 0.1, 0.2, 0.4), da_paths=8, da_duration=5.0, da_dt=1e-3,
    da_chunk=4, ia_paths=2, ia_duration=2.0, ia_dt=1e-3, ia_max_batches=25,
    note=("quick: 6 levels x 8 paths x 5 s at dt 1e-3 for the DA (paper: 401 x 100 x 100 s "
          "at 1e-4; the bias limits do not depend on dt, the ideal pipeline's random error "
          "grows as dt shrinks, since the per-step torque noise is sigma_v / sqrt(dt)), IA on "
          "2 paths with 2 s base data at dt 1e-3 (paper: 20 paths, 100 s)"),
)


def ia_task(*, sigma: float, path: int, seed: int, duration: float, dt: float,
            base_noise: float, variants: list[str], initial_rel: float,
            max_batches: int) -> dict[str, Any]:
    """Worker: base data of one path, then the IA for each cost variant (same initial guess).

    Returns ``gains`` ``(n_variants, 2, 4)``, ``cost``, ``initial_cost``, ``success``,
    ``n_batches``, ``wall_time`` per variant, and ``initial_gains``.
    """
    from ..identification.indirect import (
        CostOptions,
        IndirectProblem,
        indirect_gains,
        perturbed_gains,
    )
    from ..perturbations import WhiteNoise
    from ..rollout.engine import simulate

    base = simulate("dip_platform", "state_feedback", duration=duration, dt=dt, paths=[path],
                    seed=seed, perturbation=WhiteNoise(sigma),
                    controller_params={"gains": TRUE_GAINS, "noise_std": base_noise},
                    n_threads=1, progress=False)
    k0 = perturbed_gains(TRUE_GAINS, initial_rel, seed, path)
    out: dict[str, list[Any]] = {k: [] for k in ("gains", "cost", "initial_cost", "success",
                                                 "n_batches", "wall_time", "true_cost")}
    for v in variants:
        vel, tq = VARIANTS[v]
        prob = IndirectProblem(base, 0, options=CostOptions(velocities=vel, torques=tq))
        true_cost = prob.cost(TRUE_GAINS).cost
        res = indirect_gains(prob, k0, max_batches=max_batches)
        for k, val in (("gains", res.gains), ("cost", res.cost),
                       ("initial_cost", res.initial_cost), ("success", res.success),
                       ("n_batches", res.n_batches), ("wall_time", res.wall_time),
                       ("true_cost", true_cost)):
            out[k].append(val)
    return {**{k: np.array(v) for k, v in out.items()}, "initial_gains": k0}


def _stats(g: np.ndarray) -> dict[str, list[float]]:
    n = g.shape[0]
    sd = g.std(axis=0, ddof=1) if n > 1 else np.zeros(g.shape[1:])
    return {"mean": g.mean(axis=0).ravel().tolist(), "sd": sd.ravel().tolist(),
            "se": (sd / np.sqrt(n)).ravel().tolist(), "n": int(n)}


def _row_rel_error(k: np.ndarray) -> float:
    """Largest |K - K_true| relative to the largest true gain of its row."""
    return float(np.max(np.abs(k - TRUE_GAINS) / np.abs(TRUE_GAINS).max(axis=1, keepdims=True)))


LAB_PIPELINES = ("end", "interval", "id_backward", "id_central")


def default_lab_pipeline() -> str:
    """``"end"`` when the engine has ``force_sampling``, else ``"id_backward"``."""
    from ..identification.sweep import force_sampling_supported

    return "end" if force_sampling_supported() else "id_backward"


@register("askarian")
def run(out: Path, quick: bool, lab_pipeline: str | None = None) -> dict[str, Any]:
    return run_protocol(out, QUICK if quick else FULL, lab_pipeline=lab_pipeline)


def run_protocol(out: Path, proto: Protocol, executor: Any = None,
                 progress: bool | None = None, lab_pipeline: str | None = None
                 ) -> dict[str, Any]:
    """Run the reproduction with the sizes of ``proto`` (resumable: sweeps under
    ``out/sweeps``); ``lab_pipeline``: one of :data:`LAB_PIPELINES` (default
    :func:`default_lab_pipeline`)."""
    from ..errors import PostureError
    from ..identification.indirect import CostOptions, IndirectProblem, reconstruction_rms
    from ..identification.sweep import SweepSpec, Task, run_sweep, run_tasks

    lab = default_lab_pipeline() if lab_pipeline is None else lab_pipeline
    if lab not in LAB_PIPELINES:
        raise PostureError(f"lab pipeline must be one of {', '.join(LAB_PIPELINES)}, got "
                           f"{lab!r}")
    t_start = time.perf_counter()
    out = Path(out)
    timings: dict[str, float] = {}
    # ---- Fig. 3 / Table 3 DA: direct-approach grid, ideal and lab pipelines ------------------
    spec = SweepSpec(sigmas=tuple(proto.da_sigmas), n_paths=proto.da_paths,
                     duration=proto.da_duration, dt=proto.da_dt, seed=proto.seed,
                     chunk_paths=proto.da_chunk, noise_std=SIGMA_V,
                     gains=tuple(map(tuple, TRUE_GAINS.tolist())), pipelines=("ideal", lab))
    t0 = time.perf_counter()
    sweep = run_sweep(spec, out / "sweeps" / f"direct-ideal+{lab}", executor=executor,
                      max_workers=proto.workers, progress=progress)
    timings["direct_sweep_s"] = time.perf_counter() - t0
    sig = np.array(proto.da_sigmas)
    mean, sd, sem, ci = sweep.mean(), sweep.std(), sweep.sem(), sweep.ci95()
    bias = mean - TRUE_GAINS

    def level(s: float) -> int:
        return int(np.argmin(np.abs(sig - s)))

    da_levels = {}
    for s in (0.0, 0.01, 0.4):
        i = level(s)
        da_levels[f"{sig[i]:g}"] = {
            "mean": mean[i].ravel().tolist(), "sd": sd[i].ravel().tolist(),
            "se": sem[i].ravel().tolist(), "bias": bias[i].ravel().tolist(),
            "bias_over_se": (bias[i] / np.where(sem[i] > 0, sem[i], np.nan)).ravel().tolist(),
            "max_row_relative_bias": _row_rel_error(mean[i]),
            "max_abs_theta_deg": float(np.degrees(np.nanmax(sweep.max_abs_state[i][:, [0, 2]]))),
        }
    i0, i4 = level(0.0), level(0.4)
    fig3 = {
        "sigmas": sig.tolist(), "n_paths": proto.da_paths, "gain_names": GAIN_NAMES,
        "mean": mean.reshape(len(sig), -1).tolist(), "sd": sd.reshape(len(sig), -1).tolist(),
        "se": sem.reshape(len(sig), -1).tolist(), "ci95": ci.reshape(len(sig), -1).tolist(),
        "true": TRUE_GAINS.ravel().tolist(),
        "levels": da_levels,
        "bias_larger_at_0_than_at_0.4": bool(
            _row_rel_error(mean[i0]) > _row_rel_error(mean[i4])),
        "K11_overestimated_at_0": bool(mean[i0, 0, 0] > TRUE_GAINS[0, 0]),
        "K11_bias_over_se_at_0": float(bias[i0, 0, 0] / sem[i0, 0, 0]),
        "paper": ("Fig. 3: biased towards the plant inverse at sigma_w = 0 (K11 overestimated); "
                  "bias and random error decrease with sigma_w; max joint rotation about 12 deg "
                  "at 0.4"),
        "completed_fraction": float(sweep.completed.mean()),
        "pipelines": _pipelines(sweep, sig, lab, 1.0 / spec.sample_rate, spec.dt),
    }
    # ---- IA: Tables 1-3 ---------------------------------------------------------------------
    ia_common = {"seed": proto.seed, "duration": proto.ia_duration, "dt": proto.ia_dt,
                 "initial_rel": proto.ia_initial_rel, "max_batches": proto.ia_max_batches}
    studies = {  # name -> (sigma, base noise, variants)
        "t12_noisefree": (0.4, 0.0, list(VARIANTS)),
        "t12_noisy": (0.4, SIGMA_V, list(VARIANTS)),
        "t3_noisefree": (0.01, 0.0, ["all_terms"]),
        "t3_noisy": (0.01, SIGMA_V, ["all_terms"]),
    }
    tasks = [Task(f"{name}_P{p:04d}", ia_task, {**ia_common, "sigma": s, "path": p,
                                                "base_noise": bn, "variants": vs})
             for name, (s, bn, vs) in studies.items() for p in range(proto.ia_paths)]
    manifest = {"kind": "askarian_indirect", **ia_common, "paths": proto.ia_paths,
                "studies": {k: [v[0], v[1], v[2]] for k, v in studies.items()},
                "true_gains": TRUE_GAINS.tolist()}
    t0 = time.perf_counter()
    ia_res, ia_stats = run_tasks(out / "sweeps" / "indirect", manifest, tasks,
                                 executor=executor, max_workers=proto.workers,
                                 progress=progress, label="indirect approach",
                                 weights=[len(t.kwargs["variants"]) for t in tasks])
    timings["indirect_s"] = time.perf_counter() - t0
    ia: dict[str, Any] = {}
    for name, (s, bn, vs) in studies.items():
        per = [ia_res[f"{name}_P{p:04d}"] for p in range(proto.ia_paths)]
        entry: dict[str, Any] = {"sigma_w": s, "base_controller_noise": bn}
        for j, v in enumerate(vs):
            g = np.array([r["gains"][j] for r in per])
            conv = np.array([bool(r["success"][j]) for r in per])
            entry[v] = {
                **_stats(g),
                "converged_only": _stats(g[conv]) if conv.any() else None,
                "median": np.median(g, axis=0).ravel().tolist(),
                "max_row_relative_error_per_path": [_row_rel_error(k) for k in g],
                "converged": [bool(r["success"][j]) for r in per],
                "n_batches": [int(r["n_batches"][j]) for r in per],
                "wall_time_s": [float(r["wall_time"][j]) for r in per],
                "cost": [float(r["cost"][j]) for r in per],
                "cost_at_true_gains": [float(r["true_cost"][j]) for r in per],
            }
        ia[name] = entry
    # Table 1: the mean gains of each variant simulated on data set 0's platform path, against
    # the motion simulated with the true gains there (noise-free: the paper's RMS values are far
    # below the controller noise); for the noisy setting also against its noisy base data
    t0 = time.perf_counter()
    from ..perturbations import WhiteNoise
    from ..rollout.engine import simulate

    refs = {}
    for noise in (0.0, SIGMA_V):
        base = simulate("dip_platform", "state_feedback", duration=proto.ia_duration,
                        dt=proto.ia_dt, paths=[0], seed=proto.seed, perturbation=WhiteNoise(0.4),
                        controller_params={"gains": TRUE_GAINS, "noise_std": noise},
                        n_threads=1, progress=False)
        refs[noise] = IndirectProblem(base, 0, options=CostOptions())
    table1: dict[str, Any] = {}
    for name in ("t12_noisefree", "t12_noisy"):
        table1[name] = {v: reconstruction_rms(refs[0.0], np.reshape(ia[name][v]["mean"], (2, 4)))
                        for v in VARIANTS}
    table1["t12_noisy_against_its_noisy_base_data"] = {
        v: reconstruction_rms(refs[SIGMA_V], np.reshape(ia["t12_noisy"][v]["mean"], (2, 4)))
        for v in VARIANTS}
    timings["table1_s"] = time.perf_counter() - t0
    # ---- Table 3 summary ----------------------------------------------------------------------
    i01 = level(0.01)
    table3 = {
        "sigma_w": float(sig[i01]),
        "DA": {"mean": mean[i01].ravel().tolist(), "sd": sd[i01].ravel().tolist(),
               "se": sem[i01].ravel().tolist(), "n": proto.da_paths,
               "duration_s": proto.da_duration, "dt_s": proto.da_dt},
        "IA_noisefree_base": ia["t3_noisefree"]["all_terms"],
        "IA_noisy_base": ia["t3_noisy"]["all_terms"],
        "true": TRUE_GAINS.ravel().tolist(),
        "paper": PAPER_TABLE3,
        "paper_DA_sd_if_printed_value_is_se": (np.array(PAPER_TABLE3["DA_sd_as_printed"])
                                               * np.sqrt(500)).tolist(),
        "DA_lab": fig3["pipelines"]["table3_comparison"],
    }
    figures = _figures(out, sig, ia, table3, fig3["pipelines"])
    total = time.perf_counter() - t_start
    da_path_s = len(sig) * proto.da_paths * proto.da_duration
    return {
        "paper": "Askarian & van den Bogert, Methods for Identification of Feedback Control "
                 "During Standing",
        "protocol": {**asdict(proto), "reduced": proto.note},
        "true_gains": TRUE_GAINS.ravel().tolist(), "gain_names": GAIN_NAMES,
        "sigma_v": SIGMA_V,
        "fig3_direct_approach": fig3,
        "table3": table3,
        "tables12_indirect": {"studies": ia, "paper_table2": PAPER_TABLE2,
                              "note": "Table 2 prints K24 = 35 as the true value; (C-1) and "
                                      "Table 3 give 26, which is simulated here"},
        "table1_rms": {"ours": table1, "paper": PAPER_TABLE1},
        "unstated_settings": {
            "ia_base_controller_noise": "both: noise-free base data and sigma_v = 0.5",
            "ia_initial_guess": f"K (1 + {proto.ia_initial_rel} U(-1, 1)) per path",
            "f_c": 1e6,
            "optimiser": "scipy.optimize.least_squares (trf) on the residuals of cost (6), "
                         "Jacobian by forward differences simulated as one batch of 1 + 8 rows",
            "common_random_numbers_across_sigma_levels": True,
            "table1_columns": "the paper's text names 'all terms', 'no velocities', 'neither' "
                              "but the table header 'exclude velocities / torques / both': all "
                              "four variants are run",
        },
        "timings_s": {**timings, "total": total},
        "throughput": {
            "direct_sweep": {k: v for k, v in sweep.stats.items() if k != "computed"},
            "direct_path_seconds": da_path_s,
            "indirect": {k: v for k, v in ia_stats.items() if k != "computed"},
        },
        "figures": figures,
    }


PIPELINE_LABELS = {
    "ideal": "ideal: torque from the sample on",
    "end": "lab: torque of the step ending at the sample",
    "interval": "lab: torque averaged over the interval before the sample",
    "id_backward": "lab: inverse dynamics, backward differences",
    "id_central": "lab: inverse dynamics, central differences",
}


def _pipelines(sweep: Any, sig: np.ndarray, lab: str, h: float, dt: float) -> dict[str, Any]:
    """Per pipeline and level: mean, SD, SE, bias and bias / SE of the 8 gains, the linear
    theory's limit beside them (continuous time, and exact for the Euler step ``dt`` of the
    simulations), and the comparison with Table 3's DA column."""
    from ..identification.theory import pipeline_limit

    out: dict[str, Any] = {"names": ["ideal", lab], "labels": PIPELINE_LABELS,
                           "sample_period_s": h, "dt_s": dt,
                           "theory": "linear theory about upright ((A-6) linearised), "
                                     "posture_mj.identification.theory.pipeline_limit: "
                                     "theory_limit in continuous time (K_b for 'end'), "
                                     "theory_limit_dt for the semi-implicit Euler step dt "
                                     "(the O(dt) corrections; the flags use it)"}
    fine = np.linspace(0.0, float(sig.max()), 41)
    for name in ("ideal", lab):
        m, sd, se = sweep.mean(name), sweep.std(name), sweep.sem(name)
        lim = pipeline_limit("dip_platform", TRUE_GAINS, SIGMA_V, sig, name, h)
        lim_dt = pipeline_limit("dip_platform", TRUE_GAINS, SIGMA_V, sig, name, h, dt=dt)
        safe = np.where(se > 0, se, 1.0)
        z = np.where(se > 0, (m - TRUE_GAINS) / safe, np.nan)
        zc = np.where(se > 0, (m - lim) / safe, np.nan)
        zt = np.where(se > 0, (m - lim_dt) / safe, np.nan)
        out[name] = {
            "levels": [{"sigma_w": float(s), "mean": m[i].ravel().tolist(),
                        "sd": sd[i].ravel().tolist(), "se": se[i].ravel().tolist(),
                        "bias": (m[i] - TRUE_GAINS).ravel().tolist(),
                        "bias_over_se": z[i].ravel().tolist(),
                        "theory_limit": lim[i].ravel().tolist(),
                        "theory_bias": (lim[i] - TRUE_GAINS).ravel().tolist(),
                        "mean_minus_theory_over_se": zc[i].ravel().tolist(),
                        "theory_limit_dt": lim_dt[i].ravel().tolist(),
                        "mean_minus_theory_dt_over_se": zt[i].ravel().tolist()}
                       for i, s in enumerate(sig)],
            "max_abs_bias_over_se": float(np.nanmax(np.abs(z))),
            "max_abs_mean_minus_theory_over_se": float(np.nanmax(np.abs(zc))),
            "max_abs_mean_minus_theory_dt_over_se": float(np.nanmax(np.abs(zt))),
            "theory_curve": {"sigma_w": fine.tolist(), "limit": pipeline_limit(
                "dip_platform", TRUE_GAINS, SIGMA_V, fine, name, h).reshape(
                len(fine), -1).tolist(), "limit_dt": pipeline_limit(
                "dip_platform", TRUE_GAINS, SIGMA_V, fine, name, h, dt=dt).reshape(
                len(fine), -1).tolist()},
        }
    # |mean - limit| / SE against a Student-t bound at family-wise 1% over all levels and
    # gains (Bonferroni; conservative, since common random numbers correlate the levels)
    from scipy import stats

    n = sweep.gains.shape[1]
    bound = float(stats.t.ppf(1 - 0.01 / (2 * sig.size * TRUE_GAINS.size), max(n - 1, 1)))
    out["z_bound"] = bound
    out["ideal_unbiased"] = out["ideal"]["max_abs_bias_over_se"] < bound
    out["lab_matches_theory"] = out[lab]["max_abs_mean_minus_theory_dt_over_se"] < bound
    z0 = np.abs(np.array(out[lab]["levels"][int(np.argmin(sig))]["bias_over_se"]))
    out["lab_gains_biased_at_lowest_level"] = int(np.sum(z0 > bound))
    i01 = int(np.argmin(np.abs(sig - 0.01)))
    paper_bias = np.array(PAPER_TABLE3["DA_mean"]) - TRUE_GAINS.ravel()
    cmp: dict[str, Any] = {"sigma_w": float(sig[i01]), "paper_bias": paper_bias.tolist()}
    for name in ("ideal", lab):
        e = out[name]["levels"][i01]
        b, tb = np.array(e["bias"]), np.array(e["theory_bias"])
        cmp[name] = {"bias": e["bias"], "se": e["se"], "bias_over_se": e["bias_over_se"],
                     "theory_bias": e["theory_bias"],
                     "signs_match_paper": int(np.sum(np.sign(b) == np.sign(paper_bias))),
                     "theory_signs_match_paper": int(np.sum(np.sign(tb) == np.sign(paper_bias))),
                     "paper_bias_over_ours": (paper_bias / np.where(b != 0, b, np.nan)).tolist()}
    out["table3_comparison"] = cmp
    return out


def _figures(out: Path, sig, ia, table3, pipes) -> list[str]:
    import matplotlib

    from ..atomic import save_figure

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    files = []
    fig, axes = plt.subplots(2, 4, figsize=(15, 8.0), sharex=True)
    colours = {"ideal": "C0", pipes["names"][1]: "C3"}
    for i in range(2):
        for j in range(4):
            ax = axes[i, j]
            g = 4 * i + j
            seen = [TRUE_GAINS[i, j], PAPER_TABLE3["DA_mean"][g]]
            for k, name in enumerate(pipes["names"]):
                lv = pipes[name]["levels"]
                m = np.array([e["mean"][g] for e in lv])
                seen += list(m) + list(np.array(pipes[name]["theory_curve"]["limit"])[:, g])
                ci95 = 1.96 * np.array([e["se"][g] for e in lv])
                ax.errorbar(sig + (k - 0.5) * 0.002, m, yerr=ci95, fmt="o", ms=3, capsize=2,
                            color=colours[name], label=f"DA mean, 95% CI ({name})")
                if name != "ideal":
                    tc = pipes[name]["theory_curve"]
                    ax.plot(tc["sigma_w"], np.array(tc["limit"])[:, g], "-",
                            color=colours[name], lw=1.2, alpha=0.8,
                            label=rf"linear theory $K_b(\sigma_w)$ ({name})")
                    ax.plot(tc["sigma_w"], np.array(tc["limit_dt"])[:, g], ":",
                            color="k", lw=1.0, alpha=0.7,
                            label=f"the same for Euler steps of dt = {pipes['dt_s']:g} s")
            ax.axhline(TRUE_GAINS[i, j], color="k", ls="--", lw=1, label="true K")
            ax.plot([0.01], [PAPER_TABLE3["DA_mean"][g]], "k*", ms=9,
                    label=r"paper Table 3 DA ($\sigma_w$ = 0.01)")
            lo, hi = float(np.nanmin(seen)), float(np.nanmax(seen))
            pad = 0.15 * max(hi - lo, 0.1 * abs(TRUE_GAINS[i, j]), 1.0)
            ax.set_ylim(lo - pad, hi + pad)  # the means and limits; wider error bars clipped
            ax.set_title(GAIN_NAMES[g])
            if i == 1:
                ax.set_xlabel(r"$\sigma_w$ (m s$^{-2}\sqrt{\mathrm{Hz}}$)")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=8, frameon=False)
    lab = pipes["names"][1]
    fig.suptitle("Fig. 3: direct-approach estimates against platform perturbation: "
                 f"{PIPELINE_LABELS['ideal']} (unbiased) vs {PIPELINE_LABELS[lab]} (biased "
                 "towards the plant inverse)", fontsize=10)
    fig.tight_layout()
    fig.subplots_adjust(bottom=0.15)  # room for the legend below the panels
    f = out / "fig3_direct_approach.png"
    save_figure(fig, f, dpi=110)  # atomic
    plt.close(fig)
    files.append(f.name)

    fig, ax = plt.subplots(figsize=(11, 4.5))
    x = np.arange(8)
    true = TRUE_GAINS.ravel()
    row_scale = np.repeat(np.abs(TRUE_GAINS).max(axis=1), 4)  # the row's largest gain
    lab = pipes["names"][1]
    lab_se = np.array(table3["DA_lab"][lab]["se"])
    rows = [("DA ideal (ours), SD", table3["DA"]["mean"], table3["DA"]["sd"]),
            (f"DA lab: {lab} (ours), SD", true + np.array(table3["DA_lab"][lab]["bias"]),
             lab_se * np.sqrt(table3["DA"]["n"])),
            ("IA noise-free base (ours)", table3["IA_noisefree_base"]["mean"],
             table3["IA_noisefree_base"]["sd"]),
            ("IA noisy base (ours)", table3["IA_noisy_base"]["mean"],
             table3["IA_noisy_base"]["sd"]),
            ("DA (paper)", PAPER_TABLE3["DA_mean"], PAPER_TABLE3["DA_sd_as_printed"]),
            ("IA (paper)", PAPER_TABLE3["IA_mean"], PAPER_TABLE3["IA_sd"])]
    for k, (label, m, s) in enumerate(rows):
        ax.errorbar(x + 0.12 * (k - 2.5), (np.array(m) - true) / row_scale * 100,
                    yerr=np.array(s) / row_scale * 100, fmt="o", capsize=2, label=label)
    ax.axhline(0, color="k", lw=1)
    ax.set_xticks(x, GAIN_NAMES)
    ax.set_ylabel("error (% of the row's largest true gain)")
    ax.set_title(r"Table 3: $\sigma_w$ = 0.01, mean $\pm$ SD over paths")
    ax.legend(fontsize=8)
    fig.tight_layout()
    f = out / "table3_da_vs_ia.png"
    save_figure(fig, f, dpi=110)  # atomic
    plt.close(fig)
    files.append(f.name)

    fig, axes = plt.subplots(1, 2, figsize=(13, 4.5), sharey=True)
    for ax, name, title in ((axes[0], "t12_noisefree", "noise-free base data"),
                            (axes[1], "t12_noisy", r"$\sigma_v$ = 0.5 (paper vs its K24 = 35)")):
        for k, v in enumerate(VARIANTS):
            e = ia[name][v]
            bar = ax.errorbar(x + 0.18 * (k - 1.5) - 0.04,
                              (np.array(e["mean"]) - true) / row_scale * 100,
                              yerr=np.array(e["sd"]) / row_scale * 100, fmt="o", capsize=2,
                              label=v.replace("_", " "))
            if name == "t12_noisy" and v in PAPER_TABLE2:  # the paper's, against its own
                paper = PAPER_TABLE2[v]  # printed true values (K24 = 35)
                ax.errorbar(x + 0.18 * (k - 1.5) + 0.04,
                            (np.array(paper["mean"]) - PAPER_TABLE2_TRUE) / row_scale * 100,
                            yerr=np.array(paper["sd"]) / row_scale * 100, fmt="s", mfc="none",
                            capsize=2, color=bar[0].get_color(),
                            label=f"paper Table 2, {v.replace('_', ' ')}")
        ax.axhline(0, color="k", lw=1)
        ax.set_xticks(x, GAIN_NAMES)
        ax.set_title(rf"Tables 1-2: IA at $\sigma_w$ = 0.4, {title}")
    axes[0].set_ylabel("error (% of the row's largest true gain), mean $\\pm$ SD")
    axes[0].legend(fontsize=8)
    axes[1].legend(fontsize=7, ncol=2)
    fig.tight_layout()
    f = out / "tables12_ia_cost_variants.png"
    save_figure(fig, f, dpi=110)  # atomic
    plt.close(fig)
    files.append(f.name)
    return files


def quick_protocol(**changes: Any) -> Protocol:
    """``QUICK`` with some sizes changed (tests, benchmarks)."""
    return replace(QUICK, **changes)
