"""The advice's budget in words: what it spent, and what it did not try."""

from __future__ import annotations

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
