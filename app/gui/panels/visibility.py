"""Whether the page is on screen: a hidden tab costs the server nothing (issue 11).

viser has no such event, so the page reports it itself: an inline handler in an HTML element (the only
script viser's HTML runs, viser-notes section 5) finds this module's checkbox, hides its row and clicks it
whenever the page's visibility changes, which sends the new value like any user click.
"""
from __future__ import annotations

import viser

from .. import intents as it
from .wiring import Wiring

LABEL = "Page on screen"          # the probe's checkbox (hidden by the page's script)

_SCRIPT = """<img src="data:," alt="" style="display:none" onerror="(function(){
if (window.__fdVisibility) return; window.__fdVisibility = 1;
function box() {
  var labels = document.querySelectorAll('label, p, span, div');
  for (var i = 0; i < labels.length; i++) {
    var el = labels[i];
    if (el.childElementCount === 0 && el.textContent.trim() === '__LABEL__') {
      var row = el;
      while (row && !row.querySelector('input[type=checkbox]')) row = row.parentElement;
      if (row) { row.style.display = 'none'; return row.querySelector('input[type=checkbox]'); }
    }
  }
  return null;
}
function sync() {
  var input = box();
  if (!input) return;
  if ((document.visibilityState === 'visible') !== input.checked) input.click();
}
document.addEventListener('visibilitychange', sync);
var early = 0;
(function soon(){ if (!box() && ++early < 100) setTimeout(soon, 50); })();
setInterval(function(){ box(); sync(); }, 2000);
})()">""".replace("__LABEL__", LABEL)


class VisibilityProbe:
    """Handles: visible (checkbox, hidden by the page), script (html). pause: the 'Pause while hidden' choice
    lives in the Design tab (DesignPanel.pause_hidden)."""

    def __init__(self, gui: viser.GuiApi, wiring: Wiring):
        self.visible = gui.add_checkbox(LABEL, True)
        wiring.on_update(self.visible, lambda ev: it.TabVisibility(bool(ev.target.value)))
        self.script = gui.add_html(_SCRIPT)
