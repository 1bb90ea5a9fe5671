"""CMA-ES, one generation as a few array operations: the search step of falsification.

The covariance matrix adaptation evolution strategy with the default
parameters and the active (negative-weight) covariance update of Hansen's
tutorial [1]_, Table 1 and Algorithm (C.1-C.2), the algorithm that the
``cma`` package runs by default. It is written here because the package's
``ask`` and ``tell`` handle each solution in Python (its archive, its
genotype transformation, the Mahalanobis norm of each negative-weight
solution): about 2.5 ms per generation of 256 solutions, an eighth of the
time the generation's simulations take, and the search loop's speed is
measured against the bare simulator (``benchmarks/falsify.py``). Here a
generation costs one (popsize, n) random draw, one sort and one
eigendecomposition. ``tests/test_cmaes.py`` checks it against the ``cma``
package on the sphere and an ill-conditioned rotated ellipsoid.

Points are minimised; the strategy is unbounded (the caller folds its
points into a box).

References
----------
.. [1] N. Hansen, "The CMA Evolution Strategy: A Tutorial",
   arXiv:1604.00772, 2016.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["CMAES"]


class CMAES:
    """A CMA-ES run: :meth:`ask` a population, :meth:`tell` its values, until :meth:`stop`.

    Parameters
    ----------
    x0 : array_like, shape (n,)
        Initial mean, n >= 2.
    sigma0 : float
        Initial step size, > 0.
    popsize : int
        Solutions per generation (lambda), >= 2.
    rng : numpy.random.Generator
        Source of the standard normal draws (a SeedSequence child, so that a
        run depends on its seed alone).
    tolfun : float
        Stop when this generation's values and the best values of the last
        ``10 + ceil(30 n / popsize)`` generations all lie within tolfun.
        Default 1e-11.
    tolx : float
        Stop when sigma times every coordinate's standard deviation and
        evolution path is below tolx. Default 1e-11.
    """

    def __init__(self, x0, sigma0, popsize, rng, *, tolfun=1e-11, tolx=1e-11):
        x0 = np.asarray(x0, dtype=float)
        if x0.ndim != 1 or x0.size < 2:
            raise ValueError(f"x0: must be a vector of 2 or more coordinates, got shape {x0.shape}")
        if not sigma0 > 0:
            raise ValueError(f"sigma0: must be > 0, got {sigma0!r}")
        if not isinstance(popsize, int | np.integer) or popsize < 2:
            raise ValueError(f"popsize: must be an integer >= 2, got {popsize!r}")
        n, lam = x0.size, int(popsize)
        self.n, self.popsize, self.rng = n, lam, rng
        self.tolfun, self.tolx = float(tolfun), float(tolx)
        # Table 1: weights of all lambda ranks, the worst ones negative
        w = math.log((lam + 1) / 2) - np.log(np.arange(1, lam + 1))
        pos, neg = w[w > 0], w[w < 0]
        self.mu = pos.size
        self.mueff = pos.sum() ** 2 / (pos**2).sum()
        mueff_neg = neg.sum() ** 2 / (neg**2).sum() if neg.size else 0.0
        self.c1 = 2 / ((n + 1.3) ** 2 + self.mueff)
        self.cmu = min(
            1 - self.c1,
            2 * (self.mueff - 2 + 1 / self.mueff) / ((n + 2) ** 2 + self.mueff),
        )
        neg_scale = min(
            1 + self.c1 / self.cmu,
            1 + 2 * mueff_neg / (self.mueff + 2),
            (1 - self.c1 - self.cmu) / (n * self.cmu),
        )
        self.weights = np.where(w >= 0, w / pos.sum(), neg_scale * w / -neg.sum())
        self.cs = (self.mueff + 2) / (n + self.mueff + 5)
        self.damps = 1 + 2 * max(0.0, math.sqrt((self.mueff - 1) / (n + 1)) - 1) + self.cs
        self.cc = (4 + self.mueff / n) / (n + 4 + 2 * self.mueff / n)
        self.chi_n = math.sqrt(n) * (1 - 1 / (4 * n) + 1 / (21 * n**2))  # E|N(0, I)|
        self.mean = x0.copy()
        self.sigma = float(sigma0)
        self.C = np.eye(n)
        self.B, self.D = np.eye(n), np.ones(n)  # C = B diag(D^2) B'
        self.ps, self.pc = np.zeros(n), np.zeros(n)
        self.generation = 0
        self.best_history: list[float] = []
        self.max_generations = 100 + 150 * (n + 3) ** 2 // int(math.sqrt(lam))
        self._flat = 0  # consecutive generations of flat fitness
        self._z = None

    def ask(self):
        """The next population, shape (popsize, n): mean + sigma B D z, z standard normal."""
        self._z = self.rng.standard_normal((self.popsize, self.n))
        self._y = (self._z * self.D) @ self.B.T
        return self.mean + self.sigma * self._y

    def tell(self, values):
        """Update the distribution from the values (popsize,) of the points last asked for."""
        if self._z is None:
            raise RuntimeError("tell: no population asked for")
        values = np.asarray(values, dtype=float)
        if values.shape != (self.popsize,):
            raise ValueError(f"values: expected shape ({self.popsize},), got {values.shape}")
        n, w = self.n, self.weights
        order = np.argsort(values, kind="stable")
        y, z = self._y[order], self._z[order]
        self._z = None
        self.generation += 1
        g = self.generation
        y_w = w[: self.mu] @ y[: self.mu]  # the mean's step, in units of sigma
        self.mean = self.mean + self.sigma * y_w
        # C^(-1/2) y_w = B z_w
        self.ps = (1 - self.cs) * self.ps + math.sqrt(self.cs * (2 - self.cs) * self.mueff) * (
            self.B @ (w[: self.mu] @ z[: self.mu])
        )
        ps_norm = float(np.linalg.norm(self.ps))
        h_sigma = (
            ps_norm / math.sqrt(1 - (1 - self.cs) ** (2 * g)) < (1.4 + 2 / (n + 1)) * self.chi_n
        )
        self.pc = (1 - self.cc) * self.pc + h_sigma * math.sqrt(
            self.cc * (2 - self.cc) * self.mueff
        ) * y_w
        # negative weights act on directions rescaled to the length sqrt(n) in C's metric
        # (|C^(-1/2) y| = |z|), so that the update keeps C positive definite
        w_o = np.where(w >= 0, w, w * n / np.maximum(np.einsum("ij,ij->i", z, z), 1e-300))
        delta = (1 - h_sigma) * self.cc * (2 - self.cc)
        self.C = (
            (1 + self.c1 * delta - self.c1 - self.cmu * w.sum()) * self.C
            + self.c1 * np.outer(self.pc, self.pc)
            + self.cmu * (y.T * w_o) @ y
        )
        self.sigma *= math.exp(self.cs / self.damps * (ps_norm / self.chi_n - 1))
        self.C = 0.5 * (self.C + self.C.T)
        d2, self.B = np.linalg.eigh(self.C)
        self.D = np.sqrt(np.maximum(d2, 0.0))
        ranked = values[order]
        self.best_history.append(float(ranked[0]))
        # a flat fitness (a quarter of the population tied with the best) gives no
        # direction: widen the search, as the cma package does, and stop if it stays flat
        if ranked[0] == ranked[min(self.popsize - 1, math.ceil(0.1 + self.popsize / 4))]:
            self._flat += 1
            self.sigma *= math.exp(0.2 + self.cs / self.damps)
        else:
            self._flat = 0
        self._values = ranked

    def stop(self) -> str | None:
        """The reason the run ended, or None while it goes on."""
        if self.generation == 0:
            return None
        if self.generation >= self.max_generations:
            return "maxiter"
        if self._flat > 1:
            return "flatfitness"
        recent = self.best_history[-(10 + math.ceil(30 * self.n / self.popsize)) :]
        spread = max(self._values[-1], *recent) - min(self._values[0], *recent)
        if self.generation > 1 and spread < self.tolfun:
            return "tolfun"
        scale = self.sigma * np.maximum(np.sqrt(np.diag(self.C)), np.abs(self.pc))
        if np.all(scale < self.tolx):
            return "tolx"
        if self.D.max() > 1e7 * max(self.D.min(), 1e-300):  # condition of C above 1e14
            return "conditioncov"
        return None
