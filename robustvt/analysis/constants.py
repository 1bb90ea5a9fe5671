"""A study's robustness constants and their verdict: :func:`analyse`.

C_M, C_M^sym and C_N of a study for its gains: sampled (:mod:`.statistics`'s
certificate), raised by worst-case search (:mod:`.search`, lower bounds), the
worst case re-evaluated through the truth plant (:mod:`.worst_case`), and with
``prove`` bounded from above soundly (:mod:`.bounds`), over the latency's delay
box where there is one (:mod:`robustvt.analysis.latency`). The verdict then reads proved,
refuted or undecided (:class:`robustvt.results.Verdict`).
"""

from __future__ import annotations

import numpy as np

from robustvt import checks
from robustvt.analysis.deficit import deficit_terms
from robustvt.analysis.search import KINDS, estimate, local_searches
from robustvt.analysis.statistics import evt_estimate, order_statistic_eps, samples_needed
from robustvt.analysis.worst_case import plant_deficit, worst_case
from robustvt.model import parameters
from robustvt.results import Constants, Verdict
from robustvt.seeds import Key, child_seed
from robustvt.study.schema import BYTES_PER_ANALYSIS_SAMPLE, Study
from robustvt.study.space import Space

__all__ = [
    "analyse",
    "verdict",
]


def inner_radius(space: Space) -> float:
    """Radius of the largest ball |Xe| <= r inside the region's states, px.

    The sublevel sets of V = |Xe|^2 / 2 are these balls: the largest one
    inside the region is the set that V' < 0 on the region keeps invariant.
    """
    lo, hi = space._box()
    xbar = np.asarray(space.xbar, dtype=float)
    room = float(np.min(np.minimum(xbar - lo, hi - xbar)))
    radius = space.study.region.radius
    return max(0.0, room if radius is None else min(radius, room))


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
) -> Verdict:
    """Theorem 1's condition and the direct decay condition: proved, refuted or undecided.

    Parameters
    ----------
    alpha : array_like, shape (3,)
        Gains, 1/s.
    C_M, C_N : float
        Best values found (lower bounds of the suprema).
    C_M_upper, C_N_upper : float, optional
        Sound upper bounds (from :mod:`robustvt.analysis.bounds`); without them nothing is proved.
    excess, excess_upper : float, optional
        Best value found and sound upper bound of the Lyapunov excess
        sup Xe' (M - diag(alpha)) Xe / |Xe|^2.
    radius : float, optional
        The largest ball |Xe| <= radius inside the region (:func:`inner_radius`), px.
    proof_run : bool
        Whether a proof was attempted (an upper bound of None then means none was found).
    delay_box : {'proved', 'found'} or None
        With latency, what the delay box rests on.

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
        Also bound every supremum from above, soundly (:mod:`robustvt.analysis.bounds`),
        and search the Lyapunov excess too; default False. With
        ``robot.latency`` > 0 the delay box is first proved self-consistent
        (:func:`robustvt.analysis.latency.prove_rate`, up to 10 times ``evaluations``
        boxes per supremum, each search stopping at its trial rate); where that
        fails the box is found and the constants are not proved (no proof over
        a found box).
    time_limit : float, optional
        The proof's time limit, s, shared by the four suprema; default none.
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

    Returns
    -------
    Constants
        The constants found (and proved, with ``prove``) and their verdict;
        ``to_dict()`` is the JSON of ``robustvt cm``.
    values : ndarray
        The sampled ratios Xe' M Xe / |Xe|^2.
    """
    checks.instance(study, "study", Study, "Study (robustvt.study.schema.load_study)")
    a = study.analysis
    # as the command line and a study's [analysis] check them: one line naming the argument
    if alpha is None:
        alpha = study.gains.values()
    else:
        alpha = parameters.gains(alpha) if isinstance(alpha, str) else checks.gains(alpha)
    n = a.samples
    if samples is not None:
        n = checks.count(samples, "samples", low=10, bytes_each=BYTES_PER_ANALYSIS_SAMPLE)
    seed = study.seed if seed is None else checks.seed(seed)
    eps = a.eps if eps is None else checks.probability(eps, "eps")
    beta = a.beta if beta is None else checks.probability(beta, "beta")
    if time_limit is not None:
        time_limit = checks.time_limit(time_limit)
    if gap is not None:
        gap = checks.gap(gap)
    if evaluations is not None:
        evaluations = checks.count(evaluations, "evaluations", high=checks.MAX_BOXES)
    from robustvt.analysis.latency import with_latency

    if prove and evaluations is None and time_limit is None:
        evaluations = a.prove_boxes
    # the camera latency as a bounded measurement error: the study's delay box, proved
    # self-consistent where a proof is asked (the constants, found and proved, over it)
    study, latency = with_latency(
        study, alpha, seed=seed, prove=prove, time_limit=time_limit, progress=proof_progress,
        evaluations=None if evaluations is None else RATE_BOXES_PER_BOX * evaluations,
    )  # fmt: skip
    # a box that rests on a rate found admits no proof of the constants: the values found
    prove_constants = prove and (latency is None or latency["box"] == "proved")
    space = Space(study)
    kinds = (*KINDS, "excess") if prove else KINDS
    if progress is not None:
        progress.total = n + local_searches(a.starts, kinds)
    tick = None if progress is None else progress.update
    drawn = space.draw(n, child_seed(seed, Key.ANALYSIS_SAMPLES), progress=tick)
    est = estimate(
        space,
        drawn,
        alpha,
        starts=a.starts,
        seed=child_seed(seed, Key.ANALYSIS_SEARCH),
        progress=None if tick is None else lambda: tick(1),
        kinds=kinds,
    )
    excess = est.refined.get("excess")
    if excess is None:
        excess = float(deficit_terms(drawn, space.nominal, space.xbar).excess(alpha).max())
    C_M, C_N = est.refined["ratio"], est.refined["c_norm"]
    found = dict(
        study=study.name,
        gains=tuple(float(x) for x in alpha),
        samples=n,
        seed=seed,
        dimension=space.dim,
        coordinates=tuple(space.names),
        C_M=C_M,
        C_M_sampled=est.sampled["ratio"],
        C_M_sym=est.refined["sym"],
        C_M_sym_sampled=est.sampled["sym"],
        C_N=C_N,
        C_N_sampled=est.sampled["c_norm"],
        refinement_gain=C_M / est.sampled["ratio"] - 1 if est.sampled["ratio"] > 0 else None,
        certificate={
            "eps": order_statistic_eps(n, beta),
            "beta": beta,
            "requested_eps": eps,
            "samples_needed": samples_needed(eps, beta),
            "statement": (
                f"with confidence {1 - beta:g}, a fresh sample's ratio exceeds C_M_sampled with "
                f"probability at most {order_statistic_eps(n, beta):.3g} (order statistic of "
                f"{n} i.i.d. samples); C_M (refined) is the best value found, a lower bound "
                "of the true supremum"
            ),
        },
        worst_case=worst_case(space, est.worst_u["ratio"], alpha),
        worst_case_C_N=worst_case(space, est.worst_u["c_norm"], alpha) if C_N > 0 else None,
        evt_estimate=evt_estimate(est.values["ratio"], a.blocks),
        excess=excess,
        latency=latency,
    )
    found["worst_case"]["plant_check"] = plant_deficit(found["worst_case"], alpha, space)
    if prove_constants:
        # a gap asked for closes each gap in turn; else the verdicts are decided first
        decide = gap is None
        gap = a.prove_gap if gap is None else float(gap)
        found |= _proved(space, alpha, found, time_limit, gap, evaluations, proof_progress, decide)
    v = verdict(
        alpha,
        found["C_M"],
        found["C_N"],
        C_M_upper=found.get("C_M_upper"),
        C_N_upper=found.get("C_N_upper"),
        excess=found["excess"],
        excess_upper=found.get("excess_upper"),
        radius=inner_radius(space),
        proof_run=prove_constants,
        delay_box=None if latency is None else latency["box"],
    )
    return Constants(**found, verdict=v), est.values["ratio"]


def _proved(
    space: Space, alpha, found: dict, time_limit, gap, evaluations, progress, decide=False
) -> dict:
    """The sound upper bounds of the four suprema, and the proof's lower bounds and record."""
    from robustvt.analysis.bounds import finite_or_none
    from robustvt.analysis.bounds import prove as prove_bounds

    lowers = {k: found[name] for k, name in PROVED.items()}
    proof = prove_bounds(
        space,
        alpha,
        lowers,
        time_limit=np.inf if time_limit is None else float(time_limit),
        gap=gap,
        evaluations=evaluations,
        progress=progress,
        decide=decide,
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
        out["worst_case"] = world
    return out | {
        "gap": finite_or_none(proof["ratio"].gap),
        "proof": {
            "method": proof["ratio"].method,
            "boxes": sum(b.boxes for b in proof.values()),
            "seconds": sum(b.seconds for b in proof.values()),
            "time_limit": time_limit,
            "evaluations": evaluations,
            "target_gap": proof["ratio"].target_gap,
            "mode": "decide, then tighten" if decide else "close each gap",
            "reached": all(b.reached for b in proof.values()),
            "label": "deterministic: each upper bound is a proof (outward-rounded "
            "interval enclosures over the whole region)",
            "suprema": {kind: b.to_dict() for kind, b in proof.items()},
        },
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

#: The suprema a proof bounds, by kind of :mod:`robustvt.analysis.bounds`, and their names.
PROVED = {"ratio": "C_M", "sym": "C_M_sym", "c_norm": "C_N", "excess": "excess"}


def prover(*, samples: int = 5000, evaluations: int = 2000):
    """A ``prove(study) -> {'theorem1': status, 'decay': status}`` for brackets.

    Each call analyses the study (``samples`` i.i.d. samples and the search)
    and proves its bounds with at most ``evaluations`` boxes per supremum: a
    budget, so the statuses are the same on every machine.
    """

    def prove(study) -> dict:
        constants, _ = analyse(study, samples=samples, prove=True, evaluations=evaluations)
        v = constants.verdict
        return {"theorem1": v.status, "decay": v.decay_status}

    return prove
