"""kfsem_csp.io.outputs: atomic writes keep the old file on any failure and leave no temporary."""

import os
import stat

import pytest

from kfsem_csp import KfsemError
from kfsem_csp.io.outputs import (
    new_folder_atomically,
    write_bytes_atomically,
    write_text_atomically,
)

OLD = b"old content\n"
NEW = b'{\n "format": "new"\n}\n' * 1000  # long enough to be written in several pieces


@pytest.fixture
def existing(tmp_path):
    """An existing file, the only one in its folder."""
    path = tmp_path / "out.json"
    path.write_bytes(OLD)
    return path


def untouched(path):
    assert path.read_bytes() == OLD
    assert os.listdir(path.parent) == [path.name]  # no temporary file left behind


def test_a_write_replaces_the_file_whole(existing):
    write_bytes_atomically(existing, NEW)
    assert existing.read_bytes() == NEW
    assert os.listdir(existing.parent) == [existing.name]


def test_a_new_file_is_created(tmp_path):
    write_bytes_atomically(str(tmp_path / "new.bin"), b"\x00\xff")  # a str path too
    assert (tmp_path / "new.bin").read_bytes() == b"\x00\xff"
    assert os.listdir(tmp_path) == ["new.bin"]


def test_a_failure_in_the_middle_of_writing_leaves_the_old_file(existing, monkeypatch):
    real_write = os.write
    calls = []

    def write_half_then_fail(fd, data):
        if not calls:
            calls.append(fd)
            real_write(fd, bytes(data[: len(data) // 2]))
            raise OSError(28, "No space left on device")
        return real_write(fd, data)

    monkeypatch.setattr(os, "write", write_half_then_fail)
    with pytest.raises(KfsemError, match="cannot write '.*out.json': No space left on device"):
        write_bytes_atomically(existing, NEW)
    assert calls
    untouched(existing)


def test_short_writes_are_continued(existing, monkeypatch):
    real_write = os.write
    monkeypatch.setattr(os, "write", lambda fd, data: real_write(fd, bytes(data[:100])))
    write_bytes_atomically(existing, NEW)
    assert existing.read_bytes() == NEW


@pytest.mark.parametrize("step", ["fsync", "replace", "chmod"])
def test_a_failing_fsync_chmod_or_rename_leaves_the_old_file(existing, monkeypatch, step):
    def fail(*args, **kwargs):
        raise OSError(5, "Input/output error")

    monkeypatch.setattr(os, step, fail)
    with pytest.raises(KfsemError, match="Input/output error"):
        write_bytes_atomically(existing, NEW)
    monkeypatch.undo()
    untouched(existing)


def test_a_failing_directory_sync_after_the_rename_is_not_an_error(existing, monkeypatch):
    real_fsync = os.fsync
    synced = []

    def fsync(fd):
        synced.append(fd)
        if len(synced) == 2:  # the first is the file's, the second the folder's
            raise OSError(22, "Invalid argument")
        real_fsync(fd)

    monkeypatch.setattr(os, "fsync", fsync)
    write_bytes_atomically(existing, NEW)
    assert len(synced) == 2 and existing.read_bytes() == NEW


def test_a_write_keeps_the_permissions_of_the_file_it_replaces(existing):
    existing.chmod(0o640)
    write_bytes_atomically(existing, NEW)
    assert stat.S_IMODE(existing.stat().st_mode) == 0o640
    assert existing.read_bytes() == NEW


def test_a_symbolic_link_is_written_through(existing):
    link = existing.parent / "link.json"
    link.symlink_to(existing)
    write_text_atomically(link, "again\n")
    assert link.is_symlink() and existing.read_text(encoding="utf-8") == "again\n"
    assert sorted(os.listdir(existing.parent)) == ["link.json", "out.json"]


def test_text_is_written_as_utf8(tmp_path):
    target = tmp_path / "out.txt"
    write_text_atomically(target, "héllo\n")
    assert target.read_bytes() == "héllo\n".encode()


def test_text_utf8_cannot_store_is_refused_before_any_file_is_touched(existing, monkeypatch):
    opened = []
    monkeypatch.setattr(os, "open", lambda *args, **kwargs: opened.append(args))
    with pytest.raises(KfsemError, match=r"cannot write .*UTF-8 cannot store \(surrogates not "
                                         r"allowed at position 4\)"):
        write_text_atomically(existing, "bad \ud800")
    monkeypatch.undo()
    assert opened == []
    untouched(existing)


def test_a_target_that_cannot_be_a_file_is_an_error(tmp_path):
    with pytest.raises(KfsemError, match="cannot write '.*dir.txt'"):
        write_text_atomically(tmp_path / "no" / "such" / "dir.txt", "x")
    (tmp_path / "folder").mkdir()
    with pytest.raises(KfsemError, match="cannot write '.*folder'"):
        write_bytes_atomically(tmp_path / "folder", b"x")
    assert os.listdir(tmp_path) == ["folder"] and os.listdir(tmp_path / "folder") == []


def _fill(folder):
    folder.mkdir()
    (folder / "data.bin").write_bytes(NEW)


def test_a_new_folder_appears_whole_with_its_own_name(tmp_path):
    with new_folder_atomically(tmp_path / "bag") as building:
        assert building.name == "bag" and not (tmp_path / "bag").exists()
        _fill(building)
        assert not (tmp_path / "bag").exists()  # not there until it is complete
    assert os.listdir(tmp_path) == ["bag"] and (tmp_path / "bag" / "data.bin").read_bytes() == NEW


def test_a_failing_folder_write_leaves_nothing(tmp_path):
    with pytest.raises(RuntimeError), new_folder_atomically(tmp_path / "bag") as building:
        _fill(building)
        raise RuntimeError("the writer failed half way")
    assert os.listdir(tmp_path) == []


def test_a_folder_is_never_overwritten(tmp_path):
    (tmp_path / "bag").mkdir()
    with pytest.raises(KfsemError, match="'.*bag' exists already; it is never overwritten"):
        with new_folder_atomically(tmp_path / "bag"):
            pass
    with pytest.raises(KfsemError, match="exists already"):  # one that appears meanwhile
        with new_folder_atomically(tmp_path / "late") as building:
            _fill(building)
            (tmp_path / "late").mkdir()
    assert sorted(os.listdir(tmp_path)) == ["bag", "late"] and os.listdir(tmp_path / "late") == []


def test_a_folder_block_that_writes_nothing_is_an_error(tmp_path):
    with pytest.raises(KfsemError, match="nothing was written"):
        with new_folder_atomically(tmp_path / "bag"):
            pass
    assert os.listdir(tmp_path) == []
