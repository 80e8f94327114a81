"""The Help tab: a short tour of the page and the symbols, with the paper's equation numbers."""
from __future__ import annotations

import viser

from .keys import keys_markdown

TOUR = """#### A tour
1. **Run** (top): Play, Pause, Step, Reset; the speed. The status line says where the run is and
   whether the leader reaches every follower.
2. **Design**: drag the coloured rings (the pattern's *slots*) around the leader, even while the run
   plays; switch *Drag* to move start poses. Pick a shape under *Pattern templates*. Click one robot
   and then another to add or remove the arrow between them. *Undo* / *Redo* every edit. Under
   *Bodies and obstacles*, give the robots a body and put obstacles in the way (drag them in the
   *Obstacles* mode); contacts show as red marks and in the status.
3. **Graph**: who listens to whom (matrix *A*, row = receiver) and whom the leader talks to (*B*).
   **Timeline**: the run's changes in time order (the leader's new twist, a new pattern, a link
   dropped, a robot failed), also marked with their times on the leader's dashed planned path in the
   scene and as dashed vertical lines in the plots. Pick one under *Change* to move it in time, edit its
   values or delete it. Step or play to a moment, then *Switch to this pattern here*, *Drop this link
   here* or *Fail this robot here*. *Leader path* gives the leader a circle, a figure-8, an S-curve or a
   straight stretch then a turn, and its schedule as rows (t, v, ω).
4. **Parameters**: horizons, weights, limits, the leader's motion, the scheme and the solver.
5. **Analysis**: the design in words, and the stability curve against *R*.
6. **Plots**: the errors, the inputs with their limits, the shape error and the solver's work.
7. **Presets**: load a bundled design or your own file, save yours, download the run as CSV.
8. **Lesson**: a guided exercise: do what the step says on your own design; the check mark answers after
   each edit, *Hint* helps, and a passed step says what to notice.

A page in the background is not drawn (its run goes on, or pauses with *Pause while hidden* in
Design). In a lecture (`serve --lecture`) the lecturer's page runs the one shared design; a student
watches and can *Fork* a copy of their own.
"""

GLOSSARY = """#### Symbols (Xiao & Chen, IEEE Access 2019)
- **L, R1 … RM**: the leader and the followers (unicycles: speed *v*, turn rate *ω*).
- **slot p_i**: where follower *i* should sit relative to the leader, in metres.
- **A, B**: *a_ij > 0* when robot *i* receives from robot *j*; *b_i > 0* when the leader talks to *i*.
- **F = L + B**: the graph's Laplacian *L* plus the pinning *B*. It is invertible exactly when the leader
  reaches everyone (a spanning tree rooted at the leader).
- **z = (z1, z2, z3)**: each robot's pose after the transform (7), relative to its slot; **α** is the
  transform's constant.
- **e1 = F (θ − θ_L)**: the heading consensus error (16), in rad.
- **e2 = (F ⊗ I₂)(ξ − ξ_L)**, with **ξ = (z2, z3)**: the lateral consensus errors (18), in m; u2 drives z2
  (11), z3 follows.
- **N, N_u**: the prediction and control horizons (steps); **T**: the sampling period (s).
- **Q, R**: the weights on the errors and on the input increments in each robot's cost: a larger *R*
  moves more gently.
- **exchange / hold / drop**: how a robot predicts its neighbours: their broadcast plans, re-solved
  until they agree; their last inputs held (Remark 2); ignored (19).
- **GPNN**: the projection neural network (38)–(40) that solves each robot's quadratic program.
- **spectral radius**: how much the linearised heading errors grow (> 1) or shrink (< 1) per step.
- **schedule, events**: from each row's *t* on the leader drives (*v*, *ω*); at an event's *t* the
  pattern, a weight *a_ij* or *b_i* (0: the link is lost) changes or a follower fails (stops, sends
  nothing). Times fall on the sampling grid *k T*. When *ω_L* changes sign, *s = sign(ω_L)* of the
  transform flips and the z2 errors jump (docs/SCENARIO.md).
- **body radius r**: two robots touch when their centres are closer than 2 r; with *avoid* each follower
  slows down or stops when a contact is due at the next sample (its turn rate stays the MPC's).
"""


class HelpPanel:
    """Handles: tour, glossary (markdown)."""

    def __init__(self, gui: viser.GuiApi):
        self.tour = gui.add_markdown(TOUR)
        self.keys = gui.add_markdown(keys_markdown())
        self.glossary = gui.add_markdown(GLOSSARY)
