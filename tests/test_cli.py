"""The command line: the main job runs and prints real figures; bench --quick writes positive finite keys."""

import json
import math

from ddhls_gym.cli import main


def test_simulate_prints_a_table_and_writes_json(tmp_path, capsys):
    out = tmp_path / "sim.json"
    assert main(["simulate", "--feeds", "1um_s", "--duration", "1.0", "--settle", "0.5", "--quiet",
                 "--json", str(out), "--plot", str(tmp_path / "sim.png")]) == 0
    text = capsys.readouterr().out
    assert "dual" in text and "single" in text
    data = json.loads(out.read_text())
    assert {r["drive_mode"] for r in data["runs"]} == {"dual", "single"}
    assert all(r["rms_error_nm"] > 0 and math.isfinite(r["rms_error_nm"]) for r in data["runs"])
    assert (tmp_path / "sim.png").stat().st_size > 1000


def test_bench_quick_json_keys_positive_and_finite(tmp_path):
    out = tmp_path / "bench.json"
    assert main(["bench", "--quick", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    for key in ("plant_steps_per_s", "single_plant_step_us", "plant_speedup_over_real_time_batch",
                "single_env_steps_per_s", "pendulum_steps_per_s", "vector_env_steps_per_s",
                "cartpole_vector_steps_per_s", "aaca_steps_per_s", "cold_start_s", "cold_start_first_ever_s",
                "vector_env_1024_peak_rss_mb", "residual_env_steps_per_s", "residual_vector_env_steps_per_s",
                "ppo_train_steps_per_s", "pendulum_ppo_train_steps_per_s", "ppo_train_vs_pendulum"):
        assert data[key] > 0 and math.isfinite(data[key])
    assert data["cpu_count"] >= 1 and data["cpu_model"]


def test_params_prints_toml_and_bad_plant_is_a_clean_error(tmp_path, capsys):
    assert main(["params"]) == 0
    assert "[guide]" in capsys.readouterr().out
    bad = tmp_path / "bad.toml"
    bad.write_text("[guide]\nsigma_0 = 1\n")
    assert main(["params", "--plant", str(bad)]) == 2
    assert "sigma_0" in capsys.readouterr().err


def test_identify_quick_writes_json_and_a_toml_aaca_reads(tmp_path, capsys):
    from baselines.aaca import AACAController
    from ddhls_gym.physics.config import load_plant_params

    js, toml = tmp_path / "id.json", tmp_path / "id.toml"
    assert main(["identify", "--quick", "--quiet", "--json", str(js), "--params-out", str(toml)]) == 0
    rows = json.loads(js.read_text())["parameters"]
    assert {"name", "true", "estimate", "relative_error"} <= set(rows[0])
    guide = next(r for r in rows if r["name"] == "guide.coulomb")
    assert abs(guide["relative_error"]) < 0.05
    AACAController(load_plant_params(toml))
    assert "guide.coulomb" in capsys.readouterr().out
