"""Atomic file writes: a failed or interrupted run never leaves a half-written file.

Every writer of the project (models, weights, datasets, CSV/Markdown tables, sweep results) goes
through :func:`atomic_path`: it writes to a temporary file next to the target, whose name keeps
the target's extension (``np.savez`` and ``model.save`` append one otherwise), then
``os.replace``-s it onto the target.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; when the body succeeds it replaces ``path``.

    The file gets the usual permissions (0o666 minus the umask, not mkstemp's 0o600). If the body
    raises, the temporary file is removed and ``path`` is left untouched.

    :param path: the final file; its parent directory is created if needed.
    """
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{out.name}.", suffix=f".tmp{out.suffix}", dir=out.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, out)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def atomic_write(path: str | os.PathLike[str], write: Callable[[str], object]) -> Path:
    """Call ``write(tmp_path)`` to write the whole file, atomically (see :func:`atomic_path`).

    :return: ``path`` as a :class:`~pathlib.Path`.
    """
    with atomic_path(path) as tmp:
        write(str(tmp))
    return Path(path)


def write_text_atomic(path: str | os.PathLike[str], text: str) -> Path:
    """Write UTF-8 ``text`` to ``path`` atomically."""
    return atomic_write(path, lambda tmp: Path(tmp).write_text(text, encoding="utf-8", newline=""))
