"""Metrics of a run: shape, centroid and heading errors, settling times, limits, the summary."""
from __future__ import annotations

import numpy as np

from .living import alive, cut_off_status, cut_samples, exempt, failures
from .measures import centroid_error, heading_error, largest_error, settling_time, shape_error
from .safety import contacts, positions
from .safety_report import plan_text, slack_block, start_block, start_text
from .safety_stale import stale_block, stale_text

VIOLATION_TOL = 1e-9
CONVERGED_TOL = 1e-2


def consensus_error(result) -> np.ndarray:
    """Largest |e1|, |e2| component over the followers alive at the end (core.living) at each time, (K+1,)."""
    live = alive(result)
    return largest_error(result.e1[:, live], result.e2[:, live])


def limit_violations(result) -> dict:
    """Per limit that the method enforces: the number of steps exceeding it by more than 1e-9."""
    sc = result.scenario
    v, w = result.v, result.omega
    if not len(v):
        return {"v": 0, "omega": 0, "domega": 0, "du2": 0, "total_steps": 0, "du2_by_avoidance": 0}
    w_prev = np.vstack([np.zeros((1, sc.M)), w[:-1]])
    z3 = result.z[:-1, :, 2]
    k2 = 1 + sc.alpha ** 2
    u2 = v - k2 * w * z3
    u2_prev = np.vstack([np.zeros((1, sc.M)), u2[:-1]])
    tol = VIOLATION_TOL
    avoided = getattr(result, "avoided", None)
    avoided = np.zeros(v.shape, bool) if avoided is None or avoided.shape != v.shape else avoided
    stopped = exempt(result, v.shape)          # a failed follower's stop is an event, not a violation
    ok = np.ones(v.shape, bool) if stopped is None else ~stopped
    with np.errstate(invalid="ignore"):
        du2 = (np.abs(u2 - u2_prev) > sc.dv_max + tol) & ok
        bad = {
            "v": (((v > sc.v_max + tol) | (v < sc.v_min - tol)) & ok).any(axis=1),
            "omega": ((np.abs(w) > sc.omega_max + tol) & ok).any(axis=1),
            "domega": ((np.abs(w - w_prev) > sc.domega_max + tol) & ok).any(axis=1),
            "du2": (du2 & ~avoided).any(axis=1),
        }
    out = {k: int(b.sum()) for k, b in bad.items()}
    out["total_steps"] = int(np.logical_or.reduce(list(bad.values())).sum())
    # the safety filter's speed changes are not bound by the u2 increment (core.safety): counted apart
    out["du2_by_avoidance"] = int((du2 & avoided).any(axis=1).sum())
    return out


GROWTH = 2.0          # errors beyond GROWTH x their start (at least CONVERGED_TOL) have grown, not decayed
GROWTH_GRACE = 10     # samples: a transient in the first steps is not yet a divergence


def divergence(t: np.ndarray, err: np.ndarray, e_max: float, start: float | None = None,
               stopped: str | None = None) -> str | None:
    """The one rule for a diverged run, judged on the record so far; the reason, or None.

    t (n,) s and err (n,), the largest consensus error at each sample (``consensus_error``). Diverged:
    the engine stopped the run (``stopped``), an error is not finite, an error exceeded e_max, or, after
    GROWTH_GRACE samples, the errors of the last tenth of the record exceed GROWTH times their start
    (``start``, default err[0], at least CONVERGED_TOL) instead of decaying. The summary judges a whole
    run with it and the live designer the run so far, after every step.
    """
    if stopped:
        return stopped
    err = np.asarray(err, float)
    if not len(err):
        return None
    if not np.isfinite(err).all():
        return "non-finite consensus errors"
    if err.max() > e_max:
        k = int(np.argmax(err > e_max))
        return f"a consensus error ({err[k]:.3g}) exceeded e_max = {e_max:g} at t = {t[k]:.2f} s"
    first = float(err[0]) if start is None else float(start)
    tail = err[-max(1, len(err) // 10):].max()
    if len(err) > GROWTH_GRACE and tail > GROWTH * max(first, CONVERGED_TOL):
        return f"the consensus errors grew from {first:.3g} to {tail:.3g} instead of decaying"
    return None


def diverged(result) -> tuple[bool, str | None]:
    """(diverged, reason) of a run by ``divergence``."""
    why = divergence(result.t, consensus_error(result), result.scenario.e_max, stopped=result.stopped)
    return why is not None, why


def deviations(result) -> dict:
    """Every departure from the QPs as posed, over the run (README, 'When a bound cannot be met'), per
    subsystem [heading, lateral]: input-bound rows widened to the reachable edge (and the QPs concerned),
    error-bound rows dropped, QP solves not solved as posed (all exchange rounds counted), solves whose
    applied result missed the tolerance even without error rows, and the steps with any of them."""
    def per(a) -> list[int]:
        return [int(x) for x in np.asarray(a).reshape(-1, 2).sum(axis=0)]
    keys = ("relaxed_rows", "relaxed", "dropped_rows", "unsolved", "failed")
    steps = np.zeros(result.steps, dtype=bool)
    for k in keys:
        steps |= np.asarray(getattr(result, k)).reshape(-1, 2).any(axis=1)
    out = {"relaxed_input_rows": per(result.relaxed_rows), "relaxed_qps": per(result.relaxed),
           "dropped_error_rows": per(result.dropped_rows), "unsolved_qps": per(result.unsolved),
           "failed_qps": per(result.failed), "steps_affected": int(steps.sum())}
    first = np.flatnonzero(steps)
    out["first_step"] = int(first[0]) if len(first) else None
    return out


def deviation_text(d: dict) -> str:
    """One line on the departures from the QPs as posed (metrics.deviations), heading / lateral."""
    if not d["steps_affected"]:
        return "every QP solved as posed (no bound widened or dropped)"

    def two(k):
        return " / ".join(str(x) for x in d[k])
    text = (f"{d['steps_affected']} steps deviated, from step {d['first_step']} (heading / lateral): "
            f"{two('relaxed_input_rows')} input-bound rows widened to the reachable edge, "
            f"{two('dropped_error_rows')} error-bound rows dropped, {two('unsolved_qps')} QPs not solved as posed")
    if any(d["failed_qps"]):
        text += f", {two('failed_qps')} NOT SOLVED even without their error bounds (inputs from unconverged iterates)"
    return text


def final_errors(result) -> dict:
    """summary.json's "final": the errors at the last sample of the followers alive at the end (core.living):
    e1_max (rad), e2_max, shape_error, centroid_error (m), heading_error (rad)."""
    live = alive(result)
    offs = result.scenario.offsets[live]
    P = result.poses[-1][live]
    return {
        "e1_max": float(np.abs(result.e1[-1][live]).max()),
        "e2_max": float(np.abs(result.e2[-1][live]).max()),
        "shape_error": float(shape_error(P, offs)),
        "centroid_error": float(centroid_error(P, result.leader[-1], offs)),
        "heading_error": float(heading_error(P, result.leader[-1])),
    }


def summarize(result, analysis=None) -> dict:
    """The summary.json content (docs/CLI.md)."""
    sc = result.scenario
    err = consensus_error(result)
    fin = final_errors(result)
    cut = cut_samples(result)           # a cut-off follower's errors say nothing: never settled
    cut_off = None if getattr(result, "cut_off", None) is None else cut_off_status(result.t, result.cut_off)
    err_settle = err if cut is None else np.where(cut, np.inf, err)
    viol = limit_violations(result)
    div, why = diverged(result)
    converged = (not div and viol["total_steps"] == 0 and fin["e1_max"] < CONVERGED_TOL
                 and fin["e2_max"] < CONVERGED_TOL and fin["shape_error"] < CONVERGED_TOL
                 and fin["centroid_error"] < CONVERGED_TOL and (cut is None or not cut[-1]))
    out = {
        "name": sc.preset.name,
        "followers": sc.M,
        "steps": result.steps,
        "duration_s": float(result.t[-1]),
        "scheme": sc.scheme,
        "spanning_tree": None if analysis is None else analysis.spanning_tree,
        "converged": bool(converged),
        "diverged": bool(div),
        "diverged_reason": why if not (div and cut_off and cut_off["followers"]) else f"{why}; {cut_off['text']}",
        "final": fin,
        "settling_time": {"1e-2": settling_time(result.t, err_settle, 1e-2),
                          "1e-3": settling_time(result.t, err_settle, 1e-3)},
        "max": _maxima(result),
        "violations": viol["total_steps"],
        "violations_by_limit": {k: viol[k] for k in ("v", "omega", "domega", "du2")},
        "solver": _solver_block(result),
        "analysis": _analysis_block(analysis),
        "safety": safety_summary(result, viol),
        "wall_time_s": float(result.wall_time_s),
    }
    if getattr(sc, "failed", None) is not None:     # followers failed in the run, when (left out above)
        out["failed"] = failures(result)
    if cut_off is not None:             # followers cut off from the leader (core.cutoff), for the status line
        out["cut_off"] = cut_off
    if getattr(sc, "timeline", None) is not None:       # a scenario that changes over time
        from .timeline import phase_summary
        out["phases"], out["time_without_spanning_tree"] = phase_summary(result)
    if getattr(result, "network", None) is not None:       # only with an imperfect network (core.network)
        out["network"] = network_summary(result.network)
    return out


def _maxima(result) -> dict:
    """The largest |v|, |omega| and step-to-step changes of the run (summary.json's "max")."""
    v, w = result.v, result.omega
    if not len(v):
        return {"v": 0.0, "omega": 0.0, "dv": 0.0, "domega": 0.0}
    M = result.scenario.M
    w_prev = np.vstack([np.zeros((1, M)), w[:-1]])
    v_prev = np.vstack([np.zeros((1, M)), v[:-1]])
    return {"v": float(np.abs(v).max()), "omega": float(np.abs(w).max()),
            "dv": float(np.abs(v - v_prev).max()), "domega": float(np.abs(w - w_prev).max())}


def _solver_block(result) -> dict:
    """summary.json's "solver": iterations, rounds, relaxed and unsolved QPs, residuals, deviations."""
    sc = result.scenario
    K = max(result.steps, 1)
    return {
        "method": sc.method,
        "iterations": int(result.iterations.sum()),
        "iterations_per_step": [float(x) for x in result.iterations.sum(axis=0) / K],
        "max_iterations_one_qp": int(result.max_iterations.max()) if result.steps else 0,
        "rounds": int(result.rounds.sum()),
        "rounds_per_step": [float(x) for x in result.rounds.sum(axis=0) / K],
        "relaxed_qps": int(result.relaxed.sum()),
        "unsolved_qps": int(result.unsolved.sum()),
        "max_residual": float(result.residual.max()) if result.steps else 0.0,
        "deviations": deviations(result),
    }


def _analysis_block(analysis) -> dict | None:
    """summary.json's "analysis" (None without an Analysis)."""
    return None if analysis is None else {
        "heading_loop_spectral_radius": analysis.heading_loop_spectral_radius,
        "exchange_iteration_radius": analysis.exchange_iteration_radius,
        "lateral_decay_rate": analysis.lateral_decay_rate,
        "transient_gain": analysis.transient_gain if np.isfinite(analysis.transient_gain) else None,
        "unreachable_followers": analysis.unreachable,
    }


def safety_summary(result, violations: dict | None = None) -> dict:
    """summary.json's 'safety' block: contacts (core.safety.contacts, always measured) and what avoidance
    did: followers' speeds changed, the largest slack (m), increment bounds overridden. violations: the run's
    limit_violations if the caller has them already."""
    spec = result.scenario.safety
    c = contacts(result.t, result.poses, result.leader, spec)
    out = c.summary(spec is not None and len(spec.radii) > 0)
    out.update(start_block(c, positions(result.poses[0], result.leader[0]), spec))   # t = 0 apart
    out["text"] = start_text(c, out)
    out.update(stale_block(result, c))           # imperfect network only (core.safety_stale)
    avoided = np.asarray(result.avoided)
    out["avoidance"] = None if spec is None or not spec.avoid else {
        "steps": int(avoided.any(axis=1).sum()), "speed_changes": int(avoided.sum()),
        "max_slack": float(np.max(result.slack, initial=0.0)),
        "slack_steps": int((np.asarray(result.slack) > 0).sum()),
        "du2_overrides": (violations or limit_violations(result))["du2_by_avoidance"], **slack_block(result)}
    return out


def safety_text(s: dict) -> str:
    """summary.json's 'safety' block in words, with what avoidance did."""
    text = s["text"]
    a = s.get("avoidance")
    if a is not None:
        text += (f"; avoidance changed {a['speed_changes']} speeds in {a['steps']} steps, slack used in "
                 f"{a['slack_steps']} steps (largest {a['max_slack']:.3g} m)")
        if a.get("slack_clusters"):          # the joint QP's infeasible clusters (core.safety_joint)
            first = a["slack_clusters"][0]
            text += (f", first at {first['t']:.2f} s by {', '.join(first['robots'][:6])}"
                     f"{' ...' if len(first['robots']) > 6 else ''}") + plan_text(a)
    return text + stale_text(s)


NETWORK_KEYS = ("sent", "delivered", "lost", "lost_fraction", "max_age", "time_without_spanning_tree",
                "out_of_range")


def network_summary(report: dict) -> dict:
    """summary.json's "network": messages sent, delivered and lost (channel or range) over all directed
    links and periods, lost_fraction, max_age (periods) of any message used, time_without_spanning_tree (s)
    the links up did not reach every follower from the leader, out_of_range (messages)."""
    return {k: report[k] for k in NETWORK_KEYS}


def network_text(net: dict) -> str:
    """One line on the network of a run (network_summary)."""
    return (f"network: {net['sent']} messages sent, {net['delivered']} delivered, {net['lost']} lost "
            f"({100 * net['lost_fraction']:.1f}%, {net['out_of_range']} out of range); oldest message used "
            f"{net['max_age']} periods old; no spanning tree for {net['time_without_spanning_tree']:.1f} s")
