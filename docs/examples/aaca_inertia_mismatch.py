"""AACA from its nominal model on a plant whose screw shaft is 23 % lighter (docs/aaca.md).

``evaluate --plant`` starts AACA from the plant file's own parameters. Here AACA and AACA+CC keep
the nominal parameters while the plant is ``docs/examples/light_screw.toml``, as a machine whose
inertia was mis-specified would. The script prints the RMS and the adapted screw inertia relative to
the plant's.

Run: python docs/examples/aaca_inertia_mismatch.py
"""

from pathlib import Path

from ddhls_gym.baselines.aaca import AACAController, AACAGains
from ddhls_gym.physics import PlantParams, load_plant_params
from ddhls_gym.studies.evaluate import run_case

PLANT = Path(__file__).with_name("light_screw.toml")
nominal, plant = PlantParams(), load_plant_params(PLANT)
j_true = plant.transmission.screw_inertia_kg_m2 + plant.transmission.table_mass_kg * plant.lead_ratio ** 2
for case in ("low-speed/1um_s", "reversal/sine_1um_0p5hz", "micro-step/50nm", "thermal/cold_start"):
    for label, gains in (("AACA", AACAGains()), ("AACA+CC", AACAGains(cogging_compensation=True))):
        ctrl = AACAController(nominal, gains)
        rms = run_case(ctrl, case=case, plant=PLANT).metrics["rms_error_nm"]
        print(f"{case:<26} {label:<8} RMS {rms:7.2f} nm   J_hat / J_plant {ctrl.j_hat[0] / j_true:.2f}")
