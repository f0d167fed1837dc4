"""Writing output files so that an interrupted or failing write never loses data.

Every file kfsem-csp writes (model files, pictures) goes through here: a
temporary file beside the target, flushed to disk, then renamed over it.
"""

from __future__ import annotations

import os
import stat
import uuid
from pathlib import Path

from ..errors import KfsemError

__all__ = ["write_bytes_atomically", "write_text_atomically"]


def _temporary_beside(target: Path) -> tuple[Path, int]:
    """A new, empty file in ``target``'s directory (mode from the umask, like open())."""
    for _ in range(100):
        temporary = target.with_name(f".{target.name}.{uuid.uuid4().hex[:12]}.tmp")
        try:
            return temporary, os.open(temporary, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        except FileExistsError:
            continue
    raise FileExistsError(f"no free temporary name beside '{target}'")


def _sync_directory(directory: Path) -> None:
    """Make the rename itself durable where the platform allows (best effort)."""
    try:
        fd = os.open(directory, os.O_RDONLY)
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
        temporary, fd = _temporary_beside(target)
        try:
            view = memoryview(data)
            while view:  # os.write may write less than asked
                view = view[os.write(fd, view):]
            os.fsync(fd)
        finally:
            os.close(fd)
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
    _sync_directory(target.parent)
