"""The ``robustvt`` command line.

Every error a user can cause ends in one line on stderr naming the field and
the problem, and exit code 2; no traceback.
"""

from __future__ import annotations

import atexit
import contextlib
import dataclasses
import os
import sys
from pathlib import Path
from typing import Annotated, NoReturn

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

    nominal: dict[str, object] = {}
    quantizer: dict[str, object] = {}
    names = {f.name: nominal for f in dataclasses.fields(Nominal)}
    names |= {f.name: quantizer for f in dataclasses.fields(Quantizer) if f.name != "law"}
    for item in items:
        name, sep, text = item.partition("=")
        if not sep or name not in names:
            known = ", ".join(sorted(names))
            raise OptionError(f"--param: expected NAME=VALUE, NAME one of {known}; got {item!r}")
        value: object = text  # mode: a name
        if name != "mode":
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


def _echo(lines) -> None:
    """Each line of the text layer (:mod:`robustvt.output.text`) on stdout."""
    for line in lines:
        typer.echo(line)


def _echo_advice(advice):
    from robustvt.output.text.advice import advice_lines

    _echo(advice_lines(advice))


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
    from robustvt.output.text.constants import stage_lines

    _echo(stage_lines(records))


def _proof_progress(bar):
    """Show the proof's bracket on the progress bar as it shrinks."""

    def show(kind, lower, upper, boxes, left):
        bar.set_postfix_str(f"{kind} [{lower:.4g}, {upper:.4g}] boxes {boxes} left {left}")

    return show


# The options, each declared once; a command names its options by these aliases.
StudyArg = Annotated[Path, typer.Argument(help="Study file (TOML) or a shipped study's name.")]
JsonFlag = Annotated[bool, typer.Option("--json", help="Print one JSON object.")]
ResultFolder = Annotated[Path | None, typer.Option(help="Result folder.")]
GainsOption = Annotated[str | None, typer.Option(help="A1,A2,A3 or a named set.")]
SamplesOption = Annotated[int | None, typer.Option(help="I.i.d. samples (default: study).")]
SeedOption = Annotated[int | None, typer.Option(help="Seed (default: study).")]
EpsOption = Annotated[float | None, typer.Option(help="Certificate eps.")]
BetaOption = Annotated[float | None, typer.Option(help="Certificate beta.")]
ProveConstants = Annotated[
    bool, typer.Option("--prove", help="Also prove sound upper bounds (branch and bound).")
]
TimeLimitOption = Annotated[
    float | None,
    typer.Option(
        help="Seconds for the whole proof: the latency's delay box (at most half), then the "
        "four suprema (half of what is left) and the sampled loop's proof (the rest) "
        "(default: no limit)."
    ),
]
BoxesConstants = Annotated[
    int | None,
    typer.Option(
        help="Boxes bounded at most per supremum (default: analysis.prove_boxes, "
        "or none with --time-limit)."
    ),
]
GapOption = Annotated[
    float | None, typer.Option(help="Target relative gap (default: analysis.prove_gap).")
]
CmOut = Annotated[Path | None, typer.Option(help="Write cm.json and cm.png here.")]
AdviceVerdict = Annotated[
    bool,
    typer.Option(
        "--advice/--no-advice",
        help="When the gains fail Theorem 1's test, measure what to do next.",
    ),
]
CmBudget = Annotated[
    float,
    typer.Option(
        help="Wall-clock seconds shared by the verdict (and its proof, without "
        "--time-limit or --boxes) and the advice."
    ),
]
ObjectiveOption = Annotated[str | None, typer.Option(help=f"{', '.join(OBJECTIVES)}.")]
FormOption = Annotated[
    str | None, typer.Option(help=f"{' or '.join(FORMS)} (exact or all directions).")
]
ConditionOption = Annotated[str | None, typer.Option(help=f"{' or '.join(CONDITIONS)}.")]
EtaOption = Annotated[float | None, typer.Option(help="Required decay rate (min-gain), 1/s.")]
ParetoFlag = Annotated[
    bool, typer.Option("--pareto/--no-pareto", help="Also compute the Pareto front.")
]
GainsOut = Annotated[
    Path | None,
    typer.Option(help="Write gains.json, gains.yaml (ROS 2), pareto.csv, pareto.png here."),
]
NodeOption = Annotated[str, typer.Option(help="The ROS 2 node of gains.yaml's parameters.")]
AdviceDesign = Annotated[
    bool,
    typer.Option("--advice/--no-advice", help="When no design exists, measure what to do next."),
]
ProveDesign = Annotated[
    bool,
    typer.Option(
        "--prove",
        help="Prove the design's condition with sound bounds; while it fails, add the "
        "proof's worst boxes and design again.",
    ),
]
ProofRoundsOption = Annotated[int, typer.Option(help="Designs at most with --prove.")]
BoxesDesign = Annotated[
    int | None,
    typer.Option(help="Boxes per supremum of each proof (default: analysis.prove_boxes)."),
]
SweepStudyArg = Annotated[
    Path, typer.Argument(help="Study file (TOML) with a [sweep] section, or a shipped name.")
]
TrialsOption = Annotated[int | None, typer.Option(help="Trials per cell (default: study).")]
ChunkOption = Annotated[int | None, typer.Option(help="Trials per chunk (default: study).")]
WorkersOption = Annotated[int | None, typer.Option(help="Run on a local Dask cluster.")]
SchedulerOption = Annotated[str | None, typer.Option(help="Address of a Dask scheduler.")]
ResumeFlag = Annotated[bool, typer.Option(help="Continue the sweep in --out.")]
AllowCodeChangeResume = Annotated[
    bool,
    typer.Option(
        "--allow-code-change",
        help="With --resume: rerun the chunks another version or edit of robustvt made "
        "(else such a folder is refused).",
    ),
]
SweepJsonFlag = Annotated[bool, typer.Option("--json", help="Print the summary as JSON.")]
FalsifyStudyArg = Annotated[Path, typer.Argument(help="Study file (TOML).")]
SimulationsOption = Annotated[int, typer.Option(help="Most simulations to spend (each search).")]
SearchSeedOption = Annotated[int | None, typer.Option(help="Search seed (default: study).")]
RobustnessOption = Annotated[
    str, typer.Option(help="Graded robustness to minimise: combined, band or edge.")
]
RandomFlag = Annotated[
    bool, typer.Option("--random", help="I.i.d. trials (the sweep's) instead of CMA-ES.")
]
BracketOption = Annotated[
    str | None,
    typer.Option(
        help="Walk this axis (uncertainty_scale or gain_scale): the least severe scale "
        "broken beside the most severe certified."
    ),
]
RangeOption = Annotated[str | None, typer.Option("--range", help="LO,HI of the bracket's axis.")]
StepsOption = Annotated[int, typer.Option(help="Bisection steps of the bracket.")]


@dataclasses.dataclass(frozen=True)
class _VerdictAsk:
    """What ``cm`` asks of the verdict stage: the gains and the analysis' options."""

    alpha: object = None
    samples: int | None = None
    seed: int | None = None
    eps: float | None = None
    beta: float | None = None
    prove: bool = False
    time_limit: float | None = None
    gap: float | None = None
    boxes: int | None = None
    advice: bool = True
    gains_given: bool = False


def _check_proof_options(time_limit, boxes, gap) -> None:
    from robustvt import checks

    with _options("time-limit", "boxes", "gap"):  # the library's checks, named as options
        if time_limit is not None:
            checks.time_limit(time_limit, "time-limit")
        if boxes is not None:
            checks.count(boxes, "boxes", high=checks.MAX_BOXES)
        if gap is not None:
            checks.gap(gap)


def _cm_verdict(spec, ask: _VerdictAsk, shared, bar):
    """The verdict stage of ``cm``: the constants, their sampled ratios, the observed band."""
    from robustvt import pipeline

    with shared.stage("verdict") as st:
        found, values = pipeline.verdict_stage(
            spec,
            st,
            alpha=ask.alpha,
            samples=ask.samples,
            seed=ask.seed,
            eps=ask.eps,
            beta=ask.beta,
            progress=bar,
            prove=ask.prove,
            time_limit=ask.time_limit,
            gap=ask.gap,
            evaluations=ask.boxes,
            proof_progress=_proof_progress(bar) if ask.prove else None,
            sampled=ask.prove,
        )
    observed = _observed_band(spec, found) if found.sampled is not None else None
    return found, values, observed


def _cm_advice(spec, found, ask: _VerdictAsk, shared, bar):
    """What to do next, when the gains fail or the bound lies outside the region (C_N's
    drivers) and the study's own gains are asked; None otherwise."""
    from robustvt import pipeline
    from robustvt.output.text.budget import ADVICE_SPENT_CM

    needed = not found.verdict.holds or found.verdict.ultimate["inside"] is False
    if not (ask.advice and needed and not ask.gains_given):
        return None
    advised = None
    with shared.stage("advice") as st:
        if st.allotted < pipeline.ADVICE_SECONDS:
            st.note(ADVICE_SPENT_CM, cut=True)
        else:
            advised = pipeline.advice_stage(spec, found, progress=bar.set_description_str)
    return advised


def _cm_run(spec, ask: _VerdictAsk, budget: float, out):
    """``cm``'s stages within the folder's lock: (constants, cm.json's data, advice, stages)."""
    from robustvt import pipeline
    from robustvt.files import check_finite, provenance
    from robustvt.output.report import write_cm
    from robustvt.output.text.records import advice_json, cm_json

    with _locked(out), _progress("cm") as bar:
        say = bar.set_description_str
        # no share kept for an advice that cannot run (gains given, or --no-advice)
        advice = ["advice"] if ask.advice and not ask.gains_given else []
        shared = pipeline.Budget(budget, ["kernels", "verdict", *advice], say=say)
        with shared.stage("kernels") as st:
            pipeline.kernels_stage(spec, st, say, proof=ask.prove, sampled=ask.prove)
        found, values, observed = _cm_verdict(spec, ask, shared, bar)
        data = cm_json(found) | {"provenance": provenance(study_text=spec.text)}
        if observed is not None:
            data["sampled"]["observed_band"] = observed[0]
        advised = _cm_advice(spec, found, ask, shared, bar)
        if advised is not None:
            data["advice"] = advice_json(advised)
        check_finite(data)  # an overflow fails here, by name, before any output
        if out is not None:
            write_cm(found, values, data, out)
            _write_advice(spec, advised, out)
    return found, data, observed, advised, shared.records


@app.command()
def cm(
    study: StudyArg,
    gains: GainsOption = None,
    samples: SamplesOption = None,
    seed: SeedOption = None,
    eps: EpsOption = None,
    beta: BetaOption = None,
    prove: ProveConstants = False,
    time_limit: TimeLimitOption = None,
    boxes: BoxesConstants = None,
    gap: GapOption = None,
    json_: JsonFlag = False,
    out: CmOut = None,
    advice: AdviceVerdict = True,
    budget: CmBudget = 300.0,
):
    """Robustness constants C_M, C_M^sym and C_N of a study, with certificate and worst case.

    With --prove, each supremum is also bounded from above, soundly, and the
    verdicts read proved, refuted or undecided.
    """
    import json

    from robustvt.output.text.constants import cm_lines

    _check_budget(budget)
    _check_proof_options(time_limit, boxes, gap)
    asked = {"samples": samples, "eps": eps, "beta": beta}
    asked = {k: v for k, v in asked.items() if v is not None}
    # the options pass the study's checks too (ranges, memory), so --samples is named
    spec = _load(study, **({"analysis": asked} if asked else {}))
    _INTERRUPT["hint"] = "nothing partial is written; run the command again"
    alpha = _gains(gains)  # bad gains: one line, before any progress
    ask = _VerdictAsk(
        alpha=alpha, samples=samples, seed=seed, eps=eps, beta=beta, prove=prove,
        time_limit=time_limit, gap=gap, boxes=boxes, advice=advice, gains_given=gains is not None,
    )  # fmt: skip
    found, data, observed, advised, stages = _cm_run(spec, ask, budget, out)
    if json_:
        typer.echo(json.dumps(data))
        return
    _echo(cm_lines(found, prove=prove, observed=observed))
    _echo_advice(advised)
    typer.echo(f"budget {budget:g} s:")
    _echo_stages(stages)
    if out is not None:
        typer.echo(f"written: {out / 'cm.json'}, {out / 'cm.png'}")


def _check_design_options(proof_rounds, boxes, node) -> None:
    from robustvt.output.interop import valid_node

    if proof_rounds < 1:
        raise OptionError(f"--proof-rounds: must be >= 1, got {proof_rounds}")
    if boxes is not None and boxes < 1:
        raise OptionError(f"--boxes: must be >= 1, got {boxes}")
    if not valid_node(node):
        raise OptionError(f"--node: expected a ROS 2 node name (letters, digits, _), got {node!r}")


@dataclasses.dataclass(frozen=True)
class _DesignAsk:
    """What ``gains`` asks of the design: its settings, the proof and the Pareto front."""

    options: dict
    prove: bool = False
    rounds: int = 4
    boxes: int | None = None
    pareto_front: bool = True


def _designed(spec, ask: _DesignAsk, say):
    """The design (proved with --prove, with its Pareto front where asked); Infeasible raised."""
    from robustvt import pipeline
    from robustvt.design.synthesis import pareto_of, prove_design

    if not ask.prove:
        _, designed = pipeline.design_step(
            spec, pareto_front=ask.pareto_front, progress=say, **ask.options
        )
        return designed
    result = prove_design(
        spec, rounds=ask.rounds, evaluations=ask.boxes, progress=say, **ask.options
    )
    front = pareto_of(spec, result) if ask.pareto_front else None
    designed = result.design
    if front is not None:
        designed = dataclasses.replace(designed, pareto=front)
    return designed


def _infeasible(spec, exc, ask: _DesignAsk, bar, *, advice: bool, json_: bool, out) -> NoReturn:
    """No design: what to do next (where asked), then the reason on stderr; exit 1."""
    import json

    from robustvt import pipeline
    from robustvt.output.text.records import advice_json

    if advice:
        found = pipeline.advice_stage(
            spec, None, infeasible=str(exc), progress=bar.set_description_str, **ask.options
        )
        if json_:
            typer.echo(json.dumps({"infeasible": str(exc), "advice": advice_json(found)}))
        else:
            _echo_advice(found)
        if out is not None:
            _write_advice(spec, found, out)
    # the last word: after the advice's progress lines
    print(f"robustvt: infeasible: {exc}", file=sys.stderr)
    raise typer.Exit(1) from None


def _design_radius(spec, designed) -> float | None:
    """The region's largest ball |Xe| <= r, px, for a convex design's ultimate bounds."""
    if designed.objective == "paper":
        return None
    from robustvt.analysis.constants import inner_radius
    from robustvt.study.space import Space

    return inner_radius(Space(spec))


@app.command()
def gains(
    study: StudyArg,
    objective: ObjectiveOption = None,
    form: FormOption = None,
    condition: ConditionOption = None,
    eta: EtaOption = None,
    pareto_front: ParetoFlag = True,
    json_: JsonFlag = False,
    out: GainsOut = None,
    node: NodeOption = "visual_tracker",
    advice: AdviceDesign = True,
    prove: ProveDesign = False,
    proof_rounds: ProofRoundsOption = 4,
    boxes: BoxesDesign = None,
):
    """Design gains by convex optimisation (cvxpy, Clarabel), certified and checked."""
    import json

    from robustvt.design.synthesis import Infeasible
    from robustvt.files import check_finite, provenance
    from robustvt.output.report import write_design
    from robustvt.output.text.design import design_lines
    from robustvt.output.text.records import gains_json

    _check_design_options(proof_rounds, boxes, node)
    overrides = {} if eta is None else {"design": {"eta": eta}}
    spec = _load(study, **overrides)
    _INTERRUPT["hint"] = "nothing partial is written; run the command again"
    options = dict(objective=objective, form=form, condition=condition)
    ask = _DesignAsk(
        options, prove=prove, rounds=proof_rounds, boxes=boxes, pareto_front=pareto_front
    )
    with _locked(out), _progress("gains") as bar:
        try:
            designed = _designed(spec, ask, lambda text: bar.set_postfix_str(text))
        except Infeasible as exc:
            _infeasible(spec, exc, ask, bar, advice=advice, json_=json_, out=out)
        report = gains_json(designed) | {"provenance": provenance(study_text=spec.text)}
        check_finite(report)  # an overflow fails here, by name, before any output
        if out is not None:
            write_design(spec, report, out, node=node)
    if json_:
        typer.echo(json.dumps(report))
        return
    _echo(design_lines(designed, spec.name, _design_radius(spec, designed)))
    if out is not None:
        typer.echo(f"written: {out / 'gains.json'}, {out / 'gains.yaml'}")


def _check_sweep_options(workers, scheduler, resume, allow_code_change) -> None:
    if workers is not None and scheduler is not None:
        raise OptionError("--workers and --scheduler: give one of them")
    if workers is not None and workers < 1:
        raise OptionError(f"--workers: must be >= 1, got {workers}")
    if allow_code_change and not resume:
        raise OptionError("--allow-code-change: only with --resume (it reruns a folder's chunks)")


@app.command()
def sweep(
    study: SweepStudyArg,
    trials: TrialsOption = None,
    chunk: ChunkOption = None,
    workers: WorkersOption = None,
    scheduler: SchedulerOption = None,
    resume: ResumeFlag = False,
    allow_code_change: AllowCodeChangeResume = False,
    out: ResultFolder = None,
    json_: SweepJsonFlag = False,
):
    """Monte-Carlo validation sweep against the truth plant, in process or on Dask."""
    import json

    from robustvt import pipeline
    from robustvt.output.text.records import sweep_json
    from robustvt.output.text.sweep import chunk_failure_line, sweep_lines

    _check_sweep_options(workers, scheduler, resume, allow_code_change)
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
        typer.echo(json.dumps(sweep_json(summary)))
    else:
        _echo(sweep_lines(summary, spec.name, out))
    if summary.failures:
        for f in summary.failures:
            print(chunk_failure_line(f), file=sys.stderr)
        raise typer.Exit(1)


@dataclasses.dataclass(frozen=True)
class _SearchAsk:
    """What ``falsify`` asks of its searches: budget, seed, objective, the bracket's walk."""

    budget: int
    seed: int | None
    objective: str
    random: bool = False
    axis: str | None = None
    low: float | None = None
    high: float | None = None
    steps: int = 4


def _scale_range(scales: str | None) -> tuple[float | None, float | None]:
    """--range: LO,HI of the bracket's axis (None, None without it)."""
    if scales is None:
        return None, None
    try:
        low, high = (float(x) for x in scales.split(","))
    except ValueError:
        raise OptionError(f"--range: expected LO,HI, got {scales!r}") from None
    return low, high


def _bracket(spec, ask: _SearchAsk, out, json_: bool) -> None:
    """``falsify --bracket``: walk the axis, write bracket.json and its figure, say it."""
    import json

    from robustvt import pipeline
    from robustvt.analysis.constants import prover
    from robustvt.output.text.falsify import bracket_lines
    from robustvt.validation import falsify as fal

    with _progress("bracket") as bar:
        result = fal.bracket(
            spec,
            axis=ask.axis,
            low=ask.low,
            high=ask.high,
            steps=ask.steps,
            budget=ask.budget,
            seed=ask.seed,
            objective=ask.objective,
            progress=bar.set_description_str,
            prove=prover(
                evaluations=max(500, spec.analysis.prove_boxes // 10),
                progress=_proof_progress(bar),
            ),
        )
    report = pipeline.write_bracket(spec, result, out)
    _echo([json.dumps(report)] if json_ else bracket_lines(report, out))


def _search(spec, ask: _SearchAsk, out, json_: bool) -> None:
    """``falsify``: one search (CMA-ES or i.i.d.), its counterexample and falsify.json."""
    import json

    from robustvt import pipeline
    from robustvt.files import provenance, write_json
    from robustvt.output.text.falsify import falsify_lines
    from robustvt.output.text.records import falsification_json
    from robustvt.validation import falsify as fal

    search = fal.random_search if ask.random else fal.falsify
    with _progress("falsify") as bar:
        bar.total = ask.budget

        def tick(n, lowest):
            bar.update(n)
            bar.set_postfix_str(f"lowest robustness {lowest:.3g}")

        result = search(
            spec, budget=ask.budget, seed=ask.seed, objective=ask.objective, progress=tick
        )
    result = pipeline.write_counterexample(spec, result, out)
    report = falsification_json(result) | {"provenance": provenance(study_text=spec.text)}
    write_json(out / "falsify.json", report)
    if json_:
        typer.echo(json.dumps(report))
        return
    _echo(falsify_lines(result, report, spec.name, ask.budget, out))


@app.command()
def falsify(
    study: FalsifyStudyArg,
    budget: SimulationsOption = 2000,
    seed: SearchSeedOption = None,
    objective: RobustnessOption = "combined",
    random: RandomFlag = False,
    bracket: BracketOption = None,
    scales: RangeOption = None,
    steps: StepsOption = 4,
    json_: JsonFlag = False,
    out: ResultFolder = None,
):
    """Search the study's box on purpose for a world where the loop fails; write its replay.

    The counterexample is a study file: `robustvt sweep counterexample.toml
    --trials 1` simulates that world and counts 0 successes.
    """
    from robustvt.validation import falsify as fal

    if budget < 1:
        raise OptionError(f"--budget: must be >= 1, got {budget}")
    if objective not in fal.OBJECTIVES:
        raise OptionError(
            f"--objective: expected one of {', '.join(fal.OBJECTIVES)}, got {objective!r}"
        )
    spec = _load(study)
    low, high = _scale_range(scales)
    if bracket is not None:
        fal.check_axis(spec, bracket)
    ask = _SearchAsk(
        budget, seed, objective, random=random, axis=bracket, low=low, high=high, steps=steps
    )
    out = out or DEFAULT_OUT / "falsify" / spec.name
    with _locked(out):  # before any search: a second falsify into the folder is refused
        (_search if bracket is None else _bracket)(spec, ask, out, json_)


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


RunStudyArg = Annotated[
    Path | None,
    typer.Argument(help="Study file (TOML) or a shipped study's name; default theorem1."),
]
RunBudget = Annotated[
    float,
    typer.Option(
        help="Wall-clock seconds shared among the stages: the verdict of the study's "
        "gains first, the design and its proof next, the sweep and the bracket after."
    ),
]
AllowCodeChange = Annotated[
    bool,
    typer.Option(
        "--allow-code-change",
        help="Rerun the sweep's chunks another version or edit of robustvt made in --out "
        "(else such a folder is refused).",
    ),
]


@app.command()
def run(
    study: RunStudyArg = None,
    out: ResultFolder = None,
    budget: RunBudget = 300.0,
    allow_code_change: AllowCodeChange = False,
):
    """One study end to end: C_M and C_N, gain design, Monte-Carlo validation, report.

    Run again into the same folder, it finishes an interrupted sweep and
    rewrites the report; a folder of another study is refused.
    """
    from robustvt.output.text.run import run_lines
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
    _echo(run_lines(report, spec.name, budget, out))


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
    """Console-script entry point.

    Leaves without the interpreter's teardown once the exit handlers have run:
    start-up and exit are most of an everyday command's wall time, and tearing
    down numba's LLVM and the loaded kernels alone took 0.4-0.8 s (issue 22).
    Everything is written by then (files close in their ``with``; the output is
    flushed here); a bug's traceback still leaves the ordinary way, exit code 1.
    """
    code = main()
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):  # a closed pipe: nothing left to say
            stream.flush()
    atexit._run_exitfuncs()  # logging, temporary folders, dask's and numba's own
    os._exit(code)
