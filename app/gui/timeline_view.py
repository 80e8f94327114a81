"""The timeline in the scene: the leader's whole planned path (its schedule's exact arcs, Scenario.leader_path)
drawn ahead as a dashed line, and a mark with its time where the leader is at each change. Its own
handles; shown only for a design with a schedule or events (a constant twist's circle is the prediction's)."""
from __future__ import annotations

import numpy as np
import viser

from core import Preset, Scenario

from . import timeline_edits as tl
from .look import LEADER_COLOR, Z_PRED, Z_TRAIL

PATH_POINTS = 1200       # points of the planned path drawn (every other segment: dashes)
MAX_LABELS = 20          # marks labelled with their time (every mark is drawn)
MARK_COLORS = {"leader": (20, 20, 20), "formation": (31, 119, 180), "edge": (230, 120, 20), "pin": (230, 120, 20),
               "fail": (200, 20, 30)}


def planned_path(sc: Scenario, n: int = PATH_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """The leader's planned path as dashes (S, 2, 3) float32 m (every other segment of at most n points)
    and the sample times (steps + 1,) s of the whole path (K + 1, 3)."""
    P = sc.leader_path()
    idx = np.unique(np.linspace(0, len(P) - 1, min(n, len(P))).round().astype(int))
    q = np.c_[P[idx, :2], np.full(len(idx), Z_PRED + 0.0005)]
    seg = np.stack([q[:-1], q[1:]], axis=1)[::2]
    return seg.astype(np.float32), P


def marks(p: Preset, sc: Scenario) -> list[tuple[np.ndarray, str, str]]:
    """Each change's (leader position (2,) m at its time, kind, its time as text) inside the run."""
    P = sc.leader_path()
    out = []
    for e in tl.entries(p):
        k = int(round(e.t / sc.T))
        if 0 <= k < sc.steps:
            out.append((P[k, :2], e.kind, f"{e.t:g} s"))
    return out


class TimelineOverlay:
    """Handles: path (line segments), marks (point cloud), labels (one per labelled mark)."""

    def __init__(self, scene: viser.SceneApi):
        self.sc = scene
        self.path = scene.add_line_segments("/timeline/path", np.zeros((1, 2, 3), np.float32), LEADER_COLOR,
                                            thickness=2.0, thickness_units="screen", visible=False)
        self.marks = scene.add_point_cloud("/timeline/marks", np.zeros((1, 3), np.float32), (0, 0, 0),
                                           point_size=0.06, point_shape="diamond", precision="float32",
                                           visible=False)
        self.labels: list[viser.LabelHandle] = []
        self._key: str | None = None

    def show(self, p: Preset, sc: Scenario) -> None:
        """Draw the planned path and the marks of design p (sc its Scenario); hide them without a timeline.
        Nothing is sent when the leader, the run's length and the changes are as last drawn."""
        key = p.leader.model_dump_json() + f"{p.duration}|{p.mpc.T}|" + "|".join(
            f"{e.t}:{e.kind}" for e in tl.entries(p))
        if key == self._key:
            return
        self._key = key
        for lab in self.labels:
            lab.remove()
        self.labels = []
        if sc.timeline is None:
            self.path.visible = self.marks.visible = False
            return
        seg, _ = planned_path(sc)
        self.path.points = seg
        self.path.visible = len(seg) > 0
        ms = marks(p, sc)
        if not ms:
            self.marks.visible = False
            return
        xy = np.array([m[0] for m in ms], np.float32)
        self.marks.points = np.c_[xy, np.full(len(xy), Z_TRAIL + 0.03, np.float32)]
        self.marks.colors = np.array([MARK_COLORS.get(m[1], (0, 0, 0)) for m in ms], np.uint8)
        self.marks.visible = True
        seen: set[str] = set()
        for pos, _, text in ms:
            if text in seen or len(seen) >= MAX_LABELS:      # same-time changes share one label
                continue
            seen.add(text)
            n = len(self.labels)
            self.labels.append(self.sc.add_label(f"/timeline/label{n}", text, anchor="top-left",
                                                 font_screen_scale=0.9,
                                                 position=(float(pos[0]), float(pos[1]), 0.05)))
