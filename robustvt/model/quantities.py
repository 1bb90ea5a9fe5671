"""The registry of uncertain quantities: one entry per quantity a study may perturb.

Every other list of them is built from this one: the study's
``[uncertainty]`` keys (:class:`robustvt.study.schema.Uncertainty`), the samples'
columns (:class:`robustvt.study.space.Samples`), the truth table the compiled
loop reads (:class:`robustvt.model.simulation.TrueParameters`, through the named
index constants of :func:`column`), the slots of the sound bounds
(:mod:`robustvt.analysis.bounds`), the sweep's Parquet columns and the report's units.
Adding a quantity is one :func:`register` call (or one entry below) plus the
physics where it acts; a quantity nobody reads is carried everywhere and acts
nowhere.

Where a quantity enters (``enters``):

- ``"plant"``: the truth plant's value differs from the controller's nominal
  (``Nominal`` field of the same name); its column is the true value,
  ``nominal (1 + e_rel) + e_abs``;
- ``"controller"``: the controller's estimate or measurement is off; its
  columns are the errors, one per kind (``name_rel``, ``name_abs``; the name
  alone where only ``abs`` is allowed);
- ``"analysis"``: a direct perturbation of the true model (the paper's eq.
  (6)) that only the analysis sees; the simulator does not carry it.
"""

from __future__ import annotations

import contextlib
import functools
import math
from dataclasses import dataclass

import numpy as np

from robustvt.errors import InputError

__all__ = [
    "REGISTRY",
    "Quantity",
    "TrueParameters",
    "column",
    "columns",
    "quantities",
    "register",
    "truth_columns",
]

ENTERS = ("plant", "controller", "analysis")


@dataclass(frozen=True)
class Quantity:
    """An uncertain quantity of a study.

    Parameters
    ----------
    name : str
        Its key in a study's ``[uncertainty]`` table.
    unit : str
        Unit of the quantity and of its ``abs`` error ('' for none).
    enters : {'plant', 'controller', 'analysis'}
        Where it acts (see the module's docstring).
    kinds : tuple of str, default ('rel', 'abs')
        The error kinds a study may give: ``('abs',)`` for a quantity whose
        nominal value is 0 (a relative error of 0 means nothing).
    shape : tuple of int, default ()
        Shape of one sample's value: () a scalar, (3,) a vector, (3, 3) a matrix.
    positive : bool, default False
        The true value must stay > 0 (a relative error above -1).
    doc : str
        One line for the README's study reference and the report.
    """

    name: str
    unit: str
    enters: str
    kinds: tuple[str, ...] = ("rel", "abs")
    shape: tuple[int, ...] = ()
    positive: bool = False
    doc: str = ""

    def __post_init__(self):
        if not self.name.isidentifier() or self.name == "scale":
            raise InputError(f"name: expected an identifier other than 'scale', got {self.name!r}")
        if self.enters not in ENTERS:
            raise InputError(f"enters: expected one of {', '.join(ENTERS)}, got {self.enters!r}")
        if not self.kinds or not set(self.kinds) <= {"rel", "abs"}:
            raise InputError(f"kinds: expected 'rel' and/or 'abs', got {self.kinds!r}")
        if self.enters == "plant" and self.shape != ():
            raise InputError("shape: a plant quantity is a scalar (a Nominal field)")

    @property
    def components(self) -> int:
        """Number of error components (entries of ``shape``)."""
        return math.prod(self.shape)

    @functools.cached_property  # read on every simulate call, per quantity
    def columns(self) -> tuple[str, ...]:
        """Its columns in :class:`Samples` and :class:`TrueParameters`."""
        if self.enters == "plant" or self.kinds == ("abs",):
            return (self.name,)
        return tuple(f"{self.name}_{kind}" for kind in ("rel", "abs") if kind in self.kinds)

    def column_of(self, kind: str) -> str:
        """The column an error of ``kind`` ('rel' or 'abs') goes to."""
        return self.name if len(self.columns) == 1 else f"{self.name}_{kind}"


#: The quantities, by name, in the order they are sampled (the cube's coordinates).
REGISTRY: dict[str, Quantity] = {}


def register(quantity: Quantity) -> contextlib.AbstractContextManager:
    """Add ``quantity`` to the registry.

    Returns a context manager that removes it again on exit (for tests and
    notebooks); used as a plain call, the quantity stays.
    """
    if quantity.name in REGISTRY:
        raise InputError(f"name: quantity {quantity.name!r} is registered already")
    REGISTRY[quantity.name] = quantity

    @contextlib.contextmanager
    def removal():
        try:
            yield quantity
        finally:
            REGISTRY.pop(quantity.name, None)

    return removal()


for _q in (
    Quantity("fx", "px", "plant", positive=True, doc="focal length along x"),
    Quantity("fy", "px", "plant", positive=True, doc="focal length along y"),
    Quantity("W", "cm", "plant", positive=True, doc="target width"),
    Quantity("dy", "cm", "plant", doc="pivot to optical centre along the camera's y axis"),
    Quantity("D", "cm", "plant", positive=True, doc="wheel base"),
    Quantity("tilt_bias", "rad", "controller", ("abs",), doc="estimated minus true tilt"),
    Quantity("heading_bias", "rad", "controller", ("abs",), doc="estimated minus true heading"),
    Quantity(
        "velocity", "cm/s", "controller", shape=(3,),
        doc="error of the controller's target velocity, per component (world frame)",
    ),
    Quantity("width", "px", "controller", doc="error of the measured width d_x"),
    Quantity("dA", "1/s", "analysis", ("abs",), (2,), doc="added to the true A1 and A2"),
    Quantity("dB", "", "analysis", shape=(3, 3), doc="the true B becomes B (1 + rel) + abs"),
    Quantity("dC", "px/s", "analysis", ("abs",), (3,), doc="added to the true C"),
    Quantity(
        "delay", "px", "analysis", ("abs",), (3,),
        doc="added to the measured X: X(t - tau) - X(t) of the camera latency (robot.latency)",
    ),
):  # fmt: skip
    register(_q)


def quantities(enters: str | tuple[str, ...] = ENTERS) -> list[Quantity]:
    """The registered quantities entering at ``enters``, in registry order."""
    enters = (enters,) if isinstance(enters, str) else enters
    return [q for q in REGISTRY.values() if q.enters in enters]


def columns(enters: str | tuple[str, ...] = ENTERS) -> dict[str, Quantity]:
    """Column name -> its quantity, for the quantities entering at ``enters``."""
    enters = (enters,) if isinstance(enters, str) else tuple(enters)
    return dict(_columns(enters, tuple(REGISTRY.values())))


@functools.lru_cache(maxsize=64)
def _columns(enters: tuple[str, ...], registered: tuple[Quantity, ...]):
    # keyed on the registry's content, so that register() and its removal are seen
    return tuple((c, q) for q in registered if q.enters in enters for c in q.columns)


def truth_columns() -> dict[str, Quantity]:
    """The columns the simulator carries: plant and controller quantities."""
    return columns(("plant", "controller"))


def table_layout() -> dict[str, slice]:
    """Column name -> its slice of the compiled loop's truth table (n, k)."""
    layout, start = {}, 0
    for name, q in truth_columns().items():
        layout[name] = slice(start, start + q.components)
        start += q.components
    return layout


def column(name: str) -> int:
    """Index of column ``name``'s first entry in the truth table (a compile-time constant)."""
    return table_layout()[name].start


# The truth table's columns, by name: compile-time constants of the compiled loops
# (robustvt.model.simulation, robustvt.analysis.constants), which never read a bare position.
FX, FY, W_, DY, D_ = column("fx"), column("fy"), column("W"), column("dy"), column("D")
TILT_BIAS, HEADING_BIAS = column("tilt_bias"), column("heading_bias")
WIDTH_REL, WIDTH_ABS = column("width_rel"), column("width_abs")
VELOCITY_REL, VELOCITY_ABS = column("velocity_rel"), column("velocity_abs")


class TrueParameters:
    """What the world really is, per trial, where the controller assumes nominal.

    Keywords are the columns of the plant and controller quantities
    (:func:`truth_columns`): the true value of a plant quantity (``fx``,
    ``fy``, ``W``, ``dy``, ``D``; omitted or None: as nominal) and the errors
    of a controller quantity (``tilt_bias``, ``heading_bias``, rad: estimated
    minus true; ``velocity_rel``, ``velocity_abs``, shape (..., 3): the
    estimated target velocity is V (1 + rel) + abs per component, cm/s;
    ``width_rel``, ``width_abs``: the measured width is
    d_x (1 + rel) + abs, px; omitted: 0). Each is a scalar or an array whose
    leading axis is the trial.
    """

    def __init__(self, **values):
        known = truth_columns()
        for name in values:
            if name not in known:
                raise InputError(f"{name}: not a true parameter (known: {', '.join(known)})")
        self.__dict__.update(values)  # the columns given: vars() lists them

    def __getattr__(self, name):  # a column not given: its default
        q = truth_columns().get(name)
        if q is None:
            raise AttributeError(f"TrueParameters has no column {name!r}")
        return None if q.enters == "plant" else 0.0

    def __repr__(self):
        return f"TrueParameters({', '.join(f'{k}={v!r}' for k, v in vars(self).items())})"

    def items(self):
        """(column, value) of every column, defaults included, in table order."""
        return [(name, getattr(self, name)) for name in truth_columns()]

    def table(self, n, nominal) -> np.ndarray:
        """The parameters as an array (n, k), in the compiled loop's order (:func:`column`)."""
        cols = []
        for name, q in truth_columns().items():
            value = getattr(self, name)
            if q.enters == "plant":
                value = getattr(nominal, name) if value is None else value
                cols.append(_column(name, value, n))
                if q.positive and np.any(cols[-1] <= 0):
                    raise InputError(f"{name}: true value must be > 0")
                continue
            value = np.asarray(value, dtype=float)
            if q.shape:  # a vector or matrix per trial: one column per entry
                if not _ends_with(value.shape, q.shape):  # one value for every entry
                    value = value[..., None] * np.ones(q.components)
                value = value.reshape(*value.shape[: value.ndim - len(q.shape)], q.components)
                cols.extend(_column(name, value[..., j], n) for j in range(q.components))
            else:
                cols.append(_column(name, value, n))
        return np.stack(cols, axis=-1)

    def n_trials(self) -> int:
        """Number of trials the fields' shapes imply (1 for scalars)."""
        sizes = []
        for name, q in truth_columns().items():
            shape = np.shape(getattr(self, name))
            if q.shape and _ends_with(shape, q.shape):
                shape = shape[: len(shape) - len(q.shape)]
            sizes.append(shape[:1])
        return max((s[0] for s in sizes if s), default=1)


def _ends_with(shape, tail):
    return len(shape) >= len(tail) and tuple(shape[len(shape) - len(tail) :]) == tail


def _column(name, value, n):
    value = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(value)):
        raise InputError(f"{name}: must be finite")
    try:
        return np.broadcast_to(value, (n,))
    except ValueError:
        raise InputError(
            f"{name}: expected a scalar or {n} values, got shape {value.shape}"
        ) from None
