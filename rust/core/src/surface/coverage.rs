//! Whether a fit covers its path well enough to be followed: depth and inliers all along the
//! path (no gap longer than `max_gap_m`), neither end beyond the data (`max_extrapolation_m`),
//! and inliers at `edge_margin_m` or more to both sides of the path (not the body's edge). A
//! gap the self-filter's veto explains is named as the arm in the camera's view.

use std::ops::Range;

use crate::error::{Error, Result};

use super::curve::ImageCurve;
use super::SurfaceConfig;

/// The lattice's stations as the checks read them: `ni` stations (rows) of `nj = 2·half + 1`
/// samples across the path, sample `k = i·nj + jj`; the path itself (its margins excluded)
/// spans stations `i0..=i1`.
pub(super) struct Stations<'a> {
    pub ni: usize,
    pub nj: usize,
    pub half: i64,
    pub i0: usize,
    pub i1: usize,
    /// Distance between stations on the back (metres).
    pub m_per_station: f64,
    /// The lattice's image curve and its spacing along it (pixels).
    pub curve: &'a ImageCurve,
    pub stride_px: f64,
}

/// Refuses a fit that does not cover the path, with the reason; else the longest stretch of
/// the path without inliers near it (metres). `has_depth(k)`: lattice sample `k` holds depth
/// (of any region); `weight[k]`: its pixel's weight in the fit; `vetoed[k]`: the self-filter's
/// veto (empty without one); `total`: the lattice's samples (reported when none is an inlier).
pub(super) fn check(
    st: &Stations<'_>,
    has_depth: &dyn Fn(usize) -> bool,
    weight: &[f64],
    vetoed: &[bool],
    config: &SurfaceConfig,
    total: usize,
) -> Result<f64> {
    let (i0, i1, nj) = (st.i0, st.i1, st.nj);
    // Coverage along the path: stations with a sample `ok` in the inner half of the band.
    let near_cols: Vec<usize> = (0..nj).filter(|&jj| lattice_near(jj, st.half)).collect();
    let coverage = |ok: &dyn Fn(usize) -> bool| -> Vec<bool> {
        (0..st.ni)
            .map(|i| near_cols.iter().any(|&jj| ok(i * nj + jj)))
            .collect()
    };
    // The longest gap (metres) and the stations it spans (all of them when none is covered).
    let longest_gap = |covered: &[bool]| -> (f64, Range<usize>) {
        let inside = &covered[i0..=i1];
        let (Some(a), Some(b)) = (
            inside.iter().position(|&c| c),
            inside.iter().rposition(|&c| c),
        ) else {
            return (f64::INFINITY, i0..i1 + 1);
        };
        let (mut run, mut longest, mut end) = (0usize, 0usize, a);
        for (k, &c) in inside[a..=b].iter().enumerate() {
            run = if c { 0 } else { run + 1 };
            if run > longest {
                (longest, end) = (run, a + k + 1);
            }
        }
        (
            (longest + 1) as f64 * st.m_per_station,
            i0 + end - longest..i0 + end,
        )
    };
    // A gap the arm's own pixels make is the arm in the camera's view, not the back's.
    let arm_gap = |gap_m: f64, stations: Range<usize>| -> Error {
        let at_m = stations.start.saturating_sub(i0) as f64 * st.m_per_station;
        match arm_share(vetoed, weight, nj, stations, &|jj| {
            lattice_near(jj, st.half)
        }) {
            Some(share) => Error::ArmInView {
                at_m,
                length_m: gap_m,
                where_: "on the path".into(),
                share_pct: 100.0 * share,
            },
            None => Error::DataGap {
                gap_m,
                max_gap_m: config.max_gap_m,
            },
        }
    };
    // A stretch without any depth at all is a gap, whichever region the data belong to.
    let (seen, stations) = longest_gap(&coverage(has_depth));
    if seen > config.max_gap_m {
        return Err(arm_gap(seen, stations));
    }
    let covered = coverage(&|k| weight[k] > 0.0);
    let first = covered.iter().position(|&c| c);
    let last = covered.iter().rposition(|&c| c);
    let (Some(first), Some(last)) = (first, last) else {
        return Err(Error::TooFewPoints {
            valid: 0,
            total,
            required: config.min_points,
        });
    };
    for (which, beyond) in [
        ("start", first.saturating_sub(i0)),
        ("end", i1.saturating_sub(last)),
    ] {
        let beyond_m = beyond as f64 * st.m_per_station;
        if beyond_m > config.max_extrapolation_m {
            return Err(Error::Extrapolation {
                which,
                beyond_m,
                max_gap_m: config.max_extrapolation_m,
            });
        }
    }
    let (max_gap_m, stations) = longest_gap(&covered);
    if max_gap_m > config.max_gap_m {
        return Err(arm_gap(max_gap_m, stations));
    }
    match edge_check(st, weight, vetoed, config) {
        Some(e) => Err(e),
        None => Ok(max_gap_m),
    }
}

/// The longest stretch of stations `i0..=i1` lacking inliers (`weight > 0`) at `edge_margin_m`
/// or more across the path on one side, when longer than `max_gap_m`: [`Error::NearEdge`] (or
/// [`Error::ArmInView`] when the self-filter's veto explains it).
fn edge_check(
    st: &Stations<'_>,
    weight: &[f64],
    vetoed: &[bool],
    config: &SurfaceConfig,
) -> Option<Error> {
    let (nj, h) = (st.nj, st.half as usize);
    let reach = (config.edge_margin_m / st.m_per_station).ceil() as usize;
    if config.edge_margin_m <= 0.0 || reach > h {
        return None;
    }
    // Side 0: columns j < 0 of the lattice, side 1: j > 0; each beyond `reach` of the path.
    let side_cols = |side: usize| {
        if side == 0 {
            0..h - reach + 1
        } else {
            h + reach..nj
        }
    };
    let supported = |i: usize, side: usize| {
        weight[i * nj..(i + 1) * nj][side_cols(side)]
            .iter()
            .any(|&w| w > 0.0)
    };
    // (run length, first station, side) of the longest run.
    let mut worst = (0usize, 0usize, 0usize);
    for side in 0..2 {
        let mut run = 0usize;
        for i in st.i0..=st.i1 {
            run = if supported(i, side) { 0 } else { run + 1 };
            if run > worst.0 {
                worst = (run, i + 1 - run, side);
            }
        }
    }
    let (run, first, side) = worst;
    let length_m = run as f64 * st.m_per_station;
    if length_m <= config.max_gap_m {
        return None;
    }
    // The image direction of that side at the run's start: lattice offset j·(−t_v, t_u).
    let (_, t) = st.curve.at(first as f64 * st.stride_px);
    let sign = if side == 0 { -1.0 } else { 1.0 };
    let d = [-t[1] * sign, t[0] * sign];
    let towards = if d[0].abs() >= d[1].abs() {
        if d[0] > 0.0 {
            "right"
        } else {
            "left"
        }
    } else if d[1] > 0.0 {
        "bottom"
    } else {
        "top"
    };
    let at_m = first.saturating_sub(st.i0) as f64 * st.m_per_station;
    let far = side_cols(side);
    if let Some(share) = arm_share(vetoed, weight, nj, first..first + run, &|jj| {
        far.contains(&jj)
    }) {
        return Some(Error::ArmInView {
            at_m,
            length_m,
            where_: format!("on the image's {towards} side of it"),
            share_pct: 100.0 * share,
        });
    }
    Some(Error::NearEdge {
        at_m,
        length_m,
        edge_margin_m: config.edge_margin_m,
        towards,
    })
}

/// When the self-filter's veto (`vetoed`, per lattice sample; empty without a filter) is the
/// main reason samples of `stations` × the columns `cols` hold no inlier (at least half of
/// those without one are the arm's), that share; else None.
fn arm_share(
    vetoed: &[bool],
    weight: &[f64],
    nj: usize,
    stations: Range<usize>,
    cols: &dyn Fn(usize) -> bool,
) -> Option<f64> {
    if vetoed.is_empty() {
        return None;
    }
    let (mut unsupported, mut arm) = (0usize, 0usize);
    for i in stations {
        for jj in (0..nj).filter(|&jj| cols(jj)) {
            let k = i * nj + jj;
            if k < weight.len() && weight[k] <= 0.0 {
                unsupported += 1;
                arm += vetoed[k] as usize;
            }
        }
    }
    (unsupported > 0 && 2 * arm >= unsupported).then(|| arm as f64 / unsupported as f64)
}

/// Whether lattice column `jj` (of `2·half + 1`) lies in the inner half of the band.
#[inline]
pub(super) fn lattice_near(jj: usize, half: i64) -> bool {
    2 * (jj as i64 - half).abs() <= half
}
