import os
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from robustvt.model.plant import camera_axes

# The commands the tests run in subprocesses (often from a temporary folder) import this
# checkout's robustvt, not whichever copy is installed.
ROOT = str(Path(__file__).resolve().parent.parent)
os.environ["PYTHONPATH"] = os.pathsep.join([ROOT, *filter(None, [os.environ.get("PYTHONPATH")])])


@pytest.fixture
def rng():
    return np.random.default_rng(20261214)


def random_configurations(rng, n, *, dy=5.0):
    """Random robot poses, tilts and target points in front of the camera."""
    theta = rng.uniform(-np.pi, np.pi, n)
    phi = rng.uniform(-0.6, 0.6, n)
    pose = np.column_stack([rng.uniform(-80, 80, n), rng.uniform(-80, 80, n), theta])
    axes = camera_axes(theta, phi)
    Zc = rng.uniform(60, 300, n)
    Xc = rng.uniform(-0.5, 0.5, n) * Zc
    Yc = rng.uniform(-0.35, 0.35, n) * Zc
    centre = np.column_stack([pose[:, 0], np.zeros(n), pose[:, 1]]) + dy * axes[:, 1]
    P = centre + Xc[:, None] * axes[:, 0] + Yc[:, None] * axes[:, 1] + Zc[:, None] * axes[:, 2]
    return pose, phi, P


def as_fields(data):
    """A result dict as the typed result's fields (nested), axis values left as dicts."""
    if isinstance(data, dict):
        return SimpleNamespace(
            **{k: v if k in ("values", "axes", "evt_estimate") else as_fields(v)
               for k, v in data.items()}
        )  # fmt: skip
    if isinstance(data, list):
        return [as_fields(v) for v in data]
    return data
