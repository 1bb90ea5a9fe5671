"""Gain design: against brute force, LP against LMI, the paper's form, the check."""

import itertools
from pathlib import Path

import numpy as np
import pytest

from robustvt.analysis.deficit import deficit_terms
from robustvt.design.synthesis import DesignData, Infeasible, design, generate, pareto
from robustvt.output.text.design import scenario_statement
from robustvt.output.text.records import gains_json
from robustvt.study.schema import load_study
from robustvt.study.space import Space

STUDIES = Path(__file__).parent.parent / "studies"
FAST = {"analysis": {"samples": 20_000, "starts": 4}, "design": {"samples": 20_000}}


def small_data(n=400, path="paper_circle.toml"):
    study = load_study(STUDIES / path)
    space = Space(study)
    return DesignData.from_terms(deficit_terms(space.draw(n, 7), space.nominal, space.xbar))


LOWER, UPPER = np.full(3, 0.05), np.full(3, 1.0)


@pytest.mark.parametrize("condition", ["decay", "theorem1"])
def test_lp_min_gain_matches_brute_force(condition):
    data = small_data()
    eta = 0.05
    gen = generate(
        data,
        objective="min-gain",
        form="lp",
        condition=condition,
        lower=LOWER,
        upper=UPPER,
        eta=eta,
        working_set=20,
        add=20,
    )
    assert gen.solution.alpha is not None
    h = 0.95 / 48
    axis = np.arange(0.05, 1.0 + 1e-9, h)
    grid = np.array(list(itertools.product(axis, axis, axis)))
    feasible = np.array([data.decay("lp", a, condition).min() >= eta for a in grid])
    best = grid[feasible].sum(axis=1).min()
    lp = gen.solution.alpha.sum()
    assert lp <= best + 1e-6  # the LP is at least as good as any grid point
    assert lp >= best - 3 * h  # and within the grid spacing of the best
    assert data.decay("lp", gen.solution.alpha, condition).min() >= eta - 1e-6


def test_lp_max_decay_matches_brute_force():
    data = small_data()
    gen = generate(
        data,
        objective="max-decay",
        form="lp",
        condition="decay",
        lower=LOWER,
        upper=UPPER,
        working_set=20,
        add=20,
    )
    h = 0.95 / 24
    axis = np.arange(0.05, 1.0 + 1e-9, h)
    grid = np.array(list(itertools.product(axis, axis, axis)))
    rates = np.array([data.decay("lp", a, "decay").min() for a in grid])
    assert gen.solution.eta >= rates.max() - 1e-7
    lipschitz = np.abs(data.a).sum(axis=1).max()  # |d decay / d alpha|_1 bound
    assert gen.solution.eta <= rates.max() + lipschitz * h


def test_lmi_is_never_less_conservative_than_lp():
    data = small_data(600)
    for eta in (0.02, 0.1, 0.3):
        sols = {
            form: generate(
                data,
                objective="min-gain",
                form=form,
                condition="decay",
                lower=LOWER,
                upper=UPPER,
                eta=eta,
                working_set=40,
                add=40,
            ).solution
            for form in ("lp", "lmi")
        }
        if sols["lmi"].alpha is None:
            continue
        assert sols["lp"].alpha is not None
        assert sols["lmi"].alpha.sum() >= sols["lp"].alpha.sum() - 1e-6
        # LMI gains satisfy every LP constraint: all directions include the exact one
        assert data.decay("lp", sols["lmi"].alpha, "decay").min() >= eta - 1e-6


def test_paper_form_static_target_holds_for_every_scale_or_none():
    study = load_study(STUDIES / "paper_static.toml", **FAST)
    with pytest.raises(Infeasible, match="every scale"):
        design(
            load_study(STUDIES / "paper_static.toml", **FAST, gains={"alpha": "paper_large"}),
            objective="paper",
        )
    # a direction that works does so at any scale, so no least scale is claimed
    works = load_study(
        STUDIES / "paper_static.toml",
        **{**FAST, "design": {"samples": 20_000, "direction": [1.0, 1.0, 1.0]}},
    )
    report = design(works, objective="paper").report
    assert report["scale_free"] and "statement" not in report
    assert "every scale" in gains_json(design(works, objective="paper").design)["statement"]
    assert study.target.motion == "static"


def test_paper_form_moving_target_has_a_least_scale():
    study = load_study(STUDIES / "paper_circle.toml", **FAST)
    result = design(study, objective="paper")
    report, data = result.report, result.data
    assert not report["scale_free"] and report["scale"] > 0
    d = np.array(report["direction"])
    s = report["scale"]
    assert data.decay("lp", s * d, "theorem1").min() >= -1e-9  # holds at s
    assert data.decay("lp", 0.99 * s * d, "theorem1").min() < 0  # fails just below
    assert report["check"]["margin"] == pytest.approx(1.0, abs=0.02)


@pytest.mark.parametrize("path", ["paper_static.toml", "paper_circle.toml"])
def test_designed_gains_pass_the_independent_check(path):
    study = load_study(STUDIES / path, **FAST)
    report = design(study, objective="min-gain").report
    check = report["check"]
    assert check["seed"] != study.seed
    assert check["alpha_min_above_C_M"] and check["margin"] > 1
    assert check["decay_holds"] and check["eta_found"] >= report["eta"] * 0.99
    cert = report["certificate"]
    from scipy.stats import binom

    # sum_{i<d} binom(N, i) eps^i (1 - eps)^(N - i) = beta at the reported eps
    assert binom.cdf(cert["decision_variables"] - 1, cert["samples"], cert["eps"]) == (
        pytest.approx(cert["beta"], rel=1e-6)
    )


def test_infeasible_requirement_says_by_how_much():
    import re

    study = load_study(
        STUDIES / "paper_static.toml", **{**FAST, "design": {"samples": 20_000, "eta": 5.0}}
    )
    with pytest.raises(Infeasible) as info:
        design(study, objective="min-gain")
    found = re.search(
        r"largest reachable on the design samples is ([\d.]+) 1/s \(short by ([\d.]+)",
        str(info.value),
    )
    reach, short = map(float, found.groups())
    # eta <= alpha_min - C_M < alpha_upper = 2, and the shortfall is what is missing
    assert 0 < reach < 2.0 and short == pytest.approx(5.0 - reach, abs=1e-3)


def test_pareto_front_is_monotone_and_places_the_paper_gains():
    data = small_data(500)
    front = pareto(data, form="lp", condition="theorem1", lower=LOWER, upper=UPPER, points=6)
    sizes = [r["sum"] for r in front["front"]]
    assert len(sizes) == 6 and np.all(np.diff(sizes) >= -1e-6)
    assert set(front["paper"]) == {"paper_small", "paper_large"}
    for row in front["front"]:
        assert data.decay("lp", row["gains"], "theorem1").min() >= row["eta"] - 1e-6


@pytest.mark.parametrize(
    ("objective", "condition"),
    list(itertools.product(("min-gain", "max-decay"), ("decay", "theorem1"))),
)
def test_scenario_counts_the_programs_free_decision_variables(objective, condition):
    """The count against cvxpy's own variables: min-gain pins eta by an equality."""
    from robustvt.design.synthesis import decision_variables, declare

    data = small_data(50)
    problem, *_ = declare(
        data,
        np.arange(10),
        objective=objective,
        form="lp",
        lower=[0.01] * 3,
        upper=[2.0] * 3,
        condition=condition,
    )
    size = sum(v.size for v in problem.variables())
    assert decision_variables(objective, condition) == size - (objective == "min-gain")


def test_generation_stopped_at_max_rounds_says_so():
    from robustvt.design.synthesis import _certificate

    data = small_data(400)
    common = dict(objective="min-gain", form="lp", lower=[0.01] * 3, upper=[2.0] * 3, eta=0.02)
    full = generate(data, **common, working_set=4, add=4, max_rounds=100)
    assert full.converged and full.rounds > 1
    capped = generate(data, **common, working_set=4, add=4, max_rounds=1)
    assert not capped.converged and capped.violated > 0
    slack = data.decay("lp", capped.solution.alpha, "decay") - 0.02
    assert capped.violated == int((slack < -1e-7).sum())
    cert = _certificate(400, 3, 1e-6, "lp", "decay", met=capped.converged)
    assert cert["eps"] is None and scenario_statement(cert).startswith("none")


# --- the design margin, and gains designed until proved -----------------------------------


def test_a_design_margin_scales_the_ratio_and_nothing_else():
    data = small_data()
    alpha = np.array([0.4, 0.6, 0.5])
    wide = data.with_margin(0.3)
    np.testing.assert_allclose(wide.ratio(alpha), 1.3 * data.ratio(alpha), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(wide.decay("lp", alpha, "theorem1"),
                               alpha.min() - 1.3 * data.ratio(alpha), atol=1e-12)  # fmt: skip
    np.testing.assert_array_equal(wide.c_norm(alpha), data.c_norm(alpha))
    assert data.with_margin(0.0) is data
    gen = generate(data.with_margin(0.3), objective="min-gain", form="lp", condition="theorem1",
                   lower=LOWER, upper=UPPER, eta=0.02, working_set=40, add=40)  # fmt: skip
    a = gen.solution.alpha
    assert a.min() >= 1.3 * data.ratio(a).max() + 0.02 - 1e-6  # the margin met on every sample


def test_next_margin_grows_by_the_shortfall_within_bounds():
    from robustvt.design.synthesis import MARGIN_GROWTH, next_margin

    # a bound 10% above alpha_min: 1 + m grows by 1.1 * 1.05
    assert next_margin(0.2, 0.1, 0.11) == pytest.approx(1.2 * 1.1 * 1.05 - 1)
    assert next_margin(0.2, 0.1, 10.0) == pytest.approx(1.2 * MARGIN_GROWTH - 1)  # capped
    assert next_margin(0.2, 0.1, 0.1001) == pytest.approx(1.2 * 1.001 * 1.05 - 1)
    assert next_margin(0.0, 0.1, 0.09) == pytest.approx(0.05)  # at least 5 points
    assert next_margin(0.0, 0.1, None) == pytest.approx(MARGIN_GROWTH - 1)


def test_an_infeasible_margin_is_bisected_back_towards_the_last_designed():
    from robustvt.design.synthesis import MARGIN_STEP, bisected_margin

    assert bisected_margin(0.0, 0.466) == pytest.approx(0.233)
    assert bisected_margin(0.1, 0.2) == pytest.approx(0.15)
    assert bisected_margin(0.1, 0.1 + 0.9 * MARGIN_STEP) is None  # too close: no round


def test_a_margin_that_only_scales_the_gains_buys_nothing():
    from robustvt.design.synthesis import margin_buys_nothing

    def rounds(*pairs):
        return [{"margin": m, "check_margin": c} for m, c in pairs]

    assert not margin_buys_nothing(rounds((0.0, 1.16)))
    assert margin_buys_nothing(rounds((0.0, 1.1616), (0.12, 1.1617)))  # theorem1's case
    assert not margin_buys_nothing(rounds((0.0, 1.16), (0.12, 1.25)))  # room grew
    assert not margin_buys_nothing(rounds((0.1, 1.16), (0.1, 1.16)))  # a refutation round


def test_prove_design_bisects_an_infeasible_margin_and_stops_where_it_buys_nothing(
    monkeypatch,
):
    """A stand-in design (infeasible above margin 0.2, alpha_min / C_M fixed at 1.16, as
    theorem1's) and proof (always undecided): the rounds go 0, 0.466 (infeasible),
    0.233 (infeasible), 0.1165, then stop: the margin scaled the gains only."""
    import dataclasses as dc
    from types import SimpleNamespace

    from robustvt.design import synthesis

    @dc.dataclass
    class Made:
        gains: tuple
        check: object
        proof: dict | None = None

    asked = []

    def design(study, extra=None, margin=0.0, **options):
        asked.append(margin)
        if margin > 0.2:
            raise Infeasible("eta: cannot be met under the gain bounds")
        g = 0.02 / (1 - 0.861 * (1 + margin))
        check = SimpleNamespace(margin=1.1616, ultimate_bound=lambda alpha_min: 0.0)  # C_N = 0
        return SimpleNamespace(design=Made((g,) * 3, check))

    def analyse(study, alpha, **options):
        a = min(alpha)
        v = SimpleNamespace(status="undecided", decay_status="undecided", alpha_min=a,
                            ultimate_bound_proved=None, ultimate_bound=0.0, invariant_radius=10,
                            ultimate={"value": 0.0, "status": "found"})  # fmt: skip
        return SimpleNamespace(verdict=v, C_M=0.861 * a, C_M_upper=1.4 * a, excess=-0.02,
                               excess_upper=0.05, proof={"boxes": 10}), None  # fmt: skip

    monkeypatch.setattr(synthesis, "design", design)
    monkeypatch.setattr(synthesis, "analyse", analyse)
    study = load_study(SMALL_STUDY)
    proof = synthesis.prove_design(study, rounds=6).design.proof
    assert asked[:3] == [0.0, pytest.approx(0.466, abs=0.01), pytest.approx(0.233, abs=0.01)]
    assert asked[3] == pytest.approx(0.5 * asked[2])
    assert len(asked) == 4  # stopped: the margin bought no room
    assert [r["margin"] for r in proof["history"]] == [0.0, asked[3]]
    assert proof["status"] == "not proved"
    said = []  # with no round left, an infeasible margin names no next one
    synthesis.prove_design(study, rounds=2, progress=said.append)
    assert said[-1].endswith("infeasible; the last design stands"), said


def test_a_margin_is_refused_outside_theorem1_lp():
    from robustvt.errors import InputError

    study = load_study(STUDIES / "theorem1.toml", **FAST)
    with pytest.raises(InputError, match="margin"):
        design(study, condition="decay", margin=0.2)


def test_prove_design_says_proved_only_where_theorem1_is_proved():
    from robustvt.design.synthesis import prove_design

    study = load_study(SMALL_STUDY, analysis={"samples": 3000, "starts": 2},
                       design={"samples": 3000, "eta": 0.02})  # fmt: skip
    result = prove_design(study, rounds=3, evaluations=5000)
    proof = result.design.proof
    assert proof["status"] == ("proved" if proof["theorem1"] == "proved" else "not proved")
    assert proof["verdict"].status == proof["theorem1"]
    margins = [r["margin"] for r in proof["history"]]
    assert margins == sorted(margins) and proof["rounds"] == len(margins)
    if proof["status"] == "proved":
        assert proof["C_M_upper"] < min(result.design.gains)


SMALL_STUDY = """
name = "small_design"
seed = 5
[gains]
alpha = [0.3, 0.3, 0.3]
[uncertainty]
fy = { rel = 0.1 }
tilt_bias = { abs = 0.03 }
[region]
radius = 10.0
d_x = [30.0, 40.0]
phi = [-0.1, 0.1]
[design]
objective = "min-gain"
form = "lp"
condition = "theorem1"
"""


def _circle_verdict(alpha_min, C_M, C_N, C_M_upper=None, C_N_upper=None):
    """A moving target's verdict, paper_circle's figures by default (15 px ball)."""
    from robustvt.results import Verdict

    return Verdict(alpha_min=alpha_min, C_M=C_M, C_N=C_N, C_M_upper=C_M_upper,
                   C_N_upper=C_N_upper, invariant_radius=15.0, proof_run=True)  # fmt: skip


def test_the_ultimate_bounds_reach_after_a_proof():
    from robustvt.design.synthesis import ultimate_reach

    # (9, 9, 9) of paper_circle: found 19.2 / (9 - 6.91) = 9.2 px, inside the 15 px ball
    assert ultimate_reach(_circle_verdict(9.0, 6.91, 19.2, 7.2, 20.0)) == "proved"  # 11.1 px
    assert ultimate_reach(_circle_verdict(9.0, 6.91, 19.2, 7.2, 74.6)) == "open"  # 41 px
    assert ultimate_reach(_circle_verdict(9.0, 6.91, 19.2, 9.68, 74.6)) == "open"  # no Thm 1
    # (2, 2, 2): found 19.2 / (2 - 1.58) = 45.7 px: no upper bound can bring it inside
    assert ultimate_reach(_circle_verdict(2.0, 1.58, 19.2, 1.9, 19.3)) == "outside"
    assert ultimate_reach(_circle_verdict(2.0, 1.58, 19.2)) == "outside"
    assert ultimate_reach(_circle_verdict(2.0, 2.1, 19.2)) == "open"  # refuted: none
    static = _circle_verdict(0.14, 0.12, 0.0, 0.133, 0.0)
    assert ultimate_reach(static) == "proved" and static.ultimate_bound_proved == 0.0


def _stand_in_circle(monkeypatch, gains, C_M, C_N, C_M_upper, C_N_upper):
    """prove_design with a stand-in design (min-bound at alpha_upper >= 9 designs 9 x 3,
    else 2 x 3) and proof (every verdict the given bounds, scaled per gain): what the
    designs were asked."""
    import dataclasses as dc
    from types import SimpleNamespace

    from robustvt.design import synthesis
    from robustvt.results import Check

    class Asked(list):
        proofs: list  # the gains each proof was asked (alpha_min)

    asked = Asked()
    asked.proofs = []

    @dc.dataclass
    class Made:
        gains: tuple
        check: object
        proof: dict | None = None

    def design(study, extra=None, margin=0.0, **options):
        cfg = study.design
        asked.append((options.get("objective") or cfg.objective, tuple(cfg.alpha_upper)))
        wide = cfg.objective == "min-bound" and min(cfg.alpha_upper) >= 9.0
        g, cm = (9.0, 6.91) if wide else (gains, C_M)
        check = Check(seed=0, C_M=cm, C_M_sampled=cm, C_N=19.2, margin=g / cm,
                      alpha_min_above_C_M=True)  # fmt: skip
        return SimpleNamespace(design=Made((g,) * 3, check))

    def analyse(study, alpha, **options):
        asked.proofs.append(min(alpha))
        v = _circle_verdict(min(alpha), C_M, C_N, C_M_upper, C_N_upper)
        return SimpleNamespace(verdict=v, C_M=C_M, C_M_upper=C_M_upper, excess=-0.1,
                               excess_upper=-0.05, proof={"boxes": 10}), None  # fmt: skip

    monkeypatch.setattr(synthesis, "design", design)
    monkeypatch.setattr(synthesis, "analyse", analyse)
    return asked


def test_prove_design_stops_where_the_bound_found_lies_outside_the_region(monkeypatch):
    """(2, 2, 2): Theorem 1 proved, but the values found put the ultimate bound at 45.7 px,
    outside the 15 px ball: in the last round, 'not proved', and the min-bound design at
    alpha_T_max / T (0.5 / 0.051 = 9.8) named, whose bound found (9.2 px) is inside."""
    from robustvt.design import synthesis
    from robustvt.output.text.design import _proof_lines

    asked = _stand_in_circle(monkeypatch, 2.0, 1.58, 19.2, 1.9, 60.0)
    study = load_study(STUDIES / "paper_circle.toml", **FAST)
    result = synthesis.prove_design(study, rounds=1)
    proof = result.design.proof
    assert proof["theorem1"] == "proved" and proof["status"] == "not proved"
    assert proof["rounds"] == 1 and proof["ultimate"]["reach"] == "outside"
    limit = study.design.alpha_T_max / study.nominal.T
    assert asked[-1] == ("min-bound", (limit,) * 3)  # the remedy: at the sampling limit
    remedy = proof["remedy"]
    assert remedy["gains"] == [9.0] * 3 and remedy["bound"] == pytest.approx(19.2 / 2.09)
    assert remedy["bound"] < remedy["radius"] == pytest.approx(15.0)
    line = next(x for x in _proof_lines(proof) if "at any budget" in x)
    assert "45.71 px" in line and "9.804" in line and "9.187 px (found)" in line, line


def test_prove_design_goes_on_with_the_design_that_brings_the_bound_inside(monkeypatch):
    """(2, 2, 2) puts the ultimate bound found outside the 15 px ball; the min-bound design
    at alpha_T_max / T puts it inside (9.2 px found): the rounds go on with it, and its
    gains (9 x 3: C_N <= 60 over 9 - 1.9 is 8.5 px) are proved; the report says why the
    design changed."""
    from robustvt.design import synthesis
    from robustvt.output.text.design import _proof_lines

    asked = _stand_in_circle(monkeypatch, 2.0, 1.58, 19.2, 1.9, 60.0)
    study = load_study(STUDIES / "paper_circle.toml", **FAST)
    result = synthesis.prove_design(study, rounds=4)
    proof = result.design.proof
    assert list(result.design.gains) == [9.0] * 3
    assert proof["status"] == "proved" and proof["rounds"] == 2
    assert [h["ultimate"] for h in proof["history"]] == ["outside", "proved"]
    limit = study.design.alpha_T_max / study.nominal.T
    wide = ("min-bound", (limit,) * 3)  # the remedy's trial, then its design proved
    assert asked == [("min-gain", (2.0,) * 3), wide, wide]
    assert asked.proofs == [9.0]  # the check's values found were enough at (2, 2, 2)
    assert proof["history"][0]["theorem1"] == "not run"
    assert proof["remedy"]["adopted"] and proof["remedy"]["from_gains"] == [2.0] * 3
    line = next(x for x in _proof_lines(proof) if "redesigned" in x)
    assert "(2, 2, 2)" in line and "45.71 px" in line and "9.804" in line, line
    assert not any("at any budget" in x for x in _proof_lines(proof))


def test_the_remedy_goes_on_only_where_its_bound_found_is_inside():
    """The rounds take up the remedy's design only where its bound found lies strictly
    inside the ball: at the radius, above it, or with none found, they end."""
    from robustvt.design.synthesis import _remedy_reaches

    def remedy(bound):
        return {"alpha_upper": 9.8, "gains": [9.0] * 3, "bound": bound, "radius": 15.0}

    assert _remedy_reaches(remedy(14.9))
    assert not any(_remedy_reaches(remedy(b)) for b in (15.0, 29.0, None))
    assert not _remedy_reaches(None)


def test_moving_gains_are_proved_only_with_their_ultimate_bound(monkeypatch):
    """(9, 9, 9): Theorem 1 proved (C_M <= 7.2 < 9) with C_N <= 74.6, a bound of 41 px:
    'not proved', and a second round (the margin grows); with C_N <= 20 (11.1 px), proved
    at once."""
    from robustvt.design import synthesis

    study = load_study(STUDIES / "paper_circle.toml", **FAST)
    asked = _stand_in_circle(monkeypatch, 9.0, 6.91, 19.2, 7.2, 74.6)
    proof = synthesis.prove_design(study, rounds=3).design.proof
    assert proof["theorem1"] == "proved" and proof["status"] == "not proved"
    # a second round at a larger margin; it bought alpha_min / C_M nothing, so the rounds end
    assert proof["rounds"] == 2 and proof["ultimate"]["reach"] == "open"
    assert proof["history"][1]["margin"] > 0 and proof["remedy"] is None and len(asked) == 2
    _stand_in_circle(monkeypatch, 9.0, 6.91, 19.2, 7.2, 20.0)
    proof = synthesis.prove_design(study, rounds=3).design.proof
    assert proof["status"] == "proved" and proof["rounds"] == 1
    assert proof["ultimate"]["value"] == pytest.approx(20.0 / 1.8)


def test_the_checks_ultimate_bound_is_c_n_over_the_room_left_by_c_m():
    """C_N / (alpha_min - C_M) at the check's values found; none where alpha_min <= C_M."""
    from robustvt.results import Check

    check = Check(seed=1, C_M=0.2, C_M_sampled=0.1, C_N=3.0, margin=1.5,
                  alpha_min_above_C_M=True)  # fmt: skip
    assert check.ultimate_bound(0.3) == pytest.approx(30.0)
    assert Check(1, 0.2, 0.1, 0.0, 1.5, True).ultimate_bound(0.3) == 0.0
    assert Check(1, 0.4, 0.1, 3.0, 0.75, False).ultimate_bound(0.3) is None
