"""Errors cross process boundaries: a worker's exception must arrive whole in the driver."""

import pickle

from hierarl.errors import DivergenceError, PlanningError, SpecError


def test_errors_survive_pickling_with_their_fields_and_messages():
    for error in (DivergenceError("Grasp", "aperture+1", 125, 1.2e6),
                  PlanningError("no plan reduces distance", goal={"distance": 0},
                                difference=("distance", 5)),
                  SpecError("alpha: got 2; valid values are (0, 1]")):
        copy = pickle.loads(pickle.dumps(error))
        assert type(copy) is type(error) and str(copy) == str(error)
        assert vars(copy) == vars(error)
