"""The sentences robustvt writes, one module a topic.

The stages return numbers and statuses (:mod:`robustvt.results`); these
modules put them in words for the CLI, the report and the notebooks, so that
a claim is worded in one place and says only what its status shows: a
searched or sampled value is "found" (a lower bound), a fit an "estimate", a
confidence statement "with confidence", and only a sound upper bound "proved".
"""
