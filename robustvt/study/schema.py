"""Study files: TOML, validated on load (unknown keys and bad values rejected).

A study says what the controller believes (``nominal``, ``gains``), how wrong
it may be (``uncertainty``), over which states the robustness bound must hold
(``region``), what the target does (``target``), and how to quantize and
simulate (``quantizer``, ``simulation``); ``analysis`` sets the sampling of
the robustness constants. The same file drives ``robustvt cm`` and the later
gain design and sweeps. Every key, its unit and default is documented on its
model below and in the README.
"""

from __future__ import annotations

import datetime
import json
import math
import re
import stat
import tomllib
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    PrivateAttr,
    ValidationError,
    field_validator,
    model_validator,
)

from robustvt.checks import memory as check_memory
from robustvt.errors import StudyError
from robustvt.model import parameters, quantities
from robustvt.options import CONDITIONS, DISTRIBUTIONS, FORMS, MOTIONS, OBJECTIVES, QUANTIZER_MODES

__all__ = ["Study", "load_study", "shipped_studies", "study_path"]

#: Largest magnitude of any length, speed, pixel count or rate a study may give: a robot,
#: a camera and a target have sizes far below it, and the formulas stay finite above
#: it by many orders (squares and products of a few such values). Quantities with a
#: tighter physical range say so on their field.
MAGNITUDE = 1e6

PositiveFloat = Annotated[float, Field(gt=0, le=MAGNITUDE, allow_inf_nan=False)]
NonNegativeFloat = Annotated[float, Field(ge=0, le=MAGNITUDE, allow_inf_nan=False)]
FiniteFloat = Annotated[float, Field(ge=-MAGNITUDE, le=MAGNITUDE, allow_inf_nan=False)]
#: A physical size that can be small but not vanishingly so (1e-6 of its unit).
Size = Annotated[float, Field(ge=1e-6, le=MAGNITUDE, allow_inf_nan=False)]
Angle = Annotated[float, Field(ge=-2 * math.pi, le=2 * math.pi, allow_inf_nan=False)]
#: Relative errors: at most 10 (1000 %).
Relative = Annotated[float, Field(ge=0, le=10, allow_inf_nan=False)]

#: Study files larger than this are refused unread (a study is a few kB).
MAX_STUDY_BYTES = 1 << 20


#: Measured peak bytes per sample (tracemalloc, 2e4 to 1e5 samples, with margin):
#: robustvt cm about 0.5 kB, the gain design about 0.8 kB on top.
BYTES_PER_ANALYSIS_SAMPLE = 1024
BYTES_PER_DESIGN_SAMPLE = 2048


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


def _range(value, name="range", strict=True):
    lo, hi = value
    if (strict and not lo < hi) or lo > hi:
        raise StudyError(f"empty or inverted {name} [{lo}, {hi}]")
    return value


Range = tuple[FiniteFloat, FiniteFloat]


Interval = tuple[FiniteFloat, FiniteFloat]


class Bound(_Model):
    """The errors of an uncertain quantity around its nominal value.

    The true value is ``nominal * (1 + e_rel) + e_abs``. ``rel`` and ``abs``
    are each a half-width h >= 0 (|e| <= h, the usual symmetric box), an
    interval [lo, hi] of the error (lo <= hi; lo = hi is a zero-width box:
    the error is that value), or, for the vector quantities (velocity, dC: 3
    components; dA: 2; dB: 9), one such interval per component. Each error is
    drawn from ``distribution``: 'uniform' (default) or 'truncnorm' (a normal
    of standard deviation ``sigma`` times the half-width, centred on the
    interval, truncated to it).
    """

    rel: Relative | Interval | list[Interval] | None = None
    abs: NonNegativeFloat | Interval | list[Interval] | None = None
    distribution: Literal[DISTRIBUTIONS] = DISTRIBUTIONS[0]
    sigma: Annotated[float, Field(ge=1e-3, le=100, allow_inf_nan=False)] = 0.5

    @field_validator("rel", "abs")
    @classmethod
    def _ordered(cls, value):
        if isinstance(value, list):
            if not value:
                raise StudyError("expected a half-width, [lo, hi] or one [lo, hi] per component")
            for lo, hi in value:
                _range((lo, hi), "error interval", strict=False)
        elif isinstance(value, tuple):
            _range(value, "error interval", strict=False)
        return value

    @model_validator(mode="after")
    def _some_bound(self):
        if self.rel is None and self.abs is None:
            raise StudyError("give rel and/or abs")
        return self

    def interval(self, kind: str, width: int = 1, scale: float = 1.0):
        """The error interval of ``kind`` ('rel' or 'abs') per component, times ``scale``.

        Returns ``(lo, hi)``, arrays of shape (width,), or None where ``kind`` is unset.
        """
        value = getattr(self, kind)
        if value is None:
            return None
        if isinstance(value, list):
            if len(value) != width:
                raise StudyError(f"{kind}: expected {width} intervals, got {len(value)}")
            lo, hi = np.array(value, dtype=float).T
        elif isinstance(value, tuple):
            lo, hi = np.full(width, float(value[0])), np.full(width, float(value[1]))
        else:
            lo, hi = np.full(width, -float(value)), np.full(width, float(value))
        return lo * scale, hi * scale


class Uncertainty(_Model):
    """How far the truth may be from the controller's model.

    One key per uncertain quantity of the registry
    (:mod:`robustvt.model.quantities`), each a :class:`Bound`. Physical quantities:
    ``fx``, ``fy`` (px), ``W`` (cm), ``dy`` (cm), ``D`` (cm); ``tilt_bias`` and
    ``heading_bias`` (estimated minus true, rad; abs only); ``velocity`` (error
    of the controller's target velocity, per component: rel, and abs in cm/s);
    ``width`` (error of the measured width d_x: rel, and abs in px). Direct
    perturbations of the true model, as the paper's eq. (6) writes them, alone
    or on top: ``dA`` (abs, 1/s, on the diagonal entries A1 and A2), ``dB``
    (entrywise, rel and/or abs), ``dC`` (abs, px/s, per entry). ``scale``
    multiplies every half-width (default 1).
    """

    model_config = ConfigDict(extra="allow", frozen=True)
    # the quantities: validated as bounds, named by the registry (checked below)
    __pydantic_extra__: dict[str, Bound | None]

    scale: Annotated[float, Field(ge=0, le=100, allow_inf_nan=False)] = 1.0

    @model_validator(mode="after")
    def _check(self):
        for name in self.__pydantic_extra__:
            if name not in quantities.REGISTRY:
                known = ", ".join([*quantities.REGISTRY, "scale"])
                raise StudyError(f"{name}: unknown uncertain quantity (known: {known})")
        for name, bound in self.quantities().items():
            q = quantities.REGISTRY[name]
            for kind in ("rel", "abs"):
                try:
                    bound.interval(kind, q.components, self.scale)
                except ValueError as exc:
                    raise StudyError(f"{name}.{exc}") from None
            if "rel" not in q.kinds and bound.rel is not None:
                raise StudyError(f"{name}.rel: not allowed (its nominal value is 0); use abs")
            if q.positive and bound.rel is not None:
                if bound.interval("rel", 1, self.scale)[0][0] <= -1:
                    raise StudyError(
                        f"{name}.rel: must be < 1 for a positive quantity (an error above -1)"
                    )
        return self

    def quantities(self) -> dict[str, Bound]:
        """The bounds given, by quantity, in the registry's order."""
        given = self.__pydantic_extra__
        return {k: given[k] for k in quantities.REGISTRY if given.get(k) is not None}

    def intervals(self) -> dict[str, dict[str, tuple[np.ndarray, np.ndarray]]]:
        """Per quantity and kind ('rel', 'abs'): the scaled error interval (lo, hi) per component.

        The one place that says what box the study means, symmetric or not.
        """
        out = {}
        for name, bound in self.quantities().items():
            width = quantities.REGISTRY[name].components
            kinds = {k: bound.interval(k, width, self.scale) for k in ("rel", "abs")}
            out[name] = {k: v for k, v in kinds.items() if v is not None}
        return out


class Region(_Model):
    """States over which the robustness bound must hold.

    Either a box (``x_i``, ``y_i``, ``d_x`` ranges, px) or a ball
    ``radius`` (px) around the desired state, |Xe| <= radius: a sublevel set
    of V, which V' < 0 keeps invariant (the honest region for Theorem 1).
    With a ball, any of ``x_i``, ``y_i``, ``d_x`` clips it further; a ball
    reaching d_x -> 0 (a target infinitely far away) contains states where
    B is nearly singular and C_M grows without bound, so clip d_x. Both
    kinds are clipped to the image. ``phi`` (tilt, rad; default [-0.3, 0.3])
    and ``theta`` (heading, rad; default [-pi, pi]) ranges apply to both.
    States where the singularity guard would stop the robot are excluded.
    A range may have lo = hi (a fixed state; a counterexample's initial world).
    """

    x_i: Range | None = None
    y_i: Range | None = None
    d_x: Range | None = None
    radius: Size | None = None
    phi: tuple[Angle, Angle] = (-0.3, 0.3)
    theta: tuple[Angle, Angle] = (-math.pi, math.pi)

    @field_validator("x_i", "y_i", "d_x", "phi", "theta")
    @classmethod
    def _ordered(cls, value):
        # lo = hi is allowed: a region of one state (a counterexample's initial world)
        return None if value is None else _range(value, strict=False)

    @model_validator(mode="after")
    def _one_kind(self):
        if self.radius is None and any(v is None for v in (self.x_i, self.y_i, self.d_x)):
            raise StudyError("give radius, or all of x_i, y_i and d_x")
        if self.d_x is not None and self.d_x[0] <= 0:
            raise StudyError(f"d_x: must be > 0, got {list(self.d_x)}")
        return self


class Target(_Model):
    """What the target does.

    ``motion``: 'static' (default) or 'circle'. For a circle: ``speed`` (cm/s)
    and ``turn_rate`` (rad/s), each a number or a [lo, hi] range (Exp 2: 10.5
    and 0.1), ``heading`` (initial, rad; default pi, toward the tracker) for
    simulations, and ``direction`` (range of the target's direction of motion
    relative to the robot's heading, rad; default [-pi, pi]) for the analysis.
    ``start``: target centre at t = 0, world, cm (default Exp 1's (15, 10, 130)).
    """

    motion: Literal[MOTIONS] = MOTIONS[0]
    speed: NonNegativeFloat | Range = 0.0
    turn_rate: Annotated[float, Field(ge=-100, le=100, allow_inf_nan=False)] | Range = 0.0
    heading: Angle = math.pi
    direction: tuple[Angle, Angle] = (-math.pi, math.pi)
    start: tuple[FiniteFloat, FiniteFloat, FiniteFloat] = (15.0, 10.0, 130.0)

    @field_validator("speed", "turn_rate")
    @classmethod
    def _ordered(cls, value):
        return value if isinstance(value, float | int) else _range(value, strict=False)

    @field_validator("direction")
    @classmethod
    def _direction(cls, value):
        return _range(value)

    @model_validator(mode="after")
    def _speed(self):
        lo, _ = self.speed_range
        if lo < 0:
            raise StudyError("speed: must be >= 0")
        if self.motion == "static" and self.speed_range != (0.0, 0.0):
            raise StudyError("speed: a static target has speed 0 (set motion = 'circle')")
        return self

    @property
    def speed_range(self) -> tuple[float, float]:
        s = self.speed
        return (float(s), float(s)) if isinstance(s, float | int) else tuple(map(float, s))

    @property
    def turn_rate_range(self) -> tuple[float, float]:
        s = self.turn_rate
        return (float(s), float(s)) if isinstance(s, float | int) else tuple(map(float, s))


class NominalModel(_Model):
    """The controller's model: Table I's values by default (dy = 5 cm assumed)."""

    fx: Size = parameters.TABLE_I.fx
    fy: Size = parameters.TABLE_I.fy
    W: Size = parameters.TABLE_I.W
    dy: FiniteFloat = parameters.TABLE_I.dy
    D: Size = parameters.TABLE_I.D
    T: Annotated[float, Field(ge=1e-4, le=10, allow_inf_nan=False)] = parameters.TABLE_I.T
    image: tuple[Size, Size] = parameters.TABLE_I.image
    xbar: tuple[FiniteFloat, FiniteFloat, PositiveFloat] = tuple(map(float, parameters.XBAR))

    def to_nominal(self) -> parameters.Nominal:
        return parameters.Nominal(**self.model_dump(exclude={"xbar"}))


#: A gain, 1/s: alpha T must stay under 2 for the sampled loop, so 1e4 is far beyond use.
Gain = Annotated[float, Field(gt=0, le=1e4, allow_inf_nan=False)]


class Gains(_Model):
    """``alpha``: three gains (1/s, > 0) or a named set: 'paper_small', 'paper_large'."""

    alpha: str | tuple[Gain, Gain, Gain] = "paper_small"

    @field_validator("alpha")
    @classmethod
    def _known(cls, value):
        parameters.gains(value)  # raises on an unknown name
        return value

    def values(self) -> np.ndarray:
        return parameters.gains(self.alpha)


class QuantizerModel(_Model):
    """Quantization of the commands; see :class:`robustvt.model.parameters.Quantizer`.

    ``wheel_step`` (cm/s, 1), ``tilt_step`` (rad/s, 0.028), ``mode``
    ('truncate', 'round', 'floor'), ``law`` (apply law (17), true),
    ``wheel_max`` (cm/s, none), ``tilt_range`` (rad, none).
    """

    wheel_step: Size = parameters.Quantizer.wheel_step
    tilt_step: Annotated[float, Field(ge=1e-6, le=100, allow_inf_nan=False)] = (
        parameters.Quantizer.tilt_step
    )
    mode: Literal[QUANTIZER_MODES] = parameters.Quantizer.mode
    law: bool = parameters.Quantizer.law
    wheel_max: Size | None = None
    tilt_range: tuple[Angle, Angle] | None = None

    @field_validator("tilt_range")
    @classmethod
    def _ordered(cls, value):
        return None if value is None else _range(value)

    def to_quantizer(self) -> parameters.Quantizer:
        return parameters.Quantizer(**self.model_dump())


class SimulationModel(_Model):
    """Closed-loop simulation settings.

    ``duration`` (s, 60), ``width`` ('ideal' or 'cylinder'), ``tol`` (px,
    convergence tolerance, 1), ``band_fraction`` (last fraction of the run
    for the steady-state band, 0.25), ``sigma_min`` (singularity guard, 0.05),
    ``noise`` (px, standard deviation of measurement noise, 0), ``rounding``
    (round measured pixels, false).
    """

    duration: Annotated[float, Field(gt=0, le=1e5, allow_inf_nan=False)] = 60.0
    width: Literal["ideal", "cylinder"] = "ideal"
    tol: Size = 1.0
    band_fraction: Annotated[float, Field(gt=0, le=1)] = 0.25
    sigma_min: Annotated[float, Field(ge=0, lt=1, allow_inf_nan=False)] = 0.05
    noise: NonNegativeFloat = 0.0
    rounding: bool = False


#: Largest latency a study may give, sampling periods (robustvt.model.simulation.MAX_LATENCY).
MAX_LATENCY = 1000
Latency = Annotated[int, Field(ge=0, le=MAX_LATENCY)]
Probability = Annotated[float, Field(ge=0, le=1, allow_inf_nan=False)]


class RobotModel(_Model):
    """The robot as it is, where the paper's loop is ideal (docs/model.md §11).

    ``latency``: camera latency in sampling periods, the controller's input
    at step k being the measurement of step k - latency (before the first
    frame the robot stands): a whole number >= 0 (default 0), or a range
    [lo, hi] of them, each trial of a sweep drawing one uniformly from its
    own seed and the analysis covering the largest. ``dropout``: probability
    that a frame is lost (0 to 1, default 0), drawn per trial from its seed;
    on a lost frame the controller holds (``hold``) its last 'measurement'
    (default: it recomputes the command from it with the current tilt,
    heading and target velocity estimates) or its last 'command'.
    ``deadband``: [wheel, tilt], cm/s of each wheel speed and rad/s of the
    tilt rate (default [0, 0]): a command under it in magnitude, after the
    quantizer and law (17), is applied as 0. The saturations are the
    quantizer's ``wheel_max`` and ``tilt_range``.
    """

    latency: Latency | tuple[Latency, Latency] = 0
    dropout: Probability = 0.0
    hold: Literal["measurement", "command"] = "measurement"
    deadband: tuple[NonNegativeFloat, NonNegativeFloat] = (0.0, 0.0)

    @field_validator("latency")
    @classmethod
    def _ordered(cls, value):
        return value if isinstance(value, int) else _range(value, "latency", strict=False)

    @property
    def latency_range(self) -> tuple[int, int]:
        """(lo, hi) of the latency, sampling periods (lo = hi for one value)."""
        lat = self.latency
        return (lat, lat) if isinstance(lat, int) else (int(lat[0]), int(lat[1]))

    @property
    def latency_max(self) -> int:
        """The largest latency, sampling periods: the one the analysis covers."""
        return self.latency_range[1]


class Analysis(_Model):
    """Sampling of the robustness constants.

    ``samples`` (N i.i.d. samples, 100000), ``eps`` and ``beta`` (certificate:
    a fresh sample exceeds the sampled maximum with probability at most eps,
    with confidence 1 - beta; 0.01 each), ``starts`` (local searches from the
    worst samples, 8), ``blocks`` (block maxima for the extreme-value
    estimate, 200); the proof of sound upper bounds that ``robustvt run``
    adds (``robustvt cm --prove``): ``prove_boxes`` (boxes bounded at most
    per supremum, 100000; 0 for no proof in ``run``) and ``prove_gap`` (target
    relative gap, 0.02). A budget of boxes, unlike a time limit, gives the
    same result on every machine. The advice of ``robustvt cm`` and
    ``robustvt gains`` (what to do when the gains fail): ``advice_samples``
    i.i.d. samples of each of its quick evaluations (10000; at most
    ``samples``, so that ``--samples`` governs them too; each change it offers
    is confirmed at ``samples``), and ``advice_seconds`` (600), its time
    budget: past it no further change is tried, and the advice says which
    were not.
    """

    samples: Annotated[int, Field(ge=10)] = 100_000
    eps: Annotated[float, Field(ge=1e-9, lt=1)] = 0.01
    beta: Annotated[float, Field(ge=1e-300, lt=1)] = 0.01
    starts: Annotated[int, Field(ge=0, le=1000)] = 8
    blocks: Annotated[int, Field(ge=10)] = 200
    prove_boxes: Annotated[int, Field(ge=0, le=100_000_000)] = 100_000
    prove_gap: Annotated[float, Field(ge=0, le=100, allow_inf_nan=False)] = 0.02
    advice_samples: Annotated[int, Field(ge=10)] = 10_000
    advice_seconds: Annotated[float, Field(gt=0, allow_inf_nan=False)] = 600.0

    @field_validator("samples", "advice_samples")
    @classmethod
    def _memory(cls, value):
        check_memory(None, value, BYTES_PER_ANALYSIS_SAMPLE)
        return value


Triple = tuple[Gain, Gain, Gain]


class Design(_Model):
    """Gain design by convex optimisation (``robustvt gains``).

    ``objective``: 'min-gain' (least gains, by ``norm`` 'sum' or 'max', for
    the decay rate ``eta``, 1/s), 'max-decay' (largest eta under the bounds),
    'min-bound' (smallest ultimate bound C_N / eta under the bounds) or
    'paper' (least scale s of the gain ``direction`` with alpha_min >
    C_M(s direction)). ``form``: 'lp' (exact directions) or 'lmi' (all
    directions). ``condition``: 'theorem1' (alpha_min >= C_M + eta, the
    paper's condition with margin eta; default) or 'decay' (the decay rate
    eta in the forms above: less conservative, but alpha_min > C_M need not
    hold). Bounds ``alpha_lower`` and ``alpha_upper`` (1/s), and
    alpha_i T <= ``alpha_T_max`` (the discrete-time limit of the loop is 2;
    default 0.5). ``samples`` i.i.d. design samples; constraint generation
    starts from ``working_set`` samples, adds up to ``add`` violated ones per
    round, for at most ``max_rounds`` rounds; ``beta``: confidence parameter
    of the scenario certificate.
    """

    objective: Literal[OBJECTIVES] = OBJECTIVES[0]
    form: Literal[FORMS] = FORMS[0]
    condition: Literal[CONDITIONS] = CONDITIONS[0]
    norm: Literal["sum", "max"] = "sum"
    eta: Annotated[float, Field(ge=0, le=1e4, allow_inf_nan=False)] = 0.02
    alpha_lower: Triple = (0.01, 0.01, 0.01)
    alpha_upper: Triple = (2.0, 2.0, 2.0)
    alpha_T_max: Annotated[float, Field(gt=0, lt=2)] = 0.5
    direction: str | Triple = "paper_large"
    samples: Annotated[int, Field(ge=10)] = 100_000
    working_set: Annotated[int, Field(ge=1, le=1_000_000)] = 256
    add: Annotated[int, Field(ge=1, le=1_000_000)] = 256
    max_rounds: Annotated[int, Field(ge=1, le=10_000)] = 100
    beta: Annotated[float, Field(ge=1e-300, lt=1)] = 1e-6

    @field_validator("samples")
    @classmethod
    def _memory(cls, value):
        check_memory(None, value, BYTES_PER_DESIGN_SAMPLE)
        return value

    @field_validator("direction")
    @classmethod
    def _known(cls, value):
        parameters.gains(value)
        return value

    @model_validator(mode="after")
    def _bounds(self):
        if any(lo >= hi for lo, hi in zip(self.alpha_lower, self.alpha_upper, strict=True)):
            raise StudyError("alpha_lower: must be under alpha_upper, entry by entry")
        return self


#: Sweep axes and what each value may be.
AXES = {
    "gains": "a named gain set or three gains > 0",
    "gain_scale": "a factor > 0 on the gains",
    "uncertainty_scale": "a factor >= 0 on every uncertainty half-width",
    "law": "true or false: law (17) on or off",
    "quantized": "true or false: quantized or ideal commands",
    "mode": "'truncate', 'round' or 'floor'",
    "wheel_step": "a wheel-speed step > 0, cm/s",
    "tilt_step": "a tilt-rate step > 0, rad/s",
    "motion": "'static' or 'circle'",
    "latency": "a latency in sampling periods (a whole number >= 0) or a range [lo, hi] of them",
    "dropout": "a probability in [0, 1] that a frame is lost",
    "deadband": "[wheel, tilt]: deadbands >= 0 of each wheel (cm/s) and the tilt rate (rad/s)",
}


class Sweep(_Model):
    """A Monte-Carlo sweep (``robustvt sweep``): a grid of cells, ``trials`` each.

    ``axes``: a table of axis name to a list of values (the cells are their
    product, in the order written): ``gains``, ``gain_scale``,
    ``uncertainty_scale``, ``law``, ``quantized``, ``mode``, ``wheel_step``,
    ``tilt_step``, ``motion``, and the robot's ``latency``, ``dropout`` and
    ``deadband`` (as in ``[robot]``). ``chunk``: trials per chunk (each written
    whole). A trial succeeds when it converges or, not lost, its band stays
    within the predicted ultimate bound plus ``quantization_band`` (px, 1.5).
    ``analysis_samples``: samples of the per-cell prediction (C_M, C_N).
    ``record_every``: steps between the points of the error envelopes.
    ``ultimate_bound`` (px, optional): judge trials by this predicted bound
    instead of each cell's analysis (a counterexample keeps the bound of the
    study it came from, so that its replay is judged the same way).
    ``prove_boxes``: boxes per supremum of a proof of each cell's analysis
    (0, the default: none); a cell whose Theorem 1 condition and ultimate
    bound are proved is "proved", and its trials are held to the proved bound.
    ``tolerance`` (px, optional): the band the user allows, |band| <= tolerance
    for every cell, in place of the predicted bound (which for a moving
    target is often many times the region: a "vacuous" allowance); falsify
    and the bracket judge by it too. At most one of ``tolerance`` and
    ``ultimate_bound``.
    """

    trials: Annotated[int, Field(ge=1)] = 100
    chunk: Annotated[int, Field(ge=1)] = 250
    axes: dict[str, list] = {}
    quantization_band: NonNegativeFloat = 1.5
    analysis_samples: Annotated[int, Field(ge=10)] = 20_000
    record_every: Annotated[int, Field(ge=1)] = 10
    ultimate_bound: NonNegativeFloat | None = None
    tolerance: PositiveFloat | None = None
    prove_boxes: Annotated[int, Field(ge=0, le=10_000_000)] = 0

    @model_validator(mode="after")
    def _one_allowance(self):
        if self.tolerance is not None and self.ultimate_bound is not None:
            raise StudyError(
                "tolerance: give tolerance (the band allowed, px) or ultimate_bound (a bound "
                "the quantization band is added to), not both"
            )
        return self

    @field_validator("analysis_samples")
    @classmethod
    def _memory(cls, value):
        check_memory(None, value, BYTES_PER_ANALYSIS_SAMPLE)
        return value

    @field_validator("axes")
    @classmethod
    def _axes(cls, axes):
        for name, values in axes.items():
            if name not in AXES:
                raise StudyError(f"{name}: unknown axis (known: {', '.join(AXES)})")
            if not values:
                raise StudyError(f"{name}: empty axis")
            for value in values:
                _check_axis_value(name, value)
        return axes


def _non_negative(value) -> bool:
    number = isinstance(value, int | float) and not isinstance(value, bool)
    return number and math.isfinite(value) and 0 <= value <= MAGNITUDE


def _check_axis_value(name, value):
    bad = ValueError(f"{name}: expected {AXES[name]}, got {value!r}")
    if name in ("law", "quantized"):
        if not isinstance(value, bool):
            raise bad
    elif name == "gains":
        try:
            parameters.gains(value)
        except (ValueError, TypeError):
            raise bad from None
    elif name == "mode":
        if value not in ("truncate", "round", "floor"):
            raise bad
    elif name == "motion":
        if value not in ("static", "circle"):
            raise bad
    elif name == "latency":
        ends = value if isinstance(value, list) else [value]
        whole = all(isinstance(v, int) and not isinstance(v, bool) for v in ends)
        if not whole or len(ends) not in (1, 2) or not 0 <= ends[0] <= ends[-1] <= MAX_LATENCY:
            raise bad
    elif name == "dropout":
        if isinstance(value, bool) or not isinstance(value, int | float) or not 0 <= value <= 1:
            raise bad
    elif name == "deadband":
        pair = isinstance(value, list) and len(value) == 2
        if not pair or not all(_non_negative(v) for v in value):
            raise bad
    else:
        ok = isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
        if not ok or value < 0 or (value == 0 and name != "uncertainty_scale"):
            raise bad


class Study(_Model):
    """A whole study; every section optional, with the defaults above."""

    name: str = "study"
    description: str = ""
    seed: Annotated[int, Field(ge=0)] = 0
    nominal: NominalModel = NominalModel()
    gains: Gains = Gains()
    uncertainty: Uncertainty = Uncertainty()
    region: Region = Region(radius=40.0, d_x=(20.0, 60.0))
    target: Target = Target()
    quantizer: QuantizerModel = QuantizerModel()
    simulation: SimulationModel = SimulationModel()
    robot: RobotModel = RobotModel()
    analysis: Analysis = Analysis()
    design: Design = Design()
    sweep: Sweep = Sweep()

    _text: str = PrivateAttr(default="")
    # a delay box that robot.latency became (latency.with_latency): "found" (its rate a
    # sampled maximum) or "proved" (a sound rate bound); "" for none
    _delay_box: str = PrivateAttr(default="")

    @model_validator(mode="after")
    def _sweep_memory(self):
        steps = self.simulation.duration / self.nominal.T
        if steps > 1e8:
            raise StudyError(
                f"simulation.duration: {steps:.3g} steps of T = {self.nominal.T} s; at most 1e8"
            )
        records = steps / self.sweep.record_every + 1
        n_cells = math.prod(len(v) for v in self.sweep.axes.values())
        # trials.parquet in memory: the envelope of each trial and ~64 other columns,
        # held about three times (chunks, the joined table, pandas)
        each = 3 * 8 * (records + 64)
        check_memory("sweep.trials", n_cells * self.sweep.trials, each, "trials")
        # one chunk's simulation: the recorded errors and the full-rate arrays
        check_memory(
            "sweep.chunk", min(self.sweep.chunk, self.sweep.trials), 8 * (4 * records + 64)
        )
        return self

    @property
    def text(self) -> str:
        """The study file's text, for provenance."""
        return self._text

    def plausibility(self) -> list[str]:
        """Values that are valid but unlikely for a robot, each with its unit: a sampling
        period or a latency beyond a second (a value in ms written where s or periods are
        meant). Warnings, not errors: the command line prints them and goes on."""
        T, out = self.nominal.T, []
        if T > 1.0:
            out.append(
                f"nominal.T = {T:g} s: a sampling period beyond a second (T is in seconds: "
                "33 ms is T = 0.033)"
            )
        steps = self.robot.latency_max
        if steps * T > 1.0:
            out.append(
                f"robot.latency = {steps} sampling periods = {steps * T:.3g} s at T = {T:g} s: "
                f"a latency beyond a second (latency counts sampling periods, not ms: "
                f"67 ms is latency = {max(1, round(0.067 / T))} at this T)"
            )
        return out

    @property
    def xbar(self) -> np.ndarray:
        return np.array(self.nominal.xbar)

    @property
    def folder_name(self) -> str:
        """The study's ``name`` as one safe folder name: a label, never a path.

        Characters other than letters, digits, '.', '-' and '_' become '_',
        leading dots are dropped (no '..', no hidden folder), at most 80
        characters; an empty result is 'study'.
        """
        return folder_name(self.name)


def folder_name(name: str) -> str:
    """``name`` made a single safe path component; see :attr:`Study.folder_name`."""
    safe = re.sub(r"[^A-Za-z0-9._-]", "_", name).lstrip(".")[:80]
    return safe or "study"


#: The unit of each field a number out of range is reported with (README's study table).
UNITS = {
    "nominal.fx": "px", "nominal.fy": "px", "nominal.W": "cm", "nominal.dy": "cm",
    "nominal.D": "cm", "nominal.T": "s", "nominal.image": "px", "nominal.xbar": "px",
    "gains.alpha": "1/s", "region.radius": "px", "region.x_i": "px", "region.y_i": "px",
    "region.d_x": "px", "region.phi": "rad", "region.theta": "rad", "target.speed": "cm/s",
    "target.turn_rate": "rad/s", "target.heading": "rad", "target.direction": "rad",
    "target.start": "cm", "quantizer.wheel_step": "cm/s", "quantizer.tilt_step": "rad/s",
    "quantizer.wheel_max": "cm/s", "quantizer.tilt_range": "rad", "simulation.duration": "s",
    "simulation.tol": "px", "simulation.noise": "px", "robot.latency": "sampling periods",
    "robot.deadband": "cm/s, rad/s", "design.eta": "1/s", "design.alpha_lower": "1/s",
    "design.alpha_upper": "1/s", "sweep.tolerance": "px", "sweep.quantization_band": "px",
    "sweep.ultimate_bound": "px",
}  # fmt: skip

#: What a number out of range may have meant, by field.
UNIT_HINTS = {
    "nominal.T": "the sampling period in seconds: 33 ms is T = 0.033",
    "robot.latency": "whole sampling periods of T, not milliseconds",
    "simulation.duration": "seconds",
}

_LIMITS = {
    "less_than_equal": ("le", "at most"),
    "less_than": ("lt", "below"),
    "greater_than_equal": ("ge", "at least"),
    "greater_than": ("gt", "above"),
}


def _with_unit(where: str, first: dict) -> str | None:
    """'33 s is out of range: at most 10 s (the sampling period ...)' for a number with a
    unit out of its range; None for any other error."""
    field = re.sub(r"\[\d+\]", "", where)
    unit, limit = UNITS.get(field), _LIMITS.get(first["type"])
    if unit is None or limit is None or not isinstance(first.get("input"), int | float):
        return None
    key, words = limit
    text = f"{first['input']:g} {unit} is out of range: {words} {first['ctx'][key]:g} {unit}"
    hint = UNIT_HINTS.get(field)
    return text + (f" ({hint})" if hint else "")


def validation_message(error: ValidationError, source: str) -> str:
    """One line: the file, the field's dotted path and the first real problem."""
    errors = error.errors()
    # in a union, a type mismatch with one member says less than a bad value
    first = next((e for e in errors if not e["type"].endswith("_type")), errors[0])
    where = ""
    for part in first["loc"]:
        if isinstance(part, int):
            where += f"[{part}]"
        elif part.isidentifier() and part not in _TYPE_NAMES | _model_names():
            where += f".{part}" if where else part
    text = _with_unit(where, first) or first["msg"].removeprefix("Value error, ")
    if first["type"] == "extra_forbidden":
        text = "unknown key"
    return f"{source}: {where or 'study'}: {text}"


_TYPE_NAMES = {"str", "float", "int", "bool", "tuple", "list", "dict", "none"}


def _model_names():
    """Class names pydantic puts in an error's location for union members."""
    return {cls.__name__ for cls in _Model.__subclasses__()}


def _read_study(path: Path) -> str:
    """The text of a study file: a regular file under MAX_STUDY_BYTES, in UTF-8."""
    try:
        info = path.stat()
    except FileNotFoundError:
        known = ", ".join(shipped_studies())
        raise StudyError(
            f"{path}: cannot read (no such file), nor is it a shipped study ({known}; "
            "`robustvt studies` lists them)"
        ) from None
    except OSError as exc:
        raise StudyError(f"{path}: cannot read ({exc.strerror})") from None
    if not stat.S_ISREG(info.st_mode):
        raise StudyError(f"{path}: not a regular file (a study is a TOML file)")
    if info.st_size > MAX_STUDY_BYTES:
        raise StudyError(f"{path}: {info.st_size} bytes; a study file is at most {MAX_STUDY_BYTES}")
    try:
        with path.open("rb") as handle:
            raw = handle.read(MAX_STUDY_BYTES + 1)
    except OSError as exc:
        raise StudyError(f"{path}: cannot read ({exc.strerror})") from None
    if len(raw) > MAX_STUDY_BYTES:
        raise StudyError(f"{path}: a study file is at most {MAX_STUDY_BYTES} bytes")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise StudyError(f"{path}: not UTF-8 text (byte {exc.start})") from None


def _no_dates(data, name, where=""):
    """TOML dates and times are no study value: refuse them by dotted key."""
    if isinstance(data, dict):
        for key, value in data.items():
            _no_dates(value, name, f"{where}.{key}" if where else str(key))
    elif isinstance(data, list):
        for i, value in enumerate(data):
            _no_dates(value, name, f"{where}[{i}]")
    elif isinstance(data, datetime.date | datetime.time):
        raise StudyError(f"{name}: {where}: a date or time is not a valid value")


def load_study(source, **overrides) -> Study:
    """Load and validate a study from a TOML file path or text.

    Parameters
    ----------
    source : str or Path
        A path to a ``.toml`` file, the name of a shipped study (``"paper_static"``,
        see :func:`shipped_studies`), or TOML text.
    **overrides
        Sections to replace, as dicts (``gains={'alpha': [...]}``).

    Raises
    ------
    ValueError
        One line naming the file, the field and the problem.
    """
    path = None if isinstance(source, str) and "\n" in source else study_path(source)
    if path is not None:
        text, name = _read_study(path), str(path)
    else:
        text, name = str(source), "study"
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise StudyError(f"{name}: not valid TOML ({exc})") from None
    except RecursionError:
        raise StudyError(f"{name}: not valid TOML (nested too deeply)") from None
    for key, value in overrides.items():
        if not isinstance(data.get(key, {}), dict):
            raise StudyError(f"{name}: {key}: expected a table")
        data[key] = {**data.get(key, {}), **value}
    _no_dates(data, name)
    try:
        # strict: true is not 1, "100" is not 100, 1e12 is not a count (JSON keeps the types)
        study = Study.model_validate_json(json.dumps(data), strict=True)
    except ValidationError as exc:
        raise StudyError(validation_message(exc, name)) from None
    except RecursionError:
        raise StudyError(f"{name}: nested too deeply") from None
    study._text = text
    return study


def _shipped_folder() -> Path | None:
    """robustvt/_studies of an installed wheel, or studies/ of a source tree (editable install)."""
    here = Path(__file__).resolve().parent.parent  # the package
    for folder in (here / "_studies", here.parent / "studies"):
        if folder.is_dir() and any(folder.glob("*.toml")):
            return folder
    return None


def shipped_studies() -> dict[str, Path]:
    """The studies shipped with robustvt, by name (the file's stem), sorted."""
    folder = _shipped_folder()
    return {} if folder is None else {p.stem: p for p in sorted(folder.glob("*.toml"))}


def shipped_descriptions() -> dict[str, str]:
    """Each shipped study's ``description`` (empty when it has none)."""
    return {
        name: str(tomllib.loads(path.read_text()).get("description", ""))
        for name, path in shipped_studies().items()
    }


def study_path(source) -> Path:
    """The file of a study: ``source`` when it exists, else the shipped study of that name.

    A bare name (``paper_static`` or ``paper_static.toml``, no folder) that is
    no file in the working folder names a shipped study, so every command and
    ``load_study`` work from any folder.
    """
    path = Path(source)
    if path.exists() or len(path.parts) != 1:
        return path
    name = path.stem if path.suffix == ".toml" else path.name
    return shipped_studies().get(name, path)
