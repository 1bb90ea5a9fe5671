"""The options chosen by name, declared once.

Study files (:mod:`robustvt.study.schema`), the library's argument checks and the
command line's help all use these tuples; the first entry of each is its default.
"""

__all__ = ["CONDITIONS", "DISTRIBUTIONS", "FORMS", "MOTIONS", "OBJECTIVES", "QUANTIZER_MODES"]

#: Quantizer rounding: truncate toward zero (the paper's), round to nearest, or floor.
QUANTIZER_MODES = ("truncate", "round", "floor")
#: Gain design objectives: least gains, largest decay rate, least ultimate bound, the
#: paper's direction scaled.
OBJECTIVES = ("min-gain", "max-decay", "min-bound", "paper")
#: Forms of the design's constraints: exact directions (LP) or all directions (LMI).
FORMS = ("lp", "lmi")
#: Design conditions: Theorem 1's alpha_min >= C_M + eta, or the direct decay condition.
CONDITIONS = ("theorem1", "decay")
#: Target motions of a study.
MOTIONS = ("static", "circle")
#: Distributions of an uncertain quantity's error over its interval.
DISTRIBUTIONS = ("uniform", "truncnorm")
