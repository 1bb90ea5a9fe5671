"""``robustvt`` with every value the analysis computes off by a few units in the last place.

A stand-in for another machine: a processor with other FMA or vector widths computes
each float to within a few ulps of this one's, and from there a search's steps, and
where it stops, differ. Here every objective value of the worst-case search and every
term of the sampled deficit is multiplied by 1 + k 2^-52, k a whole number in [-4, 4]
drawn from a fixed generator (``ROBUSTVT_PERTURB_SEED``, default 20261217: another seed is
another machine): ``python tests/golden/perturbed.py cm paper_static --json``.
"""

import os
import sys

import numpy as np

ULPS = 4
_rng = np.random.default_rng(int(os.environ.get("ROBUSTVT_PERTURB_SEED", "20261217")))


def _off(values):
    values = np.asarray(values)
    if values.dtype.kind != "f" or not values.size:
        return values
    k = _rng.integers(-ULPS, ULPS + 1, size=values.shape)
    return values * (1.0 + k * np.finfo(float).eps)


def install():
    """Perturb robustvt.analysis.search._values and deficit_terms wherever they are used."""
    import robustvt.analysis.constants
    import robustvt.analysis.search as search
    import robustvt.design.advice
    import robustvt.design.synthesis  # noqa: F401 (their names are replaced below)
    from robustvt.analysis import deficit

    values, terms = search._values, deficit.deficit_terms

    def perturbed_values(*args, **kwargs):
        return _off(values(*args, **kwargs))

    def perturbed_terms(*args, **kwargs):
        t = terms(*args, **kwargs)
        return deficit.DeficitTerms(Xe=t.Xe, M0=_off(t.M0), E=_off(t.E), c0=_off(t.c0), dX=t.dX)

    search._values = perturbed_values
    for module in list(sys.modules.values()):
        if getattr(module, "__name__", "").startswith("robustvt") and (
            getattr(module, "deficit_terms", None) is terms
        ):
            module.deficit_terms = perturbed_terms


if __name__ == "__main__":
    from robustvt.cli import main

    install()
    sys.exit(main(sys.argv[1:]))
