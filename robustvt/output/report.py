"""The files of the report of ``robustvt run`` (HTML with the figures embedded) and the
result files of ``cm``, ``gains`` and ``sweep``.

The report's words are written by :mod:`robustvt.output.text.run`, the result
files' sentences by :mod:`robustvt.output.text.records`; this module puts them
and the figures into files.
"""

from __future__ import annotations

import base64
import json
import re
from pathlib import Path

from robustvt.files import atomic_path, write_json
from robustvt.output.plots import (
    plot_pareto,
    plot_ratio_distribution,
    plot_sensitivity,
    save,
)
from robustvt.output.text.records import sweep_json
from robustvt.results import Advice, Constants, SweepSummary
from robustvt.study.schema import Study

# cvxpy, Dask, pandas and markdown are imported where they are used: `robustvt cm`
# and `robustvt gains` import this module for its writers and should start fast.

__all__ = [
    "render_html",
    "write_advice",
    "write_cm",
    "write_design",
    "write_summary",
]


def write_cm(found: Constants, values, data: dict, out) -> None:
    """``cm.json`` (``data``: the constants' dict with provenance) and ``cm.png``.

    ``cm.png`` is the distribution of the sampled ratio ``values`` with the constants marked.
    """
    save(plot_ratio_distribution(values, found), Path(out) / "cm.png")
    write_json(Path(out) / "cm.json", data)


def write_design(study: Study, gains_report: dict, out, *, node: str | None = None) -> None:
    """``gains.json``, ``gains.yaml`` (ROS 2 parameters of node ``node``, default
    :data:`robustvt.output.interop.ROS_NODE`), and with a Pareto front ``pareto.csv``
    and ``pareto.png``."""
    import pandas as pd

    from robustvt.output.interop import ROS_NODE, proof_status, write_ros2_parameters

    out = Path(out)
    write_json(out / "gains.json", gains_report)
    if "gains" in gains_report:  # a design, not {'infeasible': why}
        quantizer = study.quantizer.to_quantizer()
        write_ros2_parameters(
            out / "gains.yaml",
            gains_report["gains"],
            quantizer,
            node=node or ROS_NODE,
            study=study,
            proof=proof_status(gains_report),
        )
    front = gains_report.get("pareto")
    if front is None:
        return
    rows = [
        {
            "eta": r["eta"],
            **{f"alpha{i + 1}": a for i, a in enumerate(r["gains"])},
            **{k: r[k] for k in ("sum", "max", "C_N", "ultimate_bound")},
        }
        for r in front["front"]
    ]
    with atomic_path(out / "pareto.csv") as tmp:
        pd.DataFrame(rows).to_csv(tmp, index=False)
    title = f"{study.name}: {gains_report['form']}, {gains_report['condition']}"
    save(plot_pareto(front, title, designed=gains_report), out / "pareto.png")


def write_summary(summary: SweepSummary, out) -> dict:
    """A sweep's ``summary.json`` and ``summary.csv`` (a row per cell) in ``out``; returns
    ``summary.json``'s content."""
    data = sweep_json(summary)
    write_json(Path(out) / "summary.json", data)
    _write_csv(data, Path(out) / "summary.csv")
    return data


def _write_csv(summary: dict, path: Path) -> None:
    """``summary.csv``: each cell's numbers and words, its axes, prediction, allowance and
    failures flattened into columns (the allowance's basis left out)."""
    import pandas as pd

    flat = []
    for row in summary["cells"]:
        skip = ("values", "prediction", "failure_kinds", "warnings", "allowance")
        r = {k: v for k, v in row.items() if k not in skip}
        r |= {
            f"axis_{k}": json.dumps(v) if isinstance(v, list) else v
            for k, v in row["values"].items()
        }
        r |= {f"predicted_{k}": v for k, v in row["prediction"].items()}
        r |= {f"allowance_{k}": v for k, v in row["allowance"].items() if k != "basis"}
        r |= {f"failed_{k}": v for k, v in row.get("failure_kinds", {}).items()}
        r["warnings"] = "; ".join(row.get("warnings", []))
        flat.append(r)
    with atomic_path(path) as tmp:
        pd.DataFrame(flat).to_csv(tmp, index=False)


def write_advice(study: Study, advice: Advice | None, out) -> None:
    """``sensitivity.png``: C_M with each uncertain quantity removed (when advice was needed)."""
    if advice is None or advice.sensitivity is None or not advice.sensitivity.get("rows"):
        return
    gains = ", ".join(f"{a:.4g}" for a in advice.sensitivity["gains"])
    title = f"{study.name}: which uncertain quantity drives C_M (gains {gains} 1/s)"
    save(plot_sensitivity(advice.sensitivity, title), Path(out) / "sensitivity.png")


def render_html(text: str, folder: Path) -> str:
    """The Markdown as one HTML page, the PNG figures embedded."""
    import markdown

    body = markdown.markdown(text, extensions=["tables"])

    def embed(match):
        path = folder / match.group(1)
        data = base64.b64encode(path.read_bytes()).decode() if path.exists() else ""
        return f'src="data:image/png;base64,{data}"'

    body = re.sub(r'src="([^"]+\.png)"', embed, body)
    # a figure wider than the column scrolls inside it at full size, never shrunk to
    # illegible text; a wide table scrolls too
    body = re.sub(r"<p>(<img [^>]+>)</p>", r'<div class="figure">\1</div>', body)
    body = body.replace("<table>", '<div class="wide"><table>').replace(
        "</table>", "</table></div>"
    )
    style = (
        "body{font-family:sans-serif;max-width:72em;margin:2em auto;padding:0 1em;"
        "line-height:1.45}"
        "table{border-collapse:collapse}td,th{border:1px solid #bbb;padding:.2em .5em}"
        ".figure,.wide{overflow-x:auto;margin:1em 0}.figure img{max-width:none}"
    )
    return (
        f"<!doctype html><html><head><meta charset='utf-8'><title>robustvt report</title>"
        f"<style>{style}</style></head><body>{body}</body></html>\n"
    )
