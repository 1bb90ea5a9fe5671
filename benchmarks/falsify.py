"""Falsification: its speed against the bare simulator, and against random sampling.

Three figures on ``paper_static`` (Exp 1's static target, the paper's small
gains, law (17)):

- simulations per second through the CMA-ES search loop (asking, decoding,
  simulating a generation as one batch, scoring, telling; the prediction's
  analysis not timed) at uncertainty scale 0.5, where nothing breaks so the
  whole budget is spent, against one bare ``simulate`` call on as many
  i.i.d. worlds (outcomes only; their drawing not timed), medians of interleaved repeats;
- simulations to the first failure at uncertainty scale 4, CMA-ES against
  the sweep's random trials, the median of 5 seeds;
- the least severe uncertainty scale each breaks within the same budget,
  by bisection over [0.25, 4] (the study's seed).

    python benchmarks/falsify.py [--budget N] [--seeds K] [--steps S] [--repeat R] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

from robustvt import montecarlo
from robustvt.falsify import _boundary, falsify, random_search
from robustvt.studies import load_study

STUDY = Path(__file__).parent.parent / "studies" / "paper_static.toml"


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--budget", type=int, default=2000)
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--steps", type=int, default=4, help="bisection steps")
    parser.add_argument("--repeat", type=int, default=3, help="repeats of the speed figures")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()

    def at(scale):
        # the allowed band of a static target is the quantization band whatever the
        # analysis says (C_N = 0), so a small analysis does
        return load_study(STUDY, uncertainty={"scale": scale}, sweep={"analysis_samples": 2000})

    figures = {"budget": args.budget, "seeds": args.seeds}
    calm = at(0.5)
    falsify(calm, budget=64)  # compile, and cache the prediction
    random_search(calm, budget=64)
    samples, speed, turn = montecarlo._draw_trials(calm, 0, 0, args.budget, calm.seed)
    rates = {"bare": [], "combined": [], "band": []}
    for _ in range(args.repeat):  # interleaved, so that a shared machine's load hits all alike
        t0 = time.perf_counter()
        montecarlo.simulate_worlds(calm, samples, speed, turn, record=False)
        rates["bare"].append(args.budget / (time.perf_counter() - t0))
        for objective in ("combined", "band"):
            r = falsify(calm, budget=args.budget, objective=objective)
            figures[f"search_{objective}_found"] = r.found
            rates[objective].append(r.simulations / r.search_seconds)
    figures["bare_sims_per_s"] = statistics.median(rates["bare"])
    for objective in ("combined", "band"):
        figures[f"search_{objective}_sims_per_s"] = statistics.median(rates[objective])
        figures[f"ratio_{objective}"] = (
            figures[f"search_{objective}_sims_per_s"] / figures["bare_sims_per_s"]
        )

    rough = at(4.0)
    first = {"cma-es": [], "random": []}
    for seed in range(args.seeds):
        for name, search in (("cma-es", falsify), ("random", random_search)):
            r = search(rough, budget=args.budget, seed=seed)
            first[name].append(r.simulations if r.found else None)
    figures["first_failure_scale4"] = first
    for name, values in first.items():
        found = [v for v in values if v is not None]
        figures[f"first_failure_median_{name}"] = (
            statistics.median(found) if len(found) == len(values) else None
        )

    for name, search in (("cma-es", falsify), ("random", random_search)):

        def unbroken(scale, search=search):
            return not search(at(scale), budget=args.budget).found

        good, bad = _boundary(unbroken, 0.25, 4.0, args.steps, severe_up=True)
        figures[f"least_broken_scale_{name}"] = bad
        figures[f"most_unbroken_scale_{name}"] = good

    if args.json:
        print(json.dumps(figures))
        return
    print(f"falsify on paper_static, budget {args.budget} simulations")
    print(f"  bare simulator, one call       {figures['bare_sims_per_s']:10.4g} simulations/s")
    for objective in ("combined", "band"):
        rate = figures[f"search_{objective}_sims_per_s"]
        print(
            f"  search loop, objective {objective:8s}{rate:10.4g}"
            f"  ({100 * figures[f'ratio_{objective}']:.0f}% of bare)"
        )
    print(f"  simulations to the first failure at scale 4, seeds 0..{args.seeds - 1}:")
    for name, values in first.items():
        print(f"    {name:7s} {values}  median {figures[f'first_failure_median_{name}']}")
    print(f"  least severe uncertainty scale broken within {args.budget} simulations:")
    for name in ("cma-es", "random"):
        good, bad = figures[f"most_unbroken_scale_{name}"], figures[f"least_broken_scale_{name}"]
        print(f"    {name:7s} broken at {bad}, not broken at {good}")


if __name__ == "__main__":
    main()
