import numpy as np
import pytest
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from addon.core import multigrid
from addon.core.multigrid import MultigridSolver, _strong_graph, aggregate, one_solve
from addon.core.spherical_init import initial_embedding
from addon.core.parameterize import REWEIGHTINGS
from tests.conftest import data_path
from tests.meshdata import load


def grid_laplacian(side, pinned_rows=1):
    """The 5-point Laplacian of a side × side grid with its first ``pinned_rows`` rows pinned
    (removed, their couplings kept on the diagonal): SPD, like a Tutte system."""
    path = sp.diags([-np.ones(side - 1), -np.ones(side - 1)], [-1, 1])
    adjacency = -(sp.kron(sp.eye(side), path) + sp.kron(path, sp.eye(side)))
    L = sp.diags(np.asarray(adjacency.sum(axis=1)).ravel()) - adjacency
    free = np.arange(pinned_rows * side, side * side)
    return sp.csr_matrix(L.tocsr()[free][:, free])


def test_aggregates_of_a_path_are_contiguous_runs_around_independent_roots():
    n = 50
    G = _strong_graph(sp.diags([-np.ones(n - 1), 2 * np.ones(n), -np.ones(n - 1)], [-1, 0, 1]).tocsr())
    label, count = aggregate(G)
    assert sorted(set(label)) == list(range(count))
    for k in range(count):
        members = np.flatnonzero(label == k)
        assert np.array_equal(members, np.arange(members[0], members[-1] + 1))
        assert 2 <= len(members) <= 5  # a root, its two neighbours, and at most two stragglers
    # Roots are three or more apart, so a path of 50 has between 10 and 17 aggregates.
    assert 10 <= count <= 17


def test_every_aggregate_of_a_grid_is_connected_and_the_grid_coarsens_about_tenfold():
    G = _strong_graph(grid_laplacian(40))
    label, count = aggregate(G)
    assert label.min() == 0 and label.max() == count - 1
    for k in range(count):
        members = np.flatnonzero(label == k)
        assert connected_components(G[members][:, members], directed=False)[0] == 1
    assert 5 <= G.shape[0] / count <= 15


def test_isolated_unknowns_are_their_own_aggregates():
    label, count = aggregate(_strong_graph(sp.identity(6, format="csr")))
    assert count == 6 and sorted(label) == list(range(6))


def test_solution_matches_a_factorization_for_one_and_several_right_hand_sides():
    A = grid_laplacian(80)
    rng = np.random.default_rng(1)
    B = rng.standard_normal((A.shape[0], 3))
    B[:, 2] = 0.0  # a zero column stays zero
    solver = MultigridSolver(A)
    assert len(solver.levels) >= 1
    X = solver.solve(B)
    exact = sp.linalg.spsolve(A.tocsc(), B[:, :2])
    assert np.abs(X[:, :2] - exact).max() <= 1e-9 * np.abs(exact).max()
    assert not X[:, 2].any()
    assert 3 <= solver.iterations <= 40  # preconditioned: plain CG needs hundreds here
    assert np.abs(solver.solve(B[:, 0]) - exact[:, 0]).max() <= 1e-9 * np.abs(exact).max()


def test_iterations_hardly_grow_with_the_grid():
    counts = []
    for side in (40, 80, 160):
        solver = MultigridSolver(grid_laplacian(side))
        solver.solve(np.ones(solver.A.shape[0]))
        counts.append(solver.iterations)
    assert counts[-1] <= counts[0] + 8, counts


def test_a_solve_that_does_not_converge_falls_back_to_the_factorization():
    A = grid_laplacian(60)
    b = np.random.default_rng(2).standard_normal(A.shape[0])
    solver = MultigridSolver(A, max_iterations=1)
    assert np.allclose(A @ solver.solve(b), b, rtol=0, atol=1e-9)


def test_one_solve_is_exact_on_either_side_of_the_crossover(monkeypatch):
    A = grid_laplacian(50)
    b = np.linspace(0.0, 1.0, A.shape[0])
    direct = one_solve(A, b)
    monkeypatch.setattr(multigrid, "WORTH_IT_ABOVE", 0)
    assert np.abs(one_solve(A, b) - direct).max() <= 1e-10


@pytest.mark.parametrize("name", ["bunny.obj", "decimated-max.obj"])
def test_a_multigrid_start_is_the_factorized_start(monkeypatch, name):
    V, F = load(data_path("meshes", name))
    S_direct, direct = initial_embedding(V, F, reweightings=REWEIGHTINGS)
    monkeypatch.setattr(multigrid, "WORTH_IT_ABOVE", 0)
    S, report = initial_embedding(V, F, reweightings=REWEIGHTINGS)
    assert report == direct or (report.flips == 0 and report.pin == direct.pin)
    assert report.flips == 0
    assert np.abs(S - S_direct).max() < 1e-6
