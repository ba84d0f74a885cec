//! UR3e kinematics: FK, all-solution IK, nearest-to-seed IK, and path IK of a 300-waypoint
//! stroke (1 mm apart, tilting with the surface).

use std::hint::black_box;

use backstroke_core::kinematics::{
    pose_from_matrix, solve_path, Dh, IkConfig, JointLimits, Joints, PathConfig, UrArm, UrParams,
};
use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use nalgebra::{IsometryMatrix3, Matrix4, Rotation3, Translation3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn ur3e() -> UrArm {
    let dh = Dh {
        d1: 0.15185,
        a2: -0.24355,
        a3: -0.2132,
        d4: 0.13105,
        d5: 0.08535,
        d6: 0.0921,
    };
    UrArm::new(UrParams::new(dh, JointLimits::ur_e_series()).unwrap())
}

const SEED: Joints = [2.28, -1.91, 2.08, -0.58, 0.75, -2.83];

fn random_configs(n: usize) -> Vec<Joints> {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    (0..n)
        .map(|_| std::array::from_fn(|_| rng.random_range(-3.1..3.1)))
        .collect()
}

/// A 300 mm downward stroke in front of the robot, the tool tilting by up to ±0.2 rad.
fn stroke(arm: &UrArm) -> Vec<IsometryMatrix3<f64>> {
    let mid = arm.fk(&SEED);
    (0..300)
        .map(|i| {
            let s = i as f64 * 0.001 - 0.15;
            let tilt = 0.2 * (s * 10.0).sin();
            Translation3::new(0.02 * (s * 8.0).cos(), 0.0, -s)
                * mid
                * Rotation3::from_axis_angle(&Vector3::x_axis(), tilt)
        })
        .collect()
}

/// Configurations around the stroking seed, as a stroke visits them (every pose has all eight
/// solutions); the Python benchmark's poses come from the same region.
fn stroke_region_configs(n: usize) -> Vec<Joints> {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let amp = [0.8, 0.4, 0.5, 0.8, 0.5, 1.5];
    (0..n)
        .map(|_| std::array::from_fn(|j| SEED[j] + amp[j] * rng.random_range(-1.0..1.0)))
        .collect()
}

fn bench(c: &mut Criterion) {
    let arm = ur3e();
    let qs = random_configs(1000);
    let poses: Vec<_> = qs.iter().map(|q| arm.fk(q)).collect();
    let mut g = c.benchmark_group("ur3e");
    g.throughput(Throughput::Elements(poses.len() as u64));
    g.bench_function("fk x1000", |b| {
        b.iter(|| {
            for q in &qs {
                black_box(arm.fk(black_box(q)));
            }
        })
    });
    g.bench_function("ik all solutions x1000", |b| {
        b.iter(|| {
            for (i, p) in poses.iter().enumerate() {
                black_box(arm.ik_all(black_box(p), i, None).unwrap());
            }
        })
    });
    let cfg = IkConfig::default();
    g.bench_function("ik nearest x1000", |b| {
        b.iter(|| {
            for (i, (p, q)) in poses.iter().zip(&qs).enumerate() {
                black_box(arm.ik_nearest(black_box(p), i, q, &cfg).unwrap());
            }
        })
    });
    let near_qs = stroke_region_configs(1000);
    let near_poses: Vec<_> = near_qs.iter().map(|q| arm.fk(q)).collect();
    g.bench_function("ik all solutions x1000, stroke region", |b| {
        b.iter(|| {
            for (i, p) in near_poses.iter().enumerate() {
                black_box(arm.ik_all(black_box(p), i, None).unwrap());
            }
        })
    });
    g.bench_function("ik nearest x1000, stroke region", |b| {
        b.iter(|| {
            for (i, (p, q)) in near_poses.iter().zip(&near_qs).enumerate() {
                black_box(arm.ik_nearest(black_box(p), i, q, &cfg).unwrap());
            }
        })
    });
    let matrices: Vec<Matrix4<f64>> = near_poses.iter().map(|p| p.to_homogeneous()).collect();
    g.bench_function("pose_from_matrix x1000", |b| {
        b.iter(|| {
            for (i, m) in matrices.iter().enumerate() {
                black_box(pose_from_matrix(i, black_box(m)).unwrap());
            }
        })
    });
    let path = stroke(&arm);
    g.throughput(Throughput::Elements(path.len() as u64));
    let pcfg = PathConfig::default();
    assert_eq!(solve_path(&arm, &path, &SEED, &pcfg).unwrap().len(), 300);
    g.bench_function("path ik 300 waypoints", |b| {
        b.iter(|| black_box(solve_path(&arm, black_box(&path), &SEED, &pcfg).unwrap()))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
