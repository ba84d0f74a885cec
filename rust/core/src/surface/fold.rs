//! Folds: a bend of the back tighter than the pad can follow. Two views of the same limit
//! (`min_bend_radius_m`, [`crate::surface_stroke::SurfacePlanConfig`]), and a third of the
//! skin beside the path:
//!
//! - [`check_bend`] on the plan's own normals, the fitted surface at the pad's scale;
//! - [`check_pixel_bend`] on the depth pixels themselves: at stations every
//!   [`PIXEL_STATION_M`] along the path, the normal of the plane through the pixels within
//!   [`PIXEL_RADIUS_M`] of the waypoint (principal components, no fit, no penalty). A noisy
//!   frame's fit is stiff (its penalty grows with the noise) and smooths a skin fold under the
//!   limit: on one D435 frame an extreme heavy phenotype's fold, refused on 8 averaged frames
//!   and on exact depth, was planned with the tool 8–14° off the skin. The pixels' plane keeps
//!   the fold's turn whatever the noise, and its own noise (about a degree per normal on one
//!   frame) is far below the limit's 19° per centimetre;
//! - and, in [`check_pixel_bend`] too, the skin beside the path: every [`REST_STATION_M`] the
//!   mean of the pixels' planes [`REST_OFFSET_M`] to either side must lie within
//!   [`MAX_REST_TILT_RAD`] of the plan's normal wherever the skin also folds across the path
//!   ([`crease_beside`]). A fold parallel to the path (beside it, not under its centre) turns
//!   neither normal along the path, yet the pad would rest across it: on a slouched heavy
//!   phenotype's upper back the plan was 11° off the skin there.

use nalgebra::{Matrix3, SymmetricEigen, Vector3};

use crate::camera::{DepthRange, DepthView, Intrinsics};
use crate::error::{Error, Result};
use crate::profile::PointFilter;

/// The length of path over which a normal's turn is measured (metres).
pub const BEND_WINDOW_M: f64 = 0.01;
/// Radius of the sphere around a station whose pixels give its normal (metres): smaller than
/// the 3 cm bend the pad follows, large enough to hold some 200 pixels at 0.55 m.
pub const PIXEL_RADIUS_M: f64 = 0.01;
/// Spacing of the stations along the path (metres of arc length).
pub const PIXEL_STATION_M: f64 = 0.005;
/// Fewest pixels that give a station its normal (fewer: a hole, the station is skipped).
pub const MIN_PIXELS: usize = 24;

/// Refuses a path whose unit `normals` (at arc lengths `arc_m`) turn faster than a bend of
/// radius `min_radius_m` (0: never): the largest angle between the normals at the ends of
/// any stretch of at least [`BEND_WINDOW_M`] (the shortest such stretch from each waypoint),
/// per metre of that stretch.
pub fn check_bend(arc_m: &[f64], normals: &[Vector3<f64>], min_radius_m: f64) -> Result<()> {
    if min_radius_m <= 0.0 {
        return Ok(());
    }
    let worst = worst_stretch(arc_m, |i, j, window| normals[i].angle(&normals[j]) / window);
    match worst {
        Some((rate, i, _, window)) if rate * min_radius_m > 1.0 => Err(Error::TightBend {
            arc_m: arc_m[i],
            turn_deg: (rate * window).to_degrees(),
            window_mm: window * 1000.0,
            radius_cm: 100.0 / rate,
            min_radius_cm: min_radius_m * 100.0,
        }),
        _ => Ok(()),
    }
}

/// The stretch of stations (at arc lengths `arc_m`) with the highest `score(i, j, window_m)`
/// among each station's shortest stretch of at least [`BEND_WINDOW_M`]: `(score, i, j,
/// window_m)`, the first of equal scores; `None` when no stretch is that long.
fn worst_stretch(
    arc_m: &[f64],
    mut score: impl FnMut(usize, usize, f64) -> f64,
) -> Option<(f64, usize, usize, f64)> {
    let mut worst: Option<(f64, usize, usize, f64)> = None;
    let mut j = 0;
    for i in 0..arc_m.len() {
        j = j.max(i + 1);
        while j < arc_m.len() && arc_m[j] - arc_m[i] < BEND_WINDOW_M - 1e-12 {
            j += 1;
        }
        if j >= arc_m.len() {
            break;
        }
        let window = arc_m[j] - arc_m[i];
        let value = score(i, j, window);
        if worst.is_none_or(|(w, ..)| value > w) {
            worst = Some((value, i, j, window));
        }
    }
    worst
}

/// The outward unit normal (towards the camera) of the plane through the valid pixels of
/// `depth` within [`PIXEL_RADIUS_M`] of `centre` (camera frame) that `keep` accepts, and its
/// standard error (radians: `√(λ₀ / (n·λ₁))`, the spread off the plane over the pixels'
/// count times the narrower spread in it); `None` with fewer than [`MIN_PIXELS`] of them.
pub fn pixel_normal(
    depth: &DepthView<'_>,
    intrinsics: &Intrinsics,
    range: &DepthRange,
    keep: Option<PointFilter<'_>>,
    centre: &Vector3<f64>,
) -> Option<(Vector3<f64>, f64)> {
    if centre.z.is_nan() || centre.z <= 0.0 {
        return None;
    }
    let r2 = PIXEL_RADIUS_M * PIXEL_RADIUS_M;
    let [u, v] = intrinsics.project([centre.x, centre.y, centre.z]);
    // The sphere's pixels lie within r·f/(z − r) of its centre's.
    let near_z = (centre.z - PIXEL_RADIUS_M).max(0.5 * centre.z);
    let (hu, hv) = (
        PIXEL_RADIUS_M * intrinsics.fx / near_z,
        PIXEL_RADIUS_M * intrinsics.fy / near_z,
    );
    // A window wholly outside the image (or a NaN projection) has no pixels.
    if !(u + hu >= 0.0
        && v + hv >= 0.0
        && u - hu < intrinsics.width as f64
        && v - hv < intrinsics.height as f64)
    {
        return None;
    }
    let clamp = |x: f64, n: usize| x.clamp(0.0, n as f64 - 1.0) as usize;
    let (c0, c1) = (
        clamp((u - hu).floor(), intrinsics.width),
        clamp((u + hu).ceil(), intrinsics.width),
    );
    let (r0, r1) = (
        clamp((v - hv).floor(), intrinsics.height),
        clamp((v + hv).ceil(), intrinsics.height),
    );
    // Sums of the offsets from the centre and of their products (x, y, z, xx, yy, zz, xy,
    // xz, yz): scalars, one pass.
    let mut count = 0usize;
    let mut s = [0.0f64; 9];
    for row in r0..=r1 {
        let yn = (row as f64 - intrinsics.ppy) / intrinsics.fy;
        for col in c0..=c1 {
            let Some(z) = depth.depth_m(row, col, range) else {
                continue;
            };
            let xn = (col as f64 - intrinsics.ppx) / intrinsics.fx;
            let q = [xn * z, yn * z, z];
            let (dx, dy, dz) = (q[0] - centre.x, q[1] - centre.y, q[2] - centre.z);
            if dx * dx + dy * dy + dz * dz > r2 || keep.is_some_and(|k| !k(&q)) {
                continue;
            }
            count += 1;
            s[0] += dx;
            s[1] += dy;
            s[2] += dz;
            s[3] += dx * dx;
            s[4] += dy * dy;
            s[5] += dz * dz;
            s[6] += dx * dy;
            s[7] += dx * dz;
            s[8] += dy * dz;
        }
    }
    if count < MIN_PIXELS {
        return None;
    }
    let w = 1.0 / count as f64;
    let m = [s[0] * w, s[1] * w, s[2] * w];
    let cov = Matrix3::new(
        s[3] * w - m[0] * m[0],
        s[6] * w - m[0] * m[1],
        s[7] * w - m[0] * m[2],
        s[6] * w - m[0] * m[1],
        s[4] * w - m[1] * m[1],
        s[8] * w - m[1] * m[2],
        s[7] * w - m[0] * m[2],
        s[8] * w - m[1] * m[2],
        s[5] * w - m[2] * m[2],
    );
    let eig = SymmetricEigen::new(cov);
    let k = eig.eigenvalues.imin();
    let n: Vector3<f64> = eig.eigenvectors.column(k).into_owned();
    let mut spreads = eig.eigenvalues;
    spreads.as_mut_slice().sort_by(f64::total_cmp);
    let sigma = (spreads[0].max(0.0) / (count as f64 * spreads[1])).sqrt();
    // Outward: towards the camera, which looks along +z from the origin.
    Some((if n.dot(centre) > 0.0 { -n } else { n }, sigma))
}

/// How many standard errors of the two normals a turn must exceed the limit by before it is
/// a fold.
pub const FOLD_SIGMAS: f64 = 1.0;
/// A station whose normal's standard error exceeds this (radians: 2°) is not judged: its
/// pixels' spread off the plane is too near their spread in it to tell the plane (a frame
/// four times as noisy as a D435's, whose noise fills the 1 cm sphere); the fit's own check
/// stands there. One D435 frame at 0.55 m: about 0.8°.
pub const MAX_NORMAL_ERROR_RAD: f64 = 0.035;

/// How far to either side of the path the skin's planes are taken for the pad's rest
/// (metres: half the pad's 2 cm radius).
pub const REST_OFFSET_M: f64 = 0.01;
/// Spacing of the stations where the skin beside the path is judged (metres of arc length).
pub const REST_STATION_M: f64 = 0.01;
/// Largest angle (radians: 6°, about the paper's mean θ_error) between the plan's normal and
/// the mean of the skin's planes [`REST_OFFSET_M`] to either side of the path, beyond that
/// mean's standard error, where the skin also folds across the path ([`crease_beside`]). On
/// the 2,532 plans measured (bodies at 0.50–0.70 m, one frame, 8 frames and exact depth) it
/// read at most 3.6° there; beside the slouched heavy phenotype's skin fold 7.0–15.0° on 8
/// frames and exact depth (README, "A fold beside the path").
pub const MAX_REST_TILT_RAD: f64 = 6.0 * std::f64::consts::PI / 180.0;

/// [`check_bend`]'s rule on the pixels' own normals ([`pixel_normal`]) at stations every
/// [`PIXEL_STATION_M`] of the waypoints `points` (camera frame, at arc lengths `arc_m`), the
/// last waypoint included (stations without enough pixels, or whose normal's standard error
/// exceeds [`MAX_NORMAL_ERROR_RAD`], are skipped): a stretch's turn,
/// less [`FOLD_SIGMAS`] times its two normals' combined standard error, must not exceed the
/// limit ([`Error::TightBend`]). And every [`REST_STATION_M`], no fold beside the path
/// ([`crease_beside`], against the plan's normals `plan_normals`, one per waypoint;
/// [`Error::CreaseBeside`]): a fold parallel to the path, which neither bend along the path
/// shows.
#[allow(clippy::too_many_arguments)]
pub fn check_pixel_bend(
    depth: &DepthView<'_>,
    intrinsics: &Intrinsics,
    range: &DepthRange,
    keep: Option<PointFilter<'_>>,
    arc_m: &[f64],
    points: &[Vector3<f64>],
    plan_normals: &[Vector3<f64>],
    min_radius_m: f64,
) -> Result<()> {
    if min_radius_m <= 0.0 || points.is_empty() {
        return Ok(());
    }
    let judged = |c: &Vector3<f64>| {
        pixel_normal(depth, intrinsics, range, keep, c)
            .filter(|&(_, sigma)| sigma <= MAX_NORMAL_ERROR_RAD)
    };
    // Each judged station's arc length, normal and the normal's standard error; and, every
    // `REST_STATION_M`, the worst fold beside the path.
    let (mut arcs, mut normals) = (Vec::new(), Vec::new());
    // The worst fold beside the path: (tilt beyond its noise, arc, tilt, turn), radians.
    let mut rest: Option<(f64, f64, f64, f64)> = None;
    let (mut next, mut next_rest) = (0.0, 0.0);
    for (i, (&s, p)) in arc_m.iter().zip(points).enumerate() {
        if s + 1e-9 < next && i + 1 < points.len() {
            continue;
        }
        next = s + PIXEL_STATION_M;
        if let Some(n) = judged(p) {
            arcs.push(s);
            normals.push(n);
        }
        if s + 1e-9 < next_rest {
            continue;
        }
        next_rest = s + REST_STATION_M;
        if let Some((excess, tilt, turn)) =
            crease_beside(&judged, points, plan_normals, i, min_radius_m)
        {
            if rest.is_none_or(|(w, ..)| excess > w) {
                rest = Some((excess, s, tilt, turn));
            }
        }
    }
    let turn = |i: usize, j: usize| normals[i].0.angle(&normals[j].0);
    // The turn beyond its noise, per metre.
    let worst = worst_stretch(&arcs, |i, j, window| {
        let (si, sj) = (normals[i].1, normals[j].1);
        (turn(i, j) - FOLD_SIGMAS * combined(si, sj)) / window
    });
    match worst {
        Some((excess, i, j, window)) if excess * min_radius_m > 1.0 => Err(Error::TightBend {
            arc_m: arcs[i],
            turn_deg: turn(i, j).to_degrees(),
            window_mm: window * 1000.0,
            radius_cm: 100.0 * window / turn(i, j),
            min_radius_cm: min_radius_m * 100.0,
        }),
        _ => match rest {
            Some((_, arc_m, tilt, turn)) => Err(Error::CreaseBeside {
                arc_m,
                turn_deg: turn.to_degrees(),
                window_mm: BEND_WINDOW_M * 1000.0,
                tilt_deg: tilt.to_degrees(),
                offset_mm: REST_OFFSET_M * 1000.0,
                max_tilt_deg: MAX_REST_TILT_RAD.to_degrees(),
            }),
            None => Ok(()),
        },
    }
}

/// A fold beside the path at waypoint `i` of `points` (`plan_normals[i]` the plan's normal
/// there): `(tilt beyond its noise, tilt, turn)` (radians) where both of these hold, else
/// `None` (and for an `i` past either slice).
///
/// - The skin's mean plane beside the path lies more than [`MAX_REST_TILT_RAD`] off the plan's
///   normal, beyond that mean's standard error: the angle between the plan's outward normal
///   and the mean of the pixels' plane normals ([`pixel_normal`], each within
///   [`MAX_NORMAL_ERROR_RAD`]) [`REST_OFFSET_M`] to either side of the path in its tangent
///   plane — the pad would rest on that skin at another angle than it is held;
/// - and the skin bends there, across the path, more tightly than a radius of `min_radius_m`:
///   the planes half a [`BEND_WINDOW_M`] to either side turn by more than the bend limit
///   beyond their standard error — a fold, not the gentle flank of the spine's groove, whose
///   shoulders a centimetre away also lie off its normal.
pub fn crease_beside(
    judged: &impl Fn(&Vector3<f64>) -> Option<(Vector3<f64>, f64)>,
    points: &[Vector3<f64>],
    plan_normals: &[Vector3<f64>],
    i: usize,
    min_radius_m: f64,
) -> Option<(f64, f64, f64)> {
    let (p, n) = (points.get(i)?, *plan_normals.get(i)?);
    let (a, b) = (
        points[i.saturating_sub(1)],
        points[(i + 1).min(points.len() - 1)],
    );
    let side = (b - a).cross(&n).try_normalize(1e-12)?;
    let beside = |offset_m: f64| {
        Some((
            judged(&(p - offset_m * side))?,
            judged(&(p + offset_m * side))?,
        ))
    };
    let (l, r) = beside(REST_OFFSET_M)?;
    let outward = if n.dot(p) < 0.0 { n } else { -n };
    let tilt = outward.angle(&(l.0 + r.0));
    let excess = tilt - FOLD_SIGMAS * 0.5 * combined(l.1, r.1);
    if excess <= MAX_REST_TILT_RAD {
        return None;
    }
    let (l, r) = beside(0.5 * BEND_WINDOW_M)?;
    let turn = l.0.angle(&r.0);
    let bend = (turn - FOLD_SIGMAS * combined(l.1, r.1)) / BEND_WINDOW_M;
    (bend * min_radius_m > 1.0).then_some((excess, tilt, turn))
}

/// The standard error of the difference (or, halved, of the mean) of two normals whose own
/// standard errors are `a` and `b` (radians): `√(a² + b²)`.
#[inline]
fn combined(a: f64, b: f64) -> f64 {
    (a * a + b * b).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::surface::test_backs::{camera, path_pixels, render, smooth, SIGMA_1, SIGMA_8};
    use crate::surface::Surface;
    use crate::surface_stroke::{plan_on_surface, plan_surface_stroke, SurfacePlanConfig};

    /// The curved back with a ridge of skin across the path 3 cm from its middle: each side
    /// slopes `slope_deg`, rounded over ±2 mm (the normal turns twice the slope within some
    /// 5 mm).
    fn folded(slope_deg: f64) -> impl Fn(f64, f64) -> f64 {
        move |x, y| {
            let t = slope_deg.to_radians().tan();
            smooth(x, y) - t * (((y - 0.03).powi(2) + 0.002f64.powi(2)).sqrt() - 0.002)
        }
    }

    #[test]
    fn a_fold_one_frames_stiff_fit_smooths_is_refused_from_its_pixels() {
        let k = camera();
        let cfg = SurfacePlanConfig::default();
        let (mut smoothed, mut refused) = (0, 0);
        for seed in 0..4 {
            let g = folded(20.0);
            let pixels = path_pixels(&k, &g, 0.006);
            let depth = render(&k, &g, SIGMA_1, seed);
            let view = DepthView::Metres(depth.view());
            // The fit's normals alone: one frame's stiff surface rounds the 40° fold off.
            let surface = Surface::fit(&view, &k, &pixels, &cfg.surface, None).unwrap();
            smoothed += plan_on_surface(surface, &k, &pixels, &cfg).is_ok() as usize;
            match plan_surface_stroke(&view, &k, &pixels, &cfg, None) {
                Err(Error::TightBend { arc_m, .. }) => {
                    assert!((0.12..0.17).contains(&arc_m), "seed {seed}: at {arc_m}");
                    refused += 1;
                }
                other => panic!("seed {seed}: {other:?}"),
            }
        }
        assert_eq!(refused, 4);
        assert_eq!(smoothed, 4, "the fit alone refused {} of 4", 4 - smoothed);
        // An ordinary back, and a gentle ridge (5° a side), on one frame and on 8: planned.
        for (g, sigma) in [
            (folded(0.0), SIGMA_1),
            (folded(5.0), SIGMA_1),
            (folded(5.0), SIGMA_8),
        ] {
            for seed in 0..3 {
                let pixels = path_pixels(&k, &g, 0.006);
                let depth = render(&k, &g, sigma, seed);
                let view = DepthView::Metres(depth.view());
                plan_surface_stroke(&view, &k, &pixels, &cfg, None).unwrap();
            }
        }
    }

    /// The curved back with a crease running down it at `x = 0`, each side sloping
    /// `slope_deg`, rounded over ±2 mm: a fold of skin parallel to a vertical path.
    fn creased(slope_deg: f64) -> impl Fn(f64, f64) -> f64 {
        move |x, y| {
            let t = slope_deg.to_radians().tan();
            smooth(x, y) - t * ((x * x + 0.002f64.powi(2)).sqrt() - 0.002)
        }
    }

    #[test]
    fn a_crease_beside_the_path_is_refused_where_the_pad_would_rest_across_it() {
        let k = camera();
        let cfg = SurfacePlanConfig::default();
        // A crease 4–6 mm beside the path, parallel to it: the normals along the path hardly
        // turn, but the skin folds across the path and lies 8–19° off the tool a centimetre
        // to either side. (slope a side, offset, noise, seed)
        let refused = [
            (20.0, 0.004, SIGMA_8, 0),
            (20.0, 0.004, 0.0, 0),
            (30.0, 0.004, SIGMA_1, 1),
            (30.0, 0.004, SIGMA_8, 2),
            (30.0, 0.006, SIGMA_1, 3),
            (30.0, 0.006, SIGMA_8, 4),
            (30.0, 0.006, 0.0, 0),
        ];
        for (slope, x_m, sigma, seed) in refused {
            let g = creased(slope);
            let pixels = path_pixels(&k, &g, x_m);
            let depth = render(&k, &g, sigma, seed);
            let view = DepthView::Metres(depth.view());
            let surface = Surface::fit(&view, &k, &pixels, &cfg.surface, None).unwrap();
            let fit_only = plan_on_surface(surface, &k, &pixels, &cfg);
            assert!(fit_only.is_ok(), "the fit's own bend check passes it");
            match plan_surface_stroke(&view, &k, &pixels, &cfg, None) {
                Err(
                    e @ Error::CreaseBeside {
                        tilt_deg, turn_deg, ..
                    },
                ) => {
                    assert!(tilt_deg > 6.0 && turn_deg > 19.1, "{e}");
                    assert!(e.to_string().contains("the pad would rest across"), "{e}");
                    assert_eq!(e.kind(), crate::ErrorKind::Fit);
                }
                Err(e) => panic!("{slope}°, {x_m} m, σ {sigma}: {e}"),
                Ok(_) => panic!("{slope}°, {x_m} m, σ {sigma}: planned beside the crease"),
            }
        }
        // Planned: the path along the crease's bottom (the pad rests on both sides alike),
        // 2 cm beside it, and a gentler crease (10° a side) 4 mm beside, on one frame, on 8
        // and on exact depth.
        for (g, x_m) in [
            (creased(20.0), 0.0),
            (creased(20.0), 0.02),
            (creased(10.0), 0.004),
        ] {
            for (seed, sigma) in [(0, SIGMA_1), (1, SIGMA_8), (2, 0.0)] {
                let pixels = path_pixels(&k, &g, x_m);
                let depth = render(&k, &g, sigma, seed);
                let view = DepthView::Metres(depth.view());
                if let Err(e) = plan_surface_stroke(&view, &k, &pixels, &cfg, None) {
                    panic!("{x_m} m, σ {sigma}: {e}");
                }
            }
        }
    }

    #[test]
    fn a_plane_has_its_normal_and_a_hole_none() {
        let k = camera();
        let tilt = 0.3f64;
        let plane = |_x: f64, y: f64| 0.55 + tilt.tan() * y;
        let depth = render(&k, &plane, 0.0, 0);
        let view = DepthView::Metres(depth.view());
        let range = DepthRange::default();
        let p = Vector3::new(0.0, 0.0, 0.55);
        let (n, sigma) = pixel_normal(&view, &k, &range, None, &p).unwrap();
        assert!(sigma < 1e-4, "{sigma}");
        let want = Vector3::new(0.0, tilt.tan(), -1.0).normalize();
        assert!(n.angle(&want) < 1e-3, "{n:?}");
        let none = |_: &[f64; 3]| false;
        assert!(pixel_normal(&view, &k, &range, Some(&none), &p).is_none());
        // Beyond the back (a hole there).
        assert!(pixel_normal(&view, &k, &range, None, &Vector3::new(0.5, 0.0, 0.55)).is_none());
        // A noisy frame's normal stays within a degree or two.
        let noisy = render(&k, &plane, SIGMA_1, 3);
        let (n, sigma) =
            pixel_normal(&DepthView::Metres(noisy.view()), &k, &range, None, &p).unwrap();
        assert!(n.angle(&want).to_degrees() < 2.0);
        // Its standard error is about the spread of such normals: under a degree here.
        assert!(
            (0.1..1.0).contains(&sigma.to_degrees()),
            "{}",
            sigma.to_degrees()
        );
    }
}
