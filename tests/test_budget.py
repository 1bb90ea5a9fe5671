"""One budget for `robustvt run` and `cm`; every world found feeds the design (issue 23)."""

import os
import types
from pathlib import Path

import numpy as np
import pytest

from robustvt import pipeline
from robustvt.analysis.constants import analyse
from robustvt.analysis.search import terms_at
from robustvt.design import synthesis
from robustvt.design.worlds import encode, from_point, from_worst_case
from robustvt.output.text.constants import stage_line
from robustvt.results import GainsVerdict
from robustvt.study.schema import load_study
from robustvt.study.space import Space

STUDIES = Path(__file__).parent.parent / "studies"


class Clock:
    """A clock the test moves by hand."""

    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def test_the_budget_shares_by_weight_and_passes_on_what_a_stage_leaves():
    clock = Clock()
    budget = pipeline.Budget(100.0, ["a", "b", "c"], weights={"a": 2, "b": 1, "c": 1}, clock=clock)
    with budget.stage("a") as st:
        assert st.allotted == pytest.approx(50.0)  # 2 of 4 weights of 100 s
        clock.t = 10.0  # a ends early: 40 s left to the others
    with budget.stage("b") as st:
        assert st.allotted == pytest.approx(45.0)  # 1 of 2 weights of the 90 s left
        clock.t = 70.0  # b overruns by 15 s
        st.note("overran", cut=True)
    with budget.stage("c") as st:
        assert st.allotted == pytest.approx(30.0)  # all that is left
    a, b, c = budget.records
    assert (a.seconds, b.seconds, c.seconds) == (10.0, 60.0, 0.0)
    assert not a.cut and b.cut and "cut short" in stage_line(b) and b.note == "overran"
    assert a.share == pytest.approx(0.5) and c.share == pytest.approx(1.0)


def test_loading_the_kernels_is_not_counted_in_the_budget():
    """A first run's compile (130 s here) leaves the stages after it the whole budget."""
    clock = Clock()
    budget = pipeline.Budget(100.0, ["kernels", "a", "b"], weights={"a": 1, "b": 1}, clock=clock)
    with budget.stage("kernels") as st:
        assert st.share == 0.0
        clock.t = 130.0
    with budget.stage("a") as st:
        assert st.allotted == pytest.approx(50.0) and budget.left() == pytest.approx(100.0)
    kernels = budget.records[0]
    assert kernels.seconds == 130.0 and "not counted in the budget" in stage_line(kernels)


@pytest.fixture(scope="module")
def circle():
    small = {"analysis": {"samples": 1000, "starts": 1}, "design": {"samples": 60, "eta": 0.001}}
    return load_study(STUDIES / "paper_circle.toml", **small)


def test_a_world_is_the_same_point_in_the_cube_it_came_from(circle, rng):
    """Encoding a world gives back a point with the same deficit terms (an independent
    evaluation: the terms of the original cube point)."""
    space = Space(circle)
    u = rng.random((200, space.dim))
    ok, want = terms_at(space, u)
    got_ok, got = terms_at(space, encode(space, from_point(space, u[ok][:20], "search")))
    assert got_ok.all()
    alpha = np.array([0.3, 0.7, 0.25])
    np.testing.assert_allclose(got.ratio(alpha), want.ratio(alpha)[:20], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(got.c_norm(alpha), want.c_norm(alpha)[:20], rtol=1e-9, atol=1e-9)


_SEARCH = synthesis.worst_decay


def _blind(space, starts, alpha, form, condition, seed):
    """The design's worst-case search, blinded: it finds nothing beyond the samples."""
    return _SEARCH(space, starts[:1], alpha, form, condition, seed).take(np.zeros(0, int))


def _deep_proof(study, alpha, seconds):
    """The stand-in for the proof: a deeper search (20 times the study's samples, another
    seed), the only stage that sees beyond the design's samples here."""
    return analyse(study, alpha=list(alpha), samples=20_000, seed=99)[0]


def _ratio_at(study, world, alpha) -> float:
    space = Space(study)
    ok, terms = terms_at(space, encode(space, [world]))
    assert ok.all()
    return float(terms.ratio(np.asarray(alpha))[0])


@pytest.mark.slow
@pytest.mark.parametrize("feed", [True, False])
def test_the_design_avoids_a_world_only_the_proof_finds(circle, monkeypatch, feed):
    """A world where the first designed gains fail Theorem 1's test, found only by the
    proof (the design's own search blinded): fed to the design, the gains it recommends
    pass there; not fed, the same refuted gains come back."""
    monkeypatch.setattr(synthesis, "worst_decay", _blind)
    first = synthesis.design(circle).design
    planted = _deep_proof(circle, first.gains, 0)
    world = from_worst_case(planted.worst_case, "proof")
    # the plant: alpha_min <= the ratio at the world (the design's samples missed it)
    assert _ratio_at(circle, world, first.gains) >= min(first.gains)
    settings = pipeline.RunSettings(None, None, None, 16, 600.0, feed, _deep_proof)
    budget = pipeline.Budget(600.0, ["design"])
    with budget.stage("design") as st:
        made, infeasible, verdict, worlds = pipeline.design_stage(circle, st, [], settings)
    assert infeasible is None and len(worlds) >= 1
    if not feed:
        assert made.gains == first.gains and verdict.refuted  # what feeding must change
        return
    assert made.details.worlds_added >= 1
    assert _ratio_at(circle, world, made.gains) < min(made.gains)
    assert not verdict.refuted, verdict


def test_gains_whose_ultimate_bound_is_not_proved_inside_are_not_proved():
    """Theorem 1's condition proved at 9.8 x3 with C_N <= 30: a bound of 30 / (9.8 - 8.4)
    = 21 px is outside the 15 px ball, so the run says "found", not "proved" (as ``gains
    --prove``); at C_M <= 7.7 it is 14.3 px, inside: "proved"."""
    from dataclasses import replace

    from robustvt.results import Verdict

    v = Verdict(alpha_min=9.8, C_M=7.5, C_N=19.2, C_M_upper=8.4, C_N_upper=30.0,
                invariant_radius=15.0, proof_run=True)  # fmt: skip
    found = types.SimpleNamespace(verdict=v, gains=(9.8,) * 3, C_M=7.5)
    assert v.status == "proved"
    assert pipeline.gains_verdict(found, "the design's proof").evidence == "found"
    found.verdict = replace(v, C_M_upper=7.7)
    assert pipeline.gains_verdict(found, "the design's proof").evidence == "proved"


#: A stand-in design check of a static target: C_N found 0, an ultimate bound of 0.
STATIC_CHECK = types.SimpleNamespace(ultimate_bound=lambda alpha_min: 0.0)


@pytest.mark.parametrize("seen_by", ["check", "proof"])
def test_the_run_goes_on_with_the_design_that_brings_the_bound_inside(monkeypatch, seen_by):
    """paper_circle's first design (0.3 x3) has an ultimate bound found of 958 px, outside
    the region, seen by the design's check (then no proof of it runs) or only by its
    proof; the min-bound design at alpha_T_max / T brings it inside (found 10 px): the
    run's design stage goes on with it, as ``gains --prove``, and says so."""
    from robustvt.results import Verdict

    study = load_study(STUDIES / "paper_circle.toml")
    limit = study.design.alpha_T_max / study.nominal.T
    proofs = []

    def far(study):
        return study.design.objective != "min-bound"

    def design_step(study, *, pareto_front, worlds, margin):
        bound = 958.0 if far(study) and seen_by == "check" else 10.0
        gains = (0.3,) * 3 if far(study) else (limit,) * 3
        check = types.SimpleNamespace(ultimate_bound=lambda alpha_min: bound)
        return None, types.SimpleNamespace(gains=gains, check=check)

    def proof(study, alpha, seconds):
        proofs.append(tuple(alpha))
        near = min(alpha) > 1
        v = Verdict(alpha_min=min(alpha), C_M=0.2, C_N=1.0 if near else 95.8,
                    C_M_upper=0.21 if near else 0.5, C_N_upper=2.0 if near else 400.0,
                    invariant_radius=15.0, proof_run=True)  # fmt: skip
        return types.SimpleNamespace(verdict=v, gains=tuple(alpha), C_M=0.2, proof={"boxes": 1})

    def bound_remedy(study, options):
        if not far(study):
            return None
        return {"alpha_upper": limit, "gains": [limit] * 3, "bound": 10.0, "radius": 15.0,
                "adopted": False}  # fmt: skip

    monkeypatch.setattr(pipeline, "design_step", design_step)
    monkeypatch.setattr(pipeline, "worlds_of", lambda study, found: [])
    monkeypatch.setattr(synthesis, "pareto_of", lambda study, result: None)
    monkeypatch.setattr(synthesis, "bound_remedy", bound_remedy)
    settings = pipeline.RunSettings(None, None, None, 16, 600.0, True, proof)
    budget = pipeline.Budget(600.0, ["design"])
    with budget.stage("design") as st:
        made, _, verdict, _ = pipeline.design_stage(study, st, [], settings)
    assert made.gains == (limit,) * 3 and verdict.evidence == "proved"
    assert proofs == ([] if seen_by == "check" else [(0.3,) * 3]) + [(limit,) * 3]
    note = budget.records[0].note
    assert "round 1: redesigned: at the first design's gains (0.3, 0.3, 0.3)" in note, note
    assert 'design.objective = "min-bound"' in note


def _stand_in_design(monkeypatch, upper, infeasible_above=None):
    """design_stage with a stand-in design (gains 0.14 (1 + margin) x 3) and proof (C_M
    found 0.12, proved at most ``upper``): the margins the design was asked."""
    from types import SimpleNamespace

    from robustvt.results import Verdict

    asked = []

    def design_step(study, *, pareto_front, worlds, margin):
        asked.append(margin)
        if infeasible_above is not None and margin > infeasible_above:
            raise synthesis.Infeasible("alpha_upper: the margin is out of reach")
        return None, SimpleNamespace(gains=(0.14 * (1 + margin),) * 3, check=STATIC_CHECK)

    def proof(study, alpha, seconds):
        v = Verdict(alpha_min=min(alpha), C_M=0.12, C_N=0.0, C_M_upper=upper, C_N_upper=0.0,
                    invariant_radius=15.0, proof_run=True)  # fmt: skip
        return SimpleNamespace(verdict=v, gains=tuple(alpha), C_M=0.12, C_M_upper=upper,
                               proof={"boxes": 1})  # fmt: skip

    monkeypatch.setattr(pipeline, "design_step", design_step)
    monkeypatch.setattr(pipeline, "worlds_of", lambda study, found: [])
    monkeypatch.setattr(synthesis, "pareto_of", lambda study, result: None)
    settings = pipeline.RunSettings(None, None, None, 16, 600.0, True, proof)
    budget = pipeline.Budget(600.0, ["design"])
    with budget.stage("design") as st:
        made, infeasible, verdict, _ = pipeline.design_stage(
            load_study(STUDIES / "theorem1.toml"), st, [], settings
        )
    assert infeasible is None  # a margin out of reach is not the design's infeasibility
    return asked, made, verdict, budget.records[0].note


def test_the_run_designs_again_at_the_margin_an_undecided_proof_needs(monkeypatch):
    """Undecided at 0.14 (C_M <= 0.16): the next design's margin leaves the proof room
    (0.16 / 0.14 and 5% more), and its gains are proved; where that margin is
    infeasible, the undecided gains before stand."""
    asked, made, verdict, note = _stand_in_design(monkeypatch, 0.16)
    assert asked[0] == 0.0 and len(asked) == 2 and asked[1] == pytest.approx(0.2)
    assert verdict.evidence == "proved" and min(made.gains) > 0.16
    assert "design margin 0.2) proved" in note, note
    asked, made, verdict, note = _stand_in_design(monkeypatch, 0.16, infeasible_above=0.1)
    assert len(asked) == 2 and made.gains == (0.14,) * 3 and verdict.evidence == "found"
    assert "design margin 0.2 infeasible" in note, note


def test_the_advice_never_says_passes_of_gains_a_stage_refuted():
    from robustvt.output.text.advice import designed_line

    refuted = GainsVerdict((0.3, 0.3, 0.3), "refuted", "the design's proof", 0.38, 0.79, "check")
    line = designed_line(refuted)
    assert line.startswith("Refuted: do not use") and "pass" not in line
    found = GainsVerdict((0.3, 0.3, 0.3), "found", "the design's proof", 0.25, 1.2, "check")
    assert designed_line(found).startswith("Found:") and "not a proof" in designed_line(found)
    proved = GainsVerdict((0.3, 0.3, 0.3), "proved", "the design's proof", 0.25, 1.2, "check")
    assert designed_line(proved).startswith("Proved:")


@pytest.mark.slow
def test_pioneer_runs_end_to_end_within_its_budget(tmp_path):
    """The user's robot study, reduced, through every stage of ``run`` within the budget;
    the gains it recommends are not refuted by any of its stages."""
    import time

    reduced = {
        "analysis": {"samples": 1000, "starts": 1},
        "design": {"samples": 1000},
        "simulation": {"duration": 4.0},
        "sweep": {"trials": 4, "chunk": 4, "analysis_samples": 500},
    }
    study = load_study(STUDIES / "pioneer.toml", **reduced)
    budget = 90.0
    t0 = time.monotonic()
    report = pipeline.run_study(study, tmp_path / "run", budget=budget, bracket_budget=8)
    took = time.monotonic() - t0
    names = [r.name for r in report.stages]
    assert names == ["kernels", "verdict", "design", "worst case", "sweep", "bracket", "advice"]
    # the run ends near its budget: a stage is cut at its own pace, not killed, so 50%
    # over at most; on a machine loaded beyond its cores wall time says nothing of the
    # run, and only the accounting is checked
    assert sum(r.seconds for r in report.stages) <= took
    counted = took - report.stages[0].seconds  # loading the kernels is not the budget's
    if os.getloadavg()[0] <= (os.cpu_count() or 1):
        assert counted < 1.5 * budget + 30, (took, [stage_line(r) for r in report.stages])
    text = (tmp_path / "run" / "report.md").read_text()
    assert "## The budget" in text
    if report.design is not None:
        v = report.designed_verdict
        assert v is not None and v.evidence in ("proved", "refuted", "found")
        for line in report.advice.next if report.advice is not None else ():
            if "designed gains" in line and v.refuted:
                assert line.startswith("Refuted")


_KERNELS_CHECK = """
import json, sys
from robustvt import pipeline
from robustvt.analysis import deficit, sampled
from robustvt.analysis.enclosures import _evaluate_parallel
from robustvt.model.simulation import _closed_loop
from robustvt.study.schema import load_study

said, study = [], load_study(sys.argv[1])
budget = pipeline.Budget(600.0, ["kernels"], say=said.append)
with budget.stage("kernels") as st:  # as cm --prove: the sampled proof's kernel too
    pipeline.kernels_stage(study, st, said.append, sampled=True)
kernels = [_evaluate_parallel, _closed_loop, *deficit._terms_kernel.builds]
kernels += deficit._sym_lambda_max.builds
per_step = sampled.per_step_covers(study)
kernels += [sampled._evaluate_h_parallel if per_step else sampled._evaluate_parallel]
print(json.dumps({
    "cached": {k.__name__: pipeline._cached(k) for k in kernels},
    "said": said,
    "note": budget.records[0].note,
}))
"""


def _kernels_stage(name: str, cache: Path | None = None) -> dict:
    """The kernels stage of study ``name`` in a fresh process; ``cache`` its own folder."""
    import json
    import subprocess
    import sys

    env = dict(os.environ) | ({} if cache is None else {"NUMBA_CACHE_DIR": str(cache)})
    done = subprocess.run(
        [sys.executable, "-c", _KERNELS_CHECK, name], env=env, capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout.splitlines()[-1])


def test_the_kernels_stage_loads_what_is_cached_and_says_so():
    """On kernels already compiled the first stage loads them, says it works, and notes
    no compile (the suite's own cache: compiled by the tests before, or here first)."""
    first = _kernels_stage("theorem1")
    again = _kernels_stage("theorem1")
    assert all(first["cached"].values()) and all(again["cached"].values())
    assert again["note"] == ""
    assert again["said"] and again["said"][0].startswith("kernels (")


@pytest.mark.slow
def test_a_first_run_compiles_every_kernel_of_the_run_in_its_first_stage(tmp_path):
    """In a fresh cache the first stage compiles each kernel the later stages call (the
    proof's in a second process; the sampled proof's, as ``cm --prove`` asks), so that none
    compiles inside another stage's share, and says every few seconds that it still works."""
    done = _kernels_stage("pioneer", tmp_path / "cache")
    assert all(done["cached"].values()), done["cached"]
    assert done["note"].startswith("compiled")
    assert any("loading or compiling" in line for line in done["said"])


def test_the_second_process_imports_this_robustvt_not_the_working_folders(tmp_path, monkeypatch):
    """A user runs from the clone they installed from: the kernels stage's second process
    must import the robustvt this process did (its kernels are cached under that one's
    folder), not the source tree in the working folder."""
    import json

    from robustvt.files import write_json

    (tmp_path / "robustvt").mkdir()
    (tmp_path / "robustvt" / "__init__.py").write_text("raise SystemExit(3)\n")
    monkeypatch.chdir(tmp_path)
    child = pipeline._beside(write_json, tmp_path / "done.json", {"ok": 1})
    assert child.wait(timeout=120) == 0
    assert json.loads((tmp_path / "done.json").read_text()) == {"ok": 1}


@pytest.mark.parametrize("seconds, timed", [(7.0, False), (59.5, True)])
def test_a_proof_stopped_by_its_boxes_does_not_say_its_share_cut_it(seconds, timed):
    """A proof that ends at its box budget, well inside its time limit, says so and leaves
    the stage uncut; one that ran to its time limit says that, and the stage was cut."""
    from types import SimpleNamespace

    proof = {"reached": False, "boxes": 80000, "seconds": seconds, "time_limit": 60.0}
    found = SimpleNamespace(
        verdict=SimpleNamespace(status="undecided"), gains=(0.1, 0.1, 0.1), proof=proof
    )
    budget = pipeline.Budget(100.0, ["verdict"])
    with budget.stage("verdict") as st:
        pipeline._note_proof(st, found, True)
    record = budget.records[0]
    assert record.cut == timed
    assert (
        "time limit" if timed else "box budget"
    ) in record.note and "80,000 boxes" in record.note
