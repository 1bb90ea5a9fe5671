"""``robustvt run``'s text on the terminal: the verdict, the design, the bracket, the
findings, the advice and the budget (the full words are in the report)."""

from __future__ import annotations

from robustvt.output.text.advice import advice_lines
from robustvt.output.text.constants import stage_lines
from robustvt.output.text.falsify import bracket_text
from robustvt.output.text.tolerance import ultimate_line


def run_lines(report, name: str, budget: float, out) -> list[str]:
    """The run of study ``name`` (:class:`robustvt.results.RunReport`) in a few lines;
    ``budget``: its seconds; ``out``: its folder."""
    lines = [
        f"study {name}: {report.cm.verdict.statement}",
        f"  {ultimate_line(report.cm.verdict.ultimate)}",
    ]
    if report.design is not None:
        g, v = report.design, report.designed_verdict
        lines.append(
            f"designed gains {', '.join(f'{a:.4g}' for a in g.gains)} 1/s: {v.evidence} "
            f"({v.stage}: {v.statement})"
        )
    lines.append(bracket_text(report.bracket))
    lines += [f"- {finding}" for finding in report.findings]
    lines += advice_lines(report.advice)
    lines.append(f"budget {budget:g} s, {report.worlds} worlds found fed to the design:")
    lines += stage_lines(report.stages)
    return [*lines, f"report: {out / 'report.html'} (and report.md, report.json)"]
