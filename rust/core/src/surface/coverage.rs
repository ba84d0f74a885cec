//! Whether a fit covers its path well enough to be followed: depth and inliers all along the
//! path (no gap longer than `max_gap_m`), neither end beyond the data (`max_extrapolation_m`),
//! inliers at `edge_margin_m` or more to both sides of the path and at `end_margin_m` beyond
//! both its ends (not the body's edge, nor a hole). A gap the self-filter's veto explains is
//! named as the arm in the camera's view.

use std::ops::Range;

use crate::error::{Error, Result, END_AT_BACKS_EDGE, END_AT_HOLE, END_AT_IMAGE_BORDER};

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
/// (of any region), `outside(k)`: it lies outside the image; `weight[k]`: its pixel's weight
/// in the fit; `vetoed[k]`: the self-filter's veto (empty without one); `total`: the
/// lattice's samples (reported when none is an inlier).
#[allow(clippy::too_many_arguments)]
pub(super) fn check(
    st: &Stations<'_>,
    has_depth: &dyn Fn(usize) -> bool,
    outside: &dyn Fn(usize) -> bool,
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
    match end_check(st, &covered, weight, vetoed, has_depth, outside, config)
        .or_else(|| edge_check(st, weight, vetoed, config))
    {
        Some(e) => Err(e),
        None => Ok(max_gap_m),
    }
}

/// [`SurfaceConfig::end_margin_m`]'s default: how far the back must go on beyond each end of
/// the path (metres; with the side check, on when `edge_margin_m > 0`): the default pad
/// radius, over which the tool's normal at the end is averaged. At an end on the body's
/// silhouette that disc reaches past the data onto the extrapolated surface, where the back
/// is seen at a grazing angle: 30 cm strokes across narrow upper backs, whose ends lay 2–5 mm
/// inside the silhouette, ended 0.9–1.1° off the mesh's normal on exact depth and 1.9–2.4° on
/// 8 frames (README, "An end on the body's edge").
pub const END_MARGIN_M: f64 = 0.005;

/// Beyond each end of the path the back must go on for `end_margin_m`: the stations
/// `covered` (an inlier in the inner half of the band) must run on unbroken that far past the
/// end, as far as the lattice's margin reaches (a margin set shorter is judged over its
/// length; `margin_m = 0` or `end_margin_m = 0` leaves nothing to judge). An end within a hole
/// in the path whose far side, the end's, is covered for the margin passes (the fit spans the
/// hole, as [`Error::Extrapolation`]'s check allows); an end past the data, within
/// `max_extrapolation_m`, does not. Else [`Error::EndAtEdge`] naming what ends the data: the
/// image's border when the stations missing lie mostly outside the image (`outside(k)` for
/// lattice sample `k`); a hole when they mostly hold no depth at all (`has_depth(k)`) and the
/// back is seen again within twice the margin; else the back's edge. Or [`Error::ArmInView`]
/// when the self-filter's veto explains them. Off with the side check (`edge_margin_m = 0`).
fn end_check(
    st: &Stations<'_>,
    covered: &[bool],
    weight: &[f64],
    vetoed: &[bool],
    has_depth: &dyn Fn(usize) -> bool,
    outside: &dyn Fn(usize) -> bool,
    config: &SurfaceConfig,
) -> Option<Error> {
    if config.edge_margin_m <= 0.0 {
        return None;
    }
    let (i0, i1) = (st.i0, st.i1);
    // Judged as far as the lattice's margin reaches, and said so.
    let end_margin_m = config.end_margin_m.min(config.margin_m);
    let reach = (end_margin_m / st.m_per_station).ceil() as usize;
    let path_m = (i1 - i0) as f64 * st.m_per_station;
    // Per end: the path's stations from the end inwards, and the stations past it outwards
    // (nearest first), as far as the lattice reaches; the margin is the first `reach` of them.
    let ends: [(&'static str, f64, Vec<usize>, Vec<usize>); 2] = [
        ("start", 0.0, (i0..=i1).collect(), (0..i0).rev().collect()),
        (
            "end",
            path_m,
            (i0..=i1).rev().collect(),
            (i1 + 1..st.ni).collect(),
        ),
    ];
    let near = |jj: usize| lattice_near(jj, st.half);
    for (which, at_m, inward, beyond) in ends {
        let outward = &beyond[..reach.min(beyond.len())];
        let run = outward.iter().take_while(|&&i| covered[i]).count();
        if run == outward.len() {
            continue;
        }
        // An end past the data: the stations from it inwards to the first covered one.
        let short = inward.iter().take_while(|&&i| !covered[i]).count();
        let past_data = run == 0 && short > 0;
        let beyond_m = if past_data {
            -(short as f64) * st.m_per_station
        } else {
            run as f64 * st.m_per_station
        };
        // The stations missing: past the end, and for an end past the data, up to it.
        let missing = || {
            outward[run..]
                .iter()
                .chain(&inward[..if past_data { short } else { 0 }])
                .copied()
        };
        let stations = missing().min()?..missing().max()? + 1;
        if let Some(share) = arm_share(vetoed, weight, st.nj, stations.clone(), &near) {
            return Some(Error::ArmInView {
                at_m,
                length_m: end_margin_m - beyond_m,
                where_: format!("beyond the path's {which}"),
                share_pct: 100.0 * share,
            });
        }
        let (mut n, mut out, mut empty) = (0usize, 0usize, 0usize);
        for k in samples(st.nj, stations, &near) {
            n += 1;
            out += outside(k) as usize;
            empty += !has_depth(k) as usize;
        }
        // No depth at all there (not the wall, not something in front), and the back seen
        // again close past it: a hole.
        let again = &beyond[run..(run + 2 * reach).min(beyond.len())];
        let hole = 2 * empty > n && again.iter().any(|&i| covered[i]);
        return Some(Error::EndAtEdge {
            which,
            beyond_m,
            end_margin_m,
            edge: if 2 * out > n {
                END_AT_IMAGE_BORDER
            } else if hole {
                END_AT_HOLE
            } else {
                END_AT_BACKS_EDGE
            },
        });
    }
    None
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
    for k in samples(nj, stations, cols) {
        if k < weight.len() && weight[k] <= 0.0 {
            unsupported += 1;
            arm += vetoed[k] as usize;
        }
    }
    (unsupported > 0 && 2 * arm >= unsupported).then(|| arm as f64 / unsupported as f64)
}

/// The lattice samples `k = i·nj + jj` of `stations` × the columns `jj` that `cols` picks.
fn samples<'a>(
    nj: usize,
    stations: Range<usize>,
    cols: &'a dyn Fn(usize) -> bool,
) -> impl Iterator<Item = usize> + 'a {
    stations.flat_map(move |i| (0..nj).filter(|&jj| cols(jj)).map(move |jj| i * nj + jj))
}

/// Whether lattice column `jj` (of `2·half + 1`) lies in the inner half of the band.
#[inline]
pub(super) fn lattice_near(jj: usize, half: i64) -> bool {
    2 * (jj as i64 - half).abs() <= half
}

#[cfg(test)]
mod tests {
    use ndarray::Array2;

    use super::*;
    use crate::camera::{DepthView, Intrinsics};
    use crate::surface_stroke::{plan_surface_stroke, SurfacePlanConfig};

    /// A flat back at 0.6 m above image row `edge`, the wall 1 m behind it below; a vertical
    /// path down column 212 from row 30 to `mm` millimetres (on the back) above the edge
    /// (below it when negative).
    fn back_above(edge: usize, mm: f64) -> (Intrinsics, Array2<f32>, [[f64; 2]; 2]) {
        let k = Intrinsics::new(424, 240, 213.0, 213.0, 211.5, 119.5).unwrap();
        let d = Array2::from_shape_fn(
            (k.height, k.width),
            |(v, _)| {
                if v < edge {
                    0.6
                } else {
                    1.6
                }
            },
        );
        let px_per_mm = k.fy / 0.6 / 1000.0;
        let end_v = edge as f64 - 0.5 - mm * px_per_mm;
        (k, d, [[212.0, 30.0], [212.0, end_v]])
    }

    #[test]
    fn an_end_on_the_backs_edge_is_refused_and_one_the_pad_rests_inside_planned() {
        let cfg = SurfacePlanConfig::default();
        for (mm, refused) in [
            (0.0, true),
            (2.0, true),
            (3.5, true),
            (7.0, false),
            (12.0, false),
        ] {
            let (k, d, path) = back_above(200, mm);
            let view = DepthView::Metres(d.view());
            let got = plan_surface_stroke(&view, &k, &path, &cfg, None);
            assert_eq!(got.is_err(), refused, "{mm} mm inside: {:?}", got.err());
            if let Err(err) = got {
                match err {
                    Error::EndAtEdge {
                        which, beyond_m, ..
                    } => {
                        assert_eq!(which, "end");
                        assert!((beyond_m - mm / 1000.0).abs() < 0.002, "{mm} mm: {err}");
                    }
                    _ => panic!("{mm} mm inside: {err}"),
                }
                assert_eq!(err.kind(), crate::error::ErrorKind::Fit);
                // Walked the other way, it is the start; with the edge checks off it plans.
                let back = [path[1], path[0]];
                let err = plan_surface_stroke(&view, &k, &back, &cfg, None).unwrap_err();
                assert!(
                    matches!(err, Error::EndAtEdge { which: "start", .. }),
                    "{err}"
                );
                assert!(err.to_string().contains("move the start pixel"), "{err}");
                let mut off = cfg;
                off.surface.edge_margin_m = 0.0;
                plan_surface_stroke(&view, &k, &path, &off, None).unwrap();
            }
        }
    }

    #[test]
    fn an_end_past_the_back_or_at_the_images_border_is_named_so() {
        let cfg = SurfacePlanConfig::default();
        // 6 mm past the back's edge: within `max_extrapolation_m`, but no back beyond it.
        let (k, d, path) = back_above(200, -6.0);
        let view = DepthView::Metres(d.view());
        let err = plan_surface_stroke(&view, &k, &path, &cfg, None).unwrap_err();
        match err {
            Error::EndAtEdge {
                which: "end",
                beyond_m,
                edge: "the back's edge",
                ..
            } => assert!((beyond_m + 0.006).abs() < 0.002, "{err}"),
            _ => panic!("{err}"),
        }
        assert!(err.to_string().contains("m past the back's edge"), "{err}");
        // The back filling the view, the path ending on the image's bottom row.
        let d = Array2::from_elem((k.height, k.width), 0.6f32);
        let view = DepthView::Metres(d.view());
        let path = [[212.0, 30.0], [212.0, k.height as f64 - 1.0]];
        let err = plan_surface_stroke(&view, &k, &path, &cfg, None).unwrap_err();
        assert!(
            matches!(
                err,
                Error::EndAtEdge {
                    which: "end",
                    edge: "the image's border",
                    ..
                }
            ),
            "{err}"
        );
        assert!(err.to_string().contains("on the image's border"), "{err}");
    }

    #[test]
    fn a_wider_pad_asks_for_as_much_back_past_each_end() {
        // 7 mm inside the edge: enough for the default 5 mm pad, not for a 12 mm one.
        let (k, d, path) = back_above(200, 7.0);
        let view = DepthView::Metres(d.view());
        plan_surface_stroke(&view, &k, &path, &SurfacePlanConfig::default(), None).unwrap();
        let wide = SurfacePlanConfig {
            pad_radius_m: 0.012,
            ..SurfacePlanConfig::default()
        };
        let err = plan_surface_stroke(&view, &k, &path, &wide, None).unwrap_err();
        match err {
            Error::EndAtEdge {
                which: "end",
                end_margin_m,
                beyond_m,
                ..
            } => {
                assert_eq!(end_margin_m, 0.012, "{err}");
                assert!((beyond_m - 0.007).abs() < 0.002, "{err}");
            }
            _ => panic!("{err}"),
        }
        assert!(err.to_string().contains("0.012 m past each end"), "{err}");
        // A pad wider than the lattice's margin is refused as a setting; an end margin set
        // wider is judged (and named) over the margin's length.
        let mut short = wide;
        short.surface.margin_m = 0.01;
        let err = plan_surface_stroke(&view, &k, &path, &short, None).unwrap_err();
        assert!(
            matches!(
                err,
                Error::InvalidParameter {
                    name: "pad_radius_m",
                    ..
                }
            ),
            "{err}"
        );
        short.pad_radius_m = 0.005;
        short.surface.end_margin_m = 0.012;
        match plan_surface_stroke(&view, &k, &path, &short, None).unwrap_err() {
            Error::EndAtEdge { end_margin_m, .. } => assert_eq!(end_margin_m, 0.01),
            err => panic!("{err}"),
        }
        // 15 mm inside, the wide pad rests on the back.
        let (k, d, path) = back_above(200, 15.0);
        let view = DepthView::Metres(d.view());
        plan_surface_stroke(&view, &k, &path, &wide, None).unwrap();
        plan_surface_stroke(&view, &k, &path, &short, None).unwrap();
    }

    #[test]
    fn a_hole_at_an_end_is_named_a_hole_not_the_backs_edge() {
        // The back fills the view; a strip across the image from `from_mm` to `to_mm` past
        // the path's end (negative: before it) reads `depth_m` (0: no depth), the back beyond.
        let strip = |from_mm: f64, to_mm: f64, depth_m: f32| {
            let (k, _, path) = back_above(200, 20.0);
            let px_per_mm = k.fy / 0.6 / 1000.0;
            let end_v = path[1][1];
            let d = Array2::from_shape_fn((k.height, k.width), |(v, _)| {
                let past_mm = (v as f64 - end_v) / px_per_mm;
                if past_mm >= from_mm && past_mm <= to_mm {
                    depth_m
                } else {
                    0.6
                }
            });
            let view = DepthView::Metres(d.view());
            plan_surface_stroke(&view, &k, &path, &SurfacePlanConfig::default(), None)
        };
        let hole = |from_mm: f64, to_mm: f64| strip(from_mm, to_mm, 0.0);
        let err = hole(-3.0, 6.0).unwrap_err();
        match err {
            Error::EndAtEdge {
                which: "end",
                edge: crate::error::END_AT_HOLE,
                beyond_m,
                ..
            } => assert!(beyond_m <= 0.0, "{err}"),
            _ => panic!("{err}"),
        }
        assert!(
            err.to_string().contains("lies in a hole in the depth"),
            "{err}"
        );
        // The back 2 mm on past the end, then a 6 mm hole.
        let err = hole(2.0, 8.0).unwrap_err();
        assert!(
            matches!(err, Error::EndAtEdge { edge: crate::error::END_AT_HOLE, beyond_m, .. } if beyond_m > 0.0),
            "{err}"
        );
        assert!(
            err.to_string().contains("m before a hole in the depth"),
            "{err}"
        );
        // Right at the hole's edge.
        let err = hole(0.5, 6.0).unwrap_err();
        assert!(
            err.to_string()
                .contains("lies at the edge of a hole in the depth"),
            "{err}"
        );
        // Something 4 cm in front of the back there is not a hole, nor is the wall with the
        // back seen again beyond it, nor a hole wider than twice the margin: the back's edge.
        for err in [
            strip(2.0, 8.0, 0.56).unwrap_err(),
            strip(2.0, 8.0, 1.6).unwrap_err(),
            hole(2.0, 25.0).unwrap_err(),
        ] {
            assert!(
                matches!(
                    err,
                    Error::EndAtEdge {
                        edge: END_AT_BACKS_EDGE,
                        ..
                    }
                ),
                "{err}"
            );
        }
        // A hole farther out than the pad's radius is not the end's concern.
        hole(8.0, 10.0).unwrap();
    }

    #[test]
    fn the_arm_beyond_an_end_is_named_not_taken_for_the_backs_edge() {
        // The back fills the view; the self-filter vetoes everything 2 mm beyond the end.
        let (k, _, path) = back_above(200, 2.0);
        let d = Array2::from_elem((k.height, k.width), 0.6f32);
        let view = DepthView::Metres(d.view());
        let y_end = (path[1][1] - k.ppy) / k.fy * 0.6;
        let keep = |p: &[f64; 3]| p[1] < y_end + 0.002;
        let err = plan_surface_stroke(&view, &k, &path, &SurfacePlanConfig::default(), Some(&keep))
            .unwrap_err();
        match &err {
            Error::ArmInView {
                where_, share_pct, ..
            } => {
                assert_eq!(where_, "beyond the path's end", "{err}");
                assert!(*share_pct > 99.0, "{err}");
            }
            _ => panic!("{err}"),
        }
        // Without the arm the same path plans.
        plan_surface_stroke(&view, &k, &path, &SurfacePlanConfig::default(), None).unwrap();
    }
}
