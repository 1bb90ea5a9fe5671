"""A study's robustness constants and their verdict: :func:`analyse`.

C_M, C_M^sym and C_N of a study for its gains: sampled (:mod:`.statistics`'s
certificate), raised by worst-case search (:mod:`.search`, lower bounds), the
worst case re-evaluated through the truth plant (:mod:`.worst_case`), and with
``prove`` bounded from above soundly (:mod:`.bounds`), over the latency's delay
box where there is one (:mod:`robustvt.analysis.latency`). The verdict then reads proved,
refuted or undecided (:class:`robustvt.results.Verdict`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from robustvt import checks
from robustvt.analysis.deficit import deficit_terms
from robustvt.analysis.region import continuous_scope, guard_distance, inner_radius
from robustvt.analysis.search import KINDS, estimate, local_searches
from robustvt.analysis.statistics import evt_estimate, order_statistic_eps, samples_needed
from robustvt.analysis.worst_case import plant_deficit, worst_case
from robustvt.model import parameters
from robustvt.results import (
    Certificate,
    Constants,
    EvtEstimate,
    LatencyBox,
    ProofRecord,
    Scope,
    Verdict,
    WorstCase,
)
from robustvt.seeds import Key, child_seed
from robustvt.study.schema import BYTES_PER_ANALYSIS_SAMPLE, Study
from robustvt.study.space import Space

__all__ = [
    "analyse",
    "continuous_scope",
    "guard_distance",
    "inner_radius",
    "verdict",
]


def verdict(
    alpha,
    C_M: float,
    C_N: float,
    *,
    C_M_upper: float | None = None,
    C_N_upper: float | None = None,
    excess: float | None = None,
    excess_upper: float | None = None,
    radius: float | None = None,
    proof_run: bool = False,
    delay_box: str | None = None,
    scope: Scope | None = None,
) -> Verdict:
    """Theorem 1's condition and the direct decay condition: proved, refuted or undecided.

    Parameters
    ----------
    alpha : array_like, shape (3,)
        Gains, 1/s.
    C_M, C_N : float
        Best values found (lower bounds of the suprema).
    C_M_upper, C_N_upper : float, optional
        Sound upper bounds (from :mod:`robustvt.bounds`); without them nothing is proved.
    excess, excess_upper : float, optional
        Best value found and sound upper bound of the Lyapunov excess
        sup Xe' (M - diag(alpha)) Xe / |Xe|^2.
    radius : float, optional
        The largest ball |Xe| <= radius inside the region (:func:`inner_radius`), px.
    proof_run : bool
        Whether a proof was attempted (an upper bound of None then means none was found).
    delay_box : {'proved', 'found'} or None
        With latency, what the delay box rests on.
    scope : Scope, optional
        What the proof covers (:func:`continuous_scope`).

    Returns
    -------
    Verdict
    """
    return Verdict(
        alpha_min=float(np.min(alpha)),
        C_M=C_M,
        C_N=C_N,
        C_M_upper=C_M_upper,
        C_N_upper=C_N_upper,
        excess=excess,
        excess_upper=excess_upper,
        invariant_radius=radius,
        proof_run=bool(proof_run),
        delay_box=delay_box,
        scope=scope,
    )


@dataclass(frozen=True)
class _Settings:
    """One analysis' settings, checked: samples, seed, certificate and proof budget."""

    samples: int
    seed: int
    eps: float
    beta: float
    prove: bool
    time_limit: float | None
    gap: float
    evaluations: int | None
    decide: bool = False


def _settings(study, samples, seed, eps, beta, prove, time_limit, gap, evaluations) -> _Settings:
    a = study.analysis
    # as the command line and a study's [analysis] check them: one line naming the argument
    n = a.samples
    if samples is not None:
        n = checks.count(samples, "samples", low=10, bytes_each=BYTES_PER_ANALYSIS_SAMPLE)
    seed = study.seed if seed is None else checks.seed(seed)
    eps = a.eps if eps is None else checks.probability(eps, "eps")
    beta = a.beta if beta is None else checks.probability(beta, "beta")
    if time_limit is not None:
        time_limit = checks.time_limit(time_limit)
    # a gap asked for closes each gap in turn; else the verdicts are decided first
    decide = gap is None
    gap = a.prove_gap if gap is None else float(checks.gap(gap))
    if evaluations is not None:
        evaluations = checks.count(evaluations, "evaluations", high=checks.MAX_BOXES)
    if prove and evaluations is None and time_limit is None:
        evaluations = a.prove_boxes
    return _Settings(
        samples=n,
        seed=seed,
        eps=eps,
        beta=beta,
        prove=bool(prove),
        time_limit=time_limit,
        gap=gap,
        evaluations=evaluations,
        decide=decide,
    )


def analyse(
    study,
    *,
    alpha=None,
    samples=None,
    seed=None,
    eps=None,
    beta=None,
    progress=None,
    prove=False,
    time_limit=None,
    gap=None,
    evaluations=None,
    proof_progress=None,
    sampled=False,
):
    """C_M, C_M^sym and C_N of a study for its gains, with certificate and worst case.

    Parameters
    ----------
    study : Study
    alpha : array_like, shape (3,), optional
        Gains overriding the study's, 1/s.
    samples, seed : int, optional
        Override ``analysis.samples`` and the study's seed.
    eps, beta : float, optional
        Override ``analysis.eps`` and ``analysis.beta``.
    progress : tqdm-like, optional
        Anything with ``update(n)`` and a writable ``total``.
    prove : bool
        Also bound every supremum from above, soundly (:mod:`robustvt.bounds`),
        and search the Lyapunov excess too; default False. With
        ``robot.latency`` > 0 the delay box is first proved self-consistent
        (:func:`robustvt.latency.prove_rate`, up to 10 times ``evaluations``
        boxes per supremum, each search stopping at its trial rate); where that
        fails the box is found and the constants are not proved (no proof over
        a found box).
    time_limit : float, optional
        The whole proof's time limit, s: with latency the rate proof of the delay box
        takes at most half of it, the four suprema share what is left; default none.
    gap : float, optional
        Target relative gap of each supremum. Default: the verdicts are decided
        first (each supremum a verdict needs searched against its threshold,
        :func:`robustvt.analysis.bounds.decide_verdicts`), then what is left of the
        budget closes the gaps to ``analysis.prove_gap``. Given: each gap is
        closed in turn, the budget shared evenly (the gap mode).
    evaluations : int, optional
        Boxes bounded at most per supremum; default ``analysis.prove_boxes``
        without a time limit, none with one. A budget of boxes gives the same
        result on any machine; a time limit does not.
    proof_progress : callable, optional
        Called as proof_progress(kind, lower, upper, boxes, boxes_left).
    sampled : bool
        With ``prove``, also prove the sampled, quantized loop's band
        (:func:`robustvt.analysis.sampled.prove_sampled`: the same boxes per
        supremum; with a time limit, the constants' proof takes half of it, or all
        of it until their gaps close with ``gap`` given, and the sampled proof what
        is left); default False.

    Returns
    -------
    Constants
        The constants found (and proved, with ``prove``) and their verdict;
        ``to_dict()`` is the JSON of ``robustvt cm``.
    values : ndarray
        The sampled ratios Xe' M Xe / |Xe|^2.
    """
    checks.instance(study, "study", Study, "Study (robustvt.study.schema.load_study)")
    given, alpha = study, _gains_of(study, alpha)
    cfg = _settings(study, samples, seed, eps, beta, prove, time_limit, gap, evaluations)
    started = time.perf_counter()  # --time-limit covers the whole proof, the box's included
    study, latency = _latency(study, alpha, cfg, proof_progress)
    # a box that rests on a rate found admits no proof of the constants: the values found
    prove_constants = cfg.prove and (latency is None or latency.box == "proved")
    space = Space(study)
    found, values = _found(space, alpha, cfg, latency, progress)
    sampled = sampled and cfg.prove
    if prove_constants:
        # with the sampled loop's proof after it, half of what is left (it takes the rest);
        # the gaps asked for (--gap) all of it: their search stops once they are closed
        share = 0.5 if sampled and cfg.decide else 1.0
        found |= _proved_within(space, alpha, found, cfg, started, proof_progress, share)
    if sampled:
        found["sampled"] = _sampled(given, alpha, _left(cfg, started), proof_progress)
    v = _verdict_of(space, alpha, found, proof_run=prove_constants, latency=latency)
    return Constants(**found, verdict=v), values


def _gains_of(study, alpha) -> np.ndarray:
    """The gains asked (a named set or three numbers, checked), else the study's, 1/s."""
    if alpha is None:
        return study.gains.values()
    return parameters.gains(alpha) if isinstance(alpha, str) else checks.gains(alpha)


def _sampled(study, alpha, cfg: _Settings, progress):
    """The sampled, quantized loop's band proved with the constants' budget per supremum."""
    from robustvt.analysis.sampled import SampledSettings, prove_sampled

    budget = SampledSettings(cfg.evaluations, cfg.time_limit, cfg.gap)
    return prove_sampled(study, alpha, budget, seed=cfg.seed, progress=progress)


def _proved_within(
    space: Space, alpha, found: dict, cfg: _Settings, started, progress, share: float = 1.0
) -> dict:
    """:func:`_proved` within ``share`` of what the delay box's proof left of the time
    limit; the proof record keeps the whole limit and the constants' share of it."""
    out = _proved(space, alpha, found, _left(cfg, started, share), progress)
    if cfg.time_limit is not None:
        left = out["proof"].time_limit
        out["proof"] = replace(out["proof"], time_limit=cfg.time_limit, time_limit_constants=left)
    return out


def _verdict_of(space: Space, alpha, found: dict, *, proof_run: bool, latency) -> Verdict:
    """Theorem 1's verdict on the constants found (and proved), with what the proof covers."""
    radius = inner_radius(space)
    return verdict(
        alpha,
        found["C_M"],
        found["C_N"],
        C_M_upper=found.get("C_M_upper"),
        C_N_upper=found.get("C_N_upper"),
        excess=found["excess"],
        excess_upper=found.get("excess_upper"),
        radius=radius,
        proof_run=proof_run,
        delay_box=None if latency is None else latency.box,
        scope=continuous_scope(space.study, latency, radius),
    )


def _left(cfg: _Settings, started: float, share: float = 1.0) -> _Settings:
    """The settings with ``share`` of what is left of the time limit since ``started``."""
    if cfg.time_limit is None:
        return cfg
    left = cfg.time_limit - (time.perf_counter() - started)
    return replace(cfg, time_limit=max(share * left, 1e-3))


def _latency(study, alpha, cfg: _Settings, progress):
    """The study with its latency as a delay box (proved where a proof is asked), and the box."""
    from robustvt.analysis.latency import with_latency

    # the camera latency as a bounded measurement error: the study's delay box, proved
    # self-consistent where a proof is asked (the constants, found and proved, over it)
    boxes = None if cfg.evaluations is None else RATE_BOXES_PER_BOX * cfg.evaluations
    study, info = with_latency(
        study, alpha, seed=cfg.seed, prove=cfg.prove,
        time_limit=None if cfg.time_limit is None else 0.5 * cfg.time_limit,
        progress=progress, evaluations=boxes,
    )  # fmt: skip
    return study, None if info is None else LatencyBox.of(info)


def _found(space: Space, alpha, cfg: _Settings, latency, progress) -> tuple[dict, np.ndarray]:
    """The constants found: samples, the search from the worst, and what they rest on."""
    a = space.study.analysis
    kinds = (*KINDS, "excess") if cfg.prove else KINDS
    if progress is not None:
        progress.total = cfg.samples + local_searches(a.starts, kinds)
    tick = None if progress is None else progress.update
    drawn = space.draw(cfg.samples, child_seed(cfg.seed, Key.ANALYSIS_SAMPLES), progress=tick)
    est = estimate(
        space,
        drawn,
        alpha,
        starts=a.starts,
        seed=child_seed(cfg.seed, Key.ANALYSIS_SEARCH),
        progress=None if tick is None else lambda: tick(1),
        kinds=kinds,
    )
    excess = est.refined.get("excess")
    if excess is None:
        excess = float(deficit_terms(drawn, space.nominal, space.xbar).excess(alpha).max())
    C_M, C_N = est.refined["ratio"], est.refined["c_norm"]
    worst = worst_case(space, est.worst_u["ratio"], alpha)
    worst["plant_check"] = plant_deficit(worst, alpha, space)
    found = dict(
        study=space.study.name,
        gains=tuple(float(x) for x in alpha),
        samples=cfg.samples,
        seed=cfg.seed,
        dimension=space.dim,
        coordinates=tuple(space.names),
        C_M=C_M,
        C_M_sampled=est.sampled["ratio"],
        C_M_sym=est.refined["sym"],
        C_M_sym_sampled=est.sampled["sym"],
        C_N=C_N,
        C_N_sampled=est.sampled["c_norm"],
        refinement_gain=C_M / est.sampled["ratio"] - 1 if est.sampled["ratio"] > 0 else None,
        certificate=Certificate(
            eps=order_statistic_eps(cfg.samples, cfg.beta),
            beta=cfg.beta,
            requested_eps=cfg.eps,
            samples_needed=samples_needed(cfg.eps, cfg.beta),
            samples=cfg.samples,
        ),
        worst_case=WorstCase(**worst),
        worst_case_C_N=(
            WorstCase(**worst_case(space, est.worst_u["c_norm"], alpha)) if C_N > 0 else None
        ),
        evt_estimate=EvtEstimate.of(evt_estimate(est.values["ratio"], a.blocks)),
        excess=excess,
        latency=latency,
    )
    return found, est.values["ratio"]


def _proved(space: Space, alpha, found: dict, cfg: _Settings, progress) -> dict:
    """The sound upper bounds of the four suprema, and the proof's lower bounds and record."""
    from robustvt.analysis.bounds import finite_or_none
    from robustvt.analysis.bounds import prove as prove_bounds

    lowers = {k: found[name] for k, name in PROVED.items()}
    proof = prove_bounds(
        space,
        alpha,
        lowers,
        time_limit=np.inf if cfg.time_limit is None else float(cfg.time_limit),
        gap=cfg.gap,
        evaluations=cfg.evaluations,
        progress=progress,
        decide=cfg.decide,
        radius=inner_radius(space),
    )
    out = {}
    for kind, name in PROVED.items():
        # the branch and bound may find better points than the search: its lower bounds;
        # an infinite upper bound is no bound: None, "not proved"
        out[name] = proof[kind].lower
        out[f"{name}_upper"] = finite_or_none(proof[kind].upper)
    world = _witness_world(space, alpha, proof["ratio"])
    if world is not None:  # the worst case is the point that reached C_M: a world to replay
        out["worst_case"] = WorstCase(**world)
    return out | {
        "gap": finite_or_none(proof["ratio"].gap),
        "proof": ProofRecord(
            method=proof["ratio"].method,
            boxes=sum(b.boxes for b in proof.values()),
            seconds=sum(b.seconds for b in proof.values()),
            time_limit=cfg.time_limit,
            evaluations=cfg.evaluations,
            target_gap=proof["ratio"].target_gap,
            reached=all(b.reached for b in proof.values()),
            suprema={kind: b.to_dict() for kind, b in proof.items()},
            mode="decide, then tighten" if cfg.decide else "close each gap",
        ),
    }


def _witness_world(space: Space, alpha, bound) -> dict | None:
    """The world of the point where the branch and bound found its C_M, None where none."""
    from robustvt.analysis.bounds import Problem

    if bound.witness is None:
        return None
    problem = Problem(space, alpha, "ratio")
    z = np.array([[bound.witness["point"][n] for n in problem.names]])
    world = worst_case(space, problem.cube(z, np.array([bound.witness["face"]])), alpha)
    world["plant_check"] = plant_deficit(world, alpha, space)
    world["found_by"] = "branch and bound"
    return world


#: The rate proof of a latency's delay box may bound this many times the boxes of a
#: constant's proof per supremum: each of its searches stops at its trial rate.
RATE_BOXES_PER_BOX = 10

#: The suprema a proof bounds, by kind of :mod:`robustvt.bounds`, and their names.
PROVED = {"ratio": "C_M", "sym": "C_M_sym", "c_norm": "C_N", "excess": "excess"}


def prover(*, samples: int = 5000, evaluations: int = 2000, progress=None):
    """A ``prove(study) -> {'theorem1': status, 'decay': status}`` for brackets.

    Each call analyses the study (``samples`` i.i.d. samples and the search)
    and proves its bounds with at most ``evaluations`` boxes per supremum: a
    budget, so the statuses are the same on every machine. ``progress``: told as
    :func:`analyse`'s ``proof_progress`` (a proof of minutes is not silent).
    """

    def prove(study) -> dict:
        constants, _ = analyse(
            study, samples=samples, prove=True, evaluations=evaluations, proof_progress=progress
        )
        v = constants.verdict
        return {"theorem1": v.status, "decay": v.decay_status}

    return prove
