"""The Analysis tab: the design analysis in words, this run so far, and the predicted run."""
from __future__ import annotations

import re

import numpy as np
import viser
import viser.uplot as uplot

from core import Result, Scenario, metrics
from core.analysis import Analysis, boundary_crossings

from ..predictor import SWEEP_R
from ..text import md_escape
from ..timeline_edits import LOW, vertical_lines
from .timeline import CHANGE_SCALE
from .wiring import set_if_changed

STABILITY_SERIES = (
    uplot.Series(label="R"), uplot.Series(label="spectral radius", stroke="rgb(31,119,180)", width=2),
    uplot.Series(label="1: stability boundary", stroke="rgb(220,20,30)", width=1.5, dash=(6.0, 4.0)),
    uplot.Series(label="this design's R", stroke="rgb(30,30,30)", width=2, scale="changes", points={"show": False}))


def stability_columns(r_values: np.ndarray, radii: np.ndarray, R: float,
                      exact: float | None = None) -> tuple[np.ndarray, list[np.ndarray]] | None:
    """The stability chart's columns: R (n',) > 0, the spectral radius, the boundary 1 and a vertical line at
    R (timeline_edits.vertical_lines, on the 'changes' scale fixed to [0, 1]) where the curve takes exact (this
    design's own radius; None: interpolated in log R). Only the finite radii are kept: uPlot 1.6 takes a NaN
    for a number (a leading one blanked the whole chart). None when fewer than 2 radii are finite."""
    r_values, radii = np.asarray(r_values, np.float64), np.asarray(radii, np.float64)
    ok = np.isfinite(radii) & (r_values > 0)
    if ok.sum() < 2:
        return None
    lx, ys = vertical_lines(np.log(r_values[ok]), [radii[ok], np.ones(int(ok.sum()))], [float(np.log(R))])
    rho, one, line = ys
    if exact is not None and np.isfinite(exact):
        rho = np.where(np.isclose(lx, np.log(R), rtol=0.0, atol=1e-12), exact, rho)
    return np.exp(lx), [rho, one, line]


class AnalysisPanel:
    """Handles: analysis, run_so_far, prediction (markdown)."""

    def __init__(self, gui: viser.GuiApi):
        self.analysis = gui.add_markdown("")
        self.run_so_far = gui.add_markdown("")
        self.prediction = gui.add_markdown("*Predicted run: computing...*")
        # hidden until the first curve comes: no placeholder is drawn as if it were data
        self.stability = gui.add_uplot(
            (np.array([1.0, 1e5]), np.ones(2), np.ones(2), np.full(2, LOW)), STABILITY_SERIES,
            title="Heading loop: spectral radius against R", aspect=1.6,
            scales={"x": uplot.Scale(time=False, distr=3, log=10, auto=True), **CHANGE_SCALE},
            axes=(uplot.Axis(label="R (increment weight)"), uplot.Axis(size=56)), visible=False)
        self.stability_note = gui.add_markdown("")

    def show_analysis(self, an: Analysis | None, lines: list[str]) -> None:
        """The analysis' sentences and F's eigenvalues (an None: the analysis failed; lines say why)."""
        md = ["#### Design analysis", *(f"- {md_escape(s)}" for s in lines)]
        if an is not None and an.f_eigenvalues is not None:
            ev = ", ".join(f"{e.real:.3g}" + (f"{e.imag:+.3g}j" if abs(e.imag) > 1e-9 else "")
                           for e in an.f_eigenvalues[:12])
            more = " …" if len(an.f_eigenvalues) > 12 else ""
            md.append(f"- Eigenvalues of F = L + B: {md_escape(ev)}{more}")
        set_if_changed(self.analysis, "content", "\n".join(md))

    def show_run(self, t: float, k: int, steps: int, shape: float, largest: float, settling: float | None,
                 deviations: dict, last: list[int], contacts: list[tuple[float, str]] | None = None) -> None:
        """t s, step k of steps, shape error m, largest consensus error, settling time s (None: not yet), the
        QPs' departures from their posed form (core.metrics.deviations; last: this step's widened rows,
        dropped rows, QPs not solved as posed, failed QPs), and the contacts that began (time s, words)."""
        st = "not yet" if settling is None or k == 0 else f"{settling:.1f} s (so far)"
        now = ("every QP as posed" if not any(last) else
               f"{last[0]} input-bound rows widened · {last[1]} error-bound rows dropped · {last[2]} QPs not solved "
               "as posed" + (f" · **{last[3]} QPs NOT SOLVED**" if last[3] else ""))
        set_if_changed(self.run_so_far, "content",
                       "#### This run so far\n"
                       f"- t = {t:.2f} s, step {k} of {steps}\n"
                       f"- shape error now: {shape:.3g} m\n"
                       f"- largest consensus error now: {largest:.3g}\n"
                       f"- settling time (all errors < 1e-2 from then on): {st}\n"
                       f"- this step's QPs: {now}\n"
                       f"- over the run: {md_escape(metrics.deviation_text(deviations))}"
                       + _contact_lines(contacts or []))

    def show_analysis_computing(self) -> None:
        """Say that the design analysis is being computed (a new heading loop, in a worker process)."""
        set_if_changed(self.analysis, "content", "#### Design analysis\n*computing…*")

    def show_computing(self) -> None:
        """Say that a new predicted run is being computed."""
        set_if_changed(self.prediction, "content", "*Predicted run: computing…*")

    def show_prediction(self, res: Result, partial: bool = False) -> None:
        """The predicted run's verdict and key figures (partial: of its first part, the whole run follows)."""
        if partial:
            set_if_changed(self.prediction, "content", f"#### Predicted run (thin lines)\n*The first "
                           f"{res.t[-1] - res.t[0]:g} s are drawn; the whole run is being computed…*")
            return
        try:
            summ = metrics.summarize(res)
            div, why = metrics.diverged(res)
            st = summ["settling_time"]["1e-2"]
            fin = summ["final"]
            if div:
                head = f"**Predicted run: diverges** ({md_escape(str(why))})"
            elif summ["converged"]:
                head = "**Predicted run: converges**"
            else:
                head = "**Predicted run: does not fully converge**"
            text = (f"#### Predicted run (thin lines)\n{head}\n"
                    f"- final shape error {fin['shape_error']:.3g} m, largest |v| {summ['max']['v']:.3g} m/s\n"
                    f"- consensus errors < 1e-2 from {'never' if st is None else f'{st:.1f} s'}\n"
                    f"- limit violations: {summ['violations']} steps; computed in {res.wall_time_s:.2f} s")
        except Exception as e:   # a summary that fails must not hide the drawn prediction
            text = f"Predicted run finished ({md_escape(str(e))})"
        set_if_changed(self.prediction, "content", text)

    def show_stability(self, radii: np.ndarray | None, radii_nu: np.ndarray | None, sc: Scenario) -> None:
        """The stability curve: radius at each predictor.SWEEP_R, the boundary 1 and this design's R; and the
        radius at each N_u = 1..N (radii_nu) in words."""
        R, scheme = sc.R, sc.scheme
        exact = None if radii_nu is None or not 1 <= sc.Nu <= len(radii_nu) else float(radii_nu[sc.Nu - 1])
        cols = None if radii is None else stability_columns(SWEEP_R, radii, R, exact)
        if radii is None or cols is None:
            set_if_changed(self.stability, "visible", False)
            set_if_changed(self.stability_note, "content", "*The curve is drawn for up to 30 followers.*"
                           if radii is None else "*The spectral radius could not be computed for this design.*")
            return
        x, ys = cols
        self.stability.data = (x, *ys)
        set_if_changed(self.stability, "visible", True)
        set_if_changed(self.stability_note, "content", stability_note(SWEEP_R, radii, R, exact, scheme, radii_nu,
                                                                      sc.Nu))


def _short(v: float) -> str:
    """1, 3.16, 1e5 (not 100000 or 1e+05)."""
    return re.sub(r"e\+?(-?)0*(\d)", r"e\1\2", f"{v:.3g}")


def stability_note(r_values: np.ndarray, radii: np.ndarray, R: float, exact: float | None, scheme: str,
                   radii_nu: np.ndarray | None, Nu: int) -> str:
    """The stability chart in words: where the curve crosses 1 (or that it stays below / above 1 over the whole
    sweep), this design's own radius (exact; None: the curve's nearest point, said so) and the radius at each
    N_u."""
    cross = boundary_crossings(r_values, radii)
    fin = np.asarray(radii, float)[np.isfinite(radii)]
    span = f"from {_short(r_values[0])} to {_short(r_values[-1])}"
    if cross:
        where = "it crosses 1 at " + ", ".join(f"R ≈ {c:.3g}" for c in cross)
    elif fin.size and fin.max() < 1:
        where = f"it stays below 1 for every R {span}"
    elif fin.size and fin.min() > 1:
        where = f"it stays above 1 for every R {span}"
    else:
        where = f"it does not cross 1 for R {span}"
    if exact is not None:
        here = f"spectral radius {exact:.3g}"
    else:
        k = int(np.argmin(np.abs(np.log(r_values) - np.log(R))))
        here = f"spectral radius ≈ {radii[k]:.3g} (the curve's nearest point, R = {r_values[k]:g})"
    return (f"Under *{md_escape(scheme)}*, the headings converge where the curve is below 1; {where}. "
            f"This design: R = {R:g}, {here}."
            + ("" if radii_nu is None else "  \nAgainst N_u (this R): " + ", ".join(
                f"N_u = {n + 1}: {r:.3g}" + (" (this design)" if n + 1 == Nu else "")
                for n, r in enumerate(radii_nu))))


CONTACTS_LISTED = 8


def _contact_lines(contacts: list[tuple[float, str]]) -> str:
    """The contacts as list items: the first CONTACTS_LISTED with their times, then how many more."""
    if not contacts:
        return ""
    items = "".join(f"\n  - {t:.1f} s: {md_escape(w)}" for t, w in contacts[:CONTACTS_LISTED])
    more = len(contacts) - CONTACTS_LISTED
    return f"\n- contacts ({len(contacts)}):{items}" + (f"\n  - … and {more} more" if more > 0 else "")
