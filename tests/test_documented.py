"""The tables the READMEs document are what their commands print at HEAD.

Each generated table (`tests/documented/make_documented.py`: its README, its command, how its
data are read and rendered) is stored as the data it is rendered from
(`tests/documented/<name>.json`) and marked in its README by `<!-- table: <name> -->` ...
`<!-- /table -->`. The fast tests render the stored data with the code the command prints the
table with and compare the README's block to it; the slow tests rerun each command and compare
what it measures to the stored data, wall-clock fields aside. When a change moves a table,
`python tests/documented/make_documented.py NAME` rewrites both.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from hierarl.extras import missing

sys.path.insert(0, str(Path(__file__).resolve().parent / "documented"))
from make_documented import (PENDING, ROOT, TABLES, readme_blocks,  # noqa: E402
                             without_wall_clock)

READMES = ("README.md", "experiments/README.md")


SHOWN = [(t, readme) for t in TABLES for readme in t.readmes]


@pytest.mark.parametrize("table, readme", SHOWN, ids=[f"{t.name}-{r}" for t, r in SHOWN])
def test_the_readme_block_is_the_stored_data_rendered(table, readme):
    if table.name in PENDING:
        assert not table.data_file.exists(), f"{table.name} has stored data: leave PENDING"
        pytest.skip(f"{table.name} is pending: {PENDING[table.name]}")
    block = readme_blocks((ROOT / readme).read_text()).get(table.name)
    assert block is not None, f"{readme} has no `<!-- table: {table.name} -->` block"
    assert block == table.render(table.stored()), (
        f"{readme}'s {table.name} table differs from its stored data; rerun "
        f"`python tests/documented/make_documented.py {table.name}`")


def test_every_marked_table_is_generated_or_pending_and_every_generated_table_is_marked():
    marked = {(name, readme) for readme in READMES
              for name in readme_blocks((ROOT / readme).read_text())}
    assert {(n, r) for n, r in marked if n not in PENDING} == \
        {(t.name, r) for t, r in SHOWN if t.name not in PENDING}
    assert {(t.name, r) for t, r in SHOWN} <= marked
    assert set(PENDING) <= {n for n, _ in marked}


def test_a_block_is_found_only_between_its_markers():
    text = ("x\n<!-- table: a -->\n| 1 |\n<!-- /table -->\n| 2 |\n"
            "<!-- table: b -->\n| 3 |\n| 4 |\n<!-- /table -->\n")
    assert readme_blocks(text) == {"a": "| 1 |", "b": "| 3 |\n| 4 |"}
    with pytest.raises(ValueError, match="twice"):
        readme_blocks(text + "<!-- table: a -->\n<!-- /table -->\n")


def test_wall_clock_fields_are_what_is_left_out():
    data = {"rows": [{"timing": {"per_trial_mean": 1.0}, "wall_seconds": 2.0, "costs": [3],
                      "steps_per_second": 4.0, "final": {"estimate": 1.07}}]}
    assert without_wall_clock(data) == {"rows": [{"costs": [3], "final": {"estimate": 1.07}}]}


@pytest.mark.slow
@pytest.mark.parametrize("table", [pytest.param(t, id=t.name, marks=pytest.mark.skipif(
    t.extra is not None and missing(t.extra) is not None,
    reason=f"the stored data were measured with the {t.extra} extra"))
    for t in TABLES if t.name not in PENDING])
def test_the_command_measures_the_stored_data_again(table, tmp_path):
    fresh = table.run(tmp_path / "out")
    assert without_wall_clock(fresh) == without_wall_clock(table.stored())


def _best_model_text(table: str, label: str) -> str:
    """A flow agent's best-model test reward as the flow tables render it, from stored data."""
    import json

    stored = json.loads((ROOT / "tests" / "documented" / f"{table}.json").read_text())
    r = stored["summary"]["agents"][label]["best_model"]["test_reward"]
    return f"{r['mean']:.1f} ± {r['sd']:.1f} [{r['low']:.1f}, {r['high']:.1f}]"


@pytest.mark.parametrize("row, table, labels", [
    ("| linear | 31.26", "flow-control-ppo-1m", ("ppo-linear-negative", "ppo-linear-positive")),
    ("| exponential | 32.96", "flow-control-ppo-1m",
     ("ppo-exponential-negative", "ppo-exponential-positive")),
    ("| Gaussian | 28.57", "flow-control-ppo-1m",
     ("ppo-gaussian-negative", "ppo-gaussian-positive")),
    ("| Gaussian negative | 13.32", "flow-control-ppo-shaping", ("ppo-gaussian-negative",)),
    ("| with continuity penalty |", "flow-control-ppo-shaping",
     ("ppo-gaussian-negative-continuity",)),
    ("| with belief reward |", "flow-control-ppo-shaping", ("ppo-gaussian-negative-belief",)),
    ("| with both |", "flow-control-ppo-shaping", ("ppo-gaussian-negative-both",)),
    ("| curiosity-driven |", "flow-control-ppo-shaping", ("ppo-gaussian-negative-curiosity",)),
    ("| (Table 3.2, 10 M) hyperbolic |", "flow-control-ppo-shaping", ("ppo-hyperbolic",)),
    ("| (Table 3.2, 10 M) displacement", "flow-control-ppo-shaping", ("ppo-displacement",)),
])
def test_the_thesis_beside_tables_quote_the_generated_tables(row, table, labels):
    """experiments/README.md sets the flow thesis's Tables 3.2 and 3.4 beside ours by hand;
    each of our cells there must be the generated table's number, from its stored data."""
    lines = [line for line in (ROOT / "experiments" / "README.md").read_text().splitlines()
             if line.startswith(row)]
    assert len(lines) == 1, row
    cells = [c.strip() for c in lines[0].strip("|").split("|")]
    assert cells[-len(labels):] == [_best_model_text(table, label) for label in labels]
