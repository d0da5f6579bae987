"""One folder per world, and the registry that finds them (`hierarl.domains.registry`).

Importing this package imports no domain: each folder is imported when the registry is first
asked about worlds, hierarchies, tables, spec models or Gymnasium ids.
"""

from hierarl.domains.registry import (ENTRY_POINTS, Domain, declared_table, declared_tables,
                                      domains, gym_ids, hierarchy_builders, make_world,
                                      register_domain, world_class, world_names, world_specs)

__all__ = ["ENTRY_POINTS", "Domain", "declared_table", "declared_tables", "domains", "gym_ids",
           "hierarchy_builders", "make_world", "register_domain", "world_class", "world_names",
           "world_specs"]
