"""Where robolang keeps its files for the user (light: no numpy, importable at start-up).

``<user cache dir>/robolang`` (platformdirs; ``~/.cache/robolang`` without it) holds
``trajectories/`` (the trajectory cache, :mod:`robolang.control.cache`) and ``grammar/``
(the analysed grammar, :func:`robolang.lang.parser.build_lark`).
"""

from __future__ import annotations

from pathlib import Path


def user_cache_dir() -> Path:
    """The per-user cache directory of robolang."""
    try:
        from platformdirs import user_cache_dir as _user_cache_dir
        return Path(_user_cache_dir("robolang"))
    except ImportError:  # pragma: no cover - platformdirs is a dependency
        return Path.home() / ".cache" / "robolang"


def trajectory_cache_dir() -> Path:
    """The default directory of the trajectory cache."""
    return user_cache_dir() / "trajectories"


def grammar_cache_dir() -> Path:
    """Where the analysed grammar is kept between runs."""
    return user_cache_dir() / "grammar"
