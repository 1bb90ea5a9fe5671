"""Designed gains in words (``robustvt gains``): the gains, the solver, the check, the proof.

The design's own eta is met on its samples (an estimate); the independent
check is a value found with a fresh seed (a lower bound of C_M); only the
proof's upper bound proves (:class:`robustvt.results.Design`).
"""

from __future__ import annotations

from robustvt.output.text.constants import verdict_statement
from robustvt.output.text.tolerance import design_ultimate, ultimate_line


def _g(x) -> str:
    return "n/a" if x is None else f"{x:.4g}"


#: A design's condition, in words.
CONDITIONS = {"decay": "decay condition", "theorem1": "Theorem 1 condition"}


def scenario_statement(cert) -> str:
    """The scenario bound of a design (:class:`robustvt.results.ScenarioCertificate`): with
    its confidence, and what it does not cover; none where the design misses its samples."""
    n = cert.samples
    if not cert.met:
        return (
            f"none: constraint generation stopped at max_rounds with samples still violated, "
            f"so the design does not meet its own {n} samples"
        )
    statement = (
        f"probabilistic: with confidence 1 - {cert.beta:g}, a fresh sample violates the "
        f"design's {CONDITIONS[cert.condition]} ({cert.form}) with probability at most "
        f"{cert.eps:.3g} (scenario bound, {cert.decision_variables} decision variables, {n} "
        "i.i.d. samples)"
    )
    if cert.adversarial:
        statement += (
            f"; the {cert.adversarial} points the worst-case search added are not i.i.d. and "
            "the bound does not cover them: it is stated for the i.i.d. samples' constraints"
        )
    return statement


def paper_scale_statement(details) -> str:
    """The paper form's scale (:class:`robustvt.results.PaperDetails`): free, or its range."""
    if details.scale_free:
        return (
            "alpha_min > C_M holds at every scale of the direction (C_M scales with the gains, "
            "static target): the scale is free, reported at 1"
        )
    most = "" if details.scale_max is None else f", at most {details.scale_max:.6g}"
    return f"least scale {details.scale_min:.6g}{most}"


def solver_status(details) -> str:
    """A convex design's solver status, and where constraint generation stopped short."""
    if details.generation_converged:
        return details.status
    return f"{details.status}; stopped at max_rounds, {details.violated_at_stop} samples violated"


def _details_lines(designed, radius) -> list[str]:
    """The decay rate, the ultimate bounds and the solver of a convex design."""
    d, more = designed, designed.details
    lines = [f"  eta      {more.eta:.5g} 1/s ({more.form}, {more.condition})"]
    for u in design_ultimate(more, d.check, min(d.gains), radius):
        lines.append(f"  {ultimate_line(u, u['label'])}")
    lines.append(
        f"  solver   {more.solver} {solver_status(more)}, {more.solve_time_s:.2f} s, "
        f"{more.rounds} rounds, working set {more.working_set}, "
        f"{more.adversarial_added} added by search"
    )
    return lines


def _check_lines(designed) -> list[str]:
    """The independent check (fresh seed) and what the decay condition does not imply."""
    c = designed.check
    lines = [
        f"  check (seed {c.seed}): C_M = {c.C_M:.5g}, margin alpha_min / C_M = "
        f"{c.margin:.4g}, alpha_min > C_M: {c.alpha_min_above_C_M}"
    ]
    if not c.alpha_min_above_C_M and designed.details.condition == "decay":
        lines.append(
            "  note: the decay condition does not imply alpha_min > C_M; these gains make V "
            "decrease on the samples without passing Theorem 1's test (--condition theorem1 "
            "asks for both)"
        )
    return lines


def _proof_lines(proof) -> list[str]:
    """The design's proof (``--prove``): its status, rounds and upper bound."""
    p = proof
    upper = p["C_M_upper"] if p["condition"] == "theorem1" else p["excess_upper"]
    return [
        f"  proof ({p['condition']} condition): {p['status']} after {p['rounds']} design(s), "
        f"{p['points_added']} boxes' centres added; upper bound "
        f"{'none' if upper is None else f'{upper:.5g}'}",
        f"  verdict: {verdict_statement(p['verdict'])}",
    ] + [f"  {line}" for line in _ultimate_lines(p)]


def _ultimate_lines(proof) -> list[str]:
    """A moving target's ultimate bound after the proof, and, where the values found put
    it outside the region, the one line of what gain bound would bring it in."""
    u = proof.get("ultimate")
    if u is None or (u.get("value") == 0.0 and u.get("status") == "proved"):
        return []  # none recorded, or C_N proved 0 (a static target): nothing to bound
    lines = [ultimate_line(u, "C_N / (alpha_min - C_M) (proof)")]
    remedy = proof.get("remedy")
    if remedy is not None and remedy.get("adopted"):
        lines.append(adopted_remedy_statement(remedy))
    if u.get("reach") == "outside":
        lines.append(out_of_reach_statement(u, proof.get("remedy")))
    return lines


def adopted_remedy_statement(remedy: dict) -> str:
    """Why the rounds changed design: the first one's ultimate bound lay outside the region."""
    limit = _g(remedy["alpha_upper"])
    first = ", ".join(_g(g) for g in remedy["from_gains"])
    return (
        f"redesigned: at the first design's gains ({first}) the values found put the ultimate "
        f"bound at {_g(remedy['from_found'])} px or more, outside the {_g(remedy['radius'])} px "
        f'ball; these gains are design.objective = "min-bound" with design.alpha_upper = '
        f"[{limit}, {limit}, {limit}] (alpha_T_max / T)"
    )


def out_of_reach_statement(ultimate: dict, remedy: dict | None) -> str:
    """Why no proof can put the ultimate bound inside the region at these gains, and which
    gain bound would (a min-bound design at the loop's sampling limit, :func:`bound_remedy`)."""
    head = (
        f"not proved: the values found put the ultimate bound at {_g(ultimate['found'])} px or "
        f"more, outside the {_g(ultimate['region_radius'])} px ball, at any budget; "
    )
    if remedy is None:
        return head + "these gains are already a min-bound design at the sampling limit"
    bound, radius, limit = remedy["bound"], remedy["radius"], _g(remedy["alpha_upper"])
    where = f'design.objective = "min-bound" with design.alpha_upper = [{limit}, {limit}, {limit}]'
    if remedy["gains"] is None:
        return head + f"{where} (alpha_T_max / T) is infeasible"
    gains = ", ".join(_g(g) for g in remedy["gains"])
    if bound is None or bound >= radius:
        shown = "none" if bound is None else f"{_g(bound)} px"
        return head + f"even {where} (alpha_T_max / T) gives {shown} (found), not inside"
    return head + f"{where} (alpha_T_max / T) designs ({gains}), bound {_g(bound)} px (found)"


def design_lines(designed, study_name: str, radius: float | None) -> list[str]:
    """``robustvt gains``'s text for a design of study ``study_name``; ``radius``: the
    region's largest ball |Xe| <= radius, px."""
    d, more = designed, designed.details
    lines = [
        f"study {study_name}: objective {d.objective}",
        f"  gains    {', '.join(f'{a:.5g}' for a in d.gains)} (1/s)",
    ]
    if d.objective == "paper":
        lines.append(f"  {paper_scale_statement(more)}")
    else:
        lines += _details_lines(d, radius)
    lines.append(f"  certificate: {scenario_statement(d.certificate)}")
    lines += _check_lines(d)
    if d.proof is not None:
        lines += _proof_lines(d.proof)
    if d.pareto is not None:
        for name, row in d.pareto["paper"].items():
            lines.append(f"  {name}: decay rate {row['eta']:.4g} 1/s met on the design samples")
    return lines
