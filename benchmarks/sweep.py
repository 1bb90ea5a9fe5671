"""Speed of the sweep path against the bare simulator, in process and on 2 Dask workers.

The same trials (static study, law (17), 2,000 steps) run three ways: one
bare `simulate` call on all trials (the drawing of their parameters is not
timed), the sweep's chunks in process (per-trial seeding and drawing,
simulation, Parquet files written whole), and the same chunks on a local
Dask cluster of 2 single-threaded workers (cluster start-up not timed). The
ratios say how much of the simulator's speed the sweep keeps; medians over
repeats.

    python benchmarks/sweep.py [--trials N] [--chunk K] [--repeat R] [--json]
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import tempfile
import time
from pathlib import Path

from robustvt.model.simulation import simulate
from robustvt.study.schema import load_study
from robustvt.validation import montecarlo

STUDY = Path(__file__).parent.parent / "studies" / "theorem1_sweep.toml"


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=8000)
    parser.add_argument("--chunk", type=int, default=1000)
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    duration = args.steps * 0.051
    text = STUDY.read_text().replace("duration = 60.0", f"duration = {duration}")
    text = text.replace("law = [true, false]", "law = [true]").replace(
        "uncertainty_scale = [0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 4.0]",
        "uncertainty_scale = [1.0]",
    )
    study = load_study(text)
    (cell,) = montecarlo.cells(study)
    plan = [(cell, f, min(args.chunk, args.trials - f)) for f in range(0, args.trials, args.chunk)]
    meta = {"study_text": text}
    montecarlo.run_chunk(text, cell, 0, 4, study.seed)  # compile
    trial_steps = args.trials * args.steps

    def bare():
        cstudy, _ = montecarlo.cell_study(study, cell.values)
        key = montecarlo.draw_key(cell.values)
        samples, _, _ = montecarlo._draw_trials(cstudy, key, 0, args.trials, study.seed)
        t0 = time.perf_counter()
        pose0, start = montecarlo.place(samples)
        simulate(
            samples.truth(),
            alpha=cstudy.gains.values(),
            n_steps=args.steps,
            target_start=start,
            pose0=pose0,
            quantizer=cstudy.quantizer.to_quantizer(),
            decimate=study.sweep.record_every,
            record="error",
            n_trials=args.trials,
        )
        return time.perf_counter() - t0

    def swept(workers):
        out = Path(tempfile.mkdtemp())
        try:
            t0 = time.perf_counter()
            if workers:
                montecarlo._execute(study, out, plan, meta, None, local_cluster, None)
            else:
                montecarlo._execute(study, out, plan, meta, None, None, None)
            return time.perf_counter() - t0
        finally:
            shutil.rmtree(out)

    figures = {"trials": args.trials, "steps": args.steps, "chunk": args.chunk}
    figures["bare_trial_steps_per_s"] = trial_steps / statistics.median(
        [bare() for _ in range(args.repeat)]
    )
    figures["sweep_trial_steps_per_s"] = trial_steps / statistics.median(
        [swept(0) for _ in range(args.repeat)]
    )
    from dask.distributed import LocalCluster

    with LocalCluster(
        n_workers=2, threads_per_worker=1, dashboard_address=None, env={"NUMBA_NUM_THREADS": "1"}
    ) as cluster:
        local_cluster = cluster  # its workers write their own chunks
        swept(2)  # workers compile and warm up
        figures["sweep_2_workers_trial_steps_per_s"] = trial_steps / statistics.median(
            [swept(2) for _ in range(args.repeat)]
        )
    figures["ratio_in_process"] = (
        figures["sweep_trial_steps_per_s"] / figures["bare_trial_steps_per_s"]
    )
    figures["ratio_2_workers"] = (
        figures["sweep_2_workers_trial_steps_per_s"] / figures["bare_trial_steps_per_s"]
    )
    if args.json:
        print(json.dumps(figures))
        return
    print(
        f"sweep path, {args.trials} trials x {args.steps} steps, chunks of {args.chunk}, "
        f"median of {args.repeat}"
    )
    print(f"  bare simulator (all cores)   {figures['bare_trial_steps_per_s']:12.4g} trial-steps/s")
    print(
        f"  sweep, in process            {figures['sweep_trial_steps_per_s']:12.4g}  "
        f"({100 * figures['ratio_in_process']:.0f}% of bare)"
    )
    print(
        f"  sweep, 2 Dask workers        {figures['sweep_2_workers_trial_steps_per_s']:12.4g}  "
        f"({100 * figures['ratio_2_workers']:.0f}% of bare)"
    )


if __name__ == "__main__":
    main()
