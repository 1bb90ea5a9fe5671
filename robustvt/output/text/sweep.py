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


#: Where a trial's allowed band comes from (``allowance.source``,
#: :func:`robustvt.validation.montecarlo.allowance`), in words: the JSON's ``basis``.
ALLOWANCE_SOURCES = {
    "stated": "the study's stated tolerance (sweep.tolerance)",
    "pinned": "a pinned bound (sweep.ultimate_bound) plus the quantization band",
    "proved": "the proved ultimate bound plus the quantization band",
    "found": "the ultimate bound from the values found plus the quantization band",
    "quantization": "the quantization band alone (no ultimate bound applies)",
}

#: What a cell's prediction rests on (the JSON's ``prediction.basis``): proved, or found.
PREDICTION_BASIS = {
    True: "sound upper bounds of C_M and C_N over the whole region: a proof",
    False: "the values found (lower bounds of C_M and C_N): a prediction, not a proof",
}


def allowance_basis(source: str) -> str:
    """Where an allowed band of source ``source`` comes from, in words."""
    return ALLOWANCE_SOURCES[source]


def prediction_basis(prediction) -> str:
    """What a :class:`robustvt.results.Prediction` rests on: a proof or the values found."""
    return PREDICTION_BASIS[bool(prediction.proved)]


def agreement(cell) -> str:
    """A cell's observation (:class:`robustvt.results.CellSummary`) against its claim
    (proved, or predicted), or its stated tolerance, in words (the JSON's ``agreement``)."""
    if cell.vacuous:
        return (
            f"vacuous: the allowed band {cell.allowed_band:.4g} px is not below the region's "
            f"radius {cell.allowance.get('region_radius', float('nan')):.4g} px, so the "
            "successes say nothing (state [sweep] tolerance, px)"
        )
    if cell.allowance.get("source") == "stated":
        if cell.failed == 0:
            return f"every trial within the stated tolerance {cell.allowed_band:.4g} px"
        return (
            f"{cell.failed} of {cell.trials} trials outside the stated tolerance "
            f"{cell.allowed_band:.4g} px"
        )
    claim = cell.prediction.claim
    if claim == "none":
        return "no claim (not certified)"
    if cell.failed == 0:
        return f"agrees: every trial meets the {'proof' if claim == 'proved' else 'prediction'}"
    missed = "proved bound" if claim == "proved" else "certified prediction"
    return f"finding: {cell.failed} of {cell.trials} trials miss the {missed}"


def slow_words(slow) -> str:
    """A late median convergence (:class:`robustvt.results.SlowConvergence`) as a warning."""
    said = "after the end of the run" if slow.median == float("inf") else f"{slow.median:.3g} s"
    return (
        f"median convergence time {said} is above {100 * slow.fraction:.0f}% of the duration "
        f"{slow.duration:g} s: lengthen simulation.duration before reading the failures"
    )


def cell_warnings(cell) -> list[str]:
    """A cell's warnings (the JSON's ``warnings``): a late convergence, or none."""
    return [] if cell.slow is None else [slow_words(cell.slow)]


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
        f"(margin {margin}); {agreement(row)}",
        f"    judged by {allowance_phrase(row.allowance)}",
    ]
    if row.vacuous:
        lines.append(f"    VACUOUS: {vacuous_hint(row.allowance)}")
    lines += [f"    warning: {warning}" for warning in cell_warnings(row)]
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
