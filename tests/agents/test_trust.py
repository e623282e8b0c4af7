"""Model directories from elsewhere cannot run code: a payload planted in any file that is read never runs.

Each payload is a pickle whose ``__reduce__`` creates a marker file. A positive control shows that every
planted payload is live (the unsafe reader, run on purpose, does create the marker); the package's own
loaders, the CLI's ``evaluate`` and ``compare`` then leave no marker and fail, where they fail, with one
clean typed error line.
"""

import base64
import contextlib
import io
import json
import pickle
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch

from ddhls_gym.agents.compare import pretrained_models, run_compare
from ddhls_gym.agents.model_files import ModelFileError, load_sb3_model
from ddhls_gym.agents.policy import ResidualPolicy
from ddhls_gym.cli import main

GENUINE = next(p for p in pretrained_models() if p.name == "ppo_seed0")


class Payload:
    """Unpickling this creates ``marker`` (what an attacker's code could do instead)."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (Path.touch, (self.marker,))


@pytest.fixture
def marker(tmp_path):
    return tmp_path / "payload-ran"


def _copy(tmp_path: Path, name: str = "model") -> Path:
    out = tmp_path / name
    shutil.copytree(GENUINE, out)
    return out


def _rewrite_zip_member(archive: Path, member: str, data: bytes) -> None:
    with zipfile.ZipFile(archive) as zf:
        entries = {i.filename: zf.read(i) for i in zf.infolist()}
    entries[member] = data
    with zipfile.ZipFile(archive, "w") as zf:
        for name, content in entries.items():
            zf.writestr(name, content)


def _plant_in_sb3_data(archive: Path, marker: Path) -> None:
    """A payload in the ``data`` entry, as sb3 stores its cloudpickled objects (base64 under ':serialized:')."""
    with zipfile.ZipFile(archive) as zf:
        data = json.loads(zf.read("data"))
    data["observation_space"][":serialized:"] = base64.b64encode(pickle.dumps(Payload(marker))).decode()
    _rewrite_zip_member(archive, "data", json.dumps(data).encode())


def _torch_payload(marker: Path) -> bytes:
    buf = io.BytesIO()
    torch.save({"mlp_extractor.policy_net.0.weight": Payload(marker)}, buf)
    return buf.getvalue()


def _plant(kind: str, model: Path, marker: Path) -> None:
    if kind == "policy.pth":
        (model / "policy.pth").write_bytes(_torch_payload(marker))
    elif kind == "model.zip:policy.pth":  # no policy.pth of its own: the archive's member is read
        (model / "policy.pth").unlink(missing_ok=True)
        _rewrite_zip_member(model / "model.zip", "policy.pth", _torch_payload(marker))
    elif kind == "normalization.npz":
        np.savez(model / "normalization.npz", mean=np.array([Payload(marker)], dtype=object),
                 var=np.ones(44), clip_obs=10.0, epsilon=1e-8, norm_obs=True)
    elif kind == "evaluations.npz":
        np.savez(model / "evaluations.npz", timesteps=np.array([Payload(marker)], dtype=object),
                 results=np.zeros((1, 1)))
    elif kind == "model.zip:data":
        _plant_in_sb3_data(model / "model.zip", marker)
    elif kind == "model.zip:pytorch_variables.pth":
        _rewrite_zip_member(model / "model.zip", "pytorch_variables.pth", _torch_payload(marker))
    else:  # pragma: no cover
        raise AssertionError(kind)


def _unsafe_read(kind: str, model: Path) -> None:
    """The reader a careless loader would use: runs the payload."""
    with contextlib.suppress(Exception):
        if kind == "policy.pth":
            torch.load(model / "policy.pth", weights_only=False)
        elif kind in ("model.zip:policy.pth", "model.zip:pytorch_variables.pth"):
            with zipfile.ZipFile(model / "model.zip") as zf:
                torch.load(io.BytesIO(zf.read(kind.split(":")[1])), weights_only=False)
        elif kind in ("normalization.npz", "evaluations.npz"):
            with np.load(model / kind, allow_pickle=True) as d:
                [d[k] for k in d.files]
        else:
            load_sb3_model(model, trust_pickled_code=True)


#: Planted where the safe loader must refuse the file, and where it must not read it at all.
REFUSED = ("policy.pth", "model.zip:policy.pth", "normalization.npz", "evaluations.npz")
IGNORED = ("model.zip:data", "model.zip:pytorch_variables.pth")


@pytest.fixture(scope="module")
def genuine_with_policy_pth(tmp_path_factory):
    """The shipped model with its weights extracted to ``policy.pth`` (the format ``train`` writes)."""
    root = tmp_path_factory.mktemp("genuine")
    model = root / "model"
    shutil.copytree(GENUINE, model)
    with zipfile.ZipFile(model / "model.zip") as zf:
        (model / "policy.pth").write_bytes(zf.read("policy.pth"))
    return model


@pytest.mark.parametrize("kind", REFUSED + IGNORED)
def test_every_planted_payload_is_live(kind, tmp_path, genuine_with_policy_pth):
    model = tmp_path / "m"
    shutil.copytree(genuine_with_policy_pth, model)
    marker = tmp_path / "ran"
    _plant(kind, model, marker)
    _unsafe_read(kind, model)
    assert marker.exists(), "the planted payload would not run even in an unsafe reader: the test proves nothing"


@pytest.mark.parametrize("kind", REFUSED)
def test_a_planted_file_is_refused_in_one_line_and_nothing_runs(kind, tmp_path, marker, genuine_with_policy_pth,
                                                               capsys):
    model = tmp_path / "m"
    shutil.copytree(genuine_with_policy_pth, model)
    _plant(kind, model, marker)
    if kind != "evaluations.npz":  # the learning curve is read by compare and the plots, not by the policy
        with pytest.raises(ModelFileError) as err:
            ResidualPolicy.load(model)
        assert "\n" not in str(err.value) and kind.split(":")[-1] in str(err.value)
    with pytest.raises(ModelFileError):
        run_compare(["micro-step"], [model], tmp_path / "cmp", progress=False, workers=1)
    assert not (tmp_path / "cmp").exists()
    csv = tmp_path / "ref.csv"
    csv.write_text("time_s,position_m\n0,0\n1.0,1e-7\n", encoding="utf-8")
    if kind != "evaluations.npz":
        assert main(["evaluate", "--controller", "residual", "--model", str(model), "--reference", str(csv),
                     "--quiet", "--json", str(tmp_path / "e.json")]) == 2
        line = capsys.readouterr().err.strip()
        assert line.startswith("ddhls-gym: error:") and "\n" not in line and kind.split(":")[-1] in line
        assert not (tmp_path / "e.json").exists()
    assert not marker.exists()


@pytest.mark.parametrize("kind", IGNORED)
def test_a_payload_in_sb3s_archive_is_never_read(kind, tmp_path, marker, capsys):
    """The shipped directory (weights only inside model.zip) with a payload in the archive's pickled entries:
    it loads, never runs the payload, and evaluates exactly as the genuine model."""
    model = _copy(tmp_path)
    _plant(kind, model, marker)
    csv = tmp_path / "ref.csv"
    csv.write_text("time_s,position_m\n0,0\n0.5,5e-8\n1.0,1e-7\n", encoding="utf-8")
    outs = []
    for name, directory in (("genuine", GENUINE), ("planted", model)):
        out = tmp_path / f"{name}.json"
        assert main(["evaluate", "--controller", "residual", "--model", str(directory), "--reference", str(csv),
                     "--quiet", "--json", str(out)]) == 0
        outs.append(json.loads(out.read_text())["cases"])
    assert outs[0] == outs[1]
    assert not marker.exists()


def test_the_sb3_archive_opens_only_on_an_explicit_opt_in(tmp_path, marker):
    model = _copy(tmp_path)
    _plant("model.zip:data", model, marker)
    with pytest.raises(ModelFileError, match="trust_pickled_code=True"):
        load_sb3_model(model)
    assert not marker.exists()


@pytest.mark.parametrize(("damage", "match"), [
    ("empty_zip", r"model\.zip: unreadable archive"),
    ("garbage_zip", r"model\.zip: unreadable archive"),
    ("truncated_zip", r"model\.zip: unreadable archive"),
    ("no_weights", r"no policy\.pth"),
    ("bad_json", r"malformed metadata"),
    ("json_list", r"a JSON object expected"),
    ("unknown_version", r"not a known DDHLSResidual version|trained for env"),
    ("residual_scale_text", r"residual_scale = 'big'"),
    ("npz_no_clip", r"no 'clip_obs' entry"),
    ("npz_short_mean", r"'mean' has dtype float64 and shape \(5,\)"),
    ("npz_negative_var", r"'var' has negative entries"),
    ("wrong_action_dim", r"action_dim 3"),
    ("weights_wrong_shape", r"has shape"),
    ("unknown_algo_no_actor", r"algo 'mystery' has no known sb3 actor layout"),
    ("sac_over_ppo_weights", r"the actor needs tensor 'actor\.mu\.weight'"),
    ("bad_actor_block", r"actor\.layers\[0\]"),
])
def test_a_damaged_model_directory_is_one_clean_error(damage, match, tmp_path, genuine_with_policy_pth):
    model = tmp_path / "m"
    shutil.copytree(genuine_with_policy_pth, model)
    meta = json.loads((model / "metadata.json").read_text())
    zip_damage = {"empty_zip": b"", "garbage_zip": b"not a zip at all",
                  "truncated_zip": (GENUINE / "model.zip").read_bytes()[:5000]}
    if damage in zip_damage:
        (model / "policy.pth").unlink()
        (model / "model.zip").write_bytes(zip_damage[damage])
    elif damage == "no_weights":
        (model / "policy.pth").unlink()
        (model / "model.zip").unlink()
    elif damage == "bad_json":
        (model / "metadata.json").write_text("{not json")
    elif damage == "json_list":
        (model / "metadata.json").write_text("[1, 2]")
    elif damage.startswith("npz_"):
        stats = dict(np.load(model / "normalization.npz"))
        if damage == "npz_no_clip":
            del stats["clip_obs"]
        elif damage == "npz_short_mean":
            stats["mean"] = np.zeros(5)
        else:
            stats["var"] = -np.ones(44)
        np.savez(model / "normalization.npz", **stats)
    elif damage == "weights_wrong_shape":
        state = torch.load(model / "policy.pth", weights_only=True)
        state["action_net.weight"] = torch.zeros(8, 63)
        torch.save(state, model / "policy.pth")
    else:
        meta.update({"unknown_version": {"env_id": "ddhls_gym/DDHLSResidual-v9"},
                     "wrong_action_dim": {"action_dim": 3},
                     "unknown_algo_no_actor": {"algo": "mystery"},
                     "sac_over_ppo_weights": {"algo": "sac"},
                     "bad_actor_block": {"actor": {"layers": ["softsign"]}}}.get(damage, {}))
        if damage == "residual_scale_text":
            meta["env_kwargs"]["residual_scale"] = "big"
        (model / "metadata.json").write_text(json.dumps(meta))
    with pytest.raises(ModelFileError, match=match) as err:
        ResidualPolicy.load(model)
    assert "\n" not in str(err.value)
    assert main(["evaluate", "--controller", "residual", "--model", str(model), "--suite", "micro-step",
                 "--quiet"]) == 2


def test_an_explicit_actor_block_loads_a_network_of_any_naming(tmp_path, genuine_with_policy_pth):
    """A trainer with its own tensor names writes an ``actor`` block: the same weights act the same."""
    model = tmp_path / "m"
    shutil.copytree(genuine_with_policy_pth, model)
    (model / "model.zip").unlink()
    state = torch.load(model / "policy.pth", weights_only=True)
    renamed = {"fc1.w": state["mlp_extractor.policy_net.0.weight"], "fc1.b": state["mlp_extractor.policy_net.0.bias"],
               "fc2.w": state["mlp_extractor.policy_net.2.weight"], "fc2.b": state["mlp_extractor.policy_net.2.bias"],
               "out.w": state["action_net.weight"], "out.b": state["action_net.bias"]}
    torch.save(renamed, model / "policy.pth")
    meta = json.loads((model / "metadata.json").read_text())
    meta["algo"] = "cleanrl_ppo"
    meta["actor"] = {"layers": [{"linear": {"weight": "fc1.w", "bias": "fc1.b"}}, "tanh",
                                {"linear": {"weight": "fc2.w", "bias": "fc2.b"}}, "tanh",
                                {"linear": {"weight": "out.w", "bias": "out.b"}}], "squash_output": False}
    (model / "metadata.json").write_text(json.dumps(meta))
    theirs, ours = ResidualPolicy.load(model), ResidualPolicy.load(GENUINE)
    obs = np.random.default_rng(0).normal(0, 2, (16, 44)).astype(np.float32)
    np.testing.assert_array_equal(theirs.act_batch(obs), ours.act_batch(obs))


def test_an_exported_sb3_model_acts_as_the_sb3_policy(tmp_path):
    """``export_sb3_model`` writes a directory any trainer's sb3 model can use: it loads and acts as sb3 predicts."""
    from ddhls_gym.agents.algorithms import build_model
    from ddhls_gym.agents.config import config_from_mapping, load_config
    from ddhls_gym.agents.model_files import export_sb3_model
    from ddhls_gym.agents.policy import observation_names_of
    from ddhls_gym.agents.train import make_training_env

    data = load_config(algo="ppo").to_mapping()
    data["n_envs"] = 2
    data["hyperparams"]["batch_size"] = 64  # a divisor of the rollout (2 x 32): no sb3 warning
    config = config_from_mapping(data)
    venv = make_training_env(config, seed=0)
    model = build_model(config, venv, seed=0)
    with torch.no_grad():  # a non-zero actor, so that the check is not a zero against a zero
        for p in model.policy.parameters():
            p.add_(0.05 * torch.randn_like(p))
    venv.obs_rms.mean[:] = np.linspace(-1, 1, venv.obs_rms.mean.size)
    export_sb3_model(model, tmp_path / "m", {"env_id": config.env_id,
                                             "observation_names": observation_names_of(config.env_kwargs),
                                             "action_dim": 8, "algo": "ppo", "env_kwargs": config.env_kwargs,
                                             "config": config.to_mapping()}, venv)
    assert not (tmp_path / "m" / "model.zip").exists()
    policy = ResidualPolicy.load(tmp_path / "m")
    obs = np.random.default_rng(1).normal(0, 2, (32, 44)).astype(np.float32)
    expected = model.predict(venv.normalize_obs(obs), deterministic=True)[0]
    np.testing.assert_allclose(policy.act_batch(obs), expected, rtol=0, atol=5e-6)
    venv.close()
