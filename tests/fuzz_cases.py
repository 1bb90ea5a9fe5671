"""Hostile study files for the fuzz test (tests/test_fuzz.py) and benchmarks/fuzz.py.

A case is a small valid study with one to three of its values replaced by
something a careless or hostile user might write: a wrong type, a huge or
tiny or non-finite number, an empty or inverted range, a section that is a
number, an unknown key. :func:`classify` runs a command on it in process
and says what came out: a clean error (exit 2, one line on stderr), an
infeasible design (exit 1, one line), or a finite result (exit 0, JSON
without a non-finite number). Anything else raises AssertionError.
"""

from __future__ import annotations

import contextlib
import io
import json
import math

from hypothesis import strategies as st

#: A small, quick, valid study: every command finishes on it in about a second.
BASE = {
    "name": "fuzz",
    "seed": 3,
    "nominal": {"fx": 294.0, "fy": 312.0, "W": 12.0, "dy": 5.0, "D": 30.0, "T": 0.051},
    "gains": {"alpha": "paper_small"},
    "uncertainty": {"fx": {"rel": 0.1}, "dy": {"abs": 2.0}, "tilt_bias": {"abs": 0.03}},
    "region": {"radius": 40.0, "d_x": [20.0, 60.0], "phi": [-0.3, 0.3]},
    "target": {"motion": "static", "start": [15.0, 10.0, 130.0]},
    "quantizer": {"wheel_step": 1.0, "tilt_step": 0.028, "mode": "truncate", "law": True},
    "simulation": {"duration": 1.0, "width": "ideal", "sigma_min": 0.05},
    "analysis": {"samples": 300, "starts": 1, "blocks": 20},
    "design": {"samples": 300, "working_set": 32, "add": 32, "max_rounds": 5},
    "sweep": {"trials": 2, "chunk": 2, "analysis_samples": 300, "axes": {"law": [True]}},
}

#: Where a value may be replaced: every leaf of BASE, plus keys BASE leaves out.
PATHS = [
    ("seed",),
    ("name",),
    ("nominal", "fx"),
    ("nominal", "W"),
    ("nominal", "dy"),
    ("nominal", "D"),
    ("nominal", "T"),
    ("nominal", "image"),
    ("nominal", "xbar"),
    ("gains", "alpha"),
    ("uncertainty", "fx", "rel"),
    ("uncertainty", "dy"),
    ("uncertainty", "dy", "abs"),
    ("uncertainty", "dy", "rel"),
    ("uncertainty", "D", "rel"),
    ("uncertainty", "fx", "distribution"),
    ("uncertainty", "fx", "sigma"),
    ("uncertainty", "velocity", "abs"),
    ("uncertainty", "width", "abs"),
    ("uncertainty", "dC", "abs"),
    ("uncertainty", "dB", "rel"),
    ("uncertainty", "scale"),
    ("region", "radius"),
    ("region", "d_x"),
    ("region", "x_i"),
    ("region", "phi"),
    ("region", "theta"),
    ("target", "motion"),
    ("target", "speed"),
    ("target", "turn_rate"),
    ("target", "start"),
    ("quantizer", "wheel_step"),
    ("quantizer", "tilt_step"),
    ("quantizer", "mode"),
    ("quantizer", "law"),
    ("quantizer", "wheel_max"),
    ("quantizer", "tilt_range"),
    ("simulation", "duration"),
    ("simulation", "sigma_min"),
    ("simulation", "tol"),
    ("simulation", "noise"),
    ("simulation", "band_fraction"),
    ("analysis", "samples"),
    ("analysis", "eps"),
    ("analysis", "beta"),
    ("analysis", "starts"),
    ("design", "eta"),
    ("design", "alpha_upper"),
    ("design", "objective"),
    ("design", "samples"),
    ("sweep", "trials"),
    ("sweep", "chunk"),
    ("sweep", "analysis_samples"),
    ("sweep", "record_every"),
    ("sweep", "axes", "wheel_step"),
    ("sweep", "axes", "uncertainty_scale"),
    ("sweep", "axes", "gains"),
    ("sweep", "axes", "mode"),
    ("analysis",),
    ("unknown",),
    ("region", "unknown"),
]

FLOATS = [
    0.0,
    -0.0,
    5e-324,
    1e-308,
    1e-9,
    0.01,
    0.5,
    1.0,
    1.5,
    3.0,
    35.0,
    300.0,
    1e6,
    1e7,
    1e12,
    1e308,
    -1.0,
    -1e308,
    math.nan,
    math.inf,
    -math.inf,
]
INTS = [-1, 0, 1, 2, 5, 10, 11, 100, 10**12, 2**63, -(2**63)]
TEXTS = ["", "paper_small", "paper_large", "round", "circle", "truncnorm", "100", "true", "../x"]

scalar = st.one_of(
    st.sampled_from(FLOATS),
    st.sampled_from(INTS),
    st.booleans(),
    st.sampled_from(TEXTS),
)
value = st.one_of(
    scalar,
    st.lists(scalar, min_size=0, max_size=4),
    st.dictionaries(st.sampled_from(["rel", "abs", "sigma", "x"]), scalar, max_size=2),
)
#: A plausible change: the value there (or each number of a list) times a factor.
nudge = st.sampled_from([0.1, 0.5, 0.9, 1.1, 2.0, 3.0, 10.0]).map(lambda f: Nudge(f))
mutations = st.lists(
    st.tuples(st.sampled_from(PATHS), st.one_of(value, nudge)), min_size=1, max_size=3
)


class Nudge(float):
    """A factor on the value already there (a plausible, often valid change)."""


def _nudged(old, factor):
    if isinstance(old, bool):
        return old
    if isinstance(old, int):
        return max(1, round(old * factor))
    if isinstance(old, float):
        return old * factor
    if isinstance(old, list):
        return [_nudged(x, factor) for x in old]
    return old


def apply(mutations_) -> dict:
    """BASE with the mutations applied (a path through a non-table replaces it by a table)."""
    study = json.loads(json.dumps(BASE))
    for path, new in mutations_:
        node = study
        for key in path[:-1]:
            if not isinstance(node.get(key), dict):
                node[key] = {}
            node = node[key]
        node[path[-1]] = _nudged(node.get(path[-1]), new) if isinstance(new, Nudge) else new
        if node[path[-1]] is None:
            del node[path[-1]]
    return study


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return "{ " + ", ".join(f"{json.dumps(k)} = {_toml_value(x)}" for k, x in v.items()) + " }"


def to_toml(study: dict) -> str:
    """TOML text: top-level scalars, then one [section] per table (sub-tables inline)."""
    lines = [f"{k} = {_toml_value(v)}" for k, v in study.items() if not isinstance(v, dict)]
    for key, table in study.items():
        if isinstance(table, dict):
            lines.append(f"\n[{key}]")
            lines += [f"{json.dumps(k)} = {_toml_value(v)}" for k, v in table.items()]
    return "\n".join(lines) + "\n"


def _all_finite(obj) -> bool:
    if isinstance(obj, float):
        return math.isfinite(obj)
    if isinstance(obj, dict):
        return all(_all_finite(v) for v in obj.values())
    if isinstance(obj, list):
        return all(_all_finite(v) for v in obj)
    return True


COMMANDS = {
    "cm": lambda path, out: ["cm", path, "--json"],
    "gains": lambda path, out: ["gains", path, "--json", "--no-pareto"],
    "sweep": lambda path, out: ["sweep", path, "--json", "--out", out],
}


def classify(command: str, study_path: str, out: str) -> str:
    """Run ``robustvt COMMAND`` on a study in process: 'clean', 'infeasible' or 'finite'.

    Raises AssertionError for anything else: a traceback (an exception out of
    the CLI's main), an error of more than one line, a non-finite number.
    """
    from robustvt.cli import main

    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        code = main(COMMANDS[command](study_path, out))
    err = stderr.getvalue().strip().splitlines()
    if code == 2:
        assert len(err) == 1 and err[0].startswith("robustvt: error: "), err
        return "clean"
    if code == 1 and command == "gains":
        assert len(err) == 1 and err[0].startswith("robustvt: infeasible: "), err
        return "infeasible"
    if code == 1 and command == "sweep":  # some chunks failed: reported one line each
        assert err and all(line.startswith("robustvt: chunk failed: ") for line in err), err
    else:
        assert code == 0, (code, err)
    data = json.loads(stdout.getvalue())
    assert _all_finite(data), "a non-finite number in the output"
    return "finite"
