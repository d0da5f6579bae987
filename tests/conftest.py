"""Shared fixtures and helpers for the core test suite."""

from __future__ import annotations

import signal
from contextlib import contextmanager

import numpy as np
import pytest

import hierarl as hr
from hierarl.activities.exploration import Exploration


class Scripted(Exploration):
    """Deterministic exploration: returns the indices of `choices` in turn (cyclically).

    Lets a test drive an activity through an exact sequence of operators, independent of Q.
    """

    def __init__(self, choices):
        self.choices = list(choices)
        self.calls = 0

    def select(self, q, rng, trial):
        i = self.choices[self.calls % len(self.choices)]
        self.calls += 1
        return i


@contextmanager
def time_limit(seconds: int):
    """Fail (instead of hanging) if the block runs longer than `seconds` (livelock guard)."""

    def handler(signum, frame):
        raise TimeoutError(f"did not finish within {seconds} s: livelock?")

    old = signal.signal(signal.SIGALRM, handler)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def state_of(world, **values) -> tuple:
    """A gripper-style state tuple from named values (unnamed ones at their lower bound)."""
    unknown = set(values) - set(world.space.names)
    assert not unknown, unknown
    return tuple(values.get(v.name, v.low) for v in world.space)


@pytest.fixture(autouse=True, scope="session")
def _state_directory(tmp_path_factory):
    """The key that signs cells' progress files (`hierarl.experiments.progress`) in a directory
    of this test session, never in the user's home."""
    patch = pytest.MonkeyPatch()
    patch.setenv("HIERARL_STATE_DIR", str(tmp_path_factory.mktemp("state")))
    yield
    patch.undo()


@pytest.fixture
def world() -> hr.GripperBlock:
    return hr.GripperBlock()


@pytest.fixture
def fast_spec() -> hr.QSpec:
    """A cheap spec: one linear unit per operator (the paper's trees stayed single leaves)."""
    return hr.QSpec(approximator=hr.LinearLMS)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)
