"""The stages of a study, end to end: the one pipeline that ``robustvt run`` and the CLI share.

The robustness constants of the study's gains, the gain design, what to do
next, the worst case simulated, a Monte-Carlo sweep of both gain sets over
the study's sweep axes and the bracket; then the report. Each stage is the
same call as its own command (``cm``, ``gains``, ``sweep``) on the same study
and seed, so the numbers agree.
"""

from __future__ import annotations

import json
import os
import pickle
import shutil
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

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
    render_html,
    write_advice,
    write_cm,
    write_design,
    write_summary,
)
from robustvt.output.text import budget as words
from robustvt.output.text.falsify import counterexample_words, finding_lines
from robustvt.output.text.records import (
    bracket_json,
    cm_json,
    gains_json,
    report_json,
)
from robustvt.output.text.run import findings, render_markdown
from robustvt.results import (
    Design,
    Evidence,
    GainsVerdict,
    RunReport,
    StageRecord,
    SweepSummary,
)
from robustvt.study.schema import Study
from robustvt.validation import falsify
from robustvt.validation.falsify import Bracket, Falsification

#: Simulations of each falsification of the bracket in ``robustvt run`` (kept modest:
#: ``robustvt falsify --bracket`` searches harder).
RUN_BRACKET_BUDGET = 200


#: The default wall-clock budget of ``robustvt run`` and ``robustvt cm``, s: about five minutes.
DEFAULT_BUDGET = 300.0

#: What each stage buys, as weights of the budget left when it starts: the verdict of the
#: study's gains first, the design and its proof next, the sweep and the bracket after.
#: A stage that ends early leaves its time to those after it.
SHARES = {
    "verdict": 3.0,
    "design": 3.0,
    "advice": 1.5,
    "worst case": 0.2,
    "sweep": 1.5,
    "bracket": 1.0,
}


#: Stages whose seconds the budget does not count: loading the compiled kernels, which on
#: a first run after an install compiles them (minutes on 2 cores, once): the analysis
#: gets the whole budget on the first run as on the next.
UNCOUNTED = frozenset({"kernels"})

#: Seconds of the verdict stage kept from a proof that takes the rest of it: the
#: simulator's observed band and the files, after the proof.
VERDICT_RESERVE = 10.0

#: The part of its time limit after which a proof stopped before its gap was stopped by it.
TIMED_OUT = 0.9

#: Seconds of its share below which the advice (several analyses) is not measured.
ADVICE_SECONDS = 10.0


class Stage:
    """One stage's part of a :class:`Budget`: its seconds, its deadline, whether it was cut."""

    def __init__(self, name: str, share: float, allotted: float, clock):
        self.name, self.share, self.allotted, self._clock = name, share, allotted, clock
        self.start = clock()
        self.cut = False
        self.notes: list[str] = []

    def left(self) -> float:
        """Seconds of its share left (0 when spent)."""
        return max(0.0, self.allotted - (self._clock() - self.start))

    def elapsed(self) -> float:
        return self._clock() - self.start

    def note(self, text: str, *, cut: bool = False) -> None:
        self.notes.append(text)
        self.cut |= cut

    def record(self) -> StageRecord:
        return StageRecord(
            self.name, self.share, self.allotted, self.elapsed(), self.cut, "; ".join(self.notes)
        )


class Budget:
    """A wall-clock budget shared among stages by weight (:data:`SHARES`).

    Each stage gets ``weight / (sum of the weights of the stages not yet run)``
    of the seconds left when it starts, so that what one stage leaves goes to
    those after it. A stage of :data:`UNCOUNTED` has no share, and the budget's
    clock stops while it runs.

    Parameters
    ----------
    seconds : float
        The whole budget, s.
    stages : sequence of str
        The stages to come, in order (keys of ``weights``).
    weights : dict, optional
        Default :data:`SHARES`.
    say : callable, optional
        Told each stage with its share.
    """

    def __init__(self, seconds: float, stages, weights=None, say=None, clock=time.monotonic):
        self.seconds, self._clock, self._say = float(seconds), clock, say or (lambda text: None)
        self.weights = dict(weights or SHARES)
        self.pending = list(stages)
        self.start = clock()
        self.records: list[StageRecord] = []

    def left(self) -> float:
        return max(0.0, self.seconds - (self._clock() - self.start))

    def record(self, name: str) -> StageRecord:
        """The record of the stage ``name``, once it has run."""
        return next(r for r in self.records if r.name == name)

    @contextmanager
    def stage(self, name: str):
        """The context of stage ``name``: yields its :class:`Stage`; records it on exit."""
        counted = name not in UNCOUNTED
        weight = self.weights[name] if counted else 0.0
        total = sum(self.weights[n] for n in self.pending if n not in UNCOUNTED) or 1.0
        if name in self.pending:
            self.pending.remove(name)
        share = weight / total
        st = Stage(name, share, share * self.left(), self._clock)
        self._say(words.stage_progress(st))
        try:
            yield st
        finally:
            self.records.append(st.record())
            if not counted:  # the budget's clock starts again after it
                self.start += st.elapsed()


def run_study(
    study: Study,
    out,
    *,
    progress=None,
    sweep_progress=None,
    prove=None,
    bracket_budget=RUN_BRACKET_BUDGET,
    budget: float = DEFAULT_BUDGET,
    feed: bool = True,
    proof=None,
    allow_code_change=False,
) -> RunReport:
    """Run the whole gain-sizing study into ``out`` within ``budget`` seconds.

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
        Called with the name of each stage and its share of the budget.
    sweep_progress : tqdm-like, optional
        Counts the sweep's trials.
    prove : callable, optional
        ``prove(study) -> {'theorem1': status, 'decay': status}`` for the
        bracket's proved column; default :func:`robustvt.analysis.constants.prover`
        where the study asks for proofs (``analysis.prove_boxes`` > 0).
    bracket_budget : int
        Simulations of each falsification of the bracket at most. Default 200.
    budget : float
        Wall-clock seconds shared among the stages (:data:`SHARES`); default
        :data:`DEFAULT_BUDGET`. A stage cut short by its share says so in the report.
    feed : bool
        Whether the worlds the stages find join the design's constraints
        (default True; False only to show what they change).
    proof : callable, optional
        ``proof(study, alpha, seconds) -> Constants``, the proof of designed gains;
        default :func:`prove_gains` (the call of ``robustvt cm --gains G --prove``).
    allow_code_change : bool
        Rerun the chunks of the folder's sweep that another version or edit of robustvt
        made, instead of refusing the folder; default False.
    """
    from robustvt.files import folder_lock

    out = Path(out)
    _check_folder(study, out)  # before the lock: a refused folder is left as it was
    with folder_lock(out):
        _check_folder(study, out)  # and again under it: nobody wrote in between
        settings = RunSettings(
            progress,
            sweep_progress,
            prove,
            bracket_budget,
            budget,
            feed,
            proof or prove_gains,
            allow_code_change,
        )
        return _run_study(study, out, settings)


@dataclass(frozen=True)
class RunSettings:
    """The options of :func:`run_study`, as one object."""

    progress: Callable[[str], None] | None
    sweep_progress: object
    prove: object
    bracket_budget: int
    budget: float
    feed: bool
    proof: Callable
    allow_code_change: bool = False


def _folder_studies(out: Path) -> dict[str, str]:
    """The study texts the files of a run folder say they come from, by file name."""
    texts = {}
    if (out / "study.toml").is_file():
        texts["study.toml"] = (out / "study.toml").read_text()
    stored = out / "sweep" / "study.toml"
    if stored.is_file():
        # run's sweep is the study plus the comment line of its gain axis
        texts["sweep/study.toml"] = stored.read_text().split(words.GAIN_AXIS_NOTE)[0]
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


# --- the stages: each the same call as its own command ----------------------------------


def kernels_stage(
    study: Study,
    stage: Stage,
    say: Callable[[str], None],
    *,
    proof: bool = True,
    sampled: bool = False,
) -> None:
    """Load the compiled kernels the stages call, compiling those not cached.

    A first run after an install or an edit of robustvt compiles them (minutes on 2
    cores): first, so that none compiles inside another stage's share, outside the
    budget (:data:`UNCOUNTED`), and the proof's, the largest, in a second process
    beside the others, so that both cores work. Says every few seconds that it still
    compiles. ``proof``: the proof's and the simulator's kernels too (default True;
    ``cm`` without ``--prove`` calls neither); ``sampled``: the sampled loop's proof's
    too (default False; ``cm --prove`` calls it).
    """
    from robustvt.analysis import bounds, deficit
    from robustvt.analysis.enclosures import _evaluate_parallel
    from robustvt.study.space import Space
    from robustvt.validation.montecarlo import warm as warm_simulation

    space = Space(study)
    alpha = np.asarray(study.gains.values(), dtype=float)
    child = None
    if proof and not _cached(_evaluate_parallel):
        stage.note(words.COMPILED_NOTE)
        child = _beside(bounds.warm, space, alpha)
    try:
        with _every(5.0, lambda s: say(words.kernels_progress(s))):
            centre = space.decode(np.full((1, space.dim), 0.5))
            deficit.warm(centre, study.nominal.to_nominal(), study.xbar, alpha)
            if proof:
                warm_simulation(study)
                if sampled:
                    from robustvt.analysis import sampled as sampled_proof

                    sampled_proof.warm(study, alpha)
                if child is None or child.wait() != 0:  # a child that failed: compile here
                    bounds.warm(space, alpha)
    finally:
        if child is not None and child.poll() is None:
            child.kill()


def _beside(function, *args) -> subprocess.Popen:
    """``function(*args)`` in a second Python process importing this robustvt.

    A plain interpreter fed the pickled call, not multiprocessing: its start method
    would import the caller's main module again (a script, a notebook). ``-P``: the
    working folder is not on its path, so that a robustvt source tree there (the
    clone a user installed from) is not the one it imports: its kernels would be
    cached under that tree's folder, and this process would compile them again.
    """
    code = "import pickle, sys; f, a = pickle.load(sys.stdin.buffer); f(*a)"
    here = str(Path(__file__).resolve().parent.parent)
    path = [here, *filter(None, [os.environ.get("PYTHONPATH")])]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(path))
    # its failure shows where the same call runs again in this process
    child = subprocess.Popen(
        [sys.executable, "-P", "-c", code], stdin=subprocess.PIPE, stderr=subprocess.DEVNULL,
        env=env,
    )  # fmt: skip
    assert child.stdin is not None
    child.stdin.write(pickle.dumps((function, args)))
    child.stdin.close()
    return child


def _cached(kernel) -> bool:
    """Whether numba's cache holds a build of ``kernel`` from its current source.

    Reads numba's index (not a public interface): anything unexpected reads as not
    cached, which costs only a second process that loads instead of compiling.
    """
    try:
        return bool(kernel._cache._cache_file._load_index())
    except Exception:
        return False


@contextmanager
def _every(seconds: float, tell: Callable[[float], None]):
    """Call ``tell(elapsed)`` every ``seconds`` in a thread while the block runs."""
    done, start = threading.Event(), time.monotonic()

    def tick():
        while not done.wait(seconds):
            tell(time.monotonic() - start)

    ticker = threading.Thread(target=tick, daemon=True)
    ticker.start()
    try:
        yield
    finally:
        done.set()
        ticker.join()


def verdict_stage(study: Study, stage: Stage | None = None, *, prove: bool, **options):
    """The constants of the study's gains (``robustvt cm``): found, and proved within the
    stage's share where ``prove``.

    ``options`` go to :func:`robustvt.analysis.constants.analyse` (alpha, samples, seed,
    eps, beta, progress, gap, evaluations, proof_progress, time_limit, sampled). Without
    a time limit or box budget of its own, the proof gets half the stage's seconds left,
    or all but :data:`VERDICT_RESERVE` of them with the sampled loop's proof (which takes
    what the constants' proof leaves). Returns ``(Constants, values)``.
    """
    from robustvt.analysis.constants import analyse

    if prove and stage is not None and options.get("time_limit") is None:
        if options.get("evaluations") is None:
            # the study's boxes where it gives some (the same result on any machine),
            # cut by the share where they do not fit in it
            left = stage.left()
            share = left - VERDICT_RESERVE if options.get("sampled") else 0.5 * left
            options["time_limit"] = max(5.0, share)
            options["evaluations"] = study.analysis.prove_boxes or None
    found, values = analyse(study, prove=prove, **options)
    if stage is not None:
        _note_proof(stage, found, prove)
    return found, values


def _note_proof(stage: Stage, found, prove: bool) -> None:
    v, proof = found.verdict, found.proof
    stage.note(words.verdict_note(v.status, found.gains))
    if prove and proof is not None and not proof["reached"]:
        # the share cut it only where its time limit, not its boxes, stopped it
        limit = proof.get("time_limit_constants", proof["time_limit"])
        timed = limit is not None and proof["seconds"] >= TIMED_OUT * limit
        stage.note(words.proof_stopped_note(proof["boxes"], proof["seconds"], timed),
                   cut=timed and v.status == "undecided")  # fmt: skip
    elif prove and found.proof is None:
        stage.note(words.NO_LATENCY_PROOF)


def design_step(study: Study, *, pareto_front: bool = True, worlds=(), **options):
    """The design (``robustvt gains``) and its Pareto front: ``(DesignResult, Design)``.

    ``options`` go to :func:`robustvt.design.synthesis.design`; ``worlds`` join its
    constraints. Raises Infeasible.
    """
    from robustvt.design.synthesis import design, pareto_of

    result = design(study, worlds=worlds, **options)
    front = pareto_of(study, result) if pareto_front else None
    made = result.design if front is None else replace(result.design, pareto=front)
    return result, made


def prove_gains(study: Study, alpha, seconds: float):
    """The proof of gains, as ``robustvt cm --gains G --prove --time-limit S`` makes it
    (at most the study's ``analysis.prove_boxes`` boxes per supremum, where it gives some)."""
    from robustvt.analysis.constants import analyse

    boxes = study.analysis.prove_boxes or None
    return analyse(
        study, alpha=list(alpha), prove=True, time_limit=max(5.0, seconds), evaluations=boxes
    )[0]


def worlds_of(study: Study, found) -> list:
    """The worlds an analysis (and its proof) found: C_M's worst case, and the centres
    of the proof's boxes of largest bound of the ratio."""
    from robustvt.analysis.bounds import Problem
    from robustvt.analysis.latency import with_latency
    from robustvt.design.worlds import from_point, from_worst_case
    from robustvt.study.space import Space

    out = [from_worst_case(found.worst_case, "search", "C_M's worst case")]
    if found.proof is None:
        return out
    where = found.proof["suprema"]["ratio"]["where"]
    if not where:
        return out
    derived = study
    if found.latency is not None:  # the proof's box: the delay it proved or tried
        from robustvt.analysis.latency import delayed_study

        derived = delayed_study(study, found.latency["delay_bound"], box=found.latency["box"])
    else:
        derived, _ = with_latency(study)
    space = Space(derived)
    problem = Problem(space, np.asarray(found.gains, dtype=float), "ratio")
    z = np.array([[np.mean(w["box"][n]) for n in problem.names] for w in where])
    faces = np.array([w["face"] for w in where])
    boxes = problem.cube(z, faces)
    return out + from_point(space, boxes, "proof", "a proof's box of largest bound")


def gains_verdict(found, stage: str) -> GainsVerdict:
    """What an analysis of gains says of them: proved (Theorem 1's condition, and for a
    moving target its ultimate bound inside the region: :func:`robustvt.design.synthesis.
    ultimate_reach`, as ``gains --prove``), refuted or found."""
    from robustvt.design.synthesis import ultimate_reach

    v = found.verdict
    proved = v.status == "proved" and ultimate_reach(v) == "proved"
    evidence: Evidence = "proved" if proved else "found"
    if v.status == "refuted":
        evidence = "refuted"
    return GainsVerdict(tuple(found.gains), evidence, stage, found.C_M, v.margin, "verdict", v)


def design_stage(study: Study, stage: Stage, worlds: list, settings: RunSettings):
    """Design, prove the gains, and while a proof (or search) refutes them, feed what it
    found to the design and design again, within the stage's share; while the proof of
    Theorem 1's condition is undecided (LP form), design again at the margin it needs
    (:func:`robustvt.design.synthesis.next_margin`, as ``gains --prove``).

    Returns ``(made, infeasible, verdict, worlds)``: the design (None when infeasible),
    the reason, the best information on its gains (:class:`GainsVerdict`) and the worlds
    found, those given included.
    """
    from robustvt.design.synthesis import Infeasible, pareto_of

    made, verdict, rounds, margin = None, None, 0, 0.0
    while True:
        rounds += 1
        t0 = time.monotonic()
        try:
            result, made = design_step(
                study, pareto_front=False, worlds=worlds if settings.feed else (), margin=margin
            )
        except Infeasible as exc:
            if margin == 0:
                stage.note(words.infeasible_note(exc))
                return None, str(exc), None, worlds
            stage.note(words.margin_infeasible_note(rounds, margin))
            break  # the gains of the margin before stand, with their verdict
        found_bound = made.check.ultimate_bound(min(made.gains))
        if (redesigned := _redesigned(study, stage, rounds, made.gains, found_bound)) is not None:
            study, margin = redesigned, 0.0  # no proof of these gains can put it inside
            continue
        seconds = stage.left() - (time.monotonic() - t0)  # leave time for one more design
        if stage.left() < 5:
            stage.note(words.no_time_to_prove_note(rounds), cut=True)
            verdict = _check_verdict(made)
            break
        found = settings.proof(study, made.gains, max(5.0, 0.5 * seconds))
        verdict = gains_verdict(found, "the design's proof")
        new = worlds_of(study, found)
        worlds = [*worlds, *new]
        stage.note(words.design_round_note(rounds, made.gains, verdict.evidence, margin))
        if verdict.evidence == "proved":
            break
        if (redesigned := _redesigned(study, stage, rounds, made.gains,
                                      found.verdict.ultimate_bound)) is not None:  # fmt: skip
            study, margin = redesigned, 0.0
            continue
        if stage.left() < 2 * (time.monotonic() - t0):
            stage.note(words.REFUTED_NO_TIME if verdict.refuted else words.UNDECIDED_NO_TIME,
                       cut=True)  # fmt: skip
            break
        if not verdict.refuted:
            grown = _margin_next(study, margin, found)
            if grown is None:
                break
            margin = grown
    assert made is not None  # a margin's infeasible design keeps the one before it
    front = pareto_of(study, result)  # of the last design only: the one the run reports
    return (made if front is None else replace(made, pareto=front)), None, verdict, worlds


def _redesigned(study: Study, stage: Stage, round_: int, gains, found_bound) -> Study | None:
    """The study to design again from, where the values found put the gains' ultimate
    bound outside the region and the min-bound design at the sampling limit brings it
    inside (:func:`robustvt.design.synthesis.adopt_remedy`, as ``gains --prove``); the
    round noted. None where it does not (or the design already is that one)."""
    from robustvt.design.synthesis import adopt_remedy, remedy_study

    if stage.left() < 5:
        return None
    remedy = adopt_remedy(study, gains, found_bound, {})
    if remedy is None:
        return None
    stage.note(words.remedy_round_note(round_, remedy))
    return remedy_study(study)


def _margin_next(study: Study, margin: float, found) -> float | None:
    """The design margin that leaves an undecided proof of Theorem 1's condition the room
    it needs, or None where a margin cannot help (another condition or form, no
    finite upper bound, or more than :data:`robustvt.design.synthesis.MARGIN_MAX`)."""
    from robustvt.design.synthesis import MARGIN_MAX, next_margin

    cfg = study.design
    upper = found.C_M_upper
    if (cfg.condition, cfg.form) != ("theorem1", "lp") or upper is None or found.proof is None:
        return None
    grown = next_margin(margin, found.verdict.alpha_min, upper)
    return grown if grown <= MARGIN_MAX else None


def _check_verdict(made: Design) -> GainsVerdict:
    c = made.check
    evidence: Evidence = "found" if c.alpha_min_above_C_M else "refuted"
    return GainsVerdict(
        made.gains, evidence, "the design's independent check", c.C_M, c.margin, "check",
        seed=c.seed,
    )  # fmt: skip


def advice_stage(
    study: Study, cm, *, designed=None, infeasible=None, verdict=None, progress=None, **settings
):
    """What to do next (:func:`robustvt.design.advice.advise`), told the run's findings;
    ``progress`` (callable) is told each step it tries."""
    from robustvt.design.advice import advise
    from robustvt.output.text.advice import worded

    return worded(
        advise(
            study, cm, designed=designed, infeasible=infeasible, design_settings=settings or None,
            designed_verdict=verdict, progress=progress,
        )
    )  # fmt: skip


def _run_study(study: Study, out: Path, settings: RunSettings) -> RunReport:
    say = settings.progress or (lambda text: None)
    order = ["kernels", "verdict", "design", "worst case", "sweep", "bracket", "advice"]
    budget = Budget(settings.budget, order, say=say)
    with budget.stage("kernels") as st:
        kernels_stage(study, st, say)
    with budget.stage("verdict") as st:
        # a study the analysis refuses leaves the folder as it was
        cm, values = verdict_stage(study, st, prove=True)
        data = cm_json(cm) | {"provenance": provenance(study_text=study.text)}
        with atomic_path(out / "study.toml") as tmp:
            tmp.write_text(study.text)
        write_cm(cm, values, data, out)
    worlds = worlds_of(study, cm)

    with budget.stage("design") as st:
        made, infeasible, verdict, worlds = design_stage(study, st, worlds, settings)
        gains_report = {"infeasible": infeasible} if made is None else gains_json(made)
        write_design(study, gains_report | {"provenance": provenance(study_text=study.text)}, out)

    own = own_gains(study)
    designed = None if made is None else list(made.gains)
    runs, sweep, bracket = _validate(study, out, budget, settings, cm, own, designed)
    late = _late_worlds(study, out, sweep, bracket, designed)
    if designed is not None and late:
        verdict = _reconcile(study, made, verdict, late, worlds, settings)
    worlds = [*worlds, *late]

    with budget.stage("advice") as st:
        if st.allotted < ADVICE_SECONDS and (infeasible is not None or not cm.verdict.holds):
            advice = None
            st.note(words.ADVICE_SPENT_RUN, cut=True)
        else:
            advice = advice_stage(study, cm, designed=made, infeasible=infeasible, verdict=verdict)
        write_advice(study, advice, out)

    report = RunReport(
        study=study.name,
        description=study.description,
        seed=study.seed,
        cm=cm,
        design=made,
        infeasible=infeasible,
        sweep=sweep,
        own_gains=own,
        bracket=bracket,
        findings=(*findings(cm, gains_report, sweep, own, designed), *bracket["findings"]),
        advice=advice,
        worst_case_runs=runs,
        provenance=provenance(study_text=study.text, seed_entropy=study.seed),
        designed_verdict=verdict,
        stages=tuple(budget.records),
        budget=settings.budget,
        worlds=len(worlds) if settings.feed else 0,
    )
    text = render_markdown(report, study)
    with atomic_path(out / "report.md") as tmp:
        tmp.write_text(text)
    with atomic_path(out / "report.html") as tmp:
        tmp.write_text(render_html(text, out))
    write_json(out / "report.json", report_json(report))
    return report


def _validate(study, out, budget: Budget, settings: RunSettings, cm, own, designed):
    """The worst case simulated, the sweep and the bracket, each within its share."""
    from robustvt.validation.experiments import run_summary

    with budget.stage("worst case") as st:
        gain_sets = {"the study's gains": own}
        if designed is not None:
            gain_sets["the designed gains"] = designed
        t0 = time.monotonic()
        runs = simulate_worst_case(study, cm.worst_case, gain_sets)
        per_trial = (time.monotonic() - t0) / len(gain_sets)
        save(plot_worst_case(runs, f"{study.name}: the worst case found"), out / "worst_case.png")
        st.note(words.worst_case_note(len(gain_sets), per_trial))
    worst_runs = {label: run_summary(r) for label, r in runs.items()}

    with budget.stage("sweep") as st:
        # the verdict's seconds per sample: its stage less its proof, over its samples
        verdict = budget.record("verdict").seconds - (cm.proof or {}).get("seconds", 0.0)
        per_sample = max(verdict, 0.0) / max(cm.samples, 1)
        sweep = _sweep_within(study, out, st, own, designed, (per_trial, per_sample), settings)

    with budget.stage("bracket") as st:
        prove = settings.prove
        if prove is None and study.analysis.prove_boxes > 0:
            # a proof per scale tried (the sweep's and the bisection's): half the share
            prove = bracket_prover(study, 0.5 * st.left() / (len(study.sweep.axes) + 6))
        # each falsification's simulations, the scales' analyses aside: ~8 falsifications
        fits = int(st.left() / (8 * 1.5 * max(per_trial, 1e-3)))
        sims = max(16, min(settings.bracket_budget, fits))
        if sims < settings.bracket_budget:
            st.note(words.bracket_cut_note(sims, settings.bracket_budget), cut=True)
        bracket = run_bracket(study, sweep, own, out / "bracket", sims, prove)
        st.note(words.bracket_note(bracket["broken"][1]))
    return worst_runs, sweep, bracket


def bracket_prover(study: Study, seconds: float):
    """:func:`robustvt.analysis.constants.prover`'s proof for the bracket, each scale's
    proof also cut at ``seconds`` (a budget's share)."""
    from robustvt.analysis.constants import analyse

    boxes = max(500, study.analysis.prove_boxes // 10)

    def prove(scaled) -> dict:
        found, _ = analyse(
            scaled, samples=5000, prove=True, evaluations=boxes, time_limit=max(2.0, seconds)
        )
        return {"theorem1": found.verdict.status, "decay": found.verdict.decay_status}

    return prove


def _sweep_within(study, out, st: Stage, own, designed, cost, settings) -> SweepSummary:
    """The sweep of both gain sets, its trials and analysis samples per cell cut to fit the
    stage's share; ``cost``: seconds per simulation and per analysed sample."""
    from robustvt.validation.montecarlo import cells as grid
    from robustvt.validation.montecarlo import holds_another_sweep

    per_trial, per_sample = cost
    gain_sets = [own] + ([designed] if designed is not None else [])
    axes = {"gains": gain_sets} | {k: v for k, v in study.sweep.axes.items() if k != "gains"}
    probe = study.model_copy(update={"sweep": study.sweep.model_copy(update={"axes": axes})})
    cells = len(grid(probe))
    # each cell: its analysis (the verdict's seconds per sample, at the sweep's samples),
    # given half the share at most, and its trials
    samples = study.sweep.analysis_samples
    if cells * samples * per_sample > 0.5 * st.left():
        samples = max(min(1000, samples), int(0.5 * st.left() / (cells * per_sample)))
        st.note(words.samples_cut_note(samples), cut=True)
    left = 0.8 * st.left() - cells * samples * per_sample
    fits = int(left / (cells * max(per_trial, 1e-3)))
    trials = study.sweep.trials
    if fits < trials:
        trials = max(4, fits)
        st.note(words.trials_cut_note(trials, study.sweep.trials), cut=True)
    sweep_cfg = {
        "axes": axes,
        "trials": trials,
        "chunk": min(study.sweep.chunk, trials),
        "analysis_samples": samples,
    }
    swept = study.model_copy(update={"sweep": study.sweep.model_copy(update=sweep_cfg)})
    swept._text = f"{study.text}{words.GAIN_AXIS_NOTE}sweep.axes.gains = {json.dumps(gain_sets)}\n"
    if (trials, samples) != (study.sweep.trials, study.sweep.analysis_samples):
        swept._text += words.budget_comment(trials, samples)
    # the same study makes the same sweep: a second run resumes (finishes) it; an earlier
    # run's own sweep of another size (its share, or the designed gains, differed) is made again
    folder = out / "sweep"
    if holds_another_sweep(swept, folder):
        shutil.rmtree(folder)
        st.note(words.SWEEP_MADE_AGAIN)
    sweep = run_sweep_stage(
        swept,
        folder,
        resume=True,
        allow_code_change=settings.allow_code_change,
        progress=settings.sweep_progress,
    )
    failed = sum(c.failed for c in sweep.cells)
    st.note(words.sweep_note(len(sweep.cells), failed))
    return sweep


#: Worlds the sweep's failures give the design at most (the first failed trials).
SWEEP_WORLDS = 16


def _late_worlds(study, out, sweep: SweepSummary, bracket: dict, designed) -> list:
    """The worlds the sweep's failed trials and the bracket's counterexample ran in."""
    from robustvt.design.worlds import World, from_falsification, truth_parameters

    worlds: list[World] = []
    path = out / "sweep" / "trials.parquet"
    failing = {c.cell: c.allowed_band for c in sweep.cells if c.failed}
    if failing and path.is_file():
        import pandas as pd

        from robustvt.validation.montecarlo import band_norm, trial_success

        trials = pd.read_parquet(path)
        for cell, allowed in failing.items():
            t = trials[trials["cell"] == cell]
            band = band_norm(t[["band_x", "band_y", "band_d"]].to_numpy())
            ok = trial_success(t["lost"].to_numpy(), t["converged"].to_numpy(), band, allowed)
            for _, row in t[~ok].head(SWEEP_WORLDS - len(worlds)).iterrows():
                row = row.to_dict()
                X = (row["x_i0"], row["y_i0"], row["d_x0"])
                V = (0.0, 0.0, float(row["speed"])) if row.get("speed") else None
                params = truth_parameters(row)
                worlds.append(
                    World("sweep", params, X, row["phi0"], row["theta0"], V, "a failed trial")
                )
    found = bracket.get("counterexample_world")
    if found is not None:
        worlds.append(from_falsification(study, found, "falsify", "the bracket's counterexample"))
    return worlds


def _reconcile(study, made: Design, verdict, late, worlds, settings: RunSettings):
    """The designed gains against the worlds the sweep and the bracket found afterwards:
    a world where alpha_min <= the ratio refutes them (the advice then says so)."""
    from robustvt.analysis.latency import with_latency
    from robustvt.analysis.search import terms_at
    from robustvt.design.worlds import encode
    from robustvt.study.space import Space

    derived, _ = with_latency(study, list(made.gains))
    space = Space(derived)
    ok, terms = terms_at(space, encode(space, late))
    if not ok.any():
        return verdict
    ratio = terms.ratio(np.asarray(made.gains))
    worst = float(ratio.max())
    if worst < min(made.gains):
        return verdict
    return GainsVerdict(
        made.gains, "refuted", "a world the sweep or the bracket found", worst,
        min(made.gains) / worst if worst > 0 else None, "world",
    )  # fmt: skip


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
    motion: Static | Circle = Static()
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
    ``out``, its ``summary.json`` and ``summary.csv``, and its figures; ``options`` as for
    ``run_sweep``."""
    from robustvt.files import folder_lock
    from robustvt.validation.montecarlo import run_sweep

    with folder_lock(out):  # the sweep's lock nests: its summary files are written under it
        child = _second_share(study, out)
        try:
            # a child that failed leaves its share to this process (the summary makes it)
            share = None if child is None else (2, child.wait)
            summary = run_sweep(study, out, share=share, **options)
        finally:
            if child is not None and child.poll() is None:
                child.kill()
        write_summary(summary, out)
    write_sweep_figures(study, summary, out)
    return summary


def _second_share(study: Study, out) -> subprocess.Popen | None:
    """A second process making half of the sweep's predictions, or None where not worth it.

    The predictions (a worst-case search each) are most of a sweep's time after the
    trials, one core's work each: the second core takes every other one (started
    now, it loads while the trials run). Not with one core, one prediction, or the
    kernels not compiled yet (two processes would compile them twice).
    """
    from robustvt.analysis import deficit
    from robustvt.validation.montecarlo import distinct_predictions, store_predictions

    if (os.cpu_count() or 1) < 2 or len(distinct_predictions(study)) < 2:
        return None
    if not all(_cached(build) for build in deficit._terms_kernel.builds):
        return None
    return _beside(store_predictions, study, Path(out).resolve(), 1, 2)


def write_counterexample(study: Study, result: Falsification, out) -> Falsification:
    """A falsification's world as a study file that replays it, and its trajectory figure."""
    written = falsify.write_counterexample(study, result, out, words=counterexample_words)
    write_counterexample_figure(study, result, out)
    return written


def write_bracket(study: Study, result: Bracket, out) -> dict:
    """``bracket.json``, ``bracket.png`` and the counterexample at the least severe broken
    scale, in ``out``; returns ``bracket.json``'s content."""
    out = Path(out)
    found = falsify.bracket_counterexample(study, result)
    report = bracket_json(result) | {
        "findings": finding_lines(result),
        "counterexample_path": None
        if found is None
        else write_counterexample(*found, out).counterexample,
        "counterexample_world": None if found is None else found[1].world,
        "provenance": provenance(study_text=study.text),
    }
    save(plot_bracket(report, f"{study.name}: bracket along {result.axis}"), out / "bracket.png")
    write_json(out / "bracket.json", report)
    return report
