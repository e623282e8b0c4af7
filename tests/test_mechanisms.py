"""The mechanism study: the delay costs the loop its bandwidth; the report holds every run."""

from __future__ import annotations

import math

from ddhls_gym.studies.mechanisms import DRIVE_TRAINS, ZERO_CROSSING, bandwidth_rows, run_study


def test_one_period_of_delay_makes_the_40_hz_loop_unstable_on_the_compliant_drive_train():
    """At 40 Hz the rigid and the undelayed compliant loops hold the table (single drive); with one period of
    computation delay the same gains lose it."""
    rows = {(r["drive_train"], r["drive_mode"]): r for r in
            bandwidth_rows(bandwidths_hz=(40,), feeds_m_s=(1e-6,), duration_s=1.5, settle_s=1.0)}
    assert rows[("rigid", "single")]["stable"] and rows[("rigid", "single")]["rms_error_nm"] < 5.0
    assert rows[("compliant", "single")]["stable"]
    assert not rows[("compliant+delay", "single")]["stable"]
    assert not rows[("compliant+delay", "dual")]["stable"]


def test_quick_study_reports_every_variant_in_both_drive_modes():
    report = run_study(quick=True)
    assert {(r["drive_train"], r["drive_mode"]) for r in report["achievable_bandwidth"]} == {
        (t, m) for t in DRIVE_TRAINS for m in ("dual", "single")}
    zc = report["zero_crossing"]
    assert {r["variant"] for r in zc} == set(ZERO_CROSSING)
    assert all(math.isfinite(r["start_max_abs_error_nm"]) and r["reversal_max_abs_error_nm"] > 0 for r in zc)
