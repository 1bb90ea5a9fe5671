"""The band a trial is judged by, and Theorem 1's ultimate bound, in words.

A sweep cell, a falsification and each scale of a bracket are judged by one
test (:func:`robustvt.validation.montecarlo.allowance`): a trial succeeds when
it is not lost and converges or keeps |band| within the allowed band. These
sentences say what that band rests on, and flag it "vacuous" where it is not
below the region's radius (every trial that is not lost meets it).
"""

from __future__ import annotations

#: What each source of the allowed band is, in words.
SOURCES = {
    "stated": "the study's stated tolerance",
    "pinned": "the pinned sweep.ultimate_bound plus the quantization band",
    "proved": "the proved ultimate bound plus the quantization band",
    "found": "the ultimate bound from the values found plus the quantization band",
    "quantization": "the quantization band alone (no ultimate bound applies)",
}

#: What each status of the ultimate bound means.
STATUSES = {
    "proved": "proved: from sound upper bounds of C_M and C_N, the bound itself is at most this",
    "found": (
        "found: from the values found, lower bounds of C_M and C_N, so the bound itself is at "
        "least this"
    ),
    "estimate": "an estimate: from the design's own samples",
    "none": "none: Theorem 1's condition fails at a point found",
}


def _g(x) -> str:
    return "n/a" if x is None else f"{x:.4g}"


def allowance_phrase(allowance: dict) -> str:
    """'|band| <= 8 px (the study's stated tolerance)', flagged where vacuous."""
    if not allowance:
        return "the allowed band"
    text = f"|band| <= {_g(allowance['band'])} px ({SOURCES[allowance['source']]})"
    if allowance.get("vacuous"):
        text += (
            f", VACUOUS: not below the region's radius {_g(allowance['region_radius'])} px, so "
            "every trial that keeps the target meets it"
        )
    return text


def vacuous_hint(allowance: dict) -> str:
    """What to do about a vacuous band: one line ('' where it is not vacuous)."""
    if not allowance.get("vacuous"):
        return ""
    return (
        f"the allowed band {_g(allowance['band'])} px is wider than the region "
        f"(|Xe| <= {_g(allowance['region_radius'])} px): the successes say nothing; state the "
        "band you need, e.g. [sweep] tolerance = 5.0 (px), or prove a bound inside the region"
    )


def falsify_judged(result: dict) -> str:
    """The band a falsification judged by, in one line."""
    line = f"judged by {allowance_phrase(result.get('allowance', {}))}"
    if result.get("allowance", {}).get("vacuous") and not result.get("found"):
        line += "; 'not broken' against a vacuous band says nothing"
    return line


def bracket_judged(bracket: dict) -> list[str]:
    """What the bands of a bracket's scales say of its boundary, a line each."""
    a = bracket.get("allowance") or {}
    scales = a.get("scales") or []
    if not scales:
        return []
    axis = bracket["axis"]
    lines = []
    if a.get("same"):
        first = scales[0]
        lines.append(
            f"Every scale is judged by one band, |band| <= {_g(first['band'])} px "
            f"({SOURCES[first['source']]}): the boundary is where the loop breaks."
        )
    else:
        each = ", ".join(f"{_g(s['band'])} px ({s['source']}) at {_g(s['scale'])}" for s in scales)
        lines.append(
            f"The band changes along {axis} ({each}): the boundary between not broken and "
            "broken may be where the band changes, not where the loop breaks; state [sweep] "
            "tolerance (px) to measure the loop."
        )
    if a.get("vacuous"):
        at = ", ".join(_g(x) for x in a["vacuous"])
        lines.append(
            f"At {axis} {at} the band is not below the region's radius (vacuous): "
            "'not broken' there says nothing."
        )
    return lines


def ultimate_line(ultimate: dict, label: str = "C_N / (alpha_min - C_M)") -> str:
    """Theorem 1's ultimate bound, its status and whether it lies inside the region."""
    r = ultimate.get("region_radius")
    status = ultimate.get("status", "none")
    if ultimate.get("value") is None:
        return f"ultimate bound {label}: none ({STATUSES['none']})"
    where = ""
    if ultimate.get("inside") is True:
        where = f", inside the region |Xe| <= {_g(r)} px"
    elif ultimate.get("inside") is False:
        where = f", OUTSIDE the region |Xe| <= {_g(r)} px: no convergence claim"
    return f"ultimate bound {label} = {_g(ultimate['value'])} px ({STATUSES[status]}){where}"


def design_ultimate(details, check, alpha_min: float, radius: float | None) -> list[dict]:
    """The ultimate bounds of designed gains: the design's C_N / eta (an estimate: eta is
    met on the design's own samples) and the independent check's C_N / (alpha_min - C_M)
    (found, a fresh seed), each with the region's radius (px)."""
    out = []
    # the design's details: a typed record (LinearDetails) or, read back, its dict
    get = details.get if isinstance(details, dict) else (lambda k: getattr(details, k, None))
    bound = get("ultimate_bound")
    if bound is not None:
        inside = None if radius is None else bool(bound < radius)
        out.append(
            {"label": "C_N / eta (design)", "value": bound, "status": "estimate",
             "region_radius": radius, "inside": inside}
        )  # fmt: skip
    if check is not None:
        holds = check.alpha_min_above_C_M
        value = check.ultimate_bound(alpha_min)
        inside = None if value is None or radius is None else bool(value < radius)
        out.append(
            {"label": "C_N / (alpha_min - C_M) (check)", "value": value,
             "status": "found" if holds else "none", "region_radius": radius, "inside": inside}
        )  # fmt: skip
    return out
