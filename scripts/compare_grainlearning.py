"""Side by side: refdem's sequential GP calibration and GrainLearning's iterative Bayesian filter
on the same calibration, the same model runs (through the same campaign store) and the same
budget of runs (issue 10 item 6).

GrainLearning (PyPI ``grainlearning``, Cheng et al. 2024, *GrainLearning: a Bayesian
uncertainty quantification toolbox for discrete and continuum numerical models of granular
materials*, JOSS 9(97) 6338) pins NumPy < 2, so this script runs in its own environment, the
*real* package driven through its public API (``BayesianCalibration.from_dict``):

    python -m venv /work/gl-venv
    /work/gl-venv/bin/pip install grainlearning==2.0.5 "numpy<2" "pandas<3" pluggy
    # --case funnel10 also needs refdem and its numba backend in that venv (worker processes
    # run the DEM there):
    /work/gl-venv/bin/pip install "numpy<2" "pandas<3" -e doe -e . -e backends/refdem_numba
    PYTHONPATH=.:doe:tests /work/gl-venv/bin/python scripts/compare_grainlearning.py \\
        --case standin --repeats 10 --budget 20 --out docs/grainlearning_standin.md

``--case standin``: the noisy two-parameter stand-in of the tests (tests/calibration_standin.py,
0.3° seed noise, known answer), ``--case funnel10``: the paper's funnel at 10 mm (μ_s, μ_r
soil–soil and μ_r soil–steel free over Table 5's climb range; DEM runs of ~20 s each on an idle
core: 2 repeats are about 100 runs, 17 min on 2 idle cores; docs/calibration_bayes.md has the result).  Every model run is one
seed (one DEM run), both methods get ``--budget`` runs; the accuracy is the error of the
*true* response at each method's answer (the stand-in's formulas) or, for the funnel, the mean
of ``--confirm`` new seeds there.
"""
from __future__ import annotations

import argparse
import contextlib
import io
import sys
import time
from pathlib import Path

import numpy as np

from refdem.calibration import Target, calibrate_bayes
from refdem.calibration.adapters import ExperimentEvaluator


def standin_case(store):
    import calibration_standin  # noqa: F401 - registers CalibrationStandin
    from calibration_standin import exact

    truth = (0.7, 0.25)
    e = exact(*truth)
    obs = [("CalibrationStandin", {"noise": 0.3}, "angle"), ("CalibrationStandin", {"noise": 0.3}, "angle2")]
    targets = [Target("angle", e["angle"], 0.0, 0.5), Target("angle2", e["angle2"], 0.0, 0.5)]

    def make(seed):
        # a fresh noise stream per repeat: seeds 1000·repeat + 1 (one run per point)
        return ExperimentEvaluator(obs, ["a", "b"], seeds=(1000 * seed + 1,), store=store,
                                   modules=("calibration_standin",), backend="numpy",
                                   name=f"compare-standin-{seed}")

    def true_error(x):
        t = exact(x["a"], x["b"])
        return np.array([t["angle"] - e["angle"], t["angle2"] - e["angle2"]])

    return {"names": ["a", "b"], "bounds": [(0.2, 1.2), (0.05, 0.6)], "targets": targets,
            "make": make, "true_error": true_error, "truth": dict(zip(["a", "b"], truth))}


def funnel_case(store, backend="numba", confirm=(101, 102, 103, 104, 105)):
    obs = [("FunnelRepose", {"particle_diameter": 0.010}, "angle_height_deg")]
    names = ["soil_soil.friction", "soil_soil.rolling_friction", "soil_wall.rolling_friction"]
    fixed = {"soil_soil.restitution": 0.6, "soil_wall.restitution": 0.38, "soil_wall.friction": 0.8}
    targets = [Target("funnel angle at 10 mm", 36.99, 0.0, 0.5)]

    def make(seed):
        return ExperimentEvaluator(obs, names, seeds=(1000 * seed + 1,), store=store, fixed=fixed,
                                   backend=backend, executor="processes", workers=2,
                                   name=f"compare-funnel10-{seed}")

    conf = ExperimentEvaluator(obs, names, seeds=tuple(confirm), store=store, fixed=fixed,
                               backend=backend, executor="processes", workers=2,
                               name="compare-funnel10-confirm")

    def true_error(x):
        (mean, _, _), = conf([x])
        return mean - 36.99

    return {"names": names, "bounds": [(0.2, 1.6), (0.01, 0.49), (0.05, 0.37)], "targets": targets,
            "make": make, "true_error": true_error, "truth": None}


def run_bayes(case, seed, budget, batch):
    ev = case["make"](seed)
    r = calibrate_bayes(ev, case["names"], case["bounds"], case["targets"], batch=batch,
                        max_evaluations=budget, seed=seed)
    return r.best, r.runs, r.converged


def run_grainlearning(case, seed, budget, samples):
    from grainlearning import BayesianCalibration
    from grainlearning.dynamic_systems import DynamicSystem

    ev = case["make"](seed)
    names = case["names"]
    used = [0]

    def callback(calib):
        params = calib.system.param_data
        pts = [dict(zip(names, map(float, p))) for p in params]
        res = ev(pts)
        used[0] += sum(m for _, _, m in res)
        calib.system.set_sim_data(np.array([mean for mean, _, _ in res])[:, :, None])

    t = case["targets"]
    calib = BayesianCalibration.from_dict({
        "num_iter": max(1, budget // samples),
        "callback": callback,
        "system": {"system_type": DynamicSystem, "param_names": names,
                   "param_min": [b[0] for b in case["bounds"]], "param_max": [b[1] for b in case["bounds"]],
                   "num_samples": samples, "obs_data": [[x.value] for x in t],
                   "obs_names": [x.label for x in t], "ctrl_data": [0.0],
                   # each observable weighted as in the GP calibration: by its scale²
                   "inv_obs_weight": [x.scale ** 2 for x in t], "sim_name": f"gl-{seed}"},
        "inference": {"Bayes_filter": {"ess_target": 0.3},
                      "sampling": {"max_num_components": 1, "random_state": seed}},
        "save_fig": -1,
    })
    if len(t) == 1:
        _one_observation_errors(calib)
    np.random.seed(seed)
    with contextlib.redirect_stdout(io.StringIO()):
        calib.run()
    best = dict(zip(names, map(float, calib.get_most_prob_params())))
    return best, used[0], None


def _one_observation_errors(calib) -> None:
    """GrainLearning 2.0.5's ``compute_errors`` divides by the observations' range (max − min),
    which is 0 with a single observation, so its first iteration raises (sklearn refuses the
    infinite errors).  Those errors only feed GrainLearning's optional stop tolerances
    (``error_tol``, ``gl_error_tol``, not set here), never its inference, so this instance
    divides by the observation's magnitude instead (the percentage error its docstring names)."""
    from sklearn.metrics import mean_absolute_error

    def compute_errors():
        sim, obs = calib.system.sim_data, calib.system.obs_data
        scale = float(np.max(np.abs(obs))) or 1.0
        calib.error_array = np.array([mean_absolute_error(obs.T / scale, sim[i, :, :].T / scale)
                                      for i in range(calib.system.num_samples)])
        calib.gl_errors.append(float(np.dot(calib.error_array, calib.inference.posterior)))

    calib.compute_errors = compute_errors


def _markdown(df) -> str:
    cols = [df.index.name or "", *df.columns]
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for idx, row in df.iterrows():
        lines.append("| " + " | ".join([str(idx), *(f"{v:.3g}" if isinstance(v, float) else str(v)
                                                     for v in row)]) + " |")
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--case", choices=("standin", "funnel10"), default="standin")
    p.add_argument("--repeats", type=int, default=10)
    p.add_argument("--budget", type=int, default=20, help="model runs per calibration")
    p.add_argument("--samples", type=int, default=5, help="GrainLearning's samples per iteration")
    p.add_argument("--batch", type=int, default=2, help="the GP calibration's points per round")
    p.add_argument("--store", default=None, help="run store (default: a temporary one)")
    p.add_argument("--out", default=None, help="write the table (markdown) here")
    a = p.parse_args(argv)
    import tempfile

    store = a.store or str(Path(tempfile.mkdtemp()) / "compare.sqlite")
    case = standin_case(store) if a.case == "standin" else funnel_case(store)
    rows = []
    for seed in range(a.repeats):
        for method, fn, arg in (("refdem bayes (GP + EI)", run_bayes, a.batch),
                                ("GrainLearning 2.0.5 (iBF)", run_grainlearning, a.samples)):
            t0 = time.perf_counter()
            best, runs, conv = fn(case, seed, a.budget, arg)
            err = np.atleast_1d(case["true_error"](best))
            rows.append({"method": method, "repeat": seed, "runs": runs, "converged": conv,
                         "max_abs_error": float(np.max(np.abs(err))), "wall_s": time.perf_counter() - t0,
                         **best})
            print(f"{method:28s} repeat {seed}: runs {runs:3d}, max |error| {np.max(np.abs(err)):.3f}, "
                  + ", ".join(f"{k} = {v:.4g}" for k, v in best.items()), flush=True)
    import pandas as pd

    df = pd.DataFrame(rows)
    tol = max(t.tolerance for t in case["targets"])
    summary = df.groupby("method").agg(
        repeats=("repeat", "count"), runs_median=("runs", "median"), runs_max=("runs", "max"),
        error_median=("max_abs_error", "median"), error_max=("max_abs_error", "max"),
        within_tolerance=("max_abs_error", lambda e: float(np.mean(e < tol))))
    text = (f"# refdem bayes vs GrainLearning: case {a.case}, budget {a.budget} runs, {a.repeats} repeats\n\n"
            f"Command: `{' '.join(['scripts/compare_grainlearning.py', *(argv or sys.argv[1:])])}`\n\n"
            "error = the largest |true response − target| over the targets at each method's answer "
            f"(tolerance {tol}); GrainLearning's answer is its most probable sample.\n\n"
            + _markdown(summary) + "\n")
    print(text)
    if a.out:
        Path(a.out).write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
