"""The domain registry: every world hierarl knows, and what each world brings with it.

A *domain* is one folder of knowledge about one world (after GTPyhop's one folder per domain,
registered explicitly): the world and its variants, its hierarchies, its declared difference
table, the model of its entry in a spec file, its Gymnasium ids. Each folder declares one
`Domain` record; this module keeps them, and everything that used to be a registry of its own
is derived from it: the world names of the command line and of spec files, the hierarchy
builders `--agent NAME` finds, the planner's declared tables, the spec files' world models and
the Gymnasium ids (after Gymnasium's `EnvSpec` + `register` / `make`).

Built-in domains are listed here as `"module:attr"` references and imported on the first
question, so that `import hierarl` imports no world; a third-party domain registers the same
way, either from its own code (`hierarl.register_domain(DOMAIN)`) or, without any call, as an
entry point of the group `hierarl.domains` in its package metadata:

    [project.entry-points."hierarl.domains"]
    blocks = "my_package.blocks:DOMAIN"

Names are unique across domains (a world, a hierarchy or a Gymnasium id registered twice is a
`SpecError` naming both domains), and a lookup of an unknown name answers with the known ones
and a did-you-mean.
"""

from __future__ import annotations

import difflib
import importlib
import importlib.metadata
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Callable, Mapping, Sequence

from hierarl.errors import SpecError

if TYPE_CHECKING:
    from hierarl.activities import Activity
    from hierarl.planner import DifferenceTable
    from hierarl.worlds.base import World

__all__ = ["Domain", "register_domain", "domains", "world_class", "make_world", "world_names",
           "hierarchy_builders", "declared_tables", "declared_table", "world_specs", "gym_ids",
           "did_you_mean", "ENTRY_POINTS"]

ENTRY_POINTS = "hierarl.domains"
"""The entry-point group a package declares its domains in."""

_BUILTIN = ("hierarl.domains.gripper:DOMAIN", "hierarl.domains.navigation:DOMAIN",
            "hierarl.domains.rod:DOMAIN", "hierarl.domains.arm:DOMAIN",
            "hierarl.domains.advection:DOMAIN", "hierarl.domains.decision_tree:DOMAIN")


@dataclass(frozen=True)
class Domain:
    """What one world brings: declared as plain Python in the domain's `__init__.py`.

    Fields
    ------
    name : str
        The domain's name (its folder's, for the built-ins).
    worlds : mapping
        World name (the command line's and a spec file's) -> `World` subclass: the world and
        its variants (`{"gripper": GripperBlock, "fetch": FetchGripper, ...}`).
    hierarchies : mapping
        Agent name (`--agent NAME`) -> builder `builder(world) -> Activity`.
    tables : mapping
        `World.name` -> declared difference table `table(world) -> DifferenceTable`, the
        planner's `declared` mode.
    specs : sequence
        The pydantic models of the world's entries in spec files (`hierarl.domains.spec`
        `WorldSpecModel` subclasses, one per `kind`).
    gym : mapping
        Gymnasium id -> world name (wrapped by `hierarl.worlds.gym.WorldEnv`) or an entry
        point `"module:callable"` of an env of the domain's own.
    doc : str
        One line on what the domain is, for listings.
    """

    name: str
    worlds: Mapping[str, type["World"]]
    hierarchies: Mapping[str, Callable[..., "Activity"]] = field(default_factory=dict)
    tables: Mapping[str, Callable[["World"], "DifferenceTable"]] = field(default_factory=dict)
    specs: Sequence[type] = ()
    gym: Mapping[str, str] = field(default_factory=dict)
    doc: str = ""


_domains: dict[str, Domain] = {}
_loaded = False


def _resolve(reference: str) -> Any:
    module, _, attr = reference.partition(":")
    try:
        return getattr(importlib.import_module(module), attr)
    except (ImportError, AttributeError) as exc:
        raise SpecError(f"domain {reference!r} cannot be loaded: {exc}") from None


def _load() -> None:
    """Register the built-in domains and the installed packages' entry points, once."""
    global _loaded
    if _loaded:
        return
    _loaded = True
    for reference in _BUILTIN:
        register_domain(_resolve(reference))
    for entry in importlib.metadata.entry_points(group=ENTRY_POINTS):
        register_domain(entry.value)


def register_domain(domain: "Domain | str") -> Domain:
    """Register `domain` (or the `"module:attr"` that holds it) and its Gymnasium ids.

    `SpecError` where a world, hierarchy or Gymnasium id is already another domain's."""
    if isinstance(domain, str):
        domain = _resolve(domain)
    if not isinstance(domain, Domain):
        raise SpecError(f"register_domain takes a hierarl.Domain (or 'module:attr' naming "
                        f"one), got {domain!r}")
    _load()
    if _domains.get(domain.name) is domain:
        return domain
    for kind, names in _claims(domain).items():
        for name in names:
            owner = next((d.name for d in _domains.values() if name in _claims(d)[kind]), None)
            if owner is not None:
                raise SpecError(f"domain {domain.name!r}: {kind} {name!r} is already "
                                f"registered by domain {owner!r}; choose another name")
    _domains[domain.name] = domain
    if domain.gym:
        from hierarl.worlds.gym import register_ids

        register_ids(domain.gym)
    return domain


def _claims(domain: Domain) -> dict[str, Sequence[str]]:
    """The names a domain takes, by kind: unique across the registered domains."""
    return {"domain": [domain.name], "world": list(domain.worlds),
            "hierarchy": list(domain.hierarchies), "Gymnasium id": list(domain.gym)}


def domains() -> dict[str, Domain]:
    """Every registered domain, by name."""
    _load()
    return dict(_domains)


def _merged(attr: str) -> dict[str, Any]:
    _load()
    merged: dict[str, Any] = {}
    for domain in _domains.values():
        merged.update(getattr(domain, attr))
    return merged


def world_names() -> list[str]:
    """Every world name, in registration order."""
    return list(_merged("worlds"))


def world_class(name: str) -> type["World"]:
    """The world class registered as `name`; `SpecError` lists the names, with a
    did-you-mean."""
    worlds = _merged("worlds")
    if name not in worlds:
        raise SpecError(f"unknown world {name!r}; registered worlds are {list(worlds)}"
                        f"{did_you_mean(name, worlds)}")
    return worlds[name]


def make_world(name: str, **kwargs: Any) -> "World":
    """`world_class(name)(**kwargs)`, after Gymnasium's `make`."""
    return world_class(name)(**kwargs)


def hierarchy_builders() -> dict[str, Callable[..., "Activity"]]:
    """Every registered hierarchy builder, by agent name."""
    return _merged("hierarchies")


def declared_tables() -> dict[str, Callable[["World"], "DifferenceTable"]]:
    """Every declared difference table, by the `World.name` it declares."""
    return _merged("tables")


def declared_table(world: "World") -> "DifferenceTable":
    """The declared difference table of `world` (by `World.name`); `SpecError` names the
    worlds that have one."""
    tables = declared_tables()
    if world.name not in tables:
        raise SpecError(f"no declared difference table for world {world.name!r}; worlds with "
                        f"one are {sorted(tables)} (or use mode 'model' or 'learned')")
    return tables[world.name](world)


def world_specs() -> dict[str, type]:
    """The spec-file models of every world entry, by their `kind`."""
    _load()
    return {model.model_fields["kind"].default: model
            for domain in _domains.values() for model in domain.specs}


def gym_ids() -> dict[str, str]:
    """Every registered Gymnasium id -> its world name or entry point."""
    return _merged("gym")


def did_you_mean(word: Any, choices: Any) -> str:
    """`"; did you mean 'x'?"` for the closest of `choices`, or ""."""
    close = difflib.get_close_matches(str(word), [str(c) for c in choices], n=1)
    return f"; did you mean {close[0]!r}?" if close else ""
