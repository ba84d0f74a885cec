"""How a session coped with a person's motion (``demo --motion``): report.json keys."""

from __future__ import annotations

from typing import Any

import numpy as np

from .motion import CombinedDisplacement, PersonMotion
from .replan_session import BreathingResult

__all__ = ["motion_outcome"]


def _motion_of(b: BreathingResult) -> PersonMotion | None:
    d = b.result.scene.back.displacement
    if isinstance(d, CombinedDisplacement):
        for p in d.parts:
            if isinstance(p, PersonMotion):
                return p
    return d if isinstance(d, PersonMotion) else None


def motion_outcome(b: BreathingResult) -> dict[str, Any]:
    """``motion_outcome`` — ``followed`` (every planned stroke done, never stopped, the pad on
    the back ≥ 90 % of the stroke time while the person moved), ``lost_contact`` (done, but
    less), ``incomplete``, ``stopped_and_retreated`` (stopped, then the abort retreat ran away
    from the body), ``stopped`` — plus the strokes done and the force and contact while the
    person moved (the stroke samples in the shift's window, or every stroke sample for a
    sway)."""
    r = b.result
    log = r.log
    motion = _motion_of(b)
    t = np.asarray(log.t_s)
    if motion is not None and motion.kind == "shift":
        window = (t >= motion.start_s) & (t <= motion.start_s + motion.duration_s + 1.0)
    else:
        window = np.ones_like(t, dtype=bool)
    window &= log.in_segment("stroke")
    aborted = log.in_segment("abort")
    retreated = bool(aborted.any()) and bool(aborted[-1] or log.in_segment("retreat")[-1])
    force = np.asarray(log.force_n)[window]
    contact = float((force > 0.05).mean()) if force.size else 0.0
    if r.stopped:
        # the abort ran to its end: the last logged steps are the abort's, away from the body
        outcome = "stopped_and_retreated" if retreated else "stopped"
    elif r.strokes_done < r.strokes_planned:
        outcome = "incomplete"
    else:
        outcome = "followed" if contact >= 0.9 else "lost_contact"
    return {
        "motion_outcome": outcome,
        "motion_strokes_done": int(r.strokes_done),
        "motion_strokes_planned": int(r.strokes_planned),
        "motion_force_max_n": float(force.max()) if force.size else 0.0,
        "motion_contact_fraction": contact,
        "motion_abort_steps": int(aborted.sum()),
        "motion_stop_reason": r.stop_reason,
        "follow_splices": int(b.follow.get("splices", 0)),
        "follow_partial": int(b.follow.get("partial", 0)),
        "follow_refused": int(b.follow.get("refused", 0)),
    }
