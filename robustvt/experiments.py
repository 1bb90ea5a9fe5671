"""The paper's two experiments (docs/model.md §10), run against the truth plant.

- Exp 1 (Figs. 6-7): static target at (15, 10, 130) cm, small gains, 60 s,
  quantized commands with and without law (17), and the unquantized theory.
- Exp 2 (Figs. 8-9): target robot on a circle (10.5 cm/s, 0.1 rad/s, heading
  pi) from (0, 10, 150) cm, 70 s, small and large gains, law (17), the
  cylinder width, and a controller that believes the target 10% slower than
  it is. Each run also carries the same run without quantization, the
  reading of Theorem 1 with C_N > 0 (docs/model.md §5).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from .parameters import TABLE_I, Nominal, Quantizer
from .plant import Circle
from .simulation import SimulationResult, TrueParameters, simulate

__all__ = ["EXPERIMENTS", "Experiment", "exp1", "exp2", "run_summary"]


@dataclass(frozen=True)
class Experiment:
    """Settings of one of the paper's experiments; every field can be overridden."""

    duration: float
    target_start: tuple[float, float, float]
    motion: object = None
    width: str = "ideal"
    velocity_rel: float = 0.0
    nominal: Nominal = field(default=TABLE_I)
    quantizer: Quantizer = field(default_factory=Quantizer)

    @property
    def n_steps(self) -> int:
        return round(self.duration / self.nominal.T)

    def run(self, alpha, *, quantizer: Quantizer | None) -> SimulationResult:
        return simulate(
            TrueParameters(velocity_rel=self.velocity_rel),
            alpha=alpha,
            n_steps=self.n_steps,
            target_start=self.target_start,
            motion=self.motion,
            nominal=self.nominal,
            quantizer=quantizer,
            width=self.width,
        )


EXPERIMENTS = {
    "exp1": Experiment(duration=60.0, target_start=(15.0, 10.0, 130.0)),
    "exp2": Experiment(
        duration=70.0,
        target_start=(0.0, 10.0, 150.0),
        motion=Circle(speed=10.5, turn_rate=0.1, heading=np.pi),
        width="cylinder",
        velocity_rel=-0.1,
    ),
}


def exp1(setting: Experiment = EXPERIMENTS["exp1"]) -> dict[str, SimulationResult]:
    """Exp 1: runs 'without_law', 'with_law' and 'theory' (unquantized)."""
    q = setting.quantizer
    return {
        "without_law": setting.run("paper_small", quantizer=replace(q, law=False)),
        "with_law": setting.run("paper_small", quantizer=replace(q, law=True)),
        "theory": setting.run("paper_small", quantizer=None),
    }


def exp2(setting: Experiment = EXPERIMENTS["exp2"]) -> dict[str, SimulationResult]:
    """Exp 2: runs 'small_gains', 'large_gains' and their unquantized twins."""
    q = replace(setting.quantizer, law=True)
    out = {}
    for name, alpha in (("small_gains", "paper_small"), ("large_gains", "paper_large")):
        out[name] = setting.run(alpha, quantizer=q)
        out[f"{name}_unquantized"] = setting.run(alpha, quantizer=None)
    return out


def run_summary(result: SimulationResult) -> dict:
    """The outcomes of a one-trial run as plain JSON values (px, s, cm/s, rad/s)."""
    o = result.outcomes

    def clean(a):
        return [None if not np.isfinite(x) else float(x) for x in np.ravel(a)]

    return {
        "final_error": clean(o.final_error[0]),
        "band": clean(o.band[0]),
        "converged": bool(o.converged[0]),
        "t_converge": clean(o.t_converge)[0],
        "lost": bool(o.lost[0]),
        "t_lost": clean(o.t_lost)[0],
        "singular_stops": int(o.singular_stops[0]),
        "peak_command": clean(o.peak_command[0]),
    }
