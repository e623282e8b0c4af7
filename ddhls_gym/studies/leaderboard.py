"""``ddhls-gym leaderboard``: one table and one performance profile from any set of ``compare`` results.

Each input is a ``results.json`` (or a directory holding one) that validates against the shipped schema
(:mod:`ddhls_gym.studies.results_schema`), from this machine or another, from the shipped models or from models
trained elsewhere. Every entry of every file (a registered controller, or a group of residual models) becomes a
row per suite: its runs, IQM RMS, normalised score with its CI (0 = the reference controller, 1 = its bound) and
headroom, as the file's ``compare`` computed them. Files must agree on the environment version and drive mode
(their numbers are otherwise not comparable); rows are ordered by the normalised score on the headline group
(``low-speed+reversal+thermal`` where a file has it).

The plot is a performance profile (Agarwal et al. 2021): per entry, the fraction of its (run, case) pairs whose
normalised score is at least τ, over τ, computed from the per-case records and the file's bound.
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ddhls_gym.errors import ConfigError

__all__ = ["HEADLINE", "build_leaderboard", "entry_track", "leaderboard_markdown", "load_results", "plot_profiles"]

#: The group the rows are ordered by, where a file has it.
HEADLINE = "low-speed+reversal+thermal"


def load_results(paths: Sequence[str | os.PathLike[str]]) -> list[tuple[str, dict[str, Any]]]:
    """``(name, results)`` per input: a ``results.json`` or a directory holding one, validated.

    The name is the directory's name (a file's parent directory). Raises ``ConfigError`` naming a missing or
    invalid file, or files of different environment versions or drive modes.
    """
    from ddhls_gym.studies.results_schema import validate_results

    out = []
    for p in paths:
        path = Path(p)
        file = path / "results.json" if path.is_dir() else path
        if not file.is_file():
            raise ConfigError(f"--results {p}: no results.json there")
        try:
            data = json.loads(file.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ConfigError(f"--results {file}: not a readable JSON file ({exc})") from None
        validate_results(data, what=str(file))
        out.append((file.parent.name or str(file), data))
    if not out:
        raise ConfigError("--results: at least one results.json")
    keys = {(d["env_version"], d["drive_mode"]) for _, d in out}
    if len(keys) > 1:
        raise ConfigError(f"--results: files of different environment versions or drive modes {sorted(keys)}: "
                          "their numbers are not comparable")
    return out


def _entry_scores(data: dict[str, Any], entry: str, cases: list[str]) -> np.ndarray:
    """Per (run, case) normalised scores of one entry (runs: its models, or one run for a controller)."""
    from ddhls_gym.studies.score import case_matrix

    base = case_matrix(data["controllers"][data["reference_controller"]]["cases"], cases)
    bound = case_matrix(data["bound"]["cases"], cases)
    members = [c for label, c in data["controllers"].items()
               if label == entry or (c.get("group", c.get("algo")) == entry and c["kind"] in ("residual", "law"))]
    runs = np.stack([case_matrix(c["cases"], cases) for c in members])
    return (base[None, :] - runs) / (base - bound)[None, :]


def entry_track(data: dict[str, Any], entry: str) -> str | None:
    """The track of an entry of a ``results.json``: its models' (``controllers[*].track``), else None.

    A registered (model-based) controller belongs to no track: it is the reference every track is read against.
    """
    tracks = {c.get("track") for label, c in data["controllers"].items()
              if c["kind"] in ("residual", "law") and (label == entry or c.get("group", c.get("algo")) == entry)}
    return next(iter(tracks)) if len(tracks) == 1 else None


def _is_model_based(data: dict[str, Any], entry: str) -> bool:
    c = data["controllers"].get(entry)
    return c is not None and c["kind"] not in ("residual", "law")


def build_leaderboard(results: Sequence[tuple[str, dict[str, Any]]], track: str | None = None) -> dict[str, Any]:
    """The rows (every entry of every file, per suite) and each entry's headline scores for the profile.

    ``track``: only the entries of that track (:func:`entry_track`) and the registered controllers.
    """
    if track is not None:
        from ddhls_gym.task.tracks import get_track

        get_track(track)
    rows, profiles = [], {}
    for name, data in results:
        keep = {entry for entries in data["aggregates"].values() for entry in entries
                if track is None or _is_model_based(data, entry) or entry_track(data, entry) == track}
        for group, entries in data["aggregates"].items():
            for entry, st in entries.items():
                if entry not in keep:
                    continue
                rows.append({"submission": name, "entry": entry, "suite": group, "runs": st["n_seeds"],
                             "cases": st["n_cases"], "iqm_rms_nm": st["iqm_rms_nm"],
                             "normalized_score": st.get("normalized_score"),
                             "normalized_score_ci_low": st.get("normalized_score_ci_low"),
                             "normalized_score_ci_high": st.get("normalized_score_ci_high"),
                             "headroom_nm": st.get("headroom_nm"), "bound_rms_nm": st.get("bound_rms_nm"),
                             "track": entry_track(data, entry)})
        if data["bound"] is None:  # no bound, no per-case score
            continue
        headline = HEADLINE if HEADLINE in data["aggregates"] else next(iter(data["aggregates"]))
        suites = set(headline.split("+"))
        cases = list(dict.fromkeys(r["case"] for r in data["bound"]["cases"] if r["case"].split("/")[0] in suites))
        for entry in data["aggregates"][headline]:
            if entry in keep:
                profiles[f"{name}: {entry}"] = _entry_scores(data, entry, cases).ravel().tolist()

    order = {g: i for i, g in enumerate(dict.fromkeys([HEADLINE, *(r["suite"] for r in rows)]))}

    def key(r: dict[str, Any]) -> tuple[int, float]:  # the headline group first, then each suite; best first
        score = r["normalized_score"]
        return (order[r["suite"]], -(score if score is not None else -np.inf))

    rows.sort(key=key)
    return {"env_version": results[0][1]["env_version"], "drive_mode": results[0][1]["drive_mode"], "track": track,
            "submissions": [n for n, _ in results], "rows": rows, "profiles": profiles}


def leaderboard_markdown(board: dict[str, Any], suites: Sequence[str] | None = None) -> str:
    """The table: per suite (the headline group first), entries by normalised score; ``suites``: only those."""
    def fmt(x: Any, spec: str) -> str:
        return "—" if x is None else f"{x:{spec}}"

    track = f"track {board['track']} (its models and the registered controllers); " if board.get("track") else ""
    lines = [f"DDHLS-v{board['env_version']}, drive mode {board['drive_mode']}; {track}normalised score 0 = the "
             "reference controller, 1 = its disturbance-free bound (IQM over runs and cases, 95 % stratified-bootstrap "
             "CI, as each submission's `compare` computed it).", "",
             "| suite | rank | submission | entry | runs×cases | IQM RMS [nm] | normalised score [95 % CI] "
             "| headroom [nm] | bound [nm] |", "|---|---|---|---|---|---|---|---|---|"]
    rank: dict[str, int] = {}
    for r in board["rows"]:
        if suites is not None and r["suite"] not in suites:
            continue
        rank[r["suite"]] = rank.get(r["suite"], 0) + 1
        ci = (f"{fmt(r['normalized_score'], '.3f')} [{fmt(r['normalized_score_ci_low'], '.3f')}, "
              f"{fmt(r['normalized_score_ci_high'], '.3f')}]")
        lines.append(f"| {r['suite']} | {rank[r['suite']]} | {r['submission']} | {r['entry']} "
                     f"| {r['runs']}×{r['cases']} | {r['iqm_rms_nm']:.2f} | {ci} | {fmt(r['headroom_nm'], '.2f')} "
                     f"| {fmt(r['bound_rms_nm'], '.2f')} |")
    return "\n".join(lines) + "\n"


def plot_profiles(board: dict[str, Any], path: str | os.PathLike[str]) -> None:
    """The performance profile: fraction of (run, case) pairs with a normalised score of at least τ."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ddhls_gym.atomic import save_figure

    taus = np.linspace(0.0, 1.05, 211)
    fig, ax = plt.subplots(figsize=(7.0, 4.2))
    for label, scores in board["profiles"].items():
        values = np.asarray(scores)
        ax.plot(taus, [(values >= t).mean() for t in taus], lw=1.2, label=label)
    ax.set_xlabel("normalised score τ (0 = reference controller, 1 = bound)")
    ax.set_ylabel("fraction of runs × cases with score ≥ τ")
    ax.set_ylim(-0.02, 1.02)
    ax.legend(fontsize=6, loc="lower left")
    fig.tight_layout()
    save_figure(fig, str(path), dpi=110)
    plt.close(fig)
