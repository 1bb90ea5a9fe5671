"""The registry of uncertain quantities: one entry is enough to carry a new one everywhere."""

import json
from pathlib import Path

import numpy as np
import pytest

from robustvt.model import quantities, simulation
from robustvt.model.quantities import REGISTRY, Quantity, TrueParameters, register
from robustvt.output.text.run import uncertainty_text
from robustvt.study.schema import load_study
from robustvt.study.space import Space
from robustvt.validation import montecarlo

STUDIES = Path(__file__).parent.parent / "studies"


def with_glare():
    """The shipped theorem1 sweep, small, with the dummy quantity ``glare`` uncertain."""
    text = (STUDIES / "theorem1_sweep.toml").read_text()
    text = text.replace("[uncertainty]\n", "[uncertainty]\nglare = { abs = 2.0 }\n", 1)
    return text


@pytest.fixture
def glare():
    # a controller-side error that no formula reads: it must be carried, and act nowhere
    with register(Quantity("glare", "px", "controller", ("abs",), doc="a dummy")) as q:
        yield q
    assert "glare" not in REGISTRY


def test_a_study_refuses_a_quantity_the_registry_lacks():
    with pytest.raises(ValueError, match=r"glare: unknown uncertain quantity"):
        load_study(with_glare())


def test_a_registered_quantity_is_sampled_simulated_as_no_op_reported_and_written(glare):
    study = load_study(with_glare())
    space = Space(study)
    assert "glare.abs" in space.names  # one more coordinate of the cube
    samples = space.draw(400, seed=3)
    assert np.all(np.abs(samples.glare) <= 2.0) and np.ptp(samples.glare) > 3.0
    # the truth table carries it (after the columns the loop reads), and the loop ignores it
    truth = samples.truth()
    assert truth.table(len(samples), space.nominal).shape[1] == 16
    assert quantities.column("glare") == 15
    first = samples.take(slice(0, 8)).truth()
    assert first.glare.shape == (8,)
    without = TrueParameters(**{k: v for k, v in first.items() if k != "glare"})
    a, b = (
        simulation.simulate(truth=t, n_steps=60, Xbar=[0.0, 0.0, 35.0], record=False)
        for t in (first, without)
    )
    assert a.outcomes.final_error.shape == (8, 3)
    np.testing.assert_array_equal(a.outcomes.final_error, b.outcomes.final_error)
    # the report names it with its unit
    assert "glare ±2 px" in uncertainty_text(study)
    # the worst case reports its value, and the sweep writes it to its Parquet rows
    cell = montecarlo.cells(study)[0]
    table = montecarlo.run_chunk(study.text, cell, 0, 6, study.seed).to_pandas()
    assert "glare" in table and np.all(np.abs(table["glare"]) <= 2.0)
    assert table["glare"].nunique() == 6


def test_registering_twice_or_a_bad_entry_is_refused(glare):
    with pytest.raises(ValueError, match="registered already"):
        register(Quantity("glare", "px", "controller"))
    with pytest.raises(ValueError, match="enters"):
        Quantity("haze", "px", "nowhere")
    with pytest.raises(ValueError, match="shape"):
        Quantity("haze", "px", "plant", shape=(3,))


def test_the_truth_table_layout_is_the_registry_order():
    # independent of the registry: the columns the compiled loop reads, by hand
    names = ["fx", "fy", "W", "dy", "D", "tilt_bias", "heading_bias"]
    names += ["velocity_rel"] * 3 + ["velocity_abs"] * 3 + ["width_rel", "width_abs"]
    truth = TrueParameters(
        fx=1.0, fy=2.0, W=3.0, dy=4.0, D=5.0, tilt_bias=6.0, heading_bias=7.0,
        velocity_rel=[8.0, 9.0, 10.0], velocity_abs=[11.0, 12.0, 13.0],
        width_rel=14.0, width_abs=15.0,
    )  # fmt: skip
    row = truth.table(1, load_study("paper_static").nominal.to_nominal())[0]
    assert row.tolist() == [float(k) for k in range(1, 16)]
    for name in set(names):
        assert row[quantities.column(name)] == 1 + names.index(name)
    assert json.dumps(sorted(quantities.truth_columns())) == json.dumps(sorted(set(names)))
