"""The benchmark's task layer (numpy and numba only).

Reference trajectories, suites of cases, metrics, the observation layout, the loop model of the harmonic
residuals and the registry of controllers by name.
"""
