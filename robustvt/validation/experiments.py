"""The paper's two experiments (docs/model.md §10), run against the truth plant.

- Exp 1 (Figs. 6-7): static target at (15, 10, 130) cm, small gains, 60 s,
  quantized commands with and without law (17), and the unquantized theory.
- Exp 2 (Figs. 8-9): target robot on a circle (10.5 cm/s, 0.1 rad/s, heading
  pi) from (0, 10, 150) cm, 70 s, small and large gains, law (17), the
  cylinder width, and a controller that believes the target 10% slower than
  it is. Each run also carries the same run without quantization, the
  reading of Theorem 1 with C_N > 0 (docs/model.md §5).

A band (max |error| per channel) depends on the window it is taken over; the
circle's period (62.8 s) is about Exp 2's length, so :func:`windowed_band`
gives it over named windows and :attr:`Experiment.band_window` names the one
the simulator's ``Outcomes.band`` uses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from robustvt.errors import InputError
from robustvt.model.parameters import TABLE_I, Nominal, Quantizer
from robustvt.model.plant import Circle
from robustvt.model.simulation import SimulationResult, TrueParameters, simulate

__all__ = [
    "EXPERIMENTS",
    "Experiment",
    "band_windows",
    "exp1",
    "exp2",
    "run_summary",
    "windowed_band",
]


@dataclass(frozen=True)
class Experiment:
    """Settings of one of the paper's experiments; every field can be overridden."""

    duration: float
    target_start: tuple[float, float, float]
    motion: object = None
    width: str = "ideal"
    velocity_rel: float = 0.0
    nominal: Nominal = field(default=TABLE_I)
    quantizer: Quantizer = field(default_factory=Quantizer)
    band_fraction: float = 0.25

    @property
    def n_steps(self) -> int:
        return round(self.duration / self.nominal.T)

    @property
    def band_window(self) -> tuple[float, float]:
        """(start, end) of the window of ``Outcomes.band``, s: the steps k >=
        ceil((1 - band_fraction) n_steps) through the end, as the simulator takes it."""
        T = self.nominal.T
        return math.ceil((1.0 - self.band_fraction) * self.n_steps) * T, self.n_steps * T

    def run(self, alpha, *, quantizer: Quantizer | None) -> SimulationResult:
        return simulate(
            TrueParameters(velocity_rel=self.velocity_rel),
            alpha=alpha,
            n_steps=self.n_steps,
            target_start=self.target_start,
            motion=self.motion,
            nominal=self.nominal,
            quantizer=quantizer,
            width=self.width,
            band_fraction=self.band_fraction,
        )


EXPERIMENTS = {
    "exp1": Experiment(duration=60.0, target_start=(15.0, 10.0, 130.0)),
    "exp2": Experiment(
        duration=70.0,
        target_start=(0.0, 10.0, 150.0),
        motion=Circle(speed=10.5, turn_rate=0.1, heading=np.pi),
        width="cylinder",
        velocity_rel=-0.1,
    ),
}


def exp1(setting: Experiment = EXPERIMENTS["exp1"]) -> dict[str, SimulationResult]:
    """Exp 1: runs 'without_law', 'with_law' and 'theory' (unquantized)."""
    q = setting.quantizer
    return {
        "without_law": setting.run("paper_small", quantizer=replace(q, law=False)),
        "with_law": setting.run("paper_small", quantizer=replace(q, law=True)),
        "theory": setting.run("paper_small", quantizer=None),
    }


def exp2(setting: Experiment = EXPERIMENTS["exp2"]) -> dict[str, SimulationResult]:
    """Exp 2: runs 'small_gains', 'large_gains' and their unquantized twins."""
    q = replace(setting.quantizer, law=True)
    out = {}
    for name, alpha in (("small_gains", "paper_small"), ("large_gains", "paper_large")):
        out[name] = setting.run(alpha, quantizer=q)
        out[f"{name}_unquantized"] = setting.run(alpha, quantizer=None)
    return out


def band_windows(start: float, width: float, stop: float) -> np.ndarray:
    """Consecutive windows of equal width from ``start`` that end by ``stop``.

    Parameters
    ----------
    start : float
        Start of the first window, s.
    width : float
        Width of each window, s; > 0.
    stop : float
        No window ends after ``stop`` (up to 1e-9 of ``width``), s.

    Returns
    -------
    (M, 2) ndarray
        [start, end] of each window, s; M = 0 when not one fits.
    """
    if not (np.isfinite(start) and np.isfinite(stop)):
        raise InputError(f"start, stop: must be finite, got {start}, {stop}")
    if not (np.isfinite(width) and width > 0):
        raise InputError(f"width: must be finite and > 0, got {width}")
    count = max(0, math.floor((stop - start) / width + 1e-9))
    starts = start + width * np.arange(count)
    return np.column_stack([starts, starts + width])


def windowed_band(result: SimulationResult, windows) -> np.ndarray:
    """Band (max |error| per channel) of recorded runs over each time window.

    Parameters
    ----------
    result : SimulationResult
        Runs with their errors recorded (``record=True`` or ``'error'``).
    windows : array_like, shape (M, 2) or (2,)
        [start, end] of each window, s; both ends included (to 1e-9 of a
        recorded step), so ``Experiment.band_window`` gives ``Outcomes.band``.

    Returns
    -------
    (N, M, 3) ndarray
        max |Xbar - X| per trial, window and channel (x_e, y_e, d_e), px; NaN
        where the trial was lost within or before the window. Taken over the
        recorded steps: with ``decimate > 1`` a lower bound of the band over
        every step.
    """
    windows = np.atleast_2d(np.asarray(windows, dtype=float))
    if windows.ndim != 2 or windows.shape[1] != 2:
        raise InputError(f"windows: expected shape (M, 2), got {windows.shape}")
    if not (np.all(np.isfinite(windows)) and np.all(windows[:, 0] <= windows[:, 1])):
        raise InputError("windows: each must be finite [start, end] with start <= end")
    t, error = result.t, result.error
    if error.shape[1] == 0:
        raise InputError("result: no recorded errors (simulate with record=True or 'error')")
    slack = 1e-9 * (t[1] - t[0] if len(t) > 1 else 1.0)
    band = np.empty((error.shape[0], len(windows), 3))
    for m, (start, end) in enumerate(windows):
        inside = (t >= start - slack) & (t <= end + slack)
        if not inside.any():
            raise InputError(f"windows: [{start}, {end}] s holds no recorded step")
        # np.max, not nanmax: the NaNs recorded after a loss make the band NaN
        band[:, m] = np.max(np.abs(error[:, inside]), axis=1)
    return band


def run_summary(result: SimulationResult, band_window: tuple[float, float] | None = None) -> dict:
    """The outcomes of a one-trial run as plain JSON values (px, s, cm/s, rad/s).

    Parameters
    ----------
    result : SimulationResult
        A one-trial run.
    band_window : (float, float), optional
        (start, end) of the band's window, s (``Experiment.band_window``);
        written as ``band_window_s`` when given.
    """
    o = result.outcomes

    def clean(a):
        return [None if not np.isfinite(x) else float(x) for x in np.ravel(a)]

    return {
        "final_error": clean(o.final_error[0]),
        "band": clean(o.band[0]),
        "converged": bool(o.converged[0]),
        "t_converge": clean(o.t_converge)[0],
        "lost": bool(o.lost[0]),
        "t_lost": clean(o.t_lost)[0],
        "singular_stops": int(o.singular_stops[0]),
        "peak_command": clean(o.peak_command[0]),
    } | ({} if band_window is None else {"band_window_s": [float(x) for x in band_window]})
