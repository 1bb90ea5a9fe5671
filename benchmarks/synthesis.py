"""Speed of the gain design: 1e5 samples, min-gain, LP form, with constraint generation.

Times `robustvt.design.synthesis.design` on the shipped studies (drawing, constraint
generation, the worst-case search against the designed gains, and the
independent check with a fresh seed), median over repeats, and prints the
number of rounds and the final working-set size.

    python benchmarks/synthesis.py [--samples N] [--repeat R] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

from robustvt.design.synthesis import design
from robustvt.study.schema import load_study

STUDIES = Path(__file__).parent.parent / "studies"


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=100_000)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    figures = {"samples": args.samples, "repeat": args.repeat}
    design(load_study(STUDIES / "paper_static.toml", design={"samples": 1000}))  # compile
    for name in ("paper_static", "paper_circle"):
        study = load_study(STUDIES / f"{name}.toml", design={"samples": args.samples})
        times, report = [], None
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            report = design(study, objective="min-gain", form="lp").report
            times.append(time.perf_counter() - t0)
        figures[name] = {
            "seconds": statistics.median(times),
            "solver_seconds": report["solve_time_s"],
            "rounds": report["rounds"],
            "working_set": report["working_set"],
            "adversarial_added": report["adversarial_added"],
            "gains": report["gains"],
        }
    figures["seconds"] = figures["paper_static"]["seconds"]
    if args.json:
        print(json.dumps(figures))
        return
    print(f"gain design, min-gain, LP, {args.samples} samples, median of {args.repeat}")
    for name in ("paper_static", "paper_circle"):
        f = figures[name]
        print(
            f"  {name:13s} {f['seconds']:6.1f} s  (solver {f['solver_seconds']:.2f} s, "
            f"{f['rounds']} rounds, working set {f['working_set']}, "
            f"{f['adversarial_added']} added by search)"
        )


if __name__ == "__main__":
    main()
