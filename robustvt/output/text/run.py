"""``robustvt run`` in words: its report, one Markdown section a function, and its
summary on the terminal.

What is proved, what is found, with what confidence, what the sweep
observed, and where they disagree; :mod:`robustvt.output.report` writes the
report to report.md and report.html beside its figures.
"""

from __future__ import annotations

from robustvt.model.quantities import REGISTRY
from robustvt.output.text.advice import advice_lines
from robustvt.output.text.constants import (
    certificate_statement,
    gains_verdict_statement,
    stage_lines,
    verdict_statement,
)
from robustvt.output.text.design import scenario_statement
from robustvt.output.text.falsify import bracket_text
from robustvt.output.text.scope import model_words, sampled_words
from robustvt.output.text.sweep import FAILURE_KINDS, agreement, cell_warnings, describe_failures
from robustvt.output.text.tolerance import (
    bracket_judged,
    design_ultimate,
    ultimate_line,
    vacuous_hint,
)
from robustvt.results import Advice, Constants, RunReport, SweepSummary
from robustvt.study.schema import Study
from robustvt.validation.montecarlo import cell_label

__all__ = ["bracket_lines", "findings", "render_markdown", "run_lines", "uncertainty_text"]


def _fmt(x, digits=4):
    if x is None:
        return "n/a"
    if isinstance(x, float):
        return f"{x:.{digits}g}"
    return str(x)


def _gains(alpha):
    return "(" + ", ".join(f"{a:.4g}" for a in alpha) + ") 1/s"


#: The report's own words on what its results mean (rendered under "How to read this report").
READING = [
    "**Theorem 1's test.** V = |Xe|^2 / 2 decreases when the smallest gain alpha_min exceeds "
    "C_M, the largest rate at which the model's errors can push the image error up "
    "(Xe' M Xe / |Xe|^2 over the uncertainty box and the region). robustvt finds C_M by "
    "sampling and worst-case search: the value found is a lower bound of the true supremum, so "
    "'passes' means alpha_min > C_M at the worst case found, with the stated confidence, not a "
    "proof. Only a sound upper bound proves (`robustvt cm --prove`, the table above): the "
    "verdict then reads proved, refuted or undecided. A moving target adds C_N > 0: then "
    "only an ultimate bound C_N / (alpha_min - C_M) "
    "is claimed, never convergence.",
    "**SNC (the paper's stability necessary condition).** Quantized wheel and tilt commands "
    "differ from the ideal ones by delta; the Lyapunov decrease survives only when "
    "Xe' B delta >= 0 on every channel. Law (17) moves each command to the neighbouring "
    "quantization level whenever that sign is wrong, so the SNC holds at every step and "
    "Theorem 1's statement applies to the quantized loop. Without law (17) the analysis says "
    "nothing about the quantized loop: its cells are marked 'no claim'.",
    "**The two design conditions.** `theorem1` asks alpha_min >= C_M + eta on every design "
    "sample: gains that meet it pass Theorem 1's test with margin eta. `decay` asks only that "
    "V decrease at rate eta on every sample (Xe' (diag(alpha) - M) Xe >= eta |Xe|^2): it is "
    "less conservative, reaches gains `theorem1` cannot, but does not imply alpha_min > C_M, "
    "so its independent check may fail Theorem 1's test while the loop still decays.",
    "**Which result to trust.** First a proof, where there is one: it is deterministic and "
    "covers the whole box and region. Then the independent check (a fresh seed, the worst-case "
    "search against the designed gains): it is what a certificate of the gains rests on; the "
    "design's own eta is measured on the points it was fitted to. Then the sweep: success "
    "rates against the 3-D truth plant, with Clopper-Pearson intervals, are observations, not "
    "bounds, but they show where Theorem 1 is conservative (every trial succeeds without a "
    "certificate) and where it is contradicted (a certified cell with failures: a finding). "
    "The extreme-value estimate is an estimate only; only a sound upper bound of C_M would be "
    "a proof.",
]


def _render_worst_case(report: RunReport, study: Study) -> list[str]:
    runs = report.worst_case_runs
    if not runs:
        return []
    w = report.cm.worst_case
    p, state = w["parameters"], w["state"]
    names = [n for n in study.uncertainty.quantities() if n in p]
    where = ", ".join(f"{n} = {_fmt(p[n]) if not isinstance(p[n], list) else p[n]}" for n in names)
    lines = [
        "### The worst case found, simulated",
        "",
        f"The sample where the search found C_M (ratio {_fmt(state['ratio'])} 1/s): true "
        f"{where or 'parameters as nominal'}; image state X = "
        f"({', '.join(_fmt(x, 3) for x in state['X'])}) px, tilt {_fmt(state['phi'], 3)} rad, "
        f"heading {_fmt(state['theta'], 3)} rad. Its 3-D world, simulated against the truth "
        f"plant with the study's quantizer and law (17) for {_fmt(study.simulation.duration)} s:",
        "",
    ]
    for label, r in runs.items():
        final = ", ".join(_fmt(x, 3) for x in r["final_error"])
        what = (
            "lost the target"
            if r["lost"]
            else f"converged at {_fmt(r['t_converge'], 3)} s"
            if r["converged"]
            else "did not converge within the run"
        )
        lines.append(f"- {label}: {what}; final error ({final}) px.")
    return [*lines, "", "![the worst case, simulated](worst_case.png)", ""]


def _render_stages(report: RunReport) -> list[str]:
    """What each stage got of the budget, took, and whether it was cut short."""
    if not report.stages:
        return []
    cut = [r.name for r in report.stages if r.cut]
    lines = [
        "## The budget",
        "",
        f"The run had {_fmt(report.budget)} s of wall clock, shared among its stages (the "
        "verdict of the study's gains first, the design and its proof next, the sweep and the "
        "bracket after); what a stage left went to those after it. "
        + (
            f"Cut short by its share: {', '.join(cut)} (a longer --budget gives them more)."
            if cut
            else "No stage was cut short."
        )
        + f" Worlds found by the stages and fed to the design: {report.worlds}.",
        "",
        "| stage | share | seconds allotted | seconds taken | cut | what it did |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for r in report.stages:
        lines.append(
            f"| {r.name} | {100 * r.share:.0f}% | {r.allotted:.0f} | {r.seconds:.0f} | "
            f"{'yes' if r.cut else 'no'} | {r.note or '-'} |"
        )
    return [*lines, ""]


def _render_advice(advice: Advice | None) -> list[str]:
    lines = ["## What to do next", ""]
    if advice is None:
        return [
            *lines,
            "Nothing to relax: the study's gains pass Theorem 1's test at the worst case found "
            "and the design succeeded.",
            "",
        ]
    lines += [
        "Each suggestion below was tried on a changed copy of the study and measured, the "
        "most helpful first; change the study file as shown and run again. Each says what it "
        "rests on, from the best information of the run: proved (a sound upper bound), "
        "refuted (a point reaches C_M >= alpha_min) or found (alpha_min > C_M found by "
        "sampling and search, a lower bound of C_M: a prediction, not a proof).",
        "",
        *[f"{i}. {text}" for i, text in enumerate(advice.next, 1)],
        "",
    ]
    if (advice.sensitivity or {}).get("rows"):
        lines += ["![which uncertain quantity drives C_M](sensitivity.png)", ""]
    return lines


def findings(cm: Constants, gains_report, sweep: SweepSummary, own, designed) -> list[str]:
    """Where the analysis and the sweep agree and disagree, in plain words."""
    out: list[str] = []
    conservative: dict[str, list[str]] = {}
    uncovered = [0, 0, 0]
    for row in sweep.cells:
        values = dict(row.values)
        who = _fmt_value(values.pop("gains", own), own, designed)
        where = ", ".join(f"{k} = {_fmt(v)}" for k, v in values.items()) or "every cell"
        pred, n, k = row.prediction, row.trials, row.successes
        if row.vacuous:
            continue  # its successes say nothing (the table flags it)
        if row.allowance.get("source") == "stated":
            if k < n:
                out.append(
                    f"Tolerance: {who} at {where}: {n - k} of {n} trials keep a band above the "
                    f"stated tolerance {_fmt(row.allowed_band)} px."
                )
            continue
        if pred.certified and k < n:
            out.append(
                f"Disagreement: {who} at {where} are certified, yet {n - k} of {n} trials "
                "missed the prediction: a finding about the analysis or the region, not noise."
            )
        elif not pred.applies:
            uncovered[0] += 1
            uncovered[1] += k
            uncovered[2] += n
        elif not pred.certified and k == n:
            conservative.setdefault(who, []).append(f"{where} (margin {_fmt(pred.margin, 3)})")
    if not out and any(r.prediction.certified for r in sweep.cells):
        out.append("Every trial of every certified cell met the prediction.")
    for who, cells in conservative.items():
        out.append(
            f"Conservatism: {who} are not certified at {'; '.join(cells)}, yet every trial "
            "there succeeded: Theorem 1's condition is sufficient, not necessary."
        )
    if uncovered[0]:
        out.append(
            f"Without law (17) the certificate says nothing (the quantization breaks the "
            f"SNC): {uncovered[1]} of {uncovered[2]} trials succeeded over {uncovered[0]} cells."
        )
    gain = cm.refinement_gain
    if gain and gain > 0.05:
        out.append(
            f"Sampling alone underestimates C_M: the worst-case search raised it by "
            f"{100 * gain:.0f}% over the maximum of {cm.samples} i.i.d. samples."
        )
    return out


def _latency_lines(sweep, own, designed) -> list[str]:
    """With a latency axis: up to which latency each gain set is proved, certified, not broken."""
    from robustvt.output.text.latency import reach_lines

    lines = reach_lines(sweep, lambda v: _fmt_value(v, own, designed))
    return ["## Latency: proved, certified, not broken", "", *lines, ""] if lines else []


def _fmt_value(v, own, designed):
    if isinstance(v, list) and list(map(float, v)) == list(own):
        return "the study's gains"
    if designed is not None and isinstance(v, list) and list(v) == list(designed):
        return "the designed gains"
    if isinstance(v, str):
        return v
    return _fmt(v)


def _ultimate(ultimate: dict) -> str:
    text = ultimate_line(ultimate)
    return "**U" + text[1:].replace("ultimate bound", "ltimate bound**", 1)


def _proved_lines(cm: Constants) -> list[str]:
    """Each constant as [found, proved upper bound], and what the proof covered."""
    p = cm.proof
    if p is None:  # cm.proved: whether a proof ran
        return ["- No proof was run: every constant above is a lower bound only."]
    rows = [
        "",
        "| constant | found (lower bound) | proved upper bound | gap |",
        "| --- | --- | --- | --- |",
    ]
    for label, kind, key in (
        ("C_M", "ratio", "C_M"),
        ("C_M^sym", "sym", "C_M_sym"),
        ("C_N", "c_norm", "C_N"),
        ("Lyapunov excess", "excess", "excess"),
    ):
        gap = p["suprema"][kind]["gap"]
        rows.append(
            f"| {label} | {_fmt(getattr(cm, key))} | {_fmt(getattr(cm, key + '_upper'))} | "
            f"{'-' if gap == 0 else _fmt(gap, 3)} |"
        )
    rows += [
        "",
        f"- The upper bounds are proofs (deterministic): {p['method']}, over the whole "
        f"uncertainty box and region, {p['boxes']} boxes in {_fmt(p['seconds'], 3)} s "
        f"(time limit {_fmt(p['time_limit'], 3)} s, at most {_fmt(p['evaluations'])} boxes "
        f"per constant; target gap {_fmt(p['target_gap'], 3)} "
        f"{'reached' if p['reached'] else 'not reached'}).",
    ]
    if cm.verdict.scope is not None:
        rows.append(f"- What the verdict covers: {model_words(cm.verdict.scope)}.")
    if cm.sampled is not None:
        rows += [
            f"- {sampled_words(cm.sampled)}.",
            f"- What the sampled verdict covers: {model_words(cm.sampled.scope)}.",
        ]
    return rows


def uncertainty_text(study: Study) -> str:
    """The study's uncertainty box in one sentence, each quantity with its unit."""

    def error(value, unit, percent):
        def one(x):
            return _fmt(100 * x, 3) + "%" if percent else _fmt(x, 3) + (f" {unit}" if unit else "")

        if isinstance(value, int | float):
            return f"±{one(value)}"
        pairs = value if isinstance(value, list) else [value]
        return ", ".join(f"[{one(lo)}, {one(hi)}]" for lo, hi in pairs)

    parts = []
    for name, b in study.uncertainty.quantities().items():
        unit = REGISTRY[name].unit
        errors = [error(b.rel, unit, True)] if b.rel is not None else []
        errors += [error(b.abs, unit, False)] if b.abs is not None else []
        parts.append(f"{name} {' '.join(errors)}")
    return (
        "Uncertainty (errors around the controller's model): "
        + (", ".join(parts) or "none")
        + f" (scale {_fmt(study.uncertainty.scale)})."
    )


def _question_lines(report: RunReport, study: Study) -> list[str]:
    """The title, the study's description and the question the report answers."""
    return [
        f"# robustvt report: {report.study}",
        "",
        report.description or "",
        "",
        "## The question",
        "",
        f"Do the gains {_gains(report.own_gains)} keep the image error of the visual tracking "
        "loop decreasing (Theorem 1 of Tsai and Song) for every perturbation of the study's "
        "uncertainty box and every state of its region, and what gains would?",
        "",
        uncertainty_text(study),
        "",
    ]


def _verdict_lines(report: RunReport) -> list[str]:
    """The verdict on the study's gains: the constants found, proved where proved."""
    cm = report.cm
    v = cm.verdict
    return [
        "## What is proved, and what is found",
        "",
        f"- **Verdict for the study's gains:** Theorem 1's condition {v.status}, the direct "
        f"decay condition {v.decay_status}. {verdict_statement(v)}.",
        f"- C_M = {_fmt(cm.C_M)} 1/s: the largest Xe' M Xe / |Xe|^2 the worst-case search "
        f"found; the maximum over {cm.samples} i.i.d. samples was {_fmt(cm.C_M_sampled)}. "
        "Both are lower bounds of the true supremum.",
        f"- C_M^sym = {_fmt(cm.C_M_sym)} 1/s (every direction), C_N = {_fmt(cm.C_N)} px/s "
        "(the term that does not vanish with the error; zero means asymptotic convergence is "
        "possible).",
        f"- {_ultimate(v.ultimate)}.",
        *_proved_lines(cm),
        f"- Confidence: {certificate_statement(cm.certificate)}.",
        f"- Extreme-value estimate of the supremum: "
        f"{_fmt(cm.bounds['C_M_evt'].value)} (an estimate, never a bound).",
        "",
        "![distribution of the ratio](cm.png)",
        "",
    ]


def _design_lines(report: RunReport) -> list[str]:
    """The designed gains: their eta, certificate, independent check and best information."""
    g, own, designed = report.design, report.own_gains, report.designed_gains
    lines = ["## Designed gains", ""]
    if g is None:
        return [*lines, f"No design: {report.infeasible}", ""]
    check, more = g.check, g.details
    lines += [
        f"- Objective {g.objective}, form {more.form}, condition "
        f"{more.condition}: gains **{_gains(designed)}** against the "
        f"study's {_gains(own)} and Table I's large set (0.3125, 0.75, 0.25).",
        f"- Decay rate eta = {_fmt(more.eta)} 1/s met on the design samples, "
        f"the points the worst-case search added ({more.adversarial_added}) and the "
        f"worlds the run's other stages found ({more.worlds_added})"
        + (
            "."
            if more.search_converged
            else ": the search still found violating points when its rounds ran out."
        ),
        f"- Certificate: {scenario_statement(g.certificate)}.",
        f"- Independent check with a fresh seed ({check.seed}): C_M = "
        f"{_fmt(check.C_M)}, margin alpha_min / C_M = {_fmt(check.margin, 3)}: "
        + (
            "alpha_min is above the C_M found (a lower bound: not a proof)."
            if check.alpha_min_above_C_M
            else "Theorem 1's condition fails at a point found."
        ),
    ]
    bounds = design_ultimate(more, check, min(g.gains), report.cm.verdict.invariant_radius)
    lines += [f"- {ultimate_line(u, u['label'])}." for u in bounds]
    if report.designed_verdict is not None:
        v = report.designed_verdict
        lines.append(
            f"- **Best information of the run on the designed gains: {v.evidence}** "
            f"({v.stage}): {gains_verdict_statement(v)}."
        )
    lines.append("")
    if g.pareto is not None:
        lines += ["![Pareto front](pareto.png)", ""]
    return lines


#: How a sweep's cells are judged, above its table.
SWEEP_READING = (
    "Each cell ran its trials against the 3-D truth plant with quantized commands. A trial "
    "succeeds when it converges, or, not lost, its steady-state band stays within the "
    "allowed band: the study's stated tolerance (`sweep.tolerance`, px) where it states "
    "one, else the predicted ultimate bound plus the quantization band. A band not below "
    "the region's radius is **vacuous**: every trial that keeps the target meets it, and "
    "its successes say nothing. Intervals are Clopper-Pearson, "
    "95%. The claim of a cell is 'proved' where sound upper bounds prove Theorem 1's "
    "condition and an ultimate bound inside the region (the trials are then held to the "
    "proved bound; `sweep.prove_boxes` asks for the proofs), 'certified' where the values "
    "found predict it (a prediction, not a proof), else none."
)


def _sweep_lines(report: RunReport) -> list[str]:
    """The sweep's table, a row per cell, its warnings, and its figures."""
    own, designed = report.own_gains, report.designed_gains
    lines = [
        "## What the sweep observed",
        "",
        SWEEP_READING,
        "",
        "| cell | trials | success | 95% interval | failures by kind | allowed band | claim "
        "| agreement |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    warnings = []
    for row in report.sweep.cells:
        values = cell_label(row.values, lambda x: _fmt_value(x, own, designed))
        kinds = describe_failures(row.failure_kinds) if row.failed else "-"
        band = f"{_fmt(row.allowed_band)} px ({row.allowance.get('source', 'n/a')})"
        band = f"**VACUOUS** {band}" if row.vacuous else band
        lines.append(
            f"| {values} | {row.trials} | {row.successes} | "
            f"[{row.ci_low:.3f}, {row.ci_high:.3f}] | {kinds} | {band} | "
            f"{row.prediction.claim} | {agreement(row)} |"
        )
        warnings += [f"- Warning, {values}: {w}." for w in cell_warnings(row)]
        if row.vacuous:
            warnings.append(f"- Vacuous, {values}: {vacuous_hint(row.allowance)}.")
    return [
        *lines,
        "",
        "Failure kinds, each failed trial counted once in this order: "
        + "; ".join(FAILURE_KINDS.values())
        + ".",
        *(["", *warnings] if warnings else []),
        "",
        "![success rate](sweep/success_rate.png)",
        "",
        "![band and bound](sweep/band_vs_bound.png)",
        "",
        "![error envelopes](sweep/envelopes.png)",
        "",
    ]


def _closing_lines(report: RunReport) -> list[str]:
    """The latency's reach, the bracket, the findings, the advice, the budget, how to
    read the report and its provenance."""
    own, designed = report.own_gains, report.designed_gains
    versions = report.provenance["versions"]
    return [
        *_latency_lines(report.sweep, own, designed),
        "## The bracket: proved, certified, not broken, broken",
        "",
        *bracket_lines(report.bracket),
        "",
        "![bracket](bracket/bracket.png)",
        "",
        "## Where the analysis and the sweep agree and disagree",
        "",
        *([f"- {f}" for f in report.findings] or ["- They agree on every cell."]),
        "",
        *_render_advice(report.advice),
        *_render_stages(report),
        "## How to read this report",
        "",
        *[line for text in READING for line in (text, "")],
        "## Provenance",
        "",
        f"Study {report.study}, seed {report.seed}, robustvt "
        f"{versions['robustvt']}, numpy "
        f"{versions['numpy']}. The study text is in report.json.",
        "",
    ]


def render_markdown(report: RunReport, study: Study) -> str:
    """The report as Markdown, in plain words, one section after another."""
    lines = [
        *_question_lines(report, study),
        *_verdict_lines(report),
        *_render_worst_case(report, study),
        *_design_lines(report),
        *_sweep_lines(report),
        *_closing_lines(report),
    ]
    return "\n".join(lines)


def bracket_lines(b: dict) -> list[str]:
    """The bracket in plain words, one Markdown list item per claim."""
    axis = b["axis"].replace("_", " ")

    def say(pair, yes, no):
        good, bad = pair
        parts = [
            f"{yes} at {axis} {_fmt(good)}" if good is not None else f"{yes} at no scale tried"
        ]
        if bad is not None:
            parts.append(f"{no} at {_fmt(bad)}")
        return ", ".join(parts)

    scales = ", ".join(_fmt(e["scale"]) for e in b["trials"])
    lines = [f"Scales tried along the {axis}: {scales}."]
    if b["proved"] is None:
        lines.append("- **Proved:** not computed (no sound-bound prover was given).")
    else:
        for condition, pair in b["proved"].items():
            lines.append(f"- **Proved ({condition}):** {say(pair, 'proved', 'not proved')}.")
    lines.append(
        "- **Certified with confidence** (the sampled analysis; a probabilistic statement, "
        f"not a proof): {say(b['certified'], 'certified', 'not certified')}."
    )
    lines.append(
        f"- **Falsify** (CMA-ES, {b['budget']} simulations per scale): "
        f"{say(b['broken'], 'not broken within the budget', 'broken')}. Not broken is no "
        "proof; broken is a counterexample that replays."
    )
    if b.get("counterexample_path"):
        c = b["counterexample"]
        lines.append(
            f"- Counterexample at {axis} {_fmt(b['broken'][1])}: a {c['failure']} failure after "
            f"{c['simulations']} simulations, `{b['counterexample_path']}` "
            "(`robustvt sweep FILE --trials 1` replays it)."
        )
    lines += [f"- {f}" for f in bracket_judged(b)]
    lines += [f"- {f}" for f in b["findings"]]
    return lines


def run_lines(report, name: str, budget: float, out) -> list[str]:
    """The run of study ``name`` (:class:`robustvt.results.RunReport`) in a few lines;
    ``budget``: its seconds; ``out``: its folder."""
    lines = [
        f"study {name}: {verdict_statement(report.cm.verdict)}",
        f"  {ultimate_line(report.cm.verdict.ultimate)}",
    ]
    if report.design is not None:
        g, v = report.design, report.designed_verdict
        lines.append(
            f"designed gains {', '.join(f'{a:.4g}' for a in g.gains)} 1/s: {v.evidence} "
            f"({v.stage}: {gains_verdict_statement(v)})"
        )
    lines.append(bracket_text(report.bracket))
    lines += [f"- {finding}" for finding in report.findings]
    lines += advice_lines(report.advice)
    lines.append(f"budget {budget:g} s, {report.worlds} worlds found fed to the design:")
    lines += stage_lines(report.stages)
    return [*lines, f"report: {out / 'report.html'} (and report.md, report.json)"]
