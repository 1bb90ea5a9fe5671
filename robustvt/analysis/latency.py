"""Camera latency in the analysis: a bounded measurement error (docs/model.md §11).

With a latency of d sampling periods, tau = d T, the controller acts at time t
on the image of time t - tau, X^ = X(t - tau) = X(t) + dX, and

    |dX_i| = |X_i(t - tau) - X_i(t)| <= tau sup |X_i'|

over any stretch of trajectory that stays in the region. The delay so enters
the deficit as a measurement error, the path the width error takes (the
controller's A^, B^, C^ and K (Xbar - X^) are all computed at X^): the
analysis-only quantity ``delay`` of the registry, a box |dX_i| <= r_i =
tau R_i, joins the study's uncertainty. Its vertices make c, and so C_N,
positive: the verdict becomes an ultimate bound that grows with the latency.

R_i found (:func:`rate_bound`) is the largest |X_i'| over the region's
samples under the controller's command (each X' = A X + B u + C with the
true A, B, C, plus what the quantizer's and deadband's command error can
add): a LOWER bound of the supremum, so a box sized with it, and the C_M and
C_N found with it, are values found, not proofs. :func:`prove_rate` proves a
box instead: a trial rate R0 whose sound bound R1 of the rate over the study
with the box tau R0 is below it (self-consistency, docs/model.md §11); the
sound bounds of the constants (:mod:`robustvt.analysis.bounds`) run only over a
proved box.
"""

from __future__ import annotations

import time

import numpy as np

from robustvt.model import parameters
from robustvt.model.quantization import command_error
from robustvt.seeds import Key, child_seed
from robustvt.study.space import Space

__all__ = ["DELAY", "delay_bound", "delayed_study", "prove_rate", "rate_bound", "with_latency"]

#: The registry's name of the latency's measurement error X(t - tau) - X(t), px.
DELAY = "delay"

#: Samples of the region for the rate bound R (at most; fewer if the study asks fewer).
RATE_SAMPLES = 20_000


def rate_bound(study, alpha=None, *, samples: int | None = None, seed=None) -> np.ndarray:
    """R_i: the largest |X_i'| found over the study's region and uncertainty, px/s.

    Per sample |X_i'| under the ideal command plus sum_j |B_ij| e_j, e the
    command error of the quantizer and deadband (:func:`command_error`): the
    largest rate the applied command can give there. A sampled maximum
    (``samples`` i.i.d. samples, default the smaller of ``analysis.samples``
    and 20000, from child 12 of the seed): a lower bound of the supremum.
    Returns shape (3,).
    """
    alpha = study.gains.values() if alpha is None else parameters.gains(alpha)
    n = min(study.analysis.samples, RATE_SAMPLES) if samples is None else int(samples)
    seed = study.seed if seed is None else seed
    space = Space(study)
    drawn = space.draw(n, child_seed(seed, Key.RATE))
    from robustvt.analysis.deficit import image_rate

    rate, B = image_rate(drawn, alpha, space.nominal, space.xbar, with_B=True)
    return np.max(np.abs(rate) + np.abs(B) @ command_error(study), axis=0)


def delay_bound(study, alpha=None, *, samples=None, seed=None) -> np.ndarray:
    """r_i = tau R_i, tau = robot.latency (its largest) times T: the box of the delay, px."""
    tau = study.robot.latency_max * study.nominal.T
    if tau == 0:
        return np.zeros(3)
    return tau * rate_bound(study, alpha, samples=samples, seed=seed)


#: The trial rate starts at the rate found times 1 + this (docs/model.md §11).
RATE_MARGIN = 0.25
#: Each failed round takes the next trial rate as the proved bound times 1 + this.
RATE_GROWTH = 0.05
#: Rounds of the rate proof at most.
RATE_ROUNDS = 3
#: Boxes per supremum of the rate proof where the study gives no budget.
RATE_BOXES = 200_000


def with_latency(
    study, alpha=None, *, samples=None, seed=None, prove=False, evaluations=None,
    time_limit=None, progress=None,
):  # fmt: skip
    """The study whose uncertainty holds the latency as its delay box, and what the box is.

    Returns ``(study, info)``: for ``robot.latency`` 0 the study itself and
    None; otherwise a copy whose ``[uncertainty]`` gains ``delay``
    (|dX_i| <= r_i = tau R_i on top of a delay box the study gives) and whose
    ``robot.latency`` is 0 (the box stands for it, so a second call adds
    nothing), and a dict: ``steps``, ``tau`` (s), ``rate_found`` (R found,
    px/s), ``delay_bound`` (r, px) and ``box`` ('found' or 'proved'): what it
    rests on (in words: :func:`robustvt.output.text.latency.latency_statement`).

    Without ``prove``, R is the rate found (:func:`rate_bound`, a lower bound
    of the supremum): the box is found. With ``prove``, R is a trial rate
    R0 that :func:`prove_rate` proves self-consistent (the box is then
    'proved', and ``info['proof']`` says how), or, where that fails, the
    last trial rate, and the box is 'found'. ``evaluations``, ``time_limit``
    and ``progress`` go to :func:`prove_rate`.
    """
    steps = study.robot.latency_max
    if steps == 0:
        return study, None
    rate = rate_bound(study, alpha, samples=samples, seed=seed)
    tau = steps * study.nominal.T
    if not prove:
        derived = delayed_study(study, tau * rate)
        return derived, _info(study, rate, rate, derived, None)
    proof = prove_rate(
        study, alpha, rate_found=rate, evaluations=evaluations, time_limit=time_limit,
        progress=progress,
    )  # fmt: skip
    derived = proof.pop("study")
    return derived, _info(study, rate, np.array(proof["rate_trial"]), derived, proof)


def _info(study, found, rate, derived, proof) -> dict:
    """The delay box's record: its rates, box, what it rests on and the rate proof, if any
    (in words: :func:`robustvt.output.text.latency.latency_statement`)."""
    steps = study.robot.latency_max
    tau = steps * study.nominal.T
    info = {
        "steps": steps,
        "tau": tau,
        "rate_found": found.tolist(),
        "rate": rate.tolist(),
        "delay_bound": (tau * rate).tolist(),
        "delay_bound_found": (tau * np.asarray(found)).tolist(),
        "proof_asked": proof is not None,
        "box": derived._delay_box,
    }
    if proof is not None:
        info["proof"] = proof
    return info


def delayed_study(study, r, *, box="found"):
    """The study with the delay box |dX_i| <= r_i (px) in its uncertainty, latency 0.

    ``box`` ('found' or 'proved') is what r rests on; a bound of the constants
    (:class:`robustvt.analysis.bounds.Problem`) refuses a 'found' box.
    """
    from robustvt.study.schema import Study

    data = study.model_dump()
    unc = data["uncertainty"]
    scale = unc.get("scale", 1.0)
    if scale == 0:  # every other error is 0: keep the delay alone, at full size
        unc = {"scale": 1.0}
        scale = 1.0
    given = study.uncertainty.intervals().get(DELAY, {}).get("abs")
    lo, hi = (np.zeros(3), np.zeros(3)) if given is None else given
    # the box is written unscaled: scale multiplies it back to r
    unc[DELAY] = {
        "abs": [
            [float((lo_i - r_i) / scale), float((hi_i + r_i) / scale)]
            for lo_i, hi_i, r_i in zip(lo, hi, r, strict=True)
        ]
    }
    data["uncertainty"] = unc
    data["robot"]["latency"] = 0
    derived = Study.model_validate(data)
    derived._text = study.text
    derived._delay_box = box
    return derived


def prove_rate(
    study, alpha=None, *, rate_found=None, margin=RATE_MARGIN, growth=RATE_GROWTH,
    rounds=RATE_ROUNDS, evaluations=None, time_limit=None, gap=0.02, progress=None,
) -> dict:  # fmt: skip
    """A delay box proved self-consistent: R0 with sound sup |X'| (+ share) < R0 over it.

    Round k takes the trial rate R0 (round 1: ``rate_found`` times 1 +
    ``margin``), the study with the delay box tau R0, and bounds soundly,
    per component i, the suprema of +-X_i' + sum_j |B_ij| e_j under the law
    (:data:`robustvt.analysis.bounds.RATE_KINDS`) and of +-X_i' with the robot
    standing (:data:`robustvt.analysis.bounds.STANDING_KINDS`: before the first frame
    and at the guard), each search stopping as soon as its bound is below
    R0_i (or as soon as a point reaches R0_i). R1_i, the largest of the four
    bounds, below R0_i for every i proves the box (docs/model.md §11).
    Otherwise the next round raises R0_i where R1_i is not below it: to R1_i
    (1 + ``growth``) where R1_i is within ``margin`` of the best value found,
    else to that value (or R0_i) times 1 + ``margin``; at most ``rounds`` rounds.

    Parameters
    ----------
    study : Study
        With ``robot.latency`` > 0.
    alpha : array_like, shape (3,), optional
        Gains, 1/s; default the study's.
    rate_found : array_like, shape (3,), optional
        The rate found (:func:`rate_bound`), px/s; default computed.
    evaluations : int, optional
        Boxes at most per supremum; default 200000 without a time limit (a
        budget, machine-independent; each search stops at its trial rate, so
        this is a cap).
    time_limit : float, optional
        Seconds for the whole rate proof, every round (each round all that
        is left, shared within it by its suprema); default none.
    gap : float
        Target relative gap of a supremum that is not below its trial rate.
    progress : callable, optional
        Called as progress(kind, lower, upper, boxes, boxes_left).

    Returns
    -------
    dict
        ``proved`` (bool), ``rate_trial`` (the last R0, px/s), ``rate_upper``
        (its R1, px/s; None where no finite bound), ``rounds`` (per round: R0,
        R1 and the best values found, proved), ``boxes``, ``seconds``,
        ``method``, and ``study`` (the study with the box tau R0, marked
        'proved' or 'found'); with a saturating quantizer, not proved and a
        ``reason``.
    """
    alpha = study.gains.values() if alpha is None else parameters.gains(alpha)
    steps = study.robot.latency_max
    if steps == 0:
        raise ValueError("prove_rate: the study has no latency")
    tau = steps * study.nominal.T
    found = rate_bound(study, alpha) if rate_found is None else np.asarray(rate_found, float)
    if evaluations is None and time_limit is None:
        evaluations = RATE_BOXES
    start = time.perf_counter()
    trial = found * (1 + margin)
    q = study.quantizer
    if q.wheel_max is not None or q.tilt_range is not None:
        return _saturated(study, tau, trial, start, evaluations, time_limit)
    search = {"gap": gap, "evaluations": evaluations, "progress": progress}
    search |= {"time_limit": time_limit, "rounds": rounds, "margin": margin, "growth": growth}
    record, boxes, derived, proved = _rounds(study, alpha, tau, trial, start, search)
    derived._delay_box = "proved" if proved else "found"
    return {
        "proved": proved,
        "rate_trial": record[-1]["rate_trial"],
        "rate_upper": record[-1]["rate_upper"],
        "rounds": record,
        "boxes": boxes,
        "seconds": time.perf_counter() - start,
        "evaluations": evaluations,
        "time_limit": time_limit,
        "method": _RATE_METHOD,
        "study": derived,
    }


#: How prove_rate bounds the rate (its record's ``method``).
_RATE_METHOD = (
    "branch and bound of sup +-X_i' + sum_j |B_ij| e_j (law) and of +-X_i' (standing) "
    "over the region with the trial delay box, interval and mean-value enclosures "
    "(outward-rounded); proved where every bound is below the trial rate"
)


def _round_record(trial, upper, lower, proved: bool) -> dict:
    """One round of prove_rate as its record keeps it: R0, R1, the values found, proved."""
    from robustvt.analysis.bounds import finite_or_none

    return {
        "rate_trial": trial.tolist(),
        "rate_upper": [finite_or_none(x) for x in upper],
        "rate_lower": [finite_or_none(x) for x in lower],
        "proved": proved,
    }


def _rounds(study, alpha, tau, trial, start, search):
    """prove_rate's rounds, until one proves its trial rate or none is left:
    (the rounds' records, boxes, the last round's study, proved)."""
    record, boxes, rounds, time_limit = [], 0, search["rounds"], search["time_limit"]
    margin, growth = search["margin"], search["growth"]
    for _ in range(rounds):
        derived = delayed_study(study, tau * trial)
        space = Space(derived)
        round_start = time.perf_counter()
        # all that is left of the time limit: a round's searches stop once decided, and
        # a round cut by time says nothing about its trial rate (a share kept for the
        # rounds to come starved the first, whose trial was right, at every limit)
        budget = np.inf if time_limit is None else max(time_limit - (round_start - start), 0.0)
        upper, lower, used = _round_bounds(space, alpha, trial, (round_start, budget), search)
        boxes += used
        proved = bool(np.all(upper < trial))
        record.append(_round_record(trial, upper, lower, proved))
        if proved:
            break
        trial = _next_trial(trial, upper, lower, margin, growth)
    return record, boxes, derived, proved


def _saturated(study, tau, trial, start, evaluations, time_limit) -> dict:
    """prove_rate's record where the quantizer saturates: not proved, and why."""
    # a saturated command is outside the command error e: no bound of its rate here
    return {
        "proved": False,
        "reason": "quantizer.wheel_max / tilt_range: a saturated command is not enclosed",
        "rate_trial": trial.tolist(),
        "rate_upper": [None] * 3,
        "rounds": [],
        "boxes": 0,
        "seconds": time.perf_counter() - start,
        "evaluations": evaluations,
        "time_limit": time_limit,
        "study": delayed_study(study, tau * trial),
    }


def _round_bounds(space, alpha, trial, clock, search) -> tuple[np.ndarray, np.ndarray, int]:
    """One round of prove_rate: per component, the largest upper and lower bounds of its
    four suprema (``clock`` = (start, budget in s), each stopping at its trial rate), and
    the boxes."""
    from robustvt.analysis.bounds import Problem, bound_supremum

    upper, lower = np.full(3, -np.inf), np.full(3, -np.inf)
    (round_start, budget), boxes, progress = clock, 0, search["progress"]
    # per component i: +-X_i' under the law, and with the robot standing
    kinds = [(i, f"{k}{s}[{i}]") for i in range(3) for k in ("rate", "standing") for s in "+-"]
    for n, (i, kind) in enumerate(kinds):
        left = budget - (time.perf_counter() - round_start)
        tick = None if progress is None else (lambda *a, k=kind: progress(k, *a))
        result = bound_supremum(
            Problem(space, alpha, kind),
            time_limit=max(left / (len(kinds) - n), 1e-3),
            gap=search["gap"],
            evaluations=search["evaluations"],
            target=trial[i],
            progress=tick,
        )
        boxes += result.boxes
        upper[i] = max(upper[i], result.upper)
        lower[i] = max(lower[i], result.lower)
    return upper, lower, boxes


def _next_trial(trial, upper, lower, margin, growth) -> np.ndarray:
    """The next round's trial rate, raised where its bound is not below it."""
    # above the bound where it is finite and close, else above the value found (a
    # search stopped by a point beyond the trial bounds it loosely)
    tight = np.isfinite(upper) & (upper <= lower * (1 + margin))
    grown = np.where(tight, upper * (1 + growth), np.maximum(lower, trial) * (1 + margin))
    return np.where(upper < trial, trial, grown)
