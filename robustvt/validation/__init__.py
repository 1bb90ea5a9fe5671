"""Validation against the truth plant: Monte-Carlo sweeps, falsification, the paper's experiments.

:mod:`.montecarlo` (sweeps, in process or on Dask, and the trial's test),
:mod:`.falsify` (CMA-ES, :mod:`.cmaes`, searching for a world that breaks the
loop; the bracket), :mod:`.reach` (a sweep's latency axis), :mod:`.experiments`
(Exp 1 and Exp 2).
"""
