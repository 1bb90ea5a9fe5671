"""How far along a sweep's latency axis each gain set is proved, certified and not broken."""

from __future__ import annotations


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
        swept latency is proved (a sweep with ``sweep.prove_boxes``: sound
        bounds of the constants over a delay box proved self-consistent,
        :func:`prove_rate`; None without such proofs), certified (predicted from
        the values found), resp. has every trial succeed (observed; a sample,
        not a proof); None where the smallest latency already fails.
    """
    import json

    groups: dict[str, list] = {}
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
