"""``ddhls-gym compare --full``: every track's shipped models at every level, and one leaderboard per level.

The tracks share their environment version, so each level is one
:func:`~ddhls_gym.agents.compare.run_compare` of every track's shipped models together
(:func:`~ddhls_gym.agents.compare.track_comparison` gives the level's suites and plant), written to
``OUT/<level>/``: the registered controllers and the bound run once per level, and each model records its track.
Each level's result is then its leaderboard, ``OUT/leaderboard-<level>.md`` (and ``.json``, and the performance
profile ``profile-<level>.png``); ``leaderboard --track`` takes one track out of it. A level already finished in
``OUT`` (its ``results.json`` valid) is kept, so an interrupted run goes on where it stopped.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from ddhls_gym.errors import ConfigError

__all__ = ["full_comparison"]


def _finished(directory: Path) -> bool:
    from ddhls_gym.studies.leaderboard import load_results

    try:
        load_results([directory])
    except ConfigError:
        return False
    return True


def full_comparison(out: str | Path, seeds: Sequence[int] = (0,), drive_mode: str = "dual",
                    workers: int | None = None, progress: bool = True) -> dict[str, Path]:
    """Run every track's models at every level into ``out``; return each level's leaderboard file.

    Raises
    ------
    ConfigError
        ``out`` is a file, or holds files other than a full comparison's.
    """
    from ddhls_gym.agents.compare import run_compare, track_comparison
    from ddhls_gym.atomic import write_json, write_text
    from ddhls_gym.studies.leaderboard import build_leaderboard, leaderboard_markdown, load_results, plot_profiles
    from ddhls_gym.task.tracks import level_names, track_names

    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {out}: a file, not a directory")
    known = set(level_names()) | {f"{stem}-{lv}{ext}" for lv in level_names()
                                  for stem, ext in (("leaderboard", ".md"), ("leaderboard", ".json"),
                                                    ("profile", ".png"))}
    foreign = sorted(p.name for p in out.iterdir() if p.name not in known) if out.is_dir() else []
    if foreign:
        raise ConfigError(f"--out {out}: holds {', '.join(foreign[:5])}, which compare --full does not write; give "
                          "a new, empty or earlier full comparison's directory")
    boards: dict[str, Path] = {}
    for level in level_names():
        target = out / level
        if not _finished(target):
            parts = [track_comparison(track, level) for track in track_names()]
            if len({part[2] for part in parts}) > 1:
                raise ConfigError("compare --full: the tracks run on different environment versions")
            suites, plant, version, _ = parts[0]  # the level's, on the tracks' one environment version
            models = [m for part in parts for m in part[3]]
            run_compare(suites, models, target, seeds=seeds, drive_mode=drive_mode, plant=plant, workers=workers,
                        progress=progress, version=version, level=level)
        board = build_leaderboard(load_results([target]))
        boards[level] = out / f"leaderboard-{level}.md"
        write_text(boards[level], leaderboard_markdown(board))
        write_json(out / f"leaderboard-{level}.json", board)
        plot_profiles(board, out / f"profile-{level}.png")
    return boards
