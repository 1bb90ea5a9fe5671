"""Speed of the batched closed-loop simulator against python-control.

The standard case: static target, ideal width, quantized commands with law
(17), 10,000 trials x 2,000 steps of 51 ms, outcomes only (and, as a second
figure, with time series recorded every 10th step). The baseline is the same
closed loop run trial by trial as a python-control NonlinearIOSystem, timed in
the same run; a second figure is the loop written with the public numpy array
functions (all trials per step), the alternative to numba. Figures are medians over repeats.

The robot as it is: the simulator of this tree with latency 0 and with
latency 3 against the simulator of another commit (``--baseline``, default
``main``: today's, before the delay line), each in its own process on one
core, the runs interleaved (A B B A ...) so that a shared machine's load falls
on both alike; medians of the times and their ratios (targets: latency 0
within 10 % of today's, latency 3 within 25 %). ``--latency-only`` runs this
part alone.

    python benchmarks/closed_loop.py [--trials N] [--steps K] [--repeat R] [--json]
        [--baseline REF] [--latency-only]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numba
import numpy as np

from robustvt.model.parameters import Quantizer
from robustvt.model.reference import run_reference
from robustvt.model.simulation import simulate


def numpy_steps(starts, steps, quantizer):
    """The same loop written with the public numpy array functions, all trials per step."""
    from robustvt.model.controller import control
    from robustvt.model.interaction import interaction
    from robustvt.model.plant import advance, project
    from robustvt.model.quantization import robust_quantize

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


#: A worker: compiles once, then times one simulate() per line of input (the latency).
WORKER = """
import sys, time
import numpy as np
from robustvt.model.parameters import Quantizer
from robustvt.model.simulation import simulate
n, steps = int(sys.argv[1]), int(sys.argv[2])
rng = np.random.default_rng(np.random.SeedSequence(2026))
starts = np.column_stack([rng.uniform(-30, 30, n), rng.uniform(0, 20, n), rng.uniform(110, 160, n)])
def run(latency):
    extra = {} if latency == 0 else {"latency": latency}  # today's simulate has no latency
    simulate(target_start=starts, n_steps=steps, quantizer=Quantizer(), record=False, **extra)
run(0)
print("ready", flush=True)
for line in sys.stdin:
    latency = int(line)
    t0 = time.perf_counter()
    run(latency)
    print(time.perf_counter() - t0, flush=True)
"""


def baseline_tree(ref: str) -> Path:
    """The package of commit ``ref``, extracted once into a temporary folder (kept for reuse)."""
    root = Path(__file__).resolve().parent.parent
    sha = subprocess.run(
        ["git", "rev-parse", ref], cwd=root, capture_output=True, text=True, check=True
    ).stdout.strip()
    folder = Path(tempfile.gettempdir()) / f"robustvt-baseline-{sha[:12]}"
    if not (folder / "robustvt").is_dir():
        folder.mkdir(parents=True, exist_ok=True)
        archive = subprocess.run(
            ["git", "archive", sha, "robustvt"], cwd=root, capture_output=True, check=True
        ).stdout
        subprocess.run(["tar", "-x", "-C", str(folder)], input=archive, check=True)
    return folder


def latency_figures(trials: int, steps: int, repeat: int, ref: str) -> dict:
    """Seconds (medians) of today's simulator and this one at latency 0 and 3, and ratios."""
    here = Path(__file__).resolve().parent.parent
    env = dict(os.environ, NUMBA_NUM_THREADS="1")
    workers = {}
    for name, path in (("baseline", baseline_tree(ref)), ("this", here)):
        workers[name] = subprocess.Popen(
            [sys.executable, "-c", WORKER, str(trials), str(steps)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
            env=dict(env, PYTHONPATH=str(path)),
            cwd=path,
        )
    for worker in workers.values():
        assert worker.stdout.readline().strip() == "ready"

    def timed(name, latency):
        worker = workers[name]
        worker.stdin.write(f"{latency}\n")
        worker.stdin.flush()
        return float(worker.stdout.readline())

    runs = [("baseline", 0), ("this", 0), ("this", 3)]
    times = {r: [] for r in runs}
    try:
        for i in range(repeat):
            for run in runs if i % 2 == 0 else runs[::-1]:  # interleaved, order alternating
                times[run].append(timed(*run))
    finally:
        for worker in workers.values():
            worker.stdin.close()
            worker.wait()
    med = {r: statistics.median(t) for r, t in times.items()}
    return {
        "latency_trials": trials,
        "latency_steps": steps,
        "latency_repeat": repeat,
        "baseline_ref": ref,
        "seconds_baseline": med[("baseline", 0)],
        "seconds_latency_0": med[("this", 0)],
        "seconds_latency_3": med[("this", 3)],
        "ratio_latency_0": med[("this", 0)] / med[("baseline", 0)],
        "ratio_latency_3": med[("this", 3)] / med[("baseline", 0)],
        "load_average": os.getloadavg()[0],
    }


def print_latency(figures):
    print(
        f"latency, {figures['latency_trials']} trials x {figures['latency_steps']} steps, "
        f"1 core, interleaved, median of {figures['latency_repeat']} "
        f"(load average {figures['load_average']:.2f} on {os.cpu_count()} cores)"
    )
    today = f"today ({figures['baseline_ref']}), s"
    print(f"  {today:42s} {figures['seconds_baseline']:14.4g}")
    for lat in (0, 3):
        ratio = figures[f"ratio_latency_{lat}"]
        print(
            f"  {f'latency {lat}, s':42s} {figures[f'seconds_latency_{lat}']:14.4g}"
            f"   {ratio:5.3f} x today's"
        )


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=10_000)
    parser.add_argument("--steps", type=int, default=2_000)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--baseline-trials", type=int, default=3)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--baseline", default="main", help="commit of today's simulator")
    parser.add_argument("--latency-only", action="store_true", help="the latency figures alone")
    args = parser.parse_args()
    latency = latency_figures(args.trials, args.steps, max(args.repeat, 5), args.baseline)
    if args.latency_only:
        print(json.dumps(latency)) if args.json else print_latency(latency)
        return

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
    figures |= latency
    if args.json:
        print(json.dumps(figures))
        return
    print_latency(latency)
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
