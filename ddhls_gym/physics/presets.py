"""Named plant presets: the plant each environment version runs by default.

- ``"v1"``: :class:`~ddhls_gym.physics.params.PlantParams` defaults, the rigid drive train without
  computation delay (the plant of ``DDHLS-v1``).
- ``"v2"``: ``ddhls_gym/data/plant_v2.toml`` on those defaults, every optional mechanism on at its
  documented value (compliant drive train, one period of computation delay, screw growth, motors of
  the compensated class with their bearings and current loop, dwell-time stiction, capillary flow
  and the supply chiller; ``docs/physics.md``). The plant of ``DDHLS-v2``.
- ``"v3"``: ``ddhls_gym/data/plant_v3.toml``: the v2 plant with the drive's operating envelope named (a
  4 kHz servo period inside the 1 kHz control period, an analog torque interface, the current loop's sensor
  errors and noise, screw-support bearings from their preload; ``docs/physics.md`` sections 13–14).

A user's plant (a TOML path or a mapping) is read *onto* a preset: absent keys keep the preset's
values, so ``plant={"guide": {"coulomb": 9.0}}`` on ``DDHLS-v2`` changes the guide of the v2 plant.
"""

from __future__ import annotations

from ddhls_gym.physics.config import preset_params
from ddhls_gym.physics.params import PlantParams
from ddhls_gym.physics.preset_table import PLANT_PRESETS, preset_path

__all__ = ["PLANT_PRESETS", "plant_preset", "preset_path"]


def plant_preset(name: str) -> PlantParams:
    """The parameters of preset ``name`` (immutable; cached)."""
    return preset_params(name)
