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
#: 7e-9 seen between an Intel and an AMD host, and up to 3.6e-6 (C_M^sym) with the
#: analysis' values a few ulps off (perturbed.py, six seeds); 1e-5 leaves a threefold room.
SEARCHED = 1e-5
#: A quantity that amplifies a searched one (C_M / C_M_sampled - 1, C_N / (alpha_min - C_M)),
#: and an extreme-value fit (a maximum-likelihood search on the sampled values: 3e-9 seen
#: with another machine's rounding): relative.
AMPLIFIED = 1e-4
#: The light searches of the advice's sensitivity rows (a smaller budget: up to 3.5e-5 seen
#: with another machine's rounding; their ranking ties within the same, TIE_RTOL).
LIGHT = 1e-3
#: Where a searched maximum lies (its state, world, true parameters) is not what a search
#: promises: a maximum reached on a ridge, or at mirror-image points (C_N's worst case at
#: X[0] = +0.195 here and -0.195 on another machine), has many places, and another
#: processor's search stops at another. Compared for its keys and shapes only; what the
#: maximum is, its value (ratio) and the 3-D plant's replay of it (plant_check), compare at
#: SEARCHED.
PLACE = math.inf

#: (pattern of a path, tolerance); the first that matches (re.search) wins, else SEARCHED.
TOLERANCES = (
    (r"/worst_case/state/ratio$", SEARCHED),
    (r"/worst_case(_C_N)?/plant_check/", SEARCHED),
    (r"/worst_case(_C_N)?/(state|simulation|parameters)/", PLACE),
    (r"/(refinement_gain|ultimate_bound|ultimate_bound_proved|eta_found)$", AMPLIFIED),
    (r"/prediction/ultimate_bound$|/allowed_band$", AMPLIFIED),
    (r"/advice/sensitivity/rows\[\d+\]/", LIGHT),
    (r"/evt_estimate/", AMPLIFIED),
    (r"_sampled$|/certificate/", ARITHMETIC),
    (r"/cells\[\d+\]/(band_|t_converge|ci_|success_rate|converged_rate)", ARITHMETIC),
)

#: Counts that a search decides (the points the worst-case search added to a design's
#: samples: 23 here, 22 with another machine's rounding): relative, at least one apart.
SEARCH_COUNTS = (r"/adversarial_added$", r"/working_set$")
SEARCH_COUNT_RTOL = 0.2
#: Sentences that quote a search's count: (pattern of a path, pattern of the count), the
#: count compared as SEARCH_COUNTS are, the words exactly.
QUOTED_COUNTS = ((r"/certificate/statement$", r"the (\d+) points the worst-case search added"),)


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
        # this checkout's robustvt, not whichever copy is installed
        env={**os.environ, "PYTHONPATH": str(HERE.parent.parent), **(env or {})},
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
        if tol == PLACE:  # a place: any finite value (inf * 0 would refuse a place at 0)
            agree = math.isfinite(got) and math.isfinite(want)
        else:
            agree = math.isfinite(want) and abs(got - want) <= tol * abs(want)
        return [] if agree else [f"{path}: {got!r} != {want!r}"]
    if rtol is None and _is_count(want) and _is_count(got) and _search_count(path):
        return [] if _counts_agree(got, want) else [f"{path}: {got!r} != {want!r}"]
    if isinstance(want, str) and isinstance(got, str) and "/" in want and path.endswith("path"):
        return []  # a file's path depends on the folder it ran in
    if rtol is None and isinstance(want, str) and isinstance(got, str):
        got, want = _unquote_counts(path, got, want)
    return [] if got == want and type(got) is type(want) else [f"{path}: {got!r} != {want!r}"]


def _is_count(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _search_count(path: str) -> bool:
    return any(re.search(pattern, path) for pattern in SEARCH_COUNTS)


def _counts_agree(got: int, want: int) -> bool:
    return abs(got - want) <= max(1.0, SEARCH_COUNT_RTOL * abs(want))


def _unquote_counts(path: str, got: str, want: str) -> tuple[str, str]:
    """``got`` and ``want`` with the search counts they quote masked, if those agree."""
    for where, quoted in QUOTED_COUNTS:
        g, w = re.search(quoted, got), re.search(quoted, want)
        if re.search(where, path) and g and w and _counts_agree(int(g[1]), int(w[1])):
            return re.sub(quoted, "#", got), re.sub(quoted, "#", want)
    return got, want


if __name__ == "__main__":
    import tempfile

    for name, args in COMMANDS.items():
        with tempfile.TemporaryDirectory() as cwd:
            value = run(args, cwd)
        (HERE / name).write_text(json.dumps(value, indent=1, sort_keys=True) + "\n")
        print("wrote", name)
