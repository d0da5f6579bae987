"""`hierarl status` / `hierarl report` say when a store was written with other package versions
than the installed ones (`store_problems` holds the line both print)."""

from __future__ import annotations

from hierarl.experiments import store as store_module
from hierarl.experiments.results import store_problems, version_drift
from hierarl.experiments.store import RunStore, RunWriter, package_versions, run_id

CONFIG = {"world": "gripper", "agent": {"name": "obtain"}, "trials": 1}


def _store(tmp_path) -> RunStore:
    rid = run_id(CONFIG, 0)
    with RunWriter(tmp_path, rid, CONFIG, 0) as writer:
        writer.write_trial({"trial": 0, "steps": 5, "success": True})
        writer.finish({"trials": 1})
    return RunStore(tmp_path)


def test_a_store_written_here_has_no_drift(tmp_path):
    store = _store(tmp_path)
    assert version_drift(store) == {}
    assert not any("package versions" in line for line in store_problems(store))


def test_other_installed_versions_are_named_with_the_pins_that_restore_them(tmp_path,
                                                                            monkeypatch):
    store = _store(tmp_path)
    written = package_versions()
    now = {**written, "numpy": "0.0.1", "scipy": "0.0.2"}
    monkeypatch.setattr(store_module, "package_versions", lambda: now)
    drift = version_drift(store)
    assert drift == {"numpy": ({written["numpy"]}, "0.0.1"),
                     "scipy": ({written["scipy"]}, "0.0.2")}
    [line] = [line for line in store_problems(store) if "package versions" in line]
    assert f"numpy {written['numpy']}, installed 0.0.1" in line
    assert f"pip install numpy=={written['numpy']} scipy=={written['scipy']}" in line
