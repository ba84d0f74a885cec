//! The back around a stroke as one smooth surface.
//!
//! 1. **Band.** The depth pixels in a band around the image path (±`band_m` across, measured
//!    on the back, and `margin_m` beyond each end) are taken on a lattice: stations every
//!    `stride_px` pixels of arc length along the path, and every `stride_px` across it. The
//!    fit takes each pixel inside the lattice once (`footprint.rs`): an oblique or curved
//!    path's lattice takes some pixels twice and passes others over.
//! 2. **One surface.** Lattice neighbours whose depths differ by more than a surface seen at
//!    80° incidence could explain (and at least [`JUMP_M`]) are not connected; the connected
//!    region with most samples near the path is the back. Other regions (beyond a hand lying
//!    across the band, say) join it when the first fit runs through them (median residual
//!    ≤ [`JOIN_M`]); the wall past the silhouette, a hand above the back or the arm do not.
//!    The self-filter's veto (`keep`) drops arm pixels before any of this.
//! 3. **Fit.** In the frame of the back's principal plane (`e1` along the path, `e2`
//!    across, `n0` outward), the height `h(a, b)` is a penalised tensor-product cubic
//!    B-spline (knots `knot_m` apart, third-difference penalty), fitted to the samples binned
//!    into cells half a knot wide, with Tukey-biweight reweighting on a MAD scale. The
//!    penalty scales with the noise: `penalty` is its weight at a 1 mm residual scale, and
//!    every refit uses `penalty·(σ̂ / 1 mm)²` with σ̂ the MAD of the previous fit's residuals
//!    ([`noise_scaled_penalty`]): a stiffer surface for a noisy frame, a closer one for an
//!    averaged or exact frame.
//! 4. **Checks.** Too few inliers, a stretch along the path without inliers near it longer
//!    than `max_gap_m`, or an end of the path beyond the data by more than
//!    `max_extrapolation_m` are refused with the reason.

mod band;
mod cast;
mod config;
mod coverage;
pub mod curve;
pub mod detail;
pub mod fold;
mod footprint;
pub mod penalty;
mod plane;
mod robust;
pub mod spline;
#[cfg(test)]
pub(crate) mod test_backs;

use nalgebra::Vector3;

use crate::camera::{DepthView, Intrinsics};
use crate::error::{Error, Result};
use crate::profile::PointFilter;
use band::{Lattice, Regions, Sampler, NO_REGION};
pub(crate) use cast::{Caster, DiscRule};
pub use config::{SurfaceConfig, DEFAULT_DETAIL_THRESHOLD};
use coverage::Stations;
pub use coverage::END_MARGIN_M;
use curve::{validate_path, ImageCurve};
use detail::DETAIL_PENALTY;
use footprint::Footprint;
use plane::PlaneFrame;
use robust::{Accumulator, Bins, FitBuffers, Robust};
use spline::{Axis, HeightField};

/// Smallest depth step (metres) between lattice neighbours that splits two surfaces.
pub const JUMP_M: f64 = 0.01;
/// Regions smaller than this many samples are fragments (flying pixels, edges, noise).
const FRAGMENT_SAMPLES: usize = 16;
/// When more than this share of the band's samples lie in fragments, the frame's noise split
/// the back at the `JUMP_M` cut (one D435 frame at 0.55 m, 1–4× its noise: ≤ 2.2 %; 4× with
/// 30 % holes: 18 %), and the lattice is labelled again with a cut at
/// [`NOISE_CUT_SIGMAS`] times the noise of a difference of two samples.
const FRAGMENTED_SHARE: f64 = 0.05;
/// How many standard deviations of the difference of two samples' noise the cut of a noisy
/// frame lies at (5: noise alone splits one neighbour pair in 1.7 million).
pub const NOISE_CUT_SIGMAS: f64 = 5.0;
/// A side region joins the back when the first fit passes it this closely (median, metres).
pub const JOIN_M: f64 = 0.01;
/// Samples of other regions this far from the back's principal plane (metres) neither widen
/// the surface's grid nor may join the back: the wall behind a flank, not a hand on the back.
pub const BOX_HEIGHT_M: f64 = 0.1;
/// tan 80°: the steepest view of one surface (see `profile.rs`).
const INCIDENCE_TAN: f64 = 5.67;
/// Newton's method on a viewing ray stops after a step shorter than this (metres).
const CAST_TOLERANCE_M: f64 = 1e-8;
/// Width of the cells the samples are binned into before a fit, in knot spacings.
const BIN_KNOTS: f64 = 0.5;
/// The residual scale at which the penalty weighs `SurfaceConfig::penalty` (metres).
pub const PENALTY_REF_SCALE_M: f64 = 0.001;
/// Floor of the residual scale the penalty follows (metres): exact depth still gets a
/// penalty (a tenth of a millimetre's).
pub const PENALTY_MIN_SCALE_M: f64 = 0.0001;
/// The local penalty ([`SurfaceConfig::local_penalty`]) acts only below this residual scale
/// (metres): where the penalty's bias, not the noise, sets the error — averaged frames (8 D435
/// frames at 0.45–0.7 m read 0.28–0.59 mm) — and leaves single frames (0.87–1.7 mm at
/// 0.5–0.7 m, where it measured 0.005–0.010° worse) as the global rule has them.
pub const LOCAL_PENALTY_MAX_SCALE_M: f64 = 0.00075;

/// Below this residual scale, in depth quanta, a quantised frame's residuals are its
/// rounding's staircase: rounding alone reads 0.37 quanta (1.4826·MAD of a uniform error), and
/// noise of σ up to 0.27 quanta, which reads 0.42, leaves each bin's mean residual following
/// the steps' phase rather than the back (one 1 mm frame of a synthetic back with σ ≤ 0.1 mm:
/// detail patches on the steps raised the maxima 1.3–1.7° → 3.4–3.8°).
pub const STAIRCASE_SCALE_QUANTA: f64 = 0.42;

/// Whether a residual scale `mad_m` is an averaged frame's: above the penalty's floor (exact
/// depth, whose residual structure is the rendering's facets), below
/// [`LOCAL_PENALTY_MAX_SCALE_M`] (a single frame, whose structure is its noise), and not a
/// staircase of the depth's quantum `quantum_m` ([`STAIRCASE_SCALE_QUANTA`]; 0: continuous
/// depth). The local penalty and the finer detail act there only, where the penalty's bias
/// sets the error.
fn averaged_frame(mad_m: f64, quantum_m: f64) -> bool {
    mad_m > PENALTY_MIN_SCALE_M
        && mad_m < LOCAL_PENALTY_MAX_SCALE_M
        && mad_m >= STAIRCASE_SCALE_QUANTA * quantum_m
}

/// The buffers of one thread's fits, kept between fits: the band's ~20,000 samples fill
/// half-megabyte arrays, which fresh allocations would page-fault in anew on every fit.
#[derive(Default)]
struct Workspace {
    points: Vec<[f64; 3]>,
    labels: Vec<u32>,
    cell: Vec<u32>,
    member: Vec<bool>,
    weight: Vec<f64>,
    acc: Vec<[f64; 4]>,
    map: Vec<u32>,
    fit: FitBuffers,
}

thread_local! {
    static WORKSPACE: std::cell::RefCell<Workspace> = std::cell::RefCell::default();
}

/// Most B-spline coefficients one surface fit may solve for. The banded solve grows with the
/// coefficients times the square of the shorter side's: a 35 cm stroke in its ±4 cm band
/// needs some 500, a stroke along the flank whose band sees the wall some 6 400 (0.4 s). On
/// the 2-core VM at load 8 a path over the wall 1.6 m behind the person took 0.8 s at some
/// 10 000, 1.2 s at 12 400, 3.2 s at 17 800, and at 40 000 (1 cm knots) ran for minutes.
pub const MAX_COEFFICIENTS: usize = 12_000;

/// The fitted back around a path, and the path's image curve.
#[derive(Debug, Clone, PartialEq)]
pub struct Surface {
    /// Origin of the surface frame (camera frame, metres): the back's centroid.
    pub origin: Vector3<f64>,
    /// First in-plane axis (along the path).
    pub e1: Vector3<f64>,
    /// Second in-plane axis (across the path), `n0 × e1`.
    pub e2: Vector3<f64>,
    /// Outward plane normal (towards the camera).
    pub n0: Vector3<f64>,
    /// The height field `h(a, b)` along `n0`.
    pub field: HeightField,
    /// The path in the image, extended by the margins.
    pub curve: ImageCurve,
    /// Arc length (pixels) at which the path's start and end lie on `curve`.
    pub path_px: [f64; 2],
    /// Pixels per metre on the back (at the median depth along the path).
    pub px_per_m: f64,
    /// The band's pixels with valid depth, each once (the fit's samples).
    pub n_points: usize,
    /// Samples with weight > 0 in the final fit.
    pub n_inliers: usize,
    /// Robust RMS of the inliers' residuals (metres).
    pub rms_m: f64,
    /// Robust scale (MAD) of the residuals (metres).
    pub scale_m: f64,
    /// Longest stretch along the path without inliers near it (metres).
    pub max_gap_m: f64,
    /// Centre-line samples `(camera point, inlier)`, start to end of the path.
    pub centre_line: Vec<(Vector3<f64>, bool)>,
}

impl Surface {
    /// Fits the back around the image path through `pixels` (start, vias…, end).
    pub fn fit(
        depth: &DepthView<'_>,
        intrinsics: &Intrinsics,
        pixels: &[[f64; 2]],
        config: &SurfaceConfig,
        keep: Option<PointFilter<'_>>,
    ) -> Result<Self> {
        WORKSPACE.with(|ws| match ws.try_borrow_mut() {
            Ok(mut ws) => Self::fit_in(&mut ws, depth, intrinsics, pixels, config, keep),
            // A fit inside a fit (a `keep` filter that fits): fresh buffers.
            Err(_) => Self::fit_in(
                &mut Workspace::default(),
                depth,
                intrinsics,
                pixels,
                config,
                keep,
            ),
        })
    }

    /// [`Self::fit`] with the buffers `ws`.
    fn fit_in(
        ws: &mut Workspace,
        depth: &DepthView<'_>,
        intrinsics: &Intrinsics,
        pixels: &[[f64; 2]],
        config: &SurfaceConfig,
        keep: Option<PointFilter<'_>>,
    ) -> Result<Self> {
        let config = config.validated()?;
        intrinsics.check_frame("depth", &depth.shape())?;
        validate_path(pixels, intrinsics)?;
        let f = 0.5 * (intrinsics.fx + intrinsics.fy);
        let sampler = Sampler::new(depth, intrinsics, config.depth_range, keep);

        let z_ref = path_depth_m(&sampler, depth, pixels, &config)?;
        let px_per_m = f / z_ref;
        check_band_in_image(intrinsics, &config, z_ref, f)?;
        let (curve, l0, l1) = ImageCurve::through(pixels, config.margin_m * px_per_m);
        let stride = config.stride_px;
        let ni = (curve.length_px() / stride).floor() as usize + 1;
        let half = ((config.band_m * px_per_m / stride).floor() as i64).max(1);

        // The lattice.
        let lattice = Lattice::build(
            &sampler,
            &curve,
            stride,
            ni,
            half,
            std::mem::take(&mut ws.points),
        );
        let (nj, total) = (lattice.nj, lattice.p.len());
        let n_points = lattice.n_valid;
        let quantum_m = band::depth_quantum_m(depth, &lattice.p);
        if n_points < config.min_points {
            return Err(Error::TooFewPoints {
                valid: n_points,
                total,
                required: config.min_points,
            });
        }

        // Connected regions of one surface. A frame much noisier than a D435's (a poorly
        // textured back, sunlight, another camera) splits the back into fragments at the
        // `JUMP_M` cut: then the cut follows the frame's own noise.
        let reference = [0.0, 0.0, z_ref];
        let mut regions = Regions::label(
            &lattice,
            stride,
            f,
            JUMP_M,
            reference,
            std::mem::take(&mut ws.labels),
        );
        if regions.share_in_fragments(FRAGMENT_SAMPLES, n_points) > FRAGMENTED_SHARE {
            if let Some(sigma) = band::noise_scale_m(&lattice) {
                let jump = NOISE_CUT_SIGMAS * std::f64::consts::SQRT_2 * sigma;
                if jump > JUMP_M {
                    regions = Regions::label(&lattice, stride, f, jump, reference, regions.label);
                }
            }
        }
        let main = regions.main().expect("valid samples exist");
        let moments = regions.moments[main as usize];
        let n_main = moments.n;
        if n_main < config.min_points {
            return Err(Error::TooFewPoints {
                valid: n_main,
                total,
                required: config.min_points,
            });
        }

        // The band's pixels once each, for the fit.
        let footprint = Footprint::build(&lattice, &regions, &sampler, stride, f, &mut ws.map);
        let n_fit = n_points - footprint.repeated_valid + footprint.extra.len();

        // Frame of the back's principal plane, from the main region's moments.
        let frame = PlaneFrame::of_region(&moments, reference, intrinsics, &curve, l0, l1);

        // Stations on the path and the centre line's camera points (before the lattice's
        // points become plane coordinates).
        let i0 = (l0 / stride).round() as usize;
        let i1 = ((l1 / stride).round() as usize).min(ni - 1);
        let centre_points: Vec<[f64; 3]> = (i0..=i1)
            .map(|i| lattice.p[i * nj + half as usize])
            .collect();

        // Samples in the surface frame (holes stay NaN), and the extent of the back's: the
        // main region's and the other samples within `BOX_HEIGHT_M` of its plane (the wall
        // past the silhouette, seen beside a flank, would widen the grid many times over).
        let mut local = lattice.p;
        local.extend_from_slice(&footprint.extra);
        regions.label.extend_from_slice(&footprint.extra_label);
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for (q, &l) in local.iter_mut().zip(&regions.label) {
            *q = frame.local(q);
            // min/max ignore a hole's NaN.
            if l == main || q[2].abs() <= BOX_HEIGHT_M {
                lo = [lo[0].min(q[0]), lo[1].min(q[1])];
                hi = [hi[0].max(q[0]), hi[1].max(q[1])];
            }
        }
        let ax = Axis::covering(lo[0], hi[0], config.knot_m);
        let bx = Axis::covering(lo[1], hi[1], config.knot_m);
        let coefficients = ax.len().saturating_mul(bx.len());
        if coefficients > MAX_COEFFICIENTS {
            return Err(Error::SurfaceTooLarge {
                width_m: hi[0] - lo[0],
                height_m: hi[1] - lo[1],
                coefficients,
                knot_m: config.knot_m,
                max: MAX_COEFFICIENTS,
            });
        }
        let bins = Bins::new(ax, bx, BIN_KNOTS * config.knot_m);

        // First fit: the main region, plain least squares; the side regions' samples kept.
        let mut acc = Accumulator::new(&bins, std::mem::take(&mut ws.acc));
        let mut cell = std::mem::take(&mut ws.cell);
        let mut member = std::mem::take(&mut ws.member);
        cell.clear();
        member.clear();
        let mut side: Vec<u32> = Vec::new();
        let n_labels = regions.size.len();
        for (k, (q, &l)) in local.iter().zip(&regions.label).enumerate() {
            let c = bins.cell(q);
            cell.push(c);
            // A repeated pixel is the fit's once, as its first sample.
            let fresh = !footprint.repeats(k);
            member.push(fresh && l == main);
            if !fresh {
                continue;
            }
            if l == main {
                acc.add(c, q, 1.0);
            } else if l != NO_REGION && regions.size[l as usize] >= 4 && q[2].abs() <= BOX_HEIGHT_M
            {
                // Farther from the back's plane, a sample cannot lie within `JOIN_M` of it.
                side.push(k as u32);
            }
        }
        let robust = Robust {
            local: &local,
            cell: &cell,
            bins: &bins,
            axes: (ax, bx),
            penalty: config.penalty,
            adaptive_penalty: config.adaptive_penalty,
            local_penalty: config.local_penalty,
            quantum_m,
            n_valid: n_fit,
        };
        let buf = &mut ws.fit;
        let field = robust.fit(&mut acc, buf)?;
        // Side regions the first fit passes through join the back.
        if !side.is_empty() {
            let planes = bins.planes(&field);
            let mut by_label: Vec<Vec<f64>> = vec![Vec::new(); n_labels];
            for &k in &side {
                let k = k as usize;
                let r = robust::residual(&local[k], &planes[cell[k] as usize]);
                by_label[regions.label[k] as usize].push(r.abs());
            }
            let joins: Vec<bool> = by_label
                .iter_mut()
                .map(|r| crate::profile::median(r).is_some_and(|m| m <= JOIN_M))
                .collect();
            for &k in &side {
                let k = k as usize;
                member[k] = joins[regions.label[k] as usize];
            }
        }
        let mut weight = std::mem::take(&mut ws.weight);
        weight.clear();
        weight.extend(member.iter().map(|&m| m as u8 as f64));
        let (field, scale, mad_m) = robust.reweight(
            field,
            &member,
            &mut weight,
            config.robust_iterations,
            &mut acc,
            buf,
        )?;
        if config.max_noise_m > 0.0 && scale > config.max_noise_m {
            return Err(Error::TooNoisy {
                scale_m: scale,
                max_noise_m: config.max_noise_m,
                depth_m: z_ref,
            });
        }
        let (ss, sw, n_inliers) = robust.weighted_squares(&field, &weight, buf);
        if n_inliers < config.min_points {
            return Err(Error::TooFewPoints {
                valid: n_inliers,
                total,
                required: config.min_points,
            });
        }
        let rms_m = (ss / sw).sqrt();
        // Each lattice sample's weight: its pixel's in the fit.
        let lattice_weight: std::borrow::Cow<'_, [f64]> = if footprint.owner.is_empty() {
            std::borrow::Cow::Borrowed(&weight[..total])
        } else {
            (0..total)
                .map(|k| weight[footprint.owner[k] as usize])
                .collect()
        };
        let lw = &lattice_weight[..];

        let stations = Stations {
            ni,
            nj,
            half,
            i0,
            i1,
            m_per_station: stride / px_per_m,
            curve: &curve,
            stride_px: stride,
        };
        let has_depth = |k: usize| !local[k][2].is_nan();
        let outside = |k: usize| lattice.pixel[k] == band::NO_PIXEL;
        let max_gap_m = coverage::check(
            &stations,
            &has_depth,
            &outside,
            lw,
            &lattice.vetoed,
            &config,
            total,
        )?;
        let mut field = field;
        // Detail, as the local penalty, only where the penalty's bias rather than the noise sets
        // the error: averaged frames. A single frame's residual pattern is mostly its noise (on
        // the accuracy bench's single frames the patches it set off raised maxima up to
        // 0.9°), exact depth's the rendering's facets, a quantised frame's its steps.
        if config.detail_threshold > 0.0 && averaged_frame(mad_m, quantum_m) {
            // The detail's penalty follows the last fit's (noise-scaled, global rule).
            let lambda = DETAIL_PENALTY * noise_scaled_penalty(&config, scale);
            let mut storage = std::mem::take(buf.band());
            field.detail = detail::refine(
                &field,
                &bins,
                buf.last_samples(),
                &local,
                &weight,
                scale,
                config.detail_threshold,
                lambda,
                &mut storage,
            )?;
            *buf.band() = storage;
        }
        let centre_line = centre_points
            .iter()
            .zip(i0..=i1)
            .map(|(&p, i)| (Vector3::from(p), lw[i * nj + half as usize] > 0.0))
            .filter(|(p, _)| p.z > 0.0)
            .collect();
        drop(lattice_weight);
        ws.acc = acc.into_storage();
        ws.points = local;
        ws.labels = regions.label;
        ws.cell = cell;
        ws.member = member;
        ws.weight = weight;
        Ok(Self {
            origin: frame.origin,
            e1: frame.e1,
            e2: frame.e2,
            n0: frame.n0,
            field,
            curve,
            path_px: [l0, l1],
            px_per_m,
            n_points: n_fit,
            n_inliers,
            rms_m,
            scale_m: scale,
            max_gap_m,
            centre_line,
        })
    }
}

/// The depth of the back along the path itself (metres): the median of the depth samples at
/// every `stride_px` of the bare image path through `pixels` (no margins). Fewer than three
/// samples are refused, naming depths outside the range when they are why.
fn path_depth_m(
    sampler: &Sampler<'_, '_>,
    depth: &DepthView<'_>,
    pixels: &[[f64; 2]],
    config: &SurfaceConfig,
) -> Result<f64> {
    let (bare, _, bare_len) = ImageCurve::through(pixels, 0.0);
    let mut zs: Vec<f64> = Vec::new();
    let mut l = 0.0;
    while l <= bare_len {
        let (c, _) = bare.at(l);
        if let Some(p) = sampler.at(c[0], c[1]) {
            zs.push(p[2]);
        }
        l += config.stride_px;
    }
    let stations_on_path = (bare_len / config.stride_px).floor() as usize + 1;
    if zs.len() < 3 {
        let stations: Vec<[f64; 2]> = (0..stations_on_path)
            .map(|i| bare.at(i as f64 * config.stride_px).0)
            .collect();
        if let Some(e) = crate::camera::out_of_range(depth, &stations, &config.depth_range) {
            return Err(e);
        }
        return Err(Error::TooFewPoints {
            valid: zs.len(),
            total: stations_on_path,
            required: 3,
        });
    }
    Ok(crate::profile::median(&mut zs).expect("non-empty"))
}

/// Refuses a band or margin longer than the image's diagonal at the path's depth `z_ref`
/// (metres; focal length `f` pixels): lattice points beyond the image are holes, so such a
/// length says the focal length or the depth's unit is wrong, and would only allocate.
fn check_band_in_image(
    intrinsics: &Intrinsics,
    config: &SurfaceConfig,
    z_ref: f64,
    f: f64,
) -> Result<()> {
    let px_per_m = f / z_ref;
    let diagonal_px = (intrinsics.width as f64).hypot(intrinsics.height as f64);
    for (what, length_m) in [("band_m", config.band_m), ("margin_m", config.margin_m)] {
        let length_px = length_m * px_per_m;
        if length_px > diagonal_px {
            return Err(Error::BandBeyondImage {
                what,
                length_m,
                length_px,
                depth_m: z_ref,
                focal_px: f,
                diagonal_px,
            });
        }
    }
    Ok(())
}

/// The penalty of a refit whose previous fit left residuals of robust scale `mad_m`:
/// `penalty·(max(mad_m, 0.1 mm) / 1 mm)²` when `adaptive_penalty`, else `penalty`.
///
/// The data weights are sample counts, so the penalty relative to them must grow with the
/// noise variance for the same trade-off (a smoothing spline's λ ∝ σ²): averaging N frames
/// divides σ² by N and lets the surface follow the back's shoulder-blade edges and spine
/// groove more closely, a noisier (farther) frame stiffens it.
///
/// ```
/// use backstroke_core::surface::{noise_scaled_penalty, SurfaceConfig};
/// let c = SurfaceConfig::default();
/// assert!((noise_scaled_penalty(&c, 0.002) - 4.0 * c.penalty).abs() < 1e-12);
/// ```
pub fn noise_scaled_penalty(config: &SurfaceConfig, mad_m: f64) -> f64 {
    scaled_penalty(config.penalty, config.adaptive_penalty, mad_m)
}

/// [`noise_scaled_penalty`] of its parts.
fn scaled_penalty(penalty: f64, adaptive: bool, mad_m: f64) -> f64 {
    if !adaptive || !mad_m.is_finite() {
        return penalty;
    }
    let r = mad_m.max(PENALTY_MIN_SCALE_M) / PENALTY_REF_SCALE_M;
    penalty * r * r
}
