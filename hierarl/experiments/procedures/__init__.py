"""Procedures: what a cell of an experiment is, how one runs, how a finished store is summarised.

Every experiment is a spec file with a `procedure = "..."` key (default "trials") and runs on
the one engine (`hierarl.experiments.engine`) the same way: `hierarl run FILE.toml` expands it
into cells, skips the complete ones, runs the rest on the chosen backend into a run store, and
writes the procedure's summary. A procedure is three things:

* `spec_model`: the pydantic model of its spec files (validated once, at load);
* `cells(spec)`: the spec's cells, each with an id that depends on its own config and seed only;
* `summarize(spec, out)`: a `Summary` of the store at `out` -- a `Document` (rendered to the
  terminal, Markdown and HTML) and the same numbers as plain data (`summary.json`);
* `document(spec, data)`: that document from the data alone, so a stored summary (a table the
  READMEs document, `tests/documented/`) renders again as `hierarl run` printed it.

The procedures are registered by name below and imported when first named, so loading a spec
imports only its own procedure's code.
"""

from __future__ import annotations

import importlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, Sequence

from pydantic import BaseModel

from hierarl.domains.spec import SpecModel
from hierarl.errors import SpecError
from hierarl.experiments.callbacks import Callback
from hierarl.experiments.document import Document
from hierarl.experiments.engine import Batch, Cell, SweepResult, run_batches
from hierarl.experiments.rundir import write_atomic
from hierarl.experiments.store import RunStore, run_id

__all__ = ["CellModel", "Procedure", "Summary", "PROCEDURES", "procedure", "procedure_of", "load_experiment",
           "run_experiment", "run_experiments", "summarize", "write_summary", "spec_of_store",
           "cell_key"]

PROCEDURES: dict[str, str] = {
    "trials": "hierarl.experiments.procedures.trials:TRIALS",
    "curriculum": "hierarl.experiments.procedures.curriculum:CURRICULUM",
    "shaping-transfer": "hierarl.experiments.procedures.shaping_transfer:SHAPING_TRANSFER",
    "flow-shapes": "hierarl.experiments.procedures.flow_control:FLOW_SHAPES",
    "continuing-transfer": "hierarl.experiments.procedures.continuing_transfer:CONTINUING_TRANSFER",
}
"""Procedure name (a spec's `procedure` key) -> `module:attribute` of its `Procedure`."""


@dataclass(frozen=True)
class Summary:
    """A finished store summarised: the document to show and its numbers as plain data."""

    document: Document
    data: dict


class CellModel(SpecModel):
    """Base of the procedures' cells (the engine's `Cell`) as spec models: the run id is the
    store's hash of the cell's own `stored_config()` and `seed`, nothing else."""

    @property
    def run_id(self) -> str:
        return run_id(self.stored_config(), self.seed)


class Procedure:
    """Base of the procedures; see the module docstring for what each part is."""

    name: ClassVar[str]
    spec_model: ClassVar[type[BaseModel]]

    def cells(self, spec: Any) -> Sequence[Cell]:
        raise NotImplementedError

    def finished(self, spec: Any, out: Path) -> list[tuple[Any, Any]]:
        """(cell, run summary) of each complete run of `spec`'s cells in the store `out`;
        `SpecError` when there is none (nothing to summarise)."""
        cells = {cell.run_id: cell for cell in self.cells(spec)}
        done = [(cells[r.run_id], r.summary) for r in RunStore(out).results()
                if r.status == "complete" and r.run_id in cells]
        if not done:
            raise SpecError(f"no complete run of {spec.name!r} in {out}")
        return done

    def summarize(self, spec: Any, out: Path) -> Summary:
        raise NotImplementedError

    def document(self, spec: Any, data: dict) -> Document:
        raise NotImplementedError


def procedure(name: str) -> Procedure:
    """The procedure registered as `name`; `SpecError` with the valid names if none is."""
    from hierarl.domains.registry import did_you_mean

    if name not in PROCEDURES:
        raise SpecError(f"procedure {name!r} is unknown; valid procedures are "
                        f"{sorted(PROCEDURES)}{did_you_mean(name, PROCEDURES)}")
    module, _, attribute = PROCEDURES[name].partition(":")
    return getattr(importlib.import_module(module), attribute)


def procedure_of(spec: BaseModel) -> Procedure:
    """The procedure whose spec `spec` is (by its `procedure` field)."""
    return procedure(getattr(spec, "procedure", "trials"))


def _procedure_key(path: Path, overrides: Sequence[str]) -> str:
    """The `procedure` a spec file names (after `--set procedure=...`), default "trials"."""
    from hierarl.experiments.spec import parse_overrides, read_toml

    given = parse_overrides(overrides).get("procedure")
    if given is None:
        given = read_toml(path).get("procedure", "trials")
    if not isinstance(given, str):
        raise SpecError(f"{path.name}: procedure: given {given!r}; a procedure is one of "
                        f"{sorted(PROCEDURES)}")
    return given


def load_experiment(path: "str | Path", overrides: Sequence[str] = ()) -> BaseModel:
    """The spec in TOML file `path`, validated by the model of the procedure it names, with
    `overrides` (`a.b=v`) applied first; one `SpecError` lists every problem."""
    from hierarl.experiments.spec import load_spec

    path = Path(path)
    return load_spec(path, overrides, model=procedure(_procedure_key(path, overrides)).spec_model)


def spec_of_store(out: "str | Path") -> BaseModel | None:
    """The spec a store's manifest records, validated by its procedure's model; None for a
    store without one (or one this version of hierarl no longer reads). Validating runs no
    code of the store's: a spec names builders and worlds by name, resolved only when a run
    is built."""
    manifest = RunStore(out).read_manifest()
    if not manifest or not isinstance(manifest.get("spec"), dict):
        return None
    name = manifest["spec"].get("procedure", "trials")
    if name not in PROCEDURES:
        return None
    try:
        return procedure(name).spec_model.model_validate(manifest["spec"])
    except ValueError:  # a pydantic ValidationError, or a SpecError from a model validator
        return None


def cell_key(cell: Cell) -> str:
    """The name of a cell's configuration in tables: its label, with its sweep point."""
    from hierarl.experiments.results import config_key

    return config_key(cell.label, getattr(cell, "point", None) or {})


def _batch(spec: BaseModel, out: "str | Path") -> Batch:
    return Batch(Path(out), spec.name, list(procedure_of(spec).cells(spec)),
                 spec.model_dump(mode="json"))


def run_experiments(specs: "dict[Path, BaseModel]", *, backend: str = "loky", n_jobs: int = 2,
                    address: str | None = None, resume: bool = False, keep: Any = None,
                    callback: Callback | None = None,
                    checkpoint_seconds: float | None = 60.0) -> dict[Path, SweepResult]:
    """Every cell of each spec into its own store, on one pool of workers (`run_batches`)."""
    return run_batches([_batch(spec, out) for out, spec in specs.items()], backend=backend,
                       n_jobs=n_jobs, address=address, resume=resume, keep=keep,
                       callback=callback, checkpoint_seconds=checkpoint_seconds)


def run_experiment(spec: BaseModel, out: "str | Path", *, backend: str = "loky",
                   n_jobs: int = 2, address: str | None = None, resume: bool = False,
                   callback: Callback | None = None,
                   checkpoint_seconds: float | None = 60.0) -> SweepResult:
    """Every cell of `spec` not yet complete in the store `out` (see `run_batches`)."""
    return run_experiments({Path(out): spec}, backend=backend, n_jobs=n_jobs,
                           address=address, resume=resume, callback=callback,
                           checkpoint_seconds=checkpoint_seconds)[Path(out)]


def summarize(spec: BaseModel, out: "str | Path", **options: Any) -> Summary:
    """The procedure's summary of the store `out` (`options`: the procedure's own, such as
    the trials procedure's `block`)."""
    return procedure_of(spec).summarize(spec, Path(out), **options)


def write_summary(spec: BaseModel, out: "str | Path", to: "str | Path | None" = None,
                  **options: Any) -> Summary:
    """Summarise the store `out` and write `summary.json`, `summary.md` and `summary.html`
    into `to` (default: beside the store's runs). `summary.json` keeps the data's order (the
    spec's), so that the procedure's `document` of it lists entries as the summary did."""
    result = summarize(spec, out, **options)
    to = Path(out if to is None else to)
    to.mkdir(parents=True, exist_ok=True)
    write_atomic(to / "summary.json", json.dumps(result.data, indent=1,
                                                 default=str) + "\n")
    result.document.write(to / "summary")
    return result
