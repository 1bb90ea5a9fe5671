"""A sweep in words: each cell's successes, its claim, the band it was judged by.

The success rates are observations with Clopper-Pearson intervals, not bounds
(:class:`robustvt.results.SweepSummary`).
"""

from __future__ import annotations

from robustvt.output.text.tolerance import allowance_phrase, vacuous_hint
from robustvt.validation.montecarlo import cell_label

#: Why a trial failed, each failure counted once, in this order of precedence
#: (:func:`robustvt.validation.montecarlo.failure_kinds`).
FAILURE_KINDS = {
    "lost": "lost (the target left the image or went behind the camera)",
    "singular_stop": "singular stop (the guard on sigma stopped the robot)",
    "not_converged": "not converged by the end (|Xe| still falling when the run ended)",
    "band_above_bound": "band above the bound (|Xe| settled or stalled above the allowed band)",
}

#: The same kinds, short, for a count: '34 not converged by the end'.
SHORT_KINDS = {
    "lost": "lost",
    "singular_stop": "singular stop",
    "not_converged": "not converged by the end",
    "band_above_bound": "band above the bound",
}


def describe_failures(kinds: dict) -> str:
    """Failure counts in words, the non-zero kinds only: '34 not converged by the end'."""
    return ", ".join(f"{n} {SHORT_KINDS[k]}" for k, n in kinds.items() if n) or "none"


def cell_lines(row) -> list[str]:
    """One cell of a sweep (:class:`robustvt.results.CellSummary`): its successes, its
    claim and the band it was judged by, then its warnings."""
    p = row.prediction
    why = f" (failed: {describe_failures(row.failure_kinds)})" if row.failed else ""
    margin = "none" if p.margin is None else f"{p.margin:.3g}"  # C_M = 0: no margin
    lines = [
        f"  {cell_label(row.values)}: success {row.successes}/{row.trials} "
        f"[{row.ci_low:.3f}, {row.ci_high:.3f}]{why}, claim {p.claim} "
        f"(margin {margin}); {row.agreement}",
        f"    judged by {allowance_phrase(row.allowance)}",
    ]
    if row.vacuous:
        lines.append(f"    VACUOUS: {vacuous_hint(row.allowance)}")
    lines += [f"    warning: {warning}" for warning in row.warnings]
    return lines


def sweep_lines(summary, name: str, out) -> list[str]:
    """``robustvt sweep``'s text for study ``name``: each cell, and where the results are."""
    lines = [f"sweep {name}: {len(summary.cells)} cells"]
    for row in summary.cells:
        lines += cell_lines(row)
    return [*lines, f"results: {out}"]


def chunk_failure_line(f: dict) -> str:
    """A chunk that raised, for stderr: where it was, its seed, its error."""
    return (
        f"robustvt: chunk failed: cell {f['cell']} {f['values']}, trials from "
        f"{f['first_trial']}, seed {f['seed_entropy']} key {f['spawn_key']}: "
        f"{f['error']}"
    )
