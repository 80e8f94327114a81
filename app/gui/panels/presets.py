"""The Presets tab: name and description, bundled presets, Load / Save JSON, the run as CSV."""
from __future__ import annotations

from pathlib import Path

import viser

from core import Preset
from core.limits import GUI_MAX_FOLLOWERS, GUI_MAX_STEPS, GUI_MAX_UPLOAD_BYTES

from .. import intents as it
from ..text import md_escape
from .wiring import Wiring, set_if_changed


class PresetsPanel:
    """Handles: about (markdown), name, description (text), bundled (dropdown), load_bundled,
    upload (upload button), save, csv (buttons)."""

    def __init__(self, gui: viser.GuiApi, wiring: Wiring, p: Preset, bundled: list[tuple[str, Path]]):
        self.about = gui.add_markdown("")
        self.name = gui.add_text("Name", p.name)
        wiring.on_update(self.name, lambda ev: it.SetParam("name", ev.target.value, typed=True))
        self.description = gui.add_text("Description", p.description, multiline=True)
        wiring.on_update(self.description, lambda ev: it.SetParam("description", ev.target.value, typed=True))
        labels = tuple(lbl for lbl, _ in bundled) or ("(none found)",)
        self.bundled = gui.add_dropdown("Bundled", labels, initial_value=p.name if p.name in labels else labels[0])
        self.load_bundled = gui.add_button("Load bundled preset", icon=viser.Icon.FOLDER_OPEN, disabled=not bundled)
        wiring.on_click(self.load_bundled, lambda ev: it.LoadBundled(self.bundled.value))
        self.upload = gui.add_upload_button("Load JSON file", icon=viser.Icon.UPLOAD, mime_type="application/json",
                                            hint=f"At most {GUI_MAX_UPLOAD_BYTES // 1024} KB, {GUI_MAX_FOLLOWERS} "
                                                 f"followers, {GUI_MAX_STEPS} steps")
        self.upload.on_upload(wiring.callback(lambda ev: it.Upload(ev.target.value.name,
                                                                   bytes(ev.target.value.content))))
        self.save = gui.add_button("Save JSON", icon=viser.Icon.DOWNLOAD)
        wiring.on_click(self.save, lambda ev: it.SavePreset())
        self.csv = gui.add_button("Download run (CSV)", icon=viser.Icon.TABLE_EXPORT,
                                  hint="The run so far as trajectory.csv (the command line's format): "
                                       "t, robot, x, y, theta, v, omega, e1, e2_z2, e2_z3")
        wiring.on_click(self.csv, lambda ev: it.DownloadCsv())

    @property
    def upload_input_id(self) -> str:
        """The id of the page's file input behind the upload button (browser tests set files on it)."""
        return f"file_upload_{self.upload._impl.uuid}"

    def show(self, p: Preset, pending: set[str]) -> None:
        """Name, description and the 'current design' line (typed text still pending stays as typed)."""
        desc = md_escape(p.description) if p.description else "*(no description)*"
        set_if_changed(self.about, "content", f"**Current design:** {md_escape(p.name)}\n\n{desc}")
        if "name" not in pending:
            set_if_changed(self.name, "value", p.name)
        if "description" not in pending:
            set_if_changed(self.description, "value", p.description)
