"""A folder of task models kept in versions: every save is a new version, never an overwrite.

The store is a plain folder a person can read: one folder per model name, one model file
per version (``stacking/v0001.json``, ``stacking/v0002.json``, ...), each a complete
``kfsem.model/1`` file that :func:`~kfsem_csp.load_model` reads. A version is written to a
temporary file, flushed to disk and only then given its name, which the file system refuses
if it exists (:func:`~kfsem_csp.io.outputs.write_bytes_new`): two processes saving one name
at once get two versions, a save cut short leaves at most a hidden temporary file (ignored),
and a new :class:`ModelStore` on the same folder (a restart) finds every version there.

A name is 1-64 letters, digits, ``_`` or ``-``, starting with a letter or digit, so that no
name can reach outside the store (no ``/``, no ``..``, no hidden files).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from ..errors import KfsemError
from ..model.task_model import TaskModel
from .model_file import load_model, model_text
from .outputs import write_bytes_new

__all__ = ["MissingModelError", "ModelStore", "StoreError", "StoredVersion"]

_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_-]{0,63}")
_VERSION = re.compile(r"v(\d{4,})\.json")


class StoreError(KfsemError):
    """A model name the store refuses, or a version it does not hold."""


class MissingModelError(StoreError):
    """The store holds no model ``name``, or not its version ``version`` (None: none at all)."""

    def __init__(self, message: str, name: str, version: int | None = None) -> None:
        super().__init__(message)
        self.name, self.version = name, version


@dataclass(frozen=True)
class StoredVersion:
    """One saved version: the model's name, its version number (from 1) and its file."""

    name: str
    version: int
    path: Path


class ModelStore:
    """Task models kept on disk in versions under ``root`` (created if missing).

    Examples
    --------
    >>> store = ModelStore("models-store")                      # doctest: +SKIP
    >>> first = store.save("stacking", model)                   # doctest: +SKIP
    >>> store.save("stacking", model.answered(question, False))  # doctest: +SKIP
    StoredVersion(name='stacking', version=2, path=...)
    >>> store.load("stacking") == store.load("stacking", 2)     # doctest: +SKIP
    True
    """

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)
        try:
            self.root.mkdir(parents=True, exist_ok=True)
        except OSError as error:
            raise StoreError(f"cannot use '{self.root}' as a model store: "
                             f"{error.strerror or error}") from None

    def names(self) -> list[str]:
        """The names with at least one version, sorted."""
        return sorted(entry.name for entry in self.root.iterdir()
                      if _NAME.fullmatch(entry.name) and entry.is_dir()
                      and not entry.is_symlink() and self.versions(entry.name))

    def versions(self, name: str) -> list[int]:
        """The version numbers saved under ``name``, oldest first (empty when none)."""
        folder = self._folder(name)
        if not folder.is_dir():
            return []
        found = (_VERSION.fullmatch(entry.name) for entry in folder.iterdir())
        return sorted(int(match.group(1)) for match in found if match)

    def save(self, name: str, model: TaskModel) -> StoredVersion:
        """Save ``model`` as the next version of ``name``; nothing is ever overwritten.

        The model is validated completely first (as :func:`~kfsem_csp.save_model` does),
        so a version that is written can always be loaded.
        """
        folder = self._folder(name)
        data = model_text(model, folder / "vNNNN.json").encode("utf-8")
        try:
            folder.mkdir(exist_ok=True)
        except OSError as error:
            raise StoreError(f"cannot create '{folder}': {error.strerror or error}") from None
        version = max(self.versions(name), default=0) + 1
        while True:
            path = folder / _file_name(version)
            try:
                write_bytes_new(path, data)
            except FileExistsError:  # another writer took this number first
                version += 1
                continue
            return StoredVersion(name, version, path)

    def load(self, name: str, version: int | None = None) -> TaskModel:
        """Version ``version`` of ``name`` (the newest when None)."""
        return load_model(self.version(name, version).path)

    def version(self, name: str, version: int | None = None) -> StoredVersion:
        """Where version ``version`` of ``name`` is (the newest when None)."""
        saved = self.versions(name)
        if not saved:
            raise MissingModelError(f"the store '{self.root}' holds no model named {name!r}; it "
                                    f"holds: {', '.join(self.names()) or 'none'}", name)
        chosen = saved[-1] if version is None else version
        if chosen not in saved:
            raise MissingModelError(f"model {name!r} has no version {version!r}; its versions "
                                    f"are {', '.join(map(str, saved))}", name, version)
        return StoredVersion(name, chosen, self._folder(name) / _file_name(chosen))

    def _folder(self, name: str) -> Path:
        if not isinstance(name, str) or not _NAME.fullmatch(name):
            raise StoreError(f"{name!r} is no model name the store takes: give 1-64 letters, "
                             "digits, '_' or '-', starting with a letter or digit")
        folder = self.root / name
        if folder.is_symlink():
            raise StoreError(f"'{folder}' is a symbolic link; the store keeps its models in "
                             "its own folders only")
        return folder


def _file_name(version: int) -> str:
    return f"v{version:04d}.json"
