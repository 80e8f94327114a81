"""messages.csv (issue 22 item 6, docs/NETWORK.md "Reports"): per period and link, whether the message was
delivered, out of range, and how old the information the receiver used was. The loss statistics are
recomputed here from the file alone and compared with the summary and links.csv."""
from __future__ import annotations

import csv
import json
from collections import defaultdict
from pathlib import Path

import numpy as np

from app import cli
from core.network import run_lengths

PRESETS = Path(__file__).resolve().parents[1] / "presets"


def test_the_loss_statistics_come_back_from_messages_csv_alone(tmp_path, capsys):
    out = tmp_path / "out"
    preset = json.loads((PRESETS / "paper-lossy.json").read_text())
    preset["network"]["stale_after"] = 6                # some senders become unknown: in_use shows it
    path = tmp_path / "p.json"
    path.write_text(json.dumps(preset))
    assert cli.main(["run", str(path), "--out", str(out), "--duration", "20"]) == 0
    assert "messages.csv" in capsys.readouterr().out
    s = json.loads((out / "summary.json").read_text())["network"]
    with (out / "messages.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == ["period", "t", "sender", "receiver", "delivered", "out_of_range", "age", "in_use"]
    by_link: dict[tuple[str, str], list[dict]] = defaultdict(list)
    for r in rows:
        by_link[(r["sender"], r["receiver"])].append(r)
    K = 200
    assert all(len(v) == K for v in by_link.values())
    deliv = np.array([[int(r["delivered"]) for r in v] for v in by_link.values()], bool)     # (links, K)
    oor = np.array([[int(r["out_of_range"]) for r in v] for v in by_link.values()], bool)
    age = np.array([[int(r["age"]) for r in v] for v in by_link.values()])
    use = np.array([[int(r["in_use"]) for r in v] for v in by_link.values()], bool)
    periods = np.array([int(r["period"]) for r in next(iter(by_link.values()))])
    np.testing.assert_array_equal(periods, np.arange(K))
    assert float(next(iter(by_link.values()))[37]["t"]) == 3.7
    # the summary's counts
    assert deliv.size == s["sent"] and int(deliv.sum()) == s["delivered"] and int((~deliv).sum()) == s["lost"]
    assert (~deliv).mean() == s["lost_fraction"] and int(oor.sum()) == s["out_of_range"]
    assert int(age.max()) == s["max_age"]
    assert not (deliv & oor).any()
    # links.csv, link by link
    with (out / "links.csv").open() as f:
        for r in csv.DictReader(f):
            d = deliv[list(by_link).index((r["sender"], r["receiver"]))]
            assert (len(d), int(d.sum()), int((~d).sum())) == (int(r["sent"]), int(r["delivered"]), int(r["lost"]))
    # the ages follow from the delivered flags (delay 0): 0 when delivered, one more each period otherwise
    want = np.zeros_like(age)
    for k in range(K):
        want[:, k] = np.where(deliv[:, k], 0, (want[:, k - 1] + 1) if k else 0)
    np.testing.assert_array_equal(age, want)
    heard = np.cumsum(deliv, axis=1) > 0
    heard_before = np.hstack([np.zeros((len(heard), 1), bool), heard[:, :-1]])
    leader = np.array([a == "L" for a, _ in by_link])[:, None]
    np.testing.assert_array_equal(use, (age <= 6) | leader | ~(heard_before | deliv))
    assert (~use).any()
    # the channel's statistics: loss near 0.3, runs of losses near 4 (lost by the channel, not the range)
    lost = ~deliv & ~oor
    runs = run_lengths(lost)
    assert 0.2 < lost.mean() < 0.4 and 2.5 < runs.mean() < 6.0
