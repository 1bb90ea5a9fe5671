"""The result files' JSON: each result's numbers with its sentences put in place.

A result's ``to_dict()`` (:mod:`robustvt.results`, the stages' records) gives
its numbers, statuses and names; the files ``robustvt`` writes (``cm.json``,
``gains.json``, ``summary.json``, ``falsify.json``, ``bracket.json``,
``report.json``) hold beside them the sentences this text layer writes: a
verdict's and a certificate's ``statement``, a cell's ``agreement`` and
``warnings``, what a band or a delay box rests on (``basis``). Each function
here is one file's (or one part's) JSON, each sentence at the place it has
always had in the file.
"""

from __future__ import annotations

from collections.abc import Mapping

from robustvt.output.text.constants import (
    certificate_statement,
    gains_verdict_statement,
    verdict_statement,
)
from robustvt.output.text.design import paper_scale_statement, scenario_statement, solver_status
from robustvt.output.text.latency import latency_statement
from robustvt.output.text.scope import model_words, sampled_reason, sampled_words
from robustvt.output.text.sweep import (
    agreement,
    allowance_basis,
    cell_warnings,
    prediction_basis,
)

__all__ = [
    "advice_json",
    "allowance_json",
    "bracket_json",
    "cell_json",
    "cm_json",
    "constants_json",
    "falsification_json",
    "gains_json",
    "gains_verdict_json",
    "latency_json",
    "report_json",
    "sweep_json",
    "verdict_json",
]


def insert_after(data: Mapping, after: str, key: str, value) -> dict:
    """A copy of ``data`` with ``key: value`` right after the key ``after`` (at the end
    where ``after`` is missing): a sentence at its place in the file."""
    out: dict = {}
    for k, v in data.items():
        out[k] = v
        if k == after:
            out[key] = value
    if after not in data:
        out[key] = value
    return out


def verdict_json(v) -> dict:
    """A :class:`robustvt.results.Verdict`'s JSON with its ``statement``."""
    return insert_after(v.to_dict(), "proof_run", "statement", verdict_statement(v))


def latency_json(info: Mapping) -> dict:
    """A delay box's JSON (a :class:`robustvt.results.LatencyBox`, or a design's
    ``latency`` dict) with its ``statement`` after ``box``."""
    data = info.to_dict() if hasattr(info, "to_dict") else dict(info)
    return insert_after(data, "box", "statement", latency_statement(info))


def constants_json(found) -> dict:
    """A :class:`robustvt.results.Constants`' JSON with its statements (``report.json``'s
    ``cm``; ``cm.json`` adds the models: :func:`cm_json`)."""
    data = found.to_dict()
    data["certificate"] = data["certificate"] | {
        "statement": certificate_statement(found.certificate)
    }
    if found.latency is not None:
        data["latency"] = latency_json(found.latency)
    if found.sampled is not None:
        data["sampled"]["reason"] = sampled_reason(found.sampled)
    data["verdict"] = verdict_json(found.verdict)
    return data


def cm_json(found) -> dict:
    """``cm.json``: the constants' JSON with each verdict's model in words beside its record."""
    data = constants_json(found)
    if found.verdict.scope is not None:
        data["verdict"]["model"] = model_words(found.verdict.scope)
    if found.sampled is not None:
        data["sampled"] |= {
            "model": model_words(found.sampled.scope),
            "statement": sampled_words(found.sampled),
        }
    return data


def gains_json(designed) -> dict:
    """``gains.json`` (without provenance): a :class:`robustvt.results.Design` with its
    scale or solver status, certificate, delay box and proof in words."""
    details = designed.details
    data = designed.to_dict()
    if designed.objective == "paper":
        data = insert_after(data, "scale_max", "statement", paper_scale_statement(details))
    else:
        data["status"] = solver_status(details)
    if details.latency is not None:
        data["latency"] = latency_json(details.latency)
    data["certificate"] = data["certificate"] | {
        "statement": scenario_statement(designed.certificate)
    }
    if designed.proof is not None:
        data["proof"]["verdict"] = verdict_json(designed.proof["verdict"])
    return data


def allowance_json(allowance: dict) -> dict:
    """An allowed band's record (:meth:`robustvt.validation.montecarlo.Allowance.to_dict`)
    with its ``basis`` after ``source`` (an empty record stays empty)."""
    if not allowance:
        return allowance
    return insert_after(allowance, "source", "basis", allowance_basis(allowance["source"]))


def cell_json(cell) -> dict:
    """One sweep cell's JSON (:class:`robustvt.results.CellSummary`) with its words."""
    data = cell.to_dict()
    data["allowance"] = allowance_json(data["allowance"])
    data["prediction"] = insert_after(
        data["prediction"], "status", "basis", prediction_basis(cell.prediction)
    )
    data = insert_after(data, "prediction", "agreement", agreement(cell))
    return data | {"warnings": cell_warnings(cell)}


def sweep_json(summary) -> dict:
    """``summary.json``: a :class:`robustvt.results.SweepSummary` with each cell's words."""
    data = summary.to_dict()
    data["cells"] = [cell_json(c) for c in summary.cells]
    return data


def falsification_json(result) -> dict:
    """``falsify.json`` (without provenance): a falsification with its band's basis."""
    data = result.to_dict()
    data["allowance"] = allowance_json(data["allowance"])
    return data


def bracket_json(result) -> dict:
    """A bracket's JSON (:class:`robustvt.validation.falsify.Bracket`) with the basis of
    each band it judged by (``bracket.json`` adds its findings and files)."""
    data = result.to_dict()
    for entry in data["trials"]:
        if "falsify" in entry:
            entry["falsify"]["allowance"] = allowance_json(entry["falsify"]["allowance"])
        if "allowance" in entry:
            entry["allowance"] = allowance_json(entry["allowance"])
    found = data.get("counterexample")
    if found is not None and "allowance" in found:
        found["allowance"] = allowance_json(found["allowance"])
    return data


def gains_verdict_json(verdict) -> dict:
    """A :class:`robustvt.results.GainsVerdict`'s JSON with its ``statement``."""
    return verdict.to_dict() | {"statement": gains_verdict_statement(verdict)}


def advice_json(advice) -> dict:
    """An :class:`robustvt.results.Advice`'s JSON, its designed gains' verdict in words."""
    data = advice.to_dict()
    if advice.designed is not None:
        data["designed"] = gains_verdict_json(advice.designed)
    return data


def report_json(report) -> dict:
    """``report.json``: a :class:`robustvt.results.RunReport` with every part's words."""
    data = report.to_dict()
    prov = {"provenance": report.provenance}
    data["cm"] = constants_json(report.cm) | prov
    if report.design is not None:
        data["gains"] = gains_json(report.design) | prov
    data["sweep"] = sweep_json(report.sweep)
    if report.designed_verdict is not None:
        data["designed_verdict"] = gains_verdict_json(report.designed_verdict)
    if report.advice is not None:
        data["advice"] = advice_json(report.advice)
    return data
