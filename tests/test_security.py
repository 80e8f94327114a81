"""Security protections of the browser designer, each with a test that fails without it.

(a) The server listens on 127.0.0.1 unless asked otherwise; another host prints a network warning.
(b) Preset names, descriptions and file names are shown as text, never as HTML or markdown.
(c) No user-supplied path reaches the server's file system: uploads are parsed in memory, the bundled
    list holds only files found in presets/, unknown bundled names are refused, and the Save download
    name is sanitised.
"""
from __future__ import annotations

import json
import os
import re
import socket
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from browser_util import close_notifications, goto_tab, notification, upload, wait_for

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "presets" / "paper-section-vi.json"


# ------------------------------------------------------------------------------------------ (a) host

def _listeners(port: int) -> list[str]:
    """Local addresses of the LISTEN sockets on a TCP port, from /proc/net/tcp and tcp6 (exact)."""
    out = []
    for fn, v6 in (("/proc/net/tcp", False), ("/proc/net/tcp6", True)):
        try:
            lines = Path(fn).read_text().splitlines()[1:]
        except OSError:
            continue
        for ln in lines:
            f = ln.split()
            addr, p = f[1].split(":")
            if int(p, 16) != port or f[3] != "0A":     # 0A = LISTEN
                continue
            raw = bytes.fromhex(addr)
            if v6:   # four little-endian 32-bit words
                raw = b"".join(raw[i:i + 4][::-1] for i in range(0, 16, 4))
                out.append(socket.inet_ntop(socket.AF_INET6, raw))
            else:
                out.append(socket.inet_ntoa(raw[::-1]))
    return out


def _serve_cli(*args, timeout=90.0):
    """Start `python -m app.cli serve ...`; return (process, stdout so far, port) once it prints its URL."""
    proc = subprocess.Popen([sys.executable, "-u", "-m", "app.cli", "serve", "--port", "0", *args], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines: list[str] = []
    got = threading.Event()

    def reader():
        for ln in proc.stdout:
            lines.append(ln)
            if "Formation Designer: open" in ln:
                got.set()
        got.set()
    threading.Thread(target=reader, daemon=True).start()
    if not got.wait(timeout):
        proc.kill()
        raise AssertionError("the CLI did not start: " + "".join(lines))
    text = "".join(lines)
    m = re.search(r"open http://[^:/]+:(\d+)/", text)
    assert m, text
    return proc, text, int(m.group(1))


def _stop(proc):
    proc.terminate()
    try:
        proc.wait(15)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(5)


def test_api_default_listens_on_loopback_only():
    # guards: serve(host="127.0.0.1") / Designer(host="127.0.0.1") defaults (viser's own default is 0.0.0.0)
    from app.gui import serve
    d = serve(port=0, block=False)
    try:
        addrs = _listeners(d.port)
        assert addrs, f"no listening socket found for port {d.port}"
        assert set(addrs) == {"127.0.0.1"}, addrs
        assert d.url.startswith("http://127.0.0.1:")
    finally:
        d.stop()


def test_cli_default_listens_on_loopback_without_warning():
    # guards: app.cli's DEFAULT_HOST = 127.0.0.1 (and no warning for it)
    proc, text, port = _serve_cli()
    try:
        addrs = wait_for(lambda: _listeners(port), 20, what="the CLI's listening socket")
        assert set(addrs) == {"127.0.0.1"}, addrs
        assert "WARNING" not in text, text
    finally:
        _stop(proc)


def test_cli_other_host_only_when_asked_and_warns():
    # guards: the network warning printed by app.gui.serve for a non-loopback host
    proc, text, port = _serve_cli("--host", "0.0.0.0")
    try:
        assert "WARNING" in text and "network" in text, text
        assert "0.0.0.0" in text
        addrs = wait_for(lambda: _listeners(port), 20, what="the CLI's listening socket")
        assert "0.0.0.0" in addrs, addrs          # it did what was asked
    finally:
        _stop(proc)


# ------------------------------------------------------------------------------------------ browser part

try:
    from playwright import sync_api
except ImportError:     # the host tests above still run
    sync_api = None


def _paper():
    return json.loads(PAPER.read_text())


XSS_NAME = '<img src=x onerror="window.__pwned=1"> [link](javascript:window.__pwned=2) **bold**'
XSS_DESC = '<b>bold</b> <script>window.__pwned=3</script>\n<img src=y onerror="window.__pwned=4">'
XSS_FILE = '<img src=z onerror="window.__pwned=5">.json'


@pytest.mark.browser
def test_preset_name_and_description_are_text_not_html(tab):
    # guards: md_escape() in Session._refresh_title (title and 'Current design'), and plain-text
    # notifications for the file name and the preset name
    page, s = tab
    P = _paper()
    P["name"], P["description"] = XSS_NAME, XSS_DESC
    upload(page, s, XSS_FILE, json.dumps(P).encode())
    wait_for(lambda: s.preset.name == XSS_NAME, 30, what="the preset with HTML in its name")
    s.wait_idle()
    notification(page, "Preset loaded").first.wait_for()
    page.wait_for_timeout(1500)                     # let the page render the new title and panel
    body = page.locator("body").inner_text()
    # shown literally, as typed
    assert '<img src=x onerror="window.__pwned=1">' in body, body[:2000]
    assert "[link](javascript:window.__pwned=2)" in body
    assert "**bold**" in body
    assert "<b>bold</b>" in body and "<script>window.__pwned=3</script>" in body
    assert XSS_FILE in body                         # the notification names the file as text
    # and not interpreted
    assert page.evaluate("() => window.__pwned") is None
    assert page.locator("img[src='x'], img[src='y'], img[src='z']").count() == 0
    assert page.locator("a[href^='javascript']").count() == 0
    assert page.locator("script", has_text="__pwned").count() == 0
    assert page.locator("b", has_text="bold").count() == 0 and page.locator("strong", has_text="bold").count() == 0
    # the Name box holds the raw string
    assert s.views.panels.presets.name.value == XSS_NAME
    close_notifications(page)
    goto_tab(page, "Design")


@pytest.mark.browser
def test_upload_file_name_never_becomes_a_server_path(tab, tmp_path):
    # guards: the upload is parsed from memory (gd.parse_upload) and never written under its name
    page, s = tab

    def snapshot():
        files = set()
        for base, dirs, fs in os.walk(ROOT):
            dirs[:] = [d for d in dirs if d not in (".git", "__pycache__", ".pytest_cache", ".hypothesis")]
            files |= {os.path.join(base, f) for f in fs if not f.endswith((".pyc", ".nbi", ".nbc"))}
        return files
    before = snapshot()
    presets_before = sorted(os.listdir(ROOT / "presets"))
    outside = [Path("/x.json"), ROOT.parent / "x.json", Path("/tmp/evil-upload.json"), ROOT / "presets" / "x.json"]
    assert not any(p.exists() for p in outside)
    P = _paper()
    for i, name in enumerate(["../../x.json", "../x.json", "/tmp/evil-upload.json", "presets/../presets/x.json",
                              "..\\..\\x.json"]):
        P["name"] = f"path test {i}"
        upload(page, s, name, json.dumps(P).encode())
        wait_for(lambda: s.preset.name == f"path test {i}", 30, what=f"upload {name!r}")
    s.wait_idle()
    assert not any(p.exists() for p in outside)
    assert sorted(os.listdir(ROOT / "presets")) == presets_before
    assert snapshot() == before
    close_notifications(page)


@pytest.mark.browser
def test_bundled_presets_are_only_files_in_presets_folder(tab):
    # guards: the 'load_bundled' handler matches the label against the list it found itself
    from app.gui import design_edits as gd
    from app.gui import intents as it
    page, s = tab
    presets = (ROOT / "presets").resolve()
    bundled = gd.bundled_presets()
    assert bundled, "no bundled presets found"
    for label, path in bundled:
        assert path.resolve().parent == presets and path.is_file(), path
    assert tuple(s.views.panels.presets.bundled.options) == tuple(lbl for lbl, _ in bundled)
    # a forged value (a hostile client can send any dropdown value) is refused, the design unchanged
    before = s.preset_json()
    n = len(s.notifications)
    for forged in ("../core/limits.py", str(PAPER), "/etc/passwd", "paper-section-vi.json", "../../x"):
        s.post(it.LoadBundled(forged))
    s.wait_idle()
    assert s.preset_json() == before
    titles = [t for t, _ in s.notifications[n:]]
    assert titles == ["Refused: bundled preset"] * 5, titles


@pytest.mark.browser
def test_save_download_name_is_sanitised(tab, tmp_path):
    # guards: safe_filename() for the Save JSON download
    page, s = tab
    P = _paper()
    P["name"] = "../../etc/passwd\\..\\evil name<>:|?*"
    upload(page, s, "evil.json", json.dumps(P).encode())
    wait_for(lambda: s.preset.name == P["name"], 30, what="the preset with a path as its name")
    goto_tab(page, "Presets")
    with page.expect_download(timeout=60000) as dl:
        page.get_by_role("button", name="Save JSON").click()
    fn = dl.value.suggested_filename
    assert re.fullmatch(r"[A-Za-z0-9_-]+\.json", fn), fn
    assert "/" not in fn and "\\" not in fn and ".." not in fn
    dest = tmp_path / fn
    dl.value.save_as(dest)
    assert json.loads(dest.read_text())["name"] == P["name"]      # the name itself is kept in the file
    close_notifications(page)
    goto_tab(page, "Design")
