"""``ddhls-gym compare --full``: every track at every level, and one leaderboard per level.

Each (track, level) is one :func:`~ddhls_gym.agents.compare.run_compare` of the track's shipped models at that
level (:func:`~ddhls_gym.agents.compare.track_comparison`), written to ``OUT/<track>/<level>/``; then each level's
results of every track are one leaderboard, ``OUT/leaderboard-<level>.md`` (and ``.json``, and the performance
profile ``profile-<level>.png``). A (track, level) already finished in ``OUT`` (its ``results.json`` valid) is
kept, so an interrupted run goes on where it stopped.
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
    """Run every track at every level into ``out``; return each level's leaderboard file.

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
    known = set(track_names()) | {f"{stem}-{lv}{ext}" for lv in level_names()
                                  for stem, ext in (("leaderboard", ".md"), ("leaderboard", ".json"),
                                                    ("profile", ".png"))}
    foreign = sorted(p.name for p in out.iterdir() if p.name not in known) if out.is_dir() else []
    if foreign:
        raise ConfigError(f"--out {out}: holds {', '.join(foreign[:5])}, which compare --full does not write; give "
                          "a new, empty or earlier full comparison's directory")
    boards: dict[str, Path] = {}
    for level in level_names():
        done, names = [], []
        for track in track_names():
            suites, plant, version, models = track_comparison(track, level)
            target = out / track / level
            if not _finished(target):
                run_compare(suites, models, target, seeds=seeds, drive_mode=drive_mode, plant=plant,
                            workers=workers, progress=progress, version=version, track=track, level=level)
            done.append(target)
            names.append(track)
        # each submission named by its track (the directories are all named by the level)
        board = build_leaderboard([(name, data) for name, (_, data) in zip(names, load_results(done), strict=True)])
        boards[level] = out / f"leaderboard-{level}.md"
        write_text(boards[level], leaderboard_markdown(board))
        write_json(out / f"leaderboard-{level}.json", board)
        plot_profiles(board, out / f"profile-{level}.png")
    return boards
