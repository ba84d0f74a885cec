//! How a surface is fitted: [`SurfaceConfig`], its documented defaults and its checks.

use super::END_MARGIN_M;
#[cfg(doc)]
use super::{
    detail, noise_scaled_penalty, penalty, LOCAL_PENALTY_MAX_SCALE_M, PENALTY_MIN_SCALE_M,
    STAIRCASE_SCALE_QUANTA,
};
use crate::camera::DepthRange;
use crate::error::{non_negative, positive, Error, Result};

/// How the surface is fitted.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfaceConfig {
    /// Half-width of the band across the path, on the back (metres).
    pub band_m: f64,
    /// Extra length beyond each end of the path, where there is data (metres).
    pub margin_m: f64,
    /// Lattice spacing along and across the path (pixels).
    pub stride_px: f64,
    /// Knot spacing of the B-spline (metres).
    pub knot_m: f64,
    /// Relative weight of the third-difference penalty at a residual scale of 1 mm (a
    /// single D435 frame at 0.55 m); the first fit uses it as is.
    pub penalty: f64,
    /// Refits scale the penalty with the squared residual scale (see
    /// [`noise_scaled_penalty`]); false keeps `penalty` for every fit.
    pub adaptive_penalty: bool,
    /// The last robust refit lowers the penalty (to a quarter at most) where the previous
    /// fit's residuals show local structure beyond the noise ([`penalty`]), when their scale
    /// lies between [`PENALTY_MIN_SCALE_M`] and [`LOCAL_PENALTY_MAX_SCALE_M`] and is not a
    /// quantised frame's rounding staircase ([`STAIRCASE_SCALE_QUANTA`]).
    pub local_penalty: bool,
    /// Robust reweighting rounds after the first fit.
    pub robust_iterations: usize,
    /// Depths accepted (metres).
    pub depth_range: DepthRange,
    /// Fewest inlier samples accepted.
    pub min_points: usize,
    /// Longest stretch along the path without inliers near it (metres).
    pub max_gap_m: f64,
    /// How far an end of the path may lie beyond the data (metres). With the edge checks on
    /// (`edge_margin_m > 0`) an end must also have the back `end_margin_m` beyond it, so an
    /// end beyond the data is refused either way while `end_margin_m > 0`
    /// ([`Error::EndAtEdge`] within this distance).
    pub max_extrapolation_m: f64,
    /// How far the back must go on, unbroken, beyond each end of the path (metres; checked
    /// while `edge_margin_m > 0`): the disc the tool's normal is averaged over must rest on
    /// what the camera sees. Default [`END_MARGIN_M`], the default pad radius; a stroke plan
    /// raises it to its `pad_radius_m` when the pad is wider. Judged as far as the lattice's
    /// `margin_m` reaches; 0 turns the end check off.
    pub end_margin_m: f64,
    /// The back must hold inliers at least this far across the path on both sides (metres;
    /// 0 turns the check off, and the one of the ends, `end_margin_m`): nearer the body's
    /// edge the pad overhangs it and the flank, seen at grazing incidence, gives no
    /// trustworthy normal.
    pub edge_margin_m: f64,
    /// Largest residual scale (MAD of the fit's residuals, metres) of a frame whose shape is
    /// trusted (0 turns the check off): one D435 frame reads about 1 mm at 0.55 m and 4 mm at
    /// 1 m; a frame several times noisier than the camera's stereo noise (sunlight, a dark or
    /// glossy back, a fault) is refused rather than followed.
    pub max_noise_m: f64,
    /// Finer detail where the fit cannot hold the data ([`detail`]): a patch on knots half
    /// as far apart is added where a 3 × 3 window of bins' standardised mean residuals has a
    /// sum of squares beyond this (noise alone: a χ² with 9 degrees of freedom, beyond 40 in
    /// one window of 130,000) and neighbouring bins' residuals share their sign (the
    /// window's coherence, [`detail`]); 0 turns it off. Averaged frames only (a residual scale below
    /// [`LOCAL_PENALTY_MAX_SCALE_M`], above [`PENALTY_MIN_SCALE_M`], not a rounding staircase),
    /// as the local penalty.
    pub detail_threshold: f64,
}

impl Default for SurfaceConfig {
    /// ±4 cm band, 3 cm margins, every pixel, 1 cm knots, penalty 0.05 at a 1 mm noise
    /// scale and following the noise, two robust rounds (measured on ANNY backs: README,
    /// "The back as a surface"); frames with a residual scale above 5 mm refused.
    ///
    /// ```
    /// let c = backstroke_core::surface::SurfaceConfig::default();
    /// assert_eq!((c.band_m, c.max_noise_m), (0.04, 0.005));
    /// ```
    fn default() -> Self {
        Self {
            band_m: 0.04,
            margin_m: 0.03,
            stride_px: 1.0,
            knot_m: 0.01,
            penalty: 0.05,
            adaptive_penalty: true,
            local_penalty: true,
            robust_iterations: 2,
            depth_range: DepthRange::default(),
            min_points: 50,
            max_gap_m: 0.03,
            max_extrapolation_m: 0.01,
            end_margin_m: END_MARGIN_M,
            edge_margin_m: 0.015,
            max_noise_m: 0.005,
            detail_threshold: DEFAULT_DETAIL_THRESHOLD,
        }
    }
}

/// [`SurfaceConfig::detail_threshold`]'s default (measured on the population's drawn bodies:
/// README, "Detail where the knots cannot follow").
pub const DEFAULT_DETAIL_THRESHOLD: f64 = 40.0;

impl SurfaceConfig {
    /// Checks every field.
    pub fn validated(self) -> Result<Self> {
        let in_range = |name: &'static str, v: f64, lo: f64, hi: f64, reason: &'static str| {
            if v.is_finite() && v >= lo && v <= hi {
                Ok(v)
            } else {
                Err(Error::InvalidParameter {
                    name,
                    value: v,
                    reason,
                })
            }
        };
        in_range(
            "band_m",
            self.band_m,
            0.005,
            0.2,
            "must lie in [0.005, 0.2] m",
        )?;
        in_range(
            "margin_m",
            self.margin_m,
            0.0,
            0.2,
            "must lie in [0, 0.2] m",
        )?;
        in_range(
            "stride_px",
            self.stride_px,
            1.0,
            16.0,
            "must lie in [1, 16] px",
        )?;
        in_range(
            "knot_m",
            self.knot_m,
            0.005,
            0.2,
            "must lie in [0.005, 0.2] m",
        )?;
        in_range("penalty", self.penalty, 0.0, 1e6, "must lie in [0, 1e6]")?;
        if self.robust_iterations > 20 {
            return Err(Error::InvalidParameter {
                name: "robust_iterations",
                value: self.robust_iterations as f64,
                reason: "must be at most 20",
            });
        }
        if self.min_points < 10 || self.min_points > 1_000_000 {
            return Err(Error::InvalidParameter {
                name: "min_points",
                value: self.min_points as f64,
                reason: "must lie in [10, 1000000] for a surface",
            });
        }
        positive("max_gap_m", self.max_gap_m)?;
        non_negative("max_extrapolation_m", self.max_extrapolation_m)?;
        in_range(
            "end_margin_m",
            self.end_margin_m,
            0.0,
            0.1,
            "must lie in [0, 0.1] m",
        )?;
        in_range(
            "edge_margin_m",
            self.edge_margin_m,
            0.0,
            self.band_m,
            "must lie in [0, band_m] m",
        )?;
        non_negative("max_noise_m", self.max_noise_m)?;
        non_negative("detail_threshold", self.detail_threshold)?;
        self.depth_range.validated()?;
        Ok(self)
    }
}
