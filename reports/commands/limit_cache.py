"""A cache on disk of the tolerance table's limits that ``verify`` prints as advice.

The advice beside a measured defect is the limit ``cornercal tolerance`` prints for the same
leg, band, budget and rays/λ (issue 19: the two commands never disagree). The flatness limit
alone is a search over the shape family and 299 random realizations: minutes of solves. A
manufacturer's CI verifies many parts of one drawing, so the limit is computed once and kept.

- Where: ``$CORNERCAL_CACHE_DIR``, else ``$XDG_CACHE_HOME/cornercal``, else
  ``~/.cache/cornercal``; one JSON file per limit, ``limit-<sha256 of its key>.json``.
- The key holds every input of the limit and a fingerprint of the code that computes it (the
  ``.py`` sources of geometry, rcs_solver and validation): a changed solver is a new key, so a
  stale limit is never read back.
- Files are written through a temporary beside them and renamed (never half-written), and the
  cache only ever writes its own ``limit-*.json`` names. A file that cannot be read back (edited
  or cut short) is recomputed; a folder that cannot be written leaves the limit uncached.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path

_PACKAGES = ("geometry", "rcs_solver", "validation")


def cache_dir() -> Path:
    """The cache folder (not created here)."""
    if os.environ.get("CORNERCAL_CACHE_DIR"):
        return Path(os.environ["CORNERCAL_CACHE_DIR"]).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base).expanduser() / "cornercal"


def code_fingerprint() -> str:
    """sha256 of the sources that compute a limit (file names and contents, sorted)."""
    import importlib.util

    h = hashlib.sha256()
    for name in _PACKAGES:
        spec = importlib.util.find_spec(name)
        if spec is None or not spec.submodule_search_locations:
            continue
        root = Path(next(iter(spec.submodule_search_locations)))
        for path in sorted(root.rglob("*.py")):
            h.update(str(path.relative_to(root.parent)).encode())
            h.update(path.read_bytes())
    return h.hexdigest()


def _plain(value):
    """JSON-ready copy: numpy scalars and arrays as Python numbers and lists."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if hasattr(value, "tolist"):
        return value.tolist()
    return value


def cached(key: dict, compute: Callable[[], dict | None]) -> tuple[dict | None, str]:
    """``compute()``'s result for ``key``, from the cache when there; returns (result, how):
    how is ``"cache"`` (read back), ``"computed"`` (and stored) or ``"computed, not cached"``."""
    full = {"code": code_fingerprint(), **_plain(key)}
    digest = hashlib.sha256(json.dumps(full, sort_keys=True).encode()).hexdigest()
    folder = cache_dir()
    path = folder / f"limit-{digest}.json"
    try:
        stored = json.loads(path.read_text(encoding="utf-8"))
        if stored.get("key") == full:
            return stored["value"], "cache"
    except (OSError, ValueError, KeyError, AttributeError):
        pass
    value = compute()
    if value is None:
        return None, "computed, not cached"
    value = _plain(value)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=".limit-", suffix=".tmp", dir=folder)
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as fh:
                json.dump({"key": full, "value": value}, fh)
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
    except OSError:
        return value, "computed, not cached"
    return value, "computed"
