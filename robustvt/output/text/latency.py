"""Camera latency in words: the delay box a verdict covers, and a sweep's latency axis.

What the box rests on (a rate proved self-consistent, a failed proof's trial
rate, or the rate found), and up to which latency each gain set is proved,
certified and not broken.
"""

from __future__ import annotations

from robustvt.validation.reach import latency_reach


def reach_lines(summary, label=str) -> list[str]:
    """:func:`latency_reach` in words, one Markdown list item per gain set (none without
    a latency axis). ``label`` names a gain set from its value."""
    import json

    lines = []
    proofs = any(getattr(row.prediction, "proved", None) is not None for row in summary.cells)
    for key, r in latency_reach(summary).items():
        name = label(json.loads(key)) if key != '""' else "the study's gains"

        def upto(value):
            return "none of the latencies swept" if value is None else f"latency {value}"

        proved = (
            f"proved up to {upto(r['proved'])} (sound bounds over a delay box proved "
            "self-consistent)"
            if proofs
            else "proved: no proof ran (sweep.prove_boxes = 0)"
        )
        lines.append(
            f"- {name}: {proved}; "
            f"certified up to {upto(r['certified'])} (the values found); not broken up to "
            f"{upto(r['not_broken'])} (every trial succeeded; observed, not proved), "
            f"of latencies {r['latencies']} (sampling periods)"
        )
    return lines


def box_line(info: dict) -> str:
    """One line: the delay box this analysis used, and why ``cm`` with and without
    ``--prove`` use different boxes (a proof cannot rest on a rate found)."""

    def px(r):
        return "(" + ", ".join(f"{x:.3g}" for x in r) + ") px"

    found = info.get("delay_bound_found", info["delay_bound"])
    if not info.get("proof_asked"):
        return (
            f"{px(info['delay_bound'])} from the largest image rate found (a lower bound); "
            "with --prove cm proves a box instead, starting 25% wider, since a proof cannot "
            "rest on a rate found: the two verdicts may differ"
        )
    what = "proved" if info["box"] == "proved" else "tried (not proved)"
    return (
        f"{px(info['delay_bound'])} {what}, against {px(found)} from the rate found that cm "
        "without --prove uses: a proof needs a rate proved self-consistent, never a rate "
        "found, so the boxes differ"
    )


def _numbers(values, fmt: str) -> str:
    return ", ".join("none" if x is None else format(x, fmt) for x in values)


def box_basis(info) -> str:
    """What a delay box (``cm.json``'s ``latency``, :class:`robustvt.results.LatencyBox`, or
    a design's ``latency``) rests on: a proved rate, a failed proof's trial rate, or the rate
    found."""
    proof = info.get("proof")
    if info["box"] == "proved":
        return (
            f"R = ({_numbers(info['rate'], '.4g')}) px/s a trial rate proved "
            "self-consistent: the sound bound of sup |X_i'| (and the command error's share) "
            "over the region with this box is below it, so along every trajectory that stays "
            "in the region the delay stays in the box (docs/model.md §11): the box is proved"
        )
    if proof is not None:
        bound = _numbers(proof["rate_upper"], ".4g")
        why = proof.get("reason", f"its sound bound ({bound}) px/s is not below it")
        return f"R the last trial rate of a proof that failed ({why}): the box is found, not proved"
    return (
        "R_i the largest |X_i'| found over the region (a lower bound of the supremum): the "
        "constants are values found over a box that is found, not proved"
    )


def latency_statement(info) -> str:
    """The latency as a measurement error and what its box rests on (the JSON's
    ``latency.statement``); ``info`` as for :func:`box_basis`."""
    box = _numbers(info["delay_bound"], ".3g")
    return (
        f"latency {info['steps']} periods (tau = {info['tau']:.4g} s) enters as a measurement "
        f"error |dX_i| <= tau R_i = ({box}) px, {box_basis(info)} (docs/model.md §11)"
    )
