"""Graph properties: Laplacian rows sum to zero; spanning tree <=> F invertible (Lemma 1 and its converse)."""
import numpy as np
from hypothesis import given, settings, strategies as st
from hypothesis.extra.numpy import arrays

from core.graph import (f_eigenvalues, has_spanning_tree, laplacian, pinned_laplacian, reachable_from_leader,
                        unreachable_followers)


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
