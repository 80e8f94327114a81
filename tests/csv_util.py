"""Contacts counted from the rows of trajectory.csv, as a user would count them (the safety tests)."""
from __future__ import annotations

import csv
import io

import numpy as np


def csv_contacts(text: str, r: float) -> dict:
    """{(name, name): first sample} of every pair of robots closer than 2 r in trajectory.csv's rows."""
    rows = list(csv.DictReader(io.StringIO(text)))
    names = list(dict.fromkeys(row["robot"] for row in rows))
    P = np.array([[float(row["x"]), float(row["y"])] for row in rows]).reshape(-1, len(names), 2)
    out: dict = {}
    for k in range(len(P)):
        D = np.linalg.norm(P[k][:, None] - P[k][None], axis=-1)
        for a, b in zip(*np.nonzero(np.triu(D < 2 * r, 1)), strict=True):
            out.setdefault((names[a], names[b]), k)
    return out


def csv_speeds(text: str) -> np.ndarray:
    """The v column of trajectory.csv's follower rows (the leader's row is 'L'; the last sample has no input,
    its cells are blank), m/s."""
    return np.array([float(r["v"]) for r in csv.DictReader(io.StringIO(text)) if r["robot"] != "L" and r["v"]])
