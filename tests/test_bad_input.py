"""Every bad input is refused before any work: one line naming what is wrong, exit code 2, no
traceback, nothing written (the command line); a `HierarlError` naming the argument (the API).

The cases are families of the mistakes users make -- a flag out of range, a name misspelt, a
file that is not a spec, a spec with a wrong field, an agent for another world, a directory
that cannot be written -- crossed with the commands that take them, so a new command or a new
field meets the same checks. `{d}` in an argument is the test's scratch directory, `{out}` the
directory the command is told to write (which must not exist afterwards).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

import hierarl as hr
from hierarl.cli import app
from hierarl.errors import HierarlError
from hierarl.experiments.spec import ExperimentSpec, load_spec

EXPERIMENTS = Path(__file__).resolve().parents[1] / "experiments"

SMALL = """
name = "small"
trials = 5
seeds = 1
[world]
kind = "gripper"
[agents.q]
kind = "hierarchy"
name = "obtain"
"""


def _spec_with(**fields) -> str:
    """SMALL with top-level fields replaced (TOML values as text)."""
    lines = [f"{k} = {v}" for k, v in fields.items()]
    body = "\n".join(line for line in SMALL.strip().splitlines()
                     if line.split(" = ")[0] not in fields or line.startswith("["))
    head, sep, rest = body.partition("[world]")
    return "\n".join(lines) + "\n" + head + sep + rest


FILES = {
    "small.toml": SMALL,
    "binary.toml": b"\x00\xff\xfe\x01 not text",
    "invalid.toml": "name = \n[[[",
    "empty.toml": "",
    "unknown_field.toml": SMALL + "\nbogus = 1\n",
    "unknown_world.toml": SMALL.replace('kind = "gripper"', 'kind = "mars"'),
    "world_typo.toml": SMALL.replace('kind = "gripper"', 'kind = "griper"'),
    "unknown_agent_kind.toml": SMALL.replace('kind = "hierarchy"', 'kind = "oracle"'),
    "unknown_hierarchy.toml": SMALL.replace('name = "obtain"', 'name = "obtian"'),
    "unknown_preset.toml": SMALL + 'preset = "best"\n',
    "agent_for_another_world.toml": SMALL.replace('kind = "gripper"', 'kind = "navigation"'),
    "trials_zero.toml": _spec_with(trials=0),
    "trials_text.toml": _spec_with(trials='"many"'),
    "seeds_zero.toml": _spec_with(seeds=0),
    "seeds_huge.toml": _spec_with(seeds=10**9),
    "seed_negative.toml": _spec_with(seed=-1),
    "block_zero.toml": _spec_with(block=0),
    "max_steps_negative.toml": _spec_with(max_steps=-1),
    "no_agents.toml": 'name = "x"\n[world]\nkind = "gripper"\n',
    "no_name.toml": SMALL.replace('name = "small"', ""),
    "unknown_procedure.toml": 'procedure = "curricullum"\n' + SMALL,
    "procedure_number.toml": "procedure = 3\n" + SMALL,
    "sweep_unknown.toml": SMALL + '[sweep]\n"agents.q.spec.alhpa" = [0.1]\n',
    "sweep_empty.toml": SMALL + '[sweep]\n"agents.q.spec.alpha" = []\n',
    "sweep_bad_value.toml": SMALL + '[sweep]\n"agents.q.spec.alpha" = [2.0]\n',
    "sweep_huge.toml": SMALL + '[sweep]\n"trials" = [' + ", ".join(map(str, range(1, 401)))
    + ']\n"max_steps" = [' + ", ".join(map(str, range(1, 401))) + "]\n",
    "change_late.toml": SMALL + '[change]\nname = "c"\nat = 5\n',
    "change_unknown_hierarchy.toml": SMALL + '[change]\nname = "c"\nat = 2\nhierarchy = "x"\n',
    "evaluate_zero.toml": SMALL + "[evaluate]\nevery = 0\n",
    "change_goal_out_of_bounds.toml": SMALL.replace("trials = 5", "trials = 9")
    + '[change]\nname = "c"\nat = 2\ngoal = { block_elevation = 99 }\n',
    "change_goal_unknown_variable.toml": SMALL.replace("trials = 5", "trials = 9")
    + '[change]\nname = "c"\nat = 2\ngoal = { altitude = 3 }\n',
    "alpha_out_of_range.toml": SMALL + "[agents.q.spec]\nalpha = 7.0\n",
    "gamma_text.toml": SMALL + '[agents.q.spec]\ngamma = "high"\n',
    "planner_mode.toml": SMALL + '[agents.p]\nkind = "planner"\nmode = "psychic"\n',
    "curriculum_no_stages.toml": 'procedure = "curriculum"\nname = "c"\n[curricula]\nnone = []\n',
    "curriculum_bad_field.toml": 'procedure = "curriculum"\nname = "c"\nbudget = 0\n',
    "curriculum_seeds.toml": 'procedure = "curriculum"\nname = "c"\nseeds = 0\n',
    "transfer_bad_field.toml": 'procedure = "continuing-transfer"\nname = "p"\ncriterion = 5\n',
    "shaping_bad_field.toml": 'procedure = "shaping-transfer"\nname = "k"\nseeds = -3\n',
    "flow_bad_field.toml": 'procedure = "flow-shapes"\nname = "f"\nbudgets = "all"\n',
    "agent_syntax_error.py": "def build(world:\n    pass\n",
    "agent_wrong_signature.py": "def build():\n    return None\n",
    "agent_raises_on_import.py": "raise RuntimeError('broken at import')\n",
    "afile": "not a directory\n",
}

BAD_SPECS = sorted(name for name in FILES if name.endswith(".toml") and name != "small.toml")

CASES: list[tuple[str, list[str], str]] = [
    # -- trials: flags out of range, names misspelt, files that are not agents
    *(("trials " + flag, ["trials", "gripper", flag, value, "--out", "{out}"], flag)
      for flag, value in [("--seed", "-1"), ("--trials", "0"), ("--trials", "-5"),
                          ("--trials", "many"), ("--max-steps", "0"), ("--block", "0"),
                          ("--checkpoint-every", "0"), ("--spec", "best"),
                          ("--checkpoint-seconds", "-1"), ("--checkpoint-seconds", "nan"),
                          ("--executor", "sideways"), ("--seed", "1.5")]),
    *(("trials world " + w, ["trials", w, "--out", "{out}"], "gripper")
      for w in ["mars", "griper", "GRIPPER", "", "navigaton", "arm2", "rod rod"]),
    *(("trials agent " + a, ["trials", "gripper", "--agent", a, "--out", "{out}"], a)
      for a in ["obtian", "planner:psychic", "sb3:BOGUS", "flat:x", "nothing",
                "{d}/missing.py:build", "{d}/agent_syntax_error.py:build",
                "{d}/agent_wrong_signature.py:build", "{d}/agent_raises_on_import.py:build",
                "{d}/small.toml:build", "json:nothing_here", "no_such_module_x:build"]),
    ("trials agent for another world", ["trials", "navigation", "--agent", "obtain", "--out",
                                        "{out}"], "Navigation"),
    ("trials planner on a continuous world", ["trials", "navigation", "--agent",
                                              "planner:declared", "--out", "{out}"], "planner"),
    ("trials spec for a non-hierarchy", ["trials", "gripper", "--agent", "flat", "--spec",
                                         "utgoff-cohen-1998", "--out", "{out}"], "--spec"),
    ("trials executor for a non-hierarchy", ["trials", "gripper", "--agent", "flat",
                                             "--executor", "stepwise", "--out", "{out}"],
     "--executor"),
    ("trials out is a file", ["trials", "gripper", "--trials", "2", "--out", "{d}/afile"],
     "afile"),
    ("trials out below a file", ["trials", "gripper", "--trials", "2", "--out",
                                 "{d}/afile/below"], "afile"),
    ("trials unknown flag", ["trials", "gripper", "--bogus"], "--bogus"),
    # -- plan and show
    ("plan seed", ["plan", "gripper", "--seed", "-1"], "--seed"),
    *(("plan world " + w, ["plan", w], "gripper") for w in ["mars", "griper", ""]),
    *(("plan goal " + g, ["plan", "gripper", "--goal", g], "--goal")
      for g in ["block_elevation", "=10", "block_elevation=high", "x==1"]),
    ("plan goal on an unknown variable", ["plan", "gripper", "--goal", "altitude=3"],
     "altitude"),
    ("plan table", ["plan", "gripper", "--table", "psychic"], "--table"),
    *(("show " + n, ["show", n], "obtain") for n in ["obtian", "nothing", ""]),
    ("show a planner", ["show", "planner:declared"], "not an activity hierarchy"),
    ("show on an unknown world", ["show", "obtain", "--world", "mars"], "mars"),
    ("show a missing file", ["show", "{d}/missing.py:build"], "missing.py"),
    # -- run: every bad spec file, and every bad flag
    *(("run " + name, ["run", "{d}/" + name, "--out", "{out}", "--backend", "sequential"],
       name.split(".")[0].split("_")[0]) for name in BAD_SPECS),
    ("run a missing spec", ["run", "{d}/missing.toml", "--out", "{out}"], "missing.toml"),
    ("run a directory", ["run", "{d}", "--out", "{out}"], "directory"),
    *(("run flag " + " ".join(f), ["run", "{d}/small.toml", "--out", "{out}", *f], f[0])
      for f in [("--backend", "spark"), ("--jobs", "0"), ("-j", "-2"), ("--seeds", "0"),
                ("--seeds", "many"), ("--block", "0"), ("--bogus",)]),
    ("run address for loky", ["run", "{d}/small.toml", "--out", "{out}", "--address",
                              "tcp://127.0.0.1:1"], "--address"),
    ("run address for sequential", ["run", "{d}/small.toml", "--out", "{out}", "--backend",
                                    "sequential", "--address", "tcp://127.0.0.1:1"],
     "--address"),
    ("run block for another procedure", ["run", str(EXPERIMENTS / "curriculum_arm.toml"),
                                         "--out", "{out}", "--block", "5"], "--block"),
    *(("run set " + s, ["run", "{d}/small.toml", "--out", "{out}", "--set", s], needle)
      for s, needle in [("trials", "trials"), ("=3", "=3"), ("trials=0", "trials"),
                        ("agents.q.spec.alpha=2", "alpha"), ("agents.q.kind=oracle", "oracle"),
                        ("world.kind=mars", "mars"), ("procedure=nope", "nope"),
                        ("seeds=100000", "seeds")]),
    ("run out is a file", ["run", "{d}/small.toml", "--out", "{d}/afile"], "afile"),
    ("run out below a file", ["run", "{d}/small.toml", "--out", "{d}/afile/x"], "afile"),
    # -- compare: the same mistakes where a comparison runs
    *(("compare " + name, ["compare", "{d}/" + name, "--out", "{out}"], "")
      for name in ["binary.toml", "invalid.toml", "unknown_field.toml", "missing.toml"]),
    *(("compare set " + s, ["compare", "--out", "{out}", "--set", s], needle)
      for s, needle in [("seeds=0", "seeds"), ("trials=0", "trials"), ("block=0", "block"),
                        ("world.kind=mars", "mars"), ("bogus=1", "bogus")]),
    *(("compare flag " + " ".join(f), ["compare", "--out", "{out}", *f], f[0])
      for f in [("--backend", "spark"), ("--jobs", "0"), ("--seeds", "0"),
                ("--address", "tcp://127.0.0.1:1")]),
    ("compare out is a file", ["compare", "--out", "{d}/afile"], "afile"),
    # -- status, report and schema: directories that are not stores
    *((f"{cmd} {what}", [cmd, path], needle)
      for cmd in ("status", "report")
      for what, path, needle in [("a file", "{d}/afile", "afile"),
                                 ("a missing directory", "{d}/nowhere", "nowhere"),
                                 ("an empty directory", "{d}/empty_dir", "empty_dir"),
                                 ("a damaged manifest", "{d}/damaged_manifest", "manifest")]),
    ("report a damaged comparison", ["report", "{d}/damaged_comparison"], "comparison.json"),
    *(("schema " + p, ["schema", "--procedure", p], "curriculum")
      for p in ["curricullum", "", "Trials", "procedures"]),
]


@pytest.fixture(scope="module")
def scratch(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("bad-input")
    for name, content in FILES.items():
        (d / name).write_bytes(content if isinstance(content, bytes) else content.encode())
    (d / "empty_dir").mkdir()
    (d / "damaged_manifest").mkdir()
    (d / "damaged_manifest" / "manifest.json").write_text("{ not json")
    (d / "damaged_comparison").mkdir()
    (d / "damaged_comparison" / "comparison.json").write_text('{"schema": 99}')
    return d


def test_the_suite_covers_at_least_150_cases_across_every_command():
    assert len(CASES) + len(API_CASES) >= 150
    assert {args[0] for _, args, _ in CASES} >= {"trials", "run", "compare", "plan", "show",
                                                  "status", "report", "schema"}


@pytest.mark.parametrize("args, needle", [(a, n) for _, a, n in CASES],
                         ids=[name for name, _, _ in CASES])
def test_bad_input_is_one_line_exit_2_and_nothing_written(scratch, tmp_path, args, needle):
    out = tmp_path / "out"
    before = sorted(p.name for p in scratch.iterdir())
    argv = [a.replace("{d}", str(scratch)).replace("{out}", str(out)) for a in args]
    result = CliRunner().invoke(app, argv)
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output
    assert result.exception is None or isinstance(result.exception, SystemExit)
    text = result.output
    assert needle.replace("{d}", str(scratch)) in text or needle.lower() in text.lower(), text
    assert not out.exists(), sorted(p.name for p in out.iterdir())
    assert sorted(p.name for p in scratch.iterdir()) == before


# ---------------------------------------------------------------------------------- the API

WORLD = hr.GripperBlock()

API_CASES = [
    ("seed negative", lambda: hr.run_trials(WORLD, hr.FlatQ(), 2, seed=-1), "seed"),
    ("seed float", lambda: hr.run_trials(WORLD, hr.FlatQ(), 2, seed=1.5), "seed"),
    ("seed text", lambda: hr.run_trials(WORLD, hr.FlatQ(), 2, seed="0"), "seed"),
    ("seed list with a negative", lambda: hr.run_trials(WORLD, hr.FlatQ(), 2, seed=[0, -1]),
     "seed"),
    ("world as a name", lambda: hr.run_trials("gripper", hr.FlatQ(), 2), "World"),
    ("world as a class", lambda: hr.run_trials(hr.GripperBlock, hr.FlatQ(), 2), "World"),
    ("agent none", lambda: hr.run_trials(WORLD, None, 2), "agent"),
    ("agent a name", lambda: hr.run_trials(WORLD, "obtain", 2), "agent"),
    ("spec a dict", lambda: hr.run_trials(WORLD, hr.examples.obtain(WORLD), 2,
                                          spec={"alpha": 0.1}), "QSpec"),
    ("trials zero", lambda: hr.run_trials(WORLD, hr.FlatQ(), 0), "trials"),
    ("max steps zero", lambda: hr.run_trials(WORLD, hr.FlatQ(), 2, max_steps=0), "max_steps"),
    ("spec for a factory", lambda: hr.run_trials(WORLD, hr.FlatQ(), 2, spec=hr.QSpec()),
     "spec="),
    ("qspec alpha", lambda: hr.QSpec(alpha=2.0), "alpha"),
    ("qspec gamma", lambda: hr.QSpec(gamma=-0.1), "gamma"),
    ("flat epsilon", lambda: hr.FlatQ(alpha=0.0), "alpha"),
    ("planner mode", lambda: hr.Planner("psychic"), "mode"),
    ("a spec of the wrong model", lambda: ExperimentSpec.model_validate({"name": "x"}),
     "agents"),
    ("load a missing spec", lambda: load_spec("/nonexistent/spec.toml"), "spec"),
    ("world name", lambda: hr.make_world("mars"), "mars"),
    ("planner on navigation", lambda: hr.run_trials(hr.make_world("navigation"),
                                                    hr.Planner("declared"), 2), "planner"),
]


@pytest.mark.parametrize("call, needle", [(c, n) for _, c, n in API_CASES],
                         ids=[name for name, _, _ in API_CASES])
def test_bad_api_arguments_raise_a_hierarl_error_naming_them(call, needle):
    with pytest.raises((HierarlError, ValueError)) as error:
        call()
    assert needle.lower() in str(error.value).lower()


def _lax_integer(text: str) -> int | None:
    """The integer pydantic's lax mode reads `text` as, or None."""
    from pydantic import TypeAdapter, ValidationError

    try:
        return TypeAdapter(int).validate_python(text)
    except ValidationError:
        return None


@settings(max_examples=40, deadline=None)
@given(field=st.sampled_from(["trials", "block", "max_steps", "seeds", "seed"]),
       value=st.one_of(st.integers(max_value=0), st.floats(allow_nan=True),
                       st.text(max_size=5), st.booleans(), st.none(),
                       st.lists(st.integers(), max_size=2)))
def test_a_spec_value_that_is_not_allowed_is_refused_naming_its_field(field, value):
    """Any value outside a numeric field's range (or of the wrong type) is a `SpecError` that
    names the field, never a crash and never accepted."""
    if isinstance(value, int) and value >= (0 if field == "seed" else 1):
        return  # True is the integer 1; seed 0 is valid (every other field needs >= 1)
    data = {"name": "h", "world": {"kind": "gripper"},
            "agents": {"q": {"kind": "hierarchy", "name": "obtain"}}, field: value}
    if isinstance(value, float) and math.isfinite(value) and value.is_integer() \
            and (value >= 1 or (field == "seed" and value >= 0)):
        return  # 3.0 is the integer 3
    if isinstance(value, str) and _lax_integer(value) is not None \
            and _lax_integer(value) >= (0 if field == "seed" else 1):
        return  # "1" too: pydantic's lax mode reads a numeric string as its number
    with pytest.raises(ValueError) as error:
        ExperimentSpec.model_validate(data)
    assert field in str(error.value)


def test_random_bytes_as_a_spec_file_are_refused(tmp_path):
    rng = np.random.default_rng(0)
    for k in range(20):
        path = tmp_path / f"noise{k}.toml"
        path.write_bytes(rng.integers(0, 256, int(rng.integers(1, 300)), dtype=np.uint8)
                         .tobytes())
        with pytest.raises(HierarlError):
            load_spec(path)
