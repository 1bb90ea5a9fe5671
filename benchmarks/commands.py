"""Wall time of the everyday commands, and the simulator against a plain numba loop.

Each command runs as a user runs it (``python -m robustvt ...`` in a fresh
process, imports and the kernels' cache included, output piped so that the
progress is the line-a-few-seconds kind), from this tree and from a baseline
tree (``--baseline``, default ``main``, extracted with ``git archive``), the
runs interleaved (A B B A ...) so that a shared machine's load falls on both
alike. For each: the median wall time, the ratio to the baseline's, and the
longest silence (seconds between two writes to stderr or stdout, from the
start to the exit).

- ``cm paper_static`` (1e5 samples) and ``cm paper_circle``, with and
  without the advice (both studies' gains fail, so the advice runs);
- ``gains paper_static``;
- ``sweep theorem1_sweep --trials 10``: 16 cells of 10 trials;
- the simulator (10,000 trials x 300 steps, static target, law (17),
  outcomes only, one core) against :func:`plain_loop`, the same workload in
  a numba loop written here with nothing but the model's entry functions:
  no configuration, no delay line, dropout, deadband or records. Both in this
  process, interleaved, after compiling.

    python benchmarks/commands.py [--repeat R] [--baseline REF] [--only NAME ...] [--json]

Timings on a shared machine are noise in seconds; the ratios (same run,
interleaved) and the load average printed with them are what to read.
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numba
import numpy as np

from robustvt.model.controller import SIGMA_MIN, control_entries
from robustvt.model.parameters import TABLE_I, XBAR, Quantizer, gains
from robustvt.model.plant import advance_entries, project_entries
from robustvt.model.quantization import MODES, robust_quantize_entries
from robustvt.model.simulation import simulate

ROOT = Path(__file__).resolve().parent.parent

#: name -> arguments of ``robustvt`` (a sweep gets ``--out`` in a fresh folder)
COMMANDS = {
    "cm paper_static --no-advice": ["cm", "paper_static", "--no-advice"],
    "cm paper_static (advice)": ["cm", "paper_static"],
    "cm paper_circle --no-advice": ["cm", "paper_circle", "--no-advice"],
    "cm paper_circle (advice)": ["cm", "paper_circle"],
    "gains paper_static": ["gains", "paper_static"],
    "sweep theorem1_sweep --trials 10": ["sweep", "theorem1_sweep", "--trials", "10"],
}


def baseline_tree(ref: str) -> Path:
    """The package of commit ``ref``, extracted once into a temporary folder (kept for reuse)."""
    sha = subprocess.run(
        ["git", "rev-parse", ref], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.strip()
    folder = Path(tempfile.gettempdir()) / f"robustvt-baseline-{sha[:12]}"
    if not (folder / "robustvt").is_dir():
        folder.mkdir(parents=True, exist_ok=True)
        archive = subprocess.run(
            ["git", "archive", sha, "robustvt", "studies"],
            cwd=ROOT,
            capture_output=True,
            check=True,
        ).stdout
        subprocess.run(["tar", "-x", "-C", str(folder)], input=archive, check=True)
    return folder


def timed_command(args: list[str], tree: Path) -> dict:
    """Run ``robustvt *args`` from ``tree``: wall seconds, longest silence, exit code."""
    with tempfile.TemporaryDirectory() as work:
        extra = ["--out", str(Path(work) / "out")] if args[0] == "sweep" else []
        env = dict(os.environ, PYTHONPATH=str(tree))
        start = time.perf_counter()
        writes = [start]
        proc = subprocess.Popen(
            [sys.executable, "-m", "robustvt", *args, *extra],
            cwd=work,
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
        )

        def watch(stream):
            while stream.read1(65536):  # returns as soon as anything was written
                writes.append(time.perf_counter())

        threads = [threading.Thread(target=watch, args=(s,)) for s in (proc.stdout, proc.stderr)]
        for t in threads:
            t.start()
        code = proc.wait()
        for t in threads:
            t.join()
        end = time.perf_counter()
    marks = sorted([*writes, end])
    return {
        "seconds": end - start,
        "silent": max(b - a for a, b in itertools.pairwise(marks)),
        "code": code,
    }


def command_figures(names, repeat: int, ref: str, this: str | None = None, warmup=1) -> dict:
    """Median seconds and longest silence of each command, this tree and the baseline.

    ``this``: a commit to time instead of the working tree (so that editing
    the tree while the benchmark runs changes nothing). ``warmup`` untimed
    runs of each command and tree first: the first run in a new folder
    compiles the kernels.
    """
    trees = {"this": ROOT if this is None else baseline_tree(this), "baseline": baseline_tree(ref)}
    out = {}
    for name in names:
        runs = {"this": [], "baseline": []}
        for which in ("this", "baseline"):  # untimed: numba's cache is keyed on the file paths
            for _ in range(warmup):
                timed_command(COMMANDS[name], trees[which])
        for i in range(repeat):
            for which in ("this", "baseline") if i % 2 == 0 else ("baseline", "this"):
                runs[which].append(timed_command(COMMANDS[name], trees[which]))
        fig = {}
        for which, rs in runs.items():
            fig[f"{which}_seconds"] = statistics.median(r["seconds"] for r in rs)
            fig[f"{which}_silent"] = max(r["silent"] for r in rs)
            fig[f"{which}_codes"] = sorted({r["code"] for r in rs})
        fig["ratio"] = fig["this_seconds"] / fig["baseline_seconds"]
        fig["load_average"] = os.getloadavg()[0]
        out[name] = fig
        print(f"  {name:36s} {_row(fig)}", file=sys.stderr, flush=True)
    return out


def _row(fig):
    return (
        f"this {fig['this_seconds']:7.1f} s (silent <= {fig['this_silent']:5.1f} s)   baseline "
        f"{fig['baseline_seconds']:7.1f} s (silent <= {fig['baseline_silent']:5.1f} s)   "
        f"ratio {fig['ratio']:5.2f}   load {fig['load_average']:.1f}"
    )


# --- the simulator against a plain numba loop ------------------------------------------


def _plain_loop_py(n_steps, T, starts, alpha, xbar, nom, q, final_error, band, last_out, lost):
    """The closed loop of the standard case, written plainly (nominal truth, static target).

    nom = (fx, fy, W, dy, D); q = (wheel step, tilt step, mode, law, sigma_min,
    tol, band from step). Outcomes: final error, band, the last step out of
    tolerance, the step the target was lost (-1 if never).
    """
    fx, fy, W, dy, D = nom[0], nom[1], nom[2], nom[3], nom[4]
    for i in numba.prange(starts.shape[0]):
        x, z, th, phi = 0.0, 0.0, 0.0, 0.0
        last_out[i], lost[i] = -1, -1
        band[i, 0], band[i, 1], band[i, 2] = 0.0, 0.0, 0.0
        for k in range(n_steps + 1):
            xi, yi, dx, Zc = project_entries(
                starts[i, 0], starts[i, 1], starts[i, 2], x, z, th, phi, fx, fy, W, dy, 0
            )
            if not (Zc > 0.0 and abs(xi) <= 160.0 and abs(yi) <= 120.0):
                lost[i] = k
                break
            e1, e2, e3 = xbar[0] - xi, xbar[1] - yi, xbar[2] - dx
            if abs(e1) > q[5] or abs(e2) > q[5] or abs(e3) > q[5]:
                last_out[i] = k
            if k >= q[6]:
                band[i, 0] = max(band[i, 0], abs(e1))
                band[i, 1] = max(band[i, 1], abs(e2))
                band[i, 2] = max(band[i, 2], abs(e3))
            if k == n_steps:
                final_error[i, 0], final_error[i, 1], final_error[i, 2] = e1, e2, e3
                break
            v, w, wt, sig, g1, g2, g3 = control_entries(
                xi, yi, dx, phi, th, 0.0, 0.0, 0.0, alpha[0], alpha[1], alpha[2],
                xbar[0], xbar[1], xbar[2], fx, fy, W, dy,
            )  # fmt: skip
            if not (abs(sig) >= q[4] and dx > 0.0):
                v, w, wt = 0.0, 0.0, 0.0
            ql, qr, qt = robust_quantize_entries(
                v, w, wt, g1, g2, g3, D, q[0], q[1], int(q[2]), q[3] != 0.0
            )
            x, z, th = advance_entries(x, z, th, 0.5 * (ql + qr), (qr - ql) / D, T)
            phi = phi + qt * T


plain_loop = numba.njit(parallel=True, cache=False, error_model="numpy")(_plain_loop_py)


def simulator_figures(trials: int, steps: int, repeat: int) -> dict:
    """Seconds (medians, one core) of simulate() and of plain_loop on the same trials."""
    rng = np.random.default_rng(np.random.SeedSequence(2026))
    starts = np.column_stack(
        [rng.uniform(-30, 30, trials), rng.uniform(0, 20, trials), rng.uniform(110, 160, trials)]
    )
    quantizer, nom = Quantizer(), TABLE_I
    alpha, xbar = gains("paper_small"), np.asarray(XBAR, dtype=float)
    k_band = int(np.ceil(0.75 * steps))
    q = np.array([quantizer.wheel_step, quantizer.tilt_step, MODES[quantizer.mode], 1.0])
    q = np.append(q, [SIGMA_MIN, 1.0, k_band])
    nominal = np.array([nom.fx, nom.fy, nom.W, nom.dy, nom.D])
    assert tuple(nom.image) == (320, 240), "the plain loop's image bounds are Table I's"
    final, band = np.empty((trials, 3)), np.empty((trials, 3))
    last_out, lost = np.empty(trials, np.int64), np.empty(trials, np.int64)

    def ours():
        return simulate(target_start=starts, n_steps=steps, quantizer=quantizer, record=False)

    def plain():
        plain_loop(steps, nom.T, starts, alpha, xbar, nominal, q, final, band, last_out, lost)

    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        result = ours()
        plain()  # both compiled (simulate's kernel from the cache) before timing
        same = bool(np.array_equal(result.outcomes.final_error, final, equal_nan=True))
        times = {"simulate": [], "plain": []}
        for i in range(repeat):
            for name in ("simulate", "plain") if i % 2 == 0 else ("plain", "simulate"):
                t0 = time.perf_counter()
                ours() if name == "simulate" else plain()
                times[name].append(time.perf_counter() - t0)
    finally:
        numba.set_num_threads(threads)
    med = {k: statistics.median(v) for k, v in times.items()}
    return {
        "trials": trials,
        "steps": steps,
        "repeat": repeat,
        "simulate_seconds": med["simulate"],
        "plain_seconds": med["plain"],
        "speed_vs_plain": med["plain"] / med["simulate"],
        "same_final_error": same,
        "load_average": os.getloadavg()[0],
    }


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--baseline", default="main", help="commit of the baseline tree")
    parser.add_argument("--this", help="commit to time instead of the working tree")
    parser.add_argument("--warmup", type=int, default=1, help="untimed runs of each first")
    parser.add_argument("--only", nargs="*", help="command names (see COMMANDS) or 'simulator'")
    parser.add_argument("--trials", type=int, default=10_000)
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    only = args.only or [*COMMANDS, "simulator"]
    print(
        f"load average {os.getloadavg()} on {os.cpu_count()} cores; median of {args.repeat}",
        file=sys.stderr,
    )
    figures = {}
    if "simulator" in only:
        figures["simulator"] = sim = simulator_figures(args.trials, args.steps, max(args.repeat, 5))
        print(
            f"  simulator {sim['trials']} x {sim['steps']}, 1 core: {sim['simulate_seconds']:.3f} s"
            f", plain numba loop {sim['plain_seconds']:.3f} s: {sim['speed_vs_plain']:.2f}x "
            f"(same final errors: {sim['same_final_error']}; load {sim['load_average']:.1f})",
            file=sys.stderr,
            flush=True,
        )
    names = [n for n in only if n in COMMANDS]
    if names:
        figures["commands"] = command_figures(
            names, args.repeat, args.baseline, args.this, args.warmup
        )
    if args.json:
        print(json.dumps(figures))


if __name__ == "__main__":
    main()
