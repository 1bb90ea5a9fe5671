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

R_i is the largest |X_i'| found over the region's samples under the
controller's command (each X' = A X + B u + C with the true A, B, C, plus
what the quantizer's and deadband's command error can add): a LOWER bound of
the supremum, so the box, and the C_M and C_N found with it,
are values found, not proofs. The sound bounds (:mod:`robustvt.bounds`) do
not enclose the delay yet: :func:`robustvt.bounds.prove` refuses a study
with it.
"""

from __future__ import annotations

import numpy as np

from . import parameters
from .uncertainty import Space, child_seed

__all__ = ["DELAY", "delay_bound", "rate_bound", "with_latency"]

#: The registry's name of the latency's measurement error X(t - tau) - X(t), px.
DELAY = "delay"

#: Samples of the region for the rate bound R (at most; fewer if the study asks fewer).
RATE_SAMPLES = 20_000
#: Spawn key of the rate bound's samples under the analysis seed.
RATE_KEY = 12


def command_error(study) -> np.ndarray:
    """Largest |applied - ideal| of (v, w, w_t) the quantizer and deadband allow.

    Truncation, rounding and floor, with or without law (17), leave each
    wheel speed within one step of the ideal one (law (17) moves a level
    only toward the ideal side of zero error), the deadband adds its width:
    e_wheel = step + deadband per wheel, so |dv| <= e_wheel,
    |dw| <= 2 e_wheel / D^, |dw_t| <= tilt step + tilt deadband.
    """
    q, (db_wheel, db_tilt) = study.quantizer, study.robot.deadband
    wheel = q.wheel_step + db_wheel
    return np.array([wheel, 2 * wheel / study.nominal.D, q.tilt_step + db_tilt])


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
    drawn = space.draw(n, child_seed(seed, RATE_KEY))
    from .robustness import image_rate

    rate, B = image_rate(drawn, alpha, space.nominal, space.xbar, with_B=True)
    return np.max(np.abs(rate) + np.abs(B) @ command_error(study), axis=0)


def delay_bound(study, alpha=None, *, samples=None, seed=None) -> np.ndarray:
    """r_i = tau R_i, tau = robot.latency (its largest) times T: the box of the delay, px."""
    tau = study.robot.latency_max * study.nominal.T
    if tau == 0:
        return np.zeros(3)
    return tau * rate_bound(study, alpha, samples=samples, seed=seed)


def with_latency(study, alpha=None, *, samples=None, seed=None):
    """The study whose uncertainty holds the latency as its delay box, and what the box is.

    Returns ``(study, info)``: for ``robot.latency`` 0 the study itself and
    None; otherwise a copy whose ``[uncertainty]`` gains ``delay``
    (|dX_i| <= r_i, :func:`delay_bound` at the gains ``alpha``, on top of a
    delay box the study gives) and whose ``robot.latency`` is 0 (the box
    stands for it, so a second call adds nothing), and a dict: ``steps``,
    ``tau`` (s), ``rate_found`` (R, px/s), ``delay_bound`` (r, px) and the
    ``statement`` of what it rests on.
    """
    steps = study.robot.latency_max
    if steps == 0:
        return study, None
    from .studies import Study

    rate = rate_bound(study, alpha, samples=samples, seed=seed)
    tau = steps * study.nominal.T
    r = tau * rate
    data = study.model_dump()
    unc = data["uncertainty"]
    scale = unc.get("scale", 1.0)
    if scale == 0:  # every other error is 0: keep the delay alone, at full size
        unc = {"scale": 1.0}
        scale = 1.0
    given = study.uncertainty.intervals().get(DELAY, {}).get("abs")
    lo, hi = (np.zeros(3), np.zeros(3)) if given is None else given
    # the box is written unscaled: scale multiplies it back to r
    box = [
        [float((lo_i - r_i) / scale), float((hi_i + r_i) / scale)]
        for lo_i, hi_i, r_i in zip(lo, hi, r, strict=True)
    ]
    unc[DELAY] = {"abs": box}
    data["uncertainty"] = unc
    data["robot"]["latency"] = 0
    derived = Study.model_validate(data)
    derived._text = study.text
    derived._delay_box = "found"
    info = {
        "steps": steps,
        "tau": tau,
        "rate_found": rate.tolist(),
        "delay_bound": r.tolist(),
        "statement": (
            f"latency {steps} periods (tau = {tau:.4g} s) enters as a measurement error "
            f"|dX_i| <= tau R_i = ({', '.join(f'{x:.3g}' for x in r)}) px, R_i the largest "
            "|X_i'| found over the region (a lower bound of the supremum): the constants "
            "are values found over a box that is found, not proved (docs/model.md §11)"
        ),
    }
    return derived, info


def latency_reach(summary) -> dict:
    """Per gain set of a sweep with a ``latency`` axis: up to which latency it is proved,
    certified and not broken.

    Parameters
    ----------
    summary : robustvt.results.SweepSummary
        Its cells (values, prediction, successes, trials).

    Returns
    -------
    dict
        gains (JSON text of the cell's ``gains`` value, or '' without a gains
        axis) -> ``{'proved': L or None, 'certified': L or None, 'not_broken':
        L or None, 'latencies': [...]}``: the largest latency up to which every
        swept latency is proved (a sweep with ``sweep.prove_boxes``; no sound
        bound covers latency > 0 yet, so at most 0), certified (predicted from
        the values found), resp. has every trial succeed (observed; a sample,
        not a proof); None where the smallest latency already fails.
    """
    import json

    groups = {}
    for row in summary.cells:
        if "latency" not in row.values:
            continue
        latency = row.values["latency"]
        top = latency if isinstance(latency, int) else max(latency)
        key = json.dumps(row.values.get("gains", ""))
        groups.setdefault(key, []).append((top, row))
    out = {}
    for key, rows in groups.items():
        rows.sort(key=lambda item: item[0])
        out[key] = {
            "proved": _reach(rows, lambda r: bool(getattr(r.prediction, "proved", None))),
            "certified": _reach(rows, lambda r: r.prediction.certified),
            "not_broken": _reach(rows, lambda r: r.trials > 0 and r.successes == r.trials),
            "latencies": [top for top, _ in rows],
        }
    return out


def _reach(rows, ok):
    """The largest latency up to which every row (sorted by latency) is ``ok``, or None."""
    last = None
    for top, row in rows:
        if not ok(row):
            break
        last = top
    return last


def reach_lines(summary, label=str) -> list[str]:
    """:func:`latency_reach` in words, one Markdown list item per gain set (none without
    a latency axis). ``label`` names a gain set from its value."""
    import json

    lines = []
    for key, r in latency_reach(summary).items():
        name = label(json.loads(key)) if key != '""' else "the study's gains"

        def upto(value):
            return "none of the latencies swept" if value is None else f"latency {value}"

        lines.append(
            f"- {name}: proved up to {upto(r['proved'])} (no sound bound covers latency > 0 "
            "yet); "
            f"certified up to {upto(r['certified'])} (the values found); not broken up to "
            f"{upto(r['not_broken'])} (every trial succeeded; observed, not proved), "
            f"of latencies {r['latencies']} (sampling periods)"
        )
    return lines
