"""Lessons (issue 26): the format and its errors, design edits, the evaluator against core's own figures,
and `formation-designer lesson check` on the bundled lessons and on broken ones."""
from __future__ import annotations

import copy
import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from app.cli import main
from app.lessons.checking import check_lesson
from app.lessons.edits import apply_edits
from app.lessons.evaluate import Evaluator, failing, holds, run_values
from app.lessons.model import Check, Edit
from app.lessons.quantities import QUANTITIES, compare
from app.lessons.reading import LessonError, bundled_lessons, parse_lesson, read_lesson, start_preset
from core.analysis import boundary_crossings, heading_loop, radius_sweep
from core.metrics import shape_error
from core.preset import PresetError
from core.preset_io import read_preset
from core.scenario import Scenario
from core.simulate import simulate

ROOT = Path(__file__).resolve().parent.parent
PRESETS = ROOT / "presets"
LEMMA = json.loads((ROOT / "lessons" / "lemma-1.json").read_text())


def _refused(mutate) -> list[str]:
    data = copy.deepcopy(LEMMA)
    mutate(data)
    with pytest.raises(LessonError) as e:
        parse_lesson(data)
    return e.value.errors


def _design_lesson(first_check: dict, solution: list[dict]) -> dict:
    """A one-step lesson on the paper's case with a design-only check (no simulation)."""
    step = dict(LEMMA["steps"][0], check=first_check, solution=solution)
    return dict(LEMMA, steps=[step])


# ---------------------------------------------------------------- format

def test_unknown_quantity_is_named_with_its_path():
    errs = _refused(lambda d: d["steps"][1]["check"]["all"][0].update(quantity="rh0"))
    assert len(errs) == 1 and errs[0].startswith("steps[1].check.all[0].quantity: unknown quantity 'rh0'")


@pytest.mark.parametrize("mutate, where, words", [
    (lambda d: d["steps"][0]["check"].update(value="no"), "steps[0].check.value", "bool"),
    (lambda d: d["steps"][0]["check"].update(op="<"), "steps[0].check.op", "does not apply"),
    (lambda d: d["steps"][0]["check"].update(op="=~"), "steps[0].check.op", "unknown comparison"),
    (lambda d: d["steps"][0]["check"].update(code="__import__('os')"), "steps[0].check.code", "unknown key"),
    (lambda d: d["steps"][0].update(hints=[]), "steps[0].hints", "at least 1"),
    (lambda d: d["steps"][0].update(hints=["a", "b", "c"]), "steps[0].hints", "at most 2"),
    (lambda d: d["steps"][0].pop("solution"), "steps[0].solution", "required"),
    (lambda d: d["steps"][0]["check"].update(all=[]), "steps[0].check.all", "at least 1"),
    (lambda d: d["steps"][0]["check"].update(all=[{"quantity": "N", "op": "==", "value": 3}]), "steps[0].check",
     "exactly one"),
    (lambda d: d.update(start="no-such-preset"), "start", "no bundled preset"),
    (lambda d: d.update(start="../presets/paper-hold.json"), "start", "no bundled preset"),
    (lambda d: d.update(start={"schema_version": 1}), "start.duration", "required"),
    (lambda d: d.update(schema_version=2), "schema_version", "unsupported"),
    (lambda d: d["steps"][0]["solution"].append({"set": "mpc.R", "value": -1}), "steps[0].solution: mpc.R",
     "greater than or equal"),
    (lambda d: d["steps"][1]["solution"][0].update(add_edge=[3, 9]), "steps[1].solution: graph", "1..5"),
    (lambda d: d["steps"][0]["solution"].append({"set": "mpc.Rr", "value": 3}), "steps[0].solution: mpc.Rr",
     "unknown key"),
    (lambda d: d["steps"][0]["solution"].append({"pin": 1, "remove_edge": [1, 2]}), "steps[0].solution[1]",
     "exactly one"),
])
def test_malformed_lessons_name_the_field(mutate, where, words):
    errs = _refused(mutate)
    assert any(e.startswith(where + ":") and words in e for e in errs), errs


def test_nesting_is_bounded():
    c: dict = {"quantity": "rho", "op": "<", "value": 1}
    for _ in range(6):
        c = {"all": [c]}
    errs = _refused(lambda d: d["steps"][0].update(check=c))
    assert any("nested more than" in e for e in errs), errs


def test_bad_json_and_top_level():
    with pytest.raises(LessonError, match="invalid JSON"):
        parse_lesson("{")
    with pytest.raises(LessonError, match="JSON object"):
        parse_lesson("[]")


def test_every_quantity_has_a_meaning_and_a_known_kind():
    for q in QUANTITIES.values():
        assert q.meaning and q.kind in {"number", "count", "bool", "text", "list"}


def test_compare_semantics():
    assert compare(None, ">", 30) and not compare(None, "<", 20)     # never settled: infinitely long
    assert compare([2, 5], "contains", 5) and not compare([2], "contains", 5)
    assert compare("hold", "in", ["hold", "drop"]) and not compare("exchange", "in", ["hold", "drop"])
    assert compare(1.0, "<=", 1) and not compare(1.0, "<", 1) and compare(3, "!=", 2)
    c = Check.model_validate({"any": [{"quantity": "R", "op": ">", "value": 100},
                                      {"all": [{"quantity": "N", "op": "==", "value": 3},
                                               {"quantity": "N_u", "op": "==", "value": 1}]}]})
    assert holds(c, {"R": 10, "N": 3, "N_u": 1}) and not holds(c, {"R": 10, "N": 3, "N_u": 2})
    assert holds(c, {"R": 101, "N": 1, "N_u": 1})
    assert failing(c, {"R": 10, "N": 3, "N_u": 2}) == ["R > 100 (R = 10)", "N_u == 1 (N_u = 2)"]


# ---------------------------------------------------------------- edits

def _edits(*raw):
    return [Edit.model_validate(e) for e in raw]


def test_edge_edits_in_matrix_form():
    p = read_preset(PRESETS / "paper-section-vi.json")            # graph as A
    q = apply_edits(p, _edits({"remove_edge": [2, 5]}, {"add_edge": [3, 5], "weight": 2.5}, {"pin": 4}))
    A = np.array(q.adjacency())
    A0 = np.array(p.adjacency())
    assert A[4, 1] == 0 and A[4, 2] == 2.5 and A0[4, 1] == 1 and A0[4, 2] == 0
    mask = np.ones_like(A, bool)
    mask[4, 1] = mask[4, 2] = False
    assert (A[mask] == A0[mask]).all()
    assert q.graph.B == [1, 0, 0, 1, 0]


def test_edge_edits_in_list_form():
    p = read_preset(PRESETS / "swarm-chain-5.json")                 # graph as edges
    q = apply_edits(p, _edits({"remove_edge": [2, 3]}, {"add_edge": [1, 3]}, {"pin": 1, "weight": 0}))
    A = np.array(q.adjacency())
    assert A[2, 1] == 0 and A[2, 0] == 1 and A[1, 0] == 1 and q.graph.B[0] == 0


def test_set_by_path_validates_like_a_preset():
    p = read_preset(PRESETS / "paper-section-vi.json")
    q = apply_edits(p, _edits({"set": "followers.2.offset", "value": [0.5, -0.5]}, {"set": "mpc.Nu", "value": 1},
                              {"set": "network", "value": {"loss": 0.1}}))
    assert q.followers[2].offset == (0.5, -0.5) and q.mpc.Nu == 1 and q.network is not None
    assert p.mpc.Nu == 2 and p.network is None                    # the start preset is untouched
    with pytest.raises(PresetError, match="mpc: Nu"):
        apply_edits(p, _edits({"set": "mpc.Nu", "value": 4}))   # N_u > N
    with pytest.raises(PresetError, match="followers.9"):
        apply_edits(p, _edits({"set": "followers.9.offset", "value": [0, 0]}))


# ---------------------------------------------------------------- evaluator

def test_design_quantities_match_core_and_never_simulate():
    ev = Evaluator()
    p = read_preset(PRESETS / "paper-hold.json")
    v = ev.values(p, set(n for n, q in QUANTITIES.items() if not q.run))
    assert ev.simulations == 0
    sc = Scenario.from_preset(p)
    assert v["rho"] == heading_loop(sc)[0] and v["rho"] > 1
    assert (v["scheme"], v["N"], v["N_u"], v["Q"], v["R"], v["followers"]) == ("hold", 3, 2, 1e4, 10.0, 5)
    broken = apply_edits(p, _edits({"remove_edge": [2, 5]}))
    b = ev.values(broken, {"spanning_tree", "unreachable"})
    assert b == {"spanning_tree": False, "unreachable": [5]}


def test_hold_lesson_accepts_exactly_the_ten_percent_band_of_the_crossing():
    """The lesson's bounds come from the rho-vs-R curve: its crossing computed here on a fine grid."""
    sc = Scenario.from_preset(read_preset(PRESETS / "paper-hold.json"))
    R = np.geomspace(100, 200, 201)
    cross = boundary_crossings(R, radius_sweep(sc, R))
    assert len(cross) == 1 and abs(cross[0] - 134.1) < 0.5
    assert heading_loop(replace(sc, R=cross[0] * 0.995))[0] > 1 > heading_loop(replace(sc, R=cross[0] * 1.005))[0]
    lesson = read_lesson("heading-loop-hold")
    bounds = {c.op: c.value for c in lesson.steps[0].check.all or [] if c.quantity == "R"}
    assert bounds[">="] == pytest.approx(0.9 * cross[0], rel=2e-3)
    assert bounds["<="] == pytest.approx(1.1 * cross[0], rel=2e-3)
    ev, p = Evaluator(), start_preset(lesson)
    for r, ok in ((130.0, False), (136.0, True), (147.0, True), (150.0, False), (1000.0, False)):
        assert ev.passes(lesson.steps[0].check, apply_edits(p, _edits({"set": "mpc.R", "value": r})))[0] is ok, r


def test_run_quantities_from_the_run_and_cached_per_design():
    ev = Evaluator()
    p = apply_edits(read_preset(PRESETS / "paper-section-vi.json"), _edits({"remove_edge": [2, 5]}))
    names = {"converged", "final_shape_error", "time_without_spanning_tree", "settling_time", "new_contacts"}
    v = ev.values(p, names)
    assert ev.simulations == 1
    assert ev.values(p, names) == v and ev.simulations == 1            # cached
    res = simulate(Scenario.from_preset(p))
    assert v["final_shape_error"] == pytest.approx(float(shape_error(res.poses[-1], res.scenario.offsets)))
    assert v["converged"] is False and v["time_without_spanning_tree"] == pytest.approx(p.duration)
    err = np.maximum(np.abs(res.e1).max(axis=1), np.abs(res.e2).max(axis=(1, 2)))     # every follower alive
    late = np.flatnonzero(err >= 1e-2)
    expect = None if late[-1] == len(err) - 1 else float(res.t[late[-1] + 1])
    assert v["settling_time"] == expect and expect is not None     # Lemma 1: the errors settle, the shape not
    assert v["final_shape_error"] > 0.1


def test_time_without_spanning_tree_takes_the_timeline_or_the_network():
    base = {"duration_s": 30.0, "converged": True, "settling_time": {"1e-2": 3.0}, "final": {"shape_error": 0.0},
            "safety": {"new_collisions": 1, "new_obstacle_hits": 2}}
    assert run_values(base, True)["time_without_spanning_tree"] == 0.0
    assert run_values(base, False)["time_without_spanning_tree"] == 30.0
    assert run_values({**base, "time_without_spanning_tree": 10.0}, True)["time_without_spanning_tree"] == 10.0
    assert run_values({**base, "network": {"time_without_spanning_tree": 4.5}}, True)[
        "time_without_spanning_tree"] == 4.5
    assert run_values(base, True)["new_contacts"] == 3 and run_values(base, True)["cut_off"] is False
    assert run_values({**base, "cut_off": {"followers": [4]}}, True)["cut_off"] is True


# ---------------------------------------------------------------- lesson check

def test_check_names_a_step_that_passes_at_its_start():
    lesson = parse_lesson(_design_lesson({"quantity": "rho", "op": "<", "value": 1},
                                         [{"set": "mpc.R", "value": 20}]))
    problems = check_lesson(lesson)
    assert len(problems) == 1 and problems[0].startswith("steps[0]: already passes at its start")
    assert "rho" in problems[0]


def test_check_names_the_failing_quantity_of_a_wrong_solution(tmp_path, capsys):
    data = _design_lesson({"quantity": "N_u", "op": "==", "value": 1}, [{"set": "mpc.R", "value": 20}])
    lesson = parse_lesson(data)
    problems = check_lesson(lesson)
    assert problems == ["steps[0]: its reference solution does not pass: N_u == 1 (N_u = 2)"]
    f = tmp_path / "wrong.json"
    f.write_text(json.dumps(data))
    assert main(["lesson", "check", str(f)]) == 2
    assert "N_u == 1 (N_u = 2)" in capsys.readouterr().err


def test_cli_refuses_a_malformed_lesson_naming_the_field(tmp_path):
    data = copy.deepcopy(LEMMA)
    data["steps"][1]["check"]["all"][0]["quantity"] = "rh0"
    f = tmp_path / "bad.json"
    f.write_text(json.dumps(data))
    r = subprocess.run([sys.executable, "-m", "app.cli", "lesson", "check", str(f)], cwd=ROOT,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "steps[1].check.all[0].quantity: unknown quantity 'rh0'" in r.stderr
    assert "Traceback" not in r.stderr
    assert main(["lesson", "check", str(tmp_path / "missing.json")]) == 2


def test_there_are_six_bundled_lessons_each_from_a_bundled_preset():
    names = [p.stem for p in bundled_lessons()]
    assert len(names) >= 6
    for n in names:
        lesson = read_lesson(n)
        assert isinstance(lesson.start, str) and (PRESETS / lesson.start).is_file()


@pytest.mark.parametrize("name", [p.stem for p in bundled_lessons()])
def test_lesson_check_passes_every_bundled_lesson(name, capsys):
    assert main(["lesson", "check", name]) == 0, capsys.readouterr().err
    out = capsys.readouterr().out
    assert "none passing at its start" in out and "PROBLEM" not in out


def test_the_example_in_docs_lessons_md_is_a_sound_lesson():
    """The lecturers' example is a lesson that passes `lesson check` (design quantities only: no run)."""
    text = (ROOT / "docs" / "LESSONS.md").read_text()
    example = text.split("```json", 1)[1].split("```", 1)[0]
    ev = Evaluator()
    assert check_lesson(parse_lesson(example), ev) == [] and ev.simulations == 0


def test_progress_moves_on_only_when_the_students_design_passes():
    """A student's way through the Lemma 1 lesson, with their own edits (not the reference solution)."""
    from app.lessons.progress import LessonProgress
    lesson = read_lesson("lemma-1")
    prog = LessonProgress(lesson)
    p = start_preset(lesson)
    v = prog.evaluate(p)
    assert v is not None and not v.passed and prog.step == 0 and v.failing == ["spanning_tree == false "
                                                                               "(spanning_tree = True)"]
    assert prog.hint() == lesson.steps[0].hints[0] and prog.hint() == lesson.steps[0].hints[1]
    assert prog.hint() is None
    p = apply_edits(p, _edits({"pin": 1, "weight": 0}))                 # the student's own way to break it
    assert prog.evaluate(p).passed and prog.step == 1 and prog.hints_shown == 0
    p = apply_edits(p, _edits({"pin": 3}))                               # repaired with a pin, not an edge
    res = simulate(Scenario.from_preset(p))
    before = prog.evaluator.simulations
    v = prog.evaluate(p, res)
    assert prog.evaluator.simulations == before                        # the given run was used
    assert v.values == {"spanning_tree": True, "converged": True} and v.passed     # pinning R3 instead also works
    assert prog.finished and prog.evaluate(p) is None and prog.passed == [0, 1]
