"""The robustness constants of ``robustvt cm`` in words: the table, the proof, the verdicts.

Each line labels its numbers: a value found is a lower bound, an upper bound
is "proved", an extreme-value fit an "estimate", the certificate a statement
with confidence (:class:`robustvt.results.Constants`).
"""

from __future__ import annotations

from robustvt.output.text.latency import box_line
from robustvt.output.text.scope import model_words, observed_words, sampled_words
from robustvt.output.text.tolerance import ultimate_line

#: The rows of the constants' table: label, field, and the sampled field beside it.
ROWS = (
    ("C_M", "C_M", "C_M_sampled"),
    ("C_M^sym", "C_M_sym", "C_M_sym_sampled"),
    ("C_N", "C_N", "C_N_sampled"),
    ("excess", "excess", None),
)


def table_lines(found) -> list[str]:
    """Each constant found (a lower bound) beside its proved upper bound, if any."""
    lines = [
        f"study {found.study}, gains {list(found.gains)}, {found.samples} samples",
        "  constant   found (lower bound)   proved upper bound",
    ]
    for label, key, sampled in ROWS:
        upper = getattr(found, f"{key}_upper")
        upper = "not proved (--prove)" if upper is None else f"{upper:.6g}"
        extra = "" if sampled is None else f"  (sampled {getattr(found, sampled):.6g})"
        lines.append(f"  {label:<9}  {getattr(found, key):<20.6g}  {upper}{extra}")
    return lines


def proof_line(found) -> str:
    """What the branch and bound did: boxes, seconds, gap (with ``--prove``)."""
    if found.proof is None:  # a latency's delay box that is not proved
        return "  proof: none (the latency's delay box is not proved; see latency below)"
    p = found.proof
    limit = "no time limit" if p["time_limit"] is None else f"limit {p['time_limit']:g} s"
    gap_text = "none yet" if found.gap is None else f"{found.gap:.3g}"
    return (
        f"  proof: {p['boxes']} boxes in {p['seconds']:.1f} s ({limit}), C_M gap {gap_text}, "
        f"target gap {p['target_gap']:g} {'reached' if p['reached'] else 'not reached'}"
    )


def cm_lines(found, *, prove: bool, observed=None) -> list[str]:
    """``robustvt cm``'s text: the constants, the proof asked, the verdicts and their models.

    ``observed``: the simulator's band and its number of runs (with the sampled verdict).
    """
    lines = table_lines(found)
    if prove:
        lines.append(proof_line(found))
    evt = found.bounds["C_M_evt"].value
    lines += [
        f"  extreme-value estimate {'none' if evt is None else f'{evt:.6g}'} (not a bound)",
        f"  certificate: {found.certificate['statement']}",
        f"  verdict: {found.verdict.statement}",
        f"    ({model_words(found.verdict.scope)})",
        f"  {ultimate_line(found.verdict.ultimate)}",
    ]
    if found.latency is not None:
        lines += [
            f"  latency: {found.latency['statement']}",
            f"  delay box: {box_line(found.latency)}",
        ]
    if found.sampled is not None:
        lines += [
            f"  {sampled_words(found.sampled)}",
            f"    ({model_words(found.sampled.scope)})",
            f"  {observed_words(*observed)}",
        ]
    return lines


def stage_line(record) -> str:
    """What one stage got of the budget (:class:`robustvt.results.StageRecord`) and did."""
    cut = "; cut short by its share" if record.cut else ""
    note = f": {record.note}" if record.note else ""
    return (
        f"{record.name}: {record.seconds:.0f} s of {record.allotted:.0f} s "
        f"({100 * record.share:.0f}% of what was left){cut}{note}"
    )


def stage_lines(records) -> list[str]:
    """What each stage got of the budget and did with it, a line each."""
    return [f"  stage {stage_line(record)}" for record in records]
