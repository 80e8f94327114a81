"""The Graph tab: the spanning-tree line, adjacency A as toggles, pinning B, one edge, named topologies."""
from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import viser

import core

from .. import intents as it
from ..design_edits import TOPOLOGIES
from .design import robot_options
from .wiring import Wiring, set_if_changed

MATRIX_MAX = 10          # up to this many followers the whole adjacency matrix is shown as toggles


def spanning_text(A: np.ndarray, B: np.ndarray) -> str:
    """The spanning-tree line: yes, or which followers the leader cannot reach."""
    un = core.graph.unreachable_followers(A, B)
    if not un:
        return "Spanning tree: **yes**, the leader reaches every follower."
    return "**No spanning tree: the leader cannot reach " + ", ".join(f"R{i}" for i in un) + "**"


def row_labels(i: int, A: np.ndarray) -> tuple[str, ...]:
    """Row i of A as toggle labels: '●j' Ri listens to Rj, '○j' it does not, '·i' itself."""
    return tuple(("·" if j == i else ("●" if A[i, j] > 0 else "○")) + f"{j + 1}" for j in range(len(A)))


def pin_labels(B: np.ndarray) -> tuple[str, ...]:
    """B as toggle labels: '●i' pinned, '○i' not."""
    return tuple(("●" if b > 0 else "○") + f"{i + 1}" for i, b in enumerate(B))


def in_neighbours_text(A: np.ndarray) -> str:
    """Every receiver's in-neighbours, compact: 'R2 ← R1, R5 · R3 ← (none) · …'."""
    parts = []
    for i in range(len(A)):
        src = [f"R{j + 1}" for j in np.flatnonzero(A[i] > 0)]
        parts.append(f"R{i + 1}\u00a0←\u00a0" + (",\u00a0".join(src) if src else "(none)"))
    return " · ".join(parts)        # no-break spaces: an entry is not split over two lines


class GraphPanel:
    """Handles: status (markdown), rows (one button group per shown row of A; beyond MATRIX_MAX followers
    one row, chosen with row_chooser, under the in-neighbour listing), pins (B), edge_from / edge_to /
    edge_button (one edge), topology (buttons). rows_shown: the receiver each of rows edits."""

    def __init__(self, gui: viser.GuiApi, wiring: Wiring, M: int):
        self.gui, self.wiring = gui, wiring
        self.status = gui.add_markdown("")
        gui.add_markdown("**Adjacency A** (rows = receivers): in row Ri, button j● means Ri listens to Rj (arrow "
                         f"Rj → Ri). Click to toggle. Beyond {MATRIX_MAX} followers: every receiver's list, and one "
                         "row to edit at a time.")
        self.adj_folder = gui.add_folder("A: who listens to whom", expand_by_default=True)
        gui.add_markdown("**Pinning B**: the leader talks to the followers marked ●.")
        self.pin_folder = gui.add_folder("B: leader → follower", expand_by_default=True)
        with gui.add_folder("One edge (handy for many robots)", expand_by_default=True):
            opts = robot_options(M)
            self.edge_from = gui.add_dropdown("From", opts, initial_value=opts[0])
            self.edge_to = gui.add_dropdown("To", opts[1:], initial_value=opts[1])
            self.edge_button = gui.add_button("Toggle edge From → To", icon=viser.Icon.ARROW_RIGHT)
            wiring.on_click(self.edge_button, lambda ev: self.pair_intent())
        self.topology = gui.add_button_group("Topology", TOPOLOGIES, hint="Chain: L→R1→R2→…; Ring: chain closed "
                                             "R_M→R1; Complete: all pairs; Star: leader pins everyone")
        wiring.on_click(self.topology, lambda ev: it.SetTopology(ev.target.value))
        self.rows: list[viser.GuiButtonGroupHandle] = []
        self.rows_shown: list[int] = []
        self.listing: viser.GuiMarkdownHandle | None = None
        self.row_chooser: viser.GuiDropdownHandle | None = None
        self.pins: viser.GuiButtonGroupHandle | None = None

    def pair_intent(self) -> it.Intent:
        """The one-edge editor's choice: From 'Leader' pins To, else To listens to From."""
        src = self.edge_from.options.index(self.edge_from.value) - 1
        dst = self.edge_to.options.index(self.edge_to.value)
        return it.TogglePin(dst) if src < 0 else it.ToggleEdge(receiver=dst, sender=src)

    def rebuild(self, A: np.ndarray, B: np.ndarray, chosen_row: int) -> None:
        """New toggles for M = len(A) followers: every row, or beyond MATRIX_MAX the chosen one."""
        gui, wiring = self.gui, self.wiring
        for h in [*self.rows, self.listing, self.row_chooser, self.pins]:
            if h is not None:
                h.remove()
        self.rows, self.listing, self.row_chooser = [], None, None
        M = len(A)
        with self.adj_folder:
            if M <= MATRIX_MAX:
                self.rows_shown = list(range(M))
            else:       # M rows of M toggles would not fit (nor draw quickly): the list, and one row
                names = robot_options(M)[1:]
                self.listing = gui.add_markdown(in_neighbours_text(A))
                self.row_chooser = gui.add_dropdown("Edit row", names, initial_value=names[chosen_row],
                                                    hint="The receiver whose incoming edges the toggles below edit")
                wiring.on_update(self.row_chooser, lambda ev: it.ChooseAdjRow(names.index(ev.target.value)))
                self.rows_shown = [chosen_row]
            for k, i in enumerate(self.rows_shown):
                bg = gui.add_button_group(f"R{i + 1} ←", row_labels(i, A))
                wiring.on_click(bg, self._toggler(k))
                self.rows.append(bg)
        with self.pin_folder:
            self.pins = gui.add_button_group("Leader →", pin_labels(B))
            pins = self.pins
            wiring.on_click(pins, lambda ev: it.TogglePin(pins.options.index(ev.target.value)))

    def _toggler(self, k: int) -> Callable[[Any], it.Intent | None]:
        return lambda ev: self.toggle_intent(k, ev.target.value)

    def toggle_intent(self, k: int, label: str) -> it.Intent | None:
        """What clicking the button labelled label in shown row k asks (None: the row's own robot)."""
        i = self.rows_shown[k]
        j = self.rows[k].options.index(label)
        return None if i == j else it.ToggleEdge(receiver=i, sender=j)

    def show(self, A: np.ndarray, B: np.ndarray, chosen_row: int) -> None:
        """Toggle labels, the listing and the spanning-tree line for the design's A (M, M) and B (M,)."""
        if self.row_chooser is not None:
            self.rows_shown = [chosen_row]
            set_if_changed(self.row_chooser, "value", self.row_chooser.options[chosen_row])
        for i, bg in zip(self.rows_shown, self.rows, strict=True):
            set_if_changed(bg, "options", row_labels(i, A))
            set_if_changed(bg, "label", f"R{i + 1} ←")
        if self.listing is not None:
            set_if_changed(self.listing, "content", in_neighbours_text(A))
        if self.pins is not None:
            set_if_changed(self.pins, "options", pin_labels(B))
        opts = robot_options(len(A))
        set_if_changed(self.edge_from, "options", opts)
        set_if_changed(self.edge_to, "options", opts[1:])
        set_if_changed(self.status, "content", spanning_text(A, B))
