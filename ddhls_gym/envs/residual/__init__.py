"""``DDHLSResidual``: a residual policy's action on top of AACA.

The env (``env``), its base controllers (``base``), the harmonic residual bank (``harmonic``), the
bias-speed action (``bias``), the reward (``reward``), the shadow plant of the adaptive law (``shadow``)
and the batched vector env (``vector``).
"""
