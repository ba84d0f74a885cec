//! The surface planner: a 35 cm stroke (about 270 rows at 0.55 m) on a D435-sized frame, with
//! the default ±4 cm band and 3 cm margins: the fit alone, the poses from a fitted surface, the
//! whole plan, a curved path through a via pixel, and (the comparison, same run) the paper's
//! cubic plan of a 300-row segment on the same frame.

use backstroke_core::camera::DepthView;
use backstroke_core::profile::Segment;
use backstroke_core::stroke::{plan_stroke, PlanConfig};
use backstroke_core::surface::{Surface, SurfaceConfig};
use backstroke_core::surface_stroke::{plan_on_surface, plan_surface_stroke, SurfacePlanConfig};
use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;

mod common;

fn bench_surface(c: &mut Criterion) {
    let k = common::d435();
    let raw = common::back_raw(&k);
    let view = DepthView::Raw {
        data: raw.view(),
        depth_scale: 0.001,
    };
    // 35 cm on the back at ~0.55 m: 0.35 m × 426 px / 0.55 m ≈ 271 px.
    let straight = [[456.0, 100.0], [456.0, 371.0]];
    let curved = [[456.0, 100.0], [490.0, 235.0], [456.0, 371.0]];
    // The same 35 cm at 45° to the image's columns (a camera rolled by 45°, or a diagonal
    // stroke): the band's pixels no longer lie on the lattice (see `surface/footprint.rs`).
    let oblique = [[360.2, 139.7], [551.8, 331.3]];
    let cfg = SurfacePlanConfig::default();
    let surface = Surface::fit(&view, &k, &straight, &SurfaceConfig::default(), None).unwrap();

    let mut group = c.benchmark_group("surface_35cm_band4cm");
    group.bench_function("fit", |b| {
        b.iter(|| black_box(Surface::fit(&view, &k, &straight, &cfg.surface, None).unwrap()))
    });
    group.bench_function("waypoints_poses_from_surface", |b| {
        b.iter(|| black_box(plan_on_surface(surface.clone(), &k, &straight, &cfg).unwrap()))
    });
    group.bench_function("plan", |b| {
        b.iter(|| black_box(plan_surface_stroke(&view, &k, &straight, &cfg, None).unwrap()))
    });
    group.bench_function("plan_curved_via", |b| {
        b.iter(|| black_box(plan_surface_stroke(&view, &k, &curved, &cfg, None).unwrap()))
    });
    group.bench_function("plan_oblique_45deg", |b| {
        b.iter(|| black_box(plan_surface_stroke(&view, &k, &oblique, &cfg, None).unwrap()))
    });
    let segment = Segment {
        start_px: [456.0, 90.0],
        end_px: [456.0, 389.0],
    };
    let cubic = PlanConfig::default();
    group.bench_function("cubic_plan_300_rows", |b| {
        b.iter(|| black_box(plan_stroke(&view, &k, segment, &cubic, None).unwrap()))
    });
    // The previous default (2 cm knots, a fixed penalty): what the 1 cm knots cost.
    let coarse = SurfacePlanConfig {
        surface: SurfaceConfig {
            knot_m: 0.02,
            penalty: 1e-3,
            adaptive_penalty: false,
            ..SurfaceConfig::default()
        },
        ..cfg
    };
    group.bench_function("plan_2cm_knots_fixed_penalty", |b| {
        b.iter(|| black_box(plan_surface_stroke(&view, &k, &straight, &coarse, None).unwrap()))
    });
    group.finish();
}

criterion_group!(benches, bench_surface);
criterion_main!(benches);
