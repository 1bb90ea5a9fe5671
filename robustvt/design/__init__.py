"""The design: gains by convex optimisation (:mod:`robustvt.design.synthesis`), and what to
do next (:mod:`robustvt.design.advice`) when a design fails.
"""
