"""Graph properties: Laplacian rows sum to zero; spanning tree <=> F invertible (Lemma 1 and its converse)."""
import numpy as np
from hypothesis import given, settings, strategies as st
from hypothesis.extra.numpy import arrays

from core.graph import (f_eigenvalues, has_spanning_tree, hops_from_leader, laplacian, pinned_laplacian,
                        reachable_from_leader, unreachable_followers)


@st.composite
def graphs(draw, max_m=8):
    M = draw(st.integers(1, max_m))
    A = draw(arrays(np.int64, (M, M), elements=st.integers(0, 2))).astype(float)
    np.fill_diagonal(A, 0.0)
    B = draw(arrays(np.int64, (M,), elements=st.integers(0, 1))).astype(float)
    return A, B


@given(graphs())
@settings(max_examples=300, deadline=None)
def test_laplacian_rows_sum_to_zero(g):
    A, _ = g
    assert np.allclose(laplacian(A).sum(axis=1), 0.0)


@given(graphs())
@settings(max_examples=400, deadline=None)
def test_spanning_tree_iff_F_invertible(g):
    A, B = g
    F = pinned_laplacian(A, B)
    invertible = np.linalg.matrix_rank(F) == len(B)
    assert has_spanning_tree(A, B) == invertible


@given(graphs())
@settings(max_examples=200, deadline=None)
def test_unreachable_followers_have_no_path(g):
    A, B = g
    reach = reachable_from_leader(A, B)
    # closure property: a reached follower's listeners are reached; unreached ones are not pinned
    for j in np.flatnonzero(reach):
        assert reach[A[:, j] > 0].all()
    assert not (B[~reach] > 0).any()
    assert unreachable_followers(A, B) == [int(i) + 1 for i in np.flatnonzero(~reach)]


def test_paper_graph(paper):
    """Section VI: D = diag(1, 2, 1, 1, 1), B = diag(1, 0, 0, 0, 0); the leader reaches everyone."""
    assert np.array_equal(np.diag(laplacian(paper.A)), [1, 2, 1, 1, 1])
    assert has_spanning_tree(paper.A, paper.B)
    ev = f_eigenvalues(paper.F)
    assert np.all(ev.real > 0)


def test_named_unreachable():
    A = np.zeros((4, 4))
    A[1, 0] = 1      # R2 listens to R1
    A[3, 2] = 1      # R4 listens to R3, but nobody reaches R3
    B = np.array([1.0, 0, 0, 0])
    assert unreachable_followers(A, B) == [3, 4]
    assert not has_spanning_tree(A, B)


def _hops_by_matrix_powers(A, B):
    """Independent reference: follower i is k hops away when k is the first power at which the leader's
    information, spread by the listening matrix (A > 0), reaches it."""
    M = len(B)
    reach = np.asarray(B) > 0
    hops = np.where(reach, 1, -1)
    for k in range(2, M + 1):
        reach = reach | ((A > 0).astype(int) @ reach.astype(int) > 0)
        hops = np.where((hops < 0) & reach, k, hops)
    return hops


def test_hops_from_leader_known_chain_and_unreachable():
    """Leader -> R1 -> R2 -> R3 (weights 0.5, below 1 on purpose), R4 listens to nobody reached."""
    A = np.zeros((5, 5))
    A[1, 0] = A[2, 1] = 0.5
    A[4, 3] = 0.5         # R5 listens to R4, whom nobody reaches
    B = np.array([0.5, 0, 0, 0, 0])
    assert hops_from_leader(A, B).tolist() == [1, 2, 3, -1, -1]
    B2 = np.array([0.5, 0, 0, 0.5, 0])       # pin R4: R5 is then 2 hops away
    assert hops_from_leader(A, B2).tolist() == [1, 2, 3, 1, 2]


@given(graphs())
@settings(max_examples=200, deadline=None)
def test_hops_from_leader_matches_matrix_powers(g):
    A, B = g
    A = A * 0.5           # weights in (0, 1]: a threshold at 1 instead of 0 would show
    B = B * 0.5
    h = hops_from_leader(A, B)
    assert h.tolist() == _hops_by_matrix_powers(A, B).tolist()
    assert np.array_equal(h > 0, reachable_from_leader(A, B))


def test_f_eigenvalues_sorted_and_size_limit():
    F = np.diag([3.0, 1.0, 2.0])
    F[0, 1] = -1.0
    assert f_eigenvalues(F).tolist() == [1.0, 2.0, 3.0]
    R = np.array([[0.0, -1.0], [1.0, 0.0]]) + np.eye(2)      # 1 +- i: sorted by imaginary part too
    assert f_eigenvalues(R).tolist() == [1 - 1j, 1 + 1j]
    assert f_eigenvalues(np.eye(400)) is not None and len(f_eigenvalues(np.eye(400))) == 400
    assert f_eigenvalues(np.eye(401)) is None and f_eigenvalues(np.eye(5), max_size=4) is None
    assert f_eigenvalues(np.eye(4), max_size=4) is not None
