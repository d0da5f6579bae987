"""A list of `ObliqueLinearTree`s as flat arrays that compiled code reads and writes.

The compiled decision loop (`hierarl.activities.compiled`) predicts and learns with many
trees, one per (activity, operator), without a Python call per tree. `TreeArrays` lays their
state out for it (`_kernels.trees_predict` / `tree_learn` read `arrays`, a `Trees`):

* the routing of every tree -- for each node its leaf number, or its children, hyperplane
  normal and offset -- copied into arrays, and copied again for a tree whenever Python code
  may have changed it (`load`, after a split check);
* every leaf's coefficients and ring buffer in four flat stores, each leaf a contiguous piece:
  the Python leaf's own `coef`, `buf_x`, `buf_y`, `buf_t` are made views of its pieces
  (C-ordered, of their own shape), so an update in compiled code is an update of the tree,
  with no copy either way, and Python's split search reads the very bytes the kernel wrote. A
  leaf keeps its pieces for life; a leaf that Python code gave new arrays (a split's children,
  a re-fit's coefficients) has them copied into its pieces at `load`;
* the leaves' and trees' scalars (intercept, buffer size and position, split-check countdown,
  the tree's clock) in arrays that are the truth while compiled code runs, and that `save`
  writes back into the Python objects (`save_dirty`: only the leaves that learned).

The split search stays Python: at a due check the caller `save`s the tree, runs
`ObliqueLinearTree._check` on the leaf, and `load`s the tree. After `save_dirty` the Python
trees are complete and current: a checkpoint pickles them (a view pickles as its own data),
never these arrays, which are rebuilt after a load.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

from hierarl.approximators.tree import ObliqueLinearTree

__all__ = ["TreeArrays", "Trees", "ROOT", "FEATURES", "BUFFER", "EVERY", "CLOCK", "LEAF",
           "LEFT", "RIGHT", "SIZE", "POS", "COUNTDOWN", "DIRTY", "COEF_AT", "BUF_AT", "Y_AT"]

Trees = namedtuple("Trees", ["tree", "learning_rate", "node", "split", "leaf", "intercept",
                             "coef", "buf_x", "buf_y", "buf_t"])
"""What the kernels see of `TreeArrays`: per tree a row of `tree` (columns `ROOT` ... `CLOCK`)
and its `learning_rate`; per node a row of `node` (`LEAF`, `LEFT`, `RIGHT`) and of `split`
(offset, then the normal); per leaf a row of `leaf` (`SIZE` ... `Y_AT`) and its `intercept`;
then the four stores of the leaves' coefficients, buffered inputs, targets, arrival times."""

# columns of `tree`: root node, input width, buffer size, check period, clock
ROOT, FEATURES, BUFFER, EVERY, CLOCK = range(5)
# columns of `node`: its leaf (>= 0) or -1, its children
LEAF, LEFT, RIGHT = range(3)
# columns of `leaf`: ring-buffer size and position, split-check countdown, learned since the
# last write-back, where its coefficients, inputs and targets (and arrival times) start
SIZE, POS, COUNTDOWN, DIRTY, COEF_AT, BUF_AT, Y_AT = range(7)

# the stores' dtypes; `buf_t` is laid out as `buf_y` (one entry per buffered sample)
_STORES = {"coef": np.float64, "buf_x": np.float64, "buf_y": np.float64, "buf_t": np.int64}


class TreeArrays:
    """The trees `trees`, numbered 0.. in order, as `Trees` arrays (`arrays`).

    Every tree must be an allocated `ObliqueLinearTree` (built with `n_features`). Building
    this makes the trees' leaves views of its stores (values unchanged)."""

    def __init__(self, trees: list[ObliqueLinearTree]):
        self.trees = list(trees)
        n = len(self.trees)
        width = max(t.n_features_in_ for t in self.trees)
        self._tree = np.zeros((n, 5), np.int64)
        for j, t in enumerate(self.trees):
            self._tree[j, [FEATURES, BUFFER, EVERY]] = (t.n_features_in_, t.buffer_size,
                                                        t.check_every)
        self._learning_rate = np.array([t.learning_rate for t in self.trees], np.float64)
        self._node_slots: list[list[int]] = [[] for _ in range(n)]
        self._n_nodes = 0
        self._node = np.full((2 * n, 3), -1, np.int64)
        self._split = np.zeros((2 * n, 1 + width))
        self.leaves: list = []  # leaf number -> the Python leaf (`tree._Node`) holding it
        self._tree_of: list[int] = []  # leaf number -> its tree
        self._views: list[tuple] = []  # leaf number -> the views its Python leaf was given
        self._leaves_of: list[set[int]] = [set() for _ in range(n)]  # tree -> leaf numbers
        self._number: dict[int, int] = {}  # id(Python leaf) -> its leaf number
        self._free: dict[tuple[int, int], list[int]] = {}  # (width, buffer) -> freed numbers
        self._leaf = np.zeros((n, 7), np.int64)
        self._intercept = np.zeros(n)
        need = dict.fromkeys(("coef", "buf_x", "buf_y"), 0)
        for t in self.trees:  # room for every tree's leaves now, and as many again
            d, b, leaves = t.n_features_in_, t.buffer_size, 2 * t.n_leaves_
            need["coef"] += leaves * d
            need["buf_x"] += leaves * d * b
            need["buf_y"] += leaves * b
        self._stores = {name: np.zeros(need["buf_y" if name == "buf_t" else name], dtype)
                        for name, dtype in _STORES.items()}
        self._used = dict.fromkeys(need, 0)
        self.arrays: Trees
        for j in range(n):
            self._fill(j)
        self._saved_clocks = self._tree[:, CLOCK].copy()  # what the Python trees hold
        self._publish()

    def _publish(self) -> None:
        self.arrays = Trees(self._tree, self._learning_rate, self._node, self._split,
                            self._leaf, self._intercept, **self._stores)

    # -- numbering -----------------------------------------------------------------------------

    def _node_number(self, j: int, k: int) -> int:
        """The `k`-th node number of tree `j` (in preorder), allocated if new."""
        slots = self._node_slots[j]
        if k < len(slots):
            return slots[k]
        number = self._n_nodes
        self._n_nodes += 1
        if number >= self._node.shape[0]:
            self._node = _grown(self._node, 2 * number, fill=-1)
            self._split = _grown(self._split, 2 * number)
        slots.append(number)
        return number

    def _leaf_number(self, j: int, node) -> int:
        """`node`'s leaf number: a leaf keeps its number (and its pieces of the stores) for
        life; a new one takes a freed number of its shape, or a new number with new pieces
        (the stores grown where full)."""
        number = self._number.get(id(node))
        if number is not None and self.leaves[number] is node:
            return number
        tree = self.trees[j]
        shape = (tree.n_features_in_, tree.buffer_size)
        free = self._free.get(shape)
        if free:
            number = free.pop()
        else:
            number = len(self.leaves)
            self.leaves.append(None)
            self._tree_of.append(j)
            self._views.append(())
            if number >= self._leaf.shape[0]:
                self._leaf = _grown(self._leaf, 2 * number)
                self._intercept = _grown(self._intercept, 2 * number)
            d, b = shape
            for name, size, column in (("coef", d, COEF_AT), ("buf_x", d * b, BUF_AT),
                                       ("buf_y", b, Y_AT)):
                self._leaf[number, column] = self._claim(name, size)
        self.leaves[number] = node
        self._tree_of[number] = j
        self._leaves_of[j].add(number)
        self._number[id(node)] = number
        return number

    def _claim(self, name: str, size: int) -> int:
        """The start of `size` new entries of store `name` (`buf_y` claims for `buf_t` too)."""
        start = self._used[name]
        if start + size > self._stores[name].shape[0]:
            old = {}
            for store in ((name,) if name != "buf_y" else ("buf_y", "buf_t")):
                old[store] = self._stores[store]
                self._stores[store] = _grown(old[store], 2 * (start + size))
            for number, node in enumerate(self.leaves):  # views of an old store move over;
                if node is None or node.normal is not None:  # new arrays wait for `_adopt`
                    continue
                views = []
                for (attribute, piece, shape), view in zip(self._pieces(number),
                                                           self._views[number]):
                    if getattr(node, attribute) is view and view.base is old.get(attribute):
                        view = piece.reshape(shape)
                        setattr(node, attribute, view)
                    views.append(view)
                self._views[number] = tuple(views)
        self._used[name] = start + size
        return start

    def _pieces(self, number: int) -> list[tuple[str, np.ndarray, tuple]]:
        """Leaf `number`'s (attribute, piece of its store, shape) for its four arrays."""
        tree = self.trees[self._tree_of[number]]
        d, b = tree.n_features_in_, tree.buffer_size
        c, x, y = self._leaf[number, [COEF_AT, BUF_AT, Y_AT]].tolist()
        s = self._stores
        return [("coef", s["coef"][c:c + d], (d,)), ("buf_x", s["buf_x"][x:x + d * b], (b, d)),
                ("buf_y", s["buf_y"][y:y + b], (b,)), ("buf_t", s["buf_t"][y:y + b], (b,))]

    def _adopt(self, number: int, node) -> None:
        """Copy whichever of `node`'s arrays are not the views it was given (new arrays from
        Python code) into leaf `number`'s pieces, then give it the views."""
        views = self._views[number]
        if len(views) == 4 and all(getattr(node, name) is view
                                   for name, view in zip(_STORES, views)):
            return
        given = []
        for (name, piece, shape), view in zip(self._pieces(number), views or (None,) * 4):
            array = getattr(node, name)
            if array is not view:
                piece[:] = array.reshape(-1)
            given.append(piece.reshape(shape))
            setattr(node, name, given[-1])
        self._views[number] = tuple(given)

    # -- Python trees <-> arrays -------------------------------------------------------------

    def _fill(self, j: int) -> None:
        """Lay tree `j` out from its Python objects: routing, leaves' pieces, scalars."""
        tree = self.trees[j]
        k = 0
        stack = [(tree._root, -1, 0)]  # (node, parent number, 0 left / 1 right)
        leaves = []
        while stack:
            node, parent, side = stack.pop()
            number = self._node_number(j, k)
            k += 1
            if parent < 0:
                self._tree[j, ROOT] = number
            else:
                self._node[parent, LEFT if side == 0 else RIGHT] = number
            if node.normal is not None:
                self._node[number, LEAF] = -1
                self._split[number, 0] = node.offset
                self._split[number, 1:1 + node.normal.shape[0]] = node.normal
                stack += [(node.right, number, 1), (node.left, number, 0)]
            else:
                leaves.append((number, node))
        current = {id(node) for _, node in leaves}
        for number in list(self._leaves_of[j]):  # leaves that split free their numbers
            node = self.leaves[number]
            if id(node) not in current:
                self.leaves[number] = None
                self._views[number] = ()
                self._leaves_of[j].discard(number)
                self._number.pop(id(node), None)
                self._free.setdefault((tree.n_features_in_, tree.buffer_size), []).append(number)
        for node_number, node in leaves:
            number = self._leaf_number(j, node)
            self._node[node_number, LEAF] = number
            self._adopt(number, node)
            self._leaf[number, [SIZE, POS, COUNTDOWN, DIRTY]] = (node.size, node.pos,
                                                                  node.countdown, 0)
            self._intercept[number] = node.intercept
        self._tree[j, CLOCK] = tree._clock

    def check(self, j: int, leaf: int) -> None:
        """Run the split check compiled code found due on leaf `leaf` of tree `j`
        (`ObliqueLinearTree._check`, the Python split search) on the tree written back, and
        read the tree again."""
        self.save(j)
        self.trees[j]._check(self.leaves[leaf])
        self.load(j)

    def load(self, j: int) -> None:
        """Read tree `j` again from its Python objects, after Python code may have changed it
        (a split check); `arrays` is a new tuple where arrays had to grow."""
        self._fill(j)
        self._publish()

    def save(self, j: int) -> None:
        """Write tree `j`'s scalars back into its Python objects."""
        self.trees[j]._clock = int(self._tree[j, CLOCK])
        self._saved_clocks[j] = self._tree[j, CLOCK]
        for number in self._leaves_of[j]:
            self._save_leaf(number)

    def save_dirty(self) -> None:
        """Write back every leaf that learned since the last save, and every tree's clock."""
        dirty = np.flatnonzero(self._leaf[:len(self.leaves), DIRTY])
        if dirty.size:
            leaves = self.leaves
            scalars = self._leaf[dirty][:, [SIZE, POS, COUNTDOWN]].tolist()
            for number, (size, pos, countdown), intercept in zip(
                    dirty.tolist(), scalars, self._intercept[dirty].tolist()):
                node = leaves[number]
                node.size, node.pos, node.countdown, node.intercept = (size, pos, countdown,
                                                                       intercept)
            self._leaf[dirty, DIRTY] = 0
        clocks = self._tree[:, CLOCK]
        for j in np.flatnonzero(clocks != self._saved_clocks).tolist():
            self.trees[j]._clock = int(clocks[j])
        self._saved_clocks[:] = clocks

    def _save_leaf(self, number: int) -> None:
        node = self.leaves[number]
        node.size, node.pos, node.countdown = self._leaf[number, [SIZE, POS, COUNTDOWN]].tolist()
        node.intercept = float(self._intercept[number])
        self._leaf[number, DIRTY] = 0


def _grown(a: np.ndarray, capacity: int, fill: int = 0) -> np.ndarray:
    """`a` with room for `capacity` rows (the new ones `fill`)."""
    b = np.full((capacity,) + a.shape[1:], fill, a.dtype)
    b[:a.shape[0]] = a
    return b
