"""What the scene marks about bodies is drawn (issue 21, item 7; issue 23, item 12), in real headless Chromium:
the pixels of a screenshot kept in memory, at the places the scene's own state and the camera project to.

- an overlap at the start is drawn in its own colour (START_CONTACT_COLOR) and labelled 'start', apart from
  the red dots of contacts that begin during the run;
- the followers of a cluster whose joint safety QP needed slack are outlined at the step shown by the time
  slider, and only then;
- a body's disc (its true extent, r = 0.05 m) stands out from the ground.
"""
from __future__ import annotations

import copy
import json

import numpy as np
import pytest
from browser_util import VIEWPORT, colour_near, open_page, project, shot, wait_for, world_per_px
from test_browser_scene import mark_label, play_to, settle

pytestmark = pytest.mark.browser

sync_api = pytest.importorskip("playwright.sync_api")


@pytest.fixture(scope="module")
def page_session(browser, designer):
    page, s = open_page(browser, designer, timeout=120.0)
    yield page, s
    page.context.close()


def _upload(s, data: dict) -> None:
    from app.gui import intents as it
    s.post(it.Upload("marks.json", json.dumps(data).encode()))
    wait_for(lambda: s.wait_idle() and s.preset.name == data["name"], 30, what="the design loaded")


def _plain(s) -> None:
    """Trails, edges and the prediction off (their lines would read as marks)."""
    from app.gui import intents as it
    for what in ("trails", "edges", "prediction"):
        if s.view.show[what]:
            s.post(it.ToggleShow(what))
    wait_for(lambda: s.wait_idle() and not any(s.view.show[k] for k in ("trails", "edges", "prediction")), 20,
             what="plain scene")


def squeezed_swap() -> dict:
    """swap-four with speeds a real robot has (|v| <= 0.5 m/s, dv <= 0.3 m/s a step) and R4 starting on the
    leader (centres 0.08 m apart, 2 r = 0.1 m): in contact at the start; R1's cluster needs slack at t = 0.3
    and 0.4 s, and then not before 4.6 s (core.safety_report.slack_block on the same run, checked below)."""
    from app.paths import presets_dir
    d = json.loads((presets_dir() / "swap-four.json").read_text())
    d = copy.deepcopy(d)
    d["name"] = "Squeezed swap"
    d["limits"].update(v_max=0.5, v_min=-0.5, dv_max=0.3)
    d["duration"] = 12.0
    d["followers"][3]["pose"] = [3.5, 2.12, 0.0]
    return d


def ring_ink(img, client, xy, size, H=VIEWPORT["height"], W=VIEWPORT["width"]) -> float:
    """The fraction of the pixels in the slack outline's annulus around the ground point xy (m) that are its
    near-black colour; size the body size (m)."""
    from app.gui.look import RING_V
    from app.gui.marks import SLACK_SCALE
    u, v = project(client, (xy[0], xy[1], 0.0), W, H)
    px = world_per_px(client, (xy[0], xy[1], 0.0), H)
    r_in = float(np.hypot(*RING_V[0, :2])) * SLACK_SCALE * size / px
    r_out = float(np.hypot(*RING_V[-1, :2])) * SLACK_SCALE * size / px
    ys, xs = np.mgrid[0:img.shape[0], 0:img.shape[1]]
    d = np.hypot(xs - u, ys - v)
    band = (d >= r_in + 1.0) & (d <= r_out - 1.0)
    w = img[band]
    if not len(w):
        return 0.0
    return float(((w.max(axis=-1) < 70) & (np.ptp(w, axis=-1) < 25)).mean())


def test_start_overlap_has_its_own_colour_and_slack_is_outlined_at_its_step(page_session):
    """Issue 21, item 7. R4 starts on the leader: its mark (where the pair's centres met) is drawn in the start
    colour and labelled 'start', not in the red of a contact that began during the run. R1's cluster needed
    slack at t = 0.3 s: with the slider at 0.3 s a black outline is drawn around R1 where it was then, and
    none around R2 and R3; at 2.0 s (no slack) none around R1. The legend says both. Before: the start's
    overlap was a red dot like any contact ('0.0 s'), and slack was told nowhere in the scene."""
    from app.gui import intents as it
    from app.gui.look import CONTACT_COLOR, START_CONTACT_COLOR
    from core import Scenario, Simulation
    from core.preset_io import parse_preset
    from core.safety_report import slack_block
    page, s = page_session
    d = squeezed_swap()
    ref = slack_block(Simulation(Scenario.from_preset(parse_preset(d))).run())
    first = [(round(c["t"], 6), c["robots"]) for c in ref["slack_clusters"][:3]]
    assert first == [(0.3, ["R1"]), (0.4, ["R1"]), (4.6, ["R1"])], first       # what the test relies on
    _upload(s, d)
    s.post(it.Reset())
    _plain(s)
    s.post(it.SetView("formation"))
    play_to(s, 3.0)
    size = s.views.scene.size
    t = np.asarray(s.sim.history("t"))
    poses = np.asarray(s.sim.history("poses"))
    assert bool(np.asarray(s.sim.history("slacked"))[int(np.argmin(np.abs(t - 0.3))), 0])

    s.post(it.Scrub(0.3))
    settle(page, s)
    img = shot(page)
    k = int(np.argmin(np.abs(t - 0.3)))
    ink = [ring_ink(img, s.client, poses[k, i, :2], size) for i in range(3)]
    print(f"\n[slack] at 0.3 s the outline's colour around R1, R2, R3: {np.round(ink, 2)}")
    assert ink[0] > 0.5, "no outline around R1 at the step its cluster needed slack"
    assert max(ink[1:]) < 0.15, "an outline around a robot that needed no slack"

    s.post(it.Scrub(2.0))
    settle(page, s)
    img = shot(page)
    k2 = int(np.argmin(np.abs(t - 2.0)))
    later = ring_ink(img, s.client, poses[k2, 0, :2], size)
    print(f"[slack] at 2.0 s around R1: {later:.2f}")
    assert later < 0.15, "R1 still outlined at a step that needed no slack"

    # the start's overlap: its own colour, its own word
    start = next(c for c in s.live.contacts if c.t == 0.0)
    assert {start.i, start.j} == {3, 4}                     # R4 and the leader
    H, W = img.shape[:2]
    u, v = project(s.client, (start.xy[0], start.xy[1], 0.0), W, H)
    own = colour_near(img, u, v, START_CONTACT_COLOR, r=6, tol=60)
    red = colour_near(img, u, v, CONTACT_COLOR, r=6, tol=60)
    print(f"[start] the start's mark at ({u:.0f}, {v:.0f}) px: {own} px of its colour, {red} px of contact red")
    assert own >= 10 and red < own / 4, "the overlap at the start not drawn in its own colour"
    lu, lv, word = mark_label(s, img, "start", 20, 22)
    print(f"[start] its label 'start' at ({lu:.0f}, {lv:.0f}) px: {word} px of ink")
    assert word >= 8, "the word 'start' not drawn beside its mark"
    legend = s.views.panels.design.legend.content
    assert "in contact at the start" in legend and "needed slack" in legend
    s.post(it.Scrub(1e9))
    settle(page, s, 300)


def _wcag(rgb) -> float:
    """The relative luminance of sRGB colours (..., 3) 0..255 (WCAG 2)."""
    c = np.asarray(rgb, float) / 255.0
    c = np.where(c <= 0.03928, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    return c @ np.array([0.2126, 0.7152, 0.0722])


def test_bodies_stand_out_from_the_ground(page_session):
    """Issue 23, item 12: paper-bodies at t = 0 in the Follow view, each body's disc (r = 0.05 m; sampled at 0.75 r
    from its centre, where no other body's disc is) is drawn in a colour of contrast ratio >= 3 against the ground
    (WCAG's figure for graphics). Before: discs at opacity 0.3 under arrowheads longer than them, so that at
    most a faint light rim showed (most of each disc hidden)."""
    from app.gui import design_edits as gd
    from app.gui import intents as it
    from app.gui.look import Z_DISC, disc_lift
    page, s = page_session
    s.post(it.LoadBundled(next(label for label, path in gd.bundled_presets() if path.name == "paper-bodies.json")))
    wait_for(lambda: s.wait_idle() and s.preset.safety is not None, 30, what="paper-bodies loaded")
    s.post(it.Reset())
    _plain(s)
    s.post(it.SetView("follow"))
    settle(page, s, 3000)
    img = shot(page)
    H, W = img.shape[:2]
    sc = s.views.scene
    r = s.preset.safety.radius
    P = np.vstack([s.poses, np.asarray(s.sim.leader)[None]])
    colours, counts = np.unique(img[:, : W // 2].reshape(-1, 3), axis=0, return_counts=True)
    ground = colours[np.argmax(counts)]                     # the most common colour of the scene: the ground
    a = np.radians(np.arange(0, 360, 4))
    for n in range(len(P)):
        pts = P[n, :2] + 0.75 * r * np.c_[np.cos(a), np.sin(a)]
        others = np.delete(P[:, :2], n, axis=0)
        covered = (np.hypot(*(pts[:, None, :] - others[None]).transpose(2, 0, 1)) < 1.05 * r).any(axis=1)
        z = Z_DISC + disc_lift(sc.size)
        uv = np.array([project(s.client, (x, y, z), W, H) for x, y in pts[~covered]])
        assert len(uv) >= 5, f"robot {n + 1}: too little of its disc uncovered to judge"
        rgb = img[np.round(uv[:, 1]).astype(int), np.round(uv[:, 0]).astype(int)]
        lum, lum_g = _wcag(rgb), float(_wcag(ground))
        ratio = float(np.median((np.maximum(lum, lum_g) + 0.05) / (np.minimum(lum, lum_g) + 0.05)))
        print(f"\n[bodies] robot {n + 1}: {len(uv)} disc pixels uncovered, median colour {np.median(rgb, axis=0)}, "
              f"contrast {ratio:.2f} against the ground {ground}")
        assert ratio >= 3.0, f"robot {n + 1}'s body is faint: contrast {ratio:.2f} against the ground"


@pytest.fixture(scope="module")
def projector(browser, designer):
    """A page at a projector's 1600 x 900."""
    page, s = open_page(browser, designer, timeout=180.0, viewport={"width": 1600, "height": 900})
    yield page, s
    page.context.close()


def _dark(w) -> np.ndarray:
    return (w.max(axis=-1) < 90) & (np.ptp(w, axis=-1) < 25)


def _ink(w) -> np.ndarray:
    """A label's glyph pixels, antialiased ones included: grey and clearly darker than the ground (white) and its
    grid lines (>= 166 here). A label that lands between pixels is drawn lighter: at 1600 x 900 the same "1 m"
    had 32 pixels under 90 at one pause and 6 at another, 69 and 58 under 140."""
    return (w.max(axis=-1) < 140) & (np.ptp(w, axis=-1) < 25)


def _seg_dist(p, a, b) -> float:
    """The distance (px) of point p from the segment a-b."""
    p, a, b = (np.asarray(x, float) for x in (p, a, b))
    t = np.clip(np.dot(p - a, b - a) / max(np.dot(b - a, b - a), 1e-12), 0.0, 1.0)
    return float(np.hypot(*(p - a - t * (b - a))))


def _check_scale(page, s, when: str) -> None:
    from app.gui.camera import visible_width
    from app.gui.look import Z_EDGE
    img = shot(page)
    H, W = img.shape[:2]
    sc = s.views.scene
    root = np.asarray(sc.slot_root.position, float)
    ends = [project(s.client, e, W, H) for e in sc.scale.ends(root)]
    (u1, v1), (u2, v2) = ends
    vis = visible_width(W)
    xs = np.linspace(u1, u2, 40)[2:-2]
    on_bar = _dark(img[np.clip(np.round(np.linspace(v1, v2, 40)[2:-2]).astype(int), 0, H - 1),
                       np.clip(np.round(xs).astype(int), 0, W - 1)]).mean()
    lu, lv = project(s.client, sc.scale_label.position, W, H)
    win = img[max(int(lv), 0):min(int(lv) + 60, H), max(int(lu) - 80, 0):min(int(lu) + 80, W)]
    ys, _ = np.nonzero(_ink(win))
    print(f"\n[scale] {when}: bar ({u1:.0f}, {v1:.0f})-({u2:.0f}, {v2:.0f}) px, {on_bar:.0%} of it dark; its label "
          f"'{sc.scale_label.text}' anchored at ({lu:.0f}, {lv:.0f}) px, {len(ys)} px of ink below it")
    assert 0 <= min(u1, u2) and max(u1, u2) <= vis and 0 <= min(v1, v2) and max(v1, v2) <= H, "bar off the screen"
    assert on_bar > 0.8, "the scale bar not drawn where it is"
    assert len(ys) >= 8 and lv + ys.max() + 1 < H - 2, "the scale's label not drawn wholly on the screen"
    assert 0 <= lu - 40 and lu + 40 <= vis, "the scale's label under the panel or off the screen"
    P = np.vstack([s.poses, np.asarray(s.sim.leader)[None]])
    reach = 0.65 * 1.15 * sc.size                  # an arrowhead's farthest point from its centre, m
    for n, (x, y, _) in enumerate(P):
        c = project(s.client, (x, y, Z_EDGE), W, H)
        r_px = reach / world_per_px(s.client, (x, y, 0.0), H)
        d = _seg_dist(c, ends[0], ends[1])
        assert d > r_px + 2, f"the scale bar drawn over robot {n + 1} ({d:.0f} px from its centre, {r_px:.0f} px body)"
        ld = np.hypot(c[0] - lu, max(c[1] - lv - 30, lv - c[1], 0.0))
        assert ld > r_px, f"the scale's label over robot {n + 1}"


def test_presentation_scale_bar_on_screen_and_off_the_robots(projector):
    """Issue 23, item 11: in presentation mode (the formation followed) at 1600 x 900, at t = 0 and after 6 s,
    the scale bar is drawn on the visible part of the screen, its '0.5 m' wholly above the bottom edge, and
    neither over a robot. Before: 3 body sizes under the slots, the label was cut off at the bottom edge (the
    bar itself half off) and the bar lay over robots that started below the formation."""
    from app.gui import intents as it
    page, s = projector
    s.post(it.Reset())
    _plain(s)
    s.post(it.SetPresentation(True))
    wait_for(lambda: s.wait_idle() and s.view.presentation, 20, what="presentation mode")
    settle(page, s, 3000)
    _check_scale(page, s, "t = 0")
    play_to(s, 6.0, speed="4x")
    settle(page, s, 2500)
    _check_scale(page, s, f"t = {s.sim_t:.1f} s")
    s.post(it.SetPresentation(False))
    settle(page, s, 300)


def _px_box(client, lab, m_px, W, H):
    """A label's box (u0, v0, u1, v1) px on the screen, from labels.label_box (its world box, projected)."""
    from app.gui.labels import label_box
    x0, y0, x1, y1 = label_box(lab.position, lab.text, lab.anchor, lab.font_screen_scale, m_px)
    (u0, v1), (u1, v0) = (project(client, (x, y, 0.05), W, H) for x, y in ((x0, y0), (x1, y1)))
    return np.array([u0, v0, u1, v1])


def test_whole_run_labels_do_not_pile_up(projector):
    """Issue 23, item 11: wedge-to-line shown at t = 30 s (the leader on its change mark) in the Whole-run view
    (1600 x 900): of the scene's labels (L, R1..R4, the scale's length, the change times on the leader's path)
    no two drawn ones overlap on the screen, and a robot's name clear of the leader has its ink inside the box
    the overlap is judged on. Before: the change time '30 s' was drawn on the leader's 'L'."""
    from app.gui import design_edits as gd
    from app.gui import intents as it
    page, s = projector
    s.post(it.LoadBundled(next(label for label, path in gd.bundled_presets() if path.name == "wedge-to-line.json")))
    wait_for(lambda: s.wait_idle() and s.preset.name.startswith("Wedge"), 30, what="wedge-to-line loaded")
    s.post(it.Reset())
    _plain(s)
    play_to(s, 31.0)
    s.post(it.SetView("run"))
    s.post(it.Scrub(30.0))
    settle(page, s, 3000)
    img = shot(page)
    H, W = img.shape[:2]
    sc = s.views.scene
    k = int(np.argmin(np.abs(np.asarray(s.sim.history("t")) - 30.0)))
    P = np.vstack([s.sim.history("poses")[k][:, :2], s.sim.history("leader")[k][None, :2]])
    m_px = world_per_px(s.client, (*P[-1], 0.0), H)
    leader = np.array([project(s.client, (*P[-1], 0.0), W, H)])   # the one dark body (ink to a pixel test)
    labels = [sc.names.leader, *sc.names.robots, sc.names.scale, *s.views.timeline.labels]
    drawn = [lab for lab in labels if lab.visible and lab.text]
    boxes = [_px_box(s.client, lab, m_px, W, H) for lab in drawn]
    print(f"\n[labels] drawn: {[(lab.text, np.round(b).tolist()) for lab, b in zip(drawn, boxes, strict=True)]}")
    print(f"[labels] hidden: {[lab.text for lab in labels if not lab.visible]}")
    assert sum(lab.text.startswith("R") for lab in drawn) >= 3 and sc.names.leader in drawn
    for a in range(len(drawn)):
        for b in range(a + 1, len(drawn)):
            A, B = boxes[a], boxes[b]
            w = min(A[2], B[2]) - max(A[0], B[0])
            h = min(A[3], B[3]) - max(A[1], B[1])
            assert w <= 0 or h <= 0, f"'{drawn[a].text}' and '{drawn[b].text}' drawn over each other"
    checked = 0
    for lab, bx in zip(drawn, boxes, strict=True):
        u0, v0, u1, v1 = np.round(bx).astype(int)
        pad = 8
        near = (leader[:, 0] > u0 - 3 * pad) & (leader[:, 0] < u1 + 3 * pad) & (leader[:, 1] > v0 - 3 * pad) \
            & (leader[:, 1] < v1 + 3 * pad)
        if not lab.text.startswith("R") or near.any():
            continue
        win = img[max(v0 - pad, 0):v1 + pad, max(u0 - pad, 0):u1 + pad]
        ys, xs = np.nonzero((win.max(axis=-1) < 80) & (np.ptp(win, axis=-1) < 20))
        inside = ((xs >= pad - 1) & (xs <= pad + u1 - u0 + 1) & (ys >= pad - 1) & (ys <= pad + v1 - v0 + 1)).mean() \
            if len(xs) else 0.0
        print(f"[labels] '{lab.text}': {len(xs)} px of ink around its box, {inside:.0%} inside it")
        assert len(xs) >= 8 and inside > 0.9, f"'{lab.text}' not drawn inside its box"
        checked += 1
    assert checked >= 1, "no name clear of the leader to check the boxes on"
    s.post(it.Scrub(1e9))
    settle(page, s, 300)
