"""The Peterson et al. (2001) runner: records, reproducibility, summary, figure; the long
reproduction is marked slow."""

from __future__ import annotations

import pytest

from hierarl.experiments.peterson import (peterson_2001, peterson_2001_run, plot_peterson,
                                      summarize_peterson)

_SHORT = {"avoidance_steps": 1000, "following_steps": 1500, "block": 500, "window": 1}


def test_a_short_run_records_every_method_and_is_reproducible():
    run = peterson_2001_run(0, **_SHORT)
    assert set(run["methods"]) == {"scratch", "direct", "memory-guided"}
    for record in run["methods"].values():
        assert len(record["following"]) == 3 and all(0 <= f <= 1 for f in record["following"])
        assert 500 <= record["steps_to_criterion"] <= 1500
        assert record["censored"] == (record["steps_to_criterion"] == 1500
                                      and record["following"][-1] < 0.8)
    assert run == peterson_2001_run(0, **_SHORT)
    assert run != peterson_2001_run(1, **_SHORT)


def test_summary_and_figure(tmp_path):
    runs = [peterson_2001_run(s, **_SHORT) for s in (0, 1)]
    rows = summarize_peterson(runs)
    assert [r["method"] for r in rows] == ["scratch", "direct", "memory-guided"]
    for r in rows:
        assert r["steps_low"] <= r["steps_mean"] <= r["steps_high"]
        assert len(r["per_seed"]) == 2
    plot_peterson(runs, str(tmp_path / "curves.png"))
    assert (tmp_path / "curves.png").read_bytes().startswith(b"\x89PNG")


@pytest.mark.slow
def test_in_the_10_room_every_method_learns_wall_following_and_direct_transfer_does_not_fail():
    """The measured finding (experiments/README): the paper's failure of direct transfer does
    not reproduce once copied Q functions keep their tiling."""
    rows = {r["method"]: r for r in summarize_peterson(peterson_2001(seeds=5, jobs=2))}
    assert all(r["censored"] == 0 and r["final_following"] > 0.9 for r in rows.values())
    assert rows["direct"]["steps_mean"] <= rows["scratch"]["steps_mean"]


def test_the_named_configurations_and_a_bad_name():
    from hierarl.errors import SpecError
    from hierarl.experiments.peterson import PETERSON_CONFIGS

    assert {"room-10", "sparse-walls", "obstacle-field"} <= set(PETERSON_CONFIGS)
    assert [r["seed"] for r in peterson_2001(seeds=2, jobs=1, first_seed=7, **_SHORT)] == [7, 8]
    runs = peterson_2001(seeds=1, jobs=1, config="sparse-walls", **_SHORT)
    assert runs[0]["config"] == "sparse-walls" and runs[0]["size"] == 20.0
    assert runs[0]["criterion"] == PETERSON_CONFIGS["sparse-walls"]["criterion"]
    with pytest.raises(SpecError, match="room-10"):
        peterson_2001(seeds=1, config="room-20")
