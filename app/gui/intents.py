"""What the page asks a session to do: one frozen dataclass per intent.

Callbacks turn widget events into these (indices, not display text) and post them; the session's worker
is the only reader. Robots are 0-based follower indices; None (or -1 where a selection is meant) is the
leader. Positions are (x, y) in m, angles in rad unless the name says deg.
"""
from __future__ import annotations

import threading
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from core import Result, Scenario
from core.analysis import Analysis

from .lesson_intents import ChooseLesson, LessonHint, SetStudentName, StudentKnown, UploadLesson
from .timeline_intents import (
    AddEventHere,
    AddScheduleRow,
    ApplyLeaderPath,
    EditEvent,
    EditScheduleRow,
    RemoveEvent,
    RemoveScheduleRow,
    SelectEvent,
)

DragPhase = Literal["start", "update", "end"]
DragMode = Literal["Slots", "Start poses", "Obstacles", "Off"]
ViewKind = Literal["run", "formation", "follow"]
ShowKey = Literal["trails", "prediction", "edges"]


@dataclass(frozen=True)
class Play:
    """Run (or continue) the simulation at the chosen speed."""


@dataclass(frozen=True)
class Pause:
    """Stop advancing the run (it stays where it is)."""
    pass


@dataclass(frozen=True)
class TogglePlay:
    """Pause a playing run, else play it (the Space key)."""


@dataclass(frozen=True)
class Step:
    """Pause and advance one sampling period."""


@dataclass(frozen=True)
class Reset:
    """Back to t = 0 with the current design."""


@dataclass(frozen=True)
class SetSpeed:
    """Simulated seconds per wall-clock second: one of player.SPEEDS ('max': as fast as possible)."""
    speed: str               # one of session.SPEEDS


@dataclass(frozen=True)
class SetDragMode:
    """Which gizmos the mouse drags: the slots, the start poses, or none."""
    mode: DragMode


@dataclass(frozen=True)
class ToggleShow:
    """Show or hide the trails, the predicted run or the edge arrows."""
    what: ShowKey


@dataclass(frozen=True)
class SetView:
    """The camera over the whole run, close on the formation, or following the leader."""
    kind: ViewKind


@dataclass(frozen=True)
class Select:
    """The robot the Design tab edits."""
    robot: int               # -1: the leader


@dataclass(frozen=True)
class SlotDrag:
    """A slot gizmo moved: xy is the new offset from the leader, m."""
    robot: int
    phase: DragPhase
    xy: tuple[float, float]
    t_event: float           # time.perf_counter() when the callback ran


@dataclass(frozen=True)
class StartDrag:
    """A start-pose gizmo moved: xy is the new start position, m."""
    robot: int | None
    phase: DragPhase
    xy: tuple[float, float]
    t_event: float


@dataclass(frozen=True)
class ObstacleDrag:
    """An obstacle's gizmo moved: xy is its new centre, m."""
    index: int               # 0-based
    phase: DragPhase
    xy: tuple[float, float]
    t_event: float


@dataclass(frozen=True)
class SelectObstacle:
    """The obstacle the Design tab edits."""
    index: int


@dataclass(frozen=True)
class AddObstacle:
    """A new obstacle near the leader (bodies switched on if they were off)."""


@dataclass(frozen=True)
class RemoveObstacle:
    """Remove the selected obstacle."""


@dataclass(frozen=True)
class EditObstacle:
    """The selected obstacle's centre (m) or radius (m); None leaves it as it is."""
    xy: tuple[float, float] | None = None
    radius: float | None = None


@dataclass(frozen=True)
class SetBodies:
    """Bodies on (the default radius) or off (the section removed, obstacles with it; Undo brings it back)."""
    on: bool


@dataclass(frozen=True)
class EditSlot:
    """The selected follower's slot offset typed in, m."""
    xy: tuple[float, float]


@dataclass(frozen=True)
class EditStart:
    """The selected robot's start position typed in, m."""
    xy: tuple[float, float]


@dataclass(frozen=True)
class EditHeading:
    """The selected robot's start heading typed in, degrees."""
    degrees: float


@dataclass(frozen=True)
class SetParam:
    """A preset field by dotted path ('mpc.R', 'name'); value as the widget holds it (text boxes give
    text). typed: a keystroke; applied once typing pauses (session.TYPING_PAUSE)."""
    path: str
    value: object
    typed: bool = False


@dataclass(frozen=True)
class ToggleEdge:
    """Receiver i starts or stops listening to sender j (both followers)."""
    receiver: int
    sender: int


@dataclass(frozen=True)
class TogglePin:
    """The leader starts or stops talking to follower (0-based)."""
    follower: int


@dataclass(frozen=True)
class ChooseAdjRow:
    """Large formations: which receiver's row of A the toggles edit."""
    receiver: int


@dataclass(frozen=True)
class SetTopology:
    """Replace A and B by a named topology."""
    kind: str                # one of design_edits.TOPOLOGIES


@dataclass(frozen=True)
class AddFollower:
    """One more follower at a free slot (design_edits.add_follower)."""
    pass


@dataclass(frozen=True)
class RemoveSelected:
    """Remove the selected follower."""
    pass


@dataclass(frozen=True)
class LoadBundled:
    """Load one of the bundled presets, by its label."""
    label: str               # as listed in the Presets tab


@dataclass(frozen=True)
class Upload:
    """Load an uploaded preset file (name as the browser gave it, content bytes)."""
    name: str
    content: bytes


@dataclass(frozen=True)
class SavePreset:
    """Download the design as JSON."""
    pass


@dataclass(frozen=True)
class DownloadCsv:
    """Download the run so far as trajectory.csv."""
    pass


@dataclass(frozen=True)
class ExportReplay:
    """Download the run as one self-contained HTML replay (app.gui.replay)."""


@dataclass(frozen=True)
class ExportAnimation:
    """Download the run as an animation: kind 'gif' or 'mp4', fps frames per simulated second, size (W, H) px."""
    kind: Literal["gif", "mp4"]
    fps: float
    size: tuple[int, int]


@dataclass(frozen=True)
class SavePlot:
    """Download one plot (a PlotSpec key) drawn by matplotlib from the same data: fmt 'png' or 'svg'."""
    key: str
    fmt: Literal["png", "svg"]


@dataclass(frozen=True)
class SaveView:
    """Download the scene as the page shows it now, as PNG (rendered by the page)."""


@dataclass(frozen=True)
class Undo:
    """Back to the design before the last edit (a whole drag is one edit)."""


@dataclass(frozen=True)
class Redo:
    """Forward again to the design an Undo left."""


@dataclass(frozen=True)
class SetPresentation:
    """Presentation mode (projector): larger text and labels, thicker bodies, arrows and lines."""
    on: bool


@dataclass(frozen=True)
class SetWidePlots:
    """The wide plots view: four plots beside the scene (a lecture at 1600 x 900)."""
    on: bool


@dataclass(frozen=True)
class SetLogScale:
    """Plots of |errors| and GPNN iterations on a logarithmic scale."""
    on: bool


@dataclass(frozen=True)
class ApplyTemplate:
    """Replace the pattern's slots by a named shape (design_edits.TEMPLATES), spacing m between robots."""
    kind: str
    spacing: float


@dataclass(frozen=True)
class ClickRobot:
    """A robot's body clicked in the scene (None: the leader): the first click picks the sender, the
    second the receiver, and the edge between them is toggled."""
    robot: int | None


@dataclass(frozen=True)
class Scrub:
    """Show the run as it was at time t (s); a time at the end of the record returns to the live run."""
    t: float


@dataclass(frozen=True)
class KeepGhost:
    """Keep the current design's predicted run as a ghost to compare the next designs with."""


@dataclass(frozen=True)
class ClearGhost:
    pass


@dataclass(frozen=True)
class PredictionReady:
    """The predictor finished generation gen (posted by the predictor thread): the run, and the heading
    loop's spectral radius at each predictor.SWEEP_R (None: not computed)."""
    gen: int
    result: Result
    radii: np.ndarray | None = None
    radii_nu: np.ndarray | None = None         # at N_u = 1..N
    partial: bool = False                      # the first predictor.PREVIEW_S s of a long run; the rest follows


@dataclass(frozen=True)
class PredictionFailed:
    """The predictor's run of generation gen raised error."""
    gen: int
    error: BaseException


@dataclass(frozen=True)
class TabVisibility:
    """The page went off screen (another tab, a minimised window, a locked screen) or came back."""
    visible: bool


@dataclass(frozen=True)
class SetPauseHidden:
    """Pause the run while the page is off screen (on), or let it run undrawn (off)."""
    on: bool


@dataclass(frozen=True)
class AnalysisReady:
    """The design analysis of request gen, made in a worker process (analysis None: it failed, error)."""
    gen: int
    scenario: Scenario
    analysis: Analysis | None
    error: BaseException | None = None


@dataclass(frozen=True)
class ShowAgain:
    """Show the design again: a watching tab of a lecture changed a shared widget, which is refused."""


@dataclass(frozen=True)
class Sync:
    """Sets the event once every intent posted before it has been handled (tests)."""
    done: threading.Event = field(default_factory=threading.Event, compare=False)


@dataclass(frozen=True)
class Stop:
    """Ends the worker (the tab closed)."""


Intent = (Play | Pause | Step | Reset | SetSpeed | SetDragMode | ToggleShow | SetView | Select | SlotDrag | StartDrag
          | EditSlot | EditStart | EditHeading | SetParam | ToggleEdge | TogglePin | ChooseAdjRow | SetTopology
          | AddFollower | RemoveSelected | LoadBundled | Upload | SavePreset | DownloadCsv | Undo | Redo
          | ExportReplay | ExportAnimation | SavePlot | SaveView
          | SetPresentation | SetWidePlots | SetLogScale | ApplyTemplate | ClickRobot | Scrub | KeepGhost | ClearGhost
          | ObstacleDrag | SelectObstacle | AddObstacle | RemoveObstacle | EditObstacle | SetBodies
          | AddEventHere | SelectEvent | EditEvent | RemoveEvent | EditScheduleRow | AddScheduleRow
          | RemoveScheduleRow | ApplyLeaderPath | ChooseLesson | UploadLesson | LessonHint
          | StudentKnown | SetStudentName
          | TabVisibility | SetPauseHidden | AnalysisReady | PredictionReady | PredictionFailed | ShowAgain | Sync
          | Stop)

