"""Monte-Carlo validation sweeps against the truth plant, with law (17).

A sweep is a grid of cells (the product of the study's ``sweep.axes``), each
with ``sweep.trials`` trials. Trial i of a cell draws its true parameters
from the cell's uncertainty and its initial state from the region, from the
seed's child (k, i) alone, k a hash of the cell's values on the axes that
change the draws: results do not depend on chunking or on the number of
workers, and cells that differ only in gains, law or quantizer see the same
trials (common random numbers: their comparison is paired). Work is split
into chunks of trials; each chunk is one task (in process or on Dask) and one
Parquet file, written whole. A folder
holds one sweep: ``manifest.json`` fixes what it is, ``--resume`` finishes
it, and ``trials.parquet`` joins the chunks at the end.

Every cell also gets the analysis's prediction (C_M, C_N, the verdict of
Theorem 1 and the ultimate bound) to hold the observations against.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import itertools
import json
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from pydantic import ValidationError
from scipy.special import betaincinv

from robustvt import SOURCES, __version__, checks
from robustvt.analysis.constants import analyse
from robustvt.errors import InputError, StudyError
from robustvt.files import atomic_path, check_finite, folder_lock, provenance, write_json
from robustvt.model import parameters
from robustvt.model.plant import Circle, Static, unproject
from robustvt.model.quantities import truth_columns
from robustvt.model.simulation import simulate
from robustvt.results import CellSummary, Prediction, SlowConvergence, SweepSummary
from robustvt.seeds import Key, TrialKey, child_seed
from robustvt.study.schema import Study, load_study, validation_message
from robustvt.study.space import Space

__all__ = [
    "ALLOWANCE_SOURCES",
    "FAILURE_KINDS",
    "TRIAL_FAILURES",
    "Allowance",
    "Cell",
    "allowance",
    "allowed_band",
    "cell_label",
    "cells",
    "clopper_pearson",
    "failure_kind",
    "failure_kinds",
    "place",
    "run_chunk",
    "run_sweep",
    "simulate_worlds",
    "trial_success",
]

if TYPE_CHECKING:  # the annotations' names alone: pandas and pyarrow load where used
    import pandas as pd
    import pyarrow as pa

_LAZY = {"pd": "pandas", "pa": "pyarrow", "pq": "pyarrow.parquet"}


def __getattr__(name):
    """``montecarlo.pd``, ``.pa``, ``.pq`` as before, imported on first use (start-up)."""
    if name in _LAZY:
        import importlib

        return importlib.import_module(_LAZY[name])
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


@dataclass(frozen=True)
class Cell:
    """One cell of a sweep: its index and its value on every axis."""

    index: int
    values: dict


def cells(study: Study) -> list[Cell]:
    """The cells of the study's sweep, each checked to make a valid study."""
    axes = study.sweep.axes
    grid = [
        Cell(i, dict(zip(axes, combo, strict=True)))
        for i, combo in enumerate(itertools.product(*axes.values()))
    ]
    for cell in grid:
        cell_study(study, cell.values)  # raises on a bad combination
    return grid or [Cell(0, {})]


def cell_study(study: Study, values: dict) -> tuple[Study, bool]:
    """The study of one cell, and whether its commands are quantized."""
    data = study.model_dump()
    alpha = parameters.gains(values.get("gains", study.gains.alpha))
    data["gains"]["alpha"] = list(alpha * values.get("gain_scale", 1.0))
    data["uncertainty"]["scale"] = study.uncertainty.scale * values.get("uncertainty_scale", 1.0)
    for name in ("law", "mode", "wheel_step", "tilt_step"):
        if name in values:
            data["quantizer"][name] = values[name]
    if values.get("motion") == "static":
        data["target"].update(motion="static", speed=0.0)
    elif values.get("motion") == "circle":
        data["target"]["motion"] = "circle"
    for name in ("latency", "dropout", "deadband"):  # the robot as it is
        if name in values:
            data["robot"][name] = values[name]
    try:
        return Study.model_validate(data), bool(values.get("quantized", True))
    except ValidationError as exc:
        raise StudyError(validation_message(exc, f"sweep.axes: cell {values}")) from None


#: Axes that change what a trial draws; cells that differ on other axes only
#: (gains, law, quantizer) share their trials' worlds: common random numbers.
DRAW_AXES = ("uncertainty_scale", "motion")


def draw_key(values: dict) -> int:
    """The spawn key of a cell's draws: a stable hash of its values on DRAW_AXES."""
    drawn = {k: values[k] for k in DRAW_AXES if k in values}
    digest = hashlib.sha256(json.dumps(drawn, sort_keys=True).encode()).digest()
    return int.from_bytes(digest[:4], "little")


def world_seeds(study: Study, n: int):
    """Noise and lost-frame seeds for n worlds simulated alone (a replay, the worst case).

    Each is trial 0's of a sweep without axes, so that a world written as a
    study replays through ``robustvt sweep FILE --trials 1`` exactly. None
    where the study has neither noise nor dropout.
    """
    if study.simulation.noise <= 0 and study.robot.dropout <= 0:
        return None
    return [child_seed(study.seed, draw_key({}), 0, TrialKey.NOISE)] * n


def _draw_trials(study: Study, key: int, first: int, count: int, seed, batch: int = 8):
    """True parameters, initial states and target motions of trials first..first+count.

    Trial i draws from its own generator, child (key, i) of the seed: its
    target speed and turn rate, then cube points, ``batch`` at a time, until
    one is valid; the cube points of all trials are decoded together.
    """
    space = Space(study)
    target = study.target
    rngs = [np.random.default_rng(child_seed(seed, key, first + j)) for j in range(count)]
    speed = np.array([rng.uniform(*target.speed_range) for rng in rngs])
    turn = np.array([rng.uniform(*target.turn_rate_range) for rng in rngs])
    u = np.full((count, space.dim), np.nan)
    todo = np.arange(count)
    # prepare() found valid states (Space.draw refuses a region with almost none), so
    # a trial without one in MAX_DRAWS batches means something else is wrong: stop
    for _ in range(MAX_DRAWS):
        if not todo.size:
            break
        points = np.stack([rngs[j].random((batch, space.dim)) for j in todo])
        ok = space.valid(space.decode(points.reshape(-1, space.dim))).reshape(len(todo), batch)
        found = ok.any(axis=1)
        u[todo[found]] = points[found, np.argmax(ok[found], axis=1)]
        todo = todo[~found]
    else:
        if todo.size:
            raise InputError(
                f"region: no valid state in {MAX_DRAWS * batch} draws for trial {first + todo[0]}"
            )
    return space.decode(u), speed, turn


def simulate_worlds(
    study: Study,
    samples,
    speed,
    turn,
    *,
    quantized=True,
    seeds=None,
    record=False,
    decimate=1,
    latency=None,
):
    """Simulate the trial worlds of ``samples`` under the study's loop, as a sweep does.

    Parameters
    ----------
    study : Study
        Gains, quantizer (and law (17)), target motion and simulation settings.
    samples : robustvt.study.space.Samples
        True parameters and initial states (X, phi, theta), n of them.
    speed, turn : array_like, shape (n,)
        Target speed (cm/s) and turn rate (rad/s) of moving targets.
    quantized : bool
        Quantize the commands (with law (17) as the study sets it).
    seeds : sequence of SeedSequence, optional
        Measurement noise and dropout seeds, one per trial (needed when noise
        or ``robot.dropout`` > 0).
    record : bool or 'error'
        As :func:`robustvt.model.simulation.simulate`.
    decimate : int
        Record every ``decimate``-th step.
    latency : int or array_like of int, shape (n,), optional
        Latency per trial, sampling periods; default the study's
        ``robot.latency`` (the largest of a range: the one the analysis covers).

    Returns
    -------
    robustvt.model.simulation.SimulationResult
    """
    sim = study.simulation
    pose0, start = place(samples)
    moving = study.target.motion == "circle"
    motion = Circle(speed, turn, samples.theta + study.target.heading) if moving else Static()
    nominal = study.nominal.to_nominal()
    robot = study.robot
    return simulate(
        samples.truth(),
        alpha=study.gains.values(),
        n_steps=round(sim.duration / nominal.T),
        target_start=start,
        motion=motion,
        pose0=pose0,
        nominal=nominal,
        quantizer=study.quantizer.to_quantizer() if quantized else None,
        width=sim.width,
        rounding=sim.rounding,
        noise=sim.noise,
        seeds=seeds,
        sigma_min=sim.sigma_min,
        tol=sim.tol,
        band_fraction=sim.band_fraction,
        decimate=decimate,
        record=record,
        n_trials=len(samples),
        latency=robot.latency_max if latency is None else latency,
        dropout=robot.dropout,
        hold=robot.hold,
        deadband=robot.deadband,
    )


def band_norm(band):
    """|band|: the Euclidean norm of the per-channel steady-state bands (..., 3), px."""
    band = np.asarray(band, dtype=float)
    return np.sqrt(np.sum(band * band, axis=-1))


def trial_success(lost, converged, band, allowed):
    """The sweep's success test: not lost, and converged or |band| <= ``allowed`` (px).

    ``band`` is the per-channel band (..., 3) or its norm (...), px.
    """
    band = np.asarray(band, dtype=float)
    norm = band_norm(band) if band.ndim and band.shape[-1:] == (3,) else band
    return ~np.asarray(lost, bool) & (np.asarray(converged, bool) | (norm <= allowed))


#: Kinds of failure :func:`failure_kind` tells from one trial's outcome alone (falsify),
#: in the order they are tested; :data:`FAILURE_KINDS` are the sweep's, which also read
#: the error envelope to tell a slow decay from a stall.
TRIAL_FAILURES = ("lost", "singular_stop", "no_convergence", "band_above_bound")


def failure_kind(lost, converged, band, singular_stops, allowed, bound):
    """Per trial: None for a success, else its kind of failure.

    'lost' (the target left the image or went behind the camera),
    'singular_stop' (a failure on which the singularity guard stopped the
    robot), 'no_convergence' (no ultimate bound predicted, so convergence was
    due, and the band exceeds the quantization band), 'band_above_bound' (the
    band exceeds the predicted ultimate bound ``bound`` plus the quantization band).
    """
    ok = trial_success(lost, converged, band, allowed)
    lost = np.atleast_1d(np.asarray(lost, bool))
    singular = np.atleast_1d(np.asarray(singular_stops)) > 0
    rest = "band_above_bound" if bound else "no_convergence"
    kinds = np.where(lost, "lost", np.where(singular, "singular_stop", rest)).astype(object)
    kinds[np.atleast_1d(ok)] = None
    return kinds


#: Where a trial's allowed band comes from, in the order :func:`allowance` tries them (in
#: words: :data:`robustvt.output.text.sweep.ALLOWANCE_SOURCES`).
ALLOWANCE_SOURCES = ("stated", "pinned", "proved", "found", "quantization")


@dataclass(frozen=True)
class Allowance:
    """The band a trial may keep, px, what it rests on, and whether it says anything.

    Attributes
    ----------
    band : float
        |band| <= this is a success (px).
    source : str
        One of :data:`ALLOWANCE_SOURCES`.
    bound : float or None
        The ultimate bound the band includes (px); None for a stated tolerance.
    region_radius : float
        The largest ball |Xe| <= r inside the region (px).
    """

    band: float
    source: str
    bound: float | None
    region_radius: float

    @property
    def vacuous(self) -> bool:
        """The band is not below the region's radius: any trial that is not lost meets it.

        A region of one state (a counterexample's replay, radius 0) has no ball to compare
        with: never vacuous (its band is the one of the study it came from)."""
        return bool(self.region_radius > 0 and self.band >= self.region_radius)

    @property
    def limit(self) -> float | None:
        """What a band failure is above (:func:`failure_kind`'s ``bound``): the stated
        tolerance, else the ultimate bound (None or 0: convergence was due)."""
        return self.band if self.source == "stated" else self.bound

    def to_dict(self) -> dict:
        return {
            "band": self.band,
            "source": self.source,
            "bound": self.bound,
            "region_radius": self.region_radius,
            "vacuous": self.vacuous,
        }


def region_radius(study: Study) -> float:
    """The largest ball |Xe| <= r inside the study's region, px."""
    from robustvt.analysis.constants import inner_radius

    return float(inner_radius(Space(study)))


def allowance(study: Study, prediction: Prediction | None = None) -> Allowance:
    """The sweep's (and falsify's) test of one cell: the band a trial may keep.

    In this order: the study's ``sweep.tolerance`` (the user's band, px, the
    same at every cell and scale); a pinned ``sweep.ultimate_bound`` plus the
    quantization band (a counterexample's); the proved ultimate bound plus the
    quantization band where the cell's prediction proves one; the ultimate
    bound from the values found plus the quantization band; the quantization
    band alone. An allowance not below the region's radius is vacuous.
    ``prediction`` may be None where the study states or pins its band.
    """
    sweep, q = study.sweep, study.sweep.quantization_band
    radius = region_radius(study)
    if sweep.tolerance is not None:
        return Allowance(float(sweep.tolerance), "stated", None, radius)
    if sweep.ultimate_bound is not None:
        return Allowance(sweep.ultimate_bound + q, "pinned", sweep.ultimate_bound, radius)
    if prediction is None:
        raise ValueError("allowance: a prediction is needed without sweep.tolerance")
    if prediction.proved and prediction.ultimate_bound_proved is not None:
        bound = prediction.ultimate_bound_proved
        return Allowance(bound + q, "proved", bound, radius)
    found = prediction.ultimate_bound
    if found:
        return Allowance(found + q, "found", found, radius)
    return Allowance(q, "quantization", found, radius)


def allowed_band(study: Study, prediction_bound) -> float:
    """The band a trial may keep (px): the predicted ultimate bound plus the quantization band.

    ``sweep.ultimate_bound``, when the study sets it, replaces the prediction.
    """
    fixed = study.sweep.ultimate_bound
    bound = fixed if fixed is not None else prediction_bound
    return (bound or 0.0) + study.sweep.quantization_band


#: Batches of cube points a trial may draw before it gives up on a valid state.
MAX_DRAWS = 10_000


def place(samples):
    """The 3-D worlds of samples: robot at the origin with their heading and tilt, and
    the target where the true camera sees it at their state X.

    Returns ``(pose0, target_start)``, shapes (n, 4) and (n, 3).
    """
    pose0 = np.column_stack([np.zeros((len(samples), 2)), samples.theta, samples.phi])
    start = unproject(
        samples.X,
        pose0[:, :3],
        samples.phi,
        fx=samples.fx,
        fy=samples.fy,
        W=samples.W,
        dy=samples.dy,
    )
    return pose0, start


@functools.lru_cache(maxsize=4)
def _parsed(study_text: str) -> Study:
    return load_study(study_text)


def run_chunk(study_text: str, cell: Cell, first: int, count: int, seed: int) -> pa.Table:
    """Simulate trials first..first+count of a cell; one row per trial."""
    import pyarrow as pa  # pandas and pyarrow where used: start-up (cm and gains use neither)

    study = _parsed(study_text)
    cstudy, quantized = cell_study(study, cell.values)
    key = draw_key(cell.values)
    samples, speed, turn = _draw_trials(cstudy, key, first, count, seed)
    noisy = cstudy.simulation.noise > 0 or cstudy.robot.dropout > 0
    seeds = (
        [child_seed(seed, key, first + j, TrialKey.NOISE) for j in range(count)] if noisy else None
    )
    latency = _draw_latency(cstudy, seed, key, first, count)
    every = study.sweep.record_every
    result = simulate_worlds(
        cstudy,
        samples,
        speed,
        turn,
        quantized=quantized,
        seeds=seeds,
        record="error",
        decimate=every,
        latency=latency,
    )
    rows: dict[str, object] = {
        "cell": np.full(count, cell.index),
        "trial": first + np.arange(count),
    }
    for name, value in cell.values.items():
        rows[f"axis_{name}"] = [json.dumps(value) if isinstance(value, list) else value] * count
    for name, q in truth_columns().items():  # the world each trial ran in
        value = np.broadcast_to(samples.values[name], (count, *q.shape)).reshape(count, -1)
        labels = [""] if not q.shape else ["_" + k for k in "xyz"] if q.shape == (3,) else None
        labels = labels or [f"_{j}" for j in range(q.components)]
        rows |= {f"{name}{label}": value[:, j] for j, label in enumerate(labels)}
    rows |= {
        "x_i0": samples.X[:, 0],
        "y_i0": samples.X[:, 1],
        "d_x0": samples.X[:, 2],
        "phi0": samples.phi,
        "theta0": samples.theta,
        "speed": speed,
        "turn_rate": turn,
        # the robot each trial ran on
        "latency": latency,
        "dropout": np.full(count, cstudy.robot.dropout),
        "deadband_wheel": np.full(count, cstudy.robot.deadband[0]),
        "deadband_tilt": np.full(count, cstudy.robot.deadband[1]),
    }
    rows |= result.outcomes.as_columns()
    envelope = np.sqrt(np.einsum("nkj,nkj->nk", result.error, result.error))  # |Xe|(t)
    table = pa.table({k: np.asarray(v) for k, v in rows.items()})
    return table.append_column(
        "envelope", pa.FixedSizeListArray.from_arrays(pa.array(envelope.ravel()), envelope.shape[1])
    )


def _draw_latency(study: Study, seed, key: int, first: int, count: int) -> np.ndarray:
    """Latency of trials first..first+count, sampling periods: the study's, or per trial a
    uniform draw from its range by the trial's child (key, i, 2) of the seed alone (a
    stream of its own, so the worlds drawn stay those of a study without latency)."""
    lo, hi = study.robot.latency_range
    if lo == hi:
        return np.full(count, lo, dtype=np.int64)
    return np.array(
        [
            np.random.default_rng(child_seed(seed, key, first + j, TrialKey.LATENCY)).integers(
                lo, hi + 1
            )
            for j in range(count)
        ],
        dtype=np.int64,
    )


def clopper_pearson(k: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Exact (Clopper-Pearson) interval of a binomial proportion k / n."""
    a = 1 - confidence
    # the beta distribution's quantiles (scipy.stats.beta.ppf is this function; scipy.stats
    # itself costs a second of start-up)
    lo = 0.0 if k == 0 else float(betaincinv(k, n - k + 1, a / 2))
    hi = 1.0 if k == n else float(betaincinv(k + 1, n - k, 1 - a / 2))
    return lo, hi


# --- the folder of a sweep ------------------------------------------------------


def code() -> dict:
    """The code that runs: robustvt's version and the hash of its sources (the kernels'
    cache key, :data:`robustvt.SOURCES`)."""
    return {"version": __version__, "sources": SOURCES}


def code_text(code: dict | None) -> str:
    """A code in words: 'robustvt 0.1.0 (sources 6df722c99ecb65e7)'."""
    if not isinstance(code, dict) or "sources" not in code:
        return "robustvt of unknown code (no sources hash recorded)"
    return f"robustvt {code.get('version')} (sources {code['sources']})"


def _manifest(study: Study, trials: int, chunk: int) -> dict:
    return {
        "study_sha256": hashlib.sha256(study.text.encode()).hexdigest(),
        "seed": study.seed,
        "trials": trials,
        "chunk": chunk,
        "code": code(),
    }


def _chunk_code(path: Path) -> dict | None:
    """The code a chunk file says made it (its Parquet metadata), None where it says none."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        meta = pq.read_schema(path).metadata or {}
        return json.loads(meta.get(b"robustvt", b"{}")).get("code")
    except (OSError, ValueError, pa.ArrowException):
        return None


def stale_chunks(out: Path, plan) -> list[Path]:
    """The chunk files of ``plan`` in ``out`` that another code made (or that say none)."""
    now = code()
    paths = (_chunk_path(out, cell, first) for cell, first, _ in plan)
    return [p for p in paths if p.exists() and _chunk_code(p) != now]


def _plan(grid, trials, chunk):
    return [
        (cell, first, min(chunk, trials - first))
        for cell in grid
        for first in range(0, trials, chunk)
    ]


def _chunk_path(out: Path, cell: Cell, first: int) -> Path:
    return out / "chunks" / f"c{cell.index:04d}_t{first:07d}.parquet"


def _write_parquet(table: pa.Table, path: Path, meta: dict):
    import pyarrow.parquet as pq

    table = table.replace_schema_metadata({b"robustvt": json.dumps(meta).encode()})
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp, use_dictionary=False)  # dictionaries cost more than they save


def prepare(
    study: Study, out: Path, *, trials=None, chunk=None, resume=False, allow_code_change=False
):
    """Check the sweep and its folder before any work; returns (grid, plan, manifest).

    Raises InputError, leaving the folder untouched, when the spec is bad, the
    folder holds another sweep, it holds this one and ``resume`` is off, or
    its chunks were made by other code (another version or sources of
    robustvt) and ``allow_code_change`` is off.
    """
    checks.instance(study, "study", Study, "Study (robustvt.study.schema.load_study)")
    trials = study.sweep.trials if trials is None else checks.count(trials, "trials")
    chunk = study.sweep.chunk if chunk is None else checks.count(chunk, "chunk")
    grid = cells(study)
    # as Study checks sweep.trials: each trial's envelope and columns, held three times
    n_records = study.simulation.duration / study.nominal.T / study.sweep.record_every + 1
    checks.memory("trials", trials * len(grid), 3 * 8 * (n_records + 64), "trials")
    # and one chunk's simulation, as Study checks sweep.chunk
    checks.memory("chunk", min(chunk, trials), 8 * (4 * n_records + 64), "trials")
    _check_regions(study, grid)
    manifest = _manifest(study, trials, chunk)
    existing = out / "manifest.json"
    if existing.exists():
        try:
            old = json.loads(existing.read_text())
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise InputError(f"out: {existing}: not a manifest robustvt wrote ({exc})") from None
        if not resume:
            raise InputError(
                f"out: {out} holds a sweep already; --resume continues it, or choose another --out"
            )
        changed = _changed(old, manifest)
        if changed:
            what = ", ".join("study text" if k == "study_sha256" else k for k in changed)
            raise InputError(f"out: {out} holds a different sweep ({what} changed); resume refused")
        plan = _plan(grid, trials, chunk)
        _check_code(out, old.get("code"), plan, allow_code_change)
        return grid, plan, manifest
    return grid, _plan(grid, trials, chunk), manifest


def _changed(old: dict, manifest: dict) -> list[str]:
    """The keys of a folder's manifest that differ from this sweep's, its code aside."""
    return [k for k in manifest if k != "code" and old.get(k) != manifest[k]]


def holds_another_sweep(study: Study, out) -> bool:
    """Whether the folder ``out`` holds a sweep other than ``study``'s (its study text,
    seed, trials or chunk), which a resume would refuse; False for no sweep there, or a
    manifest robustvt did not write (:func:`prepare` says why)."""
    try:
        old = json.loads((Path(out) / "manifest.json").read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return False
    manifest = _manifest(study, study.sweep.trials, study.sweep.chunk)
    return isinstance(old, dict) and bool(_changed(old, manifest))


def _check_code(out: Path, recorded, plan, allow: bool) -> None:
    """Refuse to mix chunks of two codes in one sweep, in one line naming both.

    The manifest's code and each chunk's (its metadata) must be this one's;
    with ``allow`` the other code's chunks are rerun instead (run_sweep).
    """
    if allow:
        return
    stale = stale_chunks(out, plan)
    if recorded == code() and not stale:
        return
    # the code of the manifest, or of a chunk where the manifest's is this one's
    other = recorded if recorded != code() else _chunk_code(stale[0])
    raise InputError(
        f"out: {out} was swept by {code_text(other)}, this is {code_text(code())}: resume "
        f"refused, its trials would mix two codes; --resume --allow-code-change reruns its "
        f"{len(stale)} chunk(s) with this code (robustvt run: --allow-code-change)"
    )


def _check_regions(study: Study, grid) -> None:
    """Each cell's region has valid states: found once here, before any drawing.

    Space.draw refuses, in one line, a region where almost no cube point is
    valid (outside the image, or singular everywhere).
    """
    seen = set()
    for cell in grid:
        cstudy, _ = cell_study(study, cell.values)
        key = draw_key(cell.values)
        if key in seen:
            continue
        seen.add(key)
        try:
            # a key no trial uses (draw keys are 32-bit): the trials' draws are unchanged
            Space(cstudy).draw(1, child_seed(study.seed, Key.CELL_PROBE, key))
        except InputError as exc:
            where = f"sweep.axes: cell {cell.values}: " if cell.values else ""
            raise InputError(f"{where}{exc}") from None


def run_sweep(
    study: Study,
    out,
    *,
    trials=None,
    chunk=None,
    workers=None,
    scheduler=None,
    resume=False,
    allow_code_change=False,
    progress=None,
    share=None,
) -> SweepSummary:
    """Run (or resume) a sweep into ``out``; returns the summary.

    Parameters
    ----------
    study : Study
    out : path
    trials, chunk : int, optional
        Override ``sweep.trials`` and ``sweep.chunk``.
    workers : int, optional
        Run on a local Dask cluster of this many single-threaded workers.
    scheduler : str or dask.distributed.LocalCluster, optional
        Address of an existing Dask scheduler (its workers send their chunks
        back), or a running local cluster (its workers write them).
    resume : bool
        Continue the sweep already in ``out``.
    allow_code_change : bool
        With ``resume``: where the folder's chunks were made by other code
        (another version or sources of robustvt, :func:`code`), rerun them
        with this one instead of refusing; default False.
    progress : tqdm-like, optional
        Updated with the number of trials done.
    share : (int, callable), optional
        ``(parts, wait)``: other processes make part of the per-cell predictions
        into ``out`` (:func:`store_predictions`; :func:`summarize`). Default: none.

    Returns
    -------
    SweepSummary
        Its numbers; ``summary.json`` and ``summary.csv`` with their words are
        :func:`robustvt.output.report.write_summary`'s (``robustvt sweep`` and
        :func:`robustvt.pipeline.run_sweep_stage` write them).

    The folder is locked for the whole call (:func:`robustvt.files.folder_lock`):
    a second sweep into it is refused before it writes anything.
    """
    out = Path(checks.instance(out, "out", str | Path, "path"))
    if workers is not None:
        workers = checks.count(workers, "workers", high=4096)
    if scheduler is not None and not isinstance(scheduler, str):
        from dask.distributed import LocalCluster

        checks.instance(scheduler, "scheduler", LocalCluster, "scheduler address or LocalCluster")
    for name, value in (("resume", resume), ("allow_code_change", allow_code_change)):
        checks.instance(value, name, bool | np.bool_, "bool")
    options = dict(trials=trials, chunk=chunk, resume=resume, allow_code_change=allow_code_change)
    prepare(study, out, **options)  # bad specs, another code's folder: no folder made
    with folder_lock(out):
        return _run_sweep(study, out, options, workers, scheduler, progress, share)


def _run_sweep(study, out, options, workers, scheduler, progress, share) -> SweepSummary:
    grid, plan, manifest = prepare(study, out, **options)
    meta = {
        "study_text": study.text,
        "seed_entropy": study.seed,
        "versions": provenance()["versions"],
        "code": code(),
    }
    write_json(out / "manifest.json", manifest)
    with atomic_path(out / "study.toml") as tmp:
        tmp.write_text(study.text)
    # another code's chunks (allowed: prepare refused them otherwise) run again with this one
    stale = set(stale_chunks(out, plan))
    pending = [
        p for p in plan if (path := _chunk_path(out, p[0], p[1])) in stale or not path.exists()
    ]
    if progress is not None:
        progress.total = sum(p[2] for p in plan)
        progress.update(sum(p[2] for p in plan) - sum(p[2] for p in pending))
    failures = _execute(study, out, pending, meta, workers, scheduler, progress)
    paths = [_chunk_path(out, c, f) for c, f, _ in plan]
    if not any(p.exists() for p in paths):
        first = failures[0] if failures else {"cell": None, "error": "no chunk ran"}
        raise InputError(
            f"sweep: every chunk failed ({len(failures)} of {len(plan)}), nothing to summarise; "
            f"the first, cell {first['cell']}: {first['error']}"
        )
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.concat_tables([pq.read_table(p) for p in paths if p.exists()])
    _write_parquet(table, out / "trials.parquet", meta)
    trials_frame = table.to_pandas()
    summary = summarize(study, grid, trials_frame, folder=out, progress=progress, share=share)
    summary = dataclasses.replace(
        summary,
        failures=tuple(failures),
        provenance=provenance(
            study_text=study.text,
            seed_entropy=study.seed,
            workers=workers,
            scheduler=scheduler,
            manifest=manifest,
        ),
    )
    # an overflow fails here, by name, before any summary file is written (their words and
    # files: robustvt.output.report.write_summary)
    check_finite(summary.to_dict()["cells"], "summary.cells")
    return summary


def _attempt(study_text, cell, first, count, seed, path=None, meta=None):
    """run_chunk with one retry; returns (table, None), or (None, error text).

    With ``path`` the chunk is written there (whole) by whoever ran it and no
    table travels back: workers on the machine of the folder write their own.
    """
    error = None
    for _ in range(2):
        try:
            table = run_chunk(study_text, cell, first, count, seed)
        except Exception as exc:  # reported by cell and seed, the others go on
            error = f"{type(exc).__name__}: {exc}"
            continue
        if path is None:
            return table, None
        _write_parquet(table, path, meta)
        return None, None
    return None, error


#: Seconds to reach a Dask scheduler before the address is reported as wrong.
SCHEDULER_TIMEOUT = 15


class _Chunks:
    """Where the chunks of a sweep end: written (Parquet, with ``meta``), or a failure kept."""

    def __init__(self, study, out, meta, progress):
        self.study, self.out, self.meta, self.progress = study, out, meta, progress
        self.failures: list[dict] = []

    def done(self, cell, first, count, table, error) -> None:
        if table is not None:
            _write_parquet(table, _chunk_path(self.out, cell, first), self.meta)
        elif error is not None:
            self.failures.append(
                {
                    "cell": cell.index,
                    "values": cell.values,
                    "first_trial": first,
                    "trials": count,
                    "seed_entropy": self.study.seed,
                    "spawn_key": [draw_key(cell.values), first],
                    "error": error,
                }
            )
        if self.progress is not None:
            self.progress.update(count)


def _local_cluster(workers):
    """A local Dask cluster of ``workers`` processes, a thread each."""
    import logging

    from dask.distributed import LocalCluster

    return LocalCluster(
        n_workers=int(workers),
        threads_per_worker=1,
        processes=True,
        dashboard_address=None,
        env={"NUMBA_NUM_THREADS": "1"},
        # the nanny's notes on closing its workers are no news to a user; a chunk that
        # fails is reported by its cell and seed
        silence_logs=logging.ERROR,
    )


def _connect(workers, scheduler):
    """(client, cluster or None, whether the cluster is ours to close); a scheduler that
    cannot be reached is an InputError naming the field."""
    from dask.distributed import Client, LocalCluster

    cluster = scheduler if isinstance(scheduler, LocalCluster) else None
    owned = scheduler is None
    if owned:
        cluster = _local_cluster(workers)
    try:
        client = Client(cluster if cluster is not None else scheduler, timeout=SCHEDULER_TIMEOUT)
    except (OSError, TimeoutError) as exc:  # a wrong address: the field, not "Timed out"
        if owned:
            cluster.close()
        raise InputError(
            f"scheduler: cannot reach {scheduler!s} within {SCHEDULER_TIMEOUT} s ({exc})"
        ) from None
    return client, cluster, owned


def _on_dask(study, out, pending, meta, client, local: bool, chunks: _Chunks) -> None:
    """Each pending chunk on the cluster; a local one shares the folder and writes its own."""
    from dask.distributed import as_completed

    futures = {}
    for cell, first, count in pending:
        path = _chunk_path(out, cell, first) if local else None
        future = client.submit(
            _attempt,
            study.text,
            cell,
            first,
            count,
            study.seed,
            path,
            meta if local else None,
            pure=False,
        )
        futures[future] = (cell, first, count)
    for future in as_completed(futures):
        cell, first, count = futures[future]
        try:
            table, error = future.result()
        except Exception as exc:  # the worker itself died
            table, error = None, f"{type(exc).__name__}: {exc}"
        chunks.done(cell, first, count, table, error)


def _execute(study, out, pending, meta, workers, scheduler, progress):
    chunks = _Chunks(study, out, meta, progress)
    if workers is None and scheduler is None:
        for cell, first, count in pending:
            path = _chunk_path(out, cell, first)
            chunks.done(
                cell,
                first,
                count,
                *_attempt(study.text, cell, first, count, study.seed, path, meta),
            )
        return chunks.failures
    client, cluster, owned = _connect(workers, scheduler)
    try:
        # a local cluster shares the folder: its workers write their own chunks
        _on_dask(study, out, pending, meta, client, cluster is not None, chunks)
    finally:
        client.close()
        if owned:
            cluster.close()
    return chunks.failures


# --- summary ---------------------------------------------------------------------


#: Study sections and fields the analysis of a cell does not read: cells that differ
#: only there (law, quantizer, dropout, the trials' settings) share one.
NOT_ANALYSED = {
    "quantizer": None,
    "sweep": None,
    "description": None,
    "robot": ("dropout", "hold", "deadband"),
    "simulation": ("duration", "noise", "rounding", "band_fraction", "tol", "width"),
}


def analysis_key(cstudy: Study) -> str:
    """What a cell's analysis depends on, as JSON: equal keys, equal predictions.

    The study less :data:`NOT_ANALYSED`, its latency as the largest one (the
    analysis covers the largest latency of a range). With a latency the
    quantizer and the deadband stay: their command error enters the delay box.
    """
    data = cstudy.model_dump(mode="json")
    ignored: dict[str, tuple[str, ...] | None] = dict(NOT_ANALYSED)
    if cstudy.robot.latency_max > 0:
        ignored |= {"quantizer": (), "robot": ("dropout", "hold")}
    for section, names in ignored.items():
        if names is None:
            data.pop(section, None)
        else:
            for name in names:
                data.get(section, {}).pop(name, None)
    data["robot"]["latency"] = cstudy.robot.latency_max
    return json.dumps(data, sort_keys=True)


def _prediction(study: Study, values: dict, cache: dict, folder=None, progress=None) -> Prediction:
    """A cell's prediction; cells with the same :func:`analysis_key` share one analysis.

    Kept in ``cache`` and, with a ``folder``, in its ``predictions/`` (so that a
    resumed sweep's summary does not analyse again what an interrupted one did);
    ``progress`` (tqdm-like): each new analysis is named on it as it starts.
    """
    cstudy, quantized = cell_study(study, values)
    key = analysis_key(cstudy)
    if key not in cache and hasattr(progress, "set_description_str"):
        progress.set_description_str(f"prediction {len(cache) + 1} ({cell_label(values)})")
    if key not in cache:
        cache[key] = _stored_prediction(study, key, folder)
    if cache[key] is None:
        # a proof per cell, where the study asks for one (with latency: over its delay box,
        # proved first; a cell whose box is not proved stays unproved)
        boxes = study.sweep.prove_boxes
        cache[key], _ = analyse(
            cstudy, samples=study.sweep.analysis_samples, prove=boxes > 0, evaluations=boxes or None
        )
        _store_prediction(study, key, folder, cache[key])
    applies = bool((not quantized) or cstudy.quantizer.law)
    if isinstance(cache[key], dict):  # read from the folder: both predictions
        return cache[key][applies]
    return Prediction.of(cache[key], applies=applies)


def _prediction_path(study: Study, key: str, folder) -> Path:
    """Where a cell's analysis is kept: a hash of what it depends on, this code included."""
    what = [key, study.sweep.analysis_samples, study.sweep.prove_boxes]
    what += [hashlib.sha256(study.text.encode()).hexdigest(), code()]
    digest = hashlib.sha256(json.dumps(what, sort_keys=True).encode()).hexdigest()[:24]
    return Path(folder) / "predictions" / f"{digest}.json"


def _stored_prediction(study: Study, key: str, folder) -> dict | None:
    """{applies: Prediction} of a cell's analysis kept in the folder, or None."""
    if folder is None:
        return None
    try:
        data = json.loads(_prediction_path(study, key, folder).read_text())
        return {a: Prediction(**data[str(a).lower()]) for a in (True, False)}
    except (OSError, ValueError, TypeError, KeyError):  # none yet, or not one we wrote
        return None


def _store_prediction(study: Study, key: str, folder, found) -> None:
    if folder is None:
        return
    data = {str(a).lower(): dataclasses.asdict(Prediction.of(found, a)) for a in (True, False)}
    try:
        write_json(_prediction_path(study, key, folder), data)
    except InputError:  # a non-finite prediction: made again on resume, as before
        pass


def distinct_predictions(study: Study) -> list[dict]:
    """The values of the first cell of each distinct analysis, in the grid's order.

    Cells with the same :func:`analysis_key` share one analysis (the law, the
    trials' seed: not in it).
    """
    first: dict[str, dict] = {}
    for cell in cells(study):
        first.setdefault(analysis_key(cell_study(study, cell.values)[0]), cell.values)
    return list(first.values())


def store_predictions(study: Study, folder, part: int, parts: int) -> None:
    """Analyse the distinct predictions numbered ``part`` modulo ``parts`` into ``folder``.

    Another process's share of a sweep's predictions (see :func:`summarize`'s
    ``share``): each is kept in ``folder/predictions/``, where the summary
    reads it as a resumed sweep reads what an interrupted one made.
    """
    cache: dict[str, Prediction] = {}
    for values in distinct_predictions(study)[part::parts]:
        _prediction(study, values, cache, Path(folder))


def summarize(
    study: Study, grid, trials: pd.DataFrame, *, folder=None, progress=None, share=None
) -> SweepSummary:
    """Per cell: success rate with its Clopper-Pearson interval, bands, prediction.

    With ``folder``, each cell's analysis is kept in its ``predictions/`` and
    read from there when the summary is made again (a resumed sweep);
    ``progress`` (tqdm-like, optional) names each analysis as it starts.
    ``share`` (with ``folder``): ``(parts, wait)`` when other processes make
    the distinct predictions numbered 1, ..., parts - 1 modulo ``parts``
    (:func:`store_predictions`) into the folder: this one makes those numbered
    0 first, then calls ``wait()``, then reads theirs (and makes any missing).
    """
    cache: dict[str, Prediction] = {}
    if share is not None and folder is not None:
        parts, wait = share
        for values in distinct_predictions(study)[::parts]:
            _prediction(study, values, cache, folder, progress)
        wait()
    rows = []
    for cell in grid:
        t = trials[trials["cell"] == cell.index]
        pred = _prediction(study, cell.values, cache, folder, progress)
        band = band_norm(t[["band_x", "band_y", "band_d"]].to_numpy())
        allow = allowance(cell_study(study, cell.values)[0], pred)
        allowed = allow.band
        success = trial_success(t["lost"].to_numpy(), t["converged"].to_numpy(), band, allowed)
        n, k = len(t), int(success.sum())
        lo, hi = clopper_pearson(k, n) if n else (0.0, 1.0)
        finite = band[np.isfinite(band)]
        quant = np.quantile(finite, [0.5, 0.9, 0.99]).tolist() if finite.size else [None] * 3
        rows.append(
            CellSummary(
                cell=cell.index,
                values=cell.values,
                trials=n,
                successes=k,
                success_rate=k / n if n else None,
                ci_low=lo,
                ci_high=hi,
                converged_rate=float(t["converged"].mean()) if n else None,
                lost=int(t["lost"].sum()),
                band_median=quant[0],
                band_q90=quant[1],
                band_q99=quant[2],
                band_max=float(finite.max()) if finite.size else None,
                t_converge_median=float(t["t_converge"].median()) if t["converged"].any() else None,
                allowed_band=allowed,
                allowance=allow.to_dict(),
                prediction=pred,
                failure_kinds=failure_kinds(t, np.asarray(success), study.simulation.band_fraction),
                slow=slow_convergence(t, study.simulation.duration),
            )
        )
    return SweepSummary(study=study.name, axes=study.sweep.axes, cells=tuple(rows))


#: Why a trial failed, each failure counted once, in this order of precedence (in words:
#: :data:`robustvt.output.text.sweep.FAILURE_KINDS`).
FAILURE_KINDS = ("lost", "singular_stop", "not_converged", "band_above_bound")
#: |Xe| at the end below this fraction of its value where the band window starts: still falling.
STILL_FALLING = 0.95


def failure_kinds(trials: pd.DataFrame, success, band_fraction: float) -> dict:
    """Counts of the failed trials by kind (FAILURE_KINDS); they add up to the failures.

    Parameters
    ----------
    trials : DataFrame
        Rows of ``trials.parquet``: ``lost``, ``singular_stops`` and ``envelope``
        (|Xe|(t), px, recorded every ``sweep.record_every`` steps).
    success : array of bool, shape (n,)
        Which trials succeeded.
    band_fraction : float
        The last part of the run that makes the steady-state band.
    """
    failed = ~np.asarray(success, dtype=bool)
    lost = trials["lost"].to_numpy(dtype=bool) & failed
    singular = (trials["singular_stops"].to_numpy() > 0) & failed & ~lost
    rest = failed & ~lost & ~singular
    falling = np.zeros(len(trials), dtype=bool)
    if rest.any():
        env = np.stack(trials["envelope"].to_numpy())
        start = min(int(np.floor((1 - band_fraction) * env.shape[1])), env.shape[1] - 1)
        with np.errstate(invalid="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # lost trials: all-NaN windows
            # lower at the end than where the band window starts, and at its lowest there:
            # a slow decay cut off by the end of the run, not a stall or an oscillation
            lowest = np.nanmin(env[:, start:], axis=1)
            falling = (env[:, -1] < STILL_FALLING * env[:, start]) & (env[:, -1] <= 1.02 * lowest)
    return {
        "lost": int(lost.sum()),
        "singular_stop": int(singular.sum()),
        "not_converged": int((rest & falling).sum()),
        "band_above_bound": int((rest & ~falling).sum()),
    }


def slow_convergence(
    trials: pd.DataFrame, duration: float, fraction: float = 0.8
) -> SlowConvergence | None:
    """The median convergence time where it exceeds ``fraction`` of the duration (s), else None.

    Trials that never converged count as converging after the end, so a cell
    where most trials did not converge warns too (in words:
    :func:`robustvt.output.text.sweep.slow_words`).
    """
    if len(trials) == 0:
        return None
    t = trials["t_converge"].to_numpy(dtype=float)
    median = float(np.median(np.where(np.isnan(t), np.inf, t)))
    if median <= fraction * duration:
        return None
    return SlowConvergence(median, fraction, duration)


def cell_label(values: dict, fmt=str) -> str:
    """A cell in words: its values on the axes, or 'every trial' without axes."""
    return ", ".join(f"{k} = {fmt(v)}" for k, v in values.items()) or "every trial (no axes)"


def warm(study: Study) -> None:
    """Load the closed loop's kernel, compiling it if not cached: one short trial.

    The trial's world is the centre of the study's cube (no random draw), simulated with
    and without records as the worst case and the sweep do; a study whose centre is no
    valid world leaves the kernel to its first use.
    """
    space = Space(study)
    samples = space.decode(np.full((1, space.dim), 0.5))
    target = study.target
    speed = np.array([np.mean(target.speed_range)])
    turn = np.array([np.mean(target.turn_rate_range)])
    short = study.model_copy(
        update={"simulation": study.simulation.model_copy(update={"duration": 4 * study.nominal.T})}
    )
    for record in (True, False):
        try:
            simulate_worlds(short, samples, speed, turn, record=record)
        except InputError:
            return
