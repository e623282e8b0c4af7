"""The documented tuning procedure of the PID baseline, on validation references outside every suite.

Procedure: sweep the closed-loop bandwidth over ``BANDWIDTHS_HZ``; on each validation reference
(below; none is a benchmark case) run the PID on the nominal dual-drive plant of the environment
version being tuned (``DDHLS-v2``'s by default, ``--env-version 1`` for ``DDHLS-v1``'s, ``3`` for ``DDHLS-v3``'s,
whose grid goes on to 120 Hz) with seed 0, on v2 and v3 also at the bias speeds of ``VALIDATION_BIASES_RAD_S``; a
bandwidth is *admissible* when no run terminates and its mean RMS error is below 1 µm (no limit
cycle); the chosen bandwidth is the admissible one with the lowest mean RMS whose next grid value is
also admissible (one grid step of margin against model error). ``ddhls-gym tune-pid`` prints the
table. AACA's linear part takes the PID's bandwidth; its adaptation rate is chosen by the same rule
(``ddhls-gym tune-aaca``), and so is AACA+CC's cogging-compensation rate (``ddhls-gym tune-aaca --cogging``).
The harmonic canceller's gain (``ddhls-gym tune-afc``, ``aaca-afc``) follows the same rule with one more
condition: on a validation plant with slotless motors and calibrated current sensors (nothing periodic to
cancel, ``VALIDATION_SLOTLESS``) its mean RMS on each validation reference at each bias speed, over three
evaluation seeds, may exceed AACA's by at most ``DO_NO_HARM`` (5 %). The canceller's noise gate (its margin and
warm-up, ``ddhls-gym tune-afc --gate``) is chosen by the same rule at the tuned gain, before the gain; AACA+CC's
noise gate (its margin, ``ddhls-gym tune-aaca --cogging-gate``) by that rule with half the allowance.
The chosen values are kept per plant generation in :mod:`ddhls_gym.baselines.tuned`; each procedure
runs with the other constants of that generation as they stand there.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["ADAPTATION_RATES", "AFC_GAINS", "BANDWIDTHS_HZ", "BANDWIDTH_GRIDS_HZ", "COGGING_GATE_MARGINS",
           "COGGING_RATES", "DO_NO_HARM",
           "GATE_MARGINS", "GATE_WARMUPS_S", "HARM_SEEDS", "VALIDATION_BIASES_RAD_S", "VALIDATION_PLANT",
           "VALIDATION_REFERENCES", "VALIDATION_SLOTLESS", "tune_aaca", "tune_aaca_cogging",
           "tune_aaca_cogging_gate", "tune_afc",
           "tune_afc_gate", "tune_pid"]

BANDWIDTHS_HZ = (10.0, 15.0, 20.0, 25.0, 30.0, 40.0, 50.0, 60.0)
#: The bandwidth grid per environment version: v3's 4 kHz servo loop leaves room above 60 Hz.
BANDWIDTH_GRIDS_HZ: dict[int, tuple[float, ...]] = {1: BANDWIDTHS_HZ, 2: BANDWIDTHS_HZ,
                                                    3: (*BANDWIDTHS_HZ, 80.0, 100.0, 120.0)}
VALIDATION_REFERENCES: tuple[dict[str, Any], ...] = (
    {"kind": "constant", "velocity_m_s": 300e-9, "duration_s": 3.0, "ramp_s": 0.4},
    {"kind": "sinusoid", "amplitude_m": 2e-6, "frequency_hz": 0.7, "duration_s": 3.0, "ramp_s": 0.4},
    {"kind": "staircase", "step_m": 30e-9, "dwell_s": 0.4, "duration_s": 3.0, "rise_s": 0.05},
)


def _choose(rows: list[dict[str, Any]], key: str) -> float:
    """Lowest mean RMS among admissible grid values whose next grid value is admissible too."""
    candidates = [r for i, r in enumerate(rows[:-1]) if r["admissible"] and rows[i + 1]["admissible"]]
    if not candidates:
        raise RuntimeError(f"no admissible {key} with margin in the grid")
    return float(min(candidates, key=lambda r: r["mean_rms_error_nm"])[key])


#: A validation plant for the adaptive controller (a perturbation used by no suite case).
VALIDATION_PLANT = {"screw_motor": {"cogging_amplitude_n_m": 0.009}, "nut_motor": {"cogging_amplitude_n_m": 0.009},
                    "guide": {"coulomb": 6.4, "static": 8.0}}


def _plants(plants: tuple[Any, ...], version: int) -> list[Any]:
    from ddhls_gym.envs.episode import env_plant

    return [env_plant(plant, version) for plant in plants]


#: Bias speeds of the validation runs per environment version [rad/s] (None: the env's rule, 2π rad/s here).
#: On v2 the bias is a task dimension (the ``macro-speed`` suite), so the procedures also run at 200 and
#: 480 rpm, speeds no suite uses.
VALIDATION_BIASES_RAD_S: dict[int, tuple[float | None, ...]] = {1: (None,), 2: (None, 21.0, 50.0),
                                                              3: (None, 21.0, 50.0)}


def _row(key: str, value: float, make_controller: Any, plants: list[Any], version: int,
         drive_mode: str = "dual") -> dict[str, Any]:
    """One grid value: ``make_controller(plant)`` on every validation reference, plant and bias speed.

    The single drive has no bias speed: it runs each reference and plant once.
    """
    from ddhls_gym.studies.evaluate import env_id_of, run_case

    biases = VALIDATION_BIASES_RAD_S[version] if drive_mode == "dual" else (None,)
    runs = [run_case(make_controller(plant), reference=ref, plant=plant, seed=0, env_id=env_id_of(version),
                     env_kwargs=None if bias is None else {"bias_rad_s": bias}, drive_mode=drive_mode)
            for plant in plants for ref in VALIDATION_REFERENCES for bias in biases]
    rms = float(np.mean([r.metrics["rms_error_nm"] for r in runs]))
    terminated = any(r.metrics["terminated"] for r in runs)
    return {key: value, "mean_rms_error_nm": rms, "terminated": terminated,
            "admissible": (not terminated) and rms < 1000.0}


#: AACA's adaptation-rate grid (1/s at the reference error); the bandwidth is the PID's.
ADAPTATION_RATES = (0.0, 0.02, 0.05, 0.1, 0.2, 0.3, 0.5)


def _aaca(model: Any, drive_mode: str = "dual", **gains: Any) -> Any:
    """AACA designed on the nominal plant ``model`` (the first of the tuning plants), ``gains`` over its tuned ones."""
    from ddhls_gym.baselines.aaca import make_aaca

    return lambda plant: make_aaca(model, drive_mode=drive_mode, gains=gains)


def tune_aaca(rates: tuple[float, ...] = ADAPTATION_RATES, version: int = 2) -> tuple[float, list[dict[str, Any]]]:
    """The same rule for AACA's adaptation rate, on the nominal and the validation plant.

    Its linear part already has the PID's bandwidth; an adaptive loop must also survive a plant unlike
    its model, so every rate runs the validation references on both plants (AACA's model: the nominal one).
    """
    plants = _plants((None, VALIDATION_PLANT), version)
    rows = [_row("adaptation_rate", rate, _aaca(plants[0], adaptation_rate=rate), plants, version) for rate in rates]
    return _choose(rows, "adaptation_rate"), rows


#: The cogging-compensation rate grid (AACA+CC; 1/s at the reference error, relative to the cogging amplitude).
COGGING_RATES = (0.3, 1.0, 3.0, 10.0, 30.0, 100.0)


def tune_aaca_cogging(rates: tuple[float, ...] = COGGING_RATES, version: int = 2,
                      drive_mode: str = "dual") -> tuple[float, list[dict[str, Any]]]:
    """The same rule for AACA+CC's cogging-compensation rate (AACA's other gains as chosen).

    Per drive: the single drive's screw turns at the feed, so its cogging is a slow function of position, not the
    bias speed's periodic disturbance, and its rate is chosen on the single drive (``TunedConstants``'s
    ``cogging_rate_single``).
    """
    plants = _plants((None, VALIDATION_PLANT), version)
    rows = [_row("cogging_rate", rate, _aaca(plants[0], drive_mode, cogging_compensation=True, cogging_rate=rate),
                 plants, version, drive_mode) for rate in rates]
    return _choose(rows, "cogging_rate"), rows


#: AACA+CC's noise-gate margins (``AACAGains.cogging_gate_margin``; ``tune-aaca --cogging-gate``).
COGGING_GATE_MARGINS = (1.0, 1.5, 2.0, 3.0, 4.0, 8.0)


def tune_aaca_cogging_gate(margins: tuple[float, ...] = COGGING_GATE_MARGINS,
                           version: int = 2) -> tuple[float | None, list[dict[str, Any]]]:
    """The rule for AACA+CC's noise-gate margin at the generation's tuned cogging rate.

    Every margin runs the validation references as :func:`tune_aaca_cogging`'s rates do, and the slotless
    plant with ``HARM_SEEDS`` as :func:`tune_afc`'s gains do. A margin is admissible as a canceller's gain is
    (no termination, no limit cycle, at most ``DO_NO_HARM`` on the slotless plant); the chosen margin is the
    admissible one with the lowest mean RMS on the validation plants among those within half that allowance on
    the slotless plant (``1 + (DO_NO_HARM − 1) / 2``: one validation plant stands for every plant without
    cogging, and the ratio scatters by a few per cent between seeds). None if no margin qualifies.
    """
    plants = _plants((None, VALIDATION_PLANT), version)
    slotless = _slotless(version)
    aaca = _per_reference(_aaca(plants[0]), slotless, version)
    rows = [_harm_row("cogging_gate_margin", c, _aaca(plants[0], cogging_compensation=True, cogging_gate_margin=c),
                      plants, slotless, aaca, version) for c in margins]
    half = 1.0 + (DO_NO_HARM - 1.0) / 2.0
    qualified = [r for r in rows if r["admissible"] and r["slotless_ratio_to_aaca"] <= half]
    if not qualified:
        return None, rows
    return float(min(qualified, key=lambda r: r["mean_rms_error_nm"])["cogging_gate_margin"]), rows


#: The harmonic canceller's gain grid (a fraction of its ``HARMONIC_GAIN_N_M_S``).
AFC_GAINS = (0.125, 0.25, 0.5, 1.0, 2.0, 4.0)
#: A validation plant with nothing periodic to cancel: slotless motors, no ripple, calibrated current sensors
#: (keys the plant does not have are left out), with the validation plant's guide friction.
VALIDATION_SLOTLESS: dict[str, dict[str, Any]] = {
    **{motor: {"cogging_amplitude_n_m": 0.0, "ripple_fraction": 0.0, "current_offset_fraction": 0.0,
               "current_gain_mismatch": 0.0} for motor in ("screw_motor", "nut_motor")},
    "guide": {"coulomb": 6.4, "static": 8.0}}
#: The largest ratio of a canceller's mean RMS to AACA's on ``VALIDATION_SLOTLESS`` (do no harm).
DO_NO_HARM = 1.05


def _slotless(version: int) -> Any:
    """``VALIDATION_SLOTLESS`` on the version's plant (the keys it has)."""
    from ddhls_gym.envs.episode import env_plant

    base = env_plant(None, version)
    keep = {section: {k: v for k, v in values.items() if hasattr(getattr(base, section), k)}
            for section, values in VALIDATION_SLOTLESS.items()}
    return env_plant(keep, version)


#: Evaluation seeds of the do-no-harm runs (sensor noise): a quantised loop's error on a plant with nothing to
#: cancel varies by up to 12 % between seeds, more than the 5 % the condition allows.
HARM_SEEDS = (0, 1, 2)


def _per_reference(make: Any, plant: Any, version: int) -> np.ndarray:
    """Mean RMS [nm] over ``HARM_SEEDS`` on ``plant`` per validation reference and bias speed.

    One entry per (reference, bias speed), as a suite's case is one reference at one bias speed.
    """
    from ddhls_gym.studies.evaluate import env_id_of, run_case

    out = []
    for ref in VALIDATION_REFERENCES:
        for bias in VALIDATION_BIASES_RAD_S[version]:
            runs = [run_case(make(plant), reference=ref, plant=plant, seed=seed, env_id=env_id_of(version),
                             env_kwargs=None if bias is None else {"bias_rad_s": bias}) for seed in HARM_SEEDS]
            out.append(np.mean([r.metrics["rms_error_nm"] for r in runs]))
    return np.array(out)


def _harm_row(key: str, value: Any, make: Any, plants: list[Any], slotless: Any, aaca: np.ndarray,
              version: int) -> dict[str, Any]:
    """One setting's validation row (``make(plant)``) with the slotless plant's worst ratio to AACA (do no harm)."""
    row = _row(key, value, make, plants, version)
    row["slotless_ratio_to_aaca"] = float((_per_reference(make, slotless, version) / aaca).max())
    row["admissible"] = bool(row["admissible"] and row["slotless_ratio_to_aaca"] <= DO_NO_HARM)
    return row


def _afc_row(key: str, value: Any, afc: dict[str, Any], plants: list[Any], slotless: Any, aaca: np.ndarray,
             version: int) -> dict[str, Any]:
    """One canceller setting ``afc`` (AFCGains fields): :func:`_harm_row` of the canceller."""
    from ddhls_gym.baselines.afc import make_afc

    def make(plant: Any) -> Any:  # designed on the nominal plant, as AACA
        return make_afc(plants[0], afc=afc)
    return _harm_row(key, value, make, plants, slotless, aaca, version)


def tune_afc(gains: tuple[float, ...] = AFC_GAINS, version: int = 2) -> tuple[float, list[dict[str, Any]]]:
    """The rule for the harmonic canceller's gain (``aaca-afc``), with the do-no-harm condition (module docstring).

    Every gain runs the validation references on the nominal plant and the validation plant (seed 0), and on
    the slotless plant with ``HARM_SEEDS``, where its mean RMS on each reference at each bias speed may exceed
    AACA's by at most ``DO_NO_HARM``. The noise gate is the canceller's default (:func:`tune_afc_gate`).
    """
    plants = _plants((None, VALIDATION_PLANT), version)
    slotless = _slotless(version)
    aaca = _per_reference(_aaca(plants[0]), slotless, version)
    rows = [_afc_row("afc_gain", g, {"gain": g}, plants, slotless, aaca, version) for g in gains]
    return _choose(rows, "afc_gain"), rows


#: The noise gate's grid: margins c and warm-up time constants [s] (``ddhls_gym.task.noise_gate``).
GATE_MARGINS = (1.0, 2.0, 4.0, 8.0)
GATE_WARMUPS_S = (0.0, 0.3, 1.0)


def tune_afc_gate(margins: tuple[float, ...] = GATE_MARGINS, warmups_s: tuple[float, ...] = GATE_WARMUPS_S,
                  version: int = 2) -> tuple[tuple[float, float] | None, list[dict[str, Any]]]:
    """The rule for the canceller's noise gate: its margin and warm-up at the generation's tuned gain.

    Every (margin, warm-up) pair runs as :func:`tune_afc`'s gains do; the chosen pair is the admissible one (no
    termination, no limit cycle, at most ``DO_NO_HARM`` on the slotless plant) with the lowest mean RMS on the
    validation plants; None if no pair is admissible.
    """
    plants = _plants((None, VALIDATION_PLANT), version)
    slotless = _slotless(version)
    aaca = _per_reference(_aaca(plants[0]), slotless, version)
    rows = []
    for c in margins:
        for w in warmups_s:
            row = _afc_row("gate_margin", c, {"gate_margin": c, "gate_warmup_s": w}, plants, slotless, aaca, version)
            rows.append({**row, "gate_warmup_s": w})
    admissible = [r for r in rows if r["admissible"]]
    if not admissible:
        return None, rows
    best = min(admissible, key=lambda r: r["mean_rms_error_nm"])
    return (float(best["gate_margin"]), float(best["gate_warmup_s"])), rows


def tune_pid(bandwidths: tuple[float, ...] | None = None, version: int = 2) -> tuple[float, list[dict[str, Any]]]:
    """Run the procedure on environment version ``version``; return the chosen bandwidth [Hz] and one row each.

    ``bandwidths`` None takes the version's grid (:data:`BANDWIDTH_GRIDS_HZ`).
    """
    from ddhls_gym.baselines.pid import make_pid

    if bandwidths is None:
        bandwidths = BANDWIDTH_GRIDS_HZ[version]
    plants = _plants((None,), version)
    rows = [_row("bandwidth_hz", bw, lambda plant, bw=bw: make_pid(plant, bandwidth_hz=bw), plants, version)
            for bw in bandwidths]
    return _choose(rows, "bandwidth_hz"), rows
