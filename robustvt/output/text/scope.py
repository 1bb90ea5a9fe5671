"""What each proof covers, in words: its model, the delay it covers, the states it assumes.

One record (:class:`robustvt.results.Scope`) says what a proof is about; this
module is the one place that words it, for the CLI, the report and
``cm.json`` alike (:func:`robustvt.output.text.records.cm_json`), so that no
proved sentence is read without its model.
"""

from __future__ import annotations

#: The short names of :func:`robustvt.analysis.region.outside_of`, in words.
OUTSIDE = {
    "quantizer": "the quantizer",
    "law17": "law (17)",
    "sampling": "the sampling period",
    "hold": "the hold of each command over a period",
    "rounding": "pixel rounding",
    "noise": "measurement noise",
    "cylinder": "the cylinder width model",
    "dropout": "lost frames",
    "deadband": "the deadband",
    "saturation": "the command's saturation",
}


def _fmt(x) -> str:
    return f"{x:.4g}"


def model_words(scope) -> str:
    """The model a proof speaks of and the states it assumes, in one sentence."""
    if scope.time == "continuous":
        model = "the continuous-time, unquantized model (the ideal command, applied exactly)"
    else:
        law = " with law (17)" if scope.law17 else " without law (17)"
        model = (
            f"the sampled loop (period T = {_fmt(scope.period)} s, each command held over it), "
            f"the {scope.quantizer} quantizer{law}"
        )
    if scope.latency == 0 and not scope.hold:
        delay = "no camera delay"
    elif scope.delay_box == "per step":
        delay = (
            "latency 0, the command from the step's own frame held over the period (the image's "
            "motion within it bounded)"
        )
    else:
        periods = scope.latency + (1 if scope.hold else 0)
        parts = f"latency {scope.latency}" + (" + the hold's period" if scope.hold else "")
        delay = f"a delay box of {periods} period(s) ({parts}), {scope.delay_box or 'not sized'}"
        if not scope.hold and scope.latency > 0:
            delay += "; the hold's extra period is not in it"
    lo, hi = scope.tilt
    r = scope.invariant_radius
    ball = (
        "no ball about Xbar (radius 0)"
        if r is not None and not r > 0
        else ("the region" if r is None else f"the ball |Xe| <= {_fmt(r)} px")
    )
    states = (
        f"the tilt assumed within [{_fmt(lo)}, {_fmt(hi)}] rad along the way, states where the "
        f"guard stops the robot (|sigma^| < {_fmt(scope.sigma_min)}) excluded, {ball}"
    )
    out = ", ".join(OUTSIDE.get(x, x) for x in scope.outside)
    outside = f"; outside it: {out}" if out else ""
    return f"model: {model}; delay: {delay}; states: {states}{outside}"


#: What of a study the sampled loop's method does not cover
#: (:attr:`robustvt.results.SampledVerdict.not_covering`).
NOT_COVERING = {
    "deadband": "a deadband (it breaks law (17)'s sign)",
    "dropout": "lost frames",
    "saturation": "saturation",
    "no law": "no law (17)",
}


def sampled_reason(sampled) -> str | None:
    """Why the sampled loop's band is not proved (:attr:`robustvt.results.SampledVerdict.reason`),
    in words; None where nothing is missing."""
    reason = sampled.reason
    if reason == "not covered":
        return "not covered: " + ", ".join(NOT_COVERING[x] for x in sampled.not_covering)
    if reason == "box not proved":
        return "the delay box with the hold's period is not proved (its rate proof failed)"
    if reason == "band beyond reach" and sampled.method == "per-step":
        return (
            "even the values found hold the per-step bound at or above 0 out to the invariant "
            f"ball ({_fmt(sampled.scope.invariant_radius)} px): no budget proves a band inside "
            "it by this method"
        )
    if reason == "band beyond reach":
        return (
            f"even the values found give a band of {_fmt(sampled.band_reach)} px, not inside the "
            f"invariant ball ({_fmt(sampled.scope.invariant_radius)} px): no budget proves a "
            "band inside it by this method"
        )
    if reason == "not above":
        return "alpha_min is not above the proved C_M over the box"
    if reason == "outside ball":
        return "the band proved does not lie inside the invariant ball"
    if reason == "not below":
        return (
            f"the per-step bound's supremum over {_fmt(sampled.step_band)} <= |Xe| <= "
            f"{_fmt(sampled.scope.invariant_radius)} px was not proved below 0 within the budget"
        )
    return None


def sampled_words(sampled) -> str:
    """The sampled loop's verdict in words (docs/model.md §12)."""
    if sampled.status == "not covered":
        return f"sampled loop: {sampled_reason(sampled)}"
    if sampled.method == "per-step":
        return _per_step_words(sampled)
    if sampled.band is None:
        why = sampled_reason(sampled) or "no band proved"
        found = ""
        if sampled.Q_found is not None:
            found = (
                f"; found C_M >= {_fmt(sampled.C_M_found)}, C_N >= {_fmt(sampled.C_N_found)}, "
                f"Q >= {_fmt(sampled.Q_found)} px^2/s over the box (lower bounds)"
            )
        return f"sampled loop: undecided ({why}){found}"
    parts = (
        f"V' <= -({_fmt(sampled.alpha_min)} - {_fmt(sampled.C_M_upper)}) |Xe|^2 + "
        f"{_fmt(sampled.C_N_upper)} |Xe| + {_fmt(sampled.Q_upper)} proved (sound bounds over "
        "the delay box with the hold's period, the quantization error against law (17)'s sign)"
    )
    if sampled.status == "proved":
        r = sampled.scope.invariant_radius
        return (
            f"sampled loop: {parts}: V decreases wherever |Xe| > {_fmt(sampled.band)} px, so "
            f"the ball |Xe| <= {_fmt(sampled.band)} px is invariant and attracts every "
            f"trajectory that starts in |Xe| <= {_fmt(r)} px (proved)"
        )
    return (
        f"sampled loop: undecided: {parts}: V decreases only where |Xe| > "
        f"{_fmt(sampled.band)} px, {sampled_reason(sampled) or ''}"
    ).rstrip(", ")


def observed_words(band: float | None, runs: int) -> str:
    """The simulator's band beside the proof's: observed, not proved."""
    if band is None:
        return "simulator: no run kept the target (no band observed)"
    return (
        f"simulator (observed, not proved): |Xe| <= {_fmt(band)} px over the last quarter of "
        f"{runs} run(s) of the truth plant with the study's quantizer and law (17)"
    )


def _per_step_words(sampled) -> str:
    """The per-step method's verdict: V(k + 1) - V(k) <= T (H + remainder) < 0 on an annulus."""
    b, r = sampled.step_band, sampled.scope.invariant_radius
    if sampled.status != "proved":
        found = (
            ""
            if sampled.step_found is None
            else (
                f"; found sup (H + remainder) >= {_fmt(sampled.step_found)} px^2/s there (a lower "
                "bound)"
            )
        )
        return f"sampled loop: undecided ({sampled_reason(sampled)}){found}"
    return (
        f"sampled loop: V(k + 1) - V(k) <= T sup (H + remainder) <= T ({_fmt(sampled.step_upper)}) "
        f"px^2 < 0 on every step that starts in {_fmt(b)} <= |Xe| <= {_fmt(r)} px (proved: one "
        "supremum of the per-step bound over that annulus, the quantization error within law "
        f"(17)'s box, the image's motion over the period bounded): sampled in that annulus, the "
        f"error moves inward step by step, inside the {_fmt(r)} px ball, until it is within "
        f"{_fmt(b)} px (V decreases outside {_fmt(b)} px, proved); where a step from inside "
        f"{_fmt(b)} px lands is not proved, so the ball is not proved invariant for the sampled "
        "loop"
    )
