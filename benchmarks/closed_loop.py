"""Speed of the batched closed-loop simulator against python-control.

The standard case: static target, ideal width, quantized commands with law
(17), 10,000 trials x 2,000 steps of 51 ms, outcomes only (and, as a second
figure, with time series recorded every 10th step). The baseline is the same
closed loop run trial by trial as a python-control NonlinearIOSystem, timed in
the same run; a second figure is the loop written with the public numpy array
functions (all trials per step), the alternative to numba. Figures are medians over repeats.

    python benchmarks/closed_loop.py [--trials N] [--steps K] [--repeat R] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numba
import numpy as np

from robustvt.parameters import Quantizer
from robustvt.reference import run_reference
from robustvt.simulation import simulate


def numpy_steps(starts, steps, quantizer):
    """The same loop written with the public numpy array functions, all trials per step."""
    from robustvt.control import control
    from robustvt.model import interaction
    from robustvt.plant import advance, project
    from robustvt.quantization import robust_quantize

    n = len(starts)
    pose, phi = np.zeros((n, 3)), np.zeros(n)
    alpha, xbar, still = (
        np.array([5 / 64, 6 / 16, 4 / 64]),
        np.array([0, 0, 35.0]),
        np.zeros((n, 3)),
    )
    for _ in range(steps):
        X, _ = project(starts, pose, phi, fx=294, fy=312, W=12, dy=5)
        u, _ = control(X, phi, pose[:, 2], still, alpha, fx=294, fy=312, W=12, dy=5)
        _, B, _ = interaction(X, phi, pose[:, 2], still, fx=294, fy=312, W=12, dy=5)
        q = robust_quantize(
            u,
            np.einsum("nmj,nm->nj", B, xbar - X),
            D=30,
            wheel_step=quantizer.wheel_step,
            tilt_step=quantizer.tilt_step,
        )
        vw = np.column_stack([0.5 * (q[:, 0] + q[:, 1]), (q[:, 1] - q[:, 0]) / 30])
        pose, phi = advance(pose, vw, 0.051), phi + q[:, 2] * 0.051


def median_time(fn, repeat):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=10_000)
    parser.add_argument("--steps", type=int, default=2_000)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--baseline-trials", type=int, default=3)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()

    rng = np.random.default_rng(np.random.SeedSequence(2026))
    n = args.trials
    starts = np.column_stack(
        [rng.uniform(-30, 30, n), rng.uniform(0, 20, n), rng.uniform(110, 160, n)]
    )
    quantizer = Quantizer()
    simulate(target_start=starts[:2], n_steps=5, quantizer=quantizer)  # compile

    figures = {"trials": n, "steps": args.steps, "repeat": args.repeat}
    threads = numba.config.NUMBA_NUM_THREADS
    for label, n_threads in (("1_core", 1), ("all_cores", threads)):
        numba.set_num_threads(n_threads)
        for rec_label, kwargs in (("", dict(record=False)), ("_recorded", dict(decimate=10))):
            seconds = median_time(
                lambda kw=kwargs: simulate(
                    target_start=starts, n_steps=args.steps, quantizer=quantizer, **kw
                ),
                args.repeat,
            )
            figures[f"trial_steps_per_s_{label}{rec_label}"] = n * args.steps / seconds
    numba.set_num_threads(threads)
    figures["cores"] = threads

    baseline_steps = min(args.steps, 2000)
    seconds = median_time(
        lambda: [
            run_reference(baseline_steps, target_start=s, quantizer=quantizer)
            for s in starts[: args.baseline_trials]
        ],
        args.repeat,
    )
    figures["baseline_trial_steps_per_s"] = args.baseline_trials * baseline_steps / seconds
    numpy_steps_run = 100  # a short run: the cost per step does not change
    seconds = median_time(lambda: numpy_steps(starts, numpy_steps_run, quantizer), args.repeat)
    figures["numpy_trial_steps_per_s"] = n * numpy_steps_run / seconds
    figures["trial_steps_per_s"] = figures["trial_steps_per_s_1_core"]
    figures["ratio_1_core"] = figures["trial_steps_per_s"] / figures["baseline_trial_steps_per_s"]
    figures["ratio_all_cores"] = (
        figures["trial_steps_per_s_all_cores"] / figures["baseline_trial_steps_per_s"]
    )
    figures["speedup_all_cores"] = (
        figures["trial_steps_per_s_all_cores"] / figures["trial_steps_per_s_1_core"]
    )
    if args.json:
        print(json.dumps(figures))
        return
    print(f"closed loop, {n} trials x {args.steps} steps, median of {args.repeat}")
    for key, value in figures.items():
        if key.startswith(("trial_steps_per_s_", "baseline")):
            print(f"  {key:42s} {value:14.4g}")
    print(
        f"  {'numpy array code (public functions)':42s} {figures['numpy_trial_steps_per_s']:14.4g}"
    )
    print(f"  {'ratio to python-control (1 core)':42s} {figures['ratio_1_core']:14.0f}x")
    print(f"  {'ratio to python-control (all cores)':42s} {figures['ratio_all_cores']:14.0f}x")
    print(
        f"  {'speed-up with ' + str(threads) + ' cores':42s} {figures['speedup_all_cores']:14.2f}x"
    )


if __name__ == "__main__":
    main()
