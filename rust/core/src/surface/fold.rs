//! Folds: a bend of the back tighter than the pad can follow. Two views of the same limit
//! (`min_bend_radius_m`, [`crate::surface_stroke::SurfacePlanConfig`]):
//!
//! - [`check_bend`] on the plan's own normals, the fitted surface at the pad's scale;
//! - [`check_pixel_bend`] on the depth pixels themselves: at stations every
//!   [`PIXEL_STATION_M`] along the path, the normal of the plane through the pixels within
//!   [`PIXEL_RADIUS_M`] of the waypoint (principal components, no fit, no penalty). A noisy
//!   frame's fit is stiff (its penalty grows with the noise) and smooths a skin fold under the
//!   limit: on one D435 frame an extreme heavy phenotype's fold, refused on 8 averaged frames
//!   and on exact depth, was planned with the tool 8–14° off the skin. The pixels' plane keeps
//!   the fold's turn whatever the noise, and its own noise (about a degree per normal on one
//!   frame) is far below the limit's 19° per centimetre.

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
    let clamp = |x: f64, n: usize| x.clamp(0.0, n as f64 - 1.0) as usize;
    let (c0, c1) = (
        clamp((u - hu).floor(), intrinsics.width),
        clamp((u + hu).ceil(), intrinsics.width),
    );
    let (r0, r1) = (
        clamp((v - hv).floor(), intrinsics.height),
        clamp((v + hv).ceil(), intrinsics.height),
    );
    if !(u + hu >= 0.0
        && v + hv >= 0.0
        && u - hu < intrinsics.width as f64
        && v - hv < intrinsics.height as f64)
    {
        return None;
    }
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

/// [`check_bend`]'s rule on the pixels' own normals ([`pixel_normal`]) at stations every
/// [`PIXEL_STATION_M`] of the waypoints `points` (camera frame, at arc lengths `arc_m`), the
/// last waypoint included (stations without enough pixels, or whose normal's standard error
/// exceeds [`MAX_NORMAL_ERROR_RAD`], are skipped): a stretch's turn,
/// less [`FOLD_SIGMAS`] times its two normals' combined standard error, must not exceed the
/// limit.
pub fn check_pixel_bend(
    depth: &DepthView<'_>,
    intrinsics: &Intrinsics,
    range: &DepthRange,
    keep: Option<PointFilter<'_>>,
    arc_m: &[f64],
    points: &[Vector3<f64>],
    min_radius_m: f64,
) -> Result<()> {
    if min_radius_m <= 0.0 || points.is_empty() {
        return Ok(());
    }
    // Each judged station's arc length, normal and the normal's standard error.
    let (mut arcs, mut normals) = (Vec::new(), Vec::new());
    let mut next = 0.0;
    for (i, (&s, p)) in arc_m.iter().zip(points).enumerate() {
        if s + 1e-9 < next && i + 1 < points.len() {
            continue;
        }
        next = s + PIXEL_STATION_M;
        match pixel_normal(depth, intrinsics, range, keep, p) {
            Some((n, sigma)) if sigma <= MAX_NORMAL_ERROR_RAD => {
                arcs.push(s);
                normals.push((n, sigma));
            }
            _ => {}
        }
    }
    let turn = |i: usize, j: usize| normals[i].0.angle(&normals[j].0);
    // The turn beyond its noise, per metre.
    let worst = worst_stretch(&arcs, |i, j, window| {
        let (si, sj) = (normals[i].1, normals[j].1);
        (turn(i, j) - FOLD_SIGMAS * (si * si + sj * sj).sqrt()) / window
    });
    match worst {
        Some((excess, i, j, window)) if excess * min_radius_m > 1.0 => Err(Error::TightBend {
            arc_m: arcs[i],
            turn_deg: turn(i, j).to_degrees(),
            window_mm: window * 1000.0,
            radius_cm: 100.0 * window / turn(i, j),
            min_radius_cm: min_radius_m * 100.0,
        }),
        _ => Ok(()),
    }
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
