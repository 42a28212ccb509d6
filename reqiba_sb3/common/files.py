"""Atomic file writes: a failed or interrupted run never leaves a half-written file in place.

Every writer of the project (models, weights, datasets, CSV/Markdown tables, sweep results) goes
through :func:`atomic_path`: it writes to a temporary file next to the target, whose name keeps
the target's extension (``np.savez`` and ``model.save`` append one otherwise), then
``os.replace``-s it onto the target. A run killed while writing (SIGKILL, power loss) leaves only
that temporary file, named ``.<target>.<pid>-<8 hex digits>.tmp<suffix>``;
:func:`remove_stale_temporaries` removes those whose writing process is gone (``reqiba sweep`` and
``reqiba evaluate`` call it on their output directory before they write into it).
"""

from __future__ import annotations

import contextlib
import os
import re
import secrets
from collections.abc import Callable, Iterator
from pathlib import Path

from reqiba_sb3.common.errors import ReqibaFileError

#: Name of a temporary file of :func:`atomic_path`: dot, target name, writer's pid, random tag, ``.tmp``, suffix.
_TEMP_NAME = re.compile(r"^\.(?P<target>.+)\.(?P<pid>\d+)-[0-9a-f]{8}\.tmp(?P<suffix>\.[^.]*)?$")


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; when the body succeeds it replaces ``path``.

    The temporary file is created with ``os.open(..., 0o666)``, so the process umask applies to it
    exactly as to a file made by ``open(path, "w")`` (no umask is read or changed). If the body
    raises, the temporary file is removed and ``path`` is left untouched.

    :param path: the final file; its parent directory is created if needed.
    """
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = _create_temporary(out)
    try:
        yield tmp
        os.replace(tmp, out)
    except OSError as err:
        if err.filename is not None or err.errno is None:
            raise
        # "[Errno 27] File too large" from a write names no file: name the one being written
        raise type(err)(err.errno, err.strerror, str(out)) from None
    finally:
        if os.path.lexists(tmp):
            os.unlink(tmp)


def atomic_write(path: str | os.PathLike[str], write: Callable[[str], object]) -> Path:
    """Call ``write(tmp_path)`` to write the whole file, atomically (see :func:`atomic_path`).

    :return: ``path`` as a :class:`~pathlib.Path`.
    """
    with atomic_path(path) as tmp:
        write(str(tmp))
    return Path(path)


def write_bytes_atomic(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically."""
    return atomic_write(path, lambda tmp: Path(tmp).write_bytes(data))


def write_text_atomic(path: str | os.PathLike[str], text: str) -> Path:
    """Write UTF-8 ``text`` to ``path`` atomically."""
    return atomic_write(path, lambda tmp: Path(tmp).write_text(text, encoding="utf-8", newline=""))


def refuse_symlinks(root: str | os.PathLike[str], path: str | os.PathLike[str]) -> Path:
    """``path``, refused when it or a directory between ``root`` and it is a symbolic link, so that what is
    written under ``root`` stays under it (a link planted in a shared output directory would redirect the
    writes elsewhere).

    :param root: the output directory (itself may be a link: the user named it).
    :param path: a file to be written under ``root``.
    :raises ReqibaFileError: naming the link.
    """
    base, target = Path(root), Path(path)
    try:
        parts = target.relative_to(base).parts
    except ValueError:
        raise ReqibaFileError(f"{target} is not inside the output directory {base}") from None
    current = base
    for part in parts:
        current = current / part
        if current.is_symlink():
            raise ReqibaFileError(
                f"{current} is a symbolic link: files under {base} are written only through real directories "
                "(remove the link, or give another output directory)"
            )
    return target


def writable_dir(path: str | os.PathLike[str], what: str) -> Path:
    """Create the directory ``path`` (and its parents) if needed, or raise naming ``what`` (e.g. a
    command-line flag) when it cannot be written: checked before a long run, not after it.

    :param path: the directory.
    :param what: how the user gave it, for the message (e.g. ``"--out-dir"``).
    """
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise NotADirectoryError(f"{what} {out} is a file: allowed a directory (it is created if missing)")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise OSError(f"{what} {out}: cannot create the directory: {err.strerror or err}") from None
    if not os.access(out, os.W_OK):
        raise PermissionError(f"{what} {out}: the directory is not writable")
    return out


def remove_stale_temporaries(directory: str | os.PathLike[str], recursive: bool = True) -> list[Path]:
    """Remove the temporary files of :func:`atomic_path` in ``directory`` whose writing process no longer
    runs, i.e. those a killed run left behind.

    Files of running processes (including this one) are kept, so a concurrent writer is never disturbed.

    :param directory: the directory to clean (nothing happens if it does not exist).
    :param recursive: also clean its subdirectories.
    :return: the removed files.
    """
    root = Path(directory)
    if not root.is_dir():
        return []
    removed = []
    for candidate in (root.rglob if recursive else root.glob)(".*.tmp*"):
        match = _TEMP_NAME.match(candidate.name)
        if not match or (match["suffix"] or "") != Path(match["target"]).suffix or not candidate.is_file():
            continue
        if _process_exists(int(match["pid"])):
            continue
        with contextlib.suppress(FileNotFoundError):
            candidate.unlink()
            removed.append(candidate)
    return sorted(removed)


def _create_temporary(out: Path) -> Path:
    for _ in range(100):
        tmp = out.with_name(f".{out.name}.{os.getpid()}-{secrets.token_hex(4)}.tmp{out.suffix}")
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        except FileExistsError:
            continue
        os.close(fd)
        return tmp
    raise FileExistsError(f"could not create a temporary file beside {out}")


def _process_exists(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    except OverflowError:
        return False
    return True
