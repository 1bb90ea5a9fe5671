"""Sound upper bounds of C_M, C_M^sym, C_N and the Lyapunov excess, by branch and bound.

The analysis of :mod:`robustvt.analysis.constants` finds *lower* bounds of each
supremum (the best value sampled or searched). This module proves the other
side: an upper bound that no point of the study's region exceeds, whatever
the floating-point rounding. Over a box of the uncertain quantities and the
states, :mod:`robustvt.analysis.intervals` encloses the value and its gradient; the
bound of a box is the tighter of the natural enclosure and the mean-value
form f(c) + grad f(box) . (box - c), taken about Baumann's centre c (the
point of the box that makes its linear term least: the corner where a
monotone coordinate is largest), where the box's lower bound is evaluated
too, and (:data:`SLOPES`) the slope form f(c') + s(box) . (box - c') about
the box's midpoint c', whose slopes are about half as wide as the gradient's
(:mod:`robustvt.analysis.intervals`). Boxes are processed best first, in
batches, compiled and parallel: a box whose bound cannot beat the best lower
bound is pruned; a box wholly inside the region on which the value is
monotone in a coordinate collapses to the face where it is largest; any
other is split in two along the coordinate that contributes most to its
overestimate. The upper bound at any moment is the largest bound of the
boxes left (or the pruning threshold), so the result is anytime.

States are written as X = Xbar - rho n with n on a face of the cube
[-1, 1]^3 (|n|_inf = 1) and rho >= 0: every state of the ball |Xe| <= radius
has such a form, and the ratio Xe' M Xe / |Xe|^2 = n' M n / |n|^2 has no 0/0
at Xe = 0. lambda_max(sym M) is bounded per box from the symmetric interval
matrix that encloses sym M over it (each entry's natural enclosure cut by its
slope form): the largest of the float eigenvalues of its four vertex matrices
(Hertz's), each plus a margin under which mu I - S is proved positive definite
(Sylvester's minors, outward-rounded). Boxes that leave the region (the ball, the
clipping box and the image, the singularity guard) are dropped when wholly
outside and bounded whole otherwise: a superset, so still sound.

Kinds (as :class:`robustvt.analysis.constants.DeficitTerms` computes them):

- ``ratio``: Xe' M Xe / |Xe|^2, supremum C_M;
- ``sym``: lambda_max(sym M), supremum C_M^sym;
- ``c_norm``: |c|, supremum C_N;
- ``excess``: Xe' (M - diag(alpha)) Xe / |Xe|^2, whose supremum below 0
  proves V' <= excess |Xe|^2 < 0 (wherever c = 0), the direct decay condition;
- ``rate+[i]``, ``rate-[i]``: +-X_i' + sum_j |B_ij| e_j under the law (e the
  quantizer's and deadband's command error), and ``standing+[i]``,
  ``standing-[i]``: +-X_i' with u = 0, which prove a latency's delay box
  (:func:`robustvt.analysis.latency.prove_rate`, docs/model.md §11).

The controller measures X^ = (x + dx, y + dy, (d_x + dd)(1 + width.rel) +
width.abs), dX the latency's ``delay`` (zero without latency), and computes
its model at X^; the region is the true X's. A delay box from a rate found
(not proved) admits no bound of the constants: :class:`Problem` refuses it.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import numba
import numpy as np

from robustvt import checks
from robustvt.analysis.enclosures import (
    _KIND_CODE,
    _S,
    ALL_KINDS,
    CHUNK,
    KINDS,
    RATE_KINDS,
    SLOTS,
    STANDING_KINDS,
    _baumann_centre,  # noqa: F401 (re-exported: the enclosure's tests)
    _evaluate_parallel,
    slot_names,
    threads,
)
from robustvt.errors import InputError
from robustvt.model.quantities import columns
from robustvt.study.space import Samples, Space

__all__ = [
    "ALL_KINDS", "KINDS", "RATE_KINDS", "STANDING_KINDS", "Problem", "Search", "SupremumBound",
    "bound_supremum", "boxes_to_decide", "close_gaps", "decide_verdicts", "next_to_run", "prove",
    "thresholds",
]  # fmt: skip


# --- the problem --------------------------------------------------------------

#: The slots the mirror x -> -x leaves alone (by the name before the dot): the
#: camera's and the robot's parameters, the tilt and its bias, the width error, the
#: state's coordinates (rho, and n on the faces, whose x-component is mirrored). A
#: velocity, dA, dB, dC or a delay in a study keeps the whole domain.
MIRROR_SLOTS = ("fx", "fy", "W", "dy", "D", "tilt_bias", "width", "phi", "rho", "n[0]", "n[1]")

#: Whether a problem bounds its boxes by the slope form too (a third more work per box,
#: a far tighter bound where the boxes are wide: benchmarks/bounds.py --family measures it).
SLOPES = True


@dataclass
class _Slots:
    """A problem's slots as they are filled: each a coordinate of the box or a constant."""

    coord: np.ndarray  # per slot, its coordinate's index or -1
    constv: np.ndarray  # per slot, its constant value
    names: list
    lo: list
    hi: list

    def add(self, slot, a, b):
        """Slot ``slot`` a coordinate over [a, b], or the constant a where b <= a."""
        if b > a:
            self.coord[_S[slot]] = len(self.names)
            self.names.append(slot)
            self.lo.append(float(a))
            self.hi.append(float(b))
        else:
            self.constv[_S[slot]] = a


@dataclass(frozen=True)
class Problem:
    """One supremum over a study's region, as a box of named coordinates.

    Parameters
    ----------
    space : Space
        The study's uncertain quantities and states.
    alpha : array_like, shape (3,)
        Gains, 1/s.
    kind : str
        One of :data:`KINDS` (the constants), :data:`RATE_KINDS` (``rate+[i]``,
        ``rate-[i]``: +-X'_i + sum_j |B_ij| e_j under the law, px/s, e the
        command error of :func:`robustvt.analysis.latency.command_error`) or
        :data:`STANDING_KINDS` (``standing+[i]``, ``standing-[i]``: +-X'_i with
        u = 0, the region the true state's alone).
    slopes : bool, optional
        Bound each box by the slope form about its midpoint too, where it is
        tighter than the natural and mean-value forms
        (:mod:`robustvt.analysis.intervals`); default :data:`SLOPES`.

    Attributes
    ----------
    names : tuple of str
        Coordinate names: uncertain quantities as in :class:`Space`
        (``fx.rel``, ``velocity.rel[0]``, ...), then ``phi``, ``theta`` (only
        where the target moves or V^ has an absolute error: else it changes
        nothing), ``speed``, ``direction``, ``rho`` (|Xe|_inf, px), ``n[0]``, ``n[1]``
        (the direction of Xe on a cube face).
    lower, upper : ndarray, shape (d,)
        The box.
    faces : ndarray of int, shape (k, 2)
        The cube faces of n the box is split into at the start (the second column 0).
    mirror : bool
        Whether x -> -x maps the problem to itself (:meth:`_mirrored`): then only the
        half n_x >= 0 is searched (:meth:`initial_boxes`).
    """

    space: Space
    alpha: np.ndarray
    kind: str
    slopes: bool | None = None
    names: tuple = field(init=False)
    lower: np.ndarray = field(init=False)
    upper: np.ndarray = field(init=False)
    faces: np.ndarray = field(init=False)
    coord: np.ndarray = field(init=False, repr=False)
    constv: np.ndarray = field(init=False, repr=False)
    geom: np.ndarray = field(init=False, repr=False)
    rho_cap: np.ndarray = field(init=False, repr=False)
    state_axes: np.ndarray = field(init=False, repr=False)
    free_axes: np.ndarray = field(init=False, repr=False)
    mirror: bool = field(init=False, repr=False)

    def __post_init__(self):
        self._refuse()
        object.__setattr__(self, "slopes", bool(SLOPES if self.slopes is None else self.slopes))
        space, study = self.space, self.space.study
        slots = _Slots(np.full(len(SLOTS), -1, dtype=np.int64), np.zeros(len(SLOTS)), [], [], [])
        for name, kinds in study.uncertainty.intervals().items():
            for rel_or_abs, (err_lo, err_hi) in kinds.items():
                for slot, lo_j, hi_j in zip(
                    slot_names(name, rel_or_abs, len(err_lo)), err_lo, err_hi, strict=True
                ):
                    slots.add(slot, lo_j, hi_j)  # an interval of zero width: a constant
        box_lo, box_hi = space._box()
        xbar = np.asarray(space.xbar, dtype=float)
        radius2, rho_max = self._reach(box_lo, box_hi, xbar)
        faces_m = self._add_state(slots, rho_max)
        # the kernel reads three gains: fewer would read past the array
        object.__setattr__(self, "alpha", checks.gains(self.alpha))
        object.__setattr__(self, "names", tuple(slots.names))
        object.__setattr__(self, "lower", np.array(slots.lo))
        object.__setattr__(self, "upper", np.array(slots.hi))
        faces = np.array([(f, g) for f in range(6) for g in faces_m], dtype=np.int64)
        # on face f, X_k = xbar_k - rho n_k with n_k = +-1 fixed: the clipping box caps rho
        rho_cap = np.empty(6)
        for f in range(6):
            k = f // 2
            room = xbar[k] - box_lo[k] if f % 2 == 0 else box_hi[k] - xbar[k]
            rho_cap[f] = min(rho_max, max(room, 0.0))
        object.__setattr__(self, "faces", faces)
        object.__setattr__(self, "coord", slots.coord)
        object.__setattr__(self, "constv", slots.constv)
        from robustvt.model.quantization import command_error

        error = command_error(study) if self.kind in RATE_KINDS else np.zeros(3)
        geom = np.array([radius2, *box_lo, *box_hi, study.simulation.sigma_min, *error])
        object.__setattr__(self, "geom", geom)
        object.__setattr__(self, "rho_cap", rho_cap)
        object.__setattr__(self, "mirror", self._mirrored(xbar, box_lo, box_hi))
        self._axes()

    def _refuse(self):
        """Refuse a kind not known, and a study whose latency this problem cannot cover."""
        if self.kind not in ALL_KINDS:
            raise InputError(f"kind: expected one of {', '.join(ALL_KINDS)}, got {self.kind!r}")
        study = self.space.study
        if study.robot.latency_max > 0:
            # the latency enters as a delay box sized by its rate (latency.with_latency)
            raise InputError(
                "robot.latency: a proof covers the latency through its delay box; analyse the "
                "study (analysis.constants.analyse, prove=True), which sizes and proves the box"
            )
        if study._delay_box == "found" and self.kind in KINDS:  # (the rate kinds prove it)
            # a box from a sampled rate: a bound over it would rest on a value found
            raise InputError(
                "robot.latency: its delay box rests on a rate found (a lower bound of the "
                "supremum), not proved, so there is no proof over it; drop --prove (set "
                "analysis.prove_boxes = 0 for robustvt run): the values found stand, as lower "
                "bounds"
            )

    def _mirrored(self, xbar, box_lo, box_hi) -> bool:
        """Whether the mirror x -> -x maps the problem to itself, value for value
        (docs/model.md §8): a constant's kind, a static target, xbar_x = 0, a clipping box
        symmetric in x, and no slot but those the mirror leaves alone (:data:`MIRROR_SLOTS`).

        Then B(P X) = P B(X) Q with P = diag(-1, 1, 1), Q = diag(1, -1, 1) (the entries
        odd in x_i are those where P_i Q_j = -1), so B^ the same, E = (B^ - B) B^^-1 ->
        P E P, M -> P M P, c -> P c and Xe -> P Xe: every kind's value is unchanged, and
        the ball, the clipping box and the guard map to themselves.
        """
        # (a moving target's speed and direction are slots the mirror does not allow
        # either: the first test is a guard, not the only one)
        if self.kind not in KINDS or self.space.study.target.motion != "static":
            return False
        if xbar[0] != 0.0 or box_lo[0] != -box_hi[0]:
            return False
        used = (self.coord >= 0) | (self.constv != 0.0)
        used[_S["theta"]] = False  # a constant of no effect: V = V^ = 0 exactly (static)
        return all(SLOTS[k].split(".")[0] in MIRROR_SLOTS for k in np.flatnonzero(used))

    def _reach(self, box_lo, box_hi, xbar):
        """The ball's radius^2 (-1 for the box alone) and the largest rho of the region."""
        region = self.space.study.region
        if region.radius is not None:
            return region.radius**2, region.radius
        if not np.all(np.isfinite(box_hi)):
            raise InputError("region: unbounded; give d_x (and x_i, y_i) ranges for a proof")
        return -1.0, float(np.max(np.maximum(xbar - box_lo, box_hi - xbar)))

    def _add_state(self, slots, rho_max):
        """The state's coordinates (phi, theta, the target's, rho, n, m); the faces of m."""
        study = self.space.study
        region, target = study.region, study.target
        coord, constv, add = slots.coord, slots.constv, slots.add
        add("phi", *region.phi)
        # theta (and the heading bias) enter only through the target's velocity V and
        # the controller's V^ = V (1 + rel) + abs: with a static target and no absolute
        # velocity error both are exact zeros and theta no coordinate (a constant)
        velocity_abs = [_S[f"velocity.abs[{k}]"] for k in range(3)]
        moves = target.motion != "static" or any(
            coord[k] >= 0 or constv[k] != 0.0 for k in velocity_abs
        )
        if moves:
            add("theta", *region.theta)
        else:
            constv[_S["theta"]] = 0.5 * (region.theta[0] + region.theta[1])
        if target.motion != "static":
            add("speed", *target.speed_range)
            add("direction", *target.direction)
        add("rho", 0.0, rho_max)
        add("n[0]", -1.0, 1.0)
        add("n[1]", -1.0, 1.0)
        # (sym: lambda_max of the box's symmetric interval matrix, no second direction m)
        return [0]

    def _axes(self):
        """The state's axes, and those the region does not depend on (free to collapse)."""
        names = self.names
        state = [j for j, n in enumerate(names) if n in ("rho", "n[0]", "n[1]", "phi")]
        object.__setattr__(self, "state_axes", np.array(state, dtype=np.int64))
        # the region does not depend on these: monotone in one, the box may collapse
        # even where it is partly outside the region
        constrained = ("rho", "n[0]", "n[1]", "phi", "tilt_bias", "width.rel", "width.abs")
        constrained += ("delay[1]", "delay[2]")  # the measured y and d_x: the guard
        free = np.array([n not in constrained for n in names])
        object.__setattr__(self, "free_axes", free)

    def initial_boxes(self):
        """The starting boxes, one per face: (lower, upper, faces).

        Where :attr:`mirror`, half of them: the supremum over n_x >= 0 is the supremum
        (face 1, n_x = -1, is face 0's mirror image; on faces 2 to 5 n[0] is n_x).
        """
        faces = self.faces.copy()
        if self.mirror:
            faces = faces[faces[:, 0] != 1]
        k = len(faces)
        lo = np.tile(self.lower, (k, 1))
        hi = np.tile(self.upper, (k, 1))
        j = self.names.index("rho")
        hi[:, j] = np.maximum(lo[:, j], np.minimum(hi[:, j], self.rho_cap[faces[:, 0]]))
        if self.mirror:
            lo[faces[:, 0] >= 2, self.names.index("n[0]")] = 0.0
        return lo, hi, faces

    @property
    def dim(self) -> int:
        return len(self.names)

    def nominal_vector(self) -> np.ndarray:
        nom = self.space.nominal
        return np.array([nom.fx, nom.fy, nom.W, nom.dy, nom.D])

    def evaluate(self, lo, hi, face, *, centres=False):
        """Bounds of the boxes [lo, hi] on their faces.

        Parameters
        ----------
        lo, hi : ndarray, shape (n, d)
        face : ndarray of int, shape (n, 2)
        centres : bool
            Also return each box's centre, the point of the box about which the
            mean-value form is taken (Baumann's centre) and the lower bound is
            evaluated; default False.

        Returns
        -------
        out : ndarray, shape (n, 4)
            Upper bound, lower bound at the centre, status of the box and of
            its centre (0 outside the region, 1 partly, 2 inside).
        grad : ndarray, shape (n, 2, d)
            Enclosure of the gradient over each box.
        centre : ndarray, shape (n, d)
            Only with ``centres``.
        """
        lo, hi = np.ascontiguousarray(lo, float), np.ascontiguousarray(hi, float)
        face = np.ascontiguousarray(face, dtype=np.int64)
        _check_boxes(lo, hi, face, self.dim)  # the kernel reads d coordinates and two faces
        out = np.empty((len(lo), 4))
        grad = np.zeros((len(lo), 2, self.dim))
        where = np.empty_like(lo)
        # boxes outside the region cost a fraction of the others: chunks of a few boxes,
        # taken by whichever thread is free, keep both cores busy to the end of a batch
        with numba.parallel_chunksize(CHUNK), threads(len(lo)):
            self._kernel(_evaluate_parallel, lo, hi, face, out, grad, where)
        return (out, grad, where) if centres else (out, grad)

    def _kernel(self, kernel, lo, hi, face, out, grad, where):
        kernel(
            lo,
            hi,
            face,
            _KIND_CODE[self.kind],
            self.coord,
            self.constv,
            self.alpha,
            self.nominal_vector(),
            np.asarray(self.space.xbar, dtype=float),
            self.geom,
            self.slopes,
            out,
            grad,
            where,
        )

    def restrict(self, faces=None, **ranges) -> Problem:
        """A copy with some coordinates narrowed to ``(lo, hi)`` or fixed to a value (a slice),
        and optionally fewer starting faces (an array of shape (k, 2))."""
        lower, upper = self.lower.copy(), self.upper.copy()
        for name, value in ranges.items():
            j = self.names.index(name)
            lo, hi = (value, value) if np.isscalar(value) else value
            if not self.lower[j] <= lo <= hi <= self.upper[j]:
                raise InputError(f"{name}: [{lo}, {hi}] is not inside [{lower[j]}, {upper[j]}]")
            lower[j], upper[j] = lo, hi
        copy = object.__new__(Problem)
        faces = self.faces if faces is None else np.atleast_2d(np.asarray(faces, dtype=np.int64))
        # (a slice need not be its own mirror image: the whole of it is searched)
        copy.__dict__.update(self.__dict__, lower=lower, upper=upper, faces=faces, mirror=False)
        return copy

    def samples(self, z, faces) -> Samples:
        """The points z (n, d) on their faces (n, 2) as :class:`Samples`, for the float path."""
        z = np.atleast_2d(np.asarray(z, dtype=float))
        faces = np.atleast_2d(faces)
        n = len(z)
        slot = np.tile(self.constv, (n, 1))
        used = self.coord >= 0
        slot[:, used] = z[:, self.coord[used]]
        nom = self.space.nominal

        def value(name):
            return slot[:, _S[name]]

        def physical(name):
            base = getattr(nom, name)
            return base * (1 + value(f"{name}.rel")) + value(f"{name}.abs")

        axis, sign = faces[:, 0] // 2, np.where(faces[:, 0] % 2 == 0, 1.0, -1.0)
        direction = np.empty((n, 3))
        free = np.column_stack([value("n[0]"), value("n[1]")])
        for k in range(3):
            at = axis == k
            others = [j for j in range(3) if j != k]
            direction[at, k] = sign[at]
            direction[np.ix_(at, others)] = free[at]
        X = np.asarray(self.space.xbar, dtype=float) - value("rho")[:, None] * direction
        psi = value("theta") + value("direction")
        V = value("speed")[:, None] * np.column_stack([np.sin(psi), np.zeros(n), np.cos(psi)])
        values = {}
        for c, q in columns().items():
            if q.enters == "plant":
                values[c] = physical(c)
                continue
            kind = "abs" if c == q.name else c.rsplit("_", 1)[1]
            index = [_S[k] for k in slot_names(q.name, kind, q.components)]
            values[c] = slot[:, index].reshape(n, *q.shape)
        return Samples(u=z, X=X, phi=value("phi"), theta=value("theta"), V=V, values=values)

    def cube(self, z, faces) -> np.ndarray:
        """The points z (n, d) on their faces as points of the study's unit cube
        (:meth:`Space.decode` maps them back), for the worst-case searches."""
        from scipy.stats import truncnorm

        samples = self.samples(z, faces)
        z = np.atleast_2d(z)
        slot = np.tile(self.constv, (len(z), 1))
        used = self.coord >= 0
        slot[:, used] = z[:, self.coord[used]]
        u = np.full((len(z), self.space.dim), 0.5)
        for sl, spec in self.space._decoders:
            kind = spec[0]
            if kind == "ball":
                y = (np.asarray(self.space.xbar) - samples.X) / spec[1]
                inf = np.abs(y).max(axis=1, keepdims=True)
                two = np.sqrt((y * y).sum(axis=1, keepdims=True))
                u[:, sl] = 0.5 * (y * two / np.maximum(inf, 1e-300) + 1)
            elif kind == "box":
                lo, hi = spec[2]
                u[:, sl] = ((samples.X[:, spec[1]] - lo) / (hi - lo))[:, None] if hi > lo else 0.5
            elif kind == "range":
                lo, hi = spec[2]
                u[:, sl] = ((slot[:, _S[spec[1]]] - lo) / (hi - lo))[:, None] if hi > lo else 0.5
            elif kind != "fixed":
                name, rel_or_abs, bound, centre, half = spec
                names = slot_names(name, rel_or_abs, sl.stop - sl.start)
                t = (slot[:, [_S[n] for n in names]] - centre) / np.where(half > 0, half, 1.0)
                if bound.distribution == "uniform":
                    u[:, sl] = 0.5 * (t + 1)
                else:
                    sig = bound.sigma
                    u[:, sl] = truncnorm.cdf(t, -1 / sig, 1 / sig, scale=sig)
        return np.clip(u, 0.0, 1.0)


def _check_boxes(lo, hi, face, dim: int) -> None:
    """Boxes the kernel may read: (n, d) ends with lo <= hi, no NaN, faces (n, 2) in 0..5."""
    n = len(lo)
    if lo.shape != (n, dim) or hi.shape != (n, dim) or face.shape != (n, 2):
        raise InputError(
            f"boxes: expected lo, hi of shape ({n}, {dim}) and faces ({n}, 2), got "
            f"{lo.shape}, {hi.shape}, {face.shape}"
        )
    if n and (not np.all(lo <= hi) or face.min() < 0 or face.max() > 5):  # NaN fails lo <= hi
        raise InputError("boxes: each needs lo <= hi (no NaN) and faces in 0..5")


# --- branch and bound ---------------------------------------------------------


@dataclass(frozen=True)
class SupremumBound:
    """A supremum bracketed: lower <= sup <= upper, the upper bound sound.

    Attributes
    ----------
    kind : str
    lower : float
        Best value found (a lower bound of the supremum).
    upper : float
        Sound upper bound of the supremum over the whole region.
    gap : float
        (upper - lower) / |lower| (upper / lower - 1 for a positive lower); 0
        where both are 0, inf where only the lower is.
    reached : bool
        Whether the target gap was reached (else the time or box limit stopped it).
    boxes : int
        Boxes bounded.
    boxes_left : int
        Boxes whose bound is still above the lower bound.
    seconds : float
    where : list of dict
        The boxes with the largest bounds left, as named coordinate ranges.
    history : list of (seconds, lower, upper)
    target : float or None
        The threshold the search was asked to prove the supremum under.
    below_target : bool or None
        Whether it did (upper < target); None without a target.
    witness : dict or None
        The point of the region whose value is ``lower`` where the branch and
        bound found it (``face``, ``point``: coordinate -> value, ``value``); None
        where ``lower`` is the given one.
    stopped : str
        Why the search stopped (:meth:`Search.run`).
    decision : dict or None
        In decision mode (:func:`decide_verdicts`): ``seconds`` and ``boxes`` (all
        suprema together) spent when every verdict was decided or the budget ran
        out, before the tightening.
    """

    kind: str
    lower: float
    upper: float
    gap: float
    reached: bool
    boxes: int
    boxes_left: int
    seconds: float
    time_limit: float
    target_gap: float
    where: list = field(default_factory=list)
    history: list = field(default_factory=list)
    target: float | None = None
    below_target: bool | None = None
    witness: dict | None = None
    stopped: str = ""
    decision: dict | None = None
    method: str = (
        "branch and bound, interval, mean-value and slope enclosures (outward-rounded, the "
        "mean-value form about Baumann's centre, the slope form about the midpoint), "
        "monotonicity collapse"
    )

    def to_dict(self) -> dict:
        """JSON-ready; an infinite bound or gap (none proved yet) is None."""
        return {
            "kind": self.kind,
            "lower": finite_or_none(self.lower),
            "upper": finite_or_none(self.upper),
            "gap": finite_or_none(self.gap),
            "reached": self.reached,
            "boxes": self.boxes,
            "boxes_left": self.boxes_left,
            "seconds": self.seconds,
            "time_limit": finite_or_none(self.time_limit),
            "target_gap": self.target_gap,
            "target": self.target,
            "below_target": self.below_target,
            "stopped": self.stopped,
            "witness": self.witness,
            "decision": self.decision,
            "method": self.method,
            "label": "upper: a proof (sound bound); lower: the best value found",
            "where": [w | {"upper": finite_or_none(w["upper"])} for w in self.where],
        }


def finite_or_none(x):
    """x as a float, or None where it is infinite or NaN (JSON has no infinities)."""
    return float(x) if x is not None and np.isfinite(x) else None


def relative_gap(lower: float, upper: float) -> float:
    """(upper - lower) / |lower|; 0 where they are equal, inf where lower is 0 < upper."""
    if upper <= lower:
        return 0.0
    if lower == 0:
        return float("inf")
    return (upper - lower) / abs(lower)


class _Boxes:
    """Boxes and their bounds, row-aligned: lo, hi (n, d), face (n, 2), out (n, 4) and
    grad (n, 2, d), as :meth:`Problem.evaluate` returns them."""

    FIELDS = ("lo", "hi", "face", "out", "grad")  # the order of __init__
    __slots__ = ("face", "grad", "hi", "lo", "out")

    def __init__(self, lo, hi, face, out, grad):
        self.lo, self.hi, self.face, self.out, self.grad = lo, hi, face, out, grad

    def __len__(self):
        return len(self.lo)

    def take(self, rows) -> _Boxes:
        return _Boxes(*(getattr(self, k)[rows] for k in self.FIELDS))

    @staticmethod
    def join(parts) -> _Boxes:
        parts = [p for p in parts if len(p)] or parts[:1]
        return _Boxes(*(np.concatenate([getattr(p, k) for p in parts]) for k in _Boxes.FIELDS))

    def largest(self) -> float:
        return float(self.out[:, 0].max()) if len(self) else -np.inf


class Search:
    """A branch and bound in progress, resumable: :func:`bound_supremum` is one run of it.

    Boxes are bounded best first, in batches. A box whose bound is at most the
    best value found is dropped (it cannot hold the supremum); one whose bound is
    below the ``threshold`` is parked, never split: it cannot change a decision
    against that threshold ("is the supremum below it?"). Lowering the threshold
    (or setting it to -inf for the gap) puts the parked boxes back, so a search
    that decided can go on to tighten. The upper bound at any moment is the
    largest bound of the boxes kept, parked or not (or the best value found).

    Parameters
    ----------
    problem : Problem
    lower : float
        A known lower bound of the supremum (e.g. the worst-case search's value).
    threshold : float
        Boxes bounded below it are parked; default -inf (none: the gap mode).
    batch : int
        Boxes split per step, default 2048.
    max_boxes : int
        Most boxes kept at once (memory); the search stops there.
    """

    def __init__(self, problem: Problem, *, lower=-np.inf, threshold=-np.inf, batch=2048,
                 max_boxes=4_000_000):  # fmt: skip
        self.problem, self.batch, self.max_boxes = problem, int(batch), int(max_boxes)
        self.best, self.threshold = float(lower), float(threshold)
        self.witness: tuple[np.ndarray, np.ndarray] | None = None  # (point, face) of ``best``
        self.history: list[tuple[float, float, float]] = []  # (seconds, lower, upper)
        self.marks: list[tuple[int, float]] = []  # (boxes, upper - best): how fast it closes
        self.boxes, self.seconds, self.stopped = 0, 0.0, ""
        self.scale = np.where(problem.upper > problem.lower, problem.upper - problem.lower, 1.0)
        in_state = np.zeros(problem.dim, bool)
        in_state[problem.state_axes] = True
        self.in_state = in_state
        start = time.perf_counter()
        self.pool = self._bound(*problem.initial_boxes())
        self.parked = self.pool.take(np.zeros(len(self.pool), bool))
        self.seconds += time.perf_counter() - start

    # -- state

    @property
    def upper(self) -> float:
        """The sound upper bound now: the largest bound kept, or the best value found."""
        return max(self.best, self.pool.largest(), self.parked.largest())

    @property
    def boxes_left(self) -> int:
        return len(self.pool) + len(self.parked)

    def set_threshold(self, threshold: float) -> None:
        """Park below ``threshold`` from now on; a lower one puts parked boxes back first."""
        threshold = float(threshold)
        if threshold < self.threshold and len(self.parked):
            self.pool = _Boxes.join([self.pool, self.parked])
            self.parked = self.parked.take(np.zeros(len(self.parked), bool))
        self.threshold = threshold

    def _bound(self, lo, hi, face) -> _Boxes:
        """Bound the boxes, raise the best value (and its point), keep those that may beat it."""
        out, grad, centre = self.problem.evaluate(lo, hi, face, centres=True)
        self.boxes += len(lo)
        inside = np.flatnonzero(out[:, 3] == 2)  # a centre in the region: a point's value
        if len(inside):
            i = inside[np.argmax(out[inside, 1])]
            if out[i, 1] > self.best:
                self.best = float(out[i, 1])
                self.witness = (centre[i].copy(), face[i].copy())
        boxes = _Boxes(lo, hi, face, out, grad)
        return boxes.take((out[:, 2] > 0) & (out[:, 0] > self.best))

    def _tidy(self) -> None:
        """Drop what the best value beats; park what is below the threshold."""
        self.pool = self.pool.take(self.pool.out[:, 0] > self.best)
        if len(self.parked) and self.parked.largest() <= self.best:
            self.parked = self.parked.take(self.parked.out[:, 0] > self.best)
        below = self.pool.out[:, 0] < self.threshold
        if below.any():
            self.parked = _Boxes.join([self.parked, self.pool.take(below)])
            self.pool = self.pool.take(~below)

    # -- the search

    def run(self, *, time_limit=np.inf, evaluations=np.inf, gap=0.0, target=None,
            progress=None) -> str:  # fmt: skip
        """Go on until decided, the gap reached, or ``time_limit`` s or ``evaluations`` more
        boxes spent; returns (and keeps in ``stopped``) why it stopped: 'decided', 'gap',
        'threshold' (every box left is parked), 'time', 'boxes' or 'memory'."""
        start = time.perf_counter()
        budget = self.boxes + evaluations
        while True:
            self._tidy()
            upper, best = self.upper, self.best
            elapsed = time.perf_counter() - start
            self.history.append((self.seconds + elapsed, best, upper))
            self.marks.append((self.boxes, upper - best))
            if progress is not None:
                progress(best, upper, self.boxes, self.boxes_left)
            if target is not None and (upper < target or best >= target):
                self.stopped = "decided"  # below the target (proved) or reached (refuted)
            elif relative_gap(best, upper) <= gap:
                self.stopped = "gap"
            elif not len(self.pool):
                self.stopped = "threshold"
            elif elapsed >= time_limit:
                self.stopped = "time"
            elif self.boxes >= budget:
                self.stopped = "boxes"
            elif self.boxes_left >= self.max_boxes:
                self.stopped = "memory"
            else:
                # at most half the budget left (each split makes two boxes); inf // 2 is nan
                room = self.batch if budget == np.inf else max(1, int(budget - self.boxes) // 2)
                self._step(min(self.batch, len(self.pool), room))
                continue
            self.seconds += time.perf_counter() - start
            return self.stopped

    def _step(self, size: int) -> None:
        """Split (or collapse) the ``size`` boxes with the largest bounds, and bound the parts."""
        problem, pool = self.problem, self.pool
        take = np.argpartition(-pool.out[:, 0], size - 1)[:size]
        rest = np.ones(len(pool), bool)
        rest[take] = False
        parts = pool.take(take)
        plo, phi_, pface, pout, pgrad = parts.lo, parts.hi, parts.face, parts.out, parts.grad
        # monotone in a coordinate the region allows whole: the face where it is largest
        may = (pout[:, 2] == 2)[:, None] | problem.free_axes[None, :]
        up = may & (pgrad[:, 0] > 0) & (phi_ > plo)
        down = may & (pgrad[:, 1] < 0) & (phi_ > plo)
        plo[up] = phi_[up]
        phi_[down] = plo[down]
        collapsed = (up | down).any(axis=1)
        split = ~collapsed
        s_axis = self._split_axes(plo, phi_, pout, pgrad)[split]
        s_lo, s_hi, s_face = plo[split], phi_[split], pface[split]
        rows = np.arange(len(s_lo))
        middle = 0.5 * (s_lo[rows, s_axis] + s_hi[rows, s_axis])
        left_hi = s_hi.copy()
        left_hi[rows, s_axis] = middle
        right_lo = s_lo.copy()
        right_lo[rows, s_axis] = middle
        new_lo = np.vstack([plo[collapsed], s_lo, right_lo])
        new_hi = np.vstack([phi_[collapsed], left_hi, s_hi])
        new_face = np.vstack([pface[collapsed], s_face, s_face])
        self.pool = _Boxes.join([pool.take(rest), self._bound(new_lo, new_hi, new_face)])

    def _split_axes(self, lo, hi, out, grad) -> np.ndarray:
        """Per box, the coordinate whose gradient times width is largest (its overestimate).

        (The slope form's own terms, |slope| times width, measured worse as a split rule:
        C_M gaps 1.7-3x wider at 30,000 boxes on five studies of the family.)
        """
        width = hi - lo
        smear = np.maximum(np.abs(grad[:, 0]), np.abs(grad[:, 1])) * width
        smear = np.where(np.isfinite(smear), smear, np.inf)
        relative = width / self.scale
        # an unbounded smear: the widest of those coordinates; none at all: the widest
        # (on a box partly outside the region, the widest state coordinate: the
        # region's boundary runs through the states, and the unbounded values lie outside)
        unbounded = np.isinf(smear).any(axis=1, keepdims=True)
        flat = smear.max(axis=1, keepdims=True) <= 0
        partly = (out[:, 2] == 1)[:, None]
        fallback = np.where(partly & ~self.in_state, 0.0, relative)
        fallback = np.where((fallback > 0).any(axis=1, keepdims=True), fallback, relative)
        score = np.where(unbounded | flat, fallback, smear)
        # (splitting along several axes at once when few boxes are alive measured worse:
        # the bound tightens fastest one best axis at a time)
        return np.argmax(np.where(width > 0, score, -np.inf), axis=1)

    def result(self, *, time_limit=np.inf, gap=0.0, target=None) -> SupremumBound:
        """The bracket now, as a :class:`SupremumBound`."""
        kept = _Boxes.join([self.pool, self.parked])
        order: np.ndarray | list = np.argsort(-kept.out[:, 0])[:5] if len(kept) else []
        names = self.problem.names
        where = [
            {
                "upper": float(kept.out[i, 0]),
                "face": kept.face[i].tolist(),
                "box": {
                    n: [float(kept.lo[i, j]), float(kept.hi[i, j])] for j, n in enumerate(names)
                },
            }
            for i in order
        ]
        witness = None
        if self.witness is not None:
            z, face = self.witness
            witness = {"value": self.best, "face": face.tolist(),
                       "point": {n: float(z[j]) for j, n in enumerate(names)}}  # fmt: skip
        upper = self.upper
        return SupremumBound(
            kind=self.problem.kind,
            lower=self.best,
            upper=upper,
            gap=relative_gap(self.best, upper),
            reached=bool(relative_gap(self.best, upper) <= gap),
            boxes=int(self.boxes),
            boxes_left=self.boxes_left,
            seconds=self.seconds,
            time_limit=float(time_limit),
            target_gap=float(gap),
            where=where,
            history=list(self.history),
            target=None if target is None else float(target),
            below_target=None if target is None else bool(upper < target),
            witness=witness,
            stopped=self.stopped,
        )


def bound_supremum(
    problem: Problem,
    *,
    lower: float = -np.inf,
    time_limit: float = 60.0,
    gap: float = 0.01,
    evaluations: int | None = None,
    batch: int = 2048,
    max_boxes: int = 4_000_000,
    target: float | None = None,
    progress=None,
) -> SupremumBound:
    """Bracket the supremum of ``problem`` by branch and bound, anytime.

    Parameters
    ----------
    problem : Problem
    lower : float
        A known lower bound (e.g. the worst-case search's value); boxes whose
        bound is at most max(lower, best found) are pruned.
    time_limit : float
        Seconds, default 60 (inf for none); it stops at the time limit, the
        gap or the evaluations, whichever comes first.
    gap : float
        Target relative gap (upper - lower) / |lower|, default 0.01.
    evaluations : int, optional
        Most boxes to bound: a budget that, unlike time, gives the same result
        on any machine.
    batch : int
        Boxes split per step, default 2048.
    max_boxes : int
        Most boxes kept at once (memory); the search stops there.
    target : float, optional
        A threshold to prove the supremum under: boxes bounded below it are
        parked (never split: they cannot change the decision), and the search
        stops as soon as the upper bound is below it (then ``below_target``)
        or a point reaches it (the best value found is at least the target).
    progress : callable, optional
        Called as progress(lower, upper, boxes, boxes_left) after each step.

    Returns
    -------
    SupremumBound
    """
    checks.instance(problem, "problem", Problem)
    time_limit, gap = checks.time_limit(time_limit), checks.gap(gap)
    if evaluations is not None:
        evaluations = checks.count(evaluations, "evaluations", high=checks.MAX_BOXES)
    lower = checks.values_by_name({problem.kind: lower}, "lower", (problem.kind,))[problem.kind]
    threshold = -np.inf if target is None else target
    search = Search(problem, lower=lower, threshold=threshold, batch=batch, max_boxes=max_boxes)
    budget = np.inf if evaluations is None else evaluations - search.boxes
    search.run(
        time_limit=time_limit - search.seconds, evaluations=budget, gap=gap, target=target,
        progress=progress,
    )  # fmt: skip
    return search.result(time_limit=time_limit, gap=gap, target=target)


def prove(
    space: Space, alpha, lowers: dict, *, time_limit=np.inf, gap=0.02, evaluations=None,
    progress=None, decide=False, radius=None,
):  # fmt: skip
    """Sound upper bounds of the four suprema, sharing one budget.

    Parameters
    ----------
    space : Space
    alpha : array_like, shape (3,)
        Gains, 1/s.
    lowers : dict
        kind -> best value found (the worst-case search's), to prune with.
    time_limit : float
        Seconds for all four, default none (inf), spent in turns on those whose gap
        is still open (:func:`close_gaps`): one that closes early leaves its time
        to the others.
    gap : float
        Target relative gap of each, default 0.02.
    evaluations : int, optional
        Most boxes bounded for each supremum (a budget that gives the same
        result on any machine); with ``decide``, four times it in all, spent
        where the verdicts need it.
    progress : callable, optional
        Called as progress(kind, lower, upper, boxes, boxes_left).
    decide : bool
        Decide the verdicts first (:func:`decide`): each supremum a verdict needs
        is searched against its threshold and stops once decided; what is left
        of the budget then closes the gaps. Default False: close the gaps together
        (:func:`close_gaps`).
    radius : float, optional
        With ``decide``: the largest ball |Xe| <= radius inside the region, px,
        which a proved ultimate bound must lie inside.

    Returns
    -------
    dict
        kind -> :class:`SupremumBound`.
    """
    space, alpha, lowers, time_limit, gap, evaluations = _checked(
        space, alpha, lowers, time_limit, gap, evaluations
    )
    if decide:
        return decide_verdicts(
            space, alpha, lowers, time_limit=time_limit, gap=gap, evaluations=evaluations,
            progress=progress, radius=radius,
        )  # fmt: skip
    warm(space, alpha)  # compile (or load) the kernel outside the clock
    start = time.perf_counter()
    searches = {kind: Search(Problem(space, alpha, kind), lower=lowers.get(kind, -np.inf))
                for kind in KINDS}  # fmt: skip
    cap = np.inf if evaluations is None else evaluations
    close_gaps(
        searches, KINDS, gap=gap, deadline=start + time_limit,
        room=lambda kind: cap - searches[kind].boxes, progress=progress,
    )  # fmt: skip
    return {kind: searches[kind].result(time_limit=time_limit, gap=gap) for kind in KINDS}


#: Seconds of one turn of :func:`close_gaps` (a few dozen batches on an idle machine).
TURN_SECONDS = 1.0


def close_gaps(searches: dict, kinds, *, gap: float, deadline: float, room, progress=None):
    """Close the gaps of ``kinds`` together, in turns: each turn the open one (gap above
    ``gap``, boxes left to it) that has spent the fewest seconds runs for
    :data:`TURN_SECONDS` or 16 batches, so that a supremum whose gap closes early (or
    at once, as C_N = 0 does) leaves its time to those still open, rather than each
    an even share fixed in advance.

    Parameters
    ----------
    searches : dict
        kind -> :class:`Search`.
    kinds : sequence of str
    gap : float
        Target relative gap of each.
    deadline : float
        ``time.perf_counter()`` at which to stop (inf for none).
    room : callable
        room(kind): boxes it may still bound (inf for no budget).
    progress : callable, optional
        Called as progress(kind, lower, upper, boxes, boxes_left).
    """
    ended = set()  # stopped for good: nothing left to split, memory, no box bounded
    while True:
        now = time.perf_counter()
        open_ = [k for k in kinds if k not in ended and room(k) > 0
                 and relative_gap(searches[k].best, searches[k].upper) > gap]  # fmt: skip
        if not open_ or now >= deadline:
            for k in kinds:  # closed before a turn (C_N = 0 at its first boxes): say so
                s = searches[k]
                if not s.stopped and relative_gap(s.best, s.upper) <= gap:
                    s.stopped = "gap"
            return
        kind = min(open_, key=lambda k: searches[k].seconds)
        s, before = searches[kind], searches[kind].boxes
        s.set_threshold(-np.inf)
        tick = None if progress is None else (lambda *a, k=kind: progress(k, *a))
        s.run(
            time_limit=min(deadline - now, TURN_SECONDS),
            evaluations=min(room(kind), 16 * s.batch), gap=gap, progress=tick,
        )  # fmt: skip
        if s.stopped in ("threshold", "memory") or s.boxes == before:
            ended.add(kind)


#: The verdicts' suprema, and the one that none needs (C_M^sym is reported, not decided).
VERDICT_KINDS, SPARE_KIND = ("ratio", "excess", "c_norm"), "sym"


def thresholds(searches: dict, alpha_min: float, radius: float | None) -> dict:
    """The suprema a verdict still needs, each with the threshold that decides it.

    - Theorem 1 (alpha_min > C_M): ``ratio`` below alpha_min, or a point at it (refuted).
    - The direct decay condition: ``excess`` below 0, or a point at 0 or above.
    - Once Theorem 1 is proved, with C_N > 0, the ultimate bound
      C_N / (alpha_min - C_M) inside the ball of ``radius``: ``c_norm`` below
      radius (alpha_min - C_M upper), and ``ratio`` below a planned T_M
      (:func:`_planned_ratio`: each gap closed by the same fraction). Where the
      values found already put the bound outside the ball, it is out of reach.
      Where C_N found is already at its threshold for the C_M upper proved so far,
      only ``ratio`` is needed, below alpha_min - C_N / radius too: a search whose
      value found is at its threshold stops at once, and ``c_norm`` would be picked
      again and again without a box bounded.
    """
    M, X, N = (searches[k] for k in VERDICT_KINDS)
    need = {}
    if X.best < 0 <= X.upper:
        need["excess"] = 0.0
    if M.best >= alpha_min:  # refuted: no ultimate bound to prove
        return need
    if M.upper >= alpha_min:
        need["ratio"] = alpha_min
        return need
    if radius is None or N.upper == 0 or N.upper < radius * (alpha_min - M.upper):
        return need  # no ultimate bound needed (C_N = 0: V' < 0), or proved
    cm, cn = M.best, N.best
    if cn >= radius * (alpha_min - cm):
        return need  # the values found put it outside the ball: out of reach
    planned = _planned_ratio(cm, cn, M.upper, N.upper, alpha_min, radius)
    room = radius * (alpha_min - M.upper)  # C_N's threshold for the C_M upper proved now
    if cn >= room:
        # C_N found at it already: its search would stop "reached" at once, deciding
        # nothing; C_M's upper must first fall below alpha_min - C_N / radius
        need["ratio"] = min(planned, alpha_min - cn / radius)
        return need
    if M.upper >= planned:
        need["ratio"] = planned
    need["c_norm"] = room
    return need


def _planned_ratio(cm, cn, cm_upper, cn_upper, alpha_min, radius):
    """The C_M threshold T_M that the ultimate bound's proof plans for: each gap closed
    by the same fraction lam, cn (1 + lam g_N) = radius (alpha_min - cm (1 + lam g_M)),
    g = upper / found - 1, so T_M = cm (1 + lam g_M).

    (The same relative room for both, (1 + g) = radius alpha_min / (C_N + radius C_M),
    asked C_M's gap, which closes fast, for no more than C_N's, which closes slowly: on
    paper_circle at gains 9 both to 10%, where C_M then stopped at 7.594 and C_N needed
    a gap its search does not reach in the budget.) Where a gap is not finite or a
    value found not positive, the same relative room, or halfway to alpha_min.
    """
    if not (cm > 0 and cn > 0):
        return max(cm, 0.0) + 0.5 * (alpha_min - max(cm, 0.0))
    g_m, g_n = cm_upper / cm - 1.0, cn_upper / cn - 1.0
    spread = cn * g_n + radius * cm * g_m
    if not (np.isfinite(spread) and spread > 0):
        return cm * radius * alpha_min / (cn + radius * cm)
    lam = min(max((radius * (alpha_min - cm) - cn) / spread, 0.0), 1.0)
    return cm * (1.0 + lam * g_m)


def boxes_to_decide(marks, gap_needed: float) -> float:
    """More boxes a search needs for its gap (upper - best) to fall below ``gap_needed``.

    Extrapolated by a power law, gap ~ boxes^-p, fitted over the search's last doubling
    of boxes (``marks``: (boxes, gap) at each step, :attr:`Search.marks`); inf where the
    gap has not closed over it, or cannot fall below ``gap_needed`` (<= 0).
    """
    if not marks or gap_needed <= 0:
        return np.inf
    b2, g2 = marks[-1]
    if g2 < gap_needed:
        return 0.0
    earlier = [(b, g) for b, g in marks if 0 < b <= b2 / 2]
    if not earlier or not earlier[-1][1] > g2:
        return np.inf
    b1, g1 = earlier[-1]
    p = np.log(g1 / g2) / np.log(b2 / b1)
    return float(b2 * np.expm1(min(np.log(g2 / gap_needed) / p, 700.0)))


def next_to_run(searches: dict, need: dict) -> str:
    """The supremum :func:`decide_verdicts` runs next, of those ``need`` asks (kind ->
    threshold): one not yet run 16 batches (fewest boxes first), else the one predicted
    (:func:`boxes_to_decide`) to decide in the fewest boxes, ties to the fewest spent.

    An even share decided neither of two verdicts that each needed most of a budget; the
    prediction spends it on the one that closes first (the other keeps what is left).
    """
    fresh = [k for k in need if searches[k].boxes < 16 * searches[k].batch]
    if fresh:
        return min(fresh, key=lambda k: searches[k].boxes)

    def cost(kind):
        s = searches[kind]
        return boxes_to_decide(s.marks, need[kind] - s.best), s.boxes

    return min(need, key=cost)


def decide_verdicts(
    space: Space, alpha, lowers: dict, *, time_limit=np.inf, gap=0.02, evaluations=None,
    progress=None, radius=None,
):  # fmt: skip
    """Decide the verdicts, then tighten: the budget goes where a verdict is still open.

    Each turn, of the suprema :func:`thresholds` still needs, the one
    :func:`next_to_run` picks (predicted to decide soonest) runs against its
    threshold for as long again as it has run (at least 16 batches, at most an
    even share of what is left); a supremum
    whose threshold falls has its parked boxes back. Once every verdict is
    decided (or nothing is left), the rest of the budget closes the gaps
    together (:func:`close_gaps`), to ``gap`` each.

    Parameters are those of :func:`prove`; ``evaluations`` per supremum makes a
    pool of four times it.

    Returns
    -------
    dict
        kind -> :class:`SupremumBound`, its ``target`` the threshold it was last
        searched against (None for one no verdict needs).
    """
    a = float(np.min(alpha))
    warm(space, alpha)  # compile (or load) the kernel outside the clock
    start = time.perf_counter()
    pool = np.inf if evaluations is None else 4 * int(evaluations)
    searches = {
        kind: Search(Problem(space, alpha, kind), lower=lowers.get(kind, -np.inf))
        for kind in (*VERDICT_KINDS, SPARE_KIND)
    }
    targets = dict.fromkeys(searches)

    def spent():
        return sum(s.boxes for s in searches.values())

    def left():
        return pool - spent(), time_limit - (time.perf_counter() - start)

    def tick(kind):
        return None if progress is None else (lambda *a, k=kind: progress(k, *a))

    while True:
        need = thresholds(searches, a, radius)
        boxes, seconds = left()
        if not need or boxes <= 0 or seconds <= 0:
            break
        kind = next_to_run(searches, need)
        s = searches[kind]
        s.set_threshold(need[kind])
        targets[kind] = need[kind]
        share, before = len(need), s.boxes
        s.run(
            time_limit=min(seconds / share, max(1.0, s.seconds)),
            evaluations=max(1, int(min(boxes / share, max(16 * s.batch, s.boxes)))),
            target=need[kind], progress=tick(kind),
        )  # fmt: skip
        if s.boxes == before:
            # no box bounded (nothing left to split, no time for a step, or stopped at
            # once): nothing thresholds reads has changed, so the next turn would be
            # this one again, for ever without a time limit
            break
    # the boxes spent, counted (not the pool less what is left: inf - inf without a budget)
    decision = {"seconds": time.perf_counter() - start, "boxes": spent()}
    # then tighten: the gaps together, the time going to those still open
    close_gaps(
        searches, [SPARE_KIND, *VERDICT_KINDS], gap=gap, deadline=start + time_limit,
        room=lambda kind: left()[0], progress=progress,
    )  # fmt: skip
    return {
        kind: dataclasses.replace(
            searches[kind].result(time_limit=time_limit, gap=gap, target=targets[kind]),
            decision=decision,
        )
        for kind in KINDS
    }


def _checked(space, alpha, lowers, time_limit, gap, evaluations):
    """prove's arguments checked by name (robustvt.checks) before any kernel runs."""
    checks.instance(space, "space", Space, "Space (robustvt.study.space.Space(study))")
    alpha = checks.gains(alpha)
    lowers = checks.values_by_name(lowers, "lowers", KINDS)
    time_limit, gap = checks.time_limit(time_limit), checks.gap(gap)
    if evaluations is not None:
        evaluations = checks.count(evaluations, "evaluations", high=checks.MAX_BOXES)
    return space, alpha, lowers, time_limit, gap, evaluations


def warm(space: Space, alpha) -> None:
    """Load the enclosures' kernel (one build for every kind), compiling it if not cached.

    A study with latency is warmed without it: its delay box only widens the same
    kernel's boxes (and a problem refuses the latency itself: the box is sized first).
    """
    problem = Problem(warm_space(space), alpha, "ratio")
    problem.evaluate(*problem.initial_boxes())


def warm_space(space: Space) -> Space:
    """The space without its latency (a problem refuses it: the delay box is sized first),
    whose boxes call the same kernels."""
    study = space.study
    if study.robot.latency_max == 0:
        return space
    robot = study.robot.model_copy(update={"latency": 0})
    return Space(study.model_copy(update={"robot": robot}))
