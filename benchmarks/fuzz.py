"""Fuzz robustvt's commands with thousands of hostile study files (issue 14).

    python benchmarks/fuzz.py [--cases 2000] [--seed 0] [--json] [--show 5]

Each case is tests/fuzz_cases.py's small valid study with one to three
values replaced by hostile ones, run through ``cm``, ``gains`` or ``sweep``
in process. Every outcome must be a clean error (exit 2, one line), an
infeasible design (exit 1, one line) or a finite result; any other outcome
(a traceback, a multi-line error, a non-finite number) is a failure,
printed with its study. The exit code is 1 if any case failed.
"""

from __future__ import annotations

import argparse
import collections
import json
import sys
import tempfile
import time
import traceback
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from fuzz_cases import COMMANDS, apply, classify, mutations, to_toml
from hypothesis import HealthCheck, given, seed, settings
from hypothesis import strategies as st


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=2000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--show", type=int, default=5, help="failures to print in full")
    args = parser.parse_args(argv)
    outcomes, failures = collections.Counter(), []
    start = time.perf_counter()

    @settings(
        max_examples=args.cases,
        deadline=None,
        database=None,
        suppress_health_check=list(HealthCheck),
    )
    @given(mutations=mutations, command=st.sampled_from(sorted(COMMANDS)))
    def one(mutations, command):
        with tempfile.TemporaryDirectory() as tmp:
            text = to_toml(apply(mutations))
            path = Path(tmp) / "study.toml"
            path.write_text(text)
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("error")  # a warning would print a second line
                    outcomes[classify(command, str(path), str(Path(tmp) / "out"))] += 1
            except BaseException as exc:
                outcomes["failed"] += 1
                failures.append(
                    {"command": command, "study": text, "error": traceback.format_exc(limit=3)}
                )
                if isinstance(exc, KeyboardInterrupt):
                    raise

    seed(args.seed)(one)()
    elapsed = time.perf_counter() - start
    result = {
        "cases": sum(outcomes.values()),
        "clean": outcomes["clean"],
        "infeasible": outcomes["infeasible"],
        "finite": outcomes["finite"],
        "failed": outcomes["failed"],
        "seconds": round(elapsed, 1),
    }
    if args.json:
        print(json.dumps({**result, "failures": failures}))
    else:
        print(", ".join(f"{k} {v}" for k, v in result.items()))
        for f in failures[: args.show]:
            print(f"\n--- {f['command']}\n{f['study']}\n{f['error']}")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
