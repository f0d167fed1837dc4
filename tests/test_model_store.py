"""The model store: versions never overwritten, found again after a restart, names kept inside."""

from __future__ import annotations

import threading

import pytest

import kfsem_csp as kf


@pytest.fixture
def store(tmp_path) -> kf.ModelStore:
    return kf.ModelStore(tmp_path / "store")


def test_each_save_is_a_new_version_and_the_newest_loads_by_default(store, stacking):
    refined = stacking.answered(kf.questions(stacking)[0], False)
    first, second = store.save("stacking", stacking), store.save("stacking", refined)
    assert (first.version, second.version) == (1, 2)
    assert first.path.read_bytes() != second.path.read_bytes()
    assert store.versions("stacking") == [1, 2] and store.names() == ["stacking"]
    assert store.load("stacking") == refined
    assert store.load("stacking", 1) == stacking
    assert kf.load_model(first.path) == stacking  # plain model files


def test_a_restart_finds_every_version_and_ignores_a_cut_short_write(store, stacking):
    for _ in range(3):
        store.save("stacking", stacking)
    (store.root / "stacking" / ".v0004.json.0123456789ab.tmp").write_text("{", encoding="utf-8")
    (store.root / "notes.txt").write_text("not a model", encoding="utf-8")
    again = kf.ModelStore(store.root)
    assert again.names() == ["stacking"] and again.versions("stacking") == [1, 2, 3]
    assert again.save("stacking", stacking).version == 4


def test_writers_racing_for_one_name_each_get_their_own_version(store, stacking):
    saved, errors = [], []

    def save_some() -> None:
        try:
            saved.extend(store.save("stacking", stacking).version for _ in range(4))
        except Exception as error:  # noqa: BLE001 - the test reports any failure
            errors.append(error)

    threads = [threading.Thread(target=save_some) for _ in range(6)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert not errors
    assert sorted(saved) == list(range(1, 25)) == store.versions("stacking")


@pytest.mark.parametrize("name", ["", "../outside", "a/b", ".hidden", "-dash", "x" * 65,
                                  "stacking.json", "a b"])
def test_a_name_that_could_reach_outside_the_store_is_refused(store, stacking, name):
    with pytest.raises(kf.StoreError, match="no model name the store takes"):
        store.save(name, stacking)
    assert not any(store.root.iterdir())


def test_a_folder_linked_from_elsewhere_is_refused(store, stacking, tmp_path):
    (tmp_path / "elsewhere").mkdir()
    (store.root / "linked").symlink_to(tmp_path / "elsewhere")
    with pytest.raises(kf.StoreError, match="symbolic link"):
        store.save("linked", stacking)
    assert not any((tmp_path / "elsewhere").iterdir())


def test_a_missing_model_or_version_is_named_with_what_there_is(store, stacking):
    with pytest.raises(kf.StoreError, match="no model named 'serving'; it holds: none"):
        store.load("serving")
    store.save("stacking", stacking)
    with pytest.raises(kf.StoreError, match="has no version 7; its versions are 1"):
        store.load("stacking", 7)


def test_an_invalid_model_is_refused_before_anything_is_written(store, stacking):
    with pytest.raises(kf.ModelFileError):
        store.save("stacking", "not a model")  # type: ignore[arg-type]
    assert store.versions("stacking") == []
