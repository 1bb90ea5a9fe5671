"""Sampling (perturbation, state) pairs from a study.

Every uncertain quantity and every state coordinate of a study is one
coordinate of the unit cube [0, 1]^d; :meth:`Space.decode` maps cube points to
samples. I.i.d. sampling draws cube points (from a ``SeedSequence`` tree, in
fixed chunks, so that the first N samples are the same whatever else is
asked), and the worst-case search of :mod:`robustvt.analysis.constants` moves within
the same cube.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robustvt.errors import InputError
from robustvt.model.interaction import sigma_entry
from robustvt.model.quantities import REGISTRY, TrueParameters, columns, truth_columns
from robustvt.seeds import child_seed
from robustvt.study.schema import Bound, Study

__all__ = ["CHUNK", "Samples", "Space", "child_seed", "concatenate"]

#: Cube points are drawn in chunks of this size, chunk c from spawn key (c,).
CHUNK = 1 << 15


@dataclass
class Samples:
    """A batch of samples: uncertain quantities and states.

    Every array has the sample as its leading axis. The quantities' columns
    (:func:`robustvt.model.quantities.columns`) read as attributes: ``fx``, ``fy``,
    ``W``, ``dy``, ``D`` (true values), ``tilt_bias``, ``heading_bias``,
    ``width_rel``, ``width_abs`` (n,) and ``velocity_rel``, ``velocity_abs``
    (n, 3) (the controller's errors, as in
    :class:`robustvt.model.quantities.TrueParameters`); ``dA`` (n, 2), ``dB_rel``,
    ``dB_abs`` (n, 3, 3) and ``dC`` (n, 3), the direct perturbations.

    Attributes
    ----------
    u : (n, d) the points of the unit cube they decode from.
    X : (n, 3) the true image state, px.
    phi, theta : (n,) true tilt and heading, rad.
    V : (n, 3) true target velocity, world, cm/s.
    values : dict
        Column name -> array ``(n, *shape)``, every registered quantity's columns.
    """

    u: np.ndarray
    X: np.ndarray
    phi: np.ndarray
    theta: np.ndarray
    V: np.ndarray
    values: dict[str, np.ndarray]

    def __getattr__(self, name):
        values = self.__dict__.get("values")
        if values is not None and name in values:
            return values[name]
        raise AttributeError(f"Samples has no column {name!r}")

    def __len__(self):
        return len(self.u)

    def take(self, index) -> Samples:
        """The samples at ``index`` (an index array, mask or slice)."""
        n = len(self.u[index])
        states = {k: _take(getattr(self, k), index, n) for k in STATES}
        return Samples(**states, values={k: _take(v, index, n) for k, v in self.values.items()})

    def truth(self) -> TrueParameters:
        """The simulated part as :class:`TrueParameters`, to feed a simulation."""
        return TrueParameters(**{k: self.values[k] for k in truth_columns()})

    @property
    def measured(self) -> np.ndarray:
        """The controller's measurement of X: the latency's delay, then the width error."""
        X = self.X + self.delay
        X[:, 2] = X[:, 2] * (1 + self.width_rel) + self.width_abs
        return X

    @property
    def has_direct(self) -> bool:
        """Any direct perturbation of the true model (an analysis-only quantity) nonzero."""
        return any(np.any(self.values[k]) for k in columns("analysis"))


#: The state fields of :class:`Samples` (besides the quantities' columns).
STATES = ("u", "X", "phi", "theta", "V")


def concatenate(parts: list[Samples]) -> Samples:
    """One batch of the samples of ``parts``, in order."""
    states = {k: _concatenate([getattr(p, k) for p in parts]) for k in STATES}
    values = {k: _concatenate([p.values[k] for p in parts]) for k in parts[0].values}
    return Samples(**states, values=values)


def _constant(value, n, *shape):
    """A read-only view of one value repeated n times (no memory)."""
    return np.broadcast_to(np.float64(value), (n, *shape))


def _is_constant(a):
    return a.ndim > 0 and a.strides[0] == 0


def _take(a, index, n):
    return np.broadcast_to(a[:1], (n, *a.shape[1:])) if _is_constant(a) else a[index]


def _concatenate(parts):
    first = parts[0][:1]
    if all(_is_constant(p) and np.array_equal(p[:1], first) for p in parts):
        return np.broadcast_to(first, (sum(map(len, parts)), *first.shape[1:]))
    return np.concatenate(parts)


def _unit_to_error(u, bound: Bound, half):
    """Map u in [0, 1] to an error in [-half, half] by the bound's distribution."""
    if bound.distribution == "uniform":
        return half * (2 * u - 1)
    from scipy.stats import truncnorm  # here: scipy.stats costs a second of start-up

    s = bound.sigma
    return half * truncnorm.ppf(u, -1 / s, 1 / s, scale=s)


def _cube_to_ball(z):
    """Radial map of the cube [-1, 1]^3 onto the unit ball (continuous, onto)."""
    inf = np.abs(z).max(axis=-1, keepdims=True)
    two = np.sqrt(np.einsum("ni,ni->n", z, z))[:, None]
    return z * (inf / np.maximum(two, 1e-300))


class Space:
    """The unit cube of a study's uncertain quantities and states.

    Parameters
    ----------
    study : Study
    """

    def __init__(self, study: Study):
        self.study = study
        self.nominal = study.nominal.to_nominal()
        self.xbar = study.xbar
        self.names: list[str] = []
        self._decoders: list = []
        self._constants: dict = {}  # (n, columns) -> the columns as constant views
        u = study.uncertainty
        for name, kinds in u.intervals().items():
            bound = u.quantities()[name]
            for kind, (lo, hi) in kinds.items():
                if np.all(hi == lo):
                    if np.any(lo != 0):  # a constant error, applied in its place in the order
                        self._add(f"{name}.{kind}", 0, ("fixed", name, kind, lo))
                    continue
                # the centre is exactly 0 for a symmetric box: samples as before intervals
                centre, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
                self._add(f"{name}.{kind}", len(lo), (name, kind, bound, centre, half))
        region = study.region
        if region.radius is not None:
            self._add("Xe", 3, ("ball", region.radius))
        else:
            for j, axis in enumerate(("x_i", "y_i", "d_x")):
                self._add(axis, 1, ("box", j, getattr(region, axis)))
        self._add("phi", 1, ("range", "phi", region.phi))
        self._add("theta", 1, ("range", "theta", region.theta))
        target = study.target
        if target.motion != "static":
            lo, hi = target.speed_range
            if hi > lo:
                self._add("speed", 1, ("range", "speed", (lo, hi)))
            self._add("direction", 1, ("range", "direction", target.direction))

    def errors(self, u) -> dict:
        """The uncertainty errors that cube points ``u`` (n, d) decode to.

        Returns ``{(quantity, 'rel' or 'abs'): array (n, components)}``, in
        the order they are applied, fixed (zero-width) ones included.
        """
        u = np.atleast_2d(np.asarray(u, dtype=float))
        out = {}
        for sl, spec in self._decoders:
            if spec[0] == "fixed":
                out[(spec[1], spec[2])] = np.broadcast_to(spec[3], (len(u), len(spec[3])))
            elif spec[0] not in ("ball", "box", "range"):
                name, kind, bound, centre, half = spec
                out[(name, kind)] = centre + _unit_to_error(u[:, sl], bound, half)
        return out

    def _add(self, name, width, spec):
        start = len(self.names)
        self.names += [name] if width == 1 else [f"{name}[{j}]" for j in range(width)]
        # width 0 (a fixed error) adds no name: names are the cube's coordinates
        self._decoders.append((slice(start, start + width), spec))

    @property
    def dim(self) -> int:
        return len(self.names)

    def decode(self, u, clip=False) -> Samples:
        """Samples from cube points ``u`` of shape (n, d).

        With ``clip`` the states are clipped into the region's box and the
        image, a continuous map onto the region that the worst-case search
        uses (a clipped ball point stays in the ball, as Xbar is in the box);
        without it points outside the region are returned too, for
        rejection: i.i.d. samples stay uniform.
        """
        u = np.atleast_2d(np.asarray(u, dtype=float))
        n = len(u)
        nom = self.nominal
        out = dict(self._constant_columns(n))
        X = np.empty((n, 3))
        ranges = {"speed": np.zeros(n), "direction": np.zeros(n)}
        for sl, spec in self._decoders:
            cols = u[:, sl]
            kind = spec[0]
            if kind == "ball":
                X[:] = self.xbar - spec[1] * _cube_to_ball(2 * cols - 1)
            elif kind == "box":
                lo, hi = spec[2]
                X[:, spec[1]] = lo + (hi - lo) * cols[:, 0]
            elif kind == "range":
                lo, hi = spec[2]
                ranges[spec[1]] = lo + (hi - lo) * cols[:, 0]
            elif kind == "fixed":  # a zero-width box: no coordinate
                _, name, rel_or_abs, value = spec
                self._apply(out, name, rel_or_abs, np.broadcast_to(value, (n, len(value))), nom)
            else:
                name, rel_or_abs, bound, centre, half = spec
                self._apply(out, name, rel_or_abs, centre + _unit_to_error(cols, bound, half), nom)
        if clip:
            X = np.clip(X, *self._box())
        phi, theta = ranges.pop("phi"), ranges.pop("theta")
        target = self.study.target
        speed = ranges["speed"] if "speed" in self.names else np.full(n, target.speed_range[0])
        psi = theta + ranges["direction"]
        V = np.column_stack([speed * np.sin(psi), np.zeros(n), speed * np.cos(psi)])
        return Samples(u=u, X=X, phi=phi, theta=theta, V=V, values=out)

    def _constant_columns(self, n: int) -> dict:
        """Every column at its nominal value (or 0), as read-only constant views of n rows.

        Quantities without uncertainty stay constant views: nothing to copy. Kept by n
        (the search decodes batches of the same few sizes hundreds of times, and making
        the views was half of a decode); decode replaces, never writes into, them.
        """
        cols = columns()
        key = (n, tuple(cols.items()))  # a quantity registered later makes another key
        if key not in self._constants:
            if len(self._constants) >= 64:
                self._constants.clear()
            nom = self.nominal
            self._constants[key] = {
                c: _constant(getattr(nom, c) if q.enters == "plant" else 0.0, n, *q.shape)
                for c, q in cols.items()
            }
        return self._constants[key]

    @staticmethod
    def _apply(out, name, kind, e, nominal):
        q = REGISTRY[name]
        if q.enters == "plant":  # the true value: nominal (1 + e_rel) + e_abs
            out[name] = out[name] + (getattr(nominal, name) * e[:, 0] if kind == "rel" else e[:, 0])
        else:
            out[q.column_of(kind)] = e.reshape(len(e), *q.shape)

    def _box(self):
        """Lower and upper corners of the states allowed by the region and the image."""
        half_w, half_h = 0.5 * np.asarray(self.nominal.image)
        lo, hi = np.array([-half_w, -half_h, 1e-9]), np.array([half_w, half_h, np.inf])
        for j, axis in enumerate(("x_i", "y_i", "d_x")):
            lo_hi = getattr(self.study.region, axis)
            if lo_hi is not None:
                lo[j], hi[j] = max(lo[j], lo_hi[0]), min(hi[j], lo_hi[1])
        return lo, hi

    def valid(self, samples: Samples) -> np.ndarray:
        """Samples inside the region and the image, with a positive width, outside the guard."""
        Xm = samples.measured
        nom = self.nominal
        sig = sigma_entry(
            Xm[:, 1], Xm[:, 2], samples.phi + samples.tilt_bias, nom.fx, nom.fy, nom.W, nom.dy
        )
        lo, hi = self._box()
        ok = np.all((samples.X >= lo) & (samples.X <= hi), axis=-1) & (Xm[:, 2] > 0)
        ok &= np.abs(sig) >= self.study.simulation.sigma_min
        return ok & np.all(np.isfinite(samples.X), axis=-1)

    def draw(self, n: int, seed, progress=None) -> Samples:
        """The first ``n`` valid i.i.d. samples of the seed's stream.

        Parameters
        ----------
        n : int
        seed : int or numpy.random.SeedSequence
        progress : callable, optional
            Called with the number of new valid samples after each chunk.
        """
        kept, count, chunk = [], 0, 0
        while count < n:
            u = np.random.default_rng(child_seed(seed, chunk)).random((CHUNK, self.dim))
            samples = self.decode(u)
            index = np.flatnonzero(self.valid(samples))[: n - count]
            kept.append(samples.take(index))
            count += len(index)
            chunk += 1
            if progress is not None:
                progress(len(index))
            if chunk >= 64 and count < 0.001 * chunk * CHUNK:
                raise InputError("region: almost no valid state (outside the image or singular)")
        return kept[0] if len(kept) == 1 else concatenate(kept)
