"""The Analysis tab: the design analysis in words, this run so far, and the predicted run."""
from __future__ import annotations

import viser

from core import Result, metrics
from core.analysis import Analysis

from ..text import md_escape
from .wiring import set_if_changed


class AnalysisPanel:
    """Handles: analysis, run_so_far, prediction (markdown)."""

    def __init__(self, gui: viser.GuiApi):
        self.analysis = gui.add_markdown("")
        self.run_so_far = gui.add_markdown("")
        self.prediction = gui.add_markdown("*Predicted run: computing...*")

    def show_analysis(self, an: Analysis | None, lines: list[str]) -> None:
        """The analysis' sentences and F's eigenvalues (an None: the analysis failed; lines say why)."""
        md = ["#### Design analysis", *(f"- {md_escape(s)}" for s in lines)]
        if an is not None and an.f_eigenvalues is not None:
            ev = ", ".join(f"{e.real:.3g}" + (f"{e.imag:+.3g}j" if abs(e.imag) > 1e-9 else "")
                           for e in an.f_eigenvalues[:12])
            more = " …" if len(an.f_eigenvalues) > 12 else ""
            md.append(f"- Eigenvalues of F = L + B: {md_escape(ev)}{more}")
        set_if_changed(self.analysis, "content", "\n".join(md))

    def show_run(self, t: float, k: int, steps: int, shape: float, largest: float, settling: float | None) -> None:
        """t s, step k of steps, shape error m, largest consensus error, settling time s (None: not yet)."""
        st = "not yet" if settling is None or k == 0 else f"{settling:.1f} s (so far)"
        set_if_changed(self.run_so_far, "content",
                       "#### This run so far\n"
                       f"- t = {t:.2f} s, step {k} of {steps}\n"
                       f"- shape error now: {shape:.3g} m\n"
                       f"- largest consensus error now: {largest:.3g}\n"
                       f"- settling time (all errors < 1e-2 from then on): {st}")

    def show_computing(self) -> None:
        """Say that a new predicted run is being computed."""
        set_if_changed(self.prediction, "content", "*Predicted run: computing…*")

    def show_prediction(self, res: Result) -> None:
        """The predicted run's verdict and key figures."""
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
