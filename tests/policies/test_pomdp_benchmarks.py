"""The solvers on the field's standard ``.pomdp`` files.

The files' licences do not allow copying them into the project: the tests read them from the
workplace's shared folder (``../shared/data/pomdp-benchmarks`` beside the checkout) and skip, saying
why, where it is absent.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from policies.pomdp import solve_perseus
from record.importers import read_pomdp
from tests.conftest import REPO

BENCHMARKS = REPO.parent / "shared" / "data" / "pomdp-benchmarks"


def _file(name: str) -> Path:
    path = BENCHMARKS / name
    if not path.exists():
        pytest.skip(f"{path} is not here (the standard .pomdp files are read from the shared folder, not copied)")
    return path


CHEESE_EXACT = 3.486188  # V*(b0) of cheese.95 (pomdp-solve, incremental pruning)


@pytest.mark.parametrize("seed", range(10))
def test_perseus_does_not_stop_at_zero_when_the_smallest_reward_is_zero(seed):
    """cheese.95: rewards ≥ 0, so Perseus starts from the floor 0; with the old stage rule a first
    vector worth 0 at every belief ended the solve at V = 0 for 6 of these 10 seeds."""
    model = read_pomdp(_file("cheese.95.POMDP"))
    solution = solve_perseus(model, n_beliefs=300, seed=seed, tol=1e-6)
    value = solution.policy.value(model.start_belief())
    assert solution.converged and solution.residual <= 1e-6
    assert CHEESE_EXACT - 0.05 < value <= CHEESE_EXACT + 1e-6, value  # a lower bound, close to V*


NEAR_STOCHASTIC = """discount: 0.95
values: reward
states: 3
actions: 2
observations: 2
start: 0.333333 0.333333 0.3333335
T: 0
0.333333 0.333333 0.333333
0.333333 0.333333 0.333333
0.333333 0.333333 0.333333
T: 1 identity
O: * : 0 0.5 0.5
O: * : 1 0.5 0.5
O: * : 2 0.9 0.1
R: 1 : 2 : * : * 1
"""


def test_rows_that_sum_to_one_within_the_readers_tolerance_are_distributions_for_the_solvers(tmp_path):
    """Rows of 0.333333 (as ``1d`` writes them) and a start belief off by 5e-7 (as ``TagAvoid``'s):
    accepted by the reader, rescaled once by the model, and sampled from without numpy's
    'probabilities do not sum to 1'."""
    path = tmp_path / "near.pomdp"
    path.write_text(NEAR_STOCHASTIC)
    model = read_pomdp(path)
    assert abs(model.T[0].sum(axis=1) - 1).max() < 1e-15 and abs(model.start_belief().sum() - 1) < 1e-15
    solution = solve_perseus(model, n_beliefs=100, seed=0, tol=1e-6)
    assert solution.converged and solution.policy.value(model.start_belief()) > 0


def test_1d_solves():
    model = read_pomdp(_file("1d.POMDP"))
    solution = solve_perseus(model, n_beliefs=200, seed=0, tol=1e-6)
    assert solution.converged and solution.policy.value(model.start_belief()) > 1.0


def test_hallways_goal_states_are_its_terminal_states():
    """Hallway resets to the start belief from its four goal states; Tiger has no terminal state
    (opening a door resets, listening does not)."""
    import numpy as np

    from policies.pomdp.simulation import terminal_states
    from tests.policies.test_pomdp import tiger

    assert not terminal_states(tiger()).any()
    model = read_pomdp(_file("Hallway.pomdp"))
    assert np.flatnonzero(terminal_states(model)).tolist() == [56, 57, 58, 59]
