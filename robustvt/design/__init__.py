"""The design: gains by convex optimisation (:mod:`.synthesis`), and what to do next
(:mod:`.advice`) when a design fails.
"""
