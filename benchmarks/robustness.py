"""Speed of the robustness constants: samples evaluated per second, and `robustvt cm`.

Evaluated samples per second: drawing i.i.d. samples of the static study and
computing the deficit's split and the three kinds (ratio, lambda_max of sym M,
|c|), median over repeats, on one core and on all cores. Then the wall-clock
time of `robustvt cm studies/paper_static.toml` (1e5 samples and the
worst-case search) in a fresh process, median over repeats.

    python benchmarks/robustness.py [--samples N] [--repeat R] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numba

from robustvt.analysis.deficit import deficit_terms
from robustvt.study.schema import load_study
from robustvt.study.space import Space

STUDY = Path(__file__).parent.parent / "studies" / "paper_static.toml"


def evaluate(space, alpha, n, seed):
    samples = space.draw(n, seed)
    terms = deficit_terms(samples, space.nominal, space.xbar)
    return terms.ratio(alpha).max(), terms.sym(alpha).max(), terms.c_norm(alpha).max()


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=100_000)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()

    study = load_study(STUDY)
    space = Space(study)
    alpha = study.gains.values()
    evaluate(space, alpha, 1000, 0)  # compile
    figures = {"samples": args.samples, "repeat": args.repeat}
    threads = numba.config.NUMBA_NUM_THREADS
    for label, n_threads in (("1_core", 1), ("all_cores", threads)):
        numba.set_num_threads(n_threads)
        times = []
        for rep in range(args.repeat):
            t0 = time.perf_counter()
            evaluate(space, alpha, args.samples, rep)
            times.append(time.perf_counter() - t0)
        figures[f"samples_per_s_{label}"] = args.samples / statistics.median(times)
    numba.set_num_threads(threads)
    figures["samples_per_s"] = figures["samples_per_s_1_core"]

    times = []
    for _ in range(max(1, args.repeat // 2)):
        t0 = time.perf_counter()
        subprocess.run(
            [sys.executable, "-m", "robustvt", "cm", str(STUDY), "--samples", "100000", "--json"],
            check=True,
            capture_output=True,
        )
        times.append(time.perf_counter() - t0)
    figures["cm_static_1e5_s"] = statistics.median(times)
    if args.json:
        print(json.dumps(figures))
        return
    print(f"robustness constants, static study, {args.samples} samples, median of {args.repeat}")
    print(f"  samples per second, 1 core        {figures['samples_per_s_1_core']:12.4g}")
    print(f"  samples per second, {threads} cores       {figures['samples_per_s_all_cores']:12.4g}")
    print(f"  robustvt cm (1e5 samples, search) {figures['cm_static_1e5_s']:12.2f} s")


if __name__ == "__main__":
    main()
