"""The stages of a study, end to end: the one pipeline that ``robustvt run`` and the CLI share.

The robustness constants of the study's gains, the gain design, what to do
next, the worst case simulated, a Monte-Carlo sweep of both gain sets over
the study's sweep axes and the bracket; then the report. Each stage is the
same call as its own command (``cm``, ``gains``, ``sweep``) on the same study
and seed, so the numbers agree.
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

from robustvt.errors import InputError
from robustvt.files import atomic_path, provenance, write_json
from robustvt.model.quantities import truth_columns
from robustvt.output.figures import write_counterexample_figure, write_sweep_figures
from robustvt.output.plots import (
    plot_bracket,
    plot_worst_case,
    save,
)
from robustvt.output.report import (
    findings,
    render_html,
    render_markdown,
    write_advice,
    write_cm,
    write_design,
)
from robustvt.results import RunReport, SweepSummary
from robustvt.study.schema import Study
from robustvt.validation import falsify
from robustvt.validation.falsify import Bracket, Falsification

#: Simulations of each falsification of the bracket in ``robustvt run`` (kept modest:
#: ``robustvt falsify --bracket`` searches harder).
RUN_BRACKET_BUDGET = 200


def run_study(
    study: Study,
    out,
    *,
    progress=None,
    sweep_progress=None,
    prove=None,
    bracket_budget=RUN_BRACKET_BUDGET,
    allow_code_change=False,
) -> RunReport:
    """Run the whole gain-sizing study into ``out``; returns the report as a dict.

    ``progress`` (callable) is told each stage; ``sweep_progress`` (tqdm-like)
    counts the sweep's trials.

    Writes ``cm.json``, ``cm.png``, ``gains.json``, ``pareto.csv``, ``pareto.png``, the sweep
    in ``sweep/``, the bracket (``bracket/bracket.json``, ``bracket.png`` and
    the counterexample at its least severe broken scale), and ``report.md``,
    ``report.html``, ``report.json``. A folder of the same study is brought
    up to date (its sweep resumed); a folder of another study is refused
    before anything is written.

    Parameters
    ----------
    study : Study
    out : path
    progress : callable, optional
        Called with the name of each stage.
    prove : callable, optional
        ``prove(study) -> {'theorem1': status, 'decay': status}`` for the
        bracket's proved column; without it that column is "not computed".
    bracket_budget : int
        Simulations of each falsification of the bracket. Default 200.
    allow_code_change : bool
        Rerun the chunks of the folder's sweep that another version or edit of robustvt
        made, instead of refusing the folder; default False.
    """
    from robustvt.files import folder_lock

    out = Path(out)
    _check_folder(study, out)  # before the lock: a refused folder is left as it was
    with folder_lock(out):
        _check_folder(study, out)  # and again under it: nobody wrote in between
        options = {"prove": prove, "bracket_budget": bracket_budget}
        return _run_study(study, out, progress, sweep_progress, allow_code_change, **options)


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
            raise InputError(
                f"out: {out} holds the results of another study ({name}); choose another --out"
            )


_GAIN_AXIS_NOTE = "\n# robustvt run adds the gain axis: "


def _run_study(
    study: Study, out: Path, progress, sweep_progress, allow_code_change, *, prove, bracket_budget
) -> RunReport:
    from robustvt.analysis.constants import analyse
    from robustvt.design.synthesis import Infeasible, design, pareto_of

    say = progress or (lambda text: None)
    say("robustness constants")
    # a study the analysis refuses leaves the folder as it was
    cm, values = analyse(study, prove=study.analysis.prove_boxes > 0)
    cm_data = cm.to_dict() | {"provenance": provenance(study_text=study.text)}  # folder check
    with atomic_path(out / "study.toml") as tmp:
        tmp.write_text(study.text)
    write_cm(cm, values, cm_data, out)

    say("gain design")
    try:
        result = design(study)
        front = pareto_of(study, result)
        made = result.design if front is None else replace(result.design, pareto=front)
        gains_report, designed = made.to_dict(), list(made.gains)
    except Infeasible as exc:
        made, gains_report, designed = None, {"infeasible": str(exc)}, None
    gains_report["provenance"] = provenance(study_text=study.text)
    write_design(study, gains_report, out)

    say("what to do next")
    from robustvt.design.advice import advise

    advice = advise(
        study,
        cm,
        designed=made,
        infeasible=gains_report.get("infeasible"),
    )
    write_advice(study, advice, out)

    say("the worst case, simulated")
    gain_sets = {"the study's gains": own_gains(study)}
    if designed is not None:
        gain_sets["the designed gains"] = designed
    runs = simulate_worst_case(study, cm.worst_case, gain_sets)
    save(plot_worst_case(runs, f"{study.name}: the worst case found"), out / "worst_case.png")
    from robustvt.validation.experiments import run_summary

    worst_runs = {label: run_summary(r) for label, r in runs.items()}

    say("Monte-Carlo sweep")
    own = own_gains(study)
    gain_sets = [own] + ([designed] if designed is not None else [])
    axes = {"gains": gain_sets} | {k: v for k, v in study.sweep.axes.items() if k != "gains"}
    swept = study.model_copy(update={"sweep": study.sweep.model_copy(update={"axes": axes})})
    swept._text = study.text + (f"{_GAIN_AXIS_NOTE}sweep.axes.gains = {json.dumps(gain_sets)}\n")
    # the same study makes the same sweep: a second run resumes (finishes) it
    sweep = run_sweep_stage(
        swept,
        out / "sweep",
        resume=True,
        allow_code_change=allow_code_change,
        progress=sweep_progress,
    )

    say("bracket")
    if prove is None and study.analysis.prove_boxes > 0:
        from robustvt.analysis.constants import prover

        prove = prover(evaluations=max(500, study.analysis.prove_boxes // 10))
    bracket = run_bracket(study, sweep, own, out / "bracket", bracket_budget, prove)

    report = RunReport(
        study=study.name,
        description=study.description,
        seed=study.seed,
        cm=cm,
        cm_data=cm_data,
        design=made,
        infeasible=gains_report.get("infeasible"),
        gains_data=gains_report,
        sweep=sweep,
        own_gains=own,
        designed_gains=designed,
        bracket=bracket,
        findings=(*findings(cm, gains_report, sweep, own, designed), *bracket["findings"]),
        advice=advice,
        worst_case_runs=worst_runs,
        provenance=provenance(study_text=study.text, seed_entropy=study.seed),
    )

    text = render_markdown(report, study)
    with atomic_path(out / "report.md") as tmp:
        tmp.write_text(text)
    with atomic_path(out / "report.html") as tmp:
        tmp.write_text(render_html(text, out))
    write_json(out / "report.json", report.to_dict())
    return report


def run_bracket(study: Study, sweep: SweepSummary, own, out, budget, prove=None) -> dict:
    """The bracket of ``robustvt run``: on the sweep's scales of its axis, whose analyses
    the sweep made already (the study's gains, law (17)); else on [0.5, 1, 2, 4]."""
    from robustvt.validation.falsify import bracket

    axis = "gain_scale" if study.target.motion == "circle" else "uncertainty_scale"
    grid = [v for v in study.sweep.axes.get(axis, []) if v > 0] or [0.5, 1.0, 2.0, 4.0]
    predictions = {}
    for row in sweep.cells:
        if axis not in row.values or list(row.values.get("gains", own)) != list(own):
            continue
        if row.prediction.applies:
            predictions[float(row.values[axis])] = row.prediction
    result = bracket(
        study, axis=axis, grid=grid, budget=budget, prove=prove, predictions=predictions
    )
    return write_bracket(study, result, out)


def own_gains(study: Study) -> list[float]:
    return list(map(float, study.gains.values()))


def simulate_worst_case(study: Study, worst: dict, gain_sets: dict) -> dict:
    """The worst case found (its true parameters and 3-D world) simulated with each gain set.

    Parameters
    ----------
    study : Study
    worst : dict
        ``worst_case`` of a :func:`robustvt.analysis.constants.analyse` report:
        ``parameters`` (true values) and ``simulation`` (``pose0``,
        ``target_start``, placing the world so that the image is its state).
    gain_sets : dict
        Label -> gains (1/s).

    Returns
    -------
    dict
        Label -> SimulationResult of one trial against the truth plant, with
        the study's quantizer and law (17), width model, rounding, noise,
        robot (latency, its largest; dropout, hold, deadband) and duration. A
        moving target moves on a circle with the middle of the study's speed
        and turn-rate ranges, from the worst case's heading.
    """
    import numpy as np

    from robustvt.model.plant import Circle, Static
    from robustvt.model.simulation import TrueParameters, simulate

    p = worst["parameters"]
    truth = TrueParameters(**{k: p[k] for k in truth_columns() if k in p})
    pose0 = np.asarray(worst["simulation"]["pose0"])
    target = study.target
    motion = Static()
    if target.motion == "circle":
        motion = Circle(
            float(np.mean(target.speed_range)),
            float(np.mean(target.turn_rate_range)),
            float(pose0[2] + target.heading),
        )
    from robustvt.validation.montecarlo import world_seeds

    nominal, sim, robot = study.nominal.to_nominal(), study.simulation, study.robot
    return {
        label: simulate(
            truth,
            alpha=list(map(float, alpha)),
            n_steps=round(sim.duration / nominal.T),
            target_start=worst["simulation"]["target_start"],
            motion=motion,
            pose0=pose0,
            nominal=nominal,
            quantizer=study.quantizer.to_quantizer(),
            width=sim.width,
            rounding=sim.rounding,
            noise=sim.noise,
            seeds=world_seeds(study, 1),
            sigma_min=sim.sigma_min,
            tol=sim.tol,
            band_fraction=sim.band_fraction,
            Xbar=study.xbar,
            latency=robot.latency_max,
            dropout=robot.dropout,
            hold=robot.hold,
            deadband=robot.deadband,
        )
        for label, alpha in gain_sets.items()
    }


def run_sweep_stage(study: Study, out, **options) -> SweepSummary:
    """The Monte-Carlo sweep of :func:`robustvt.validation.montecarlo.run_sweep` into
    ``out``, and its figures; ``options`` as for ``run_sweep``."""
    from robustvt.validation.montecarlo import run_sweep

    summary = run_sweep(study, out, **options)
    write_sweep_figures(study, summary, out)
    return summary


def write_counterexample(study: Study, result: Falsification, out) -> Falsification:
    """A falsification's world as a study file that replays it, and its trajectory figure."""
    written = falsify.write_counterexample(study, result, out)
    write_counterexample_figure(study, result, out)
    return written


def write_bracket(study: Study, result: Bracket, out) -> dict:
    """``bracket.json``, ``bracket.png`` and the counterexample at the least severe broken
    scale, in ``out``; returns ``bracket.json``'s content."""
    out = Path(out)
    found = falsify.bracket_counterexample(study, result)
    report = result.to_dict() | {
        "counterexample_path": None
        if found is None
        else write_counterexample(*found, out).counterexample,
        "provenance": provenance(study_text=study.text),
    }
    save(plot_bracket(report, f"{study.name}: bracket along {result.axis}"), out / "bracket.png")
    write_json(out / "bracket.json", report)
    return report
