"""ACRFIM: all-components refinement friction identification on the simulated DDHLS (issue #5).

Experiments on a :class:`~baselines.acrfim.rig.MeasurementRig` (torque commands it applies itself,
encoder, grating and oil-thermometer readings only), fits with ``scipy.optimize``, and an
:class:`~baselines.acrfim.result.IdentificationResult` that writes the parameter file AACA reads.
See ``docs/acrfim.md``.
"""

from baselines.acrfim.identify import identify, run_identification
from baselines.acrfim.result import IdentificationResult, ParameterEstimate, true_values
from baselines.acrfim.rig import Condition, MachineData, MeasurementRig, Readings, SimulatedRig

__all__ = ["Condition", "IdentificationResult", "MachineData", "MeasurementRig", "ParameterEstimate", "Readings",
           "SimulatedRig", "identify", "run_identification", "true_values"]
