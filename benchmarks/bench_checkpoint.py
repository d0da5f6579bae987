"""What a checkpoint costs: a pickle of a whole run, with and without the memos it may leave out.

Run as `python benchmarks/bench_checkpoint.py [--trials N]` (about a minute at the default
1000 trials, most of it the run itself). One run of the paper's configuration
(`QSpec.utgoff_cohen_1998()`, Obtain, seed 0) is checkpointed four ways, each timed best of
`REPEATS` and sized, every ratio against (a) measured in this run:

(a) the run pickled with its memos (every `hierarl._transient.Transient` object written whole:
    the `MappedState` caches), uncompressed -- what `TrialRun.save` wrote before issue 15;
(b) pickled as `TrialRun.save` pickles it now, memos left out, uncompressed;
(c) (b) gzip-compressed at level 1, in memory;
(c') `TrialRun.save` itself: (c) written atomically to a file (fsynced, then renamed);
(d) for scale, the flat tabular Q-learner `FlatQ` after the same trials, saved as (c').

Targets (issue 15): (c') <= 50 ms and <= 0.5 MB after 1,000 faithful trials.
"""

from __future__ import annotations

import argparse
import copyreg
import gzip
import io
import pickle
import tempfile
import time
from pathlib import Path

import hierarl
from hierarl._transient import Transient
from hierarl.examples import obtain
from hierarl.experiments.trials import TrialRun
from hierarl.worlds import GripperBlock

from _timing import best_of, positive_int

SEED = 0
REPEATS = 5
TARGET_SECONDS = 0.050
TARGET_BYTES = 500_000


class _WithMemos(pickle.Pickler):
    """Pickles every `Transient` object whole, memos included (the checkpoint of before)."""

    def reducer_override(self, obj: object) -> object:
        if isinstance(obj, Transient):
            return copyreg.__newobj__, (type(obj),), dict(obj.__dict__)
        return NotImplemented


def _with_memos(run: TrialRun) -> bytes:
    buffer = io.BytesIO()
    _WithMemos(buffer, protocol=pickle.HIGHEST_PROTOCOL).dump(run)
    return buffer.getvalue()


def _packed(run: TrialRun) -> bytes:
    return gzip.compress(pickle.dumps(run, pickle.HIGHEST_PROTOCOL), compresslevel=1, mtime=0)


def _trained(factory: hierarl.AgentFactory, trials: int) -> TrialRun:
    run = TrialRun(GripperBlock(), factory, trials, seed=SEED)
    run.trials += 1  # not done: a checkpoint is of a run still going
    while len(run.records) < trials:
        run.step()
    return run


def _saved(run: TrialRun, path: Path) -> tuple[float, int]:
    seconds = best_of(lambda: run.save(path), REPEATS)
    return seconds, path.stat().st_size


def main(trials: int) -> None:
    t0 = time.perf_counter()
    world = GripperBlock()
    faithful = _trained(hierarl.HierarchicalQ(obtain(world), hierarl.QSpec.utgoff_cohen_1998()),
                        trials)
    flat = _trained(hierarl.FlatQ(alpha=1.0), trials)
    learning = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as tmp:
        rows = [
            ("(a) with memos, uncompressed (before)", best_of(lambda: _with_memos(faithful),
                                                              REPEATS), len(_with_memos(faithful))),
            ("(b) memos left out, uncompressed", best_of(
                lambda: pickle.dumps(faithful, pickle.HIGHEST_PROTOCOL), REPEATS),
             len(pickle.dumps(faithful, pickle.HIGHEST_PROTOCOL))),
            ("(c) b + gzip level 1, in memory", best_of(lambda: _packed(faithful), REPEATS),
             len(_packed(faithful))),
            ("(c') TrialRun.save (c, to a file)", *_saved(faithful, Path(tmp) / "c.pkl")),
            ("(d) flat Q's TrialRun.save", *_saved(flat, Path(tmp) / "d.pkl")),
        ]
        assert TrialRun.load(Path(tmp) / "c.pkl").records == faithful.records
    print(f"checkpoint of the faithful run after {trials} trials (seed {SEED}), best of "
          f"{REPEATS}; ratios against (a)")
    print(f"    {'checkpoint':<42}{'ms':>9}{'ratio':>8}{'bytes':>12}{'ratio':>8}")
    base_s, base_b = rows[0][1], rows[0][2]
    for label, seconds, size in rows:
        print(f"    {label:<42}{seconds * 1e3:>9.1f}{seconds / base_s:>8.3f}{size:>12,}"
              f"{size / base_b:>8.3f}")
    _, seconds, size = rows[3]
    verdict = "PASS" if seconds <= TARGET_SECONDS and size <= TARGET_BYTES else "MISS"
    print(f"    target (c') <= {TARGET_SECONDS * 1e3:.0f} ms and <= {TARGET_BYTES / 1e6:.1f} MB "
          f"(for 1000 trials): {verdict}")
    print(f"\nlearning {learning:.1f} s; total {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=positive_int, default=1000,
                        help="trials before the checkpoint (default 1000)")
    main(parser.parse_args().trials)
