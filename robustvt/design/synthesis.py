"""Gains from convex optimisation, certified (docs/model.md §8 and §9).

Each sample k gives M_k(alpha) = M0_k + E_k diag(alpha) and c_k(alpha), both
affine in alpha. Two convex forms of "V decreases at rate eta":

- exact directions (LP): Xe_k' (diag(alpha) - M_k(alpha)) Xe_k >= eta |Xe_k|^2,
  written a_k . alpha - eta >= b_k with a_k = (Xe_k^2 - g_k) / |Xe_k|^2 and
  b_k = Xe_k' M0_k Xe_k / |Xe_k|^2;
- all directions (LMI): diag(alpha) - sym M_k(alpha) >= eta I.

Problems are declared with cvxpy (Parameters where re-solving helps: the
decay rate of the Pareto front, the bound of the bisection) and solved by
Clarabel. Tens of thousands of samples are handled by constraint generation:
solve on a working set, check every sample, add the violated, repeat; then a
worst-case search against the designed gains adds what it finds, until it
finds nothing.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import cvxpy as cp
import numpy as np

from robustvt import checks
from robustvt.analysis.constants import analyse
from robustvt.analysis.deficit import DeficitTerms, deficit_terms
from robustvt.analysis.search import search, terms_at
from robustvt.analysis.statistics import scenario_eps
from robustvt.errors import Infeasible, InputError
from robustvt.model import parameters
from robustvt.options import CONDITIONS, FORMS, OBJECTIVES
from robustvt.results import Check, Design, LinearDetails, PaperDetails, ScenarioCertificate
from robustvt.seeds import Key, child_seed
from robustvt.study.schema import Study
from robustvt.study.space import Space

__all__ = [
    "DesignData",
    "DesignResult",
    "Infeasible",
    "Settings",
    "declare",
    "design",
    "gain_bounds",
    "pareto",
    "pareto_of",
]

TOL = 1e-7  # slack tolerance, 1/s: Clarabel's accuracy on these problems


@dataclass
class DesignData:
    """The design constraints of a set of samples: their deficit terms and the LP rows.

    ``a``, ``b`` and ``w`` are derived from ``terms``: the LP row a . alpha -
    eta >= b, and w = Xe^2 / |Xe|^2, so that ratio(alpha) = b + (w - a) . alpha.
    ``u`` holds the samples' cube points (for the worst-case searches).
    """

    terms: DeficitTerms
    u: np.ndarray
    a: np.ndarray  # (n, 3)
    b: np.ndarray  # (n,)
    w: np.ndarray  # (n, 3)

    @classmethod
    def from_terms(cls, terms: DeficitTerms, u=None) -> DesignData:
        q0, g = terms.quadratic_coefficients()
        Xe2 = terms.Xe**2
        n2 = Xe2.sum(axis=-1)
        u = np.empty((len(terms), 0)) if u is None else u
        return cls(terms, u, a=(Xe2 - g) / n2[:, None], b=q0 / n2, w=Xe2 / n2[:, None])

    def __len__(self):
        return len(self.b)

    def extend(self, other: DesignData) -> DesignData:
        return DesignData(
            DeficitTerms.concatenate([self.terms, other.terms]),
            *(np.concatenate([getattr(self, k), getattr(other, k)]) for k in "uabw"),
        )

    def take(self, index) -> DesignData:
        return DesignData(self.terms.take(index), *(getattr(self, k)[index] for k in "uabw"))

    def ratio(self, alpha) -> np.ndarray:
        """Xe' M(alpha) Xe / |Xe|^2 per sample (its maximum is the sampled C_M)."""
        return self.b + (self.w - self.a) @ np.asarray(alpha, dtype=float)

    def decay(self, form: str, alpha, condition: str = CONDITIONS[0]) -> np.ndarray:
        """The decay rate each sample guarantees for alpha under a condition.

        'decay': a . alpha - b (lp) or lambda_min(diag(alpha) - sym M) (lmi);
        'theorem1': alpha_min - ratio (lp) or alpha_min - lambda_max(sym M) (lmi),
        whose minimum over the samples is alpha_min - C_M (or - C_M^sym).
        """
        alpha = np.asarray(alpha, dtype=float)
        if condition == "theorem1":
            worst = self.ratio(alpha) if form == "lp" else self.terms.sym(alpha)
            return alpha.min() - worst
        return self.a @ alpha - self.b if form == "lp" else -self.terms.sym_excess(alpha)

    def with_margin(self, margin: float) -> DesignData:
        """The same samples, Theorem 1's LP rows asking alpha_min >= (1 + margin) ratio + eta.

        ratio(alpha) = b + (w - a) . alpha becomes (1 + margin) ratio(alpha): b and
        w - a scaled, w (and the deficit terms) kept. Only for the LP form of
        Theorem 1's condition (the rows of the decay condition change too).
        """
        if margin == 0:
            return self
        k = 1.0 + float(margin)
        return DesignData(self.terms, self.u, self.w - k * (self.w - self.a), k * self.b, self.w)

    def c_norm(self, alpha) -> np.ndarray:
        """|c_k(alpha)| per sample."""
        return self.terms.c_norm(alpha)

    @property
    def c_depends_on_gains(self) -> bool:
        return bool(np.any(self.terms.dX))


def _affine_c(terms: DeficitTerms, k: int, alpha):
    E, dX = terms.E[k], terms.dX[k]
    return terms.c0[k] + cp.multiply(dX, alpha) - E @ cp.multiply(alpha, dX)


def _sym_M(terms: DeficitTerms, k: int, alpha):
    """sym M_k(alpha) = sym(M0_k) + sym(E_k diag(alpha)), affine in alpha."""
    EA = terms.E[k] @ cp.diag(alpha)
    return 0.5 * (terms.M0[k] + terms.M0[k].T) + 0.5 * (EA + EA.T)


def _constraints(data: DesignData, index, form, condition, alpha, eta):
    if condition == "theorem1":
        # alpha_min - ratio_k >= eta, with t <= every alpha_i standing for alpha_min
        t = cp.Variable(name="alpha_min")
        if form == "lp":
            return [
                t <= alpha,
                t - (data.b[index] + (data.w[index] - data.a[index]) @ alpha) >= eta,
            ]
        return [t <= alpha] + [
            (t - eta) * np.eye(3) - _sym_M(data.terms, k, alpha) >> 0 for k in index
        ]
    if form == "lp":
        return [data.a[index] @ alpha - eta >= data.b[index]]
    return [cp.diag(alpha) - _sym_M(data.terms, k, alpha) - eta * np.eye(3) >> 0 for k in index]


def declare(
    data: DesignData, index, *, objective, form, lower, upper, norm="sum", condition=CONDITIONS[0]
):
    """Declare the design problem on the samples ``index``.

    Returns ``(problem, alpha, eta, parameters)``, where ``parameters`` holds
    the cvxpy Parameters ('eta' for min-gain, 'bound' for the min-bound
    bisection) that a caller may change before re-solving.
    """
    alpha = cp.Variable(3, name="alpha")
    eta = cp.Variable(name="eta")
    params = {}
    constraints = [
        alpha >= lower,
        alpha <= upper,
        *_constraints(data, index, form, condition, alpha, eta),
    ]
    if objective == "min-gain":
        params["eta"] = cp.Parameter(nonneg=True, name="eta_required")
        constraints.append(eta == params["eta"])
        size = cp.sum(alpha) if norm == "sum" else cp.max(alpha)
        problem = cp.Problem(cp.Minimize(size), constraints)
    elif objective == "max-decay":
        problem = cp.Problem(cp.Maximize(eta), constraints)
    elif objective == "min-bound":
        params["bound"] = cp.Parameter(nonneg=True, name="bound")
        constraints += [
            cp.norm(_affine_c(data.terms, k, alpha)) <= params["bound"] * eta for k in index
        ]
        problem = cp.Problem(cp.Maximize(eta), constraints)
    else:
        raise InputError(f"objective: unknown {objective!r}")
    return problem, alpha, eta, params


@dataclass
class Solution:
    alpha: np.ndarray | None
    eta: float | None
    status: str
    solve_time: float


def _solve(problem, alpha, eta) -> Solution:
    t0 = time.perf_counter()
    try:
        problem.solve(solver=cp.CLARABEL)
    except cp.SolverError as exc:
        return Solution(None, None, f"solver error: {exc}", time.perf_counter() - t0)
    elapsed = time.perf_counter() - t0
    if problem.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
        return Solution(None, None, problem.status, elapsed)
    return Solution(np.asarray(alpha.value, dtype=float), float(eta.value), problem.status, elapsed)


@dataclass
class Generation:
    """What constraint generation ended with."""

    solution: Solution
    index: np.ndarray  # the final working set
    rounds: int
    solve_time: float
    violated: int = 0  # samples the solution still violates (> 0: stopped at max_rounds)

    @property
    def converged(self) -> bool:
        """Whether the solution meets every sample (not stopped by ``max_rounds``)."""
        return self.violated == 0


def generate(
    data: DesignData,
    *,
    objective,
    form,
    lower,
    upper,
    norm="sum",
    condition=CONDITIONS[0],
    eta=None,
    bound=None,
    index=None,
    start=None,
    working_set=256,
    add=256,
    max_rounds=100,
) -> Generation:
    """Solve on a working set, check every sample, add the violated ones, repeat.

    ``start`` (gains) chooses the first working set: its ``working_set``
    samples of least decay rate. If a working set has no solution, the
    returned solution's ``alpha`` is None.
    """
    if index is None:
        start = np.mean([lower, upper], axis=0) if start is None else start
        index = np.argsort(data.decay(form, start, condition))[:working_set]
    index = np.unique(index)
    total = 0.0
    for rounds in range(1, max_rounds + 1):
        problem, alpha, eta_var, params = declare(
            data,
            index,
            objective=objective,
            form=form,
            lower=lower,
            upper=upper,
            norm=norm,
            condition=condition,
        )
        if "eta" in params:
            params["eta"].value = eta
        if "bound" in params:
            params["bound"].value = bound
        sol = _solve(problem, alpha, eta_var)
        total += sol.solve_time
        if sol.alpha is None:
            return Generation(sol, index, rounds, total)
        slack = data.decay(form, sol.alpha, condition) - sol.eta
        violated = slack < -TOL
        if objective == "min-bound":
            violated |= data.c_norm(sol.alpha) > bound * sol.eta * (1 + 1e-7) + TOL
        if not violated.any():
            return Generation(sol, index, rounds, total)
        worst = np.flatnonzero(violated)[np.argsort(slack[violated])][:add]
        index = np.union1d(index, worst)
    return Generation(sol, index, rounds, total, violated=int(violated.sum()))


@dataclass
class DesignResult:
    """The design (gains, certificate, independent check) and the samples it was fitted to.

    Attributes
    ----------
    design : Design
    data : DesignData
        The design samples and the points the worst-case search added.
    index : ndarray
        The working set: rows of ``data`` the last program held.
    """

    design: Design
    data: DesignData
    index: np.ndarray

    @property
    def report(self) -> dict:
        """``gains.json``'s numbers (:meth:`Design.to_dict`; with its words:
        :func:`robustvt.output.text.records.gains_json`)."""
        return self.design.to_dict()


#: The value the worst-case search maximises for each (form, condition).
SEARCH_KINDS = {
    ("lp", "decay"): "excess",
    ("lmi", "decay"): "sym_excess",
    ("lp", "theorem1"): "ratio",
    ("lmi", "theorem1"): "sym",
}


def worst_decay(space, starts, alpha, form, condition, seed) -> DesignData:
    """Worst-case search of the decay rate the gains guarantee, from cube points ``starts``.

    Returns the design data of the valid points the searches end at.
    """
    points = np.array(search(space, starts, alpha, SEARCH_KINDS[form, condition], seed))
    ok, terms = terms_at(space, points)
    return DesignData.from_terms(terms, points[ok])


def gain_bounds(study: Study) -> tuple[np.ndarray, np.ndarray]:
    """The design's bounds on alpha: alpha_lower, and alpha_upper capped by alpha_T_max / T."""
    cfg = study.design
    limit = cfg.alpha_T_max / study.nominal.T
    lower, upper = np.array(cfg.alpha_lower), np.minimum(np.array(cfg.alpha_upper), limit)
    if np.any(lower >= upper):
        raise InputError(
            f"alpha_lower: must be under alpha_upper and alpha_T_max / T = {limit:.4g}"
        )
    return lower, upper


@dataclass(frozen=True)
class Settings:
    """The design's choices, the study's unless overridden: objective, form, condition, seed."""

    objective: str
    form: str
    condition: str
    seed: int
    margin: float = 0.0

    @classmethod
    def of(
        cls, study: Study, objective=None, form=None, condition=None, seed=None, margin=0.0
    ) -> Settings:
        cfg = study.design
        out = cls(
            cfg.objective if objective is None else objective,
            cfg.form if form is None else form,
            cfg.condition if condition is None else condition,
            study.seed if seed is None else int(seed),
            margin,
        )
        for name, known in (("form", FORMS), ("condition", CONDITIONS), ("objective", OBJECTIVES)):
            if getattr(out, name) not in known:
                value = getattr(out, name)
                raise InputError(f"{name}: expected one of {', '.join(known)}, got {value!r}")
        if margin and (out.condition, out.form) != ("theorem1", "lp"):
            raise InputError(
                f"margin: only for condition theorem1, form lp; got {out.condition}, {out.form}"
            )
        if not margin >= 0:
            raise InputError(f"margin: must be >= 0, got {margin}")
        return out


def design(
    study: Study,
    *,
    objective=None,
    form=None,
    condition=None,
    seed=None,
    progress=None,
    extra=None,
    worlds=(),
    margin=0.0,
) -> DesignResult:
    """Design gains for a study; see :class:`robustvt.study.schema.Design` for the settings.

    Parameters
    ----------
    study : Study
    objective : {'min-gain', 'max-decay', 'min-bound', 'paper'}, optional
        Overrides ``design.objective``.
    form : {'lp', 'lmi'}, optional
        Overrides ``design.form``.
    condition : {'theorem1', 'decay'}, optional
        Overrides ``design.condition``.
    seed : int, optional
        Overrides the study's seed.
    progress : callable, optional
        Called with a short text after each stage.
    extra : ndarray, optional
        Cube points (k, d) added to the design samples as constraints (the
        proof's worst boxes, :func:`prove_design`); not i.i.d., so the scenario
        certificate does not cover them.
    worlds : sequence of robustvt.design.worlds.World
        Worlds other stages found (the search's worst cases, the proof's boxes,
        falsify's and the sweep's failures): they join the constraints as
        ``extra`` does, placed in this study's cube (and in the delay box of a
        latency's design) by :func:`robustvt.design.worlds.encode`.
    margin : float
        Theorem 1's design margin (LP form only): the samples must meet
        alpha_min >= (1 + margin) ratio + eta, room for a proof's overestimate;
        default 0 (alpha_min >= ratio + eta).

    Raises
    ------
    Infeasible
        With the requirement that cannot be met and by how much.
    """
    checks.instance(study, "study", Study, "Study (robustvt.study.schema.load_study)")
    seed = None if seed is None else checks.seed(seed)
    settings = Settings.of(study, objective, form, condition, seed, margin)
    if extra is not None and np.size(extra):  # cube points: (k, d) in [0, 1]
        extra = checks.array(extra, "extra", shape=(-1, -1))
        if not np.all((extra >= 0) & (extra <= 1)):
            raise InputError("extra: cube points must lie in [0, 1]")
    if study.robot.latency_max > 0:  # the delay box depends on the gains: see _design_latency
        return _design_latency(study, settings, progress=progress, extra=extra, worlds=worlds)
    say = progress or (lambda text: None)
    space = Space(study)
    if extra is not None and np.size(extra) and np.shape(extra)[1] != space.dim:
        raise InputError(
            f"extra: expected cube points of {space.dim} coordinates, got {extra.shape}"
        )
    data, fed = _design_data(study, space, settings.seed, extra, worlds)
    data = data.with_margin(settings.margin)
    say(f"{len(data)} design samples" + (f", {fed} worlds found by other stages" if fed else ""))
    if settings.objective == "paper":
        return _design_paper(study, space, data, settings.seed, say, fed)
    kwargs = _generation_options(study, data, settings)
    solved = _solve_and_search(study, space, data, kwargs, settings, say)
    return _linear_result(study, space, solved, settings, fed)


def _design_data(study: Study, space: Space, seed: int, extra, worlds) -> tuple[DesignData, int]:
    """The design samples, then ``extra`` cube points and the worlds found; and how many
    worlds joined."""
    from robustvt.design.worlds import encode

    samples = space.draw(study.design.samples, child_seed(seed, Key.DESIGN_SAMPLES))
    data = DesignData.from_terms(deficit_terms(samples, space.nominal, space.xbar), samples.u)
    fed = 0
    found_points = encode(space, list(worlds)) if len(worlds) else None
    for part, found in ((extra, False), (found_points, True)):
        if part is None or not len(part):
            continue
        part = np.asarray(part, dtype=float).reshape(-1, space.dim)
        ok, terms = terms_at(space, part)
        data = data.extend(DesignData.from_terms(terms, part[ok]))
        fed += int(ok.sum()) if found else 0
    return data, fed


def _generation_options(study: Study, data: DesignData, settings: Settings) -> dict:
    """The options of :func:`generate` for the study (and the bisected bound of min-bound)."""
    cfg = study.design
    lower, upper = gain_bounds(study)
    kwargs = dict(
        objective=settings.objective,
        form=settings.form,
        condition=settings.condition,
        lower=lower,
        upper=upper,
        norm=cfg.norm,
        working_set=cfg.working_set,
        add=cfg.add,
        max_rounds=cfg.max_rounds,
        start=study.gains.values(),
    )
    if settings.objective == "min-gain":
        kwargs["eta"] = cfg.eta
    elif settings.objective == "min-bound" and data.c_depends_on_gains:
        kwargs["bound"] = _bisect_bound(data, kwargs)
        if not np.isfinite(kwargs["bound"]):  # no gains decay at all: say by how much
            _raise_infeasible(settings.objective, None, data, kwargs, cfg)
    elif settings.objective == "min-bound":
        kwargs["objective"] = "max-decay"  # c does not depend on the gains: max eta
    return kwargs


@dataclass
class _Solved:
    """Constraint generation and the worst-case search it alternated with."""

    gen: Generation
    data: DesignData
    index: np.ndarray
    alpha: np.ndarray
    eta: float
    rounds: int
    solve_time: float
    adversarial: int
    search_converged: bool


def _solve_and_search(study, space, data, kwargs, settings, say) -> _Solved:
    """Constraint generation, then a worst-case search at the gains adding what it finds,
    until it finds nothing (at most 10 searches)."""
    form, condition, seed = settings.form, settings.condition, settings.seed
    rounds, adversarial, solve_time, index = 0, 0, 0.0, None
    starts = max(study.analysis.starts, 1)
    search_converged = False
    for search_round in range(10):
        gen = generate(data, index=index, **kwargs)
        rounds, solve_time, index = rounds + gen.rounds, solve_time + gen.solve_time, gen.index
        if gen.solution.alpha is None:
            _raise_infeasible(settings.objective, gen.solution, data, kwargs, study.design)
        alpha, eta = gen.solution.alpha, gen.solution.eta
        say(f"round {search_round}: gains {np.round(alpha, 4).tolist()}, eta {eta:.4g}")
        top = data.u[np.argsort(data.decay(form, alpha, condition))[:starts]]
        found = worst_decay(
            space, top, alpha, form, condition, child_seed(seed, Key.DESIGN_SEARCH, search_round)
        )
        found = found.with_margin(settings.margin)
        new = found.take(found.decay(form, alpha, condition) - eta < -TOL)
        if len(new) == 0:
            search_converged = True
            break
        adversarial += len(new)
        index = np.concatenate([index, len(data) + np.arange(len(new))])
        data = data.extend(new)
    if settings.objective in ("max-decay", "min-bound") and eta <= 0:
        raise Infeasible(
            f"eta: no gains within the bounds make V decrease on every sample "
            f"(largest decay rate {eta:.4g} 1/s <= 0)"
        )
    return _Solved(gen, data, index, alpha, eta, rounds, solve_time, adversarial, search_converged)


def _searched_c_n(study, space, data: DesignData, alpha, seed) -> float:
    """The largest |c| at the gains: over the samples, then searched (as hard to find as
    the worst ratio)."""
    C_N = float(data.c_norm(alpha).max())
    if C_N > 0:
        top = data.u[np.argsort(data.c_norm(alpha))[::-1][: max(study.analysis.starts, 1)]]
        _, terms = terms_at(
            space, search(space, top, alpha, "c_norm", child_seed(seed, Key.DESIGN_C_N))
        )
        C_N = max(C_N, float(terms.c_norm(alpha).max(initial=0.0)))
    return C_N


def _linear_result(study, space, solved: _Solved, settings: Settings, fed: int) -> DesignResult:
    """The design's record: its details, the scenario certificate, the independent check."""
    cfg, gen, alpha, eta = study.design, solved.gen, solved.alpha, solved.eta
    form, condition, seed = settings.form, settings.condition, settings.seed
    C_N = _searched_c_n(study, space, solved.data, alpha, seed)
    bound = C_N / eta if C_N > 0 else 0.0
    radius = study.region.radius
    details = LinearDetails(
        form=form,
        condition=condition,
        margin=float(settings.margin),
        eta=eta,
        C_N=C_N,
        ultimate_bound=bound,
        bound_inside_region=None if radius is None else bool(bound < radius),
        status=gen.solution.status,
        generation_converged=gen.converged,
        violated_at_stop=gen.violated,
        # the search's last points are met only if the loop ended by finding none
        search_converged=solved.search_converged,
        solver="CLARABEL",
        solve_time_s=solved.solve_time,
        rounds=solved.rounds,
        working_set=len(solved.index),
        samples=cfg.samples,
        adversarial_added=solved.adversarial,
        paper_gains={
            name: {"gains": list(g), "eta": float(solved.data.decay(form, g, condition).min())}
            for name, g in parameters.GAIN_SETS.items()
        },
        worlds_added=fed,
    )
    certificate = _certificate(
        cfg.samples,
        decision_variables(settings.objective, condition),
        cfg.beta,
        form,
        condition,
        met=gen.converged,
        adversarial=solved.adversarial + fed,
    )
    checked = check(study, alpha, form, condition, seed=seed + 1)
    designed = Design(settings.objective, tuple(alpha.tolist()), certificate, checked, details)
    return DesignResult(designed, solved.data, solved.index)


def decision_variables(objective: str, condition: str) -> int:
    """The program's free decision variables: the gains (3), the epigraph variable
    alpha_min of the Theorem 1 condition, and eta where it is optimised (not fixed)."""
    return 3 + (condition == "theorem1") + (objective in ("max-decay", "min-bound"))


def _certificate(n, d, beta, form, condition, *, met=True, adversarial=0):
    """The scenario bound (Campi and Garatti) of a design on n i.i.d. samples: probabilistic."""
    return ScenarioCertificate(
        eps=scenario_eps(n, d, beta),
        beta=beta,
        decision_variables=d,
        samples=n,
        form=form,
        condition=condition,
        met=met,
        adversarial=adversarial,
    )


def _bisect_bound(data, kwargs, iterations=40):
    """Smallest ultimate bound b with a feasible design (c depends on the gains)."""
    probe = generate(data, **{**kwargs, "objective": "max-decay"})
    if probe.solution.alpha is None or probe.solution.eta <= 0:
        return float("inf")
    lo, hi = 0.0, 2 * data.c_norm(probe.solution.alpha).max() / probe.solution.eta
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        gen = generate(data, **{**kwargs, "objective": "min-bound", "bound": mid})
        feasible = gen.solution.alpha is not None and gen.solution.eta > 0
        lo, hi = (lo, mid) if feasible else (mid, hi)
        if hi - lo < 1e-4 * hi:
            break
    return hi


def _raise_infeasible(objective, solution, data, kwargs, cfg):
    if objective == "min-gain":
        best = generate(data, **{**kwargs, "objective": "max-decay"})
        reach = best.solution.eta
        raise Infeasible(
            f"eta: the required decay rate {cfg.eta:g} 1/s cannot be met under the gain bounds; "
            f"the largest reachable on the design samples is {reach:.4g} 1/s (short by "
            f"{cfg.eta - reach:.4g}; a worst-case search can only lower it)"
        )
    # every other objective needs V to decrease on every design sample (eta > 0): by how much
    best = generate(data, **{**kwargs, "objective": "max-decay"})
    reach = best.solution.eta
    status = best.solution.status if solution is None else solution.status
    if reach is None:
        raise Infeasible(
            f"{objective}: no gains within design.alpha_lower, alpha_upper and alpha_T_max "
            f"solve the design problem ({status}); widen the gain bounds"
        )
    raise Infeasible(
        f"{objective}: no gains within the gain bounds make V decrease on every design sample: "
        f"the largest decay rate reachable is {reach:.4g} 1/s (short of > 0 by "
        f"{max(-reach, 0.0):.4g} 1/s; a worst-case search can only lower it)"
    )


def check(study: Study, alpha, form, condition, *, seed) -> Check:
    """Independent check of designed gains with a fresh seed.

    C_M re-estimated with the worst-case search (Theorem 1: alpha_min > C_M),
    and the least decay rate of the design's own condition on fresh samples
    and their worst-case search.
    """
    analysed, _ = analyse(study, alpha=alpha, seed=seed)
    space = Space(study)
    fresh = space.draw(study.analysis.samples, child_seed(seed, Key.CHECK_SAMPLES))
    data = DesignData.from_terms(deficit_terms(fresh, space.nominal, space.xbar))
    decay = data.decay(form, alpha, condition)
    top = fresh.u[np.argsort(decay)[: max(study.analysis.starts, 1)]]
    found = worst_decay(space, top, alpha, form, condition, child_seed(seed, Key.CHECK_SEARCH))
    least = float(min(decay.min(), found.decay(form, alpha, condition).min(initial=np.inf)))
    return Check(
        seed=seed,
        C_M=analysed.C_M,
        C_M_sampled=analysed.C_M_sampled,
        C_N=analysed.C_N,
        margin=analysed.margin,
        alpha_min_above_C_M=analysed.verdict.holds,
        eta_found=least,
    )


def _paper_scale(data: DesignData, d):
    """Least s with s min(d) > C_M(s d) on the samples: the paper's form, in closed form.

    ratio_k(s d) = r0_k + s r1_k with r0 = b, r1 = (w - a) . d, so the
    condition s (min d - r1_k) > r0_k is one inequality in s per sample.

    Returns ``(s_min, s_max, scale_free)``; s_min is None when no scale works.
    """
    r0, r1 = data.b, data.ratio(d) - data.b
    slope = d.min() - r1
    if np.all(np.abs(r0) <= 1e-12 * max(1.0, float(np.abs(r1).max()))):
        # static target without width error: C_M(s d) = s C_M(d)
        return (0.0, np.inf, True) if np.all(slope > 0) else (None, None, True)
    pos, neg = slope > 0, slope <= 0
    if np.any(neg & (r0 >= 0)):
        return None, None, False
    s_min = max(0.0, float(np.max(r0[pos] / slope[pos]))) if pos.any() else 0.0
    s_max = float(np.min(r0[neg] / slope[neg])) if neg.any() else np.inf
    return (s_min, s_max, False) if s_min < s_max else (None, None, False)


def _design_paper(study, space, data, seed, say, fed=0):
    """The paper's form along the direction d, then a worst-case search at the result."""
    cfg = study.design
    d = parameters.gains(cfg.direction)
    adversarial = 0
    for rounds in range(1, 11):
        s_min, s_max, scale_free = _paper_scale(data, d)
        if s_min is None:
            where = "every scale" if scale_free else "any scale"
            raise Infeasible(
                f"direction: alpha_min > C_M fails at {where} of the direction {d.tolist()} "
                f"(C_M / alpha_min = {float(data.ratio(d).max() / d.min()):.4g} on the samples "
                "at scale 1); only another direction (other gain ratios) helps"
            )
        s = 1.0 if scale_free else s_min * (1 + 1e-9)
        alpha = s * d
        top = data.u[np.argsort(data.ratio(alpha))[::-1][:4]]
        found = worst_decay(
            space, top, alpha, "lp", "theorem1", child_seed(seed, Key.DESIGN_PROOF, rounds)
        )
        bad = found.take(found.ratio(alpha) >= alpha.min())
        if not len(bad):
            break
        adversarial += len(bad)
        data = data.extend(bad)
    say(f"scale {s:.4g}")
    checked, _ = analyse(study, alpha=alpha, seed=seed + 1)
    details = PaperDetails(
        direction=d.tolist(),
        scale=s,
        scale_free=scale_free,
        scale_max=None if s_max == np.inf else s_max,
        scale_min=None if scale_free else s_min,
        rounds=rounds,
        samples=cfg.samples,
        adversarial_added=adversarial,
        worlds_added=fed,
    )
    independent = Check(
        seed=seed + 1,
        C_M=checked.C_M,
        C_M_sampled=checked.C_M_sampled,
        C_N=checked.C_N,
        margin=checked.margin,
        alpha_min_above_C_M=checked.verdict.holds,
    )
    certificate = _certificate(cfg.samples, 1, cfg.beta, "lp", "theorem1")
    designed = Design("paper", tuple(alpha.tolist()), certificate, independent, details)
    return DesignResult(designed, data, np.arange(len(data)))


def pareto_of(study: Study, result: DesignResult) -> dict | None:
    """The Pareto front of a design on its own samples (None for the 'paper' objective)."""
    designed = result.design
    if designed.objective == "paper":
        return None
    lower, upper = gain_bounds(study)
    return pareto(
        result.data,
        form=designed.details.form,
        condition=designed.details.condition,
        lower=lower,
        upper=upper,
        norm=study.design.norm,
    )


def pareto(data: DesignData, *, form, condition, lower, upper, points=12, norm="sum") -> dict:
    """Gain size against the decay rate met on the design samples.

    min-gain at decay rates from 0 to the largest reachable under the bounds;
    the problem of a working set is declared once and re-solved with its eta
    Parameter changed. The paper's gain sets are placed by the decay rate they
    guarantee on the same samples (negative: not certified).

    Returns ``{'front': [rows], 'eta_max': float, 'paper': {name: row}}``.
    """
    common = dict(form=form, condition=condition, lower=lower, upper=upper, norm=norm)
    top = generate(data, objective="max-decay", **common)
    eta_max = top.solution.eta if top.solution.alpha is not None else 0.0
    rows, index = [], top.index
    for eta in np.linspace(0.0, max(eta_max, 0.0), points):
        problem, alpha, eta_var, params = declare(data, index, objective="min-gain", **common)
        met = False
        for _ in range(20):  # re-solve with the Parameter, grow the working set if needed
            params["eta"].value = eta
            sol = _solve(problem, alpha, eta_var)
            if sol.alpha is None:
                break
            slack = data.decay(form, sol.alpha, condition) - eta
            if slack.min() >= -TOL:
                met = True
                break
            index = np.union1d(index, np.argsort(slack)[:64])
            problem, alpha, eta_var, params = declare(data, index, objective="min-gain", **common)
        if not met:  # no solution, or one that still violates samples at the cap: no row
            continue
        rows.append(_front_row(data, sol.alpha, eta))
    paper = {
        name: _front_row(data, np.array(g), float(data.decay(form, g, condition).min()))
        for name, g in parameters.GAIN_SETS.items()
    }
    return {"front": rows, "eta_max": float(eta_max), "paper": paper}


def _front_row(data, alpha, eta):
    C_N = float(data.c_norm(alpha).max())
    return {
        "eta": float(eta),
        "gains": [float(x) for x in alpha],
        "sum": float(np.sum(alpha)),
        "max": float(np.max(alpha)),
        "C_N": C_N,
        "ultimate_bound": C_N / eta if eta > 0 and C_N > 0 else None,
    }


#: The design margin's growth per round at most, and the largest margin tried.
MARGIN_GROWTH, MARGIN_MAX = 1.5, 4.0


def next_margin(margin: float, alpha_min: float, upper: float | None) -> float:
    """The design margin that would put alpha_min above the proof's bound ``upper``.

    The proof's overestimate scales with the gains (C_M does, for a static target),
    so the margin grows by the factor it fell short, upper / alpha_min, and 5% more;
    at most ``MARGIN_GROWTH`` times 1 + margin a round (a bound far off is a budget
    too small, not a margin), at least 5 points.
    """
    short = 2.0 if upper is None else max(upper / alpha_min, 1.0)
    grown = (1 + margin) * min(short * 1.05, MARGIN_GROWTH) - 1
    return float(max(grown, margin + 0.05))


#: The smallest step of a margin bisected after an infeasible design, points.
MARGIN_STEP = 0.02


def bisected_margin(designed: float, infeasible: float) -> float | None:
    """The margin halfway between the largest one designed and one found infeasible.

    A margin the gain bounds cannot meet is not the end of the proof's rounds: the
    room the proof needs may lie between the two. None once they are within
    :data:`MARGIN_STEP` (a round would buy less room than that).
    """
    if infeasible - designed < MARGIN_STEP:
        return None
    return 0.5 * (designed + infeasible)


def margin_buys_nothing(record: list[dict]) -> bool:
    """Whether the last design margin raised the check's alpha_min / C_M by under 1%.

    Where C_M grows in proportion to the gains (a static target, whose ratio has no
    constant term), a larger margin only scales the gains up: the proof's relative
    room, alpha_min / C_M - 1, stays the same, and so does its verdict.
    """
    if len(record) < 2 or record[-1]["margin"] <= record[-2]["margin"]:
        return False
    return record[-1]["check_margin"] < 1.01 * record[-2]["check_margin"]


def prove_design(study: Study, *, rounds=4, evaluations=None, progress=None, **options):
    """Design, prove, and while the proof does not close design again: the margin it needs.

    The proof is :func:`robustvt.analysis.constants.analyse` with ``prove=True``
    on the designed gains, in decision mode (each supremum searched against its
    verdict's threshold). Theorem 1's condition (``condition='theorem1'``) or the
    direct decay condition (``'decay'``) must come out ``proved``. After a round:

    - refuted (a point of the region breaks the designed gains): the point, and the
      centres of the boxes with the largest bounds, join the design's constraints;
    - undecided (the bound above alpha_min): for Theorem 1 (LP form) the design
      margin grows (:func:`next_margin`), alpha_min >= (1 + margin) ratio + eta on
      the samples, so that the gains leave the proof the room it needs; for the
      decay condition, the worst boxes join the constraints;
    - a margin the gain bounds cannot meet: halfway back to the last one designed
      (:func:`bisected_margin`); a margin that raised the check's alpha_min / C_M
      by under 1% ends the rounds (:func:`margin_buys_nothing`: it scaled the gains);
    - a moving target: Theorem 1 proved with its ultimate bound not yet proved inside
      the region is undecided (the margin grows); where the values found already put
      that bound outside the region (:func:`ultimate_reach`), no proof at these gains
      can bring it in: where :func:`bound_remedy`'s design (min-bound at the loop's
      sampling limit) puts the bound found inside, the rounds go on with it (its
      ``adopted``); else they end, naming that gain bound.

    Parameters
    ----------
    study : Study
    rounds : int
        Designs at most, default 4.
    evaluations : int, optional
        Boxes per supremum of each proof (default ``analysis.prove_boxes``).
    progress : callable, optional
        Called with a short text after each round.
    **options
        Passed to :func:`design` (objective, form, condition, seed).

    Returns
    -------
    DesignResult
        Its report gains ``proof``: ``status`` ('proved' only where Theorem 1's
        verdict on the designed gains is proved, and their ultimate bound inside
        the region; else 'not proved'), ``ultimate`` (the verdict's ultimate bound
        and its ``reach``), ``remedy`` (:func:`bound_remedy`, where out of reach),
        ``condition_status`` (the design condition's verdict), ``rounds`` (each
        round's margin, gains and verdicts), ``margin``, ``points_added`` and the
        last analysis' bounds and verdict.
    """
    if study.robot.latency_max > 0:  # the box would follow the gains of every round
        raise InputError(
            "robot.latency: the proof-driven design does not cover latency yet; design "
            "without --prove, then prove the gains with robustvt cm --prove"
        )
    say = progress or (lambda text: None)
    condition = options.get("condition") or study.design.condition
    form = options.get("form") or study.design.form
    grows = (condition, form) == ("theorem1", "lp")
    space = Space(study)
    extra, margin, designed = np.empty((0, space.dim)), 0.0, 0.0
    record: list[dict] = []
    remedy = None
    for round_ in range(1, rounds + 1):
        try:
            result = design(study, extra=extra, margin=margin, **options)
        except Infeasible:
            if round_ == 1 or not record:
                raise
            margin = bisected_margin(designed, margin)
            if margin is None or round_ == rounds:
                say(f"proof round {round_}: infeasible; the last design stands")
                break
            say(f"proof round {round_}: infeasible; margin {margin:.3g} next")
            continue
        last, designed = result, margin
        alpha = list(result.design.gains)
        early, tried = _outside_found(study, result.design.check, alpha), None
        if early is not None and round_ < rounds:  # no proof of these gains can be "proved"
            tried = bound_remedy(study, options)
            if _remedy_reaches(tried):
                record.append(_unproved_round(round_, margin, alpha, result.design.check))
                say(f"proof round {round_}: gains {np.round(alpha, 4).tolist()}: the check's "
                    f"values found put the ultimate bound at {early:.4g} px, outside the region; "
                    f"min-bound design at alpha_upper {tried['alpha_upper']:.4g} next")  # fmt: skip
                study, options = remedy_study(study), _without(options, "objective")
                remedy = tried | {"adopted": True, "from_gains": alpha, "from_found": early}
                extra, margin, designed = np.empty((0, space.dim)), 0.0, 0.0
                continue
        proved, _ = analyse(study, alpha=alpha, prove=True, evaluations=evaluations)
        v = proved.verdict
        status = v.status if condition == "theorem1" else v.decay_status
        reach = ultimate_reach(v)
        record.append({"round": round_, "margin": margin, "gains": alpha, "theorem1": v.status,
                       "decay": v.decay_status, "C_M": proved.C_M,
                       "C_M_upper": proved.C_M_upper, "ultimate": reach,
                       "check_margin": result.design.check.margin})  # fmt: skip
        say(f"proof round {round_}: margin {margin:.3g}, gains {np.round(alpha, 4).tolist()}, "
            f"{condition} {status}, ultimate bound {reach}")  # fmt: skip
        if reach == "outside":  # no proof can put it inside at these gains: say what would
            remedy = tried or bound_remedy(study, options)
            if not _remedy_reaches(remedy) or round_ == rounds:
                break
            # the rounds go on with the design that can: min-bound at the sampling limit
            say(f"proof round {round_}: the ultimate bound found lies outside the region; "
                f"min-bound design at alpha_upper {remedy['alpha_upper']:.4g} next")  # fmt: skip
            study, options = remedy_study(study), _without(options, "objective")
            remedy = remedy | {"adopted": True, "from_gains": alpha, "from_found": v.ultimate_bound}
            extra, margin, designed = np.empty((0, space.dim)), 0.0, 0.0
            continue
        if status == "proved" and reach == "open" and condition == "theorem1":
            status = "undecided"  # Theorem 1 proved, its ultimate bound not yet: more room
        if status == "proved" or round_ == rounds:
            break
        if grows and status == "undecided":
            if margin_buys_nothing(record):
                say(f"proof round {round_}: the margin scaled the gains, not alpha_min / C_M")
                break
            margin = next_margin(margin, v.alpha_min, proved.C_M_upper)
            if margin > MARGIN_MAX:
                break
            continue
        extra = np.vstack([extra, _proof_points(space, alpha, proved, condition)])
    result = last
    proof = _proof_record(condition, record, extra, proved, v)
    result.design = dataclasses.replace(result.design, proof=proof | {"remedy": remedy})
    return result


def _outside_found(study: Study, check: Check, alpha) -> float | None:
    """The ultimate bound C_N / (alpha_min - C_M) at the design check's values found
    (lower bounds: the bound is at least this), where it lies at or outside the region's
    largest invariant ball; else None."""
    bound = check.ultimate_bound(min(alpha))
    return bound if _outside(study, bound) else None


def _outside(study: Study, bound: float | None) -> bool:
    """Whether an ultimate bound (px, None for none) lies at or outside the region's
    largest invariant ball."""
    from robustvt.analysis.region import inner_radius

    return bound is not None and bound > 0 and bound >= inner_radius(Space(study))


def _unproved_round(round_: int, margin: float, alpha, check: Check) -> dict:
    """A round of :func:`prove_design` whose gains no proof was run on (the check's values
    found already put their ultimate bound outside the region)."""
    return {"round": round_, "margin": margin, "gains": alpha, "theorem1": "not run",
            "decay": "not run", "C_M": check.C_M, "C_M_upper": None, "ultimate": "outside",
            "check_margin": check.margin}  # fmt: skip


def ultimate_reach(v) -> str:
    """Where Theorem 1's ultimate bound C_N / (alpha_min - C_M) stands after a proof.

    'proved': from the sound upper bounds, inside the region's largest invariant ball
    (0 where C_N is proved 0: a static target); 'outside': the values found (lower
    bounds of C_M and C_N, so the bound itself is at least this) already put it at
    or outside that ball, which no proof at these gains can change; 'open': neither.
    """
    if v.ultimate_bound_proved is not None:
        return "proved"
    found, radius = v.ultimate_bound, v.invariant_radius
    if found is not None and radius is not None and found >= radius:
        return "outside"
    return "open"


def bound_remedy(study: Study, options: dict) -> dict | None:
    """The min-bound design at the loop's sampling limit alpha_T_max / T: the gain bound
    that would bring a moving target's ultimate bound inside the region, if any.

    Returns None where the design already was that one; else ``alpha_upper`` (1/s,
    each gain), ``gains`` (None where infeasible) and ``bound``, the check's
    C_N / (alpha_min - C_M) (found, a fresh seed; None where alpha_min <= C_M found),
    with ``radius`` the region's largest invariant ball, px.
    """
    from robustvt.analysis.region import inner_radius

    cfg = study.design
    limit = float(cfg.alpha_T_max / study.nominal.T)
    objective = options.get("objective") or cfg.objective
    if objective == "min-bound" and min(cfg.alpha_upper) >= limit:
        return None
    out = {"alpha_upper": limit, "gains": None, "bound": None,
           "radius": inner_radius(Space(study)), "adopted": False}  # fmt: skip
    try:
        made = design(remedy_study(study), **_without(options, "objective"))
    except Infeasible:
        return out
    gains = [float(g) for g in made.design.gains]
    return out | {"gains": gains, "bound": made.design.check.ultimate_bound(min(gains))}


def adopt_remedy(study: Study, alpha, found_bound: float | None, options: dict) -> dict | None:
    """The design to go on with where ``alpha``'s ultimate bound cannot be proved inside
    the region: where ``found_bound`` (C_N / (alpha_min - C_M) from values found, px,
    None for none) lies at or outside the region's largest invariant ball and
    :func:`bound_remedy`'s design puts the bound found inside, that remedy, ``adopted``,
    with the gains and bound it replaces (design it with :func:`remedy_study`); else None
    (None too where the design already is that one)."""
    if not _outside(study, found_bound):
        return None
    tried = bound_remedy(study, options)
    if not _remedy_reaches(tried):
        return None
    assert tried is not None  # (it reaches)
    return tried | {"adopted": True, "from_gains": [float(a) for a in alpha],
                    "from_found": float(found_bound)}  # fmt: skip


def remedy_study(study: Study) -> Study:
    """``study`` with its design a min-bound one at the loop's sampling limit
    alpha_T_max / T (each gain)."""
    cfg = study.design
    limit = float(cfg.alpha_T_max / study.nominal.T)
    update = {"objective": "min-bound", "alpha_upper": (limit,) * 3}
    return study.model_copy(update={"design": cfg.model_copy(update=update)})


def _remedy_reaches(remedy: dict | None) -> bool:
    """Whether the remedy's design puts the ultimate bound found inside the region."""
    return bool(remedy and remedy["bound"] is not None and remedy["bound"] < remedy["radius"])


def _without(options: dict, key: str) -> dict:
    return {k: v for k, v in options.items() if k != key}


def _proof_points(space: Space, alpha, proved, condition) -> np.ndarray:
    """Cube points of the proof: its witness (a point that reached the bound's lower
    value) and the centres of its boxes with the largest bounds."""
    from robustvt.analysis.bounds import Problem

    kind = "ratio" if condition == "theorem1" else "excess"
    bound = proved.proof["suprema"][kind]
    problem = Problem(space, alpha, kind)
    z = [[np.mean(w["box"][n]) for n in problem.names] for w in bound["where"]]
    faces = [w["face"] for w in bound["where"]]
    if bound.get("witness"):
        z.append([bound["witness"]["point"][n] for n in problem.names])
        faces.append(bound["witness"]["face"])
    if not z:
        return np.empty((0, space.dim))
    return problem.cube(np.array(z), np.array(faces))


def _proof_record(condition, record, extra, proved, v) -> dict:
    """gains.json's ``proof``: 'proved' only where Theorem 1's verdict is proved and its
    ultimate bound is proved inside the region (:func:`ultimate_reach`)."""
    last = record[-1]
    condition_status = last["theorem1"] if condition == "theorem1" else last["decay"]
    reach = ultimate_reach(v)
    return {
        # a moving target's gains are proved only with their ultimate bound inside the region
        "status": "proved" if v.status == "proved" and reach == "proved" else "not proved",
        "ultimate": v.ultimate | {"reach": reach, "found": v.ultimate_bound},
        "theorem1": v.status,
        "condition": condition,
        "condition_status": condition_status,
        "margin": last["margin"],
        "rounds": len(record),
        "history": record,
        "points_added": len(extra),
        "label": "deterministic where proved: sound upper bounds over the whole region",
        "C_M": proved.C_M,
        "C_M_upper": proved.C_M_upper,
        "excess": proved.excess,
        "excess_upper": proved.excess_upper,
        "verdict": v,
        "boxes": proved.proof["boxes"],
    }


#: Rounds of the latency design: each sizes the delay box at the gains of the round before.
LATENCY_ROUNDS = 2


def _design_latency(study: Study, settings: Settings, **options) -> DesignResult:
    """Gains for a study with camera latency (docs/model.md §11).

    The delay box |dX_i| <= tau R_i grows with the gains (R is the largest
    image rate found under the controller's command), so the design is
    repeated: the box of round k is sized at the gains of round k - 1 (the
    study's gains, clipped to the design's bounds, for the first), for
    LATENCY_ROUNDS rounds. ``gains.json`` says at which gains the last box
    was sized (``latency.sized_at``).
    """
    from robustvt.analysis.latency import with_latency

    lower, upper = gain_bounds(study)
    at = np.clip(study.gains.values(), lower, upper)
    chosen = dict(
        objective=settings.objective, form=settings.form, condition=settings.condition,
        seed=settings.seed,
    )  # fmt: skip
    for _ in range(LATENCY_ROUNDS):
        derived, info = with_latency(study, at, seed=settings.seed)
        result = design(derived, **chosen, **options)
        sized_at, at = at, np.asarray(result.design.gains, dtype=float)
    info = info | {"sized_at": [float(x) for x in sized_at], "rounds": LATENCY_ROUNDS}
    details = dataclasses.replace(result.design.details, latency=info)
    return dataclasses.replace(result, design=dataclasses.replace(result.design, details=details))
