"""A corpus of malformed presets: hand-written cases and hypothesis mutations of the paper's preset.

``corpus()`` returns ``(case id, file bytes, expected)`` triples: every file must be refused by
``core.parse_preset`` with a ``PresetError`` whose message contains ``expected`` (the field path or the
problem), by the command line with exit code 2 and that message on stderr, and by the browser with a
notification. The corpus is reproducible: the generated part uses hypothesis with ``derandomize``.

``hand_written()`` and ``generated()`` give the two parts; ``browser_subset()`` a small, varied subset
(44 cases, one of each kind) for the browser tests, checked against ``app.gui.design_edits.parse_upload``.
"""
from __future__ import annotations

import copy
import contextlib
import functools
import json
from pathlib import Path

from core.limits import GUI_MAX_UPLOAD_BYTES, MAX_FOLLOWERS, MAX_PRESET_BYTES, MAX_STEPS

ROOT = Path(__file__).resolve().parents[1]
PAPER_PATH = ROOT / "presets" / "paper-section-vi.json"

Case = tuple[str, bytes, str]


def paper() -> dict:
    return json.loads(PAPER_PATH.read_text(encoding="utf-8"))


def dump(d, **kw) -> bytes:
    return json.dumps(d, allow_nan=True, **kw).encode("utf-8")


def _set(d: dict, path: str, value) -> dict:
    """A copy of d with the value at a dotted path (list indices as numbers) replaced."""
    d = copy.deepcopy(d)
    *head, last = path.split(".")
    node = d
    for k in head:
        node = node[int(k)] if isinstance(node, list) else node[k]
    if isinstance(node, list):
        node[int(last)] = value
    else:
        node[last] = value
    return d


def _del(d: dict, path: str) -> dict:
    d = copy.deepcopy(d)
    *head, last = path.split(".")
    node = d
    for k in head:
        node = node[int(k)] if isinstance(node, list) else node[k]
    del node[int(last) if isinstance(node, list) else last]
    return d


def _edges(d: dict, edges) -> dict:
    d = copy.deepcopy(d)
    d["graph"].pop("A", None)
    d["graph"]["edges"] = edges
    return d


def _with_followers(M: int, *, graph="edges") -> dict:
    """A structurally valid preset with M followers in a chain (the limits decide whether it is valid)."""
    d = paper()
    d["followers"] = [{"pose": [0.1 * i, 0.0, 0.0], "offset": [0.1 * i, 0.0]} for i in range(M)]
    d["graph"] = {"edges": [[i, i + 1] for i in range(1, M)], "B": [1] + [0] * (M - 1)}
    return d


# ---------------------------------------------------------------- hand-written

def hand_written() -> list[Case]:
    P = paper()
    text = json.dumps(P, indent=2)
    c: list[Case] = []

    def add(cid, data, expected):
        c.append((cid, data if isinstance(data, bytes) else dump(data), expected))

    # Not JSON at all / not an object
    add("json-empty-file", b"", "invalid JSON")
    add("json-whitespace-only", b" \n\t\n", "invalid JSON")
    add("json-truncated", text[: len(text) // 2].encode(), "invalid JSON")
    add("json-trailing-comma", text.replace('"warm_start": true', '"warm_start": true,').encode(), "invalid JSON")
    add("json-single-quotes", text.replace('"name"', "'name'").encode(), "invalid JSON")
    add("json-comment", b"// my preset\n" + text.encode(), "invalid JSON")
    add("json-two-documents", text.encode() + b"\n" + text.encode(), "invalid JSON")
    add("json-unquoted-key", text.replace('"duration"', "duration").encode(), "invalid JSON")
    add("json-python-literals", text.replace("true", "True").encode(), "invalid JSON")
    add("json-bom", b"\xef\xbb\xbf" + text.encode(), "BOM")
    add("top-list", b"[1, 2, 3]", "top level must be a JSON object")
    add("top-string", b'"a preset"', "top level must be a JSON object")
    add("top-number", b"42", "top level must be a JSON object")
    add("top-null", b"null", "top level must be a JSON object")
    add("top-empty-object", b"{}", "schema_version: Field required")

    # Bytes that are not UTF-8 text
    add("bytes-latin1", text.replace("Paper", "P\u00e4per").encode("latin-1"), "not UTF-8")
    add("bytes-utf16", text.encode("utf-16"), "not UTF-8")
    add("bytes-binary-junk", bytes(range(256)) * 8, "not UTF-8")
    add("bytes-lone-surrogate", text.replace("Paper", "\\ud800").encode(), "name:")

    # NaN, infinities, overflow
    add("nan-leader-v", text.replace('"v": 0.4', '"v": NaN').encode(), "leader.v: NaN")
    add("inf-mpc-Q", text.replace('"Q": 10000.0', '"Q": Infinity').encode(), "mpc.Q: Infinity")
    add("neg-inf-v-min", text.replace('"v_min": -10.0', '"v_min": -Infinity').encode(), "limits.v_min: -Infinity")
    add("overflow-1e400-duration", text.replace('"duration": 30.0', '"duration": 1e400').encode(),
        "duration: Infinity")
    add("overflow-1e400-pose", dump(_set(P, "followers.2.pose.0", 0.5)).replace(b"0.5", b"1e400"),
        "followers.2.pose.0: Infinity")
    add("nan-in-A", dump(_set(P, "graph.A.1.0", float("nan"))), "graph.A.1.0: NaN")
    add("huge-integer-leader-v", dump(_set(P, "leader.v", 10 ** 400)), "leader.v: the number is too large")

    # Wrong types
    add("bool-as-N", dump(_set(P, "mpc.N", True)), "mpc.N: expected a number, got true")
    add("bool-as-T", dump(_set(P, "mpc.T", True)), "mpc.T: expected a number, got true")
    add("bool-as-B", dump(_set(P, "graph.B.0", True)), "graph.B.0: expected a number, got true")
    add("bool-as-edge-index", dump(_edges(P, [[True, 2]])), "graph.edges.0.0: expected a number, got true")
    add("number-as-warm-start", dump(_set(P, "solver.warm_start", 1)), "solver.warm_start:")
    add("string-as-warm-start", dump(_set(P, "solver.warm_start", "yes")), "solver.warm_start:")
    add("string-number-T", dump(_set(P, "mpc.T", "0.1")), "mpc.T: expected a number, got the text")
    add("string-N", dump(_set(P, "mpc.N", "three")), "mpc.N: expected a number")
    add("float-N", dump(_set(P, "mpc.N", 2.5)), "mpc.N:")
    add("offset-strings", dump(_set(P, "followers.0.offset", ["0", "0.25"])), "followers.0.offset.0:")
    add("pose-string", dump(_set(P, "followers.1.pose", "3.8, 2.2, 0")), "followers.1.pose:")
    add("name-number", dump(_set(P, "name", 5)), "name:")
    add("mpc-string", dump(_set(P, "mpc", "fast")), "mpc:")
    add("mpc-null", dump(_set(P, "mpc", None)), "mpc:")
    add("followers-object", dump(_set(P, "followers", {"R1": P["followers"][0]})), "followers:")
    add("scheme-unknown", dump(_set(P, "coordination.scheme", "shout")), "coordination.scheme:")
    add("solver-unknown", dump(_set(P, "solver.method", "osqp")), "solver.method:")

    # Wrong shapes
    add("followers-empty", dump({**_set(P, "followers", []), "graph": {"A": [], "B": []}}), "followers:")
    add("pose-2-numbers", dump(_set(P, "followers.0.pose", [3.5, 2.5])), "followers.0.pose")
    add("pose-4-numbers", dump(_set(P, "followers.0.pose", [3.5, 2.5, 0, 1])), "followers.0.pose")
    add("offset-1-number", dump(_set(P, "followers.3.offset", [0.1])), "followers.3.offset")
    add("A-not-square", dump(_set(P, "graph.A.2", [0, 0, 0, 1])), "graph.A.2: has 4 entries, expected 5")
    add("A-too-few-rows", dump(_set(P, "graph.A", P["graph"]["A"][:4])), "graph.A: has 4 rows, expected 5")
    add("A-diagonal-nonzero", dump(_set(P, "graph.A.3.3", 1)), "graph.A.3.3: the diagonal must be 0")
    add("A-negative-weight", dump(_set(P, "graph.A.0.2", -1)), "graph.A.0.2: weight -1")
    add("B-wrong-length", dump(_set(P, "graph.B", [1, 0, 0])), "graph.B: has 3 entries, expected 5")
    add("B-negative", dump(_set(P, "graph.B.0", -0.5)), "graph.B.0: pinning weight -0.5 is negative")
    add("edges-out-of-range", dump(_edges(P, [[1, 2], [6, 1]])), "graph.edges.1: followers are numbered 1..5")
    add("edges-zero-index", dump(_edges(P, [[0, 1]])), "graph.edges.0: followers are numbered 1..5")
    add("edges-self-loop", dump(_edges(P, [[3, 3]])), "graph.edges.0: an edge from a follower to itself")
    add("edges-non-integer", dump(_edges(P, [[1.5, 2]])), "graph.edges.0: follower numbers must be integers")
    add("edges-weight-0", dump(_edges(P, [[1, 2, 0]])), "graph.edges.0: weight 0.0 must be > 0")
    add("edges-weight-negative", dump(_edges(P, [[1, 2, -2]])), "graph.edges.0: weight -2.0 must be > 0")
    add("edges-1-number", dump(_edges(P, [[1]])), "graph.edges.0: expected [j, i] or [j, i, w]")
    add("edges-4-numbers", dump(_edges(P, [[1, 2, 1, 1]])), "graph.edges.0: expected [j, i] or [j, i, w]")
    add("edges-and-A", dump({**P, "graph": {**P["graph"], "edges": [[1, 2]]}}), "graph: give exactly one")
    add("neither-edges-nor-A", dump(_del(P, "graph.A")), "graph: give exactly one")

    # Numbers out of range
    add("Nu-0", dump(_set(P, "mpc.Nu", 0)), "mpc.Nu:")
    add("N-0", dump(_set(P, "mpc.N", 0)), "mpc.N:")
    add("Nu-greater-than-N", dump(_set(P, "mpc.Nu", 4)), "mpc: Nu (4) must not exceed N (3)")
    add("N-huge", dump(_set(P, "mpc.N", 10 ** 9)), "mpc.N:")
    add("T-0", dump(_set(P, "mpc.T", 0)), "mpc.T: Input should be greater than 0")
    add("T-negative", dump(_set(P, "mpc.T", -0.1)), "mpc.T: Input should be greater than 0")
    add("Q-0", dump(_set(P, "mpc.Q", 0)), "mpc.Q: Input should be greater than")
    add("R-negative", dump(_set(P, "mpc.R", -10)), "mpc.R: Input should be greater than")
    add("R-1e-300", dump(_set(P, "mpc.R", 1e-300)), "mpc.R: Input should be greater than")

    # Finite but absurd: beyond these the engine's arithmetic overflows instead of reporting a divergence
    add("pose-1e300", dump(_set(P, "followers.1.pose.0", 1e300)), "followers.1.pose.0: Input should be less than")
    add("theta-minus-1e300", dump(_set(P, "followers.1.pose.2", -1e300)), "followers.1.pose.2:")
    add("offset-1e9", dump(_set(P, "followers.4.offset.1", 1e9)), "followers.4.offset.1:")
    add("leader-omega-1e300", dump(_set(P, "leader.omega", 1e300)), "leader.omega: Input should be less than")
    add("leader-v-minus-1e10", dump(_set(P, "leader.v", -1e10)), "leader.v:")
    add("A-weight-1e300", dump(_set(P, "graph.A.0.2", 1e300)), "graph.A.0.2: Input should be less than")
    add("B-weight-1e300", dump(_set(P, "graph.B.0", 1e300)), "graph.B.0: Input should be less than")
    add("edges-weight-1e300", dump(_edges(P, [[1, 2, 1e300]])), "graph.edges.0: weight 1e+300 is larger than")
    add("alpha-0", dump(_set(P, "mpc.alpha", 0.0)), "mpc.alpha:")
    add("v-min-equals-v-max", dump(_set(P, "limits.v_min", 10.0)), "limits: v_min (10.0) must be below v_max")
    add("v-min-above-v-max", dump(_set(P, "limits.v_min", 11.0)), "limits: v_min (11.0) must be below v_max")
    add("omega-max-negative", dump(_set(P, "limits.omega_max", -5)), "limits.omega_max:")
    add("duration-0", dump(_set(P, "duration", 0)), "duration: Input should be greater than 0")
    add("duration-negative", dump(_set(P, "duration", -30)), "duration: Input should be greater than 0")
    add("duration-below-one-step", dump(_set(P, "duration", 0.01)), "duration: 0.01 s is shorter than one")
    add("duration-huge", dump(_set(P, "duration", 1e9)), "duration: Input should be less than or equal")
    add("steps-over-limit", dump(_set(_set(P, "mpc.T", 0.01), "duration", MAX_STEPS * 0.01 * 1.5)),
        f"the limit is {MAX_STEPS} steps")
    add("steps-tiny-T", dump(_set(P, "mpc.T", 1e-300)), f"the limit is {MAX_STEPS} steps")
    add("max-rounds-0", dump(_set(P, "coordination.max_rounds", 0)), "coordination.max_rounds:")
    add("solver-tol-0", dump(_set(P, "solver.tol", 0)), "solver.tol:")

    # Keys: unknown, missing, schema version, lengths
    add("unknown-key-top", dump({**P, "colour": "red"}), "colour: unknown key")
    add("unknown-key-nested", dump(_set(P, "mpc.gamma", 0.5)), "mpc.gamma: unknown key")
    add("unknown-key-follower", dump(_set(P, "followers.4.name", "R5")), "followers.4.name: unknown key")
    add("many-unknown-keys", dump({**P, **{f"k{i}": i for i in range(50_000)}}), "50000 unknown keys")
    add("missing-leader", dump(_del(P, "leader")), "leader: Field required")
    add("missing-schema-version", dump(_del(P, "schema_version")), "schema_version: Field required")
    add("schema-version-2", dump(_set(P, "schema_version", 2)), "schema_version: unsupported schema_version 2")
    add("schema-version-0", dump(_set(P, "schema_version", 0)), "schema_version: unsupported")
    add("schema-version-string", dump(_set(P, "schema_version", "1")), "schema_version: expected a number")
    add("schema-version-bool", dump(_set(P, "schema_version", True)), "schema_version: expected a number")
    add("name-too-long", dump(_set(P, "name", "x" * 201)), "name: String should have at most 200")
    add("description-too-long", dump(_set(P, "description", "y" * 10_001)), "description:")

    # Limits that protect the machine
    add("followers-over-limit", dump(_with_followers(MAX_FOLLOWERS + 1)),
        f"followers: {MAX_FOLLOWERS + 1} followers is more than the limit of {MAX_FOLLOWERS}")
    add("followers-100k", dump(_set(P, "followers", [P["followers"][0]] * 100_000), separators=(",", ":")),
        f"more than the limit of {MAX_FOLLOWERS}")
    add("file-10MB", b" " * (10 * 1024 * 1024) + text.encode(), f"larger than the limit of {MAX_PRESET_BYTES}")
    add("file-over-limit-by-1", b" " * (MAX_PRESET_BYTES + 1 - len(text)) + text.encode(),
        f"larger than the limit of {MAX_PRESET_BYTES}")
    add("file-5MB-description", dump(_set(P, "description", "z" * 5_000_000)), "description:")
    add("file-5MB-junk-key", dump({**P, "junk": [list(range(100))] * 20_000}), "junk: unknown key")
    add("file-several-MB-A-of-text", dump(_set(_with_followers(1000), "graph", {
        "A": [["x"] * 1000 for _ in range(1000)], "B": [1] * 1000}), separators=(",", ":")),
        "graph.A.0.0: expected a number, got the text 'x'")
    add("file-several-MB-A-all-negative", dump(_set(_with_followers(1200), "graph", {
        "A": [[-1] * 1200 for _ in range(1200)], "B": [1] * 1200}), separators=(",", ":")),
        "only the first")
    add("file-several-MB-self-loops", dump(_set(_with_followers(1000), "graph.edges",
                                                [[1, 1]] * 300_000), separators=(",", ":")), "only the first")

    # Deeply nested junk
    add("nest-100k-lists", b"[" * 100_000 + b"]" * 100_000, "nested too deeply")
    add("nest-100k-objects", b'{"a":' * 100_000 + b"1" + b"}" * 100_000, "nested too deeply")
    add("nest-100k-unclosed", b"[" * 100_000, "JSON")
    add("nest-in-field", text.replace('"Paper, Section VI"', "[" * 50_000 + "]" * 50_000).encode(),
        "nested too deeply")
    add("nest-moderate-in-name", text.replace('"Paper, Section VI"', "[" * 500 + "]" * 500).encode(), "name:")
    return c


# ---------------------------------------------------------------- generated (hypothesis)

# (path, kind): kind says what a valid value is, so that a mutation knows what is wrong with it.
_POSITIVE = ["duration", "mpc.T", "mpc.Q", "mpc.R", "mpc.alpha", "limits.v_max", "limits.omega_max",
             "limits.dv_max", "limits.domega_max", "limits.e_max", "coordination.tol", "solver.tol"]
_POSITIVE_INT = ["mpc.N", "mpc.Nu", "coordination.max_rounds", "solver.max_iter"]
_BOUNDED = {"duration": 1e6, "mpc.T": 10.0, "mpc.Q": 1e12, "mpc.R": 1e12, "mpc.alpha": 100.0,
            "limits.v_max": 1e6, "limits.omega_max": 1e6, "limits.dv_max": 1e6, "limits.domega_max": 1e6,
            "limits.e_max": 1e6, "coordination.tol": 1.0, "solver.tol": 1.0, "mpc.N": 50, "mpc.Nu": 50,
            "coordination.max_rounds": 100000, "solver.max_iter": 10_000_000}
_REQUIRED = ["schema_version", "name", "duration", "leader", "leader.pose", "leader.v", "leader.omega",
             "followers", "graph", "graph.B"] + [f"followers.{i}.{k}" for i in range(5) for k in ("pose", "offset")]
_STRINGS = ["name", "description"]
_ENUMS = ["coordination.scheme", "solver.method"]
_DICTS = ["leader", "graph", "mpc", "limits", "coordination", "solver"]


def _numeric_leaves(P) -> list[str]:
    out = ["leader.v", "leader.omega", "limits.v_min", *_POSITIVE, *_POSITIVE_INT]
    out += [f"leader.pose.{k}" for k in range(3)]
    for i in range(5):
        out += [f"followers.{i}.pose.{k}" for k in range(3)] + [f"followers.{i}.offset.{k}" for k in range(2)]
        out += [f"graph.B.{i}"] + [f"graph.A.{i}.{j}" for j in range(5)]
    return out


def _mutations():
    from hypothesis import strategies as st
    P = paper()
    numeric = _numeric_leaves(P)

    wrong_type = st.sampled_from([("text", "abc"), ("text", "1.5"), ("bool", True), ("bool", False),
                                  ("null", None), ("list", [1, 2]), ("object", {"value": 1})])

    def m_wrong_type(path, w):
        kind, v = w
        if kind == "null" and path == "limits.v_min":       # null means "not given" (-v_max) there
            v = "null"
        return _set(P, path, v), f"{path}:", f"wrong-type-{kind}"

    def m_nonfinite(path, which):
        token = {"nan": "NaN", "inf": "Infinity", "-inf": "-Infinity", "1e400": "1e400", "-1e999": "-1e999"}[which]
        marker = 123456.789
        raw = dump(_set(P, path, marker)).replace(b"123456.789", token.encode())
        word = "NaN" if which == "nan" else ("-Infinity" if which.startswith("-") else "Infinity")
        return raw, f"{path}: {word}", f"nonfinite-{which}"

    def m_nonpositive(path, x):
        return _set(P, path, x), f"{path}:", "nonpositive"

    def m_huge(path, factor):
        return _set(P, path, _BOUNDED[path] * factor if path in _POSITIVE else int(_BOUNDED[path] * factor)), \
            f"{path}:", "too-large"

    def m_delete(path):
        return _del(P, path), f"{path}: Field required", "missing"

    def m_string_wrong(path, v):
        return _set(P, path, v), f"{path}:", "string-wrong"

    def m_enum(path, v):
        return _set(P, path, v), f"{path}:", "enum-unknown"

    def m_dict_wrong(path, v):
        return _set(P, path, v), f"{path}:", "object-wrong"

    def m_unknown_key(where, key):
        d = copy.deepcopy(P)
        node = d
        for k in where.split(".") if where else []:
            node = node[int(k)] if isinstance(node, list) else node[k]
        node[key] = 1
        return d, f"{where + '.' if where else ''}{key}: unknown key", "unknown-key"

    def m_follower_count(n):
        # followers added or removed, graph left for 5: B (and A) have the wrong length
        d = copy.deepcopy(P)
        f = d["followers"]
        d["followers"] = (f * 3)[:n]
        return d, f"graph.B: has 5 entries, expected {n}", "follower-count"

    def m_pose_length(i, which, n):
        return _set(P, f"followers.{i}.{which}", [0.5] * n), f"followers.{i}.{which}", f"{which}-length-{n}"

    def m_B_length(n):
        return _set(P, "graph.B", [1] + [0] * (n - 1) if n else []), f"graph.B: has {n} entries, expected 5", \
            "B-length"

    def m_A_row(i, n):
        return _set(P, f"graph.A.{i}", [0] * n), f"graph.A.{i}: has {n} entries, expected 5", "A-row-length"

    def m_A_negative(i, j, x):
        return _set(P, f"graph.A.{i}.{j}", x), f"graph.A.{i}.{j}:", "A-negative"

    def m_A_diag(i, x):
        return _set(P, f"graph.A.{i}.{i}", x), f"graph.A.{i}.{i}: the diagonal must be 0", "A-diagonal"

    def m_B_negative(i, x):
        return _set(P, f"graph.B.{i}", x), f"graph.B.{i}: pinning weight", "B-negative"

    def m_edges(n, e):
        d = _edges(P, [[1, 2], [2, 3], [3, 4], [4, 5]])
        d["graph"]["edges"][n] = e
        return d, f"graph.edges.{n}:", "edge-bad"

    def m_horizon(N, extra):
        return _set(_set(P, "mpc.N", N), "mpc.Nu", N + extra), f"mpc: Nu ({N + extra}) must not exceed N ({N})", \
            "Nu-over-N"

    def m_schema(v):
        return _set(P, "schema_version", v), "schema_version:", "schema-version"

    def m_steps(T, k):
        return _set(_set(P, "mpc.T", T), "duration", min(1e6, T * MAX_STEPS * k)), \
            f"the limit is {MAX_STEPS} steps", "steps-limit"

    small = st.floats(-1e3, 0, allow_nan=False).filter(lambda x: x <= 0)
    neg = st.floats(-1e6, -1e-6)
    bad_edge = st.one_of(
        st.tuples(st.integers(6, 10 ** 6), st.integers(1, 5)).map(list),
        st.tuples(st.integers(-10 ** 6, 0), st.integers(1, 5)).map(list),
        st.integers(1, 5).map(lambda i: [i, i]),
        st.tuples(st.integers(1, 4), st.floats(-1e3, 0)).map(lambda t: [t[0], t[0] + 1, t[1]]),
        st.floats(1.01, 4.99).filter(lambda x: x != int(x)).map(lambda x: [x, 5]),
        st.lists(st.integers(1, 5), min_size=4, max_size=6),
        st.just([]),
    )
    return [
        st.builds(m_wrong_type, st.sampled_from(numeric), wrong_type),
        st.builds(m_nonfinite, st.sampled_from(numeric), st.sampled_from(["nan", "inf", "-inf", "1e400", "-1e999"])),
        st.builds(m_nonpositive, st.sampled_from(_POSITIVE + _POSITIVE_INT),
                  st.one_of(st.just(0), small.map(lambda x: round(x)), small)),
        st.builds(m_huge, st.sampled_from(sorted(_BOUNDED)), st.sampled_from([2, 10, 1e6])),
        st.builds(m_delete, st.sampled_from(_REQUIRED)),
        st.builds(m_string_wrong, st.sampled_from(_STRINGS), st.one_of(st.integers(), st.just(None),
                                                                     st.lists(st.text(max_size=3), max_size=2))),
        st.builds(m_enum, st.sampled_from(_ENUMS), st.text(min_size=1, max_size=8).filter(
            lambda s: s not in ("exchange", "hold", "drop", "gpnn", "exact"))),
        st.builds(m_dict_wrong, st.sampled_from(_DICTS), st.one_of(st.just([]), st.just("x"), st.integers(),
                                                                 st.just(None))),
        st.builds(m_unknown_key, st.sampled_from(["", "leader", "graph", "mpc", "limits", "coordination",
                                                   "solver", "followers.0", "followers.4"]),
                  st.text("abcdefghijklmnopqrstuvwxyz_", min_size=1, max_size=10).filter(
                      lambda k: k not in {"A", "edges", "B", "pose", "v", "omega", "offset", "name",
                                          "description", "duration", "leader", "followers", "graph", "mpc",
                                          "limits", "coordination", "solver", "schema_version", "tol", "scheme",
                                          "method", "max_rounds", "max_iter", "warm_start", "alpha"})),
        st.builds(m_follower_count, st.sampled_from([1, 2, 3, 4, 6, 7, 10, 15])),
        st.builds(m_pose_length, st.integers(0, 4), st.sampled_from(["pose", "offset"]), st.sampled_from([0, 1, 4])),
        st.builds(m_B_length, st.sampled_from([0, 1, 4, 6, 9])),
        st.builds(m_A_row, st.integers(0, 4), st.sampled_from([0, 1, 4, 6])),
        st.builds(m_A_negative, st.integers(0, 4), st.integers(0, 4), neg),
        st.builds(m_A_diag, st.integers(0, 4), st.floats(1e-3, 1e3)),
        st.builds(m_B_negative, st.integers(0, 4), neg),
        st.builds(m_edges, st.integers(0, 3), bad_edge),
        st.builds(m_horizon, st.integers(1, 40), st.integers(1, 10)),
        st.builds(m_schema, st.one_of(st.integers(-10 ** 6, 0), st.integers(2, 10 ** 6), st.just("1"),
                                      st.just(1.5), st.just(None))),
        st.builds(m_steps, st.sampled_from([1e-3, 1e-2, 1e-4]), st.sampled_from([1.01, 2, 100])),
    ]


PER_KIND = 8     # generated cases per kind of mutation (21 kinds)


@functools.lru_cache(maxsize=1)
def _generated() -> tuple[Case, ...]:

    out: dict[bytes, Case] = {}
    seen = {raw for _, raw, _ in hand_written()}
    with _no_local_constants():
        _collect_all(out, seen)
    return tuple(out.values())


@contextlib.contextmanager
def _no_local_constants():
    """Hypothesis mixes constants harvested from every module loaded so far (sys.modules) into what
    it generates, so even derandomized generation depends on what the process imported before. The
    corpus must not: generate with that pool empty (a private hook; skipped if it ever moves)."""
    try:
        from hypothesis.internal.conjecture import providers
        orig = providers._get_local_constants
        empty = providers.Constants()
    except (ImportError, AttributeError):      # pragma: no cover
        yield
        return
    providers._get_local_constants = lambda: empty
    try:
        yield
    finally:
        providers._get_local_constants = orig


def _collect_all(out, seen):
    from hypothesis import HealthCheck, Phase, given, settings

    for strategy in _mutations():
        got: list[Case] = []

        @settings(derandomize=True, database=None, max_examples=PER_KIND * 4, deadline=None,
                  phases=[Phase.generate], suppress_health_check=list(HealthCheck))
        @given(strategy)
        def collect(m):
            data, expected, kind = m
            raw = data if isinstance(data, bytes) else dump(data)
            if len(got) < PER_KIND and raw not in out and raw not in seen:
                out[raw] = case = (f"gen-{len(out):03d}-{kind}", raw, expected)
                got.append(case)

        collect()


def generated() -> list[Case]:
    return list(_generated())


def corpus() -> list[Case]:
    """Every malformed case: (case id, file bytes, expected substring of the error message)."""
    return hand_written() + generated()


BROWSER_IDS = ("json-truncated", "json-bom", "bytes-latin1", "top-list", "nan-leader-v", "overflow-1e400-duration",
               "bool-as-N", "string-number-T", "followers-empty", "pose-2-numbers", "A-not-square",
               "A-diagonal-nonzero", "edges-self-loop", "edges-and-A", "Nu-greater-than-N", "T-0",
               "v-min-equals-v-max", "unknown-key-nested", "schema-version-2", "name-too-long",
               "followers-over-limit", "steps-over-limit", "nest-100k-lists", "file-5MB-description")


def browser_subset() -> list[Case]:
    """A varied subset for the browser tests. A file above the browser's upload limit is refused by its size
    before it is parsed: its expected text is then the upload-limit message."""
    by_id = {c[0]: c for c in hand_written()}
    out = [by_id[i] for i in BROWSER_IDS] + generated()[::PER_KIND]
    return [(cid, raw, "larger than the upload limit" if over_gui_upload((cid, raw, exp)) else exp)
            for cid, raw, exp in out]


def over_gui_upload(case: Case) -> bool:
    return len(case[1]) > GUI_MAX_UPLOAD_BYTES
