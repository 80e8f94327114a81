"""labels.label_box and labels.free_of_each_other: the boxes the scene's labels are kept apart by (issue 23, item
11), checked on hand-computed cases."""
from __future__ import annotations

import numpy as np

from app.gui.labels import LABEL_PX, free_of_each_other, label_box


def test_a_box_sits_where_its_anchor_says():
    """'R1' at font scale 1 and 0.01 m per px: 1.35 * 12 px high, (0.62 * 2 + 0.6) * 12 px wide."""
    h, w = 1.35 * LABEL_PX * 0.01, (0.62 * 2 + 0.6) * LABEL_PX * 0.01
    assert np.allclose(label_box((1.0, 2.0), "R1", "bottom-center", 1.0, 0.01), [1 - w / 2, 2, 1 + w / 2, 2 + h])
    assert np.allclose(label_box((1.0, 2.0), "R1", "top-center", 1.0, 0.01), [1 - w / 2, 2 - h, 1 + w / 2, 2])
    assert np.allclose(label_box((1.0, 2.0), "R1", "center-left", 1.0, 0.01), [1, 2 - h / 2, 1 + w, 2 + h / 2])
    assert np.allclose(label_box((1.0, 2.0), "R1", "center-right", 2.0, 0.01),
                       [1 - 2 * w, 2 - h, 1, 2 + h])


def test_the_first_ones_win_and_touching_is_not_overlapping():
    boxes = np.array([[0, 0, 2, 1],        # kept: the first
                      [1, 0.5, 3, 1.5],    # overlaps the first: hidden
                      [2, 0, 4, 1],        # touches the first only along an edge: kept
                      [2.5, 1.2, 3.5, 2],  # overlaps only the hidden second one: kept
                      [3, 0.5, 5, 1.1]])   # overlaps the third and the fourth
    assert free_of_each_other(boxes).tolist() == [True, False, True, True, False]
    assert free_of_each_other(np.zeros((0, 4))).tolist() == []
