"""Speed of the batched closed-loop simulator against python-control.

The standard case: static target, ideal width, quantized commands with law
(17), 10,000 trials x 2,000 steps of 51 ms, outcomes only (and, as a second
figure, with time series recorded every 10th step). The baseline is the same
closed loop run trial by trial as a python-control NonlinearIOSystem, timed in
the same run. Figures are medians over repeats.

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
        if key.startswith("trial_steps_per_s_") or key.startswith("baseline"):
            print(f"  {key:42s} {value:14.4g}")
    print(f"  {'ratio to python-control (1 core)':42s} {figures['ratio_1_core']:14.0f}x")
    print(f"  {'ratio to python-control (all cores)':42s} {figures['ratio_all_cores']:14.0f}x")
    print(
        f"  {'speed-up with ' + str(threads) + ' cores':42s} {figures['speedup_all_cores']:14.2f}x"
    )


if __name__ == "__main__":
    main()
