"""A run's budget in words: each stage's progress line and what its note says it did.

The stages of :mod:`robustvt.pipeline` (and ``robustvt cm``) share a
wall-clock budget; each records in its :class:`robustvt.results.StageRecord`
what it did or, cut short by its share, what it left undone. The notes are
worded here, from the stage's numbers, so that the report, the CLI and
``report.json`` say it alike (:func:`robustvt.output.text.constants.stage_line`).
"""

from __future__ import annotations

#: The comment line of the gain axis ``robustvt run`` adds to its sweep's study file
#: (the folder check reads the study back up to it).
GAIN_AXIS_NOTE = "\n# robustvt run adds the gain axis: "

#: A cut advice stage: ``run``'s words (``robustvt cm`` measures it) and ``cm``'s.
ADVICE_SPENT_RUN = "not measured: the budget is spent (robustvt cm measures it)"
ADVICE_SPENT_CM = "not measured: the budget is spent (a longer --budget)"

#: The kernels' stage when it compiled (not only loaded) the kernels.
COMPILED_NOTE = "compiled: a first run after an install or an edit of robustvt"

#: A proof of the constants that could not run over the latency's box.
NO_LATENCY_PROOF = "no proof of the constants (the latency's delay box is not proved)"

#: A design refuted with no time left to design again.
REFUTED_NO_TIME = "the last gains are refuted and no time is left to design again"


def gains_words(alpha) -> str:
    """Gains as '(a, b, c) 1/s'."""
    return "(" + ", ".join(f"{a:.4g}" for a in alpha) + ") 1/s"


def stage_progress(stage) -> str:
    """A stage's line of progress: its name and its share of the budget (a
    :class:`robustvt.pipeline.Stage`)."""
    if stage.share == 0:
        return f"{stage.name} (not counted in the budget)"
    return f"{stage.name} ({100 * stage.share:.0f}% of the budget left: {stage.allotted:.0f} s)"


def kernels_progress(seconds: float) -> str:
    """The kernels' stage's progress line while it loads or compiles, s so far."""
    return f"kernels: loading or compiling ({seconds:.0f} s)"


def verdict_note(status: str, gains) -> str:
    """The verdict stage: Theorem 1's status at the gains."""
    return f"Theorem 1's condition {status} at gains {gains_words(gains)}"


def proof_stopped_note(boxes: int, seconds: float, timed: bool) -> str:
    """A proof stopped before its target gap: by its time limit (``timed``) or its boxes."""
    by = "time limit" if timed else "box budget"
    return (
        f"the proof stopped at its {by} ({boxes:,} boxes in {seconds:.0f} s) before its target gap"
    )


def infeasible_note(reason) -> str:
    """The design stage: no design, and why."""
    return f"infeasible: {reason}"


def no_time_to_prove_note(round_: int) -> str:
    """The design stage: a round whose gains there was no time left to prove."""
    return f"round {round_}: no time left to prove the gains"


def design_round_note(round_: int, gains, evidence: str, margin: float = 0.0) -> str:
    """The design stage: one round's gains (at its design margin) and what their proof
    says of them."""
    at = f" (design margin {margin:.3g})" if margin > 0 else ""
    return f"round {round_}: gains {gains_words(gains)}{at} {evidence}"


def margin_infeasible_note(round_: int, margin: float) -> str:
    """The design stage: a margin the gain bounds cannot meet; the round before stands."""
    return f"round {round_}: design margin {margin:.3g} infeasible; the gains before stand"


def remedy_round_note(round_: int, remedy: dict) -> str:
    """The design stage: a round whose gains' ultimate bound the values found put outside
    the region, and the design the rounds go on with."""
    from robustvt.output.text.design import adopted_remedy_statement

    return f"round {round_}: {adopted_remedy_statement(remedy)}"


#: The design stage: a proof undecided with no time left for a larger margin.
UNDECIDED_NO_TIME = "the proof of the last gains is undecided and no time is left to design again"


def worst_case_note(simulations: int, per_trial: float) -> str:
    """The worst-case stage: its simulations and their seconds each."""
    return f"{simulations} simulations, {per_trial:.2f} s each"


def bracket_cut_note(simulations: int, asked: int) -> str:
    """The bracket stage cut: its simulations per falsification of those asked."""
    return f"{simulations} simulations per falsification of {asked}"


def bracket_note(broken) -> str:
    """The bracket stage: the least severe scale broken, or none."""
    return f"broken at {broken}" if broken else "not broken"


def samples_cut_note(samples: int) -> str:
    """The sweep stage cut: the analysis samples per cell it kept."""
    return f"{samples} analysis samples per cell of the study's"


def trials_cut_note(trials: int, asked: int) -> str:
    """The sweep stage cut: the trials per cell it kept of the study's."""
    return f"{trials} trials per cell of the study's {asked}"


def sweep_note(cells: int, failed: int) -> str:
    """The sweep stage: its cells and failed trials."""
    return f"{cells} cells, {failed} failed trials"


def budget_comment(trials: int, samples: int) -> str:
    """The comment line of a sweep's study file whose trials or samples the budget cut."""
    return f"# robustvt run's budget: sweep.trials = {trials}, sweep.analysis_samples = {samples}\n"


#: The run's sweep stage, where the folder held an earlier run's sweep of another size.
SWEEP_MADE_AGAIN = "an earlier run's sweep of another size (trials, samples or gains) made again"
