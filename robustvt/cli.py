"""The ``robustvt`` command line.

Every error a user can cause ends in one line on stderr naming the field and
the problem, and exit code 2; no traceback.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import sys
from pathlib import Path
from typing import Annotated

import typer

from robustvt import __version__
from robustvt.errors import InputError, OptionError
from robustvt.options import CONDITIONS, FORMS, OBJECTIVES

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
    help="Design and robustness analysis of visual tracking controllers (Tsai and Song).",
)

DEFAULT_OUT = Path("robustvt-results")


@contextlib.contextmanager
def _options(*names):
    """Name the command's options in the library's errors: ``scheduler:`` reads ``--scheduler:``.

    The library names its arguments; only the command line knows they are options.
    """
    try:
        yield
    except InputError as exc:
        field = str(exc).split(":", 1)[0]
        if field not in names:
            raise
        raise OptionError(f"--{exc}") from None


#: What Ctrl-C leaves and how to go on, set by the running command.
_INTERRUPT = {"hint": "results already written are whole"}


def _locked(out):
    """The lock of an output folder for the life of the command (or nothing without one)."""
    import contextlib

    from robustvt.files import folder_lock

    return contextlib.nullcontext() if out is None else folder_lock(out)


def _load(source, **overrides):
    """The study, and on stderr a warning with its unit for each implausible value
    (a sampling period or a latency beyond a second)."""
    from robustvt.study.schema import load_study

    study = load_study(source, **overrides)
    for text in study.plausibility():
        print(f"robustvt: warning: {text}", file=sys.stderr)
    return study


def _parse_params(items: list[str]) -> tuple[dict, dict]:
    """Split NAME=VALUE overrides between Nominal and Quantizer fields."""
    from robustvt.model.parameters import Nominal, Quantizer

    nominal, quantizer = {}, {}
    names = {f.name: nominal for f in dataclasses.fields(Nominal)}
    names |= {f.name: quantizer for f in dataclasses.fields(Quantizer) if f.name != "law"}
    for item in items:
        name, sep, text = item.partition("=")
        if not sep or name not in names:
            known = ", ".join(sorted(names))
            raise OptionError(f"--param: expected NAME=VALUE, NAME one of {known}; got {item!r}")
        if name == "mode":
            value = text
        else:
            try:
                parts = [float(p) for p in text.split(",")]
            except ValueError:
                raise OptionError(f"{name}: not a number: {text!r}") from None
            pairs = name in ("image", "tilt_range")
            if len(parts) != (2 if pairs else 1):
                raise OptionError(
                    f"{name}: expected {'LO,HI' if pairs else 'one number'}, got {text!r}"
                )
            value = tuple(parts) if pairs else parts[0]
        names[name][name] = value
    return nominal, quantizer


@app.command()
def reproduce(
    experiment: Annotated[str, typer.Argument(help="exp1, exp2 or all.")] = "all",
    out: Annotated[Path, typer.Option(help="Folder for figures and summary.json.")] = (
        DEFAULT_OUT / "reproduce"
    ),
    param: Annotated[
        list[str] | None,
        typer.Option(
            help="Override a Table I value or quantizer setting, NAME=VALUE "
            "(fx, fy, W, dy, D, T, image, wheel_step, tilt_step, mode, wheel_max, "
            "tilt_range). Repeatable."
        ),
    ] = None,
):
    """Reproduce the paper's experiments (Figs. 6-9) against the truth plant."""
    from robustvt.model.parameters import Quantizer
    from robustvt.validation.experiments import EXPERIMENTS

    chosen = ["exp1", "exp2"] if experiment == "all" else [experiment]
    if any(name not in EXPERIMENTS for name in chosen):
        raise OptionError(f"experiment: unknown {experiment!r} (expected exp1, exp2 or all)")
    nominal_changes, quantizer_changes = _parse_params(param or [])
    settings = {}
    for name in chosen:
        base = EXPERIMENTS[name]
        settings[name] = dataclasses.replace(
            base,
            nominal=base.nominal.replace(**nominal_changes),
            quantizer=Quantizer(**{**dataclasses.asdict(base.quantizer), **quantizer_changes}),
        )
    _INTERRUPT["hint"] = "the figures written are whole; run the command again for the rest"
    with _locked(out):
        _reproduce(settings, out)


def _reproduce(settings, out):
    from robustvt.files import provenance, write_json
    from robustvt.output.plots import plot_errors_and_commands, plot_tracking, save
    from robustvt.validation.experiments import exp1, exp2, run_summary

    summary, figures = {}, []
    if "exp1" in settings:
        runs = exp1(settings["exp1"])
        window = settings["exp1"].band_window
        summary["exp1"] = {k: run_summary(r, window) for k, r in runs.items()}
        for key, fig_no in (("without_law", 6), ("with_law", 7)):
            title = f"Exp 1 {key.replace('_', ' ')} (17), small gains (paper Fig. {fig_no})"
            fig = plot_errors_and_commands(runs[key], title, theory=runs["theory"])
            figures.append(save(fig, out / f"exp1_{key}.png"))
    if "exp2" in settings:
        runs = exp2(settings["exp2"])
        summary["exp2"] = {}
        for key, fig_no in (("small_gains", 8), ("large_gains", 9)):
            window = settings["exp2"].band_window
            entry = run_summary(runs[key], window)
            entry["unquantized"] = run_summary(runs[f"{key}_unquantized"], window)
            summary["exp2"][key] = entry
            title = f"Exp 2 {key.replace('_', ' ')}, law (17) (paper Fig. {fig_no})"
            fig = plot_tracking(runs[key], title, unquantized=runs[f"{key}_unquantized"])
            figures.append(save(fig, out / f"exp2_{key}.png"))
    summary["provenance"] = provenance(
        settings={
            k: {
                "duration": s.duration,
                "target_start": s.target_start,
                "width": s.width,
                "velocity_rel": s.velocity_rel,
                "nominal": s.nominal.asdict(),
                "quantizer": dataclasses.asdict(s.quantizer),
            }
            for k, s in settings.items()
        }
    )
    path = write_json(out / "summary.json", summary)
    for name, runs_ in summary.items():
        if name == "provenance":
            continue
        for key, entry in runs_.items():
            final = ", ".join(f"{x:.2f}" if x is not None else "nan" for x in entry["final_error"])
            band = ", ".join(f"{x:.2f}" if x is not None else "nan" for x in entry["band"])
            start, end = entry["band_window_s"]
            typer.echo(
                f"{name} {key:12s} final error ({final}) px, "
                f"band ({band}) px over [{start:.2f}, {end:.2f}] s, "
                f"converged {entry['converged']}, lost {entry['lost']}"
            )
    typer.echo(f"figures: {', '.join(str(f) for f in figures)}")
    typer.echo(f"summary: {path}")


def _gains(text: str | None):
    """--gains: a named set or three comma-separated numbers."""
    if text is None:
        return None
    if text in ("paper_small", "paper_large"):
        return text
    try:
        values = [float(x) for x in text.split(",")]
    except ValueError:
        raise OptionError(f"--gains: expected A1,A2,A3 or a named set, got {text!r}") from None
    from robustvt import checks

    with _options("gains"):  # the library's check, named as the option
        return checks.gains(values, "gains").tolist()


class LineProgress:
    """Progress for logs (piped, nohup, CI): one line on stderr at most every ``every`` seconds.

    The part of tqdm's interface the commands use: ``total``, ``update``,
    ``set_description_str``, ``set_postfix_str``, and a context manager.
    """

    def __init__(self, label: str, every: float = 5.0, stream=None):
        import time

        self._clock = time.monotonic
        self.label, self.every, self.stream = label, every, stream or sys.stderr
        self.total, self.n, self.stage, self.note = 0, 0, "", ""
        self.start = self._last = self._clock()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        if exc[0] is None and self._clock() - self.start >= self.every:
            self._say(final=True)

    def update(self, n=1):
        self.n += n
        self._tick()

    def set_description_str(self, text):
        self.stage = text
        self._say()  # a new stage is worth a line

    def set_postfix_str(self, text):
        self.note = text
        self._tick()

    def _tick(self):
        if self._clock() - self._last >= self.every:
            self._say()

    def _say(self, final=False):
        self._last = self._clock()
        parts = [f"robustvt {self.label}:"]
        if self.stage:
            parts.append(self.stage)
        if self.total:
            parts.append(f"{self.n}/{self.total} ({100 * self.n / self.total:.0f}%)")
        if self.note:
            parts.append(self.note)
        parts.append(f"{self._last - self.start:.0f} s" + (", done" if final else ""))
        print(" ".join(parts), file=self.stream, flush=True)


def _progress(label: str):
    """A tqdm bar on a terminal; elsewhere a line every few seconds (LineProgress)."""
    if not sys.stderr.isatty():
        return LineProgress(label)
    from tqdm import tqdm

    return tqdm(total=0, desc=label, unit="", file=sys.stderr, leave=False)


def _write_advice(spec, advice, out):
    from robustvt.output.report import write_advice

    write_advice(spec, advice, out)


def _echo_advice(advice):
    if advice is None:
        return
    typer.echo(
        "what to do next (each change tried and measured, the most helpful first; each says "
        "whether it is proved, refuted or found: 'found' is at the C_M found, a lower bound, "
        "not a proof):"
    )
    for i, text in enumerate(advice.next, 1):
        typer.echo(f"  {i}. {text}")
    from robustvt.output.text.advice import budget_line

    line = budget_line(advice.get("budget"))
    if line:
        typer.echo(f"  {line}")


def _observed_band(spec, found) -> tuple[float | None, int]:
    """The sampled loop's band as the simulator shows it: the worst case's world and the
    study's own start, with the study's quantizer and law (17); max |Xe| over the last
    ``simulation.band_fraction`` of each run, px (an observation, not a bound)."""
    import numpy as np

    from robustvt.pipeline import simulate_worst_case

    worlds = [found.worst_case.to_dict()]
    if found.worst_case_C_N is not None:
        worlds.append(found.worst_case_C_N.to_dict())
    bands = []
    for world in worlds:
        for result in simulate_worst_case(spec, world, {"gains": found.gains}).values():
            e = result.error[0]
            tail = e[int(len(e) * (1 - spec.simulation.band_fraction)) :]
            norms = np.linalg.norm(tail, axis=1)
            if np.all(np.isfinite(norms)):
                bands.append(float(norms.max()))
    return (max(bands) if bands else None), len(worlds)


def _check_budget(budget):
    if budget is not None and not budget > 0:
        raise OptionError(f"--budget: must be > 0 s, got {budget}")


def _echo_stages(records):
    for record in records:
        typer.echo(f"  stage {record.statement}")


def _proof_progress(bar):
    """Show the proof's bracket on the progress bar as it shrinks."""

    def show(kind, lower, upper, boxes, left):
        bar.set_postfix_str(f"{kind} [{lower:.4g}, {upper:.4g}] boxes {boxes} left {left}")

    return show


@app.command()
def cm(
    study: Annotated[Path, typer.Argument(help="Study file (TOML) or a shipped study's name.")],
    gains: Annotated[str | None, typer.Option(help="A1,A2,A3 or a named set.")] = None,
    samples: Annotated[int | None, typer.Option(help="I.i.d. samples (default: study).")] = None,
    seed: Annotated[int | None, typer.Option(help="Seed (default: study).")] = None,
    eps: Annotated[float | None, typer.Option(help="Certificate eps.")] = None,
    beta: Annotated[float | None, typer.Option(help="Certificate beta.")] = None,
    prove: Annotated[
        bool, typer.Option("--prove", help="Also prove sound upper bounds (branch and bound).")
    ] = False,
    time_limit: Annotated[
        float | None,
        typer.Option(
            help="Seconds for the whole proof: the latency's delay box (at most half) and the "
            "four suprema (default: no limit)."
        ),
    ] = None,
    boxes: Annotated[
        int | None,
        typer.Option(
            help="Boxes bounded at most per supremum (default: analysis.prove_boxes, "
            "or none with --time-limit)."
        ),
    ] = None,
    gap: Annotated[
        float | None, typer.Option(help="Target relative gap (default: analysis.prove_gap).")
    ] = None,
    json_: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
    out: Annotated[Path | None, typer.Option(help="Write cm.json and cm.png here.")] = None,
    advice: Annotated[
        bool,
        typer.Option(
            "--advice/--no-advice",
            help="When the gains fail Theorem 1's test, measure what to do next.",
        ),
    ] = True,
    budget: Annotated[
        float,
        typer.Option(
            help="Wall-clock seconds shared by the verdict (and its proof, without "
            "--time-limit or --boxes) and the advice."
        ),
    ] = 300.0,
):
    """Robustness constants C_M, C_M^sym and C_N of a study, with certificate and worst case.

    With --prove, each supremum is also bounded from above, soundly, and the
    verdicts read proved, refuted or undecided.
    """
    import json

    from robustvt import checks, pipeline
    from robustvt.files import check_finite, provenance
    from robustvt.output.report import write_cm
    from robustvt.output.text.scope import cm_json, model_words, observed_words, sampled_words
    from robustvt.output.text.tolerance import ultimate_line

    _check_budget(budget)
    with _options("time-limit", "boxes", "gap"):  # the library's checks, named as options
        if time_limit is not None:
            checks.time_limit(time_limit, "time-limit")
        if boxes is not None:
            checks.count(boxes, "boxes", high=checks.MAX_BOXES)
        if gap is not None:
            checks.gap(gap)
    asked = {"samples": samples, "eps": eps, "beta": beta}
    asked = {k: v for k, v in asked.items() if v is not None}
    # the options pass the study's checks too (ranges, memory), so --samples is named
    spec = _load(study, **({"analysis": asked} if asked else {}))
    _INTERRUPT["hint"] = "nothing partial is written; run the command again"
    alpha = _gains(gains)  # bad gains: one line, before any progress
    with _locked(out), _progress("cm") as bar:
        shared = pipeline.Budget(budget, ["verdict", "advice"], say=bar.set_description_str)
        with shared.stage("verdict") as st:
            found, values = pipeline.verdict_stage(
                spec,
                st,
                alpha=alpha,
                samples=samples,
                seed=seed,
                eps=eps,
                beta=beta,
                progress=bar,
                prove=prove,
                time_limit=time_limit,
                gap=gap,
                evaluations=boxes,
                proof_progress=_proof_progress(bar) if prove else None,
                sampled=prove,
            )
        data = cm_json(found) | {"provenance": provenance(study_text=spec.text)}
        observed = _observed_band(spec, found) if found.sampled is not None else None
        if observed is not None:
            data["sampled"]["observed_band"] = observed[0]
        # gains that fail, or a bound outside the region (C_N's drivers): what to do next
        needed = not found.verdict.holds or found.verdict.ultimate["inside"] is False
        advised = None
        if advice and needed and gains is None:
            with shared.stage("advice") as st:
                if st.allotted < pipeline.ADVICE_SECONDS:
                    st.note("not measured: the budget is spent (a longer --budget)", cut=True)
                else:
                    advised = pipeline.advice_stage(spec, found, progress=bar.set_description_str)
            if advised is not None:
                data["advice"] = advised.to_dict()
        check_finite(data)  # an overflow fails here, by name, before any output
        if out is not None:
            write_cm(found, values, data, out)
            _write_advice(spec, advised, out)
    if json_:
        typer.echo(json.dumps(data))
        return
    typer.echo(f"study {found.study}, gains {list(found.gains)}, {found.samples} samples")
    typer.echo("  constant   found (lower bound)   proved upper bound")

    def row(label, key, sampled=None):
        upper = getattr(found, f"{key}_upper")
        upper = "not proved (--prove)" if upper is None else f"{upper:.6g}"
        extra = "" if sampled is None else f"  (sampled {getattr(found, sampled):.6g})"
        typer.echo(f"  {label:<9}  {getattr(found, key):<20.6g}  {upper}{extra}")

    row("C_M", "C_M", "C_M_sampled")
    row("C_M^sym", "C_M_sym", "C_M_sym_sampled")
    row("C_N", "C_N", "C_N_sampled")
    row("excess", "excess")
    if prove and found.proof is None:  # a latency's delay box that is not proved
        typer.echo("  proof: none (the latency's delay box is not proved; see latency below)")
    elif prove:
        p = found.proof
        limit = "no time limit" if p["time_limit"] is None else f"limit {p['time_limit']:g} s"
        gap_text = "none yet" if found.gap is None else f"{found.gap:.3g}"
        typer.echo(
            f"  proof: {p['boxes']} boxes in {p['seconds']:.1f} s ({limit}), C_M gap {gap_text}, "
            f"target gap {p['target_gap']:g} {'reached' if p['reached'] else 'not reached'}"
        )
    evt = found.bounds["C_M_evt"].value
    typer.echo(f"  extreme-value estimate {'none' if evt is None else f'{evt:.6g}'} (not a bound)")
    typer.echo(f"  certificate: {found.certificate['statement']}")
    typer.echo(f"  verdict: {found.verdict.statement}")
    typer.echo(f"    ({model_words(found.verdict.scope)})")
    typer.echo(f"  {ultimate_line(found.verdict.ultimate)}")
    if found.latency is not None:
        from robustvt.output.text.latency import box_line

        typer.echo(f"  latency: {found.latency['statement']}")
        typer.echo(f"  delay box: {box_line(found.latency)}")
    if found.sampled is not None:
        typer.echo(f"  {sampled_words(found.sampled)}")
        typer.echo(f"    ({model_words(found.sampled.scope)})")
        typer.echo(f"  {observed_words(*observed)}")
    _echo_advice(advised)
    typer.echo(f"budget {budget:g} s:")
    _echo_stages(shared.records)
    if out is not None:
        typer.echo(f"written: {out / 'cm.json'}, {out / 'cm.png'}")


@app.command()
def gains(
    study: Annotated[Path, typer.Argument(help="Study file (TOML) or a shipped study's name.")],
    objective: Annotated[str | None, typer.Option(help=f"{', '.join(OBJECTIVES)}.")] = None,
    form: Annotated[
        str | None, typer.Option(help=f"{' or '.join(FORMS)} (exact or all directions).")
    ] = None,
    condition: Annotated[str | None, typer.Option(help=f"{' or '.join(CONDITIONS)}.")] = None,
    eta: Annotated[float | None, typer.Option(help="Required decay rate (min-gain), 1/s.")] = None,
    pareto_front: Annotated[
        bool, typer.Option("--pareto/--no-pareto", help="Also compute the Pareto front.")
    ] = True,
    json_: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
    out: Annotated[
        Path | None,
        typer.Option(help="Write gains.json, gains.yaml (ROS 2), pareto.csv, pareto.png here."),
    ] = None,
    node: Annotated[
        str, typer.Option(help="The ROS 2 node of gains.yaml's parameters.")
    ] = "visual_tracker",
    advice: Annotated[
        bool,
        typer.Option(
            "--advice/--no-advice", help="When no design exists, measure what to do next."
        ),
    ] = True,
    prove: Annotated[
        bool,
        typer.Option(
            "--prove",
            help="Prove the design's condition with sound bounds; while it fails, add the "
            "proof's worst boxes and design again.",
        ),
    ] = False,
    proof_rounds: Annotated[int, typer.Option(help="Designs at most with --prove.")] = 4,
    boxes: Annotated[
        int | None,
        typer.Option(help="Boxes per supremum of each proof (default: analysis.prove_boxes)."),
    ] = None,
):
    """Design gains by convex optimisation (cvxpy, Clarabel), certified and checked."""
    import json

    from robustvt import pipeline
    from robustvt.design.synthesis import Infeasible, pareto_of, prove_design
    from robustvt.files import check_finite, provenance
    from robustvt.output.report import write_design

    if proof_rounds < 1:
        raise OptionError(f"--proof-rounds: must be >= 1, got {proof_rounds}")
    if boxes is not None and boxes < 1:
        raise OptionError(f"--boxes: must be >= 1, got {boxes}")
    from robustvt.output.interop import valid_node

    if not valid_node(node):
        raise OptionError(f"--node: expected a ROS 2 node name (letters, digits, _), got {node!r}")
    overrides = {} if eta is None else {"design": {"eta": eta}}
    spec = _load(study, **overrides)
    _INTERRUPT["hint"] = "nothing partial is written; run the command again"
    with _locked(out), _progress("gains") as bar:
        try:
            options = dict(objective=objective, form=form, condition=condition)
            say = lambda text: bar.set_postfix_str(text)  # noqa: E731
            if prove:
                result = prove_design(
                    spec, rounds=proof_rounds, evaluations=boxes, progress=say, **options
                )
                front = pareto_of(spec, result) if pareto_front else None
                designed = result.design
                if front is not None:
                    designed = dataclasses.replace(designed, pareto=front)
            else:
                _, designed = pipeline.design_step(
                    spec, pareto_front=pareto_front, progress=say, **options
                )
        except Infeasible as exc:
            if advice:
                found = pipeline.advice_stage(
                    spec, None, infeasible=str(exc), progress=bar.set_description_str, **options
                )
                if json_:
                    payload = {"infeasible": str(exc), "advice": found.to_dict()}
                    typer.echo(json.dumps(payload))
                else:
                    _echo_advice(found)
                if out is not None:
                    _write_advice(spec, found, out)
            # the last word: after the advice's progress lines
            print(f"robustvt: infeasible: {exc}", file=sys.stderr)
            raise typer.Exit(1) from None
        report = designed.to_dict() | {"provenance": provenance(study_text=spec.text)}
        check_finite(report)  # an overflow fails here, by name, before any output
        if out is not None:
            write_design(spec, report, out, node=node)
    if json_:
        typer.echo(json.dumps(report))
        return
    d, more = designed, designed.details
    typer.echo(f"study {spec.name}: objective {d.objective}")
    typer.echo(f"  gains    {', '.join(f'{a:.5g}' for a in d.gains)} (1/s)")
    if d.objective == "paper":
        typer.echo(f"  {more.statement}")
    else:
        typer.echo(f"  eta      {more.eta:.5g} 1/s ({more.form}, {more.condition})")
        from robustvt.analysis.constants import inner_radius
        from robustvt.output.text.tolerance import design_ultimate, ultimate_line
        from robustvt.study.space import Space

        radius = inner_radius(Space(spec))
        for u in design_ultimate(more, d.check, min(d.gains), radius):
            typer.echo(f"  {ultimate_line(u, u['label'])}")
        typer.echo(
            f"  solver   {more.solver} {more.status}, {more.solve_time_s:.2f} s, "
            f"{more.rounds} rounds, working set {more.working_set}, "
            f"{more.adversarial_added} added by search"
        )
    typer.echo(f"  certificate: {d.certificate['statement']}")
    c = d.check
    typer.echo(
        f"  check (seed {c.seed}): C_M = {c.C_M:.5g}, margin alpha_min / C_M = "
        f"{c.margin:.4g}, alpha_min > C_M: {c.alpha_min_above_C_M}"
    )
    if not c.alpha_min_above_C_M and more.condition == "decay":
        typer.echo(
            "  note: the decay condition does not imply alpha_min > C_M; these gains make V "
            "decrease on the samples without passing Theorem 1's test (--condition theorem1 "
            "asks for both)"
        )
    if d.proof is not None:
        p = d.proof
        upper = p["C_M_upper"] if p["condition"] == "theorem1" else p["excess_upper"]
        typer.echo(
            f"  proof ({p['condition']} condition): {p['status']} after {p['rounds']} design(s), "
            f"{p['points_added']} boxes' centres added; upper bound "
            f"{'none' if upper is None else f'{upper:.5g}'}"
        )
        typer.echo(f"  verdict: {p['verdict']['statement']}")
    if d.pareto is not None:
        for name, row in d.pareto["paper"].items():
            typer.echo(f"  {name}: decay rate {row['eta']:.4g} 1/s met on the design samples")
    if out is not None:
        typer.echo(f"written: {out / 'gains.json'}, {out / 'gains.yaml'}")


@app.command()
def sweep(
    study: Annotated[
        Path, typer.Argument(help="Study file (TOML) with a [sweep] section, or a shipped name.")
    ],
    trials: Annotated[int | None, typer.Option(help="Trials per cell (default: study).")] = None,
    chunk: Annotated[int | None, typer.Option(help="Trials per chunk (default: study).")] = None,
    workers: Annotated[int | None, typer.Option(help="Run on a local Dask cluster.")] = None,
    scheduler: Annotated[str | None, typer.Option(help="Address of a Dask scheduler.")] = None,
    resume: Annotated[bool, typer.Option(help="Continue the sweep in --out.")] = False,
    allow_code_change: Annotated[
        bool,
        typer.Option(
            "--allow-code-change",
            help="With --resume: rerun the chunks another version or edit of robustvt made "
            "(else such a folder is refused).",
        ),
    ] = False,
    out: Annotated[Path | None, typer.Option(help="Result folder.")] = None,
    json_: Annotated[bool, typer.Option("--json", help="Print the summary as JSON.")] = False,
):
    """Monte-Carlo validation sweep against the truth plant, in process or on Dask."""
    import json

    from robustvt import pipeline
    from robustvt.output.text.tolerance import allowance_phrase, vacuous_hint
    from robustvt.validation.montecarlo import cell_label, describe_failures

    if workers is not None and scheduler is not None:
        raise OptionError("--workers and --scheduler: give one of them")
    if workers is not None and workers < 1:
        raise OptionError(f"--workers: must be >= 1, got {workers}")
    if allow_code_change and not resume:
        raise OptionError("--allow-code-change: only with --resume (it reruns a folder's chunks)")
    spec = _load(study)
    out = out or DEFAULT_OUT / "sweep" / spec.folder_name
    _INTERRUPT["hint"] = (
        f"the chunks written in {out / 'chunks'} are whole; the same command with --resume "
        "finishes the sweep"
    )
    # the whole command holds the folder, its figures included (run_sweep's lock nests)
    with (
        _locked(out),
        _progress("sweep") as bar,
        _options("scheduler", "trials", "chunk", "workers"),
    ):
        summary = pipeline.run_sweep_stage(
            spec,
            out,
            trials=trials,
            chunk=chunk,
            workers=workers,
            scheduler=scheduler,
            resume=resume,
            allow_code_change=allow_code_change,
            progress=bar,
        )
    if json_:
        typer.echo(json.dumps(summary.to_dict()))
    else:
        typer.echo(f"sweep {spec.name}: {len(summary.cells)} cells")
        for row in summary.cells:
            p = row.prediction
            why = f" (failed: {describe_failures(row.failure_kinds)})" if row.failed else ""
            margin = "none" if p.margin is None else f"{p.margin:.3g}"  # C_M = 0: no margin
            typer.echo(
                f"  {cell_label(row.values)}: success {row.successes}/{row.trials} "
                f"[{row.ci_low:.3f}, {row.ci_high:.3f}]{why}, claim {p.claim} "
                f"(margin {margin}); {row.agreement}"
            )
            typer.echo(f"    judged by {allowance_phrase(row.allowance)}")
            if row.vacuous:
                typer.echo(f"    VACUOUS: {vacuous_hint(row.allowance)}")
            for warning in row.warnings:
                typer.echo(f"    warning: {warning}")
        typer.echo(f"results: {out}")
    if summary.failures:
        for f in summary.failures:
            print(
                f"robustvt: chunk failed: cell {f['cell']} {f['values']}, trials from "
                f"{f['first_trial']}, seed {f['seed_entropy']} key {f['spawn_key']}: "
                f"{f['error']}",
                file=sys.stderr,
            )
        raise typer.Exit(1)


@app.command()
def falsify(
    study: Annotated[Path, typer.Argument(help="Study file (TOML).")],
    budget: Annotated[int, typer.Option(help="Most simulations to spend (each search).")] = 2000,
    seed: Annotated[int | None, typer.Option(help="Search seed (default: study).")] = None,
    objective: Annotated[
        str, typer.Option(help="Graded robustness to minimise: combined, band or edge.")
    ] = "combined",
    random: Annotated[
        bool, typer.Option("--random", help="I.i.d. trials (the sweep's) instead of CMA-ES.")
    ] = False,
    bracket: Annotated[
        str | None,
        typer.Option(
            help="Walk this axis (uncertainty_scale or gain_scale): the least severe scale "
            "broken beside the most severe certified."
        ),
    ] = None,
    scales: Annotated[
        str | None, typer.Option("--range", help="LO,HI of the bracket's axis.")
    ] = None,
    steps: Annotated[int, typer.Option(help="Bisection steps of the bracket.")] = 4,
    json_: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
    out: Annotated[Path | None, typer.Option(help="Result folder.")] = None,
):
    """Search the study's box on purpose for a world where the loop fails; write its replay.

    The counterexample is a study file: `robustvt sweep counterexample.toml
    --trials 1` simulates that world and counts 0 successes.
    """
    import json

    from robustvt import pipeline
    from robustvt.files import provenance, write_json
    from robustvt.output.text.tolerance import falsify_judged, vacuous_hint
    from robustvt.validation import falsify as fal

    if budget < 1:
        raise OptionError(f"--budget: must be >= 1, got {budget}")
    if objective not in fal.OBJECTIVES:
        raise OptionError(
            f"--objective: expected one of {', '.join(fal.OBJECTIVES)}, got {objective!r}"
        )
    spec = _load(study)
    low = high = None
    if scales is not None:
        try:
            low, high = (float(x) for x in scales.split(","))
        except ValueError:
            raise OptionError(f"--range: expected LO,HI, got {scales!r}") from None
    if bracket is not None:
        fal.check_axis(spec, bracket)
    out = out or DEFAULT_OUT / "falsify" / spec.name
    with _locked(out):  # before any search: a second falsify into the folder is refused
        if bracket is not None:
            from robustvt.analysis.constants import prover

            with _progress("bracket") as bar:
                result = fal.bracket(
                    spec,
                    axis=bracket,
                    low=low,
                    high=high,
                    steps=steps,
                    budget=budget,
                    seed=seed,
                    objective=objective,
                    progress=bar.set_description_str,
                    prove=prover(evaluations=max(500, spec.analysis.prove_boxes // 10)),
                )
            report = pipeline.write_bracket(spec, result, out)
            if json_:
                typer.echo(json.dumps(report))
                return
            typer.echo(bracket_text(report))
            if report["counterexample_path"]:
                typer.echo(f"counterexample: {report['counterexample_path']}")
            typer.echo(f"written: {out / 'bracket.json'}, {out / 'bracket.png'}")
            return
        search = fal.random_search if random else fal.falsify
        with _progress("falsify") as bar:
            bar.total = budget

            def tick(n, lowest):
                bar.update(n)
                bar.set_postfix_str(f"lowest robustness {lowest:.3g}")

            result = search(spec, budget=budget, seed=seed, objective=objective, progress=tick)
        result = pipeline.write_counterexample(spec, result, out)
        report = result.to_dict() | {"provenance": provenance(study_text=spec.text)}
        write_json(out / "falsify.json", report)
        if json_:
            typer.echo(json.dumps(report))
            return
        if result.found:
            typer.echo(
                f"study {spec.name}: {result.failure} failure after {result.simulations} of "
                f"{budget} simulations ({result.method}, {result.seconds:.1f} s); robustness "
                f"{result.robustness:.3g}"
            )
            typer.echo(
                f"counterexample: {result.counterexample} (replay: robustvt sweep FILE --trials 1)"
            )
        else:
            typer.echo(
                f"study {spec.name}: not broken within {budget} simulations ({result.method}, "
                f"{result.seconds:.1f} s); nearest miss robustness {result.robustness:.3g} "
                "(a searched lower bound of the margin, no proof)"
            )
        typer.echo(f"  {falsify_judged(report)}")
        if result.vacuous:
            typer.echo(f"  VACUOUS: {vacuous_hint(result.allowance)}")
        typer.echo(f"written: {out / 'falsify.json'}")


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
    from robustvt.output.text.tolerance import bracket_judged

    lines += [f"  {f}" for f in bracket_judged(report)]
    lines += [f"  {f}" for f in report["findings"]]
    return "\n".join(lines)


def default_study() -> Path:
    """studies/theorem1.toml of the working folder, else the shipped theorem1."""
    from robustvt.study.schema import shipped_studies

    local = Path("studies") / "theorem1.toml"
    if local.exists():
        return local
    if "theorem1" in shipped_studies():
        return shipped_studies()["theorem1"]
    raise OptionError("study: no study named and the shipped theorem1 is nowhere to be found")


studies_app = typer.Typer(
    help="The studies shipped with robustvt: list them; copy one to start your own.",
    no_args_is_help=False,
)
app.add_typer(studies_app, name="studies")


@studies_app.callback(invoke_without_command=True)
def studies(ctx: typer.Context):
    """List the shipped studies with their descriptions (any command takes their names)."""
    from robustvt.study.schema import shipped_descriptions

    if ctx.invoked_subcommand is not None:
        return
    found = shipped_descriptions()
    if not found:
        raise OptionError("studies: no shipped studies found in this installation")
    width = max(map(len, found))
    for name, description in found.items():
        typer.echo(f"{name:{width}s}  {description}")
    typer.echo(
        "Every command takes these names in place of a file (robustvt cm paper_static); "
        "robustvt studies copy NAME [DEST] copies one to start your own."
    )


@studies_app.command("copy")
def studies_copy(
    name: Annotated[str, typer.Argument(help="A shipped study (robustvt studies lists them).")],
    dest: Annotated[
        Path | None, typer.Argument(help="File or folder to copy to; default ./NAME.toml.")
    ] = None,
    force: Annotated[bool, typer.Option(help="Replace an existing file.")] = False,
):
    """Copy a shipped study to start your own; edit it, then robustvt run DEST."""
    from robustvt.files import atomic_path
    from robustvt.study.schema import shipped_studies

    shipped = shipped_studies()
    if name.removesuffix(".toml") not in shipped:
        raise OptionError(f"name: no shipped study {name!r} (known: {', '.join(shipped)})")
    source = shipped[name.removesuffix(".toml")]
    from robustvt.files import folder_lock

    dest = Path(f"{source.stem}.toml") if dest is None else dest
    if dest.is_dir():
        dest = dest / source.name
    # the folder of the copy is held: two copies to one file never both write
    with folder_lock(dest.parent, field="dest"):
        if dest.exists() and not force:
            raise OptionError(f"dest: {dest} exists; choose another file or add --force")
        with atomic_path(dest) as tmp:
            tmp.write_text(source.read_text())
    typer.echo(f"copied {source.stem} to {dest}; edit it, then: robustvt run {dest}")


@app.command()
def run(
    study: Annotated[
        Path | None,
        typer.Argument(help="Study file (TOML) or a shipped study's name; default theorem1."),
    ] = None,
    out: Annotated[Path | None, typer.Option(help="Result folder.")] = None,
    budget: Annotated[
        float,
        typer.Option(
            help="Wall-clock seconds shared among the stages: the verdict of the study's "
            "gains first, the design and its proof next, the sweep and the bracket after."
        ),
    ] = 300.0,
    allow_code_change: Annotated[
        bool,
        typer.Option(
            "--allow-code-change",
            help="Rerun the sweep's chunks another version or edit of robustvt made in --out "
            "(else such a folder is refused).",
        ),
    ] = False,
):
    """One study end to end: C_M and C_N, gain design, Monte-Carlo validation, report.

    Run again into the same folder, it finishes an interrupted sweep and
    rewrites the report; a folder of another study is refused.
    """
    from robustvt.pipeline import run_study

    _check_budget(budget)
    spec = _load(study or default_study())
    out = out or DEFAULT_OUT / "run" / spec.folder_name
    _INTERRUPT["hint"] = (
        f"the files written in {out} are whole; the same command again finishes the study "
        "(its sweep resumes)"
    )
    with _progress("run") as bar:
        report = run_study(
            spec,
            out,
            progress=bar.set_description_str,
            sweep_progress=bar,
            allow_code_change=allow_code_change,
            budget=budget,
        )
    from robustvt.output.text.tolerance import ultimate_line

    typer.echo(f"study {spec.name}: {report.cm.verdict.statement}")
    typer.echo(f"  {ultimate_line(report.cm.verdict.ultimate)}")
    if report.design is not None:
        g, v = report.design, report.designed_verdict
        typer.echo(
            f"designed gains {', '.join(f'{a:.4g}' for a in g.gains)} 1/s: {v.evidence} "
            f"({v.stage}: {v.statement})"
        )
    typer.echo(bracket_text(report.bracket))
    for finding in report.findings:
        typer.echo(f"- {finding}")
    _echo_advice(report.advice)
    typer.echo(f"budget {budget:g} s, {report.worlds} worlds found fed to the design:")
    _echo_stages(report.stages)
    typer.echo(f"report: {out / 'report.html'} (and report.md, report.json)")


@app.command()
def version():
    """Print the version of robustvt."""
    typer.echo(__version__)


def main(argv=None) -> int:
    """Entry point: run the app, turn user errors into one line and exit code 2."""
    # files only, no windows: the backend is the command line's choice (never the
    # library's, so that notebooks show their figures); MPLBACKEND still wins
    os.environ.setdefault("MPLBACKEND", "Agg")
    try:
        code = app(args=argv, prog_name="robustvt", standalone_mode=False)
    except InputError as exc:  # bad input; any other exception is a bug: its traceback shows
        print(f"robustvt: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # a folder or file that cannot be written or read
        where = exc.filename or "output"  # a full disk may name no file
        print(f"robustvt: error: {where}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"robustvt: interrupted; {_INTERRUPT['hint']}", file=sys.stderr)
        return 130
    except typer.Exit as exc:
        return exc.exit_code
    except typer.Abort:
        print("robustvt: aborted", file=sys.stderr)
        return 130
    except typer.TyperException as exc:  # usage errors: unknown option, bad value
        if type(exc).__name__ == "NoArgsIsHelpError":
            app(args=["--help"], prog_name="robustvt", standalone_mode=False)
            return 0
        print(f"robustvt: error: {exc.format_message()}", file=sys.stderr)
        return 2
    if code == 130:  # typer turns Ctrl-C into a silent exit code 130; no command returns it
        print(f"robustvt: interrupted; {_INTERRUPT['hint']}", file=sys.stderr)
    return code if isinstance(code, int) else 0


def entry():
    """Console-script entry point."""
    sys.exit(main())
