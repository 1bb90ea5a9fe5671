"""The named keys of a study's SeedSequence tree: every random draw of robustvt comes from one.

A study's ``seed`` is the root; each stage draws from the child at its own
key, so that stages never share a stream and a result does not depend on what
ran before it. The values are fixed: results are reproducible across versions
only while they stay as they are.
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np

__all__ = ["Key", "TrialKey", "child_seed"]


class Key(IntEnum):
    """Spawn keys under a study's seed, one per draw of a stage."""

    #: the analysis' i.i.d. samples (:func:`robustvt.analysis.constants.analyse`)
    ANALYSIS_SAMPLES = 0
    #: the analysis' worst-case searches, one child per kind
    ANALYSIS_SEARCH = 1
    #: the design's samples (:func:`robustvt.design.synthesis.design`, the advice)
    DESIGN_SAMPLES = 2
    #: the design's constraint generation, one child per round
    DESIGN_SEARCH = 3
    #: the design's searches while its proof fails, one child per round
    DESIGN_PROOF = 4
    #: the independent check's fresh samples
    CHECK_SAMPLES = 5
    #: the independent check's search
    CHECK_SEARCH = 6
    #: the design's search of C_N
    DESIGN_C_N = 7
    #: the samples of the latency's image rate (:mod:`robustvt.analysis.latency`)
    RATE = 12
    #: falsification's CMA-ES runs (:mod:`robustvt.validation.falsify`)
    FALSIFY = 0xFA15
    #: a sweep cell's probe draw (is its box empty?), one child per cell
    CELL_PROBE = 1 << 33


class TrialKey(IntEnum):
    """Spawn keys under a sweep trial's seed (child (cell key, trial) of the study's)."""

    #: the trial's measurement noise
    NOISE = 1
    #: the trial's latency, drawn from a range
    LATENCY = 2


def child_seed(seed, *key) -> np.random.SeedSequence:
    """The child of ``seed`` (an int or SeedSequence) at spawn key ``key``.

    Unlike ``SeedSequence.spawn`` it has no state: the same key always gives
    the same child, however often it is asked for.

    Examples
    --------
    >>> child_seed(7, Key.ANALYSIS_SAMPLES).spawn_key
    (0,)
    >>> child_seed(child_seed(7, 3), 4).generate_state(1) == child_seed(7, 3, 4).generate_state(1)
    array([ True])
    """
    root = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    return np.random.SeedSequence(root.entropy, spawn_key=(*root.spawn_key, *map(int, key)))
