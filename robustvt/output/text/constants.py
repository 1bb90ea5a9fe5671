"""The robustness constants of ``robustvt cm`` in words: the table, the proof, the verdicts.

Each line labels its numbers: a value found is a lower bound, an upper bound
is "proved", an extreme-value fit an "estimate", the certificate a statement
with confidence (:class:`robustvt.results.Constants`).
"""

from __future__ import annotations

from robustvt.output.text.latency import box_line, latency_statement
from robustvt.output.text.numbers import upper
from robustvt.output.text.scope import model_words, observed_words, sampled_words
from robustvt.output.text.tolerance import ultimate_line

#: The rows of the constants' table: label, field, and the sampled field beside it.
ROWS = (
    ("C_M", "C_M", "C_M_sampled"),
    ("C_M^sym", "C_M_sym", "C_M_sym_sampled"),
    ("C_N", "C_N", "C_N_sampled"),
    ("excess", "excess", None),
)


def certificate_statement(cert) -> str:
    """The order-statistic statement (:class:`robustvt.results.Certificate`), with its
    confidence."""
    return (
        f"with confidence {1 - cert.beta:g}, a fresh sample's ratio exceeds C_M_sampled with "
        f"probability at most {cert.eps:.3g} (order statistic of {cert.samples} i.i.d. "
        "samples); C_M (refined) is the best value found, a lower bound of the true supremum"
    )


def _refuted_words(v) -> str:
    return (
        f"not certified: Theorem 1's sufficient condition fails, alpha_min = {v.alpha_min:.4g} "
        f"<= C_M >= {v.C_M:.4g} (a point of the region reaches it); this alone does not show "
        "V' >= 0"
    )


def _proved_words(v) -> str:
    """Theorem 1's condition proved, and what C_N's bound adds (invariance, convergence)."""
    r = v.invariant_radius
    where = "" if r is None else f" |Xe| <= {r:.4g} px"
    # a region that holds no ball about Xbar keeps nothing invariant: no ball to name
    no_ball = r is not None and not r > 0
    text = (
        f"Theorem 1's condition proved: alpha_min = {v.alpha_min:.4g} > C_M <= "
        f"{upper(v.C_M_upper, below=v.alpha_min)} (sound upper bound; found {v.C_M:.4g})"
    )
    if v.C_N_upper == 0 and no_ball:
        return text + (
            ", C_N = 0: V' < 0 on the region, but the region holds no ball about Xbar "
            "(radius 0): no invariance claim"
        )
    if v.C_N_upper == 0:
        return text + f", C_N = 0: V' < 0 on the region, the ball{where} is invariant"
    if v.ultimate_bound_proved is not None:
        return text + (
            f", C_N <= {upper(v.C_N_upper)}: |Xe| is driven to at most "
            f"{upper(v.ultimate_bound_proved, below=r)} px inside the ball{where}"
        )
    return text + (
        ", but with C_N > 0 the proved ultimate bound does not lie inside the region: "
        "no convergence claim"
    )


def _undecided_words(v) -> str:
    """Not refuted, not proved: why not, and what the values found estimate."""
    a, up = v.alpha_min, v.C_M_upper
    if up is not None:
        why = f", but the sound upper bound {up:.4g} is not below alpha_min (by {up - a:.3g})"
    elif v.proof_run:
        why = ", and the proof found no finite upper bound in its time"
    else:
        why = ", a lower bound only (no proof run)"
    margin = "" if v.margin is None else f" (margin {v.margin:.3g})"
    text = f"undecided: alpha_min = {a:.4g} > C_M found = {v.C_M:.4g}{margin}{why}"
    if v.C_N > 0:
        text += (
            f"; C_N = {v.C_N:.4g} > 0: the ultimate bound {v.ultimate_bound:.4g} px "
            "(from the values found) is an estimate, not a claim"
        )
    return text


def decay_words(v) -> str:
    """The direct decay condition's status (:attr:`robustvt.results.Verdict.decay_status`)."""
    if v.decay_status == "proved":
        return f"V' <= {v.excess_upper:.4g} |Xe|^2 < 0 proved" + (
            " (quadratic part; C_N > 0 adds a linear term)" if v.C_N > 0 else ""
        )
    if v.decay_status == "refuted":
        return f"a state with V' >= 0 in the quadratic part found (excess {v.excess:.4g})"
    found = "" if v.excess is None else f" (excess found {v.excess:.4g})"
    return "not proved" + found


def latency_words(v) -> str:
    """What the latency's delay box rests on, as the verdict's last sentence ('' without)."""
    if v.delay_box == "proved":
        return (
            ". The latency's delay box is proved (a self-consistent sound rate bound): the "
            "constants cover the latency"
        )
    if v.delay_box == "found":
        return (
            ". The latency's delay box is found, not proved (its rate a value found): no "
            "proof covers the latency"
        )
    return ""


def verdict_statement(v) -> str:
    """A :class:`robustvt.results.Verdict` in words; every claim labelled as proved, found or
    estimated (``cm.json``'s and a design proof's ``verdict.statement``)."""
    if v.status == "refuted":
        text = _refuted_words(v)
    elif v.status == "proved":
        text = _proved_words(v)
    else:
        text = _undecided_words(v)
    return f"{text}. Direct decay condition: {decay_words(v)}{latency_words(v)}"


def gains_verdict_statement(g) -> str:
    """What a :class:`robustvt.results.GainsVerdict` rests on, in its stage's words."""
    if g.basis == "verdict":
        return verdict_statement(g.verdict)
    if g.basis == "check" and g.seed is None:
        return f"C_M found {g.C_M:.4g}"
    if g.basis == "check":
        return f"independent check (seed {g.seed}): C_M found {g.C_M:.4g}, margin {g.margin:.3g}"
    return f"a world found by the sweep or the bracket reaches C_M >= {g.C_M:.4g} >= alpha_min"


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
        f"  certificate: {certificate_statement(found.certificate)}",
        f"  verdict: {verdict_statement(found.verdict)}",
        f"    ({model_words(found.verdict.scope)})",
        f"  {ultimate_line(found.verdict.ultimate)}",
    ]
    if found.latency is not None:
        lines += [
            f"  latency: {latency_statement(found.latency)}",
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
    if record.share == 0:  # loading the kernels: the budget's clock stops
        return f"{record.name}: {record.seconds:.0f} s, not counted in the budget{cut}{note}"
    return (
        f"{record.name}: {record.seconds:.0f} s of {record.allotted:.0f} s "
        f"({100 * record.share:.0f}% of what was left){cut}{note}"
    )


def stage_lines(records) -> list[str]:
    """What each stage got of the budget and did with it, a line each."""
    return [f"  stage {stage_line(record)}" for record in records]
