"""The commands whose JSON the golden files hold, and how to compare them.

Regenerate (only when a change of result is intended, and say why in the
commit): ``python tests/golden/commands.py``. The files were first written by
the code before results became typed (issue 9): the test holds the typed
results to the dicts they replaced.
"""

import json
import math
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).parent

#: name of the golden file -> arguments of ``robustvt``
COMMANDS = {
    "paper_static.cm.json": ["cm", "paper_static", "--samples", "20000", "--json"],
    "paper_circle.cm.json": ["cm", "paper_circle", "--samples", "20000", "--json"],
    "theorem1.cm.json": ["cm", "theorem1", "--samples", "20000", "--json"],
    "paper_static.gains.json": ["gains", "paper_static", "--json"],
    "paper_circle.gains.json": ["gains", "paper_circle", "--json"],
    "theorem1.gains.json": ["gains", "theorem1", "--json"],
    "theorem1_sweep.summary.json": ["sweep", "theorem1_sweep", "--trials", "4", "--json"],
    "theorem1_circle_sweep.summary.json": [
        "sweep",
        "theorem1_circle_sweep",
        "--trials",
        "4",
        "--json",
    ],
}

#: keys that say where or when a result was made, not what it is
UNCOMPARED = {"provenance", "seconds", "solve_time_s"}


def run(args, cwd):
    """The JSON that ``robustvt *args`` prints, run in folder ``cwd``."""
    out = ["--out", str(Path(cwd) / "out")] if args[0] == "sweep" else []
    done = subprocess.run(
        [sys.executable, "-m", "robustvt", *args, *out], capture_output=True, text=True, cwd=cwd
    )
    if done.returncode != 0:
        raise RuntimeError(f"robustvt {' '.join(args)} failed:\n{done.stderr}")
    return json.loads(done.stdout)


def differences(got, want, path="", rtol=0.0):
    """Where ``got`` differs from ``want``: a list of 'path: got != want' lines."""
    if isinstance(want, dict) and isinstance(got, dict):
        out = []
        for key in sorted(set(want) | set(got)):
            if key in UNCOMPARED:
                continue
            if key not in got or key not in want:
                out.append(f"{path}/{key}: {'missing' if key not in got else 'extra'}")
            else:
                out += differences(got[key], want[key], f"{path}/{key}", rtol)
        return out
    if isinstance(want, list) and isinstance(got, list):
        if len(got) != len(want):
            return [f"{path}: {len(got)} items != {len(want)}"]
        return [
            d
            for i, (g, w) in enumerate(zip(got, want, strict=True))
            for d in differences(g, w, f"{path}[{i}]", rtol)
        ]
    if isinstance(want, float) and isinstance(got, int | float) and not isinstance(got, bool):
        if got == want or (math.isnan(got) and math.isnan(want)):
            return []
        if math.isfinite(want) and abs(got - want) <= rtol * abs(want):
            return []
        return [f"{path}: {got!r} != {want!r}"]
    if isinstance(want, str) and isinstance(got, str) and "/" in want and path.endswith("path"):
        return []  # a file's path depends on the folder it ran in
    return [] if got == want and type(got) is type(want) else [f"{path}: {got!r} != {want!r}"]


if __name__ == "__main__":
    import tempfile

    for name, args in COMMANDS.items():
        with tempfile.TemporaryDirectory() as cwd:
            value = run(args, cwd)
        (HERE / name).write_text(json.dumps(value, indent=1, sort_keys=True) + "\n")
        print("wrote", name)
