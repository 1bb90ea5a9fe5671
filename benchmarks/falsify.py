"""Falsification: its speed against the bare simulator, and against random sampling.

Three figures on ``paper_static`` (Exp 1's static target, the paper's small
gains, law (17)):

- simulations per second through the CMA-ES search loop (asking, decoding,
  simulating a generation as one batch, scoring, telling; the prediction's
  analysis and the optimiser's construction, once per search, not timed) at
  uncertainty scale 0.25, against one bare ``simulate`` call on as many
  i.i.d. worlds of the same box (outcomes only; their drawing not timed).
  The ratios are medians over interleaved repeats of each repeat's rate
  against the mean of the bare rates just before and after it: this
  machine's speed drifts by a third over a minute, which a ratio of
  separate medians would take for a difference. The
  scale is one where the search breaks nothing with the study's seed, so
  that it spends the whole budget: a search that stops at a failure counts
  the simulations until it, not the rest of the generation it simulated,
  and its rate would be too low (at 0.5 the search with objective ``band``
  breaks the loop after 1,795 simulations). A failure found at that scale
  stops the benchmark. Beside it, for reading the gap only, the bare
  simulator in calls of one generation's size
  (``bare_generation_sims_per_s``): what the batch size alone costs;
- simulations to the first failure at uncertainty scale 4, CMA-ES against
  the sweep's random trials, the median of 5 seeds;
- the least severe uncertainty scale each breaks within the same budget,
  by bisection over [0.25, 4] (the study's seed).

``--layouts 8x32,1x256`` adds, per CMA-ES layout (runs x population), how
many of the seeds 0..15 break the loop within the budget at uncertainty
scales 0.6, 0.71 and 0.84.

    python benchmarks/falsify.py [--budget N] [--seeds K] [--steps S] [--repeat R]
                                 [--layouts RxP,...] [--json]
"""

from __future__ import annotations

import argparse
import inspect
import json
import statistics
import time
from pathlib import Path

from robustvt.study.schema import load_study
from robustvt.validation import montecarlo
from robustvt.validation.falsify import _boundary, falsify, random_search

STUDY = Path(__file__).parent.parent / "studies" / "paper_static.toml"

#: Uncertainty scale of the speed figures: nothing breaks there (see the docstring).
SPEED_SCALE = 0.25

LAYOUT_SCALES = (0.6, 0.71, 0.84)
LAYOUT_SEEDS = 16


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--budget", type=int, default=2000)
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--steps", type=int, default=4, help="bisection steps")
    parser.add_argument("--repeat", type=int, default=3, help="repeats of the speed figures")
    parser.add_argument("--layouts", default="", help="CMA-ES layouts RUNSxPOPSIZE to compare")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()

    def at(scale):
        # the allowed band of a static target is the quantization band whatever the
        # analysis says (C_N = 0), so a small analysis does
        return load_study(STUDY, uncertainty={"scale": scale}, sweep={"analysis_samples": 2000})

    figures = {"budget": args.budget, "seeds": args.seeds, "speed_scale": SPEED_SCALE}
    calm = at(SPEED_SCALE)
    falsify(calm, budget=64)  # compile, and cache the prediction
    random_search(calm, budget=64)
    samples, speed, turn = montecarlo._draw_trials(calm, 0, 0, args.budget, calm.seed)
    defaults = inspect.signature(falsify).parameters  # one generation of the search
    generation = defaults["popsize"].default * defaults["runs"].default
    chunks = [
        (
            samples.take(slice(a, a + generation)),
            speed[a : a + generation],
            turn[a : a + generation],
        )
        for a in range(0, args.budget, generation)
    ]
    rates = {"bare": [], "bare_generation": [], "combined": [], "band": []}
    ratios = {"bare_generation": [], "combined": [], "band": []}

    def bare_rate():
        t0 = time.perf_counter()
        montecarlo.simulate_worlds(calm, samples, speed, turn, record=False)
        return args.budget / (time.perf_counter() - t0)

    for _ in range(args.repeat):  # interleaved, so that a shared machine's load hits all alike
        before = bare_rate()
        for objective in ("combined", "band"):
            r = falsify(calm, budget=args.budget, objective=objective)
            if r.found:
                raise SystemExit(
                    f"falsify broke the loop at the speed scale {SPEED_SCALE} (objective "
                    f"{objective}): its rate would not be over the whole budget"
                )
            rates[objective].append(r.simulations / r.search_seconds)
        t0 = time.perf_counter()
        for chunk in chunks:
            montecarlo.simulate_worlds(calm, *chunk, record=False)
        rates["bare_generation"].append(args.budget / (time.perf_counter() - t0))
        # this machine's speed drifts over seconds: each repeat's rates against the mean
        # of the bare rate just before and just after them
        bare = 0.5 * (before + bare_rate())
        rates["bare"].append(bare)
        for name in ratios:
            ratios[name].append(rates[name][-1] / bare)
    figures["generation"] = generation
    figures["bare_sims_per_s"] = statistics.median(rates["bare"])
    figures["bare_generation_sims_per_s"] = statistics.median(rates["bare_generation"])
    figures["ratio_bare_generation"] = statistics.median(ratios["bare_generation"])
    for objective in ("combined", "band"):
        figures[f"search_{objective}_sims_per_s"] = statistics.median(rates[objective])
        figures[f"ratio_{objective}"] = statistics.median(ratios[objective])
        figures[f"ratio_{objective}_range"] = [min(ratios[objective]), max(ratios[objective])]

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

    layouts = {}
    for layout in filter(None, args.layouts.split(",")):
        runs, popsize = (int(v) for v in layout.lower().split("x"))
        layouts[layout] = {
            str(scale): sum(
                falsify(at(scale), budget=args.budget, seed=seed, runs=runs, popsize=popsize).found
                for seed in range(LAYOUT_SEEDS)
            )
            for scale in LAYOUT_SCALES
        }
    if layouts:
        figures["layouts_seeds_broken"] = layouts

    if args.json:
        print(json.dumps(figures))
        return
    print(f"falsify on paper_static, budget {args.budget} simulations")
    print(f"  bare simulator, one call       {figures['bare_sims_per_s']:10.4g} simulations/s")
    print(
        f"  bare, calls of {generation} (a generation) "
        f"{figures['bare_generation_sims_per_s']:7.4g}"
        f"  ({100 * figures['ratio_bare_generation']:.0f}%)"
    )
    for objective in ("combined", "band"):
        rate = figures[f"search_{objective}_sims_per_s"]
        lo, hi = figures[f"ratio_{objective}_range"]
        print(
            f"  search loop, objective {objective:8s}{rate:10.4g}"
            f"  ({100 * figures[f'ratio_{objective}']:.0f}% of bare; repeats "
            f"{100 * lo:.0f}-{100 * hi:.0f}%)"
        )
    print(f"  simulations to the first failure at scale 4, seeds 0..{args.seeds - 1}:")
    for name, values in first.items():
        print(f"    {name:7s} {values}  median {figures[f'first_failure_median_{name}']}")
    print(f"  least severe uncertainty scale broken within {args.budget} simulations:")
    for name in ("cma-es", "random"):
        good, bad = figures[f"most_unbroken_scale_{name}"], figures[f"least_broken_scale_{name}"]
        print(f"    {name:7s} broken at {bad}, not broken at {good}")
    if layouts:
        print(
            f"  seeds of 0..{LAYOUT_SEEDS - 1} broken within {args.budget} simulations, by layout:"
        )
        for layout, counts in layouts.items():
            text = ", ".join(f"scale {s}: {n}" for s, n in counts.items())
            print(f"    {layout:8s} {text}")


if __name__ == "__main__":
    main()
