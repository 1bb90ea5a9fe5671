"""The commands whose JSON the golden files hold, and how to compare them.

Regenerate (only when a change of result is intended, and say why in the
commit): ``python tests/golden/commands.py``. The files were first written by
the code before results became typed (issue 9): the test holds the typed
results to the dicts they replaced.
"""

import json
import math
import os
import re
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

# What each number means decides how closely it must agree on another machine (another
# processor's FMA and vector width, another thread count: the last bits of every float,
# and with them where a search stops). Integers, booleans, strings and None: exactly (the
# study, seeds, counts, statuses, the verdicts' words).
#: Floats of plain arithmetic on the same draws (sampled maxima, certificates, statistics,
#: simulated bands): relative.
ARITHMETIC = 1e-9
#: A searched maximum (C_M, C_M^sym, C_N, the excess, the cells' predictions) and what follows
#: from one (margins, designed gains: the LP solver's 1e-8 on the searched points): relative.
#: L-BFGS-B on finite differences stops within about 1e-8 of the maximum's value on any
#: processor (7e-9 seen between an Intel and an AMD host); 1e-6 leaves a hundredfold room.
SEARCHED = 1e-6
#: A quantity that amplifies a searched one (C_M / C_M_sampled - 1, C_N / (alpha_min - C_M)).
AMPLIFIED = 1e-5
#: Where a searched maximum is (its state, world, true parameters): near a smooth maximum
#: the value moves with the square of the step, so the place is known only to about the
#: square root of SEARCHED: relative, or absolute in its unit (px, rad, cm) near 0.
LOCATION = 1e-3

#: (pattern of a path, tolerance); the first that matches (re.search) wins, else SEARCHED.
TOLERANCES = (
    (r"/worst_case(_C_N)?/state/(ratio|delta)$", SEARCHED),
    (r"/worst_case(_C_N)?/plant_check/", SEARCHED),
    (r"/worst_case(_C_N)?/(state|simulation|parameters)/", LOCATION),
    (r"/(refinement_gain|ultimate_bound|ultimate_bound_proved|eta_found)$", AMPLIFIED),
    (r"/prediction/ultimate_bound$|/allowed_band$", AMPLIFIED),
    (r"_sampled$|/certificate/|/evt_estimate/", ARITHMETIC),
    (r"/cells\[\d+\]/(band_|t_converge|ci_|success_rate|converged_rate)", ARITHMETIC),
)


def tolerance(path: str) -> float:
    """The relative tolerance of the float at ``path`` (TOLERANCES)."""
    for pattern, rtol in TOLERANCES:
        if re.search(pattern, path):
            return rtol
    return SEARCHED


def run(args, cwd, *, env=None, perturbed=False):
    """The JSON that ``robustvt *args`` prints, run in folder ``cwd``.

    ``perturbed``: through ``perturbed.py``, every value the analysis computes off by a
    few units in the last place, as another machine's would be (a stand-in for one).
    """
    out = ["--out", str(Path(cwd) / "out")] if args[0] == "sweep" else []
    entry = [str(HERE / "perturbed.py")] if perturbed else ["-m", "robustvt"]
    done = subprocess.run(
        [sys.executable, *entry, *args, *out],
        capture_output=True,
        text=True,
        cwd=cwd,
        env=None if env is None else {**os.environ, **env},
    )
    if done.returncode != 0:
        raise RuntimeError(f"robustvt {' '.join(args)} failed:\n{done.stderr}")
    return json.loads(done.stdout)


def differences(got, want, path="", rtol=None):
    """Where ``got`` differs from ``want``: a list of 'path: got != want' lines.

    ``rtol``: one relative tolerance for every float (0 for the last digit); default
    each float's own, by what it is (:func:`tolerance`).
    """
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
        tol = tolerance(path) if rtol is None else rtol
        scale = max(abs(want), 1.0) if tol == LOCATION else abs(want)
        if math.isfinite(want) and abs(got - want) <= tol * scale:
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
