"""A falsification and a bracket in words (``robustvt falsify``, the run's report).

A world that breaks the loop is a counterexample that replays; "not broken"
within a budget is a searched lower bound of the margin, no proof
(:class:`robustvt.results` and :mod:`robustvt.validation.falsify`).
"""

from __future__ import annotations

from robustvt.output.text.tolerance import bracket_judged, falsify_judged, vacuous_hint


def falsify_lines(result, report: dict, study_name: str, budget: int, out) -> list[str]:
    """``robustvt falsify``'s text: what broke (or the nearest miss), the band it was
    judged by, and where it is written."""
    if result.found:
        lines = [
            f"study {study_name}: {result.failure} failure after {result.simulations} of "
            f"{budget} simulations ({result.method}, {result.seconds:.1f} s); robustness "
            f"{result.robustness:.3g}",
            f"counterexample: {result.counterexample} (replay: robustvt sweep FILE --trials 1)",
        ]
    else:
        lines = [
            f"study {study_name}: not broken within {budget} simulations ({result.method}, "
            f"{result.seconds:.1f} s); nearest miss robustness {result.robustness:.3g} "
            "(a searched lower bound of the margin, no proof)"
        ]
    lines.append(f"  {falsify_judged(report)}")
    if result.vacuous:
        lines.append(f"  VACUOUS: {vacuous_hint(result.allowance)}")
    return [*lines, f"written: {out / 'falsify.json'}"]


def counterexample_words(study_name: str, result) -> tuple[list[str], str]:
    """A counterexample file's comment lines and ``description``: what the world is (a
    failure or the nearest miss), how it was found, and how to replay it."""
    what = f"a {result.failure} failure" if result.found else "the nearest miss (no failure)"
    comments = [
        f"# robustvt falsify: {what} of study {study_name!r}, found by {result.method}",
        f"# (objective {result.objective}, seed {result.seed}, after {result.simulations}"
        f" simulations; robustness {result.robustness:.6g}).",
        "# True parameters as zero-width boxes, the initial state as a region of one point;",
        "# `robustvt sweep THIS --trials 1` simulates exactly this world.",
    ]
    return comments, f"{what} of {study_name}"


def finding_line(f) -> str:
    """A bracket's finding (:class:`robustvt.results.BracketFinding`) in words."""
    if f.kind == "certified_broken":
        return (
            f"Finding: at {f.axis} {f.scale:.4g} the sampled analysis certifies "
            f"Theorem 1's condition, yet falsify found a {f.failure} "
            "failure: the certificate is about the continuous-time model on the "
            "region, the counterexample about the sampled, quantized loop."
        )
    if f.kind == "proved_broken":
        return (
            f"Finding: at {f.axis} {f.scale:.4g} the {f.condition} condition is "
            f"PROVED, yet falsify broke the loop ({f.failure}): the "
            "proof's model (continuous time, unquantized) is not the loop simulated."
        )
    return (
        f"Finding: {f.condition} is proved up to {f.axis} {f.scale:.4g}, beyond the "
        f"least severe broken scale {f.broken:.4g}."
    )


def finding_lines(result) -> list[str]:
    """The findings of a bracket (:class:`robustvt.validation.falsify.Bracket`), each once."""
    return list(dict.fromkeys(finding_line(f) for f in result.findings))


def bracket_text(report: dict) -> str:
    """The bracket in a few lines of plain words."""
    axis = report["axis"]

    def pair(p, yes, no):
        good, bad = p
        parts = []
        if good is not None:
            parts.append(f"{yes} at {good:.4g}")
        if bad is not None:
            parts.append(f"{no} at {bad:.4g}")
        return "; ".join(parts)

    lines = [f"bracket along {axis} over [{report['low']:.4g}, {report['high']:.4g}]:"]
    if report["proved"] is None:
        lines.append("  proved: not computed")
    else:
        for condition, p in report["proved"].items():
            lines.append(f"  proved ({condition}): {pair(p, 'proved', 'not proved') or 'n/a'}")
    lines.append(
        "  certified with confidence (sampled analysis): "
        + pair(report["certified"], "certified", "not certified")
    )
    lines.append(
        f"  falsify ({report['budget']} simulations each): "
        + pair(report["broken"], "not broken", "broken")
    )
    lines += [f"  {f}" for f in bracket_judged(report)]
    lines += [f"  {f}" for f in report["findings"]]
    return "\n".join(lines)


def bracket_lines(report: dict, out) -> list[str]:
    """``robustvt falsify --bracket``'s text: the bracket, its counterexample, its files."""
    lines = [bracket_text(report)]
    if report["counterexample_path"]:
        lines.append(f"counterexample: {report['counterexample_path']}")
    return [*lines, f"written: {out / 'bracket.json'}, {out / 'bracket.png'}"]
