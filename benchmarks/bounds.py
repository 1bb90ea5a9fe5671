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
    python benchmarks/bounds.py --cores [--boxes N]
    python benchmarks/bounds.py --family [--seconds S] [--boxes N] [--only NAME,...]
    python benchmarks/bounds.py ... --no-slopes   # the same without the slope form: the before

--no-slopes bounds every box without the slope form (robustvt.analysis.bounds.SLOPES
False: the natural and mean-value forms alone, as before it): run it beside the same
command without it for the slope form's gain, per box and per second.

--boxes N bounds N boxes per case instead (no time limit): the gap reached for
a given number of boxes does not depend on the machine or its load, so it
compares two versions of the enclosure on a shared machine.

--cores: the branch and bound's rate (boxes/s) on paper_static with one thread
and with two, the same boxes each (a budget), and their ratio; with the load.

--family: the generated family (benchmarks/family.py, benchmarks/family/): per
study and gain set, the verdicts of `robustvt cm --prove` in decision mode (the
default: each supremum a verdict needs searched against its threshold) within
S seconds of proof (or a pool of N boxes), whether Theorem 1's verdict (and the
decay condition's, and for a moving target the ultimate bound's) was decided,
and the C_M gap of a gap-closing search of C_M alone within S seconds (or N
boxes); then the fraction decided and the median gap, static and moving apart.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
import types
from pathlib import Path

import numpy as np

from robustvt.analysis import bounds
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


def rates(boxes=200_000):
    """Boxes/s of one branch and bound on paper_static (the same boxes) on 1 and on 2 threads."""
    import os

    import numba

    study = load_study(STUDIES / "paper_static.toml")
    report, _ = analyse(study, samples=5000)
    problem = Problem(Space(study), report.gains, "ratio")
    problem.evaluate(*problem.initial_boxes())  # compiled outside the clock
    figures = {"boxes": boxes, "load_before": os.getloadavg()[0]}
    kernel = [0.0]  # CPU seconds inside the kernel (on one thread: all of its work)
    evaluate = problem.evaluate

    def timed(*args, **kwargs):
        t0 = time.process_time()
        try:
            return evaluate(*args, **kwargs)
        finally:
            kernel[0] += time.process_time() - t0

    object.__setattr__(problem, "evaluate", timed)
    for threads in (1, 2):
        numba.set_num_threads(threads)
        kernel[0] = 0.0
        cpu, wall = time.process_time(), time.perf_counter()
        result = bound_supremum(
            problem, lower=report.C_M, time_limit=np.inf, gap=0.0, evaluations=boxes
        )
        wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
        figures[f"{threads}_core"] = {
            "boxes_per_s": result.boxes / wall,
            "boxes_per_cpu_s": result.boxes / cpu,
            "cpu_share": cpu / wall,
            "serial_share": 1 - kernel[0] / cpu,
            "upper": result.upper,
        }
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    figures["ratio"] = figures["2_core"]["boxes_per_s"] / figures["1_core"]["boxes_per_s"]
    # Amdahl: the share of one thread's CPU outside the kernel stays serial on two cores
    f = figures["1_core"]["serial_share"]
    figures["amdahl_2_core_bound"] = 1 / (f + (1 - f) / 2)
    figures["load_after"] = os.getloadavg()[0]
    return figures


FAMILY = Path(__file__).parent / "family"


def family_row(path, gains, seconds, boxes, samples=None):
    """The verdicts decided within the budget, and C_M's gap, for one study and gain set."""
    study = load_study(path, **({} if samples is None else {"analysis": {"samples": samples}}))
    budget = {"evaluations": boxes // 4} if boxes else {"time_limit": seconds}
    report, _ = analyse(study, alpha=gains, prove=True, **budget)
    v = report.verdict
    moving = study.target.motion != "static"
    problem = Problem(Space(study), report.gains, "ratio")
    gap = bound_supremum(
        problem, lower=report.C_M, gap=0.0, time_limit=np.inf if boxes else seconds,
        evaluations=boxes,
    )  # fmt: skip
    ultimate = None
    if moving and v.status == "proved" and (report.C_N_upper or 0) > 0:
        ultimate = "proved" if v.ultimate_bound_proved is not None else "undecided"
    return {
        "moving": moving,
        "ball": study.region.radius is not None,
        "dimension": problem.dim,
        "gains": list(report.gains),
        "margin_found": v.margin - 1 if v.margin is not None else None,
        "theorem1": v.status,
        "decay": v.decay_status,
        "ultimate": ultimate,
        "decided": v.status != "undecided",
        "decision_seconds": report.proof["suprema"]["ratio"]["decision"]["seconds"],
        "decision_boxes": report.proof["suprema"]["ratio"]["decision"]["boxes"],
        "proof_seconds": report.proof["seconds"],
        "proof_boxes": report.proof["boxes"],
        "C_M": report.C_M,
        "C_M_gap": gap.gap,
        "C_M_upper": gap.upper,
        "gap_boxes": gap.boxes,
        "gap_seconds": gap.seconds,
    }


def run_family(seconds, boxes, only=None, samples=None, gain_sets=None):
    import os

    manifest = json.loads((FAMILY / "family.json").read_text())
    rows = {"load_before": os.getloadavg()[0], "seconds": None if boxes else seconds,
            "boxes": boxes, "rows": []}  # fmt: skip
    for name, entry in manifest["studies"].items():
        if only and name not in only:
            continue
        for label, gains in entry["gains"].items():
            if gain_sets and label not in gain_sets:
                continue
            row = family_row(FAMILY / entry["file"], gains, seconds, boxes, samples)
            row |= {"study": name, "gain_set": label, "aimed_margin": entry["aimed_margin"]}
            rows["rows"].append(row)
            print(_family_line(row), flush=True)
    rows["load_after"] = os.getloadavg()[0]
    rows["summary"] = family_summary(rows["rows"])
    return rows


def _family_line(r):
    margin = "-" if r["margin_found"] is None else f"{r['margin_found']:+.0%}"
    return (
        f"  {r['study']:<10} {r['gain_set']:<8} {'moving' if r['moving'] else 'static'} "
        f"{'ball' if r['ball'] else 'box '} {r['dimension']:>2}  margin {margin:>5}  "
        f"T1 {r['theorem1']:<9} decay {r['decay']:<9} ult {r['ultimate'] or '-':<9} "
        f"decided at {r['decision_seconds']:6.1f} s {r['decision_boxes']:>7} boxes  "
        f"C_M gap {r['C_M_gap']:.3g}"
    )


def family_summary(rows):
    out = {}
    for kind, moving in (("static", False), ("moving", True)):
        part = [r for r in rows if r["moving"] == moving]
        if not part:
            continue
        gaps = [r["C_M_gap"] for r in part]
        out[kind] = {
            "runs": len(part),
            "theorem1_decided": sum(r["decided"] for r in part) / len(part),
            "decay_decided": sum(r["decay"] != "undecided" for r in part) / len(part),
            "median_C_M_gap": float(np.median(gaps)),
        }
        if moving:
            ult = [r for r in part if r["ultimate"] is not None]
            proved = sum(r["ultimate"] == "proved" for r in ult)
            out[kind]["ultimate_proved"] = f"{proved}/{len(ult)}"
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="per case (default 60)")
    parser.add_argument("--boxes", type=int, help="bound this many boxes per case, no time limit")
    parser.add_argument("--cases", default=",".join(CASES), help="comma-separated")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--cores", action="store_true", help="the 1- and 2-thread rates")
    parser.add_argument("--family", action="store_true", help="the generated family")
    parser.add_argument("--only", help="with --family: these studies (comma-separated)")
    parser.add_argument("--samples", type=int, help="with --family: the search's samples")
    parser.add_argument("--gain-sets", help="with --family: equal, weighted, drawn (default all)")
    parser.add_argument("--no-slopes", action="store_true", help="without the slope form")
    args = parser.parse_args()
    if args.no_slopes:
        bounds.SLOPES = False
    if args.cores:
        figures = rates(args.boxes or 200_000)
        if args.json:
            print(json.dumps(figures))
            return
        one, two = figures["1_core"], figures["2_core"]
        print(f"branch and bound, paper_static, {figures['boxes']} boxes, load "
              f"{figures['load_before']:.1f} -> {figures['load_after']:.1f}")  # fmt: skip
        print(f"  1 thread:  {one['boxes_per_s']:8.0f} boxes/s (CPU {one['cpu_share']:.0%})")
        print(f"  2 threads: {two['boxes_per_s']:8.0f} boxes/s (CPU {two['cpu_share']:.0%})")
        print(f"  ratio {figures['ratio']:.2f} (wall clock: the load's share of the cores too)")
        bound = figures["amdahl_2_core_bound"]
        print(f"  1 thread: {one['serial_share']:.1%} of its CPU outside the kernel, so at most "
              f"{bound:.2f}x on two idle cores (Amdahl; load-free)")  # fmt: skip
        return
    if args.family:
        only = None if args.only is None else set(args.only.split(","))
        sets = None if args.gain_sets is None else set(args.gain_sets.split(","))
        figures = run_family(args.seconds, args.boxes, only, args.samples, sets)
        if args.json:
            print(json.dumps(figures))
        budget = f"{args.boxes} boxes" if args.boxes else f"{args.seconds:g} s"
        print(f"family, {budget} per proof and per C_M gap, load "
              f"{figures['load_before']:.1f} -> {figures['load_after']:.1f}")  # fmt: skip
        for kind, s in figures["summary"].items():
            print(f"  {kind}: {s}")
        return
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
