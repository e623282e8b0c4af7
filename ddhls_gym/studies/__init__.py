"""Procedures that run the environments and the baselines.

Evaluation, the baselines' tuning procedures, ``bench``, the plant's verification against Radau, the
mechanisms study, the regime map, the ACRFIM study, and their plots.
"""
