"""The solvers on the field's standard ``.pomdp`` files.

The files' licences do not allow copying them into the project: the tests read them from the
workplace's shared folder (``../shared/data/pomdp-benchmarks`` beside the checkout) and skip, saying
why, where it is absent.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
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
    from tests.support.models import tiger

    assert not terminal_states(tiger()).any()
    model = read_pomdp(_file("Hallway.pomdp"))
    assert np.flatnonzero(terminal_states(model)).tolist() == [56, 57, 58, 59]


def test_tagavoids_tagged_states_are_terminal_though_moving_there_still_costs():
    """Also found (issue 27): TagAvoid's 29 tagged states absorb every action, and there the moves
    cost 1 and Catch nothing — a best reward of 0: terminal, as Tag's all-zero tagged state is."""
    import numpy as np

    from policies.pomdp.simulation import terminal_states

    model = read_pomdp(_file("TagAvoid.pomdp"))
    terminal = np.flatnonzero(terminal_states(model))
    assert len(terminal) == 29 and terminal[:3].tolist() == [29, 59, 89]
    assert (model.R[:, terminal].max(axis=0) == 0).all() and (model.R[:4, terminal] == -1).all()


def _example_files() -> list[Path]:
    if not BENCHMARKS.is_dir():
        pytest.skip(f"{BENCHMARKS} is not here (the standard .pomdp files are read from the shared folder, not copied)")
    return sorted(p for p in BENCHMARKS.iterdir() if p.suffix.lower() == ".pomdp")


def test_every_example_file_is_read_and_solved_or_refused_naming_its_line():
    """No file of the example sets ends in a traceback: each parses (and Perseus runs on it) or is
    refused with a one-line reason that names the line and the construct."""
    from policies.errors import GroundhogError

    refused, undiscounted = {}, {}
    for path in _example_files():
        try:
            model = read_pomdp(path)
        except GroundhogError as exc:
            refused[path.name] = str(exc)
            continue
        try:
            solution = solve_perseus(model, n_beliefs=20, seed=0, max_iterations=2)
        except GroundhogError as exc:
            undiscounted[path.name] = str(exc)
            continue
        assert np.isfinite(solution.policy.vectors).all(), path.name
    for name, reason in refused.items():
        assert re.search(r": line \d+: ", reason) and "\n" not in reason, (name, reason)
    # ejs4–ejs7 write `values: rewards`, which the format's grammar does not have (reward | cost)
    assert sorted(refused) == ["ejs4.POMDP", "ejs5.POMDP", "ejs6.POMDP", "ejs7.POMDP"], refused
    # discount 1: an endless run has no finite value; Perseus says so instead of "converging"
    # (bridge-repair once stopped after one stage at V(b0) = −4018 while its runs averaged −492,498)
    assert sorted(undiscounted) == [
        "bridge-repair.POMDP",
        "concert.POMDP",
        "ejs1.POMDP",
        "ejs2.POMDP",
        "ejs3.POMDP",
        "manuel-hartman.2013-09-19.POMDP",
    ], undiscounted
    assert all(r.startswith("discount 1: ") and "\n" not in r for r in undiscounted.values()), undiscounted


def test_an_undiscounted_model_is_solved_for_a_finite_horizon_and_refused_without_one():
    from policies.errors import ModelError
    from policies.pomdp import solve_exact

    model = read_pomdp(_file("ejs1.POMDP"))
    assert model.discount == 1.0
    with pytest.raises(ModelError, match="give a finite horizon"):
        solve_exact(model)
    short, longer = solve_exact(model, horizon=3), solve_exact(model, horizon=6)
    b0 = model.start_belief()
    assert np.isfinite(short.policy.value(b0)) and np.isfinite(longer.policy.value(b0))


#: V*(b0) where exact value iteration converges in seconds (pomdp-solve's incremental pruning agrees
#: on tiger.95 and cheese.95; 1d and parr95.95 are this package's exact solver, tol 1e-9).
SMALL = {"tiger.95.POMDP": 19.3713684, "cheese.95.POMDP": CHEESE_EXACT}


@pytest.mark.parametrize("name", sorted(SMALL))
def test_perseus_is_a_lower_bound_close_to_the_exact_value(name):
    model = read_pomdp(_file(name))
    solution = solve_perseus(model, n_beliefs=500, seed=0, tol=1e-6)
    value = solution.policy.value(model.start_belief())
    assert solution.converged
    assert SMALL[name] - 0.02 * abs(SMALL[name]) < value <= SMALL[name] + 1e-6, value


@pytest.mark.slow
@pytest.mark.parametrize("name", ["Hallway.pomdp", "Hallway2.pomdp"])
def test_perseus_on_the_hallways_converges_to_a_real_value_for_every_seed(name):
    """With the old stage rule, 5 of 6 seeds at 300 beliefs (2–3 of 10 at 1000) stopped after one stage at V = 0."""
    model = read_pomdp(_file(name))
    for seed in range(10):
        solution = solve_perseus(model, n_beliefs=100, seed=seed, tol=1e-2)
        assert solution.converged and solution.iterations > 20, (seed, solution.iterations)
        assert solution.policy.value(model.start_belief()) > 0.05, seed


def test_the_sparse_backup_is_the_dense_one():
    """Large sparse models are backed up through sparse matrices; same vectors, same actions."""
    from policies.pomdp import POMDP, AlphaVectorPolicy, ObservationModel, RewardModel, TransitionModel, sample_beliefs
    from policies.pomdp.perseus import SPARSE_STATES, _Backup

    rng = np.random.default_rng(3)
    S, A, Z = SPARSE_STATES + 50, 3, 4
    T = np.zeros((A, S, S))
    for a in range(A):
        for s in range(S):
            nxt = rng.choice(S, size=3, replace=False)
            T[a, s, nxt] = rng.dirichlet(np.ones(3))
    O = rng.dirichlet(np.ones(Z), size=(A, S))
    R = rng.normal(size=(A, S))
    model = POMDP(TransitionModel(T), ObservationModel(O), RewardModel(R), discount=0.9, start=np.eye(S)[0])
    beliefs = sample_beliefs(model, 200, rng)
    policy = AlphaVectorPolicy(rng.normal(size=(40, S)), rng.integers(A, size=40))
    backup = _Backup(model, beliefs)
    assert backup.sparse
    alpha, action = backup(policy)
    backup.sparse = False
    dense_alpha, dense_action = backup(policy)
    assert (action == dense_action).all()
    assert np.abs(alpha - dense_alpha).max() < 1e-10


def test_pomdp_solve_takes_a_horizon_for_an_undiscounted_file(tmp_path, capsys):
    from groundhog.cli import main

    out = tmp_path / "ejs1.alpha"
    assert main(["pomdp", "solve", str(_file("ejs1.POMDP")), "--out", str(out), "--no-progress"]) == 2
    assert "--method exact --horizon H" in capsys.readouterr().err  # Perseus refuses, and says what works
    assert (
        main(
            [
                "pomdp",
                "solve",
                str(_file("ejs1.POMDP")),
                "--out",
                str(out),
                "--method",
                "exact",
                "--horizon",
                "4",
                "--no-progress",
            ]
        )
        == 0
    )
    assert "converged after 4 iterations" in capsys.readouterr().out and out.exists()
    assert main(["pomdp", "solve", str(_file("ejs1.POMDP")), "--out", str(out), "--horizon", "4"]) == 2
    assert "--horizon goes with --method exact" in capsys.readouterr().err
