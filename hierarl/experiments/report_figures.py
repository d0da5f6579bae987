"""The report's figures as SVG text, and the two things they show that no run store holds: the
layered layout of an activity tree and the greedy operator of a learned activity (or of a flat
tabular learner) over a grid of states (the paper's phi-machine view), or where the policy was
induced from plans (a plan-learned agent or activity) the operator it decides where it is
confident.

Every figure is a `matplotlib.figure.Figure` drawn without pyplot (so the caller's backend is
never switched and no figure is left open) and returned as an SVG string (text as SVG
text, no embedded date, ids salted by the figure's name so that two figures inlined in one page
never share an id), so the same runs always give the same bytes.
"""

from __future__ import annotations

import io
import itertools
import re
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import matplotlib
import numpy as np
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from matplotlib.patches import Patch
from matplotlib.ticker import FuncFormatter, LogLocator, MaxNLocator, NullFormatter

__all__ = ["Curve", "figure_svg", "agent_colors", "agent_styles", "needs_log", "assignments",
           "GreedyMap", "efficiency_figure", "interval_figure", "tree_figure", "greedy_map",
           "flat_greedy_map", "induced_map", "greedy_figure", "tree_layers"]

GOAL_HOLDS, NO_CANDIDATE, UNLEARNED, TIED, PLANS = -1, -2, -3, -4, -5
"""Codes of a greedy map's cells where the learner would not choose one operator: its goal
already holds, every sub-activity's goal holds (no candidate under `QSpec.operators =
"unsatisfied"`), or (a flat tabular learner, which breaks ties at random) its Q row is still
the initial value everywhere -- no step was ever taken from that state -- or several effectors
share its highest Q (effectors not tried there yet, still at an optimistic initial value, or
equally short ways on), so that its greedy effector is a coin toss; or (a policy induced from
plans) it is not confident there, so the agent plans instead."""
_SPECIAL = {GOAL_HOLDS: ("goal already holds", "#ffffff"),
            NO_CANDIDATE: ("no candidate left", "#bbbbbb"),
            UNLEARNED: ("not learned (initial Q)", "#f3e9d2"),
            TIED: ("tie for the highest Q", "#dcdcdc"),
            PLANS: ("not confident: it plans", "#404040")}

_EFFICIENCY = "efficiency (primitive steps / minimum steps)"


def figure_svg(fig: Any, name: str) -> str:
    """The figure as SVG text."""
    buf = io.StringIO()
    with matplotlib.rc_context({"svg.fonttype": "none", "svg.hashsalt": f"hierarl-{name}"}):
        fig.savefig(buf, format="svg", metadata={"Date": None})
    text = buf.getvalue()
    # inline: no XML declaration or DOCTYPE, no RDF metadata block (nothing a reader needs),
    # and no group ids ("axes_1" in every figure, never referenced): a page's ids are unique
    text = re.sub(r"\s*<metadata>.*?</metadata>", "", text[text.index("<svg"):], flags=re.S)
    return re.sub(r'<g id="[^"]*"', "<g", text)


@dataclass(frozen=True)
class Curve:
    """One agent's line: x in trials, the statistic and its confidence band, drawn in its
    agent's colour and marker (`agent_styles`)."""

    label: str
    x: np.ndarray
    y: np.ndarray
    low: np.ndarray
    high: np.ndarray
    color: str | None = None
    marker: str = "o"


_MARKERS = "osD^vPX<>h"


def agent_colors(labels: Sequence[str], palette: str = "tab10") -> dict[str, str]:
    """One colour per name (agent, or operator), the same in every figure of a report. An
    agent's palette leaves out tab10's grey, the colour of the optimum line."""
    colors = [matplotlib.colors.to_hex(c) for c in matplotlib.colormaps[palette].colors]
    colors = [c for c in colors if palette != "tab10" or c != "#7f7f7f"]
    return {label: colors[i % len(colors)] for i, label in enumerate(dict.fromkeys(labels))}


def agent_styles(labels: Sequence[str]) -> dict[str, tuple[str, str]]:
    """Each agent's (colour, marker), the same in every figure: a marker beside the colour so
    that two lines on one another both show."""
    colors = agent_colors(labels)
    return {label: (colors[label], _MARKERS[i % len(_MARKERS)])
            for i, label in enumerate(colors)}


def needs_log(values: Sequence[float]) -> bool:
    """Whether curves spanning `values` need a log y axis: where they span more than a factor
    of 5 (a learner that starts at 40x optimal would otherwise flatten every other curve onto
    the floor). A report decides this once for figures read side by side."""
    finite = [v for v in values if np.isfinite(v) and v > 0]
    return bool(finite) and max(finite) / min(finite) > 5


def efficiency_figure(curves: Sequence[Curve], name: str, title: str, xlabel: str,
                      change_at: int | None = None, band: str = "95% bootstrap CI", *,
                      ylabel: str = _EFFICIENCY, reference: str = "optimal (1.0)",
                      log: bool | None = None, ylim: tuple[float, float] | None = None) -> str:
    """Efficiency (or another quality, labelled `ylabel`, with its 1.0 line labelled
    `reference`) against trials, one line per agent with its band shaded; the optimum drawn
    beneath every line and, for an adaptation, a black dash-dot line at the trial of the
    change (no agent's colour). The y axis is log where `log` (None: where `needs_log`), with
    ticks at 1, 2, 5 of each decade (finer within a factor of 4) labelled as plain numbers;
    `ylim` fixes its range, so that figures read side by side share one.

    Lines farther from the optimum are drawn first, and the nearest one thinner than the rest,
    so a line that sits on another (two planners both at 1.0) shows as a thin line inside a
    wide one; each line has its markers at other points than every other line's."""
    fig = Figure(figsize=(9.0, 4.2), layout="constrained")
    ax = fig.subplots()
    far = sorted(range(len(curves)), key=lambda k: -float(np.nanmean(np.abs(curves[k].y - 1))))
    for c, rank in zip(curves, np.argsort(far)):  # rank 0: farthest from the optimum, beneath
        step, top = max(len(curves), len(c.x) // 12), rank == len(curves) - 1
        line, = ax.plot(c.x, c.y, linewidth=1.3 if top else 2.4, marker=c.marker,
                        markersize=5 if top else 6.5, label=c.label, color=c.color,
                        markevery=(int(rank), step) if len(c.x) > step else None,
                        zorder=3 + rank)
        ax.fill_between(c.x, c.low, c.high, color=line.get_color(), alpha=0.15, linewidth=0,
                        zorder=2)
    ax.axhline(1.0, color="0.55", linewidth=1.0, linestyle="--", label=reference, zorder=1)
    if change_at is not None:
        ax.axvline(change_at, color="black", linewidth=1.2, linestyle="-.",
                   label=f"change at trial {change_at}", zorder=2)
    values = [v for c in curves for v in (*c.low, *c.high) if 0 < v < np.inf]
    values += [1.0, *(ylim or ())]
    if ylim is not None:
        ax.set_ylim(*ylim)
    if needs_log(values) if log is None else log:
        ylabel += _log_scale(ax, "y", values)
    ax.set_ylabel(ylabel)
    ax.set_xlabel(xlabel)
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.25)
    ax.legend(title=f"agent\n(band: {band})", fontsize=8, title_fontsize=8, loc="upper left",
              bbox_to_anchor=(1.01, 1), borderaxespad=0)
    return figure_svg(fig, name)


def _log_scale(ax: Any, which: str, values: Sequence[float]) -> str:
    """Make axis `which` of `ax` log, with ticks at 1, 2, 5 of each decade (finer where
    `values` span less than a factor of 4: a decade may hold no tick at all) labelled as
    plain numbers; the label's suffix."""
    getattr(ax, f"set_{which}scale")("log")
    axis = getattr(ax, f"{which}axis")
    wide = max(values) / min(values) > 4
    axis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0) if wide else
                                      (1.0, 1.2, 1.5, 2.0, 3.0, 5.0, 7.0)))
    axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    axis.set_minor_formatter(NullFormatter())
    return ", log scale"


def interval_figure(labels: Sequence[str], intervals: Sequence[Any], notes: Sequence[str],
                    name: str, title: str, *, xlabel: str = "final " + _EFFICIENCY,
                    reference: str = "optimal (1.0)") -> str:
    """One row per configuration: its estimate with the interval (`stats.Interval`; None: no
    point) as an error bar, and its note (e.g. "2 of 2 runs diverged"), where it has one, in
    red beside its label (where it never hides a point); a log axis where `needs_log`."""
    n = len(labels)
    fig = Figure(figsize=(9.0, 1.6 + 0.35 * n), layout="constrained")
    ax = fig.subplots()
    y = np.arange(n)[::-1]
    shown = [(yi, iv) for yi, iv in zip(y, intervals) if iv is not None]
    est = np.array([iv.estimate for _, iv in shown])
    ax.errorbar(est, [yi for yi, _ in shown], xerr=[est - [iv.low for _, iv in shown],
                                                    [iv.high for _, iv in shown] - est],
                fmt="o", color="tab:blue", capsize=3, label="final IQM, 95% bootstrap CI")
    ax.axvline(1.0, color="0.35", linewidth=0.9, linestyle="--", label=reference)
    ax.set_yticks(y, [f"{label} ({note})" if note else label
                      for label, note in zip(labels, notes)], fontsize=8)
    for tick, note in zip(ax.get_yticklabels(), notes):
        tick.set_color("firebrick" if note else "black")
    values = [v for _, iv in shown for v in (iv.low, iv.high) if 0 < v < np.inf] + [1.0]
    if needs_log(values):
        xlabel += _log_scale(ax, "x", values)
    ax.set_ylim(-0.7, n - 0.3)
    ax.set_xlabel(xlabel)
    ax.set_title(title, fontsize=10)
    ax.grid(axis="x", alpha=0.25)
    fig.legend(*ax.get_legend_handles_labels(), fontsize=8, loc="outside lower center",
               ncols=2, frameon=False)
    return figure_svg(fig, name)


# ------------------------------------------------------------------------------- the tree

def tree_layers(graph: Any, root: Any) -> dict[Any, int]:
    """Each node's layer: its longest path from the root, so that every edge points down and a
    shared child (the moves under every middle activity) sits below all its parents."""
    import networkx as nx

    layer = {root: 0}
    for node in nx.topological_sort(graph):
        for child in graph.successors(node):
            if node in layer:
                layer[child] = max(layer.get(child, 0), layer[node] + 1)
    return layer


def _positions(graph: Any, layers: dict[Any, int]) -> dict[Any, tuple[float, float]]:
    """Top-down positions: layers as rows, nodes in a row ordered by the mean position of their
    parents (the barycentre heuristic, one sweep down) to keep edges from crossing."""
    rows: dict[int, list[Any]] = {}
    for node, depth in layers.items():
        rows.setdefault(depth, []).append(node)
    pos: dict[Any, tuple[float, float]] = {}
    for depth in sorted(rows):
        nodes = rows[depth]
        nodes.sort(key=lambda v: (np.mean([pos[p][0] for p in graph.predecessors(v) if p in pos])
                                  if depth else 0.0, v[1]))
        width = len(nodes)
        for i, v in enumerate(nodes):
            pos[v] = ((i - (width - 1) / 2) / max(width, 1), -float(depth))
    return pos


def _target(v: Any) -> str:
    """A goal target as a reader writes it: 4, +1 (a change from invocation), max, <height>."""
    from hierarl.activities.activity import Delta, Param, _Bound

    if isinstance(v, Delta):
        return f"{v.k:+g}"
    if isinstance(v, Param):
        return f"<{v.name}>"
    if isinstance(v, _Bound):
        return "max" if v.upper else "min"
    return f"{v:g}" if isinstance(v, (int, float)) else str(v)


def assignments(values: Any) -> str:
    """`{name: target}` as "name=target, ..." (see `_target`)."""
    return ", ".join(f"{k}={_target(v)}" for k, v in (values or {}).items())


def tree_figure(hierarchy: Any, name: str, title: str) -> str:
    """The activity tree drawn top-down: activities as blue boxes with their goals, effectors
    as grey boxes, an arrow per operator labelled with its binding where it has one."""
    graph, root = hierarchy.graph, ("activity", hierarchy.root.name)
    layers = tree_layers(graph, root)
    pos = _positions(graph, layers)
    widest = max(list(layers.values()).count(d) for d in set(layers.values()))
    fig = Figure(figsize=(max(9.0, 1.7 * widest), 1.2 + 1.25 * (max(layers.values()) + 1)),
                 layout="constrained")
    ax = fig.subplots()
    labels: dict[tuple[Any, Any], list[str]] = {}
    for parent, child, data in graph.edges(data=True):
        labels.setdefault((parent, child), []).append(assignments(data.get("binding")))
    for (parent, child), texts in labels.items():
        (x0, y0), (x1, y1) = pos[parent], pos[child]
        ax.annotate("", (x1, y1 + 0.18), (x0, y0 - 0.18),
                    arrowprops={"arrowstyle": "->", "color": "0.65", "linewidth": 0.6})
        text = " | ".join(t for t in texts if t)
        if text:
            ax.text((x0 + x1) / 2, (y0 + y1) / 2, text, fontsize=7, ha="center", va="center",
                    color="darkgreen", bbox={"boxstyle": "round,pad=0.15", "fc": "white",
                                             "ec": "none", "alpha": 0.9})
    for (kind, label), (x, y) in pos.items():
        text = label
        if kind == "activity":
            text += "\n" + assignments(hierarchy.activities[label].goal)
        ax.text(x, y, text, ha="center", va="center", fontsize=7.5,
                bbox={"boxstyle": "round,pad=0.3",
                      "fc": "#dbe8f6" if kind == "activity" else "#eeeeee",
                      "ec": "#3b6ea5" if kind == "activity" else "0.5"})
    ax.set_xlim(-0.62, 0.62)
    ax.set_ylim(-max(layers.values()) - 0.5, 0.5)
    ax.axis("off")
    ax.legend(handles=[Patch(fc="#dbe8f6", ec="#3b6ea5",
                             label="activity and its goal (+1: change by one from invocation; "
                                   "<p>: goal parameter)"),
                       Patch(fc="#eeeeee", ec="0.5", label="primitive effector"),
                       Patch(fc="white", ec="darkgreen", label="goal parameter binding")],
              fontsize=7, loc="upper left", bbox_to_anchor=(0, 1), frameon=False)
    ax.set_title(title, fontsize=10)
    return figure_svg(fig, name)


# ---------------------------------------------------------------------- the phi-machine view

@dataclass(frozen=True)
class GreedyMap:
    """The greedy operator of one activity at every (x, y) of a grid, the other state variables
    held fixed: `ops[j, i]` is an index into `operators` at (xs[i], ys[j]), or one of the codes
    above (GOAL_HOLDS, NO_CANDIDATE, ...); `chooser` says what chose it, for the figure's
    title ("greedy": a Q function or table; "induced": a policy induced from plans)."""

    activity: str
    binding: dict
    x_var: str
    y_var: str
    xs: np.ndarray
    ys: np.ndarray
    ops: np.ndarray
    operators: list[str]
    chooser: str = "greedy"

    @property
    def uniform(self) -> str | None:
        """What the map shows wherever the activity acts (its goal does not hold, a candidate
        is left), where that is one thing -- one operator, or one special cell -- and so
        nothing a sentence cannot say; else None."""
        codes = set(np.unique(self.ops).tolist())
        acting = codes - {GOAL_HOLDS, NO_CANDIDATE}
        if len(acting) > 1 or (not acting and len(codes) > 1):
            return None
        code = min(acting or codes)
        return self.operators[code] if code >= 0 else _SPECIAL[code][0]


def _greedy(node: Any, state: tuple, params: dict) -> int:
    """The operator `node` would choose at `state` with no exploration: the highest Q among its
    candidates, the same candidates the executor's `_choose` offers."""
    goal = node.goal(state, params)
    if node.mapped.achieved(state, goal):
        return GOAL_HOLDS
    q = node.learner.values(node.mapped.map(state, goal))
    candidates = [k for k, op in enumerate(node.ops) if node.spec.operators == "all"
                  or op.effector is not None or not op.child.holds(state, op.child_params(params))]
    return max(candidates, key=lambda k: q[k]) if candidates else NO_CANDIDATE


def _induced(agent: Any, state: tuple, goal: dict, operators: list[str]) -> int:
    """The index in `operators` of the operator a plan-learned agent's policy for `goal`
    decides at `state` where it is confident (`PlanLearnedAgent.decision`), PLANS where it is
    not or has no decision (there the agent plans)."""
    decision = agent.decision(state, goal)
    return operators.index(decision[0]) if decision is not None and decision[1] else PLANS


def _chooser(node: Any, params: dict) -> tuple[Callable[[tuple], int], str]:
    """What chooses an activity's operator at a state, and what to call it: its Q function
    greedily (`_greedy`), or for a plan-learned activity its induced policy (the same
    operators, so the same colours)."""
    if node.learner is not None:
        return (lambda state: _greedy(node, state, params)), "greedy"
    agent, names = node.control.agent, list(node.activity.goal)
    operators = [o.name for o in node.ops]

    def induced(state: tuple) -> int:
        goal = node.goal(state, params)
        if node.mapped.achieved(state, goal):
            return GOAL_HOLDS
        return _induced(agent, state, dict(zip(names, goal)), operators)

    return induced, "induced"


def _grid(var: Any) -> np.ndarray:
    """The values of a state variable to evaluate: every integer of a discrete one (at most
    41 of them), 41 evenly spaced values of a continuous one."""
    if var.discrete and var.span <= 40:
        return np.arange(var.low, var.high + 1)
    return np.linspace(var.low, var.high, 41)


def _line(space: Any, choose: Callable[[tuple], int], start: Sequence[float],
          i: int) -> list[int]:
    """`choose` along variable `i`'s grid, the other variables at `start`."""
    return [choose(tuple(float(v) if k == i else x for k, x in enumerate(start)))
            for v in _grid(space.variables[i])]


def _map(space: Any, choose: Callable[[tuple], int], start: Sequence[float],
         axes: tuple[str, str]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`choose` at every (x, y) of the two variables' grids, the others at `start`."""
    ix, iy = space.index(axes[0]), space.index(axes[1])
    ys = _grid(space.variables[iy])
    ops = np.array([_line(space, choose, [float(y) if k == iy else x for k, x in
                                          enumerate(start)], ix) for y in ys], dtype=int)
    return _grid(space.variables[ix]), ys, ops


def greedy_map(executor: Any, activity: str, start: Sequence[float], binding: dict,
               axes: tuple[str, str] | None = None) -> GreedyMap:
    """The greedy operator of `activity` (invoked with `binding`) over two state variables,
    the others fixed at `start`; for a plan-learned activity (`Plans`) the operator its
    induced policy decides where it is confident, PLANS where it would plan.

    Without `axes` the two variables along which the choice changes most often from
    `start` are shown (ties to the wider variable; flags of at most 3 values last, as a map over
    one has two or three rows and some of them are not states): a fixed pair would show most
    activities as one flat colour, since each attends to its own goal variables.
    """
    space, node = executor.world.space, executor.nodes[activity]
    choose, chooser = _chooser(node, binding)
    if axes is None:
        ranked = sorted(range(len(space)), key=lambda i: (
            len(_grid(space.variables[i])) <= 3,
            -sum(a != b for a, b in itertools.pairwise(_line(space, choose, start, i))),
            -space.variables[i].span, i))
        axes = (space.variables[ranked[0]].name, space.variables[ranked[1]].name)
    xs, ys, ops = _map(space, choose, start, axes)
    return GreedyMap(activity, dict(binding), axes[0], axes[1], xs, ys, ops,
                     [o.name for o in node.ops], chooser)


def _first_two(space: Any) -> tuple[str, str]:
    """The default axes of a map of an agent over the world's effectors (a flat learner, a
    plan-learned agent): the first two variables of the world's space, the same for every
    such agent so that their maps read side by side."""
    return space.variables[0].name, space.variables[1].name


def flat_greedy_map(agent: Any, name: str, start: Sequence[float],
                    axes: tuple[str, str] | None = None) -> GreedyMap:
    """The greedy effector of a flat tabular learner (`FlatQAgent`, `SarsaLambdaAgent`:
    `world`, `goal`, `values(state)`, `spec.initial_value`) over two state variables, the
    others fixed at `start`: the effector of highest Q, GOAL_HOLDS where its goal holds,
    UNLEARNED where its Q row is still the initial value and TIED where several effectors
    share the highest Q.

    Without `axes` the first two variables of the world's space are shown (`_first_two`: the
    rod's base x by y, the arm's first two joints): a flat learner attends to every variable
    alike, so the most-changing pair would mostly pick out the edge of what it has visited.
    """
    world, initial = agent.world, agent.spec.initial_value
    space = world.space

    def choose(state: tuple) -> int:
        if world.goal_holds(state, agent.goal):
            return GOAL_HOLDS
        q = agent.values(state)
        if np.all(q == initial):
            return UNLEARNED
        best = np.flatnonzero(q == q.max())
        return int(best[0]) if len(best) == 1 else TIED

    axes = axes or _first_two(space)
    xs, ys, ops = _map(space, choose, start, axes)
    return GreedyMap(name, {}, axes[0], axes[1], xs, ys, ops, [e.name for e in world.effectors])


def induced_map(agent: Any, name: str, start: Sequence[float],
                axes: tuple[str, str] | None = None) -> GreedyMap:
    """The effector a `PlanLearnedAgent`'s induced policy for its own goal decides where it is
    confident, over two state variables, the others fixed at `start`: GOAL_HOLDS where the
    goal holds, PLANS where the policy is not confident (or, before any fit, anywhere): there
    the agent plans. The map is of the policy alone: even a confident step is taken only where
    the agent's table predicts it brings the goal closer (`PlanLearnedAgent._progress`).

    For a goal on a derived quantity (the rod's tip at a target) the policy is the one of that
    goal's values, the one the agent acts from. Without `axes` the flat learners' pair is shown
    (`_first_two`): both act on the world's effectors toward the same goal, so one pair lets a
    reader set the two maps side by side.
    """
    world, goal = agent.world, dict(agent.goal)
    space, operators = world.space, [e.name for e in world.effectors]

    def choose(state: tuple) -> int:
        if world.goal_holds(state, goal):
            return GOAL_HOLDS
        return _induced(agent, state, goal, operators)

    axes = axes or _first_two(space)
    xs, ys, ops = _map(space, choose, start, axes)
    return GreedyMap(name, {}, axes[0], axes[1], xs, ys, ops, operators, "induced")


def greedy_figure(m: GreedyMap, start: dict[str, float], name: str,
                  operator_colors: dict[str, str]) -> str:
    """A greedy map as a heat map coloured by operator (`operator_colors`, shared by every
    panel so one operator has one colour), with a legend of operator names and the start
    state marked."""
    present = sorted(set(m.ops.ravel().tolist()), key=lambda c: (c < 0, abs(c)))
    names = [m.operators[c] if c >= 0 else _SPECIAL[c][0] for c in present]
    colors = [operator_colors[m.operators[c]] if c >= 0 else _SPECIAL[c][1] for c in present]
    codes = np.vectorize({c: k for k, c in enumerate(present)}.get)(m.ops)
    fig = Figure(figsize=(5.6, 3.6), layout="constrained")
    ax = fig.subplots()
    (x0, x1), (y0, y1) = _extent(m.xs), _extent(m.ys)
    ax.imshow(codes, cmap=ListedColormap(colors), vmin=-0.5, vmax=len(colors) - 0.5,
              origin="lower", extent=(x0, x1, y0, y1), aspect="auto", interpolation="nearest")
    star, = ax.plot([start[m.x_var]], [start[m.y_var]], marker="*", markersize=12,
                    color="black", markeredgecolor="white", linestyle="none", label="plan start")
    ax.set_xlabel(f"{m.x_var} (state units)")
    ax.set_ylabel(f"{m.y_var} (state units)")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    bound = f" ({assignments(m.binding)})" if m.binding else ""
    ax.set_title(f"{m.activity}{bound}: " + (
        "greedy operator" if m.chooser == "greedy" else "induced policy's operator"), fontsize=9)
    handles = [Patch(fc=c, ec="0.4", label=n) for c, n in zip(colors, names)] + [star]
    ax.legend(handles=handles, fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1),
              borderaxespad=0, title="operator", title_fontsize=7)
    return figure_svg(fig, name)


def _extent(centres: np.ndarray) -> tuple[float, float]:
    """The outer edges of a row of equally spaced cell centres, for imshow's extent."""
    c = np.asarray(centres, dtype=float)
    half = (c[1] - c[0]) / 2 if len(c) > 1 else 0.5
    return float(c[0] - half), float(c[-1] + half)
