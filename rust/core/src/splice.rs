//! Splicing a re-planned joint trajectory into the executing one: the replanner's blend.
//!
//! All trajectories are sampled every `dt_s` and given from the splice sample on, row-major
//! (6 joint values a sample, radians, rad/s, rad/s²). The blend is a quintic weight
//! `w(x) = x³(10 − 15x + 6x²)`, `x = k / nb`, over `nb` samples, so the weight, its rate and
//! its acceleration are zero at the splice: position, velocity and acceleration continuous.
//!
//! - Without a `target`: `old` until the splice, then `old + w·(new − old)` over the blend
//!   window and `new` after it (`old` held at its last position at rest past its end).
//! - With a `target` (the plan `old` is still blending into, from the splice sample on, as
//!   long as `new`): `old + w·(new − target)` — the change is ramped in on top of the blend
//!   under way instead of restarting it.
//!
//! [`splice_within_limits`] lengthens the blend from `blend_s` until the window keeps the
//! joint velocity and acceleration limits and the TCP speed ceiling (FK at the tool), by the
//! root of the acceleration excess (a quintic's acceleration falls as 1/T², its speed as
//! 1/T). Each try evaluates only the blend window (plus one sample); the whole trajectory is
//! built once, for the blend that passes.

use crate::error::{Error, Result};
use crate::kinematics::UrArm;

/// One joint trajectory from the splice sample on: positions, velocities, accelerations,
/// each `6 × len` values, row-major.
#[derive(Debug, Clone, Copy)]
pub struct Motion<'a> {
    /// Positions (rad).
    pub q: &'a [f64],
    /// Velocities (rad/s).
    pub qd: &'a [f64],
    /// Accelerations (rad/s²).
    pub qdd: &'a [f64],
}

impl<'a> Motion<'a> {
    /// The motion of `q`, `qd`, `qdd` (6 values a sample each), checked to be the same
    /// length, a whole number of samples and at least one.
    pub fn new(what: &'static str, q: &'a [f64], qd: &'a [f64], qdd: &'a [f64]) -> Result<Self> {
        if q.is_empty() || !q.len().is_multiple_of(6) || qd.len() != q.len() || qdd.len() != q.len()
        {
            return Err(Error::Shape {
                what,
                expected: "(M, 6) positions, velocities and accelerations, M ≥ 1".into(),
                got: format!("{} / {} / {} values", q.len(), qd.len(), qdd.len()),
            });
        }
        Ok(Self { q, qd, qdd })
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.q.len() / 6
    }

    /// Whether there are no samples (never, for a checked motion).
    pub fn is_empty(&self) -> bool {
        self.q.is_empty()
    }
}

/// The limits a spliced blend window must keep.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BlendLimits {
    /// Joint velocity limits (rad/s).
    pub velocity_rad_s: [f64; 6],
    /// Joint acceleration limits (rad/s²).
    pub acceleration_rad_s2: [f64; 6],
    /// TCP speed ceiling (m/s).
    pub max_tcp_speed_mps: f64,
}

/// A spliced trajectory, `6 × len(new)` values each.
#[derive(Debug, Clone, PartialEq)]
pub struct Spliced {
    /// Positions (rad).
    pub q_rad: Vec<f64>,
    /// Velocities (rad/s).
    pub qd_rad_s: Vec<f64>,
    /// Accelerations (rad/s²).
    pub qdd_rad_s2: Vec<f64>,
    /// The blend used (s).
    pub blend_s: f64,
}

/// What [`splice_within_limits`] decided.
#[derive(Debug, Clone, PartialEq)]
pub enum SpliceOutcome {
    /// A blend that keeps the limits.
    Spliced(Spliced),
    /// Less of the stroke is left than the shortest blend (`left_s`).
    NoRoom {
        /// Duration of `new` (s).
        left_s: f64,
    },
    /// No blend up to `max_blend_s` keeps the limits; the last try's excess
    /// (joint velocity / limit, joint acceleration / limit, TCP speed / ceiling).
    OverLimits {
        /// The longest blend allowed (s).
        max_blend_s: f64,
        /// The last try's excess.
        excess: [f64; 3],
    },
}

/// Round half to even, as Python's `round`.
fn round_even(x: f64) -> f64 {
    x.round_ties_even()
}

/// Samples in a blend of `blend_s` (at least 1, at most `m`).
fn blend_samples(blend_s: f64, dt_s: f64, m: usize) -> usize {
    let nb = round_even(blend_s / dt_s).max(1.0);
    if nb >= m as f64 {
        m
    } else {
        nb as usize
    }
}

/// The blend weight, its rate and its acceleration at sample `k` of an `nb`-sample blend of
/// duration `t_s` (1, 0, 0 from `k = nb` on).
fn weights(k: usize, nb: usize, t_s: f64) -> (f64, f64, f64) {
    if k >= nb {
        return (1.0, 0.0, 0.0);
    }
    let x = k as f64 / nb as f64;
    let w = x * x * x * (10.0 - 15.0 * x + 6.0 * x * x);
    let wd = 30.0 * x * x * (1.0 - x) * (1.0 - x) / t_s;
    let wdd = 60.0 * x * (1.0 - x) * (1.0 - 2.0 * x) / (t_s * t_s);
    (w, wd, wdd)
}

fn check_target(new: &Motion<'_>, target: Option<Motion<'_>>, old: &Motion<'_>) -> Result<()> {
    if let Some(t) = target {
        if t.len() != new.len() || old.len() != new.len() {
            return Err(Error::Shape {
                what: "target",
                expected: "old, new and target the same length from the splice sample".into(),
                got: format!("{} / {} / {} samples", old.len(), new.len(), t.len()),
            });
        }
    }
    Ok(())
}

/// Writes the first `n` samples of the splice of `new` into `old` with an `nb`-sample blend
/// (duration `nb · dt_s`) into `q`, `qd`, `qdd` (`6 n` values each).
#[allow(clippy::too_many_arguments)]
fn write_spliced(
    old: &Motion<'_>,
    new: &Motion<'_>,
    target: Option<Motion<'_>>,
    nb: usize,
    dt_s: f64,
    n: usize,
    q: &mut [f64],
    qd: &mut [f64],
    qdd: &mut [f64],
) {
    let t_s = nb as f64 * dt_s;
    let n_old = old.len();
    let head = n.min(nb);
    for k in 0..head {
        let (w, wd, wdd) = weights(k, nb, t_s);
        let r = 6 * k;
        match target {
            Some(tg) => {
                for j in r..r + 6 {
                    let dq = new.q[j] - tg.q[j];
                    let dqd = new.qd[j] - tg.qd[j];
                    let dqdd = new.qdd[j] - tg.qdd[j];
                    q[j] = old.q[j] + w * dq;
                    qd[j] = old.qd[j] + w * dqd + wd * dq;
                    qdd[j] = old.qdd[j] + w * dqdd + 2.0 * wd * dqd + wdd * dq;
                }
            }
            None => {
                // past its end the old trajectory rests at its last position
                let (qo, qdo, qddo): ([f64; 6], [f64; 6], [f64; 6]) = if k < n_old {
                    (
                        std::array::from_fn(|j| old.q[r + j]),
                        std::array::from_fn(|j| old.qd[r + j]),
                        std::array::from_fn(|j| old.qdd[r + j]),
                    )
                } else {
                    let last = 6 * (n_old - 1);
                    (std::array::from_fn(|j| old.q[last + j]), [0.0; 6], [0.0; 6])
                };
                for j in 0..6 {
                    let dq = new.q[r + j] - qo[j];
                    let dqd = new.qd[r + j] - qdo[j];
                    q[r + j] = qo[j] + w * dq;
                    qd[r + j] = qdo[j] + w * dqd + wd * dq;
                    qdd[r + j] =
                        qddo[j] + w * (new.qdd[r + j] - qddo[j]) + 2.0 * wd * dqd + wdd * dq;
                }
            }
        }
    }
    // Past the blend the weight is 1 and its derivatives 0: the change added whole (with a
    // target) or `new` itself, in flat loops over the rest of the arrays.
    let (a, b) = (6 * head, 6 * n);
    if a >= b {
        return;
    }
    match target {
        Some(tg) => {
            let tail = |out: &mut [f64], o: &[f64], nw: &[f64], t: &[f64]| {
                for (((y, &o), &nw), &t) in out[a..b]
                    .iter_mut()
                    .zip(&o[a..b])
                    .zip(&nw[a..b])
                    .zip(&t[a..b])
                {
                    *y = o + (nw - t);
                }
            };
            tail(q, old.q, new.q, tg.q);
            tail(qd, old.qd, new.qd, tg.qd);
            tail(qdd, old.qdd, new.qdd, tg.qdd);
        }
        None => {
            q[a..b].copy_from_slice(&new.q[a..b]);
            qd[a..b].copy_from_slice(&new.qd[a..b]);
            qdd[a..b].copy_from_slice(&new.qdd[a..b]);
        }
    }
}

/// The splice of `new` into `old` with a blend of `blend_s` (see the module doc); `target`
/// as long as `new`, and then `old` too. The result is as long as `new`.
pub fn splice(
    old: Motion<'_>,
    new: Motion<'_>,
    target: Option<Motion<'_>>,
    dt_s: f64,
    blend_s: f64,
) -> Result<Spliced> {
    check_target(&new, target, &old)?;
    let m = new.len();
    let nb = blend_samples(blend_s, dt_s, m);
    let (mut q, mut qd, mut qdd) = (vec![0.0; 6 * m], vec![0.0; 6 * m], vec![0.0; 6 * m]);
    write_spliced(&old, &new, target, nb, dt_s, m, &mut q, &mut qd, &mut qdd);
    Ok(Spliced {
        q_rad: q,
        qd_rad_s: qd,
        qdd_rad_s2: qdd,
        blend_s,
    })
}

fn nan_max(acc: f64, x: f64) -> f64 {
    if acc.is_nan() || x.is_nan() {
        f64::NAN
    } else {
        acc.max(x)
    }
}

/// Samples the excess check of a `blend_s` blend looks at: the window plus one sample.
fn window_samples(blend_s: f64, dt_s: f64, m: usize) -> usize {
    let nb = round_even(blend_s / dt_s) + 2.0;
    if nb >= m as f64 {
        m
    } else {
        nb.max(0.0) as usize
    }
}

/// How far the first `n` samples of a trajectory are over the limits: (joint velocity /
/// limit, joint acceleration / limit, TCP speed / ceiling), worst sample, NaN if any value
/// is NaN. The TCP speed is from `arm`'s FK at its tool, sample to sample.
fn excess_of(
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    n: usize,
    dt_s: f64,
    arm: &UrArm,
    limits: &BlendLimits,
) -> [f64; 3] {
    let (mut v, mut a) = (f64::NEG_INFINITY, f64::NEG_INFINITY);
    for k in 0..n {
        for j in 0..6 {
            v = nan_max(v, qd[6 * k + j].abs() / limits.velocity_rad_s[j]);
            a = nan_max(a, qdd[6 * k + j].abs() / limits.acceleration_rad_s2[j]);
        }
    }
    let mut tcp = 0.0_f64;
    if n >= 2 {
        let pos = |k: usize| {
            let qk: [f64; 6] = std::array::from_fn(|j| q[6 * k + j]);
            arm.fk(&qk).translation.vector
        };
        let mut prev = pos(0);
        for k in 1..n {
            let p = pos(k);
            tcp = nan_max(tcp, (p - prev).norm());
            prev = p;
        }
        tcp /= dt_s;
    }
    [v, a, tcp / limits.max_tcp_speed_mps]
}

/// The excess of a spliced trajectory's blend window (the first `blend_s`, plus one sample):
/// (joint velocity / limit, joint acceleration / limit, TCP speed / ceiling), ≤ 1 each within
/// them.
pub fn blend_excess(
    spliced: Motion<'_>,
    dt_s: f64,
    blend_s: f64,
    arm: &UrArm,
    limits: &BlendLimits,
) -> [f64; 3] {
    let n = window_samples(blend_s, dt_s, spliced.len());
    excess_of(spliced.q, spliced.qd, spliced.qdd, n, dt_s, arm, limits)
}

/// [`splice`] with the shortest blend from `blend_s` up to `max_blend_s` (and no longer than
/// `new` lasts) whose window keeps `limits` (see the module doc; `new` itself must already
/// keep them). At most 16 tries.
#[allow(clippy::too_many_arguments)]
pub fn splice_within_limits(
    old: Motion<'_>,
    new: Motion<'_>,
    target: Option<Motion<'_>>,
    dt_s: f64,
    blend_s: f64,
    max_blend_s: f64,
    arm: &UrArm,
    limits: &BlendLimits,
) -> Result<SpliceOutcome> {
    check_target(&new, target, &old)?;
    for (name, value) in [("dt_s", dt_s), ("blend_s", blend_s)] {
        if !(value.is_finite() && value > 0.0) {
            return Err(Error::InvalidParameter {
                name,
                value,
                reason: "must be a positive number of seconds",
            });
        }
    }
    let m = new.len();
    let left_s = (m - 1) as f64 * dt_s;
    let max_blend_s = max_blend_s.min(left_s);
    if blend_s > max_blend_s || max_blend_s.is_nan() {
        return Ok(SpliceOutcome::NoRoom { left_s });
    }
    let mut t_s = blend_s;
    let mut worst = [f64::INFINITY; 3];
    let longest = window_samples(max_blend_s, dt_s, m);
    let (mut q, mut qd, mut qdd) = (
        vec![0.0; 6 * longest],
        vec![0.0; 6 * longest],
        vec![0.0; 6 * longest],
    );
    for _ in 0..16 {
        let nb = blend_samples(t_s, dt_s, m);
        let n = window_samples(t_s, dt_s, m).max(1).min(longest.max(1));
        write_spliced(&old, &new, target, nb, dt_s, n, &mut q, &mut qd, &mut qdd);
        worst = excess_of(&q, &qd, &qdd, n, dt_s, arm, limits);
        if worst.iter().all(|&e| e <= 1.0) {
            return Ok(SpliceOutcome::Spliced(splice(old, new, target, dt_s, t_s)?));
        }
        if t_s >= max_blend_s {
            break;
        }
        let [v, a, tcp] = worst;
        let grow = 1.1_f64.max(1.02 * a.sqrt()).max(1.02 * v).max(1.02 * tcp);
        t_s = max_blend_s.min(t_s * grow);
    }
    Ok(SpliceOutcome::OverLimits {
        max_blend_s,
        excess: worst,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ramp(m: usize, slope: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let q = (0..6 * m).map(|i| slope * (i / 6) as f64 * 0.002).collect();
        (q, vec![slope; 6 * m], vec![0.0; 6 * m])
    }

    #[test]
    fn blend_is_continuous_and_reaches_new() {
        let (oq, oqd, oqdd) = ramp(100, 0.1);
        let (mut nq, nqd, nqdd) = ramp(100, 0.1);
        nq.iter_mut().for_each(|v| *v += 0.001);
        let old = Motion::new("old", &oq, &oqd, &oqdd).unwrap();
        let new = Motion::new("new", &nq, &nqd, &nqdd).unwrap();
        let s = splice(old, new, None, 0.002, 0.06).unwrap();
        // at the splice: the old state; after the blend: the new one
        assert_eq!(&s.q_rad[..6], &oq[..6]);
        assert_eq!(&s.qd_rad_s[..6], &oqd[..6]);
        assert_eq!(&s.q_rad[6 * 40..], &nq[6 * 40..]);
        // superposed on a target equal to old: the same splice
        let t = splice(old, new, Some(old), 0.002, 0.06).unwrap();
        for (a, b) in t.q_rad.iter().zip(&s.q_rad) {
            assert!((a - b).abs() < 1e-15);
        }
    }

    #[test]
    fn mismatched_lengths_are_refused() {
        let (q, qd, qdd) = ramp(10, 0.1);
        assert!(Motion::new("q", &q[..7], &qd[..7], &qdd[..7]).is_err());
        let a = Motion::new("a", &q, &qd, &qdd).unwrap();
        let b = Motion::new("b", &q[..30], &qd[..30], &qdd[..30]).unwrap();
        assert!(splice(a, b, Some(a), 0.002, 0.06).is_err());
    }
}
