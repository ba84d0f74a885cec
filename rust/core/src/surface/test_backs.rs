//! Synthetic backs for the surface's tests: an analytic height field rendered as a D435-like
//! depth frame, and a plan's normal errors against it.

use nalgebra::Vector3;
use ndarray::Array2;

use crate::camera::{DepthView, Intrinsics};
use crate::surface::SurfaceConfig;
use crate::surface_stroke::{plan_surface_stroke, SurfacePlanConfig};

/// A back seen from 0.55 m as the height field `z = g(x, y)` (camera frame, metres):
/// per pixel the ray's hit by fixed-point iteration, plus Gaussian noise of `sigma_m`
/// (a fixed xorshift draw of `seed`); beyond the back a hole.
pub(crate) fn render(
    k: &Intrinsics,
    g: &dyn Fn(f64, f64) -> f64,
    sigma_m: f64,
    seed: u64,
) -> Array2<f32> {
    let mut state = 0x9e37_79b9_7f4a_7c15u64 ^ seed.wrapping_mul(0x2545_f491_4f6c_dd1d);
    let mut u01 = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        ((state >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    };
    Array2::from_shape_fn((k.height, k.width), |(v, u)| {
        let (xn, yn) = ((u as f64 - k.ppx) / k.fx, (v as f64 - k.ppy) / k.fy);
        let (u1, u2) = (u01(), u01());
        if xn.abs() > 0.25 || yn.abs() > 0.3 {
            return 0.0;
        }
        let mut z = 0.55;
        for _ in 0..30 {
            z = g(z * xn, z * yn);
        }
        let n = (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos();
        (z + sigma_m * n) as f32
    })
}

/// Mean and max angle (degrees) between the plan's normals and `g`'s along the image
/// path `x = x_m`, `y` from −0.12 to 0.12 m, fitted with `surface`.
pub(crate) fn errors(
    k: &Intrinsics,
    depth: &Array2<f32>,
    g: &dyn Fn(f64, f64) -> f64,
    x_m: f64,
    surface: &SurfaceConfig,
) -> (f64, f64) {
    errors_along(k, depth, g, &path_pixels(k, g, x_m), surface)
}

/// [`errors`] along the image path through `pixels`.
pub(crate) fn errors_along(
    k: &Intrinsics,
    depth: &Array2<f32>,
    g: &dyn Fn(f64, f64) -> f64,
    pixels: &[[f64; 2]],
    surface: &SurfaceConfig,
) -> (f64, f64) {
    let cfg = SurfacePlanConfig {
        pad_radius_m: 0.0,
        surface: *surface,
        ..SurfacePlanConfig::default()
    };
    let view = DepthView::Metres(depth.view());
    let plan = plan_surface_stroke(&view, k, pixels, &cfg, None).unwrap();
    let h = 1e-6;
    let (mut sum, mut max) = (0.0, 0.0f64);
    for (p, n) in plan.waypoints_camera.iter().zip(&plan.normals_camera) {
        let gx = (g(p.x + h, p.y) - g(p.x - h, p.y)) / (2.0 * h);
        let gy = (g(p.x, p.y + h) - g(p.x, p.y - h)) / (2.0 * h);
        let e = n.angle(&Vector3::new(gx, gy, -1.0)).to_degrees();
        sum += e;
        max = max.max(e);
    }
    (sum / plan.normals_camera.len() as f64, max)
}

/// The image pixels of the path `x = x_m`, `y` from −0.12 to 0.12 m, on the back `g`.
pub(crate) fn path_pixels(k: &Intrinsics, g: &dyn Fn(f64, f64) -> f64, x_m: f64) -> [[f64; 2]; 2] {
    [-0.12, 0.12].map(|y| {
        let z = g(x_m, y);
        [k.fx * x_m / z + k.ppx, k.fy * y / z + k.ppy]
    })
}

pub(crate) fn camera() -> Intrinsics {
    Intrinsics::new(848, 480, 426.0, 426.0, 424.0, 240.0).unwrap()
}

/// A curved back (quadratic), 0.55 m away.
pub(crate) fn smooth(x: f64, y: f64) -> f64 {
    0.55 + 1.5 * x * x + 0.4 * y * y + 0.1 * x * y
}

/// Noise of 8 averaged D435 frames at 0.55 m, and of one (metres).
pub(crate) const SIGMA_8: f64 = 0.0004;
pub(crate) const SIGMA_1: f64 = 0.001;
