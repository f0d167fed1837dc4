"""Writing outputs so that an interrupted or failing write never loses data.

Every file kfsem-csp writes (model files, pictures, imported documents) goes
through here: a temporary file beside the target, flushed to disk, then renamed
over it. A new folder (a ROS 2 bag) is built inside a temporary folder beside
its target and renamed into place whole. A run killed half way leaves at most a
hidden ``.NAME.*.tmp`` beside the target, which never blocks a rerun and may be
deleted.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import stat
import tempfile
import uuid
from collections.abc import Iterator
from pathlib import Path

from ..errors import KfsemError

__all__ = ["new_folder_atomically", "refuse_existing", "write_bytes_atomically",
           "write_bytes_new", "write_text_atomically"]


def _temporary_beside(target: Path) -> tuple[Path, int]:
    """A new, empty file in ``target``'s directory (mode from the umask, like open())."""
    for _ in range(100):
        temporary = target.with_name(f".{target.name}.{uuid.uuid4().hex[:12]}.tmp")
        try:
            return temporary, os.open(temporary, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        except FileExistsError:
            continue
    raise FileExistsError(f"no free temporary name beside '{target}'")


def _written_beside(target: Path, data: bytes) -> Path:
    """A new temporary file beside ``target`` holding ``data``, flushed to disk."""
    temporary, fd = _temporary_beside(target)
    try:
        view = memoryview(data)
        while view:  # os.write may write less than asked
            view = view[os.write(fd, view):]
        os.fsync(fd)
    except OSError:
        os.close(fd)
        os.unlink(temporary)
        raise
    os.close(fd)
    return temporary


def write_bytes_new(path: str | Path, data: bytes) -> None:
    """Create ``path`` holding ``data`` whole, or fail: never over an existing file.

    ``data`` is flushed to a temporary file beside ``path`` first, which is then linked
    to ``path`` (``os.link`` refuses an existing name, so two writers racing for one name
    cannot both succeed) and removed.

    Raises
    ------
    FileExistsError
        When ``path`` exists (nothing was written).
    KfsemError
        When the file cannot be written otherwise.
    """
    target = Path(path)
    try:
        temporary = _written_beside(target, data)
    except OSError as error:
        raise KfsemError(f"cannot write '{path}': {error.strerror or error}") from None
    try:
        os.link(temporary, target)
    except FileExistsError:
        raise
    except OSError as error:
        raise KfsemError(f"cannot write '{path}': {error.strerror or error}") from None
    finally:
        os.unlink(temporary)
    _sync(target.parent)


def _sync(path: str | Path) -> None:
    """Flush a file, or a folder's entries (a rename), to disk where the platform allows
    (best effort)."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def write_text_atomically(path: str | Path, text: str) -> None:
    """Write ``text`` as UTF-8 with :func:`write_bytes_atomically`.

    The text is encoded first, so a lone surrogate fails before any file is touched.
    """
    try:
        data = text.encode("utf-8")
    except UnicodeEncodeError as error:
        raise KfsemError(f"cannot write '{path}': the text holds a character UTF-8 cannot "
                         f"store ({error.reason} at position {error.start})") from None
    write_bytes_atomically(path, data)


def write_bytes_atomically(path: str | Path, data: bytes) -> None:
    """Write ``data`` so that ``path`` holds the old content or the new, never a part.

    ``data`` is written to a new temporary file beside ``path``, flushed to
    disk (``fsync``) and renamed over ``path`` (``os.replace``). On any failure
    the existing file is untouched and the temporary file is removed. A
    symbolic link is written through; an existing file keeps its permissions.

    Raises
    ------
    KfsemError
        When the file cannot be written.
    """
    target = Path(os.path.realpath(path))
    temporary: Path | None = None
    try:
        temporary = _written_beside(target, data)
        if target.exists():
            os.chmod(temporary, stat.S_IMODE(target.stat().st_mode))
        os.replace(temporary, target)
        temporary = None
    except OSError as error:
        raise KfsemError(f"cannot write '{path}': {error.strerror or error}") from None
    finally:
        if temporary is not None:
            try:
                os.unlink(temporary)
            except OSError:
                pass
    _sync(target.parent)


def _sync_tree(folder: Path) -> None:
    """Flush every file and folder under ``folder`` to disk (best effort), deepest first."""
    for parent, _, files in os.walk(folder, topdown=False):
        for name in files:
            _sync(os.path.join(parent, name))
        _sync(parent)


def refuse_existing(path: str | os.PathLike[str]) -> None:
    """Raise a :class:`KfsemError` when ``path`` (or a link of that name) exists already."""
    if Path(path).exists() or Path(path).is_symlink():
        raise KfsemError(f"'{os.fspath(path)}' exists already; it is never overwritten. "
                         "Choose another path or remove it first")


@contextlib.contextmanager
def new_folder_atomically(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Build a new folder at ``path`` whole, or not at all.

    Yields a path, not yet created, inside a temporary folder beside ``path``
    and with ``path``'s name, for the caller to create and fill. When the block
    ends without an error, everything in it is flushed to disk and the folder is
    renamed to ``path``; on an error the temporary folder is removed and
    ``path`` is left as it was. An existing ``path`` (or a link of that name)
    is refused, before and again just before the rename: a folder is never
    overwritten.

    Raises
    ------
    KfsemError
        When ``path`` exists already or the folder cannot be written.
    """
    target = Path(os.path.abspath(path))
    refuse_existing(path)
    try:
        staging = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".tmp",
                                        dir=target.parent))
    except OSError as error:
        raise KfsemError(f"cannot write '{path}': {error.strerror or error}") from None
    try:
        built = staging / target.name
        yield built
        if not built.is_dir():
            raise KfsemError(f"cannot write '{path}': nothing was written")
        _sync_tree(built)
        refuse_existing(target)  # appeared while we wrote: still never overwritten
        os.rename(built, target)
    except OSError as error:
        raise KfsemError(f"cannot write '{path}': {error.strerror or error}") from None
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    _sync(target.parent)
