"""Falsification: search a study's box on purpose for a world where the loop fails.

Random Monte Carlo finds the rare failing world only by luck. Here CMA-ES
(:mod:`robustvt.validation.cmaes`) searches the study's uncertainty box, its initial
states (pose, and the target's start through the state X in the region) and,
for a moving target, its speed and turn rate, for a world where the closed
loop (truth plant, quantization, law (17) as the study sets them) fails the
sweep's own test (:func:`robustvt.validation.montecarlo.trial_success`): the target is
lost, or the run neither converges nor keeps its steady-state band within
the predicted ultimate bound plus the quantization band. Every generation is
one batched :func:`robustvt.model.simulation.simulate` call.

The search follows a graded robustness (dimensionless, negative exactly on
a failure) so that near misses point the way:

- ``band``: (allowed - |band|) / allowed, the margin of the steady-state
  band (0 or more for a converged run);
- ``edge``: the smallest distance of the target's image to the image border
  over the run, over the half-size of the image (the margin to losing it);
- ``combined`` (default): the smaller of the two.

A lost target scores -1 - (the fraction of the run left when it was lost).

A failure found is written as a study file that replays it: the true
parameters as zero-width boxes, the initial state as a region of one point,
the target's speed and turn rate as numbers, and the study's predicted bound
pinned (``sweep.ultimate_bound``), so that ``robustvt sweep FILE --trials 1``
simulates that very world and counts 0 successes. What the search shows is
a counterexample or, without one, a nearest miss: "not broken within the
budget" is no proof of anything.

:func:`bracket` walks an axis (uncertainty scale, or gain scale) and sets
the least severe scale falsify breaks beside the most severe scale the
sampled analysis certifies (a probabilistic statement) and the most severe
scale a sound proof covers (when a prover is given).
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from robustvt import checks
from robustvt.analysis.constants import analyse
from robustvt.errors import InputError
from robustvt.files import atomic_path
from robustvt.results import BracketFinding, Constants, Prediction
from robustvt.seeds import Key, child_seed
from robustvt.study.schema import Study, load_study
from robustvt.study.space import Space
from robustvt.validation.cmaes import CMAES
from robustvt.validation.montecarlo import (
    _draw_trials,
    allowance,
    band_norm,
    cell_study,
    draw_key,
    failure_kind,
    simulate_worlds,
    world_seeds,
)

__all__ = [
    "AXES",
    "OBJECTIVES",
    "Bracket",
    "Falsification",
    "bracket",
    "bracket_counterexample",
    "check_axis",
    "counterexample_text",
    "falsify",
    "random_search",
    "replay",
    "write_counterexample",
]

OBJECTIVES = ("combined", "band", "edge")

#: Axes of the bracket, and whether a larger value is more severe.
AXES = {"uncertainty_scale": True, "gain_scale": False}


#: Cube coordinates of a Space that do not change a simulated world.
_ANALYSIS_ONLY = ("direction", "speed", "dA", "dB", "dC")

_LOST_FLOOR = -1.0


@dataclass(frozen=True)
class Falsification:
    """What a falsification found.

    Attributes
    ----------
    study : str
        The study's name.
    method : str
        'cma-es' or 'random' (the sweep's i.i.d. trials).
    objective : str
        The robustness the search followed.
    found : bool
        A failing world was found.
    simulations : int
        Simulations spent until the first failure (it included), or the budget.
    budget : int
    seconds : float
        Wall time, s, the prediction's analysis included.
    search_seconds : float
        Wall time of the search loop alone (each generation's asking, simulating,
        scoring and telling), s: the prediction and the optimiser's construction,
        once per search, are in ``seconds`` only.
    failure : str or None
        The failure's kind (see :data:`robustvt.validation.montecarlo.TRIAL_FAILURES`).
    robustness : float
        The lowest robustness seen: the counterexample's, or the nearest miss's.
    allowed_band : float
        The band a run may keep, px: predicted bound plus quantization band.
    bound : float or None
        The predicted ultimate bound that band includes, px.
    world : dict
        The counterexample (or nearest miss): ``errors`` (quantity.kind ->
        list), ``X`` (px), ``phi``, ``theta`` (rad), ``speed`` (cm/s),
        ``turn_rate`` (rad/s), ``u`` (its cube point).
    outcome : dict
        Its outcome: final error, band (px), converged, lost, t_lost (s),
        singular stops.
    generations, restarts : int
        CMA-ES generations and restarts (0 for random).
    seed : int
    counterexample : str or None
        Path of the replay study, once written.
    """

    study: str
    method: str
    objective: str
    found: bool
    simulations: int
    budget: int
    seconds: float
    search_seconds: float
    failure: str | None
    robustness: float
    allowed_band: float
    bound: float | None
    world: dict = field(repr=False)
    outcome: dict = field(repr=False)
    generations: int = 0
    restarts: int = 0
    seed: int = 0
    counterexample: str | None = None
    allowance: dict = field(default_factory=dict)

    @property
    def vacuous(self) -> bool:
        """Judged against a band not below the region's radius: 'not broken' says nothing."""
        return bool(self.allowance.get("vacuous", False))

    def to_dict(self) -> dict:
        """JSON-ready (a robustness never measured is None)."""
        out = asdict(self) | {"vacuous": self.vacuous}
        if not math.isfinite(out["robustness"]):
            out["robustness"] = None
        return out


# --- the worlds of search points -------------------------------------------------


class _Worlds:
    """The map from search points z in [0, 1]^k to trial worlds of a study.

    z holds the Space coordinates that change a simulated world (analysis-only
    and zero-width ones stay at 0.5), then the target's speed and turn rate
    where their ranges are not a single value.
    """

    def __init__(self, study: Study):
        self.study = study
        self.space = Space(study)
        region = study.region
        fixed = {n for n in ("x_i", "y_i", "d_x", "phi", "theta") if _point(getattr(region, n))}
        self.active = [
            j
            for j, name in enumerate(self.space.names)
            if name.split(".")[0].split("[")[0] not in _ANALYSIS_ONLY and name not in fixed
        ]
        target = study.target
        moving = target.motion == "circle"
        self.ranges = [
            (name, r)
            for name, r in (("speed", target.speed_range), ("turn_rate", target.turn_rate_range))
            if moving and r[1] > r[0]
        ]
        self.dim = len(self.active) + len(self.ranges)
        self.space.draw(1, child_seed(study.seed, Key.FALSIFY))  # raises on an empty box
        self.names = [self.space.names[j] for j in self.active] + [n for n, _ in self.ranges]

    def decode(self, z):
        """Samples (clipped into the region), speeds and turn rates of points z (n, k)."""
        z = np.atleast_2d(np.asarray(z, dtype=float))
        n = len(z)
        u = np.full((n, self.space.dim), 0.5)
        u[:, self.active] = z[:, : len(self.active)]
        target = self.study.target
        values = {"speed": np.full(n, target.speed_range[0])}
        values["turn_rate"] = np.full(n, target.turn_rate_range[0])
        for j, (name, (lo, hi)) in enumerate(self.ranges):
            values[name] = lo + (hi - lo) * z[:, len(self.active) + j]
        return self.space.decode(u, clip=True), values["speed"], values["turn_rate"]


def _point(r):
    return r is not None and r[0] == r[1]


class _Judge:
    """Simulates worlds and scores them: robustness (graded) and failure kind."""

    def __init__(self, study: Study, objective: str, prediction=None):
        if objective not in OBJECTIVES:
            raise InputError(
                f"objective: expected one of {', '.join(OBJECTIVES)}, got {objective!r}"
            )
        self.study = study
        self.objective = objective
        # the sweep's own test (montecarlo.allowance): a stated tolerance needs no analysis
        if study.sweep.tolerance is None and study.sweep.ultimate_bound is None:
            if not isinstance(prediction, Prediction):
                prediction = Prediction.of(prediction or _prediction(study))
        self.allowance = allowance(study, prediction)
        self.bound = self.allowance.bound
        self.allowed = self.allowance.band
        self.scale = self.allowed if self.allowed > 0 else study.simulation.tol
        self.half = 0.5 * np.asarray(study.nominal.image, dtype=float)

    def __call__(self, samples, speed, turn):
        """(robustness (n,), kinds (n,) object, outcomes) of the worlds."""
        study = self.study
        o = simulate_worlds(
            study, samples, speed, turn, seeds=world_seeds(study, len(samples)), record=False
        ).outcomes
        r_band = (self.allowed - band_norm(o.band)) / self.scale
        r_band = np.where(o.converged, np.maximum(r_band, 0.0), r_band)
        margin = self.half - o.reach  # every step's image, not only the recorded ones
        r_edge = np.minimum(margin[:, 0], margin[:, 1]) / self.half.min()
        rob = {"band": r_band, "edge": r_edge}.get(self.objective)
        if self.objective == "combined":
            rob = np.minimum(r_band, r_edge)
        duration = study.simulation.duration
        lost_score = _LOST_FLOOR - (1.0 - np.nan_to_num(o.t_lost) / duration)
        rob = np.where(o.lost, lost_score, rob)
        kinds = failure_kind(
            o.lost, o.converged, o.band, o.singular_stops, self.allowed, self.allowance.limit
        )
        # a failure by the sweep's test is negative whatever the objective
        rob = np.where(kinds != None, np.minimum(rob, -1e-12), np.maximum(rob, 0.0))  # noqa: E711
        return rob, kinds, o


_PREDICTIONS: dict = {}


def _prediction(study: Study) -> Constants:
    """The study's analysis (``sweep.analysis_samples`` samples), as its sweep makes it.

    Cached by the study's content: a bracket asks for it twice per scale.
    """
    key = study.model_dump_json()
    if key not in _PREDICTIONS:
        if len(_PREDICTIONS) > 64:
            _PREDICTIONS.clear()
        _PREDICTIONS[key], _ = analyse(study, samples=study.sweep.analysis_samples)
    return _PREDICTIONS[key]


def _world(worlds: _Worlds, samples, speed, turn, i, z=None) -> dict:
    one = samples.take(slice(i, i + 1))
    errors = worlds.space.errors(one.u)
    return {
        "errors": {f"{k[0]}.{k[1]}": np.asarray(v[0], float).tolist() for k, v in errors.items()},
        "X": one.X[0].tolist(),
        "phi": float(one.phi[0]),
        "theta": float(one.theta[0]),
        "speed": float(speed[i]),
        "turn_rate": float(turn[i]),
        "u": one.u[0].tolist(),
        "z": None if z is None else np.asarray(z, float).tolist(),
    }


def _outcome(o, i) -> dict:
    def f(x):
        x = float(x)
        return x if math.isfinite(x) else None

    return {
        "final_error": [f(x) for x in o.final_error[i]],
        "band": [f(x) for x in o.band[i]],
        "band_norm": f(band_norm(o.band[i])),
        "converged": bool(o.converged[i]),
        "lost": bool(o.lost[i]),
        "t_lost": f(o.t_lost[i]),
        "singular_stops": int(o.singular_stops[i]),
    }


#: Bytes one simulated world of a search holds at once (its outcomes and arrays, with margin).
BYTES_PER_WORLD = 4096


def _check_search(study, budget, seed, prediction, **batches) -> tuple[int, int | None]:
    """A search's arguments checked by name (robustvt.checks): (budget, seed).

    ``batches``: the worlds simulated together (popsize, runs, batch), each
    bounded by memory as a sweep's chunk is.
    """
    checks.instance(study, "study", Study, "Study (robustvt.study.schema.load_study)")
    budget = checks.count(budget, "budget")
    if prediction is not None:
        checks.instance(prediction, "prediction", Prediction | Constants, "Prediction or Constants")
    for name, value in batches.items():
        # CMA-ES needs two positive weights (mu_eff > 1, else c_mu = 0 divides): 4 worlds
        low = 4 if name == "popsize" else 1
        checks.count(value, name, low=low, bytes_each=BYTES_PER_WORLD, what="worlds at once")
    return budget, None if seed is None else checks.seed(seed)


def _check_budget(budget):
    checks.count(budget, "budget")


class _Tracker:
    """The search's bookkeeping: simulations spent, first failure, lowest robustness."""

    def __init__(self, worlds, judge, budget, progress):
        self.worlds, self.judge, self.budget, self.progress = worlds, judge, budget, progress
        self.spent = 0
        self.started = time.perf_counter()
        self.first = None  # (simulations, world, outcome, kind, robustness)
        self.best = (np.inf, None, None)

    def evaluate(self, samples, speed, turn, z=None):
        """Robustness of worlds (invalid ones +inf, not simulated), in order."""
        valid = self.worlds.space.valid(samples)
        index = np.flatnonzero(valid)[: self.budget - self.spent]
        rob = np.full(len(samples), np.inf)
        if index.size:
            sub = samples.take(index)
            r, kinds, o = self.judge(sub, speed[index], turn[index])
            rob[index] = r
            j = int(np.argmin(r))
            if r[j] < self.best[0]:
                zj = None if z is None else z[index[j]]
                world = _world(self.worlds, sub, speed[index], turn[index], j, zj)
                self.best = (float(r[j]), world, _outcome(o, j))
            failed = np.flatnonzero(kinds != None)  # noqa: E711
            if failed.size and self.first is None:
                k = int(failed[0])
                zk = None if z is None else z[index[k]]
                world = _world(self.worlds, sub, speed[index], turn[index], k, zk)
                self.first = (self.spent + k + 1, world, _outcome(o, k), kinds[k], float(r[k]))
            self.spent += index.size
            if self.progress is not None:
                self.progress(int(index.size), self.best[0])
        return rob

    @property
    def done(self):
        return self.first is not None or self.spent >= self.budget

    def result(self, study, method, objective, start, seed, generations=0, restarts=0):
        judge = self.judge
        if self.first is not None:
            sims, world, outcome, kind, rob = self.first
        else:
            sims, kind = self.spent, None
            rob, world, outcome = self.best
            rob = float(rob) if np.isfinite(rob) else float("nan")
        return Falsification(
            study=study.name,
            method=method,
            objective=objective,
            found=self.first is not None,
            simulations=int(sims),
            budget=int(self.budget),
            seconds=float(time.perf_counter() - start),
            search_seconds=float(time.perf_counter() - self.started),
            failure=kind,
            robustness=rob,
            allowed_band=float(judge.allowed),
            bound=None if judge.bound is None else float(judge.bound),
            world=world or {},
            outcome=outcome or {},
            generations=generations,
            restarts=restarts,
            seed=int(seed),
            allowance=judge.allowance.to_dict(),
        )


def _reflect(x):
    """Fold R onto [0, 1] by reflection at its ends: continuous, the identity on [0, 1].

    CMA-ES then runs unbounded and every point it asks for is a point of the box.
    """
    return 1.0 - np.abs(np.mod(x, 2.0) - 1.0)


class _Strategy:
    """One CMA-ES run with IPOP restarts (a fresh start, a doubled population)."""

    def __init__(self, k, popsize, seed, index):
        self.k, self.popsize, self.seed, self.index = k, popsize, seed, index
        self.restarts = -1
        self._start(np.full(k, 0.5))

    def _start(self, x0):
        self.restarts += 1
        self.rng = np.random.default_rng(
            child_seed(self.seed, Key.FALSIFY, self.index, self.restarts)
        )
        self.es = CMAES(x0, 0.3, self.popsize * 2**self.restarts, self.rng, tolfun=1e-6)

    def ask(self):
        if self.es.stop():
            self._start(self.rng.random(self.k))
        return _reflect(self.es.ask())

    def tell(self, values):
        self.es.tell(values)


def falsify(
    study: Study,
    *,
    budget: int = 2000,
    seed: int | None = None,
    objective: str = "combined",
    popsize: int = 256,
    runs: int = 1,
    prediction: Prediction | Constants | None = None,
    progress: Callable | None = None,
) -> Falsification:
    """Search the study's box with CMA-ES for a world where the loop fails.

    Parameters
    ----------
    study : Study
        The loop and its box as the study sets them (its sweep axes are not
        used; pass a cell of them, :func:`robustvt.validation.montecarlo.cell_study`).
    budget : int
        Most simulations to spend. Default 2000.
    seed : int, optional
        Root of the search's SeedSequence; default the study's seed.
    objective : {'combined', 'band', 'edge'}
        The graded robustness to minimise (module docstring).
    popsize : int
        Population of each CMA-ES run, >= 4 (doubled at each of its restarts). Default
        256: one generation is a batch that keeps most of the simulator's
        speed, and 2000 simulations are 8 generations. On ``paper_static`` one
        run of 256 broke 4, 13 and 15 of the seeds 0-15 at uncertainty scales
        0.6, 0.71 and 0.84, and 8 runs of 32 broke 7, 8 and 15
        (``python benchmarks/falsify.py --layouts 8x32,1x256``).
    runs : int
        Independent CMA-ES runs stepped together: every generation of all of
        them is one simulate call. Default 1.
    prediction : Prediction or Constants, optional
        The study's analysis (:func:`robustvt.analysis.constants.analyse`) if made
        already; its ``ultimate_bound`` sets the allowed band. Default: made
        here with ``sweep.analysis_samples`` samples, as a sweep makes it.
    progress : callable, optional
        Called ``progress(simulations, lowest_robustness)`` after each generation.

    Returns
    -------
    Falsification
        Stops at the first failure (the generation it is in is finished, but
        only simulations until it count).
    """
    budget, seed = _check_search(study, budget, seed, prediction, popsize=popsize, runs=runs)
    checks.count(popsize * runs, "popsize", bytes_each=BYTES_PER_WORLD, what="worlds at once")
    seed = study.seed if seed is None else seed
    start = time.perf_counter()
    worlds = _Worlds(study)
    judge = _Judge(study, objective, prediction)
    k = max(worlds.dim, 2)  # CMA-ES wants 2 coordinates; a padded one changes nothing
    strategies = [_Strategy(k, popsize, seed, i) for i in range(runs)]
    track = _Tracker(worlds, judge, int(budget), progress)  # the search's clock starts here
    generations = stalled = 0
    while not track.done:
        asked = [s.ask() for s in strategies]
        Z = np.concatenate(asked)[:, : worlds.dim]
        samples, speed, turn = worlds.decode(Z)
        rob = track.evaluate(samples, speed, turn, Z)
        generations += 1
        if track.done:
            break
        stalled = stalled + 1 if np.all(np.isinf(rob)) else 0
        if stalled >= 20:
            raise InputError("region: no valid state found near the search's points")
        # invalid points (outside the image, singular) rank last, finitely
        finite = rob[np.isfinite(rob)]
        rob = np.where(np.isfinite(rob), rob, float(finite.max()) + 1.0 if finite.size else 10.0)
        first = 0
        for s, points in zip(strategies, asked, strict=True):
            s.tell(rob[first : first + len(points)])
            first += len(points)
    restarts = sum(s.restarts for s in strategies)
    return track.result(study, "cma-es", objective, start, seed, generations, restarts)


def random_search(
    study: Study,
    *,
    budget: int = 2000,
    seed: int | None = None,
    objective: str = "combined",
    batch: int = 250,
    prediction: Prediction | Constants | None = None,
    progress: Callable | None = None,
) -> Falsification:
    """The same question by i.i.d. sampling: the sweep's own trials, in batches.

    With ``seed`` the study's seed, trial i is the trial i that ``robustvt
    sweep`` of the study (without axes) would simulate. Parameters as
    :func:`falsify`; ``batch`` trials per simulate call.
    """
    budget, seed = _check_search(study, budget, seed, prediction, batch=batch)
    seed = study.seed if seed is None else seed
    start = time.perf_counter()
    worlds = _Worlds(study)
    judge = _Judge(study, objective, prediction)
    track = _Tracker(worlds, judge, int(budget), progress)
    key, first = draw_key({}), 0
    while not track.done:
        count = min(batch, budget - track.spent)
        samples, speed, turn = _draw_trials(study, key, first, count, seed)
        track.evaluate(samples, speed, turn)
        first += count
    return track.result(study, "random", objective, start, seed)


# --- counterexamples -------------------------------------------------------------


def _toml(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | np.integer):
        return str(int(value))
    if isinstance(value, float | np.floating):
        if not math.isfinite(value):
            raise InputError(f"counterexample: a value is not finite ({value})")
        return repr(float(value))
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{k} = {_toml(v)}" for k, v in value.items()) + " }"
    raise TypeError(f"no TOML for {type(value).__name__}")


def counterexample_text(study: Study, result: Falsification, words=None) -> str:
    """The study file that replays ``result``'s world (a failure or a nearest miss).

    ``words(study_name, result)`` gives its comment lines and its ``description``
    (:func:`robustvt.output.text.falsify.counterexample_words`); default none and ''.
    """
    if not result.world:
        raise InputError("counterexample: the search simulated no world")
    w, data = result.world, study.model_dump(mode="json")
    comments, description = ([], "") if words is None else words(study.name, result)
    head = [
        *comments,
        f"name = {_toml(study.name + '_counterexample')}",
        f"description = {_toml(description)}",
        f"seed = {study.seed}",
        "",
    ]
    sections = {"nominal": data["nominal"], "gains": {"alpha": list(study.gains.values())}}
    quantities: dict[str, dict] = {}
    for key, values in w["errors"].items():
        name, kind = key.split(".")
        values = [float(v) for v in values]
        interval = [values[0], values[0]] if len(values) == 1 else [[v, v] for v in values]
        quantities.setdefault(name, {})[kind] = interval
    sections["uncertainty"] = {"scale": 1.0, **quantities}
    X, phi, theta = w["X"], w["phi"], w["theta"]
    sections["region"] = {
        "x_i": [X[0], X[0]],
        "y_i": [X[1], X[1]],
        "d_x": [X[2], X[2]],
        "phi": [phi, phi],
        "theta": [theta, theta],
    }
    target = dict(data["target"])
    if target["motion"] == "circle":
        target |= {"speed": w["speed"], "turn_rate": w["turn_rate"]}
    sections["target"] = target
    sections["quantizer"] = {k: v for k, v in data["quantizer"].items() if v is not None}
    sections["simulation"] = data["simulation"]
    # the robot the world ran on: a latency range ran at its largest (simulate_worlds)
    sections["robot"] = data["robot"] | {"latency": study.robot.latency_max}
    sections["sweep"] = {
        "trials": 1,
        "chunk": 1,
        "quantization_band": study.sweep.quantization_band,
        "analysis_samples": study.sweep.analysis_samples,
        "record_every": study.sweep.record_every,
    }
    if study.sweep.tolerance is not None:  # the same test replays: the stated band
        sections["sweep"]["tolerance"] = float(study.sweep.tolerance)
    else:
        sections["sweep"]["ultimate_bound"] = 0.0 if result.bound is None else float(result.bound)
    lines = list(head)
    for section, values in sections.items():
        lines.append(f"[{section}]")
        lines += [f"{k} = {_toml(v)}" for k, v in values.items()]
        lines.append("")
    text = "\n".join(lines)
    load_study(text)  # what is written must load
    return text


def replay(path_or_text, *, record=True):
    """Simulate a counterexample study's one world as its sweep would (trial 0).

    Returns ``(result, kind)``: the SimulationResult and the failure kind
    (None for a success) by the sweep's test.
    """
    study = load_study(path_or_text)
    samples, speed, turn = _draw_trials(study, draw_key({}), 0, 1, study.seed)
    result = simulate_worlds(
        study, samples, speed, turn, seeds=world_seeds(study, 1), record=record
    )
    pred = None
    if study.sweep.tolerance is None and study.sweep.ultimate_bound is None:
        pred = Prediction.of(_prediction(study))
    allow = allowance(study, pred)
    o = result.outcomes
    kind = failure_kind(o.lost, o.converged, o.band, o.singular_stops, allow.band, allow.limit)[0]
    return result, kind


def write_counterexample(study: Study, result: Falsification, out, words=None) -> Falsification:
    """Write ``counterexample.toml`` in ``out`` (its figure: :mod:`robustvt.output.figures`).

    Without a failure, the nearest miss goes to ``nearest_miss.toml``; ``words`` as
    for :func:`counterexample_text`.
    Returns the result with ``counterexample`` set to the study file's path
    (a failure only).
    """
    from dataclasses import replace

    path = Path(out) / f"{counterexample_stem(result)}.toml"
    with atomic_path(path) as tmp:
        tmp.write_text(counterexample_text(study, result, words))
    return replace(result, counterexample=str(path)) if result.found else result


def counterexample_stem(result: Falsification) -> str:
    """``counterexample`` for a failure, ``nearest_miss`` without one."""
    return "counterexample" if result.found else "nearest_miss"


def bracket_counterexample(study: Study, result: Bracket) -> tuple[Study, Falsification] | None:
    """The counterexample at the bracket's least severe broken scale, with the study of that
    scale; None where nothing broke."""
    if result.counterexample is None:
        return None
    return cell_study(study, {result.axis: result.broken[1]})[0], _falsification(
        result.counterexample
    )


# --- the bracket -------------------------------------------------------------------


@dataclass(frozen=True)
class Bracket:
    """What is proved, certified, not broken and broken along one axis.

    Scales are the axis's factor on the study (``uncertainty_scale``
    multiplies every half-width; ``gain_scale`` the gains); ``severe_up``
    says whether a larger scale is the harder case. Each boundary is a pair
    (the most severe scale that passed, the least severe that did not) of
    the scales tried; None where no scale tried passed (or failed).

    Attributes
    ----------
    axis : str
    severe_up : bool
    low, high : float
        The range searched.
    budget : int
        Simulations of each falsification.
    broken : tuple
        (most severe scale not broken, least severe scale broken).
    certified : tuple
        (most severe scale certified, least severe not), by the sampled
        analysis: a statement with the study's confidence, not a proof.
    proved : dict or None
        Per condition ('theorem1', 'decay'): (most severe proved, least severe
        not); None when no prover was given ("not computed").
    trials : list of dict
        Every scale tried: what falsify, the analysis and the prover said.
    findings : list of BracketFinding
        Where the claims and falsify disagree, as numbers
        (:func:`robustvt.output.text.falsify.finding_lines` words them).
    counterexample : dict or None
        The falsification at the least severe broken scale.
    allowance : dict
        The band each scale was judged by (:func:`_allowance_summary`): one band
        at every scale (a stated ``sweep.tolerance``) makes the bracket a
        measurement of the loop; a band that changes along the axis moves the
        boundary to where the band changes.
    """

    axis: str
    severe_up: bool
    low: float
    high: float
    budget: int
    broken: tuple
    certified: tuple
    proved: dict | None
    trials: list = field(repr=False)
    findings: list
    counterexample: dict | None = field(default=None, repr=False)
    allowance: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """JSON-ready; the findings as records (``bracket.json`` holds them in words:
        :func:`robustvt.pipeline.write_bracket`)."""
        return asdict(self)


def check_axis(study: Study, axis: str) -> None:
    """Raise ValueError (one line) unless the study can be moved along ``axis``."""
    if axis not in AXES:
        raise InputError(f"axis: expected one of {', '.join(AXES)}, got {axis!r}")
    if axis == "uncertainty_scale" and not study.uncertainty.quantities():
        raise InputError(f"axis: {study.name} has no [uncertainty] for uncertainty_scale to scale")


def _boundary(passes, low, high, steps, severe_up):
    """Bisect [low, high] for where ``passes(scale)`` turns False, toward the severe end.

    Returns (most severe passing scale tried, least severe failing one). A
    geometric midpoint where both ends are positive, else the arithmetic.
    """
    mild, severe = (low, high) if severe_up else (high, low)
    if passes(severe):
        return severe, None
    if not passes(mild):
        return None, mild
    good, bad = mild, severe
    for _ in range(steps):
        mid = math.sqrt(good * bad) if good > 0 and bad > 0 else 0.5 * (good + bad)
        if passes(mid):
            good = mid
        else:
            bad = mid
    return good, bad


def _on_grid(passes, grid, severe_up):
    """Every scale of ``grid`` tried: (most severe passing, least severe failing).

    The pair brackets the boundary when the claim is monotone on the grid.
    """
    good = [g for g in grid if passes(g)]
    bad = [g for g in grid if g not in good]
    pick_good, pick_bad = (max, min) if severe_up else (min, max)
    return (pick_good(good) if good else None, pick_bad(bad) if bad else None)


def _more_severe(a, b, severe_up):
    """a is at least as severe as b."""
    return a >= b if severe_up else a <= b


@dataclass
class _Probe:
    """The evaluations of a bracket at each scale, each made once and kept in ``trials``:
    falsify, the sampled analysis (its prediction) and the proof."""

    study: Study
    axis: str
    budget: int
    seed: int | None
    objective: str
    prove: Callable | None
    say: Callable
    known: dict
    trials: dict[float, dict] = field(default_factory=dict)

    def entry(self, scale) -> dict:
        return self.trials.setdefault(scale, {"scale": scale})

    def at(self, scale) -> Study:
        return cell_study(self.study, {self.axis: scale})[0]

    def predicted(self, scale) -> Prediction:
        if scale not in self.known:
            self.say(f"analysis at {self.axis} {scale:.4g}")
            self.known[scale] = Prediction.of(_prediction(self.at(scale)))
        return self.known[scale]

    def not_broken(self, scale) -> bool:
        e = self.entry(scale)
        if "falsify" not in e:
            self.say(f"falsify at {self.axis} {scale:.4g}")
            cs = self.at(scale)
            judged = cs.sweep.ultimate_bound is not None or cs.sweep.tolerance is not None
            pred = None if judged else self.predicted(scale)
            r = falsify(
                cs, budget=self.budget, seed=self.seed, objective=self.objective, prediction=pred
            )
            e["falsify"] = r.to_dict()
            e["allowance"] = r.allowance
        return not e["falsify"]["found"]

    def certified(self, scale) -> bool:
        e = self.entry(scale)
        if "certified" not in e:
            found = self.predicted(scale)
            e["certified"] = found.certified
            e["C_M"], e["margin"] = found.C_M, found.margin
        return e["certified"]

    def proved(self, condition) -> Callable:
        def test(scale):
            e = self.entry(scale)
            if "proved" not in e:
                self.say(f"proof at {self.axis} {scale:.4g}")
                e["proved"] = dict(self.prove(self.at(scale)))
            return e["proved"].get(condition) == "proved"

        return test


def bracket(
    study: Study,
    *,
    axis: str | None = None,
    low: float | None = None,
    high: float | None = None,
    steps: int = 4,
    budget: int = 400,
    seed: int | None = None,
    objective: str = "combined",
    prove: Callable | None = None,
    grid=None,
    predictions: dict | None = None,
    progress: Callable | None = None,
) -> Bracket:
    """The bracket along ``axis``: proved, certified with confidence, not broken, broken.

    Parameters
    ----------
    study : Study
    axis : {'uncertainty_scale', 'gain_scale'}, optional
        Default: gain scale for a moving target, uncertainty scale otherwise.
    low, high : float, optional
        The range of scales; default [0.25, 4] (uncertainty) and [0.25, 8] (gains).
    steps : int
        Bisection steps after the two ends, per boundary. Default 4.
    budget : int
        Simulations of each falsification. Default 400.
    seed : int, optional
        Falsification seed (the same at every scale); default the study's.
    objective : str
        Falsification objective.
    prove : callable, optional
        ``prove(study) -> {'theorem1': status, 'decay': status}``, status one
        of 'proved', 'refuted', 'undecided'; without it nothing is proved
        ("not computed").
    grid : sequence of float, optional
        Scales to try, all of them, instead of the bisection (``robustvt run``
        uses its sweep's: their analyses are made already).
    predictions : dict, optional
        Scale -> the :class:`robustvt.results.Prediction` at that scale, if made
        already (a sweep's).
    progress : callable, optional
        Called with a line of text before each evaluation.
    """
    axis = axis or ("gain_scale" if study.target.motion == "circle" else "uncertainty_scale")
    check_axis(study, axis)
    severe_up = AXES[axis]
    grid, low, high = _bracket_range(axis, low, high, grid, steps)
    _check_budget(budget)
    say = progress or (lambda text: None)
    probe = _Probe(study, axis, budget, seed, objective, prove, say, dict(predictions or {}))

    def walk(passes):
        if grid is None:
            return _boundary(passes, low, high, steps, severe_up)
        return _on_grid(passes, grid, severe_up)

    broken = walk(probe.not_broken)
    cert = walk(probe.certified)
    proofs = None
    if prove is not None:
        proofs = {c: walk(probe.proved(c)) for c in ("theorem1", "decay")}
    trials, first_broken = probe.trials, broken[1]
    findings = _bracket_findings(axis, trials, proofs, first_broken, severe_up)
    return Bracket(
        axis=axis,
        severe_up=severe_up,
        low=low,
        high=high,
        budget=int(budget),
        broken=broken,
        certified=cert,
        proved=proofs,
        trials=sorted(trials.values(), key=lambda e: e["scale"]),
        findings=list(dict.fromkeys(findings)),
        counterexample=trials[first_broken]["falsify"] if first_broken is not None else None,
        allowance=_allowance_summary(trials),
    )


def _bracket_range(axis, low, high, grid, steps):
    """The bracket's scales checked: (sorted grid or None, low, high)."""
    default = (0.25, 4.0) if axis == "uncertainty_scale" else (0.25, 8.0)
    if grid is not None:
        grid = sorted(float(g) for g in grid)
        if not grid:
            raise InputError("grid: no scale to try")
        low, high = grid[0], grid[-1]
    low = default[0] if low is None else float(low)
    high = default[1] if high is None else float(high)
    if not (math.isfinite(low) and math.isfinite(high)) or not 0 <= low <= high:
        raise InputError(f"range: expected 0 <= low < high, got [{low}, {high}]")
    if axis == "gain_scale" and low <= 0:
        raise InputError(f"range: a gain scale must be > 0, got low = {low}")
    if not isinstance(steps, int) or steps < 0:
        raise InputError(f"steps: must be an integer >= 0, got {steps!r}")
    return grid, low, high


def _allowance_summary(trials) -> dict:
    """The bands falsify judged each scale by: ``scales`` (scale -> band px, source,
    vacuous), ``same`` (one band at every scale: the bracket measures the loop),
    ``vacuous`` (the scales whose band is not below the region's radius)."""
    scales = {
        e["scale"]: {k: e["allowance"][k] for k in ("band", "source", "vacuous")}
        for e in trials.values()
        if e.get("allowance")
    }
    bands = {(a["band"], a["source"]) for a in scales.values()}
    return {
        "scales": [{"scale": k, **v} for k, v in sorted(scales.items())],
        "same": len(bands) <= 1,
        "vacuous": [k for k, v in sorted(scales.items()) if v["vacuous"]],
    }


def _bracket_findings(axis, trials, proofs, first_broken, severe_up) -> list[BracketFinding]:
    """A certified or proved scale that falsify breaks, and a proof beyond the break (none
    where nothing broke)."""
    if first_broken is None:
        return []
    findings = []
    for e in trials.values():
        broke = e.get("falsify", {}).get("found")
        failure = e["falsify"]["failure"] if broke else None
        if broke and e.get("certified"):
            findings.append(BracketFinding("certified_broken", axis, e["scale"], failure=failure))
        for condition, status in (e.get("proved") or {}).items():
            if status == "proved" and broke:
                findings.append(
                    BracketFinding("proved_broken", axis, e["scale"], condition, failure)
                )
    for condition, (good, _) in (proofs or {}).items():
        if good is not None and _more_severe(good, first_broken, severe_up):
            findings.append(
                BracketFinding("proved_beyond", axis, good, condition, broken=first_broken)
            )
    return findings


def _falsification(data: dict) -> Falsification:
    """A Falsification back from its dict."""
    data = dict(data)
    data.pop("vacuous", None)  # a property
    if data.get("robustness") is None:
        data["robustness"] = float("nan")
    return Falsification(**data)
