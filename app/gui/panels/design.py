"""The Design tab: drag mode, the selected robot's slot and start pose, followers, what is shown, the view."""
from __future__ import annotations

import math

import viser

from core import Preset

from .. import intents as it
from ..design_edits import TEMPLATES
from ..text import robot_name
from .wiring import Wiring, set_if_changed

DRAG_MODES = ("Slots", "Start poses", "Obstacles", "Off")
SHOW_KEYS: tuple[it.ShowKey, ...] = ("trails", "prediction", "edges")
VIEWS: dict[str, it.ViewKind] = {"Whole run": "run", "Formation": "formation", "Follow leader": "follow"}
_DRAG_HELP = {
    "Slots": "Drag the coloured **slot** handles (around the leader) to change the pattern; works while running.",
    "Start poses": "Drag the square handle of a robot to move its **start position**; set its heading with "
                   "'Start heading'.",
    "Obstacles": "Drag the square handle of an **obstacle** (grey disc) to move it; resize it under 'Bodies and "
                 "obstacles'.",
    "Off": "Handles hidden.",
}


def robot_options(M: int) -> tuple[str, ...]:
    """'Leader', 'R1', ..., 'RM': the robot choosers' options (index k - 1 is robot k - 1, -1 the leader)."""
    return tuple(robot_name(i) for i in range(-1, M))


def obstacle_options(K: int) -> tuple[str, ...]:
    """'O1', ..., 'OK' ('(none)' without obstacles)."""
    return tuple(f"O{k + 1}" for k in range(K)) or ("(none)",)


def _xy(v: tuple[float, ...]) -> tuple[float, float]:
    return float(v[0]), float(v[1])


BODIES_LEGEND = ("  \n**Bodies:** dark discs = each body's true extent · red dot and time = where a contact began · "
                 "magenta dot and *start* = in contact at the start (move a start) · black outline = in a cluster "
                 "whose safety QP needed slack at the step shown")


class DesignPanel:
    """Handles: drag (buttons), drag_help, robot (dropdown), slot, start (vector2), heading (number),
    followers (buttons), show (buttons), view (buttons)."""

    def __init__(self, gui: viser.GuiApi, wiring: Wiring, M: int):
        self.drag = gui.add_button_group("Drag", DRAG_MODES, hint="Which handles the mouse drags in the scene")
        wiring.on_click(self.drag, lambda ev: it.SetDragMode(ev.target.value))
        self.drag_help = gui.add_markdown("")
        self.robot = gui.add_dropdown("Robot", robot_options(M), initial_value="R1")
        wiring.on_update(self.robot, lambda ev: it.Select(self.robot.options.index(ev.target.value) - 1))
        self.slot = gui.add_vector2("Slot offset (m)", (0.0, 0.0), step=0.01,
                                    hint="Where this follower should sit relative to the leader")
        wiring.on_update(self.slot, lambda ev: it.EditSlot(_xy(ev.target.value)))
        self.start = gui.add_vector2("Start x, y (m)", (0.0, 0.0), step=0.05)
        wiring.on_update(self.start, lambda ev: it.EditStart(_xy(ev.target.value)))
        self.heading = gui.add_number("Start heading (deg)", 0.0, step=1.0)
        wiring.on_update(self.heading, lambda ev: it.EditHeading(float(ev.target.value)))
        self.edit = gui.add_button_group("Edit", ("Undo", "Redo"), hint="Undo or redo design edits (a whole drag "
                                         "is one edit)")
        wiring.on_click(self.edit, lambda ev: it.Undo() if ev.target.value == "Undo" else it.Redo())
        self.followers = gui.add_button_group("Followers", ("Add follower", "Remove selected"))
        wiring.on_click(self.followers, lambda ev: it.AddFollower() if ev.target.value.startswith("Add")
                        else it.RemoveSelected())
        self.show = gui.add_button_group("Show", tuple(k.capitalize() for k in SHOW_KEYS))
        wiring.on_click(self.show, lambda ev: it.ToggleShow(SHOW_KEYS[self.show.options.index(ev.target.value)]))
        self.view = gui.add_button_group("View", tuple(VIEWS), hint="Camera straight above the whole run, or close "
                                         "on the formation; 'Follow leader' keeps the leader in view")
        wiring.on_click(self.view, lambda ev: it.SetView(VIEWS[ev.target.value]))
        self.compare = gui.add_button_group("Compare", ("Keep as ghost", "Clear ghost"),
                                            hint="Keep this design's predicted run as grey lines in the scene "
                                                 "and a second trace in the error plots, then change the design")
        wiring.on_click(self.compare, lambda ev: it.KeepGhost() if ev.target.value.startswith("Keep")
                        else it.ClearGhost())
        self.presentation = gui.add_checkbox("Presentation mode", False, hint="For a projector: larger text and "
                                             "labels, thicker bodies, arrows and lines")
        wiring.on_update(self.presentation, lambda ev: it.SetPresentation(bool(ev.target.value)))
        self.wide = gui.add_checkbox("Plots beside the scene", False, hint="For a lecture: four plots (e1, e2, "
                                     "the shape error) at once beside the scene, this panel at the right edge")
        wiring.on_update(self.wide, lambda ev: it.SetWidePlots(bool(ev.target.value)))
        self.pause_hidden = gui.add_checkbox("Pause while hidden", False, hint="Pause the run while this page is "
                                             "off screen (another tab, a minimised window); off: it runs on, undrawn")
        wiring.on_update(self.pause_hidden, lambda ev: it.SetPauseHidden(bool(ev.target.value)))
        with gui.add_folder("Bodies and obstacles", expand_by_default=False):
            self.bodies = gui.add_checkbox("Bodies", False, hint="Give every robot a body (a disc; radius and "
                                           "avoidance under Parameters, Bodies): contacts are reported and, with "
                                           "'avoid', the followers avoid them")
            wiring.on_update(self.bodies, lambda ev: it.SetBodies(bool(ev.target.value)))
            self.obstacle = gui.add_dropdown("Obstacle", obstacle_options(0))
            wiring.on_update(self.obstacle, lambda ev: it.SelectObstacle(self.obstacle.options.index(ev.target.value)))
            self.obstacle_xy = gui.add_vector2("Obstacle centre (m)", (0.0, 0.0), step=0.05, disabled=True)
            wiring.on_update(self.obstacle_xy, lambda ev: it.EditObstacle(xy=_xy(ev.target.value)))
            self.obstacle_r = gui.add_number("Obstacle radius (m)", 0.1, min=0.001, step=0.01, disabled=True)
            wiring.on_update(self.obstacle_r, lambda ev: it.EditObstacle(radius=float(ev.target.value)))
            self.obstacles = gui.add_button_group("Obstacles", ("Add obstacle", "Remove obstacle"),
                                                  hint="A new obstacle near the leader's start (drag it in "
                                                       "'Obstacles' mode), or remove the chosen one")
            wiring.on_click(self.obstacles, lambda ev: it.AddObstacle() if ev.target.value.startswith("Add")
                            else it.RemoveObstacle())
        with gui.add_folder("Pattern templates", expand_by_default=False):
            self.template = gui.add_dropdown("Shape", TEMPLATES, initial_value="V")
            self.spacing = gui.add_number("Spacing (m)", 0.5, min=0.05, max=10.0, step=0.05,
                                          hint="Distance between neighbouring slots")
            self.apply_template = gui.add_button("Apply to the slots")
            wiring.on_click(self.apply_template, lambda ev: it.ApplyTemplate(self.template.value,
                                                                             float(self.spacing.value)))
        self.legend = gui.add_markdown("")

    def show_design(self, p: Preset, selected: int, obstacle: int = 0) -> None:
        """The robot chooser and the selected robot's (-1: the leader's) slot, start and heading; bodies and
        the chosen obstacle (0-based)."""
        obs = [] if p.safety is None else p.safety.obstacles
        set_if_changed(self.bodies, "value", p.safety is not None)
        set_if_changed(self.obstacle, "options", obstacle_options(len(obs)))
        set_if_changed(self.obstacle, "value", obstacle_options(len(obs))[min(obstacle, max(len(obs) - 1, 0))])
        for h in (self.obstacle_xy, self.obstacle_r):
            set_if_changed(h, "disabled", not obs)
        if obs:
            o = obs[min(obstacle, len(obs) - 1)]
            set_if_changed(self.obstacle_xy, "value", (round(o.center[0], 4), round(o.center[1], 4)))
            set_if_changed(self.obstacle_r, "value", round(o.radius, 4))
        set_if_changed(self.robot, "options", robot_options(len(p.followers)))
        set_if_changed(self.robot, "value", robot_name(selected))
        if selected < 0:
            pose, off = p.leader.pose, (0.0, 0.0)
        else:
            f = p.followers[selected]
            pose, off = f.pose, (round(f.offset[0], 4), round(f.offset[1], 4))
        set_if_changed(self.slot, "disabled", selected < 0)
        set_if_changed(self.slot, "value", off)
        set_if_changed(self.start, "value", (round(pose[0], 4), round(pose[1], 4)))
        set_if_changed(self.heading, "value", round(math.degrees(pose[2]), 3))

    def show_legend(self, cell: float | None, undo: tuple[int, int], edge_from: str | None,
                    bodies: bool = False) -> None:
        """What is drawn, the grid's cell size (m), how many edits can be undone / redone, the first robot
        clicked for an edge (None: none) and (bodies) what the bodies' marks mean."""
        grid = f"one grid cell = {cell:g} m" if cell else "grid in metres"
        click = (f"Edge from **{edge_from}**: click the receiver." if edge_from else
                 "Click one robot, then another, to add or remove the edge between them.")
        set_if_changed(self.legend, "content",
                       "**In the scene:** coloured arrowheads = the followers (dark: the leader) · rings around the "
                       "leader = the pattern's slots · arrows Rj → Ri = who listens to whom (dark from the leader: "
                       "pinning) · thin light lines = the predicted run · red ring and (!) = not reached by the "
                       f"leader · {grid}.{BODIES_LEGEND if bodies else ''}  \n{click}  \nUndo: {undo[0]} · redo: "
                       f"{undo[1]}")

    def show_modes(self, drag_mode: str, resets: bool, show: dict[str, bool]) -> None:
        """The drag mode's help (resets: editing a start pose now resets the run) and the Show toggles."""
        extra = " Editing a start pose resets the run to t = 0." if drag_mode == "Start poses" and resets else ""
        set_if_changed(self.drag_help, "content", f"Drag mode: **{drag_mode}**. {_DRAG_HELP[drag_mode]}{extra}")
        set_if_changed(self.show, "options", tuple(f"{'☑' if show[k] else '☐'} {k.capitalize()}" for k in SHOW_KEYS))
