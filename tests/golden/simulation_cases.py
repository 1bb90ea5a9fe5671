"""Cases of the simulator whose every recorded number is frozen in simulation.json.

``python tests/golden/simulation_cases.py`` rewrites the golden file: run it
only from a commit whose simulator is the reference (it was written before
latency, dropout and deadband entered the loop, so that latency 0 and
dropout 0 are held to the loop as it was).
"""

import hashlib
import json
from pathlib import Path

import numpy as np

from robustvt.model.parameters import Quantizer
from robustvt.model.plant import Circle
from robustvt.model.simulation import TrueParameters, simulate

HERE = Path(__file__).parent
SERIES = ("error", "measured", "pose", "target", "command", "applied")


def _batch(n=16):
    rng = np.random.default_rng(np.random.SeedSequence(12))
    truth = TrueParameters(
        fx=rng.uniform(270, 320, n),
        fy=rng.uniform(290, 340, n),
        W=rng.uniform(11, 13, n),
        dy=rng.uniform(3, 7, n),
        D=rng.uniform(28, 32, n),
        tilt_bias=rng.uniform(-0.03, 0.03, n),
        heading_bias=rng.uniform(-0.03, 0.03, n),
        velocity_rel=rng.uniform(-0.2, 0.2, (n, 3)),
        velocity_abs=rng.uniform(-1, 1, (n, 3)),
        width_rel=rng.uniform(-0.05, 0.05, n),
        width_abs=rng.uniform(-0.5, 0.5, n),
    )
    return truth, dict(
        alpha=rng.uniform(0.05, 0.8, (n, 3)),
        target_start=np.column_stack(
            [rng.uniform(-20, 20, n), rng.uniform(0, 20, n), rng.uniform(120, 160, n)]
        ),
        motion=Circle(
            speed=rng.uniform(0, 12, n),
            turn_rate=rng.uniform(-0.2, 0.2, n),
            heading=rng.uniform(2, 4, n),
        ),
        pose0=np.column_stack([rng.normal(0, 5, (n, 2)), rng.normal(0, 0.1, (n, 2))]),
    )


def cases():
    """name -> keyword arguments of :func:`robustvt.simulation.simulate`."""
    truth, kwargs = _batch()
    seeds = [np.random.SeedSequence(7, spawn_key=(i,)) for i in range(16)]
    return {
        "default": dict(n_steps=600),
        "paper_large_law": dict(n_steps=600, alpha="paper_large", quantizer=Quantizer()),
        "ideal_commands_batch": dict(truth=truth, n_steps=400, **kwargs),
        "quantized_batch": dict(
            truth=truth,
            n_steps=400,
            quantizer=Quantizer(mode="round", wheel_max=20.0, tilt_range=(-0.4, 0.4)),
            width="cylinder",
            rounding=True,
            **kwargs,
        ),
        "noisy_batch": dict(
            truth=truth, n_steps=400, quantizer=Quantizer(), noise=0.7, seeds=seeds, **kwargs
        ),
    }


def fingerprint(result) -> dict:
    """SHA-256 of every recorded series and outcome (exact bytes), and a few values."""
    out = {}
    for name in SERIES:
        data = np.ascontiguousarray(getattr(result, name)).tobytes()
        out[name] = hashlib.sha256(data).hexdigest()
    for name, value in result.outcomes.as_columns().items():
        value = np.ascontiguousarray(value, dtype=float)
        out[f"outcome_{name}"] = hashlib.sha256(value.tobytes()).hexdigest()
    out["final_error"] = result.outcomes.final_error.tolist()
    return out


def compute() -> dict:
    return {name: fingerprint(simulate(**kw)) for name, kw in cases().items()}


if __name__ == "__main__":
    (HERE / "simulation.json").write_text(json.dumps(compute(), indent=1) + "\n")
