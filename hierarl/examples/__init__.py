"""The registered domains' hierarchies, usable from Python and from the CLI (`--agent NAME`).

`AGENTS` maps each agent name to its builder (`builder(world, spec=None) -> Activity`), and
every builder is also found by its function name (`hierarl.examples.obtain`); both come from
the domain registry, so a third-party domain's hierarchies appear here once it is registered.
"""

from typing import Any

__all__ = ["AGENTS"]


def __getattr__(name: str) -> Any:
    from hierarl.domains import hierarchy_builders

    builders = hierarchy_builders()
    if name == "AGENTS":
        return builders
    for builder in builders.values():
        if builder.__name__ == name:
            return builder
    raise AttributeError(f"module 'hierarl.examples' has no attribute {name!r}; the "
                         f"registered hierarchies are {sorted(builders)}")
