"""Limits that protect the machine; each is reported by name when exceeded."""
MAX_PRESET_BYTES = 8 * 1024 * 1024   # preset file or upload, bytes
MAX_FOLLOWERS = 5000                 # followers in a preset (command line and API)
MAX_STEPS = 1_000_000                # duration / T
GUI_MAX_FOLLOWERS = 60               # followers in one browser session
GUI_MAX_UPLOAD_BYTES = 1024 * 1024   # preset upload in the browser
GUI_MAX_STEPS = 20_000               # duration / T in the browser
