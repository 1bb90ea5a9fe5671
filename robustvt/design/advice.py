"""What to do next when a design is infeasible or a verdict fails: relaxations, measured.

Nothing here is guessed. Each suggestion is a change of the study that was
tried: the uncertainty box shrunk by bisection until the study's gains pass
Theorem 1's test (or a design exists), the design's decay rate lowered to
what the samples allow, the other design condition, and the C_M of the
study's gains with each uncertain quantity removed in turn (its per-quantity
sensitivity, like robstab's sensitivity report). Every relaxation that is
offered as working was confirmed by the same call as ``robustvt cm`` or
``robustvt gains`` on the relaxed study, at the study's own sample counts.

As everywhere in robustvt, C_M is the largest value found (a lower bound of
the supremum), so "passes" means alpha_min > C_M at the worst case found.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from dataclasses import field as dataclass_field

from robustvt.analysis.constants import analyse
from robustvt.results import Advice, Constants, Design, GainsVerdict, NextStep
from robustvt.seeds import Key, child_seed
from robustvt.study.schema import Study

__all__ = [
    "advise",
    "c_n_sensitivity",
    "certified_scale",
    "design_relaxations",
    "relaxed",
    "sensitivity",
]

#: Samples of each light-weight evaluation inside a bisection or the sensitivity.
LIGHT_SAMPLES = 10_000
#: Local searches per kind of each light-weight evaluation.
LIGHT_STARTS = 2
#: Bisection steps on the box scale: resolution 2**-6 of the study's box.
BISECTION_STEPS = 6


class OutOfTime(Exception):
    """The advice's time budget (``analysis.advice_seconds``) is spent."""


class Budget:
    """The advice's budget: its light samples, its seconds, and its progress.

    Every analysis or design the advice runs goes through :meth:`step`,
    which reports what is being tried (``progress(text)``, so that a command
    is never silent for long) and raises :class:`OutOfTime` once the seconds
    are spent; the parts of the advice catch it and record what they skipped.

    Parameters
    ----------
    samples : int
        I.i.d. samples of each light evaluation.
    seconds : float
        Wall-clock budget, s (a budget of time: another machine may do more).
    progress : callable, optional
        Called with a short description before each step.
    """

    def __init__(self, samples: int, seconds: float, progress=None):
        import time

        self.samples, self.seconds, self.progress = int(samples), float(seconds), progress
        self._clock = time.monotonic
        self.start = self._clock()
        self.steps = 0
        self.skipped: list[str] = []

    @classmethod
    def of(cls, study: Study, progress=None) -> Budget:
        """The study's budget: ``analysis.advice_samples`` (at most ``samples``) and seconds."""
        a = study.analysis
        return cls(min(a.advice_samples, a.samples), a.advice_seconds, progress)

    @property
    def spent(self) -> float:
        return self._clock() - self.start

    def step(self, what: str) -> None:
        """Before a step: report it, or raise OutOfTime when the budget is spent."""
        if self.spent > self.seconds:
            raise OutOfTime(what)
        self.steps += 1
        if self.progress is not None:
            self.progress(f"advice: {what}")

    def skip(self, part: str) -> None:
        self.skipped.append(part)

    def within(self, part: str, run, default=None):
        """``run()``, or ``default`` with ``part`` listed as skipped once the budget is spent."""
        try:
            return run()
        except OutOfTime:
            self.skip(part)
            return default

    def to_dict(self) -> dict:
        return {
            "samples": self.samples,
            "seconds_limit": self.seconds,
            "seconds": round(self.spent, 3),  # when, not what: the golden files skip it
            "steps": self.steps,
            "complete": not self.skipped,
            "skipped": list(self.skipped),
        }


def relaxed(study: Study, changes: dict) -> Study:
    """The study with ``changes`` ({section: {key: value}}) applied, validated.

    A value None removes the key (an uncertain quantity made exact).
    """
    data = study.model_dump()
    for section, values in changes.items():
        data[section] = {**data[section], **values}
    out = Study.model_validate(data)
    out._text = study.text  # provenance: the file the relaxation starts from
    return out


def _light(study: Study, samples: int = LIGHT_SAMPLES) -> Study:
    return relaxed(
        study,
        {
            # two local searches per kind, not the study's eight: close to the full C_M, cheaper
            "analysis": {"samples": min(samples, study.analysis.samples), "starts": LIGHT_STARTS},
            "design": {"samples": min(samples, study.design.samples)},
        },
    )


def _round_down(x: float, digits: int = 2) -> float:
    """x rounded down to ``digits`` significant digits (a value a user can type)."""
    if x <= 0:
        return 0.0
    e = math.floor(math.log10(x)) - digits + 1
    # 1e-9: 0.7 stays 0.7 (not 0.699 by a rounding error); the format: not 0.7000000000000001
    return float(f"{math.floor(x / 10**e + 1e-9) * 10**e:.{digits}g}")


def _step(budget: Budget | None, what: str) -> None:
    if budget is not None:
        budget.step(what)


def _passes(study: Study, alpha, budget: Budget | None = None, what="") -> tuple[bool, Constants]:
    _step(budget, what or f"C_M at uncertainty.scale {study.uncertainty.scale:.3g}")
    found, _ = analyse(study, alpha=alpha)
    return found.verdict.holds, found


def _bisect(ok, steps: int = BISECTION_STEPS) -> float:
    """Largest f in (0, 1) with ok(f), assuming ok(0) and not ok(1); 0 if none found."""
    lo, hi = 0.0, 1.0
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return lo


#: Back-off from a bisection's result until the full call confirms it.
BACK_OFF = (1.0, 0.9, 0.75, 0.5, 0.25)


def _confirm(factor: float, works):
    """The first of ``factor`` x BACK_OFF for which ``works(f)`` returns a result; (f, result)."""
    for back in BACK_OFF:
        f = _round_down(factor * back)
        if f <= 0:
            break
        result = works(f)
        if result is not None:
            return f, result
    return None, None


#: Relative difference under which two values found by the advice's light searches are a
#: tie: with another processor's rounding (simulated, tests/golden/perturbed.py) a light
#: search's maximum moved by up to 3.5e-5, so their order within 1e-3 of each other (the
#: digits the advice shows) says nothing about the quantities.
TIE_RTOL = 1e-3


def ranked(rows: list[dict], key: str, *, name: str = "quantity", rtol: float = TIE_RTOL):
    """``rows`` by ``key``, least first; values within ``rtol`` of each other (relative) are a
    tie, ordered by ``name`` (case-folded), so that the order is the same on every machine."""
    rows = sorted(rows, key=lambda r: (r[key], r[name].casefold()))
    out: list[dict] = []
    group: list[dict] = []
    for row in rows:
        if group and abs(row[key] - group[0][key]) > rtol * max(abs(group[0][key]), 1e-300):
            out += sorted(group, key=lambda r: r[name].casefold())
            group = []
        group.append(row)
    return out + sorted(group, key=lambda r: r[name].casefold())


def sensitivity(
    study: Study, alpha=None, *, samples: int = LIGHT_SAMPLES, budget: Budget | None = None
) -> dict:
    """C_M of the gains with each uncertain quantity removed in turn.

    Parameters
    ----------
    study : Study
    alpha : array_like, shape (3,), optional
        Gains, 1/s; default the study's.
    samples : int
        I.i.d. samples of each evaluation, refined by LIGHT_STARTS local
        searches per kind: a quicker estimate than the study's, the same for
        every row; :func:`advise` confirms the first with the full call.
    budget : Budget, optional
        Reports each evaluation and stops the rows when spent (OutOfTime).

    Returns
    -------
    dict
        ``C_M_all`` (every quantity, the same sample count), ``alpha_min``,
        and ``rows``: per quantity its ``C_M`` without it and whether the gains
        then pass, least C_M first (ties within TIE_RTOL by name, :func:`ranked`). Empty
        rows without uncertain quantities.
    """
    light = _light(study, samples)
    _step(budget, "sensitivity, every quantity")
    base, _ = analyse(light, alpha=alpha)
    rows = []
    for name in study.uncertainty.quantities():
        _step(budget, f"sensitivity, without {name}")
        found, _ = analyse(relaxed(light, {"uncertainty": {name: None}}), alpha=alpha)
        rows.append(
            {
                "quantity": name,
                "C_M": found.C_M,
                "passes": found.verdict.holds,
                "margin": found.margin,
            }
        )
    rows = ranked(rows, "C_M")
    return {
        "gains": list(base.gains),
        "samples": light.analysis.samples,
        "C_M_all": base.C_M,
        "alpha_min": base.verdict.alpha_min,
        "rows": rows,
    }


#: C_N's drivers: what makes the term that does not vanish with the error, and the change
#: that removes each ({section: {key: value}}, None: the quantity made exact).
C_N_DRIVERS: dict[str, tuple[str, dict]] = {
    "velocity": ("the target's velocity estimate", {"uncertainty": {"velocity": None}}),
    "latency": ("the camera latency", {"robot": {"latency": 0}}),
    "heading_bias": ("the heading estimate", {"uncertainty": {"heading_bias": None}}),
}


def c_n_sensitivity(study: Study, alpha=None, *, samples: int = LIGHT_SAMPLES) -> dict | None:
    """C_N and Theorem 1's ultimate bound with each of C_N's drivers removed in turn.

    As :func:`sensitivity` does for C_M: light evaluations (``samples``
    i.i.d. samples, LIGHT_STARTS local searches per kind) of the study with
    the target's velocity error, the camera latency or the heading error
    removed (those the study has). Returns None without any; else ``C_N_all``,
    ``bound_all`` (px, found), ``region_radius`` (px) and ``rows`` per driver:
    ``C_N`` (px/s), ``bound`` (px, found; None where Theorem 1's condition
    fails), ``inside`` and ``apply`` (the study change), least bound first.
    """
    present = {
        "velocity": "velocity" in study.uncertainty.quantities(),
        "latency": study.robot.latency_max > 0,
        "heading_bias": "heading_bias" in study.uncertainty.quantities(),
    }
    if not any(present.values()):
        return None
    light = _light(study, samples)
    base, _ = analyse(light, alpha=alpha)
    rows = []
    for name, (what, change) in C_N_DRIVERS.items():
        if not present[name]:
            continue
        found, _ = analyse(relaxed(light, change), alpha=alpha)
        u = found.verdict.ultimate
        rows.append(
            {"driver": name, "what": what, "C_N": found.C_N, "bound": u["value"],
             "inside": u["inside"], "apply": change}
        )  # fmt: skip
    rows.sort(key=lambda r: math.inf if r["bound"] is None else r["bound"])
    u = base.verdict.ultimate
    return {
        "gains": list(base.gains),
        "samples": light.analysis.samples,
        "C_N_all": base.C_N,
        "bound_all": u["value"],
        "region_radius": u["region_radius"],
        "rows": rows,
    }


def certified_scale(
    study: Study, alpha=None, *, fails: bool | None = None, budget: Budget | None = None
) -> dict | None:
    """The largest shrink of the whole uncertainty box at which the gains pass Theorem 1's test.

    Bisection on the factor f of ``uncertainty.scale`` with light
    evaluations, then confirmed by ``robustvt cm``'s own call at the study's
    sample count (backing off, BACK_OFF, when it fails). Returns None when the
    gains pass already or no factor down to 1/64 is confirmed. ``fails``:
    whether the gains fail at the study's box, when already known. ``budget``:
    its light samples, progress and seconds (OutOfTime when spent).
    """
    if not study.uncertainty.quantities():
        return None
    scale = study.uncertainty.scale
    light = _light(study, LIGHT_SAMPLES if budget is None else budget.samples)

    def ok(f):
        changed = relaxed(light, {"uncertainty": {"scale": scale * f}})
        return _passes(changed, alpha, budget, f"bisection, uncertainty.scale x {f:.3g}")[0]

    passes = ok(1.0) if fails is None else not fails
    if passes:
        return None

    def works(f):
        changed = relaxed(study, {"uncertainty": {"scale": scale * f}})
        holds, report = _passes(changed, alpha, budget, f"confirming uncertainty.scale x {f:.3g}")
        return report if holds else None

    factor, report = _confirm(_bisect(ok), works)
    if factor is None:
        return None
    new = _round_down(scale * factor, 3)
    return {
        "factor": factor,
        "scale": new,
        "C_M": report.C_M,
        "margin": report.margin,
        "apply": {"uncertainty": {"scale": new}},
    }


def _reach(study: Study, form: str, condition: str) -> float:
    """Largest decay rate any gains within the bounds reach on the design samples.

    Before the worst-case search (which can only lower it), as in the
    message of an infeasible min-gain design.
    """
    from robustvt.analysis.deficit import deficit_terms
    from robustvt.design.synthesis import DesignData, gain_bounds, generate
    from robustvt.study.space import Space

    space = Space(study)
    lower, upper = gain_bounds(study)
    samples = space.draw(study.design.samples, child_seed(study.seed, Key.DESIGN_SAMPLES))
    data = DesignData.from_terms(deficit_terms(samples, space.nominal, space.xbar), samples.u)
    cfg = study.design
    gen = generate(
        data,
        objective="max-decay",
        form=form,
        condition=condition,
        lower=lower,
        upper=upper,
        working_set=cfg.working_set,
        add=cfg.add,
        max_rounds=cfg.max_rounds,
        start=study.gains.values(),
    )
    return -math.inf if gen.solution.eta is None else float(gen.solution.eta)


def _try_design(study: Study, objective, form, condition):
    from robustvt.design.synthesis import Infeasible, design

    try:
        return design(study, objective=objective, form=form, condition=condition).design
    except Infeasible:
        return None


def _relaxation(change: dict, apply: dict, designed: Design) -> dict:
    """A relaxation that designs: ``change`` its kind ('eta', 'condition' or 'scale') and
    the numbers its words need (:func:`robustvt.output.text.advice.change_words`)."""
    return {
        "change": change,
        "apply": apply,
        "gains": list(designed.gains),
        "eta": designed.details.eta,
        "check_margin": designed.check.margin,
        "check_passes": designed.check.alpha_min_above_C_M,
    }


def _design_settings(study: Study, objective, form, condition) -> tuple[str, str, str]:
    """The design's objective, form and condition: those given, else the study's."""
    cfg = study.design
    return objective or cfg.objective, form or cfg.form, condition or cfg.condition


def _lower_eta(study: Study, reach: float, settings, budget: Budget | None) -> dict | None:
    """The decay rate the design samples reach, backed off until a min-gain design succeeds."""
    objective, form, condition = settings

    def with_eta(f):
        eta = _round_down(f * reach)
        _step(budget, f"design with design.eta = {eta:.3g}")
        return _try_design(relaxed(study, {"design": {"eta": eta}}), objective, form, condition)

    _, report = _confirm(0.9, with_eta)
    if report is None:
        return None
    eta = report.details.eta
    return _relaxation({"kind": "eta", "reach": reach}, {"design": {"eta": eta}}, report)


def _other_condition(study: Study, settings, budget: Budget | None) -> dict | None:
    """The design under the other condition (theorem1 or decay), where it succeeds."""
    objective, form, condition = settings
    other = "decay" if condition == "theorem1" else "theorem1"
    _step(budget, f"design with design.condition = {other}")
    report = _try_design(study, objective, form, other)
    if report is None:
        return None
    return _relaxation({"kind": "condition"}, {"design": {"condition": other}}, report)


def _shrunk_box(study: Study, light: Study, need: float, settings, budget) -> dict | None:
    """The largest shrink of the box at which the design reaches ``need`` (1/s), confirmed."""
    objective, form, condition = settings
    scale = study.uncertainty.scale

    def ok(f):
        _step(budget, f"design bisection, uncertainty.scale x {f:.3g}")
        return _reach(relaxed(light, {"uncertainty": {"scale": scale * f}}), form, condition)

    def works(f):
        new = _round_down(scale * f, 3)
        _step(budget, f"design at uncertainty.scale = {new:.3g}")
        changed = relaxed(study, {"uncertainty": {"scale": new}})
        return _try_design(changed, objective, form, condition)

    f, report = _confirm(_bisect(lambda f: ok(f) > need), works)
    if report is None:
        return None
    new = _round_down(scale * f, 3)
    return _relaxation({"kind": "scale", "share": f}, {"uncertainty": {"scale": new}}, report)


def design_relaxations(
    study: Study, *, objective=None, form=None, condition=None, budget: Budget | None = None
) -> list[dict]:
    """Relaxations of an infeasible design, each confirmed by a design that succeeds.

    Tried: the decay rate the samples allow (min-gain), the other condition,
    and the largest shrink of the uncertainty box (bisection on the decay
    rate the design samples reach, then confirmed by ``robustvt gains``'s
    own call at the study's sample count). Returns those that designed, in
    that order; each with ``change`` (its kind and numbers: the text layer words it,
    :func:`robustvt.output.text.advice.change_words`), ``apply`` (the study
    sections to change, for :func:`relaxed` or the study file), the gains
    and the independent check's margin. ``budget``: its light samples,
    progress and seconds (OutOfTime when spent).
    """
    settings = _design_settings(study, objective, form, condition)
    objective, form, condition = settings
    if objective == "paper":
        return []  # its only knob is the direction; nothing to bisect
    need = study.design.eta if objective == "min-gain" else 0.0
    light = _light(study, LIGHT_SAMPLES if budget is None else budget.samples)
    _step(budget, "the decay rate the design samples reach")
    reach = _reach(light, form, condition)
    found = []
    if objective == "min-gain" and reach > 0:
        found.append(_lower_eta(study, reach, settings, budget))
    found.append(_other_condition(study, settings, budget))
    if study.uncertainty.quantities():
        found.append(_shrunk_box(study, light, need, settings, budget))
    return [r for r in found if r is not None]


@dataclass
class _Measured:
    """What the advice measured, each part None where it was not needed or ran out of time."""

    sensitivity: dict | None = None
    c_n: dict | None = None
    scale: dict | None = None
    relaxations: list = dataclass_field(default_factory=list)
    top: dict | None = None


def _confirm_top(study: Study, cm: Constants | None, alpha, sens: dict, budget: Budget):
    """The quantity that drives C_M most, confirmed by ``robustvt cm``'s own call (the light
    estimate only ranks the quantities): a 'driver' step's data."""
    top = sens["rows"][0]
    budget.step(f"confirming the sensitivity to {top['quantity']}")
    full, _ = analyse(relaxed(study, {"uncertainty": {top["quantity"]: None}}), alpha=alpha)
    if cm is not None:
        C_M_all = cm.C_M  # the constants given: reused
    else:
        budget.step("C_M of the study's gains")
        C_M_all = analyse(study, alpha=alpha)[0].C_M
    tied = [r["quantity"] for r in sens["rows"][1:] if r["C_M"] <= top["C_M"] * (1 + 1e-6)]
    return {
        "quantity": top["quantity"],
        "tied": tied,
        "C_M_all": C_M_all,
        "C_M": full.C_M,
        "passes": full.verdict.holds,
        "alpha_min": sens["alpha_min"],
    }


def _measure(study: Study, cm, alpha, budget: Budget, need: dict) -> _Measured:
    """Each part of the advice that ``need`` asks ('fails', 'outside', 'infeasible',
    'settings'), within the budget: a part cut short is skipped, and listed."""
    m = _Measured()
    if (need["fails"] or need["infeasible"]) and study.uncertainty.quantities():  # one for both
        m.sensitivity = budget.within(
            "sensitivity", lambda: sensitivity(study, alpha, samples=budget.samples, budget=budget)
        )
    # the bound found lies outside the region: C_N, not C_M, is what limits the loop
    if need["outside"]:
        m.c_n = budget.within(
            "c_n_sensitivity", lambda: c_n_sensitivity(study, alpha, samples=budget.samples)
        )
    if need["fails"]:
        m.scale = budget.within(
            "certified_scale", lambda: certified_scale(study, alpha, fails=True, budget=budget)
        )
    if need["infeasible"]:
        settings = need["settings"] or {}
        m.relaxations = budget.within(
            "relaxations", lambda: design_relaxations(study, **settings, budget=budget), []
        )
    m.relaxations.sort(key=lambda r: not r["check_passes"])  # those that pass Theorem 1 first
    if m.sensitivity is not None and m.sensitivity["rows"]:
        sens = m.sensitivity
        m.top = budget.within(
            "sensitivity_confirmation", lambda: _confirm_top(study, cm, alpha, sens, budget)
        )
    return m


def _steps(m: _Measured, alpha, designed_verdict, *, fails: bool, no_relaxation: bool):
    """The suggestions, the most helpful first, as numbers (the text layer words them)."""
    steps = []
    if fails and designed_verdict is not None:
        steps.append(NextStep("designed", {"verdict": designed_verdict}))
    steps += [NextStep("relaxation", r) for r in m.relaxations]
    if m.scale is not None:
        steps.append(NextStep("scale", {"gains": list(alpha), **m.scale}))
    if m.top is not None:
        steps.append(NextStep("driver", m.top))
    if m.c_n is not None:
        cn = m.c_n
        whole = {k: cn[k] for k in ("C_N_all", "bound_all", "region_radius")}
        steps += [NextStep("c_n", {**whole, **row}) for row in cn["rows"]]
    if no_relaxation:
        steps.append(NextStep("no_relaxation"))
    return tuple(steps)


def advise(
    study: Study,
    cm: Constants | None,
    *,
    designed: Design | None = None,
    infeasible: str | None = None,
    design_settings: dict | None = None,
    progress=None,
    designed_verdict: GainsVerdict | None = None,
) -> Advice | None:
    """What to do next, measured: None when the study's gains pass and a design exists.

    Parameters
    ----------
    study : Study
    cm : Constants or None
        The constants of :func:`robustvt.analysis.constants.analyse` for the study's gains
        (None: the design alone is advised on).
    designed : Design, optional
        The report of a successful design.
    infeasible : str, optional
        The message of an infeasible design.
    design_settings : dict, optional
        ``objective``, ``form``, ``condition`` the design ran with.
    progress : callable, optional
        Called with a short description before each evaluation.
    designed_verdict : GainsVerdict, optional
        The run's best information on the designed gains (a proof, a refutation, or
        values found, and the stage that gave it); without it, the design's
        independent check (values found).

    The budget is the study's (:meth:`Budget.of`): ``analysis.advice_samples``
    i.i.d. samples per light evaluation (at most ``analysis.samples``, which
    ``--samples`` sets), each change confirmed at ``analysis.samples``; past
    ``analysis.advice_seconds`` no further part starts and the part under
    way stops: what was skipped is listed in ``budget``. The constants ``cm``
    are reused, not recomputed.

    Returns
    -------
    Advice or None
        ``steps`` (the suggestions as numbers, the most helpful first, each labelled
        proved, refuted or found; :func:`robustvt.output.text.advice.worded` writes
        them as the ``next`` sentences), ``sensitivity``, ``c_n_sensitivity``,
        ``certified_scale``, ``relaxations``, ``budget``.
    """
    fails = cm is not None and not cm.verdict.holds
    # a bound outside the region claims nothing: C_N's drivers are advised as C_M's are
    outside = cm is not None and cm.verdict.ultimate["inside"] is False
    if designed is not None and designed_verdict is None:
        designed_verdict = _check_verdict(designed)
    refuted = designed_verdict is not None and designed_verdict.refuted
    if not fails and infeasible is None and not refuted and not outside:
        return None
    if not fails and infeasible is None and designed_verdict is not None:
        # the study's gains pass; the designed ones do not, or the bound lies outside the
        # region (without a design, that goes on to C_N's drivers: no verdict to word)
        step = NextStep("designed", {"verdict": designed_verdict})
        return Advice(steps=(step,), designed=designed_verdict)
    alpha = study.gains.values().tolist() if cm is None else list(cm.gains)
    budget = Budget.of(study, progress)
    need = {"fails": fails, "outside": outside, "infeasible": infeasible is not None}
    m = _measure(study, cm, alpha, budget, need | {"settings": design_settings})
    none_works = infeasible is not None and not m.relaxations
    steps = _steps(
        m,
        alpha,
        designed_verdict,
        fails=fails,
        no_relaxation=none_works and "relaxations" not in budget.skipped,
    )
    return Advice(
        steps=steps,
        sensitivity=m.sensitivity,
        certified_scale=m.scale,
        relaxations=tuple(m.relaxations),
        designed=designed_verdict,
        c_n_sensitivity=m.c_n,
        budget=budget.to_dict(),
    )


def _check_verdict(designed: Design) -> GainsVerdict:
    """The design's independent check as the run's information on its gains: found or refuted."""
    c = designed.check
    return GainsVerdict(
        tuple(designed.gains),
        "found" if c.alpha_min_above_C_M else "refuted",
        "the design's independent check (fresh seed)",
        c.C_M,
        c.margin,
        "check",
    )
