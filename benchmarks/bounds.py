"""Sound upper bounds of C_M: boxes per second, and the time to each gap.

For each case (paper_static and paper_circle with the paper's small and
large gains, and paper_static's box at half its size, +-5%), the lower bound
comes from `robustvt cm`'s search (2e4 samples); then the branch and bound
runs for --seconds and reports its boxes per second, the first time at which
the gap (upper / lower - 1) fell to 10%, 5%, 2% and 1%, and the gap reached.
Also the cost of one enclosure by python-flint's arb ball arithmetic (the
natural extension, no gradient) against robustvt's compiled interval kernel
(value and gradient), the measurement behind the choice of enclosure.

    python benchmarks/bounds.py [--seconds S] [--boxes N] [--cases NAME,...] [--json]

--boxes N bounds N boxes per case instead (no time limit): the gap reached for
a given number of boxes does not depend on the machine or its load, so it
compares two versions of the enclosure on a shared machine.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
import types
from pathlib import Path

import numpy as np

from robustvt.analysis.bounds import SLOTS, Problem, bound_supremum
from robustvt.analysis.constants import analyse
from robustvt.model import interaction
from robustvt.study.schema import load_study
from robustvt.study.space import Space

STUDIES = Path(__file__).parent.parent / "studies"
CASES = {
    "paper_static_small": ("paper_static", "paper_small", 1.0),
    "paper_static_large": ("paper_static", "paper_large", 1.0),
    "paper_circle_small": ("paper_circle", "paper_small", 1.0),
    "paper_circle_large": ("paper_circle", "paper_large", 1.0),
    "paper_static_5pct": ("paper_static", "paper_small", 0.5),
}
GAPS = (0.10, 0.05, 0.02, 0.01)


def case_study(name, scale):
    text = (STUDIES / f"{name}.toml").read_text()
    if scale != 1.0:
        text = text.replace("[uncertainty]", f"[uncertainty]\nscale = {scale}")
    return load_study(text)


def run_case(name, gains, scale, seconds, boxes=None):
    study = case_study(name, scale)
    report, _ = analyse(study, alpha=gains, samples=20_000)
    problem = Problem(Space(study), report.gains, "ratio")
    problem.evaluate(*problem.initial_boxes())  # compiled outside the clock
    result = bound_supremum(
        problem,
        lower=report.C_M,
        time_limit=np.inf if boxes else seconds,
        gap=0.0,
        evaluations=boxes,
    )
    reached = {}
    for g in GAPS:
        hit = [t for t, lo, up in result.history if up <= lo * (1 + g)]
        reached[f"{g:.0%}"] = hit[0] if hit else None
    return {
        "dimension": problem.dim,
        "lower": result.lower,
        "upper": result.upper,
        "gap": result.gap,
        "boxes": result.boxes,
        "boxes_per_s": result.boxes / result.seconds,
        "seconds": result.seconds,
        "time_to_gap_s": reached,
    }


def arb_box_cost(repeat=200):
    """Seconds per box: one arb enclosure of the ratio (natural extension) on paper_static."""
    import flint

    study = load_study(STUDIES / "paper_static.toml")
    problem = Problem(Space(study), study.gains.values(), "ratio")

    class _Arb:
        sin = staticmethod(lambda x: x.sin())
        cos = staticmethod(lambda x: x.cos())

    entries = types.FunctionType(
        interaction.interaction_entries.__code__,
        {**interaction.interaction_entries.__globals__, "np": _Arb},
    )
    mid = 0.5 * (problem.lower + problem.upper)
    rad = 0.01 * (problem.upper - problem.lower)
    nom = problem.space.nominal

    def enclose():
        v = {n: flint.arb(float(c)) for n, c in zip(SLOTS, problem.constv, strict=True)}
        v |= {
            n: flint.arb(float(m), float(r))
            for n, m, r in zip(problem.names, mid, rad, strict=True)
        }

        def phys(k):
            return flint.arb(getattr(nom, k)) * (1 + v[f"{k}.rel"]) + v[f"{k}.abs"]

        n = [flint.arb(1), v["n[0]"], v["n[1]"]]
        X = [flint.arb(x) - v["rho"] * c for x, c in zip(problem.space.xbar, n, strict=True)]
        zero = flint.arb(0)
        e = entries(*X, v["phi"], v["theta"], zero, zero, zero, *map(phys, ("fx", "fy", "W", "dy")))
        h = entries(
            *X, v["phi"] + v["tilt_bias"], v["theta"], zero, zero, zero,
            *(flint.arb(getattr(nom, k)) for k in ("fx", "fy", "W", "dy")),
        )  # fmt: skip
        B = flint.arb_mat(3, 3, list(e[2:11]))
        for i in range(3):
            B[i, 1] = B[i, 1] * flint.arb(nom.D) / phys("D")
        Bh = flint.arb_mat(3, 3, list(h[2:11]))
        E = flint.arb_mat(3, 3, [1, 0, 0, 0, 1, 0, 0, 0, 1]) - B * Bh.inv()
        M = E * flint.arb_mat(3, 3, [problem.alpha[0], 0, 0, 0, problem.alpha[1], 0, 0, 0,
                                     problem.alpha[2]])  # fmt: skip
        q = sum(n[i] * M[i, j] * n[j] for i in range(3) for j in range(3))
        return q / sum(c * c for c in n)

    enclose()
    times = []
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(repeat):
            enclose()
        times.append((time.perf_counter() - t0) / repeat)
    return statistics.median(times)


def kernel_box_cost(repeat=20_000):
    study = load_study(STUDIES / "paper_static.toml")
    problem = Problem(Space(study), study.gains.values(), "ratio")
    mid = 0.5 * (problem.lower + problem.upper)
    rad = 0.01 * (problem.upper - problem.lower)
    lo, hi = np.tile(mid - rad, (repeat, 1)), np.tile(mid + rad, (repeat, 1))
    faces = np.zeros((repeat, 2), dtype=np.int64)
    problem.evaluate(lo[:10], hi[:10], faces[:10])
    times = []
    for _ in range(5):
        t0 = time.perf_counter()
        problem.evaluate(lo, hi, faces)
        times.append((time.perf_counter() - t0) / repeat)
    return statistics.median(times)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="per case (default 60)")
    parser.add_argument("--boxes", type=int, help="bound this many boxes per case, no time limit")
    parser.add_argument("--cases", default=",".join(CASES), help="comma-separated")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    figures = {"seconds": None if args.boxes else args.seconds, "boxes": args.boxes, "cases": {}}
    arb, kernel = arb_box_cost(), kernel_box_cost()
    figures["enclosure_s_per_box"] = {"arb_natural": arb, "robustvt_kernel_with_gradient": kernel}
    for name in args.cases.split(","):
        study, gains, scale = CASES[name]
        figures["cases"][name] = run_case(study, gains, scale, args.seconds, args.boxes)
    if args.json:
        print(json.dumps(figures))
        return
    print(f"one box: arb (no gradient) {arb * 1e6:.0f} us, robustvt kernel (value and gradient,")
    print(f"  all cores) {kernel * 1e6:.1f} us: {arb / kernel:.0f}x")
    budget = f"{args.boxes} boxes" if args.boxes else f"{args.seconds:g} s"
    print(f"sound upper bound of C_M, {budget} per case")
    head = "  case                 dim  lower     upper     gap   boxes/s  seconds  to 10% 5% 2% 1%"
    print(head)
    for name, c in figures["cases"].items():
        t = "  ".join("-" if v is None else f"{v:.0f}" for v in c["time_to_gap_s"].values())
        print(
            f"  {name:<20} {c['dimension']:>3}  {c['lower']:<8.4g}  {c['upper']:<8.4g}  "
            f"{c['gap']:<6.3g}  {c['boxes_per_s']:>7.0f}  {c['seconds']:>7.1f}  {t}"
        )


if __name__ == "__main__":
    main()
