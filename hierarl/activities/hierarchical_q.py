"""`HierarchicalQ`: a hierarchy of goal-parameterized Q-learners as an agent factory.

The factory holds what a run needs to build the hierarchy's agent: the root (a root `Activity`,
or a builder called with the run's world, such as `hierarl.examples.obtain`), the `QSpec` of
every activity that declares none, and the control design. What it makes is the executor of
that control, which is the hierarchy's agent:

    TrialRun(GripperBlock(), HierarchicalQ(obtain, QSpec.utgoff_cohen_1998()), 2000, seed=0)

A builder is preferred to a built root where the run's task can change (`retarget`): the
hierarchy is then rebuilt for the new world (a narrower block changes Grasp's goal), and
`retarget_builder` names another one where the new goal needs activities the old tree lacks
(fetching the block back needs a Fetch root).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal, Mapping

import numpy as np

from hierarl.activities.activity import Activity
from hierarl.activities.compiled import LOOPS
from hierarl.activities.control import CONTROLS, ActivityLearning, Executor, HierarchyBuilder
from hierarl.activities.hierarchy import Hierarchy
from hierarl.activities.learner import QSpec
from hierarl.agent import AgentFactory
from hierarl.errors import HierarlError, SpecError
from hierarl.worlds.base import World

__all__ = ["HierarchicalQ"]


@dataclass(frozen=True)
class HierarchicalQ(AgentFactory):
    """Builds the executor of a hierarchy for a run (`TrialRun`'s `AgentFactory`).

    Fields
    ------
    root : Activity or callable
        The root activity, or a builder `builder(world) -> Activity` called with the run's
        world.
    spec : QSpec, optional
        For every activity that declares none (default `QSpec()`, the best measured default).
    control : "persistent" or "stepwise"
        The paper's final and first control designs (`PersistentExecutor`, `StepwiseExecutor`).
    retarget_builder : callable, optional
        Builds the root after the run's task changes (default: `root`'s builder, or the same
        root).
    learners : mapping of str to ActivityLearning
        Activities (by name; "*" for all) of the built tree to learn otherwise than by Q,
        e.g. `{"Reach": Plans()}` (`hierarl.planner.Plans`: plan-learned), overriding their
        own `learner`; the others stay as declared.
    loop : "auto", "python" or "compiled"
        The executor's implementation (`Executor`'s `loop`): "auto" compiled where supported
        (`hierarl.activities.compiled`), "python" the reference loop, "compiled" compiled or
        a `SpecError`. The records are identical, so a run's config does not record it.
    """

    root: "Activity | HierarchyBuilder"
    spec: QSpec | None = None
    control: Literal["persistent", "stepwise"] = "persistent"
    retarget_builder: HierarchyBuilder | None = None
    learners: "Mapping[str, ActivityLearning]" = field(default_factory=dict)
    loop: Literal["auto", "python", "compiled"] = "auto"

    def __post_init__(self) -> None:
        if self.control not in CONTROLS:
            raise SpecError(f"control {self.control!r} is unknown; valid controls are "
                            f"{sorted(CONTROLS)}")
        if self.loop not in LOOPS:
            raise SpecError(f"HierarchicalQ.loop: got {self.loop!r}; valid values are "
                            f"{list(LOOPS)}")
        if self.loop == "compiled" and self.control != "persistent":
            raise SpecError("HierarchicalQ: loop='compiled' runs control='persistent' only")
        if not (isinstance(self.root, Activity) or callable(self.root)):
            raise SpecError(f"HierarchicalQ.root: got {self.root!r}; valid values are a root "
                            f"Activity or a builder called with the world")
        if self.spec is not None and not isinstance(self.spec, QSpec):
            raise SpecError(f"HierarchicalQ.spec: got {self.spec!r}; valid values are a QSpec "
                            f"(QSpec() or QSpec.utgoff_cohen_1998())")

    @property
    def name(self) -> str:
        root = self.root
        return root.name if isinstance(root, Activity) else getattr(root, "__name__", repr(root))

    def build_root(self, world: World) -> Activity:
        """The root activity over `world`. A builder that fails on `world` -- one written for
        another world fails on whatever it lacks first, an attribute or an index -- or returns
        something else is a `SpecError` naming the builder, the world and the failure."""
        if isinstance(self.root, Activity):
            return self.root
        try:
            root = self.root(world)
        except HierarlError:
            raise
        except Exception as exc:  # noqa: BLE001 -- a user's code: reported, not propagated
            raise SpecError(f"hierarchy builder {self.name!r} failed on the {world.name} "
                            f"world: {type(exc).__name__}: {exc}") from exc
        if not isinstance(root, Activity):
            raise SpecError(f"hierarchy builder {self.name!r} returned {root!r}, not a root "
                            f"Activity")
        return root

    def supports(self, world: World) -> str | None:
        try:
            hierarchy = Hierarchy(self.build_root(world), world)
        except HierarlError as exc:
            return str(exc)
        unknown = sorted(set(self.learners) - set(hierarchy.activities) - {"*"})
        if unknown:
            return (f"learners names {unknown}, which {hierarchy.root.name!r} does not have; "
                    f"its activities are {list(hierarchy.activities)}")
        own = self.learners or any(a.learner is not None
                                   for a in hierarchy.activities.values())
        if own and self.control != "persistent":
            return "activities with their own learner (such as Plans) need control 'persistent'"
        return None

    def describe(self, agent: Executor) -> dict:
        own = {n: repr(agent.learning(n))
               for n, node in agent.nodes.items() if node.control is not None}
        return {"agent": agent.hierarchy.root.name, "executor": self.control,
                "spec": agent.spec.describe(), **({"learners": own} if own else {})}

    def __call__(self, world: World, rng: np.random.Generator, max_steps: int) -> Executor:
        builder = self.retarget_builder or (None if isinstance(self.root, Activity)
                                            else self.root)
        return CONTROLS[self.control](Hierarchy(self.build_root(world), world),
                                      self.spec or QSpec(), rng, max_steps=max_steps,
                                      builder=builder, learners=self.learners, loop=self.loop)
