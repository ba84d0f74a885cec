"""The force a person feels during a stroke, against the set point.

Force error = the true contact force (MuJoCo's pad–back contact, not the sensor's reading)
minus the set point. The true force is the resultant of the pad's contact forces on the back
(``SessionLog.contact_resultant_n``) along the back's true outward normal at the contact point
— what a force plate under the skin would read as pressing force. (The log's ``force_n`` sums
every contact point's normal force whatever its direction; on the curved face of the pad the
points' normals spread by up to ~10°, and the sum reads ≈ 5–10 % above the resultant.) It is
taken at every 2 ms step of each stroke from 0.3 s after
the pad first touched the back in that stroke cycle (the landing transient excluded) to the
stroke's end. The position-only baseline is measured against the same set point.
Contact loss: as :func:`~backstroke.sim.gap.contact_losses` (under 0.1 N for > 20 ms).

MuJoCo's pad–height-field contact drops to zero for single 2 ms steps now and then while the
pad stays pressed (a solver artefact, see :mod:`~backstroke.sim.gap`: a pad and skin pressed
together by newtons cannot part and meet again within a step). Those dropout steps — under
0.1 N, in a run shorter than 20 ms — are left out of the force error and counted in
``dropout_steps``; a real loss (longer) stays in.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import NDArray

from ..errors import InputError
from .gap import contact_losses
from .session import SEGMENTS, SessionResult

__all__ = ["FORCE_SETTLE_S", "ForceMetrics", "force_metrics", "force_samples", "offset_bound_note"]

F64 = NDArray[np.float64]
#: Time after first touch excluded from the force error (s).
FORCE_SETTLE_S = 0.3
#: True force above which the pad touches the back (N).
TOUCH_N = 0.1
#: How close to its bound the force loop's offset counts as at the bound (m).
OFFSET_BOUND_TOL_M = 1e-4
#: Time at the bound (s) from which :func:`offset_bound_note` speaks: 50 steps, not a blip.
OFFSET_BOUND_NOTE_S = 0.1


@dataclass(frozen=True)
class ForceMetrics:
    """Force error against ``setpoint_n`` over the strokes (N, s)."""

    setpoint_n: float
    force_error_rms_n: float
    force_error_max_n: float
    """Largest |true force − set point|."""
    force_error_mean_n: float
    contact_lost_s: float
    longest_contact_loss_s: float
    samples: int
    contact_force_sum_mean_n: float
    """Mean of the log's sum of contact-point normal forces over the same samples."""
    dropout_steps: int
    """Single-step solver dropouts left out of the error (see the module doc)."""
    force_error_rms_10ms_n: float
    """RMS error of the contact force averaged over 10 ms (5 steps, dropouts included): the
    impulse-preserving reading. The loop holds this average at the set point, so leaving the
    dropouts out (``force_error_rms_n``) biases a force-controlled run's error by about
    +set point × dropout share; this figure does not."""
    sensor_error_rms_n: float | None
    """Force-controlled runs: the loop's filtered reading minus the true force (RMS)."""
    offset_min_mm: float | None
    offset_max_mm: float | None
    offset_at_bound_s: float | None = None
    """Force-controlled runs: time of the measured stroke (s) the offset δ sat at its
    ±``offset_limit_m`` bound (within 0.1 mm): the loop could move the pad no further, so the
    set point was out of its reach there (the sign of ``offset_max_mm``/``offset_min_mm``
    says which way)."""

    def to_json(self) -> dict[str, object]:
        return asdict(self)


def pressing_force_n(result: SessionResult, idx: NDArray[np.int64]) -> F64:
    """(K,) the true pressing force at steps ``idx``: the contacts' resultant on the back
    along the back's true outward normal there (N, > 0 pressing)."""
    log, back = result.log, result.scene.back
    if back.displacement is None:
        normals = back.closest(log.pad_face_m[idx]).normal
    else:
        normals = np.vstack(
            [back.closest(log.pad_face_m[i : i + 1], t_s=float(log.t_s[i])).normal for i in idx]
        )
    return np.asarray(-np.sum(log.contact_resultant_n[idx] * normals, axis=1), dtype=np.float64)


def force_samples(result: SessionResult) -> NDArray[np.int64]:
    """Step indices of the strokes from 0.3 s after each stroke cycle's first touch."""
    log = result.log
    stroke_seg = SEGMENTS.index("stroke")
    keep: list[NDArray[np.int64]] = []
    for k in sorted(set(int(s) for s in log.stroke[log.stroke >= 0])):
        cycle = np.flatnonzero(log.stroke == k)
        touch = cycle[log.force_n[cycle] > TOUCH_N]
        if touch.size == 0:
            continue
        t0 = log.t_s[touch[0]] + FORCE_SETTLE_S
        sel = cycle[(log.segment[cycle] == stroke_seg) & (log.t_s[cycle] >= t0)]
        keep.append(sel)
    return np.concatenate(keep) if keep else np.zeros(0, np.int64)


def _dropouts(t_s: F64, force_n: F64) -> NDArray[np.bool_]:
    """Mask of samples in runs under the touch threshold no longer than 20 ms."""
    low = force_n < TOUCH_N
    out = np.zeros(low.size, bool)
    i = 0
    while i < low.size:
        if not low[i]:
            i += 1
            continue
        j = i
        while j + 1 < low.size and low[j + 1]:
            j += 1
        if t_s[j] - t_s[i] + 0.002 <= 0.02:
            out[i : j + 1] = True
        i = j + 1
    return out


def force_metrics(result: SessionResult, setpoint_n: float) -> ForceMetrics:
    """Force error of a session's strokes against ``setpoint_n`` (see the module doc)."""
    idx = force_samples(result)
    log = result.log
    if idx.size == 0:
        touched = bool(np.any(log.force_n[log.stroke >= 0] > TOUCH_N))
        raise InputError(
            f"the strokes touched the back for less than the {FORCE_SETTLE_S:g} s the force "
            "takes to settle; no force to measure"
            if touched
            else "the strokes never touched the back; no force to measure"
        )
    wide = np.unique(np.clip(np.concatenate([idx + d for d in range(-2, 3)]), 0, len(log.t_s) - 1))
    f_wide = np.zeros(len(log.t_s))
    f_wide[wide] = pressing_force_n(result, wide)
    avg = np.convolve(f_wide, np.ones(5) / 5, mode="same")
    rms_10ms = float(np.sqrt(np.mean((avg[idx] - setpoint_n) ** 2)))
    force = f_wide[idx]
    drop = _dropouts(log.t_s[idx], force)
    n_drop = int(drop.sum())
    idx, force = idx[~drop], force[~drop]
    err = force - setpoint_n
    stroke_idx = np.flatnonzero(log.in_segment("stroke"))
    losses, _ = contact_losses(log.t_s[stroke_idx], log.force_n[stroke_idx])
    fr = result.force
    sensor_rms = off_min = off_max = at_bound_s = None
    if fr is not None:
        sensor_rms = float(np.sqrt(np.mean((fr.measured_n[idx] - force) ** 2)))
        off_min = float(fr.offset_m[idx].min() * 1000)
        off_max = float(fr.offset_m[idx].max() * 1000)
        fc = result.config.force_control
        if fc is not None:
            at_bound = np.abs(fr.offset_m[idx]) >= fc.loop.offset_limit_m - OFFSET_BOUND_TOL_M
            at_bound_s = float(np.count_nonzero(at_bound) * result.config.scene.timestep_s)
    return ForceMetrics(
        setpoint_n=float(setpoint_n),
        force_error_rms_n=float(np.sqrt(np.mean(err**2))),
        force_error_max_n=float(np.max(np.abs(err))),
        force_error_mean_n=float(np.mean(err)),
        contact_lost_s=float(sum(d for _, d in losses)),
        longest_contact_loss_s=float(max((d for _, d in losses), default=0.0)),
        samples=int(idx.size),
        contact_force_sum_mean_n=float(log.force_n[idx].mean()),
        dropout_steps=n_drop,
        force_error_rms_10ms_n=rms_10ms,
        sensor_error_rms_n=sensor_rms,
        offset_min_mm=off_min,
        offset_max_mm=off_max,
        offset_at_bound_s=at_bound_s,
    )


def offset_bound_note(result: SessionResult, m: ForceMetrics) -> str:
    """One line when the force loop's offset sat at its bound for ``OFFSET_BOUND_NOTE_S`` or
    more of the measured stroke, so that the set point was not held there ("" otherwise):
    how long, which way, and the true force it held instead."""
    fc = result.config.force_control
    if fc is None or m.offset_at_bound_s is None or m.offset_at_bound_s < OFFSET_BOUND_NOTE_S:
        return ""
    inward = abs(m.offset_max_mm or 0.0) >= abs(m.offset_min_mm or 0.0)
    measured_s = m.samples * result.config.scene.timestep_s
    share = min(m.offset_at_bound_s / measured_s, 1.0) if measured_s > 0 else 1.0
    why = (
        "the pad and the tissue give no more within the bound: lower the set point"
        if inward
        else "the plan presses deeper than the set point needs (a calibration error?)"
    )
    return (
        f"the force loop's offset sat at its {'+' if inward else '−'}"
        f"{fc.loop.offset_limit_m * 1000:g} mm bound for {m.offset_at_bound_s:.2f} s "
        f"({share:.0%} of the measured stroke): the true force averaged "
        f"{m.setpoint_n + m.force_error_mean_n:.2f} N against the {m.setpoint_n:g} N set point "
        f"— {why}"
    )
