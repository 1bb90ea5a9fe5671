"""What to do next in words: the advice's suggestions, each with what it rests on, and
its budget (what it spent, and what it did not try).

:func:`robustvt.design.advice.advise` measures each change and returns it as
numbers (:class:`robustvt.results.NextStep`); :func:`worded` fills the
advice's ``next`` sentences from them, each labelled proved, refuted or found.
"""

from __future__ import annotations

import dataclasses

import numpy as np

#: The parts of the advice, as a user reads them.
PARTS = {
    "sensitivity": "the per-quantity sensitivity",
    "sensitivity_confirmation": "the confirmation of the quantity that drives C_M most",
    "certified_scale": "the largest uncertainty box the gains pass",
    "relaxations": "the relaxations of the design",
}


def budget_line(budget: dict | None) -> str:
    """One sentence on the advice's budget; empty when there is none to report."""
    if not budget:
        return ""
    spent = f"{budget['steps']} evaluations in {budget['seconds']:.0f} s"
    limit = (
        f"(budget: {budget['samples']} samples each quick evaluation, "
        f"{budget['seconds_limit']:g} s, [analysis] advice_samples and advice_seconds)"
    )
    if budget["complete"]:
        return f"advice: {spent} {limit}."
    skipped = ", ".join(PARTS.get(p, p) for p in budget["skipped"])
    return (
        f"advice: stopped at its time budget after {spent} {limit}; not tried, or cut "
        f"short: {skipped}. Raise analysis.advice_seconds for the rest."
    )


def advice_lines(advice) -> list[str]:
    """What to do next, numbered, and the advice's budget (none without advice)."""
    if advice is None:
        return []
    lines = [
        "what to do next (each change tried and measured, the most helpful first; each says "
        "whether it is proved, refuted or found: 'found' is at the C_M found, a lower bound, "
        "not a proof):"
    ]
    lines += [f"  {i}. {text}" for i, text in enumerate(advice.next, 1)]
    line = budget_line(advice.get("budget"))
    if line:
        lines.append(f"  {line}")
    return lines


def _gains(alpha) -> str:
    return "(" + ", ".join(f"{a:.4g}" for a in np.asarray(alpha, dtype=float)) + ") 1/s"


def _bound(value) -> str:
    return "none" if value is None else f"{value:.4g} px"


def toml_change(apply: dict) -> str:
    """A relaxation as the study file would say it: ``[design] eta = 0.01``."""

    def value(v):
        return f'"{v}"' if isinstance(v, str) else f"{v:.6g}" if isinstance(v, float) else str(v)

    return "; ".join(
        f"[{section}] " + ", ".join(f"{k} = {value(v)}" for k, v in values.items())
        for section, values in apply.items()
    )


def designed_line(v) -> str:
    """What to do with the designed gains (a :class:`robustvt.results.GainsVerdict`), from
    the best information of the run."""
    gains = _gains(v.gains)
    margin = "" if v.margin is None else f", margin alpha_min / C_M = {v.margin:.3g}"
    if v.evidence == "refuted":
        return (
            f"Refuted: do not use the designed gains {gains}: {v.stage} found C_M >= "
            f"{v.C_M:.4g} >= alpha_min{margin}. Shrink the box or measure the quantity "
            "below, and run again."
        )
    if v.evidence == "proved":
        return f"Proved: use the designed gains {gains}: {v.stage} proves Theorem 1's condition."
    return (
        f"Found: the designed gains {gains} pass Theorem 1's test at every C_M found "
        f"({v.stage}{margin}): a lower bound, not a proof."
    )


def change_words(r: dict) -> str:
    """What a relaxation changes, in words: its ``change`` record (kind and numbers) with the
    study change ``apply`` (already words: a relaxation read back from JSON)."""
    change = r["change"]
    if isinstance(change, str):
        return change
    if change["kind"] == "eta":
        eta = r["apply"]["design"]["eta"]
        return (
            f"lower the required decay rate to design.eta = {eta:.3g} 1/s "
            f"(the design samples reach {change['reach']:.3g} 1/s before the worst-case search)"
        )
    if change["kind"] == "condition":
        return f'use the other condition, design.condition = "{r["apply"]["design"]["condition"]}"'
    new, f = r["apply"]["uncertainty"]["scale"], change["share"]
    return (
        f"shrink the whole uncertainty box to uncertainty.scale = {new:.3g} "
        f"({100 * f:.0f}% of the study's half-widths)"
    )


def relaxation_line(r: dict) -> str:
    """A change that makes the design succeed, and what its independent check found."""
    passes = (
        "found: alpha_min above the C_M its independent check found (a lower bound, not a proof)"
        if r["check_passes"]
        else "refuted: its independent check found C_M >= alpha_min"
    )
    return (
        f"The design succeeds if you {change_words(r)} ({toml_change(r['apply'])}): gains "
        f"{_gains(r['gains'])}; {passes} (margin {r['check_margin']:.3g})."
    )


def scale_line(d: dict) -> str:
    """The shrink of the whole box at which the study's gains pass at the C_M found."""
    return (
        f"Found: the study's gains {_gains(d['gains'])} pass Theorem 1's test at the C_M found "
        "(a lower bound, not a proof) when the whole "
        f"uncertainty box shrinks to uncertainty.scale = {d['scale']:.3g} "
        f"({toml_change(d['apply'])}): C_M = {d['C_M']:.4g}, margin "
        f"{d['margin']:.3g}."
    )


def driver_line(d: dict) -> str:
    """The uncertain quantity that drives C_M most (confirmed by the full call)."""
    also = f" (or {', '.join(d['tied'])}: the same C_M without it)" if d["tied"] else ""
    verdict = "and the gains then pass" if d["passes"] else "not yet enough to pass"
    return (
        f"The uncertain quantity that drives C_M most is {d['quantity']}{also}: without "
        f"it C_M falls from {d['C_M_all']:.4g} to {d['C_M']:.4g} 1/s ({verdict}; "
        f"alpha_min = {d['alpha_min']:.4g}). Measure or calibrate it "
        "better first."
    )


def c_n_line(d: dict) -> str:
    """What to do next about one of C_N's drivers: the bound without it."""
    change = "; ".join(
        f"[{section}] " + ", ".join(
            f"remove {k}" if v is None else f"{k} = {v}" for k, v in values.items()
        )
        for section, values in d["apply"].items()
    )  # fmt: skip
    bound = "none" if d["bound"] is None else f"{d['bound']:.4g} px"
    where = {True: "inside", False: "still outside", None: "n/a"}[d["inside"]]
    return (
        f"C_N = {d['C_N_all']:.4g} px/s keeps the ultimate bound (found "
        f"{_bound(d['bound_all'])}) against the region |Xe| <= {d['region_radius']:.4g} px; "
        f"without {d['what']} ({change}) C_N falls to {d['C_N']:.4g} px/s and the bound to "
        f"{bound} ({where} the region). Measure or shorten it first, or state the band "
        "the robot needs: [sweep] tolerance (px)."
    )


#: No relaxation tried makes the design succeed.
NO_RELAXATION = (
    "No single relaxation tried (the decay rate, the other condition, the box down to "
    "1/64 of its size) makes the design succeed: widen design.alpha_upper, "
    "design.alpha_T_max, or shrink the region."
)


def step_line(step) -> str:
    """One suggestion (:class:`robustvt.results.NextStep`) in words."""
    d = step.data
    if step.kind == "designed":
        return designed_line(d["verdict"])
    if step.kind == "relaxation":
        return relaxation_line(d)
    if step.kind == "scale":
        return scale_line(d)
    if step.kind == "driver":
        return driver_line(d)
    if step.kind == "c_n":
        return c_n_line(d)
    return NO_RELAXATION


def worded(advice):
    """The advice with its ``next`` sentences written from its steps (None stays None)."""
    if advice is None:
        return None
    return dataclasses.replace(
        advice,
        next=tuple(step_line(s) for s in advice.steps),
        relaxations=tuple({**r, "change": change_words(r)} for r in advice.relaxations),
    )
