"""Worst-case search: the suprema's sampled maxima raised by global and local search.

C_M is the supremum of Xe' M Xe / |Xe|^2, which is Delta / |Xe|^2 wherever
c = 0; C_M^sym of lambda_max(sym M); C_N of |c|. Sampled maxima are lower
bounds of the suprema; the search from the worst samples raises them, and
stays a lower bound.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
from dataclasses import dataclass

import numpy as np
from scipy.optimize import _lbfgsb

from robustvt.analysis.deficit import DeficitTerms, deficit_terms
from robustvt.seeds import child_seed
from robustvt.study.space import Samples, Space

KINDS = ("ratio", "sym", "c_norm")


@functools.cache
def _openblas_libraries() -> tuple:
    """(set, get) thread-count functions of every OpenBLAS this process loaded (Linux; else ())."""
    try:
        with open("/proc/self/maps") as maps:
            paths = {line.split()[-1] for line in maps if "openblas" in line.lower()}
    except OSError:
        return ()
    found = []
    for path in sorted(p for p in paths if p.startswith("/")):
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for prefix in ("scipy_openblas", "openblas"):
            for suffix in ("64_", ""):
                try:
                    get = getattr(lib, f"{prefix}_get_num_threads{suffix}")
                    set_ = getattr(lib, f"{prefix}_set_num_threads{suffix}")
                except AttributeError:
                    continue
                found.append((set_, get))
                break
            else:
                continue
            break
    return tuple(found)


@contextlib.contextmanager
def one_blas_thread():
    """OpenBLAS on one thread inside the block (the search's L-BFGS-B steps), then as before.

    The search's BLAS calls are on 14 x 10 matrices; waking OpenBLAS's
    threads for each costs 2-10 ms on a busy machine, against 25 us on one
    thread (measured in the same run: issue 22). The results do not change.
    """
    libs = _openblas_libraries()
    before = [get() for _, get in libs]
    for set_, _ in libs:
        set_(1)
    try:
        yield
    finally:
        for (set_, _), n in zip(libs, before, strict=True):
            set_(n)


# --- the constants ----------------------------------------------------------


def terms_at(space: Space, U) -> tuple[np.ndarray, DeficitTerms]:
    """Which cube points U (clipped into the region) are valid, and the terms at those."""
    samples = space.decode(np.atleast_2d(U), clip=True)
    ok = space.valid(samples)
    kept = samples if ok.all() else samples.take(ok)  # the search's points are mostly valid
    return ok, deficit_terms(kept, space.nominal, space.xbar)


def _values(space: Space, U, alpha, kind):
    """One kind of value at cube points U; -inf where invalid or at Xe = 0."""
    ok, terms = terms_at(space, U)
    values = np.full(len(ok), -np.inf)
    with np.errstate(invalid="ignore", divide="ignore"):
        found = getattr(terms, kind)(alpha)
    good = np.isfinite(found) & (np.einsum("ni,ni->n", terms.Xe, terms.Xe) > 1e-12)
    values[np.flatnonzero(ok)[good]] = found[good]
    return values


#: L-BFGS-B's settings for every local search (scipy's defaults where unnamed).
H, MAXITER, FTOL, GTOL, MAXCOR, MAXLS = 1e-6, 200, 1e-13, 1e-10, 10, 20


class _Climb:
    """One L-BFGS-B maximisation from u0, driven by reverse communication.

    The iterates are those of ``scipy.optimize.minimize(method='L-BFGS-B')``
    with a batched central-difference gradient (the same ``setulb`` calls),
    but the objective is not called from inside: :meth:`ask` says where f and
    g are wanted, :meth:`tell` gives them, so that many climbs can share one
    batched evaluation. The objective is scaled by its start value, so that
    the search does not depend on the scale of the gains; the best valid
    point seen is kept.
    """

    def __init__(self, u0, kind: str, f_start: float):
        d = len(u0)
        self.kind, self.d = kind, d
        self.scale = abs(f_start) if np.isfinite(f_start) and f_start != 0 else 1.0
        self.best_f, self.best_u = f_start, np.asarray(u0, dtype=float)
        self.x = np.clip(np.array(u0, dtype=float), 0.0, 1.0)
        self.f, self.g = np.float64(0.0), np.zeros(d)
        self._state = dict(
            wa=np.zeros(2 * MAXCOR * d + 5 * d + 11 * MAXCOR**2 + 8 * MAXCOR),
            iwa=np.zeros(3 * d, dtype=np.int32),
            task=np.zeros(2, dtype=np.int32),
            lsave=np.zeros(4, dtype=np.int32),
            isave=np.zeros(44, dtype=np.int32),
            dsave=np.zeros(29),
            ln_task=np.zeros(2, dtype=np.int32),
        )
        self.iterations = 0
        self.done = False
        self.asked = None  # the point f and g are wanted at

    def ask(self):
        """Run the solver until it wants f and g (their point) or stops (None)."""
        st, d = self._state, self.d
        while True:
            self.g = self.g.astype(np.float64)
            _lbfgsb.setulb(
                MAXCOR, self.x, np.zeros(d), np.ones(d), np.full(d, 2, dtype=np.int32),
                self.f, self.g, FTOL / np.finfo(float).eps, GTOL, st["wa"], st["iwa"],
                st["task"], st["lsave"], st["isave"], st["dsave"], MAXLS, st["ln_task"],
            )  # fmt: skip
            task = st["task"]
            if task[0] == 3:  # f and g wanted at x
                self.asked = self.x.copy()
                return self.asked
            if task[0] == 1:  # a new iterate
                self.iterations += 1
                if self.iterations >= MAXITER:
                    task[0], task[1] = 5, 504
                continue
            self.done, self.asked = True, None
            return None

    def tell(self, f0: float, grad: np.ndarray) -> None:
        """The scaled value and gradient at the asked point (:func:`_differences`)."""
        if not np.isfinite(f0):
            self.f, self.g = 1e6, np.zeros(self.d)
            return
        if f0 * self.scale > self.best_f:
            self.best_f, self.best_u = f0 * self.scale, self.asked.copy()
        self.f, self.g = -f0, -grad


def _difference_rows(U: np.ndarray) -> np.ndarray:
    """Per asked point u (a row of U, (k, d)): u, u + h e_i, u - h e_i, clipped; (k, 1 + 2d, d)."""
    eye = H * np.eye(U.shape[1])
    plus = np.clip(U[:, None, :] + eye, 0, 1)
    minus = np.clip(U[:, None, :] - eye, 0, 1)
    return np.concatenate([U[:, None, :], plus, minus], axis=1)


def _differences(U: np.ndarray, v: np.ndarray, scale: np.ndarray):
    """Scaled values and central (else one-sided) difference gradients at the points U.

    ``v`` (k, 1 + 2d): the values at :func:`_difference_rows` (-inf where invalid);
    ``scale`` (k,): each climb's scale. Returns f0 (k,) and the gradients (k, d).
    """
    d = U.shape[1]
    v = v / scale[:, None]
    f0, fp, fm = v[:, 0], v[:, 1 : d + 1], v[:, d + 1 :]
    step_p = np.clip(U + H, 0, 1) - U
    step_m = U - np.clip(U - H, 0, 1)
    both = np.isfinite(fp) & np.isfinite(fm) & (step_p + step_m > 0)
    grad = np.zeros_like(U)
    grad[both] = (fp[both] - fm[both]) / (step_p + step_m)[both]
    one = np.isfinite(fp) & ~both & (step_p > 0)
    grad[one] = (fp[one] - f0[:, None].repeat(d, 1)[one]) / step_p[one]
    other = np.isfinite(fm) & ~both & ~one & (step_m > 0)
    grad[other] = (f0[:, None].repeat(d, 1)[other] - fm[other]) / step_m[other]
    return f0, grad


def _values_by_kind(space: Space, U, kinds, alpha) -> np.ndarray:
    """Each row's value of its own kind (``kinds`` a list, one per row of U): one batch of terms."""
    ok, terms = terms_at(space, U)
    values = np.full(len(ok), -np.inf)
    rows = np.flatnonzero(ok)
    kinds = np.asarray(kinds)[rows]
    norm2 = np.einsum("ni,ni->n", terms.Xe, terms.Xe)
    for kind in dict.fromkeys(kinds.tolist()):
        mine = np.flatnonzero(kinds == kind)
        with np.errstate(invalid="ignore", divide="ignore"):
            found = getattr(terms.take(mine), kind)(alpha)
        good = np.isfinite(found) & (norm2[mine] > 1e-12)
        values[rows[mine[good]]] = found[good]
    return values


def local_maxima(space: Space, starts, kinds, alpha, progress=None):
    """Maximise each start's kind of value over the cube (L-BFGS-B), all in lockstep.

    Every round evaluates, in one batch of terms, the value and gradient that
    each unfinished climb asks for: the climbs cost a batch per round rather
    than a call per evaluation, and each climb's iterates are those of
    :func:`scipy.optimize.minimize` alone (the values of a row do not depend
    on the batch).

    Parameters
    ----------
    space : Space
    starts : array_like, shape (k, d)
        Cube points to climb from.
    kinds : sequence of str, length k
        The kind of value each climb maximises ('ratio', 'sym', 'c_norm', 'excess', ...).
    alpha : ndarray, shape (3,)
        Gains, 1/s.
    progress : callable, optional
        Called once as each climb ends.

    Returns
    -------
    list of (ndarray (d,), float)
        Per start, the best valid point seen and its value (-inf if none).
    """
    starts = np.atleast_2d(np.asarray(starts, dtype=float))
    kinds = list(kinds)
    f_start = _values_by_kind(space, starts, kinds, alpha)
    climbs = [_Climb(u, k, f) for u, k, f in zip(starts, kinds, f_start, strict=True)]
    live = [c for c in climbs if c.ask() is not None or _ended(progress)]
    while live:
        U = np.array([c.asked for c in live])
        rows = _difference_rows(U)
        row_kinds = np.repeat([c.kind for c in live], rows.shape[1])
        v = _values_by_kind(space, rows.reshape(-1, U.shape[1]), row_kinds, alpha)
        f0, grad = _differences(U, v.reshape(rows.shape[:2]), np.array([c.scale for c in live]))
        for c, f, g in zip(live, f0, grad, strict=True):
            c.tell(f, g)
        live = [c for c in live if c.ask() is not None or _ended(progress)]
    return [(c.best_u, c.best_f) for c in climbs]


def _ended(progress) -> bool:
    """Tell ``progress`` that a climb ended; False (it leaves the round)."""
    if progress is not None:
        progress()
    return False


def _local_max(space: Space, u0, alpha, kind):
    """Maximise one kind of value over the cube from u0: :func:`local_maxima` of one start."""
    return local_maxima(space, [u0], [kind], alpha)[0]


#: Differential evolution's settings: generations, population per coordinate,
#: crossover probability, the dithered mutation's range, the energies' spread to stop.
GENERATIONS, POPULATION, CROSSOVER, MUTATION, TOL = 150, 15, 0.7, (0.5, 1.0), 1e-9


class _Evolution:
    """Differential evolution ('best1bin', dithered, deferred updating) for one kind.

    scipy's ``differential_evolution`` with these settings, vectorised over
    the population (its member-by-member choice of donors was most of the
    search's time) and driven from outside: :meth:`ask` gives the points of
    one generation, :meth:`tell` their values, so that the kinds evolve
    together, a batch of terms per generation. The population is the worst
    samples, then uniform points of the seed's stream.
    """

    def __init__(self, starts, kind: str, seed, d: int):
        self.rng = np.random.default_rng(seed)
        size = max(POPULATION * d, len(starts))
        self.population = np.vstack([starts, self.rng.random((size - len(starts), d))])
        self.kind, self.energy, self.scale = kind, None, 1.0
        self.generation, self.done = 0, False
        self._trial = self.population

    def ask(self) -> np.ndarray:
        """The points to evaluate: the population first, then each generation's trials."""
        if self.energy is None:
            return self.population
        rng, (p, d) = self.rng, self.population.shape
        best = self.population[int(np.argmin(self.energy))]
        # two donors per member, distinct from each other and from the member
        members = np.arange(p)
        r0 = rng.integers(0, p - 1, p)
        r0 += r0 >= members
        r1 = rng.integers(0, p - 2, p)
        low, high = np.minimum(members, r0), np.maximum(members, r0)
        r1 += r1 >= low
        r1 += r1 >= high
        mutant = best + rng.uniform(*MUTATION) * (self.population[r0] - self.population[r1])
        cross = rng.random((p, d)) < CROSSOVER
        cross[members, rng.integers(0, d, p)] = True
        trial = np.where(cross, mutant, self.population)
        outside = (trial < 0) | (trial > 1)
        trial[outside] = rng.random(int(outside.sum()))
        self._trial = trial
        return trial

    def tell(self, v: np.ndarray) -> None:
        """The values at :meth:`ask`'s points (-inf where invalid)."""
        if self.energy is None:
            self.scale = abs(v[0]) if np.isfinite(v[0]) and v[0] != 0 else 1.0
            self.energy = np.where(np.isfinite(v), -v / self.scale, 1e6)
            return
        energy = np.where(np.isfinite(v), -v / self.scale, 1e6)
        better = energy < self.energy
        self.population[better], self.energy[better] = self._trial[better], energy[better]
        self.generation += 1
        spread = np.std(self.energy) <= TOL * np.abs(np.mean(self.energy))
        self.done = self.generation >= GENERATIONS or bool(spread)

    @property
    def best(self) -> np.ndarray:
        return self.population[int(np.argmin(self.energy))].copy()


def global_maxima(space: Space, starts: dict, alpha, seeds: dict) -> dict:
    """Differential evolution of each kind over the cube, every kind a generation a batch.

    Parameters
    ----------
    space : Space
    starts : dict
        Kind -> cube points (k, d) the population starts with (the worst samples).
    alpha : ndarray, shape (3,)
        Gains, 1/s.
    seeds : dict
        Kind -> int or SeedSequence of its evolution.

    Returns
    -------
    dict
        Kind -> the best point of its last generation, shape (d,).
    """
    runs = [_Evolution(starts[k], k, seeds[k], space.dim) for k in starts]
    live = runs
    while live:
        points = [r.ask() for r in live]
        kinds = [r.kind for r, p in zip(live, points, strict=True) for _ in p]
        v = _values_by_kind(space, np.vstack(points), kinds, alpha)
        at = 0
        for r, p in zip(live, points, strict=True):
            r.tell(v[at : at + len(p)])
            at += len(p)
        live = [r for r in live if not r.done]
    return {r.kind: r.best for r in runs}


def search(space: Space, starts, alpha, kind: str, seed, progress=None) -> list[np.ndarray]:
    """Worst-case search for one kind of value from the worst samples ``starts`` (k, d).

    Differential evolution over the cube, its population seeded with the
    starts, then local maximisation (L-BFGS-B) from its result and from every
    start, in lockstep. Returns the points the searches end at (the best is
    among them).
    """
    return searches(space, {kind: starts}, alpha, {kind: seed}, progress)


def searches(space: Space, starts: dict, alpha, seeds: dict, progress=None) -> list[np.ndarray]:
    """:func:`search` for several kinds at once: ``starts`` and ``seeds`` by kind.

    The global searches of every kind evolve together, a batch of terms per
    generation; then the local searches of every kind climb together, a batch
    per round. Returns the end points, kind by kind, the global
    search's first.
    """
    with one_blas_thread():
        found = global_maxima(space, starts, alpha, seeds)
        points, kinds = [], []
        for kind, top in starts.items():
            points += [found[kind], *top]
            kinds += [kind] * (len(top) + 1)
        return [u for u, _ in local_maxima(space, points, kinds, alpha, progress)]


@dataclass
class Estimate:
    """Sampled and refined suprema of the three kinds, and where they are."""

    sampled: dict  # kind -> sampled maximum
    refined: dict  # kind -> best value found (>= sampled)
    worst_u: dict  # kind -> cube point of the best value
    values: dict  # kind -> the sampled values, for plots and the EVT fit


def estimate(
    space: Space, samples: Samples, alpha, *, starts: int = 8, seed=0, progress=None, kinds=KINDS
) -> Estimate:
    """Sampled maxima of ratio, lambda_max(sym M) and |c|, then worst-case search.

    For each kind: differential evolution over the cube, its population seeded
    with the worst samples, then local maximisation (L-BFGS-B) from its result
    and from the ``starts`` worst samples. Every point a search ends at is a
    candidate for every kind (lambda_max of sym M is never under the ratio at
    the same point).

    Parameters
    ----------
    space : Space
    samples : Samples
        Valid i.i.d. samples of ``space``.
    alpha : array_like, shape (3,)
        Gains, 1/s.
    starts : int
        Local searches per kind, from the worst samples.
    seed : int or SeedSequence
        Seed of the differential evolution.
    progress : callable, optional
        Called once after each local search.
    kinds : tuple of str
        Kinds to search, default ('ratio', 'sym', 'c_norm'); 'excess' may join.
    """
    alpha = np.asarray(alpha, dtype=float)
    terms = deficit_terms(samples, space.nominal, space.xbar)
    values = {kind: getattr(terms, kind)(alpha) for kind in kinds}
    tops, seeds = {}, {}
    for i, kind in enumerate(kinds):
        if kind == "c_norm" and values[kind].max() == 0.0:
            continue  # c vanishes identically (no velocity or width error)
        tops[kind] = samples.u[np.argsort(values[kind])[::-1][: max(starts, 1)]]
        seeds[kind] = child_seed(seed, i)  # child i: the kind's search
    candidates = searches(space, tops, alpha, seeds, progress=progress) if tops else []
    candidates = np.array(candidates).reshape(-1, space.dim)
    sampled, refined, worst_u = {}, {}, {}
    for kind in kinds:
        best = int(np.argmax(values[kind]))
        sampled[kind] = float(values[kind][best])
        refined[kind], worst_u[kind] = sampled[kind], samples.u[best]
        if len(candidates):
            found = _values(space, candidates, alpha, kind)
            if found.max() > sampled[kind]:
                refined[kind], worst_u[kind] = float(found.max()), candidates[int(np.argmax(found))]
    return Estimate(sampled, refined, worst_u, values)


def local_searches(study_starts: int, kinds=KINDS) -> int:
    """How many local searches :func:`estimate` runs (for progress bars)."""
    return (study_starts + 1) * len(kinds)
