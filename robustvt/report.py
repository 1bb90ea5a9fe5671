"""One study end to end (``robustvt run``) and its report.

The robustness constants of the study's gains, the gain design, a
Monte-Carlo sweep of both gain sets over the study's sweep axes, and a report
in plain words (Markdown, HTML with the figures embedded, JSON) of what is
certified, with what confidence, what the sweep observed, and where the two
disagree. Each stage is the same call as its own command (``cm``, ``gains``,
``sweep``) on the same study and seed, so the numbers agree.
"""

from __future__ import annotations

import base64
import json
import re
from pathlib import Path

from .io import atomic_path, provenance, write_json
from .plots import plot_pareto, plot_ratio_distribution, save
from .studies import Study

# cvxpy, Dask, pandas and markdown are imported where they are used: `robustvt cm`
# and `robustvt gains` import this module for its writers and should start fast.

__all__ = ["render_markdown", "run_study", "write_cm", "write_design"]


UNITS = {
    "fx": "px",
    "fy": "px",
    "W": "cm",
    "dy": "cm",
    "D": "cm",
    "tilt_bias": "rad",
    "heading_bias": "rad",
    "velocity": "cm/s",
    "width": "px",
    "dA": "1/s",
    "dB": "",
    "dC": "px/s",
}


def _fmt(x, digits=4):
    if x is None:
        return "n/a"
    if isinstance(x, float):
        return f"{x:.{digits}g}"
    return str(x)


def _gains(alpha):
    return "(" + ", ".join(f"{a:.4g}" for a in alpha) + ") 1/s"


def run_study(study: Study, out, *, progress=None) -> dict:
    """Run the whole gain-sizing study into ``out``; returns the report as a dict.

    Writes ``cm.json``, ``cm.png``, ``gains.json``, ``pareto.csv``, ``pareto.png``, the sweep
    in ``sweep/``, and ``report.md``, ``report.html``, ``report.json``. A
    folder of the same study is brought up to date (its sweep resumed); a
    folder of another study is refused before anything is written.
    """
    from .io import folder_lock

    out = Path(out)
    _check_folder(study, out)  # before the lock: a refused folder is left as it was
    with folder_lock(out):
        _check_folder(study, out)  # and again under it: nobody wrote in between
        return _run_study(study, out, progress)


def _folder_studies(out: Path) -> dict[str, str]:
    """The study texts the files of a run folder say they come from, by file name."""
    texts = {}
    if (out / "study.toml").is_file():
        texts["study.toml"] = (out / "study.toml").read_text()
    stored = out / "sweep" / "study.toml"
    if stored.is_file():
        # run's sweep is the study plus the comment line of its gain axis
        texts["sweep/study.toml"] = stored.read_text().split(_GAIN_AXIS_NOTE)[0]
    for name in ("cm.json", "gains.json", "report.json"):
        try:
            data = json.loads((out / name).read_text())
        except (OSError, ValueError):
            continue
        text = data.get("provenance", {}).get("study_text") if isinstance(data, dict) else None
        if text is not None:
            texts[name] = text
    return texts


def _check_folder(study: Study, out: Path) -> None:
    """Refuse a folder whose files come from another study (exact text), before any write."""
    for name, text in _folder_studies(out).items():
        if text != study.text:
            raise ValueError(
                f"out: {out} holds the results of another study ({name}); choose another --out"
            )


_GAIN_AXIS_NOTE = "\n# robustvt run adds the gain axis: "


def _run_study(study: Study, out: Path, progress) -> dict:
    from .montecarlo import run_sweep
    from .robustness import analyse
    from .synthesis import Infeasible, design, pareto_of

    say = progress or (lambda text: None)
    say("robustness constants")
    cm, values = analyse(study)  # a study the analysis refuses leaves the folder as it was
    cm["provenance"] = provenance(study_text=study.text)  # what the folder check reads
    with atomic_path(out / "study.toml") as tmp:
        tmp.write_text(study.text)
    write_cm(cm, values, out)

    say("gain design")
    try:
        result = design(study)
        gains_report = result.report
        front = pareto_of(study, result)
        if front is not None:
            gains_report["pareto"] = front
        designed = gains_report["gains"]
    except Infeasible as exc:
        gains_report, designed = {"infeasible": str(exc)}, None
    gains_report["provenance"] = provenance(study_text=study.text)
    write_design(study, gains_report, out)

    say("Monte-Carlo sweep")
    own = list(map(float, study.gains.values()))
    gain_sets = [own] + ([designed] if designed is not None else [])
    axes = {"gains": gain_sets} | {k: v for k, v in study.sweep.axes.items() if k != "gains"}
    swept = study.model_copy(update={"sweep": study.sweep.model_copy(update={"axes": axes})})
    swept._text = study.text + (f"{_GAIN_AXIS_NOTE}sweep.axes.gains = {json.dumps(gain_sets)}\n")
    # the same study makes the same sweep: a second run resumes (finishes) it
    sweep = run_sweep(swept, out / "sweep", resume=True)

    report = {
        "study": study.name,
        "description": study.description,
        "seed": study.seed,
        "cm": cm,
        "gains": gains_report,
        "sweep": sweep,
        "own_gains": own,
        "designed_gains": designed,
        "findings": findings(cm, gains_report, sweep, own, designed),
        "provenance": provenance(study_text=study.text, seed_entropy=study.seed),
    }

    text = render_markdown(report, study)
    with atomic_path(out / "report.md") as tmp:
        tmp.write_text(text)
    with atomic_path(out / "report.html") as tmp:
        tmp.write_text(render_html(text, out))
    write_json(out / "report.json", report)
    return report


def write_cm(cm: dict, values, out) -> None:
    """``cm.json`` and ``cm.png`` (the distribution of the sampled ratio)."""
    save(plot_ratio_distribution(values, cm), Path(out) / "cm.png")
    write_json(Path(out) / "cm.json", cm)


def write_design(study: Study, gains_report: dict, out) -> None:
    """``gains.json``, and with a Pareto front ``pareto.csv`` and ``pareto.png``."""
    import pandas as pd

    out = Path(out)
    write_json(out / "gains.json", gains_report)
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
    save(plot_pareto(front, title), out / "pareto.png")


def findings(cm, gains_report, sweep, own, designed) -> list[str]:
    """Where the analysis and the sweep agree and disagree, in plain words."""
    out, conservative, uncovered = [], {}, [0, 0, 0]
    for row in sweep["cells"]:
        values = dict(row["values"])
        who = _fmt_value(values.pop("gains", own), own, designed)
        where = ", ".join(f"{k} = {_fmt(v)}" for k, v in values.items()) or "every cell"
        pred, n, k = row["prediction"], row["trials"], row["successes"]
        if pred["certified"] and k < n:
            out.append(
                f"Disagreement: {who} at {where} are certified, yet {n - k} of {n} trials "
                "missed the prediction: a finding about the analysis or the region, not noise."
            )
        elif not pred["applies"]:
            uncovered[0] += 1
            uncovered[1] += k
            uncovered[2] += n
        elif not pred["certified"] and k == n:
            conservative.setdefault(who, []).append(f"{where} (margin {_fmt(pred['margin'], 3)})")
    if not out and any(r["prediction"]["certified"] for r in sweep["cells"]):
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
    gain = cm["refinement_gain"]
    if gain and gain > 0.05:
        out.append(
            f"Sampling alone underestimates C_M: the worst-case search raised it by "
            f"{100 * gain:.0f}% over the maximum of {cm['samples']} i.i.d. samples."
        )
    return out


def _fmt_value(v, own, designed):
    if isinstance(v, list) and list(map(float, v)) == list(own):
        return "the study's gains"
    if designed is not None and isinstance(v, list) and list(v) == list(designed):
        return "the designed gains"
    if isinstance(v, str):
        return v
    return _fmt(v)


def render_markdown(report: dict, study: Study) -> str:
    """The report as Markdown, in plain words."""
    cm, g, sweep = report["cm"], report["gains"], report["sweep"]
    own, designed = report["own_gains"], report["designed_gains"]
    v = cm["verdict"]
    lines = [
        f"# robustvt report: {report['study']}",
        "",
        report["description"] or "",
        "",
        "## The question",
        "",
        f"Do the gains {_gains(own)} keep the image error of the visual tracking loop "
        "decreasing (Theorem 1 of Tsai and Song) for every perturbation of the study's "
        "uncertainty box and every state of its region, and what gains would?",
        "",
        "Uncertainty (half-widths around the controller's model): "
        + (
            ", ".join(
                f"{name} {'±' + _fmt(b.rel * 100, 3) + '%' if b.rel else ''}"
                f"{' ±' + _fmt(b.abs, 3) + ' ' + UNITS[name] if b.abs else ''}"
                for name, b in study.uncertainty.quantities().items()
            )
            or "none"
        )
        + f" (scale {_fmt(study.uncertainty.scale)}).",
        "",
        "## What is certified",
        "",
        f"- **Verdict for the study's gains:** {v['statement']}.",
        f"- C_M = {_fmt(cm['C_M'])} 1/s: the largest Xe' M Xe / |Xe|^2 the worst-case search "
        f"found; the maximum over {cm['samples']} i.i.d. samples was {_fmt(cm['C_M_sampled'])}. "
        "Both are lower bounds of the true supremum.",
        f"- C_M^sym = {_fmt(cm['C_M_sym'])} 1/s (every direction), C_N = {_fmt(cm['C_N'])} px/s "
        "(the term that does not vanish with the error; zero means asymptotic convergence is "
        "possible).",
        f"- Confidence: {cm['certificate']['statement']}.",
        f"- Extreme-value estimate of the supremum: "
        f"{_fmt(cm['evt_estimate'].get('estimate'))} (an estimate, never a bound).",
        "",
        "![distribution of the ratio](cm.png)",
        "",
        "## Designed gains",
        "",
    ]
    if designed is None:
        lines += [f"No design: {g.get('infeasible')}", ""]
    else:
        check = g["check"]
        lines += [
            f"- Objective {g['objective']}, form {g.get('form', 'n/a')}, condition "
            f"{g.get('condition', 'theorem1')}: gains **{_gains(designed)}** against the study's "
            f"{_gains(own)} and Table I's large set (0.3125, 0.75, 0.25).",
            f"- Guaranteed decay rate eta = {_fmt(g.get('eta'))} 1/s on the design samples "
            f"and the points the worst-case search added ({g.get('adversarial_added', 0)}).",
            f"- Certificate: {g['certificate']['statement']}.",
            f"- Independent check with a fresh seed ({check['seed']}): C_M = "
            f"{_fmt(check['C_M'])}, margin alpha_min / C_M = {_fmt(check['margin'], 3)}: "
            + ("Theorem 1 holds." if check["alpha_min_above_C_M"] else "Theorem 1 FAILS."),
            "",
        ]
        if "pareto" in g:
            lines += ["![Pareto front](pareto.png)", ""]
    lines += [
        "## What the sweep observed",
        "",
        "Each cell ran its trials against the 3-D truth plant with quantized commands. A trial "
        "succeeds when it converges, or, not lost, its steady-state band stays within the "
        "predicted ultimate bound plus the quantization band. Intervals are Clopper-Pearson, "
        "95%.",
        "",
        "| cell | trials | success | 95% interval | certified | agreement |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for row in sweep["cells"]:
        values = ", ".join(
            f"{k} = {_fmt_value(x, own, designed)}" for k, x in row["values"].items()
        )
        lines.append(
            f"| {values} | {row['trials']} | {row['successes']} | "
            f"[{row['ci_low']:.3f}, {row['ci_high']:.3f}] | "
            f"{'yes' if row['prediction']['certified'] else 'no'} | {row['agreement']} |"
        )
    lines += [
        "",
        "![success rate](sweep/success_rate.png)",
        "",
        "![band and bound](sweep/band_vs_bound.png)",
        "",
        "![error envelopes](sweep/envelopes.png)",
        "",
        "## Where the analysis and the sweep agree and disagree",
        "",
        *([f"- {f}" for f in report["findings"]] or ["- They agree on every cell."]),
        "",
        "## Provenance",
        "",
        f"Study {report['study']}, seed {report['seed']}, robustvt "
        f"{report['provenance']['versions']['robustvt']}, numpy "
        f"{report['provenance']['versions']['numpy']}. The study text is in report.json.",
        "",
    ]
    return "\n".join(lines)


def render_html(text: str, folder: Path) -> str:
    """The Markdown as one HTML page, the PNG figures embedded."""
    import markdown

    body = markdown.markdown(text, extensions=["tables"])

    def embed(match):
        path = folder / match.group(1)
        data = base64.b64encode(path.read_bytes()).decode() if path.exists() else ""
        return f'src="data:image/png;base64,{data}"'

    body = re.sub(r'src="([^"]+\.png)"', embed, body)
    style = (
        "body{font-family:sans-serif;max-width:60em;margin:2em auto;line-height:1.45}"
        "table{border-collapse:collapse}td,th{border:1px solid #bbb;padding:.2em .5em}"
        "img{max-width:100%}"
    )
    return (
        f"<!doctype html><html><head><meta charset='utf-8'><title>robustvt report</title>"
        f"<style>{style}</style></head><body>{body}</body></html>\n"
    )
