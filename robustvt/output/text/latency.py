"""A sweep's latency axis in words.

Up to which latency each gain set is proved, certified and not broken.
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
