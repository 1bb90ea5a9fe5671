"""Typed results handed between the stages: bounds, verdicts, a study's constants.

Each is a frozen dataclass whose fields are numbers, names, statuses and
nested results; no sentence is built here. ``to_dict()`` gives the numbers of
the JSON that the command line writes (``cm.json`` and the parts of
``gains.json``, ``summary.json`` and ``report.json`` that hold them); the
sentences those files hold beside them (a verdict's statement, a
certificate's, a cell's agreement) are written by :mod:`robustvt.output.text`
and put in place by :mod:`robustvt.output.text.records`. In the style of
python-control's ``TimeResponseData`` and cvxpy's ``Solution``.

What each number is, is part of its type: :class:`Bound` says whether a
value is a lower bound of a supremum (the best point found), an estimate
(an extreme-value fit) or an upper bound (a proof).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal, get_args

__all__ = [
    "Advice",
    "Bound",
    "BracketFinding",
    "CellSummary",
    "Certificate",
    "Check",
    "Constants",
    "Design",
    "EvtEstimate",
    "GainsVerdict",
    "LatencyBox",
    "LinearDetails",
    "NextStep",
    "PaperDetails",
    "Prediction",
    "ProofRecord",
    "RunReport",
    "SampledVerdict",
    "ScenarioCertificate",
    "Scope",
    "SlowConvergence",
    "StageRecord",
    "SweepSummary",
    "Verdict",
    "WorstCase",
]

STATUSES = ("proved", "refuted", "undecided")

#: What the run's best information on gains rests on (:class:`GainsVerdict`).
Evidence = Literal["proved", "refuted", "found"]


class _Record(Mapping):
    """Read access by key to a result's JSON (``r['eps']``), as the dicts it replaced.

    The fields are the typed truth; ``to_dict()`` the JSON; the mapping reads
    that JSON, so code written against the dicts keeps working.
    """

    def to_dict(self) -> dict:  # pragma: no cover - every subclass defines it
        raise NotImplementedError

    def __getitem__(self, key):
        return self.to_dict()[key]

    def __iter__(self):
        return iter(self.to_dict())

    def __len__(self):
        return len(self.to_dict())


@dataclass(frozen=True, eq=False)
class Scope(_Record):
    """What a proof covers: the model it speaks of and the states it assumes.

    The one record of a proof's reach; :mod:`robustvt.output.text.scope`
    puts it in words for the CLI, the report and ``cm.json``.

    Attributes
    ----------
    time : {'continuous', 'sampled'}
        The loop read as continuous in time, or sampled with a held command.
    period : float or None
        The sampling period T, s (sampled only).
    quantizer : str or None
        None: the ideal (unquantized) command; else the quantizer's mode.
    law17 : bool
        Whether law (17)'s sign property is part of the model.
    latency : int
        Sampling periods of camera delay the delay box covers.
    hold : bool
        Whether the zero-order hold's extra period is in the delay box.
    delay_box : {'proved', 'found'} or None
        What the delay box rests on; None without a delay box.
    tilt : tuple of float
        The tilt range the states assume along the way, rad (not shown by the proof).
    sigma_min : float
        The singularity guard: states with |sigma^| < sigma_min are outside the region.
    invariant_radius : float or None
        The largest ball |Xe| <= r clear of the region's edges and of the guard's
        states at every tilt of the range, px.
    outside : tuple of str
        Parts of the loop as the simulator runs it that the model leaves out.
    """

    time: Literal["continuous", "sampled"]
    period: float | None
    quantizer: str | None
    law17: bool
    latency: int
    hold: bool
    delay_box: str | None
    tilt: tuple[float, float]
    sigma_min: float
    invariant_radius: float | None
    outside: tuple[str, ...] = ()

    def to_dict(self) -> dict:
        return {
            "time": self.time,
            "period": self.period,
            "quantizer": self.quantizer,
            "law17": self.law17,
            "latency": self.latency,
            "hold": self.hold,
            "delay_box": self.delay_box,
            "tilt": list(self.tilt),
            "sigma_min": self.sigma_min,
            "invariant_radius": self.invariant_radius,
            "outside": list(self.outside),
        }


@dataclass(frozen=True, eq=False)
class Certificate(_Record):
    """The order-statistic statement about a study's i.i.d. samples (probabilistic).

    In words (the JSON's ``statement``):
    :func:`robustvt.output.text.constants.certificate_statement`.

    Attributes
    ----------
    eps, beta : float
        A fresh sample exceeds the sampled maximum with probability at most eps,
        with confidence 1 - beta.
    requested_eps : float
    samples_needed : int
        Samples that give ``requested_eps`` at ``beta``.
    samples : int
        Samples drawn.
    """

    eps: float
    beta: float
    requested_eps: float
    samples_needed: int
    samples: int

    def to_dict(self) -> dict:
        """The numbers (``cm.json`` adds the ``statement``:
        :func:`robustvt.output.text.constants.certificate_statement`)."""
        return {
            "eps": self.eps,
            "beta": self.beta,
            "requested_eps": self.requested_eps,
            "samples_needed": self.samples_needed,
        }


@dataclass(frozen=True, eq=False)
class EvtEstimate(_Record):
    """The extreme-value estimate of a supremum (a GEV of block maxima): never a bound.

    Attributes
    ----------
    estimate : float or None
        The fitted upper endpoint; None where the fit has none or too few samples.
    shape_c, blocks, block_size : float, int, int or None
        The fit's shape (scipy's c) and its blocks; None with too few samples.
    label, note : str or None
    """

    estimate: float | None
    shape_c: float | None = None
    blocks: int | None = None
    block_size: int | None = None
    label: str | None = None
    note: str | None = None

    @classmethod
    def of(cls, data: dict) -> EvtEstimate:
        return cls(**data)

    def to_dict(self) -> dict:
        if self.note is not None:
            return {"estimate": self.estimate, "note": self.note}
        return {
            "estimate": self.estimate,
            "shape_c": self.shape_c,
            "blocks": self.blocks,
            "block_size": self.block_size,
            "label": self.label,
        }


@dataclass(frozen=True, eq=False)
class WorstCase(_Record):
    """A point reaching a constant, as a replayable world, with the truth plant's check.

    Attributes
    ----------
    parameters : dict
        The true parameters and the controller's errors at the point.
    state : dict
        X, phi, theta, V, Xe, delta and ratio at the point.
    simulation : dict
        ``pose0`` and ``target_start``: the 3-D world to simulate it from.
    plant_check : dict or None
        Delta re-evaluated through the 3-D plant
        (:func:`robustvt.analysis.worst_case.plant_deficit`).
    """

    parameters: dict
    state: dict
    simulation: dict
    plant_check: dict | None = None
    found_by: str | None = None

    def to_dict(self) -> dict:
        out = {"parameters": self.parameters, "state": self.state, "simulation": self.simulation}
        out |= {} if self.plant_check is None else {"plant_check": self.plant_check}
        return out | ({} if self.found_by is None else {"found_by": self.found_by})


@dataclass(frozen=True, eq=False)
class ProofRecord(_Record):
    """How a proof of the constants ran: its method, budget, time and per-supremum bounds.

    Attributes
    ----------
    method : str
    boxes : int
    seconds : float
    time_limit : float or None
    evaluations : int or None
    target_gap : float
    reached : bool
        Whether every supremum reached the target gap.
    suprema : dict
        kind -> :meth:`robustvt.analysis.bounds.SupremumBound.to_dict`.
    mode : str or None
        'decide, then tighten' or 'close each gap'.
    time_limit_constants : float or None
        With a time limit and latency: what the delay box's proof left of it for
        the constants, s (``time_limit`` covers the whole proof).
    """

    method: str
    boxes: int
    seconds: float
    time_limit: float | None
    evaluations: int | None
    target_gap: float
    reached: bool
    suprema: dict
    mode: str | None = None
    time_limit_constants: float | None = None

    LABEL = (
        "deterministic: each upper bound is a proof (outward-rounded interval enclosures over "
        "the whole region)"
    )

    def to_dict(self) -> dict:
        return {
            "method": self.method,
            "boxes": self.boxes,
            "seconds": self.seconds,
            "time_limit": self.time_limit,
            "evaluations": self.evaluations,
            "target_gap": self.target_gap,
            **({} if self.mode is None else {"mode": self.mode}),
            **(
                {}
                if self.time_limit_constants is None
                else {"time_limit_constants": self.time_limit_constants}
            ),
            "reached": self.reached,
            "label": self.LABEL,
            "suprema": self.suprema,
        }


@dataclass(frozen=True, eq=False)
class LatencyBox(_Record):
    """A latency's delay box and what it rests on (docs/model.md §11).

    Attributes
    ----------
    steps : int
        The latency, sampling periods.
    tau : float
        Its delay, s.
    rate_found, rate : tuple of float
        R found (a lower bound) and R the box is sized with, px/s.
    delay_bound : tuple of float
        The box |dX_i| <= r_i, px.
    box : {'found', 'proved'}
        What the box rests on (in words: :func:`robustvt.output.text.latency.latency_statement`).
    proof : dict or None
        The rate proof (:func:`robustvt.analysis.latency.prove_rate`), where one ran.
    """

    steps: int
    tau: float
    rate_found: tuple[float, ...]
    rate: tuple[float, ...]
    delay_bound: tuple[float, ...]
    box: str
    proof: dict | None = None
    #: the box from the rate found (what the analysis without a proof uses), px
    delay_bound_found: tuple[float, ...] | None = None
    #: whether a proof of the box was asked (``cm --prove``): the box is then the proved one
    proof_asked: bool | None = None

    @classmethod
    def of(cls, data: dict) -> LatencyBox:
        fields: dict[str, Any] = {
            k: tuple(v) if isinstance(v, list) else v for k, v in data.items()
        }
        return cls(**fields)

    def to_dict(self) -> dict:
        out = {
            "steps": self.steps,
            "tau": self.tau,
            "rate_found": list(self.rate_found),
            "rate": list(self.rate),
            "delay_bound": list(self.delay_bound),
            "box": self.box,
        }
        if self.delay_bound_found is not None:
            out["delay_bound_found"] = list(self.delay_bound_found)
        if self.proof_asked is not None:
            out["proof_asked"] = self.proof_asked
        return out if self.proof is None else out | {"proof": self.proof}


#: Why a sampled verdict is not proved (:attr:`SampledVerdict.reason`): the study is not
#: covered; the delay box with the hold's period is not proved; even the values found give
#: a band beyond the invariant ball; alpha_min is not above the proved C_M; the band proved
#: lies outside the ball.
SampledReason = Literal[
    "not covered",
    "box not proved",
    "band beyond reach",
    "not above",
    "outside ball",
    "not below",
]
SAMPLED_REASONS = get_args(SampledReason)


@dataclass(frozen=True)
class SampledVerdict:
    """The sampled, quantized loop's verdict: a band outside which V decreases (docs/model.md §12).

    Along the loop as the simulator runs it (period T, the held command, the
    quantizer and law (17), the delay line), at every instant

        V' <= -(alpha_min - C_M) |Xe|^2 + C_N |Xe| + Q,

    with C_M, C_N sound bounds over the delay box of latency + 1 periods (the
    hold's period in it) and Q a sound bound of what the quantization error
    can add against law (17)'s sign property. V decreases wherever |Xe| > band.

    Attributes
    ----------
    scope : Scope
    status : {'proved', 'undecided', 'not covered'}
        'proved': the band is proved and lies inside the invariant ball.
    reason : str or None
        Why the study is not covered, or what is missing: a key of
        :data:`SAMPLED_REASONS` (in words, the JSON's ``reason``:
        :func:`robustvt.output.text.scope.sampled_reason`).
    alpha_min : float
        1/s.
    C_M_upper, C_N_upper : float or None
        Sound bounds over the hold's delay box, 1/s and px/s.
    Q_upper : float or None
        Sound bound of the quantization term, px^2/s.
    rate : tuple of float or None
        The rate bound R the delay box is sized with, px/s.
    delay_bound : tuple of float or None
        The delay box (latency + 1) T R, px.
    boxes, seconds : int, float
        The sampled proof's boxes (C_M, C_N and Q over the hold's box) and its time,
        the rate proof included.
    C_M_found, C_N_found, Q_found : float or None
        The branch and bound's best points (lower bounds of the same suprema).
    not_covering : tuple of str
        With reason 'not covered': what of the study the method does not cover
        ('deadband', 'dropout', 'saturation', 'no law').
    method : {'per-instant', 'per-step'}
        'per-step' (a static target, latency 0): V(k + 1) - V(k) <= T (H + remainder)
        at the step's own frame, one supremum over b <= |Xe| <= r_in (docs/model.md §12).
    step_band : float or None
        The per-step method's b, px.
    step_upper, step_found : float or None
        Its supremum's sound upper bound (proved where below 0) and best value found, px^2/s.
    """

    scope: Scope
    status: str
    reason: SampledReason | None
    alpha_min: float
    C_M_upper: float | None = None
    C_N_upper: float | None = None
    Q_upper: float | None = None
    rate: tuple[float, ...] | None = None
    delay_bound: tuple[float, ...] | None = None
    boxes: int = 0
    seconds: float = 0.0
    C_M_found: float | None = None
    C_N_found: float | None = None
    Q_found: float | None = None
    not_covering: tuple[str, ...] = ()
    method: str = "per-instant"
    step_band: float | None = None
    step_upper: float | None = None
    step_found: float | None = None

    def _root(self, cm, cn, q) -> float | None:
        """The positive root of (alpha_min - cm) b^2 - cn b - q = 0, px; None if none."""
        if None in (cm, cn, q):
            return None
        a = self.alpha_min - cm
        if not a > 0:
            return None
        cn, q = max(cn, 0.0), max(q, 0.0)
        return (cn + (cn * cn + 4.0 * a * q) ** 0.5) / (2.0 * a)

    @property
    def band(self) -> float | None:
        """The radius outside which V' < 0 is proved, px; None where nothing is proved.

        The positive root of (alpha_min - C_M) b^2 - C_N b - Q = 0 (sound bounds); the
        per-step method's b where sup (H + remainder) over b <= |Xe| <= r_in is proved < 0.
        """
        if self.method == "per-step":
            ok = self.step_upper is not None and self.step_upper < 0
            return self.step_band if ok else None
        return self._root(self.C_M_upper, self.C_N_upper, self.Q_upper)

    @property
    def band_reach(self) -> float | None:
        """The same root from the values found, px: no budget makes this method's band smaller
        (each found value is reached at a point), though the loop's own band may be."""
        if self.method == "per-step":
            return None
        return self._root(self.C_M_found, self.C_N_found, self.Q_found)

    @property
    def inside(self) -> bool:
        """Whether the band lies strictly inside the invariant ball (the claim's condition)."""
        r = self.scope.invariant_radius
        return self.band is not None and r is not None and self.band < r

    def to_dict(self) -> dict:
        return {
            "status": self.status,
            "reason": self.reason,
            "band": self.band,
            "alpha_min": self.alpha_min,
            "C_M_upper": self.C_M_upper,
            "C_N_upper": self.C_N_upper,
            "Q_upper": self.Q_upper,
            "rate": None if self.rate is None else list(self.rate),
            "delay_bound": None if self.delay_bound is None else list(self.delay_bound),
            "boxes": self.boxes,
            "seconds": self.seconds,
            "C_M_found": self.C_M_found,
            "C_N_found": self.C_N_found,
            "Q_found": self.Q_found,
            "band_reach": self.band_reach,
            "method": self.method,
            "step_band": self.step_band,
            "step_upper": self.step_upper,
            "step_found": self.step_found,
            "scope": self.scope.to_dict(),
        }


@dataclass(frozen=True)
class Bound:
    """A bound of a supremum, or an estimate of it.

    Attributes
    ----------
    value : float or None
        None: no such bound was found (an upper bound that stayed infinite).
    kind : {'lower', 'estimate', 'upper'}
        'lower': a value reached at a point (the supremum is at least this);
        'estimate': neither bound (an extreme-value fit); 'upper': a sound
        upper bound, a proof.
    method : str
        How it was obtained.
    """

    value: float | None
    kind: Literal["lower", "estimate", "upper"]
    method: str

    @property
    def proves(self) -> bool:
        """Whether this value is a proof (a finite sound upper bound)."""
        return self.kind == "upper" and self.value is not None

    def to_dict(self) -> dict:
        return {"value": self.value, "kind": self.kind, "method": self.method}


@dataclass(frozen=True)
class Verdict:
    """Theorem 1's condition and the direct decay condition: proved, refuted or undecided.

    The fields are the numbers the verdict rests on; everything else is a
    property of them. In words: :func:`robustvt.output.text.constants.verdict_statement`.

    Attributes
    ----------
    alpha_min : float
        The smallest gain, 1/s.
    C_M, C_N : float
        Best values found (lower bounds of the suprema).
    C_M_upper, C_N_upper : float or None
        Sound upper bounds; without them nothing is proved.
    excess, excess_upper : float or None
        Best value found and sound upper bound of the Lyapunov excess
        sup Xe' (M - diag(alpha)) Xe / |Xe|^2, 1/s.
    invariant_radius : float or None
        The largest ball |Xe| <= radius inside the region, px.
    proof_run : bool
        Whether a proof was attempted (an upper bound of None then means none was found).
    delay_box : {'proved', 'found'} or None
        With camera latency: what the delay box the constants cover rests on
        (docs/model.md §11); None without latency.
    scope : Scope or None
        What the proof covers: the continuous-time, unquantized model and the
        states it assumes (:class:`Scope`).
    """

    alpha_min: float
    C_M: float
    C_N: float
    C_M_upper: float | None = None
    C_N_upper: float | None = None
    excess: float | None = None
    excess_upper: float | None = None
    invariant_radius: float | None = None
    proof_run: bool = False
    delay_box: str | None = None
    scope: Scope | None = None

    @property
    def holds(self) -> bool:
        """alpha_min above the C_M found: Theorem 1's condition is not refuted (no proof)."""
        return bool(self.alpha_min > self.C_M)

    @property
    def status(self) -> str:
        """Theorem 1's condition alpha_min > C_M: 'proved', 'refuted' or 'undecided'."""
        if not self.holds:
            return "refuted"
        return "proved" if self._proved_m else "undecided"

    @property
    def _proved_m(self) -> bool:
        return self.C_M_upper is not None and self.C_M_upper < self.alpha_min

    @property
    def decay_status(self) -> str:
        """The direct decay condition excess < 0: 'proved', 'refuted' or 'undecided'."""
        if self.excess is None:
            return "undecided"
        if self.excess >= 0:
            return "refuted"
        return "proved" if self.excess_upper is not None and self.excess_upper < 0 else "undecided"

    @property
    def margin(self) -> float | None:
        """alpha_min / C_M found (an upper estimate of the true margin)."""
        return self.alpha_min / self.C_M if self.C_M > 0 else None

    @property
    def ultimate_bound(self) -> float | None:
        """C_N / (alpha_min - C_M) from the values found, px: an estimate, not a claim."""
        if not self.holds:
            return None
        return self.C_N / (self.alpha_min - self.C_M) if self.C_N > 0 else 0.0

    @property
    def ultimate(self) -> dict:
        """Theorem 1's ultimate bound C_N / (alpha_min - C_M) in plain sight.

        ``value`` (px, None where there is none), ``status``: 'proved' (from the
        sound upper bounds: an upper bound of it), 'found' (from the values
        found, lower bounds of C_M and C_N: the bound itself is at least this)
        or 'none' (Theorem 1's condition fails at a point found);
        ``region_radius`` (px, the largest ball |Xe| <= r in the region) and
        ``inside`` (value < region_radius; a found value outside the region
        shows that the bound itself lies outside it).
        """
        r = self.invariant_radius
        value, status = None, "none"
        if self._proved_m and self.C_M_upper is not None and self.C_N_upper is not None:
            a, up = self.alpha_min, self.C_M_upper
            value = self.C_N_upper / (a - up) if self.C_N_upper > 0 else 0.0
            status = "proved"
        elif self.holds:
            value, status = self.ultimate_bound, "found"
        inside = None if value is None or r is None else bool(value < r)
        return {"value": value, "status": status, "region_radius": r, "inside": inside}

    @property
    def ultimate_bound_proved(self) -> float | None:
        """The ultimate bound from the sound bounds, px, where it lies inside the region."""
        if not self._proved_m or self.C_M_upper is None or self.C_N_upper is None:
            return None
        bound = self.C_N_upper / (self.alpha_min - self.C_M_upper) if self.C_N_upper > 0 else 0.0
        if self.invariant_radius is not None and bound >= self.invariant_radius:
            return None  # a bound outside the region proves nothing
        return bound

    def to_dict(self) -> dict:
        return (
            {
                "holds": self.holds,
                "status": self.status,
                "decay_status": self.decay_status,
                "alpha_min": self.alpha_min,
                "margin": self.margin,
                "ultimate_bound": self.ultimate_bound,
                "ultimate_bound_proved": self.ultimate_bound_proved,
                "ultimate": self.ultimate,
                "invariant_radius": self.invariant_radius,
                "C_M": self.C_M,
                "C_M_upper": self.C_M_upper,
                "C_N": self.C_N,
                "C_N_upper": self.C_N_upper,
                "excess": self.excess,
                "excess_upper": self.excess_upper,
                "proof_run": bool(self.proof_run or self.C_M_upper is not None),
            }
            | ({} if self.delay_box is None else {"delay_box": self.delay_box})
            | ({} if self.scope is None else {"scope": self.scope.to_dict()})
        )


#: How the analysis finds its lower bounds, and how it proves its upper ones.
SEARCHED = "sampling, then local and global worst-case search"
BRANCH_AND_BOUND = "branch and bound over outward-rounded interval enclosures"


@dataclass(frozen=True)
class Constants:
    """The robustness constants of a study for a set of gains: found, and proved where asked.

    Attributes
    ----------
    study : str
    gains : tuple of float
        alpha, 1/s.
    samples, seed, dimension : int
        I.i.d. samples drawn, the seed, and the dimension of the sampled cube.
    coordinates : tuple of str
        The cube's coordinates.
    C_M, C_M_sym, C_N, excess : float
        Best values found (lower bounds; the branch and bound's where a proof ran).
    C_M_sampled, C_M_sym_sampled, C_N_sampled : float
        Maxima over the i.i.d. samples alone.
    refinement_gain : float or None
        C_M / C_M_sampled - 1: what the search added.
    certificate : Certificate
        The order-statistic statement about the i.i.d. samples (probabilistic).
    worst_case, worst_case_C_N : WorstCase or None
        The points reaching C_M and C_N, with their 3-D worlds and the truth plant's check.
    evt_estimate : EvtEstimate
        Extreme-value estimate of the supremum of the ratio (an estimate, not a bound).
    verdict : Verdict
    C_M_upper, C_M_sym_upper, C_N_upper, excess_upper, gap : float or None
        Sound upper bounds and the relative gap of C_M; None without a proof.
    proof : ProofRecord or None
        The proof's method, budget, time and per-supremum results.
    latency : LatencyBox or None
        With ``robot.latency`` > 0: the delay box the constants cover and what
        it rests on (:func:`robustvt.analysis.latency.with_latency`); None without latency.
    sampled : SampledVerdict or None
        The sampled, quantized loop's band (``robustvt cm --prove``); None where
        it was not asked.
    """

    study: str
    gains: tuple[float, ...]
    samples: int
    seed: int
    dimension: int
    coordinates: tuple[str, ...]
    C_M: float
    C_M_sampled: float
    C_M_sym: float
    C_M_sym_sampled: float
    C_N: float
    C_N_sampled: float
    refinement_gain: float | None
    certificate: Certificate
    worst_case: WorstCase
    worst_case_C_N: WorstCase | None
    evt_estimate: EvtEstimate
    excess: float
    verdict: Verdict
    C_M_upper: float | None = None
    C_M_sym_upper: float | None = None
    C_N_upper: float | None = None
    excess_upper: float | None = None
    gap: float | None = None
    proof: ProofRecord | None = field(default=None, repr=False)
    latency: LatencyBox | None = None
    sampled: SampledVerdict | None = None

    @property
    def margin(self) -> float | None:
        """alpha_min / C_M found."""
        return self.verdict.margin

    @property
    def ultimate_bound(self) -> float | None:
        """C_N / (alpha_min - C_M) from the values found, px (an estimate)."""
        return self.verdict.ultimate_bound

    @property
    def proved(self) -> bool:
        """Whether a proof ran."""
        return self.proof is not None

    @property
    def bounds(self) -> dict[str, Bound]:
        """Every number about a supremum, with its kind and method."""
        lower = BRANCH_AND_BOUND if self.proved else SEARCHED
        out = {
            "C_M": Bound(self.C_M, "lower", lower),
            "C_M_sym": Bound(self.C_M_sym, "lower", lower),
            "C_N": Bound(self.C_N, "lower", lower),
            "excess": Bound(self.excess, "lower", lower),
            "C_M_evt": Bound(
                self.evt_estimate.estimate,
                "estimate",
                self.evt_estimate.label or self.evt_estimate.note or "",
            ),
        }
        if self.proved:
            for name in ("C_M", "C_M_sym", "C_N", "excess"):
                out[f"{name}_upper"] = Bound(getattr(self, f"{name}_upper"), "upper", lower)
        return out

    def to_dict(self) -> dict:
        """The JSON of ``robustvt cm`` (without provenance and advice)."""
        out = {
            "study": self.study,
            "gains": list(self.gains),
            "samples": self.samples,
            "seed": self.seed,
            "dimension": self.dimension,
            "coordinates": list(self.coordinates),
            "C_M": self.C_M,
            "C_M_sampled": self.C_M_sampled,
            "C_M_sym": self.C_M_sym,
            "C_M_sym_sampled": self.C_M_sym_sampled,
            "C_N": self.C_N,
            "C_N_sampled": self.C_N_sampled,
            "refinement_gain": self.refinement_gain,
            "certificate": self.certificate.to_dict(),
            "worst_case": self.worst_case.to_dict(),
            "worst_case_C_N": None
            if self.worst_case_C_N is None
            else self.worst_case_C_N.to_dict(),
            "evt_estimate": self.evt_estimate.to_dict(),
            "excess": self.excess,
        }
        if self.proof is not None:  # self.proved
            out |= {
                "C_M_upper": self.C_M_upper,
                "C_M_sym_upper": self.C_M_sym_upper,
                "C_N_upper": self.C_N_upper,
                "excess_upper": self.excess_upper,
                "gap": self.gap,
                "proof": self.proof.to_dict(),
            }
        if self.latency is not None:
            out["latency"] = self.latency.to_dict()
        if self.sampled is not None:
            out["sampled"] = self.sampled.to_dict()
        return out | {
            "margin": self.margin,
            "verdict": self.verdict.to_dict(),
            "ultimate_bound": self.ultimate_bound,
        }


@dataclass(frozen=True)
class Prediction:
    """What the analysis predicts for a closed loop: the basis of a sweep cell's verdict.

    ``to_dict()`` gives its numbers; what it rests on, in words (the JSON's ``basis``):
    :func:`robustvt.output.text.sweep.prediction_basis`.

    Attributes
    ----------
    applies : bool
        Whether Theorem 1 speaks of this loop (unquantized, or quantized with law (17)).
    certified : bool
        The loop is predicted to meet its ultimate bound: it applies, alpha_min
        exceeds the C_M found, and the ultimate bound lies inside the region's
        largest invariant ball. A prediction from lower bounds, not a proof.
    status : str
        Theorem 1's verdict, 'proved', 'refuted' or 'undecided'.
    C_M, C_N : float
        The values found, 1/s and px/s.
    margin, ultimate_bound : float or None
        alpha_min / C_M and C_N / (alpha_min - C_M) (px), from the values found.
    proved : bool or None
        None: no proof ran. Else whether the loop's claim is proved: it applies,
        Theorem 1's condition is proved by sound upper bounds, and so is an
        ultimate bound inside the region (``ultimate_bound_proved``, px).
    ultimate_bound_proved : float or None
    region_radius : float or None
        The largest ball |Xe| <= r inside the region, px.
    """

    applies: bool
    certified: bool
    status: str
    C_M: float
    C_N: float
    margin: float | None
    ultimate_bound: float | None
    proved: bool | None = None
    ultimate_bound_proved: float | None = None
    region_radius: float | None = None

    @property
    def claim(self) -> str:
        """'proved', 'certified' (predicted from the values found) or 'none'."""
        return "proved" if self.proved else "certified" if self.certified else "none"

    @property
    def bound(self) -> float | None:
        """The ultimate bound a trial is held to, px: the proved one where proved."""
        return self.ultimate_bound_proved if self.proved else self.ultimate_bound

    @classmethod
    def of(cls, found: Constants, applies: bool = True) -> Prediction:
        """The prediction of an analysis, for a loop it applies to or not."""
        v = found.verdict
        bound = v.ultimate_bound
        # an ultimate bound outside the largest invariant ball of the region predicts nothing
        inside = bound is not None and v.invariant_radius is not None and bound < v.invariant_radius
        proved = None
        if found.proved:
            proved = bool(applies and v.status == "proved" and v.ultimate_bound_proved is not None)
        return cls(
            applies=bool(applies),
            certified=bool(applies and v.holds and inside),
            status=v.status,
            C_M=found.C_M,
            C_N=found.C_N,
            margin=found.margin,
            ultimate_bound=bound,
            proved=proved,
            ultimate_bound_proved=v.ultimate_bound_proved if proved else None,
            region_radius=v.invariant_radius,
        )

    def to_dict(self) -> dict:
        out = {
            "applies": self.applies,
            "certified": self.certified,
            "status": self.status,
            "C_M": self.C_M,
            "C_N": self.C_N,
            "margin": self.margin,
            "ultimate_bound": self.ultimate_bound,
            "region_radius": self.region_radius,
        }
        if self.proved is not None:  # a proof ran
            out |= {"proved": self.proved, "ultimate_bound_proved": self.ultimate_bound_proved}
        return out


@dataclass(frozen=True)
class SlowConvergence:
    """A sweep cell whose median convergence time is above a fraction of the run.

    Attributes
    ----------
    median : float
        The median convergence time, s (inf: most trials never converged).
    fraction : float
        The fraction of the duration it is above.
    duration : float
        The run's duration, s.
    """

    median: float
    fraction: float
    duration: float


@dataclass(frozen=True)
class CellSummary:
    """What a sweep observed in one cell of its grid, beside the analysis' prediction.

    Attributes
    ----------
    cell : int
        Index of the cell in the grid.
    values : dict
        The cell's value on each axis.
    trials, successes, lost : int
        Trials run, trials that met the allowed band, trials that lost the target.
    success_rate, ci_low, ci_high : float or None
        Observed rate and its 95% Clopper-Pearson interval (probabilistic).
    converged_rate : float or None
    band_median, band_q90, band_q99, band_max : float or None
        Quantiles of |band| over the trials, px (the band over the last
        ``simulation.band_fraction`` of the run).
    t_converge_median : float or None
        s; None when no trial converged.
    allowed_band : float
        The band a trial must stay within, px.
    prediction : Prediction
    allowance : dict
        Where ``allowed_band`` comes from (``source``: 'stated', the study's
        ``sweep.tolerance``; 'pinned', ``sweep.ultimate_bound``; 'proved';
        'found', the ultimate bound from the values found; 'quantization', the
        quantization band alone), the region's radius (px) and ``vacuous``:
        the band is not below the region's radius, so a trial that is not
        lost meets it whatever it does and its success says nothing.
    failure_kinds : dict
        Failed trials by kind (they add up to the failures).
    slow : SlowConvergence or None
        Set where the median convergence time is late in the run (the JSON's
        ``warnings``, in words: :func:`robustvt.output.text.sweep.cell_warnings`).

    The observation against the claim in words (the JSON's ``agreement``):
    :func:`robustvt.output.text.sweep.agreement`.
    """

    cell: int
    values: dict
    trials: int
    successes: int
    success_rate: float | None
    ci_low: float
    ci_high: float
    converged_rate: float | None
    lost: int
    band_median: float | None
    band_q90: float | None
    band_q99: float | None
    band_max: float | None
    t_converge_median: float | None
    allowed_band: float
    prediction: Prediction
    failure_kinds: dict
    slow: SlowConvergence | None = None
    allowance: dict = field(default_factory=dict)

    @property
    def failed(self) -> int:
        return self.trials - self.successes

    @property
    def vacuous(self) -> bool:
        """The allowed band is not below the region's radius: the successes say nothing."""
        return bool(self.allowance.get("vacuous", False))

    def to_dict(self) -> dict:
        return {
            "cell": self.cell,
            "values": self.values,
            "trials": self.trials,
            "successes": self.successes,
            "success_rate": self.success_rate,
            "ci_low": self.ci_low,
            "ci_high": self.ci_high,
            "converged_rate": self.converged_rate,
            "lost": self.lost,
            "band_median": self.band_median,
            "band_q90": self.band_q90,
            "band_q99": self.band_q99,
            "band_max": self.band_max,
            "t_converge_median": self.t_converge_median,
            "allowed_band": self.allowed_band,
            "allowance": self.allowance,
            "vacuous": self.vacuous,
            "prediction": self.prediction.to_dict(),
            "failure_kinds": self.failure_kinds,
        }


@dataclass(frozen=True)
class SweepSummary:
    """A sweep's cells, the chunks that failed, and the provenance of the run.

    Attributes
    ----------
    study : str
    axes : dict
        Axis name -> the values swept.
    cells : tuple of CellSummary
    failures : tuple of dict
        Chunks that raised (cell, first trial, error), kept out of the counts.
    provenance : dict
    """

    study: str
    axes: dict
    cells: tuple[CellSummary, ...]
    failures: tuple[dict, ...] = ()
    provenance: dict = field(default_factory=dict, repr=False)

    def to_dict(self) -> dict:
        """The JSON of ``robustvt sweep`` (``summary.json``)."""
        return {
            "study": self.study,
            "axes": self.axes,
            "cells": [c.to_dict() for c in self.cells],
            "failures": list(self.failures),
            "provenance": self.provenance,
        }


@dataclass(frozen=True)
class Check:
    """The independent check of designed gains: a fresh seed's analysis and search.

    Attributes
    ----------
    seed : int
    C_M, C_M_sampled, C_N : float
        Found with the fresh seed (lower bounds).
    margin : float or None
        alpha_min / C_M found.
    alpha_min_above_C_M : bool
        Theorem 1's condition at the C_M found (a prediction, not a proof).
    eta_found : float or None
        The least decay rate of the design's own condition on fresh samples and
        their search, 1/s (None for the paper's form).
    """

    seed: int
    C_M: float
    C_M_sampled: float
    C_N: float
    margin: float | None
    alpha_min_above_C_M: bool
    eta_found: float | None = None

    def ultimate_bound(self, alpha_min: float) -> float | None:
        """C_N / (alpha_min - C_M) at the values found, px (found: the bound is at least
        this); None where alpha_min is not above the C_M found."""
        if not self.alpha_min_above_C_M:
            return None
        return self.C_N / (alpha_min - self.C_M) if self.C_N > 0 else 0.0

    def to_dict(self) -> dict:
        out = {
            "seed": self.seed,
            "C_M": self.C_M,
            "C_M_sampled": self.C_M_sampled,
            "C_N": self.C_N,
            "margin": self.margin,
            "alpha_min_above_C_M": self.alpha_min_above_C_M,
        }
        if self.eta_found is not None:
            out |= {"eta_found": self.eta_found, "decay_holds": self.eta_found > 0}
        return out


@dataclass(frozen=True)
class LinearDetails:
    """What a convex design (min-gain, max-decay, min-bound) made, beside its gains.

    Attributes
    ----------
    form, condition : str
        'lp' or 'lmi'; 'theorem1' or 'decay'.
    margin : float
        Theorem 1's design margin: alpha_min >= (1 + margin) ratio + eta on the samples.
    eta : float
        The decay rate met on the design samples, 1/s.
    C_N, ultimate_bound : float
        The largest |c| found at the gains (px/s) and C_N / eta (px).
    bound_inside_region : bool or None
    status : str
        The solver's status (the JSON adds where constraint generation stopped:
        :func:`robustvt.output.text.design.solver_status`).
    generation_converged, search_converged : bool
    violated_at_stop : int
    solver : str
    solve_time_s : float
    rounds, working_set, samples, adversarial_added : int
    paper_gains : dict
        The paper's gain sets and the decay rate each meets on the samples.
    worlds_added : int
        Worlds found by other stages (search, proof, falsify, sweep) that joined the
        constraints; 0 adds no key to ``gains.json``.
    latency : dict or None
        The delay box the design was sized for (docs/model.md §11).
    """

    form: str
    condition: str
    margin: float
    eta: float
    C_N: float
    ultimate_bound: float
    bound_inside_region: bool | None
    status: str
    generation_converged: bool
    violated_at_stop: int
    search_converged: bool
    solver: str
    solve_time_s: float
    rounds: int
    working_set: int
    samples: int
    adversarial_added: int
    paper_gains: dict
    worlds_added: int = 0
    latency: dict | None = None

    def to_dict(self) -> dict:
        return _details_dict(self)


@dataclass(frozen=True)
class PaperDetails:
    """What the paper's form (a scale along a gain direction) made, beside its gains.

    Attributes
    ----------
    direction : list of float
    scale : float
    scale_free : bool
        C_M scales with the gains (static target): every scale passes.
    scale_max : float or None
    scale_min : float or None
        The least scale that passes on the samples (None: the scale is free);
        ``scale`` is just above it. Not in the JSON, whose ``statement`` says it
        (:func:`robustvt.output.text.design.paper_scale_statement`).
    rounds, samples, adversarial_added, worlds_added : int
    latency : dict or None
    """

    direction: list
    scale: float
    scale_free: bool
    scale_max: float | None
    rounds: int
    samples: int
    adversarial_added: int
    worlds_added: int = 0
    latency: dict | None = None
    scale_min: float | None = field(default=None, metadata={"json": False})

    #: The paper's form is Theorem 1's condition on the exact directions.
    form = "lp"
    condition = "theorem1"
    eta = None
    search_converged = True

    def to_dict(self) -> dict:
        return _details_dict(self)


def _details_dict(d) -> dict:
    from dataclasses import fields

    # a field marked json=False is for the text layer only (PaperDetails.scale_min)
    out = {f.name: getattr(d, f.name) for f in fields(d) if f.metadata.get("json", True)}
    if not out["worlds_added"]:
        del out["worlds_added"]
    if out["latency"] is None:
        del out["latency"]
    return out


@dataclass(frozen=True)
class Design:
    """Designed gains with their certificate, independent check, Pareto front and proof.

    Attributes
    ----------
    objective : str
    gains : tuple of float
        alpha, 1/s.
    certificate : ScenarioCertificate
        The scenario statement about the design's samples (probabilistic), and
        what it covers.
    check : Check
    details : LinearDetails or PaperDetails
        What the objective made beside the gains (the form and condition, eta,
        C_N and the ultimate bound, the solver's status and rounds; or the
        paper form's direction and scale).
    pareto : dict or None
        The Pareto front of decay rate against gain size, where computed.
    proof : dict or None
        The proof of the design's condition (``robustvt gains --prove``); its
        ``verdict`` a :class:`Verdict` (its dict in the JSON).
    """

    objective: str
    gains: tuple[float, ...]
    certificate: ScenarioCertificate
    check: Check
    details: LinearDetails | PaperDetails
    pareto: dict | None = None
    proof: dict | None = None

    def to_dict(self) -> dict:
        """``gains.json`` (without provenance)."""
        out = {"objective": self.objective, **self.details.to_dict(), "gains": list(self.gains)}
        out |= {"certificate": self.certificate.to_dict(), "check": self.check.to_dict()}
        if self.pareto is not None:
            out["pareto"] = self.pareto
        if self.proof is not None:
            out["proof"] = self.proof | {"verdict": self.proof["verdict"].to_dict()}
        return out


@dataclass(frozen=True, eq=False)
class ScenarioCertificate(_Record):
    """The scenario bound (Campi and Garatti) of a design on its i.i.d. samples: probabilistic.

    Attributes
    ----------
    eps : float
        A fresh sample violates the design's condition with probability at most
        eps, with confidence 1 - beta (where ``met``).
    beta : float
    decision_variables, samples : int
    form, condition : str
        The design's form ('lp' or 'lmi') and condition ('theorem1' or 'decay').
    met : bool
        Whether the design meets its own samples (constraint generation converged);
        without it there is no bound (``eps`` None in the JSON).
    adversarial : int
        Points added beside the i.i.d. samples (a search's, other stages' worlds):
        the bound does not cover them.

    In words (the JSON's ``statement``):
    :func:`robustvt.output.text.design.scenario_statement`.
    """

    eps: float
    beta: float
    decision_variables: int
    samples: int
    form: str
    condition: str
    met: bool = True
    adversarial: int = 0

    def to_dict(self) -> dict:
        return {
            "eps": self.eps if self.met else None,
            "beta": self.beta,
            "decision_variables": self.decision_variables,
            "samples": self.samples,
            "kind": "probabilistic",
        }


#: What a stage's conclusion rests on: a proof, a refutation (a point reached), or values found.
EVIDENCE = ("proved", "refuted", "found")


@dataclass(frozen=True)
class GainsVerdict:
    """The best a run knows of one gain set: proved, refuted or found, and by which stage.

    Attributes
    ----------
    gains : tuple of float
        alpha, 1/s.
    evidence : {'proved', 'refuted', 'found'}
        'proved': a sound upper bound of C_M below alpha_min (and where C_N > 0, an
        ultimate bound proved inside the region); 'refuted': a point
        (a world) reaches C_M >= alpha_min, or a claimed loop failed; 'found':
        alpha_min above every C_M found, a lower bound only.
    stage : str
        The stage whose result this is (the deepest that spoke).
    C_M : float
        The largest C_M found at the gains, 1/s.
    margin : float or None
        alpha_min / C_M found.
    basis : {'verdict', 'check', 'world'}
        What it rests on: an analysis' ``verdict``; the design's independent
        ``check`` (``seed``: its seed, where the statement names it); a ``world``
        another stage found, reaching ``C_M``.
    verdict : Verdict or None
        The analysis' verdict (basis 'verdict').
    seed : int or None

    The stage's own words (the JSON's ``statement``):
    :func:`robustvt.output.text.constants.gains_verdict_statement`.
    """

    gains: tuple[float, ...]
    evidence: Evidence
    stage: str
    C_M: float
    margin: float | None
    basis: Literal["verdict", "check", "world"] = "verdict"
    verdict: Verdict | None = None
    seed: int | None = None

    @property
    def refuted(self) -> bool:
        return self.evidence == "refuted"

    def to_dict(self) -> dict:
        return {
            "gains": list(self.gains),
            "evidence": self.evidence,
            "stage": self.stage,
            "C_M": self.C_M,
            "margin": self.margin,
        }


#: The kinds of finding of a bracket (:class:`BracketFinding`).
FindingKind = Literal["certified_broken", "proved_broken", "proved_beyond"]


@dataclass(frozen=True)
class BracketFinding:
    """Where a bracket's claims and falsify disagree, as numbers (the text layer words it:
    :func:`robustvt.output.text.falsify.finding_line`).

    Attributes
    ----------
    kind : {'certified_broken', 'proved_broken', 'proved_beyond'}
        A scale certified by the sampled analysis that falsify broke; a scale whose
        ``condition`` is proved that falsify broke; a condition proved up to a scale
        more severe than the least severe broken one.
    axis : str
    scale : float
        The scale broken ('certified_broken', 'proved_broken'), or the most severe
        proved ('proved_beyond').
    condition : str or None
        'theorem1' or 'decay' (the proved kinds).
    failure : str or None
        falsify's kind of failure at ``scale`` (the broken kinds).
    broken : float or None
        The least severe broken scale ('proved_beyond').
    """

    kind: FindingKind
    axis: str
    scale: float
    condition: str | None = None
    failure: str | None = None
    broken: float | None = None


#: The kinds of suggestion of the advice (:class:`NextStep`).
NextKind = Literal["designed", "relaxation", "scale", "driver", "c_n", "no_relaxation"]


@dataclass(frozen=True)
class NextStep:
    """One suggestion of the advice, as numbers; :mod:`robustvt.output.text.advice` words it.

    Attributes
    ----------
    kind : {'designed', 'relaxation', 'scale', 'driver', 'c_n', 'no_relaxation'}
        'designed': what to do with the designed gains (``data['verdict']``, a
        :class:`GainsVerdict`); 'relaxation': a change that makes the design
        succeed (a row of ``Advice.relaxations``); 'scale': the shrink of the box
        at which the study's gains pass (``gains``, 1/s, and ``Advice.certified_scale``'s
        keys); 'driver': the uncertain quantity that drives C_M most (``quantity``,
        ``tied``, ``C_M_all``, ``C_M``, 1/s, ``passes``, ``alpha_min``, 1/s);
        'c_n': one of C_N's drivers (``C_N_all``, px/s, ``bound_all``,
        ``region_radius``, px, and a row of ``Advice.c_n_sensitivity``);
        'no_relaxation': no relaxation tried makes the design succeed.
    data : dict
    """

    kind: NextKind
    data: dict = field(default_factory=dict)


@dataclass(frozen=True, eq=False)
class Advice(_Record):
    """What to do next, measured (:func:`robustvt.design.advice.advise`).

    Attributes
    ----------
    next : tuple of str
        Sentences, the most helpful first; each says whether it rests on a proof,
        a refutation or values found. Written from ``steps`` by the text layer
        (:func:`robustvt.output.text.advice.worded`); empty until then.
    steps : tuple of NextStep
        The suggestions as numbers, the most helpful first (not in the JSON:
        ``next`` says them).
    sensitivity, c_n_sensitivity, certified_scale : dict or None
        C_M with each quantity removed, C_N and the ultimate bound with each of
        C_N's drivers removed, the largest shrink of the box that passes.
    relaxations : tuple of dict
    budget : dict or None
        The advice's own budget (samples, seconds) and what it skipped.
    designed : GainsVerdict or None
        The run's best information on the designed gains the advice speaks of.
    """

    next: tuple[str, ...] = ()
    steps: tuple[NextStep, ...] = ()
    sensitivity: dict | None = None
    certified_scale: dict | None = None
    relaxations: tuple[dict, ...] = ()
    designed: GainsVerdict | None = None
    c_n_sensitivity: dict | None = None
    budget: dict | None = None

    def to_dict(self) -> dict:
        out = {
            "next": list(self.next),
            "sensitivity": self.sensitivity,
            "c_n_sensitivity": self.c_n_sensitivity,
            "certified_scale": self.certified_scale,
            "relaxations": list(self.relaxations),
            "budget": self.budget,
        }
        if self.designed is not None:
            out["designed"] = self.designed.to_dict()
        return out


@dataclass(frozen=True)
class StageRecord:
    """What one stage of ``robustvt run`` or ``cm`` got of the budget and did with it.

    Attributes
    ----------
    name : str
    share : float
        Its fraction of the budget left when it started (0 to 1); 0 for a stage the
        budget does not count (``robustvt.pipeline.UNCOUNTED``: loading the kernels).
    allotted : float
        Its seconds of the budget.
    seconds : float
        Wall time it took.
    cut : bool
        Whether it stopped short of what the study asks because its share ran out.
    note : str
        What it did or, cut, what it left undone (worded by
        :mod:`robustvt.output.text.budget`).

    :func:`robustvt.output.text.constants.stage_line` says it in words.
    """

    name: str
    share: float
    allotted: float
    seconds: float
    cut: bool
    note: str = ""

    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "share": self.share,
            "allotted": self.allotted,
            "seconds": self.seconds,
            "cut": self.cut,
            "note": self.note,
        }


@dataclass(frozen=True)
class RunReport:
    """What ``robustvt run`` found for a study: its stages' results, side by side, each once.

    Attributes
    ----------
    study, description : str
    seed : int
    cm : Constants
        The study's gains analysed (and proved within the verdict's share of the budget).
    design : Design or None
        The designed gains; None where the design is infeasible (``infeasible`` says why).
    infeasible : str or None
    sweep : SweepSummary
    own_gains : list of float
        The study's gains, 1/s.
    bracket : dict
        ``bracket.json``: proved, certified, not broken, broken along the axis.
    findings : tuple of str
    advice : Advice or None
    worst_case_runs : dict
        Gain set -> the worst case simulated (its outcomes).
    provenance : dict
    designed_verdict : GainsVerdict or None
        The run's best information on the designed gains (after every stage).
    stages : tuple of StageRecord
        What each stage got of the budget, took, and whether it was cut.
    budget : float or None
        The run's wall-clock budget, s.
    worlds : int
        Worlds found by the stages that joined the design's constraints.
    """

    study: str
    description: str
    seed: int
    cm: Constants
    design: Design | None
    infeasible: str | None
    sweep: SweepSummary
    own_gains: list
    bracket: dict
    findings: tuple[str, ...]
    advice: Advice | None
    worst_case_runs: dict
    provenance: dict
    designed_verdict: GainsVerdict | None = None
    stages: tuple[StageRecord, ...] = ()
    budget: float | None = None
    worlds: int = 0

    @property
    def designed_gains(self) -> list | None:
        """The designed gains, 1/s (None without a design)."""
        return None if self.design is None else list(self.design.gains)

    def gains_dict(self) -> dict:
        """``gains.json`` without provenance: the design, or ``{'infeasible': why}``."""
        return {"infeasible": self.infeasible} if self.design is None else self.design.to_dict()

    def to_dict(self) -> dict:
        """``report.json``."""
        prov = {"provenance": self.provenance}
        return {
            "study": self.study,
            "description": self.description,
            "seed": self.seed,
            "cm": self.cm.to_dict() | prov,
            "gains": self.gains_dict() | prov,
            "sweep": self.sweep.to_dict(),
            "own_gains": self.own_gains,
            "designed_gains": self.designed_gains,
            "designed_verdict": None
            if self.designed_verdict is None
            else self.designed_verdict.to_dict(),
            "bracket": self.bracket,
            "findings": list(self.findings),
            "advice": None if self.advice is None else self.advice.to_dict(),
            "budget": self.budget,
            "stages": [st.to_dict() for st in self.stages],
            "worlds_fed": self.worlds,
            "worst_case_runs": self.worst_case_runs,
            "provenance": self.provenance,
        }
