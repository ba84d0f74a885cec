//! The one error type of the core. Every variant names what was wrong with typed fields,
//! so a caller (the CLI, the Python bindings) can say it in one line.

/// Which family an [`Error`] belongs to; the Python bindings map each family onto one
/// exception class of the `backstroke.BackstrokeError` hierarchy.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ErrorKind {
    /// The caller passed something malformed (shape, range, non-finite value).
    Input,
    /// The depth data do not support a trustworthy fit of the back.
    Fit,
    /// No joint configuration, or no continuous joint path, reaches the poses.
    Kinematics,
    /// A motion would come too close to the person, or breaks a safety limit.
    Safety,
}

/// Everything that can go wrong in the core.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// An array has the wrong shape.
    #[error("{what}: expected shape {expected}, got {got}")]
    Shape {
        /// Which argument.
        what: &'static str,
        /// The shape that was expected, e.g. `(H, W)`.
        expected: String,
        /// The shape that was passed.
        got: String,
    },
    /// A scalar parameter is outside its valid range.
    #[error("{name} = {} is invalid: {reason}", Num(*.value))]
    InvalidParameter {
        /// Name of the parameter, with its unit suffix.
        name: &'static str,
        /// The value passed.
        value: f64,
        /// What the valid range is.
        reason: &'static str,
    },
    /// A depth frame holds a non-finite value other than NaN (NaN is a hole).
    #[error("{what} holds a non-finite value ({}) at row {row}, column {col}; NaN and 0 mark holes, ±inf is not allowed", Num(*.value))]
    NonFinite {
        /// Which argument.
        what: &'static str,
        /// Image row of the first bad value.
        row: usize,
        /// Image column of the first bad value.
        col: usize,
        /// The value.
        value: f64,
    },
    /// A pixel lies outside the image.
    #[error("{which} pixel ({}, {}) lies outside the {width}x{height} image", Num(*.u), Num(*.v))]
    PixelOutside {
        /// `start` or `end`.
        which: &'static str,
        /// Column (pixels).
        u: f64,
        /// Row (pixels).
        v: f64,
        /// Image width (pixels).
        width: usize,
        /// Image height (pixels).
        height: usize,
    },
    /// A via pixel of a curved path lies outside the image.
    #[error("via pixel {index} ({u}, {v}) lies outside the {width}x{height} image")]
    ViaOutside {
        /// Index of the via pixel (0-based, in the order given).
        index: usize,
        /// Column (pixels).
        u: f64,
        /// Row (pixels).
        v: f64,
        /// Image width (pixels).
        width: usize,
        /// Image height (pixels).
        height: usize,
    },
    /// Two consecutive pixels of a path (start, vias, end) are (nearly) the same.
    #[error("path pixels {index} and {} are {distance_px:.2} px apart; consecutive path pixels need at least {min_px} px", .index + 1)]
    PathPixelsTooClose {
        /// Index of the first of the two (0 = start).
        index: usize,
        /// Their distance (pixels).
        distance_px: f64,
        /// The minimum accepted.
        min_px: f64,
    },
    /// A path through via pixels ends where it starts: the stroke's start → end axis (of
    /// `s_m` and the eq. 1 tilt) would be undefined.
    #[error("start and end pixels are {distance_px:.2} px apart; a path through via pixels must end at least {min_px} px from its start (a closed loop has no start → end axis)")]
    ClosedPath {
        /// Distance between start and end (pixels).
        distance_px: f64,
        /// The minimum accepted.
        min_px: f64,
    },
    /// The path turns more tightly on the back than the pad can follow (a via that doubles
    /// back, a zigzag): the tool would spin about its axis on the skin.
    #[error("the path turns with a radius of {radius_m:.4} m at {arc_m:.4} m along it (the tool would spin {angle_deg:.0}° about its axis within {step_m:.4} m); the pad follows turns of at least {min_radius_m} m radius — space out or smooth the via pixels")]
    SharpTurn {
        /// Distance along the path where it happens (metres on the back).
        arc_m: f64,
        /// Radius of the turn there (metres).
        radius_m: f64,
        /// How far the tool spins about its axis over the step (degrees).
        angle_deg: f64,
        /// The step (metres of arc length).
        step_m: f64,
        /// The smallest radius accepted (metres).
        min_radius_m: f64,
    },
    /// The surface around the path would need more B-spline coefficients than a plan may
    /// solve for (a path looping over most of the image, a tiny `knot_m`).
    #[error("the surface around the path spans {width_m:.3} m x {height_m:.3} m: {coefficients} B-spline coefficients at knot_m = {knot_m} m, more than {max}; shorten the path, keep it on the back or use wider knots")]
    SurfaceTooLarge {
        /// Extent along the path's chord (metres).
        width_m: f64,
        /// Extent across it (metres).
        height_m: f64,
        /// Coefficients the fit would solve for.
        coefficients: usize,
        /// Knot spacing (metres).
        knot_m: f64,
        /// The most accepted.
        max: usize,
    },
    /// The band or margin around the path, in pixels at the path's depth, would reach past
    /// the whole image: the intrinsics' focal length is not in pixels, or the depth's unit is
    /// off (a lattice that size once asked for hundreds of gigabytes).
    #[error("the surface's {what} of {length_m} m is {length_px:.0} px at the path's depth ({depth_m:.3} m, fx/fy {focal_px:.0} px), more than the image's {diagonal_px:.0} px diagonal — check that the intrinsics' fx/fy are in pixels and the depth's unit")]
    BandBeyondImage {
        /// `band_m` (half-width across the path) or `margin_m` (beyond each end).
        what: &'static str,
        /// Its length on the back (metres).
        length_m: f64,
        /// That length in pixels at the path's median depth.
        length_px: f64,
        /// The path's median depth (metres).
        depth_m: f64,
        /// Mean of fx and fy (pixels).
        focal_px: f64,
        /// The image's diagonal (pixels).
        diagonal_px: f64,
    },
    /// The path's viewing rays leave the fitted surface (the path runs off the back).
    #[error("the path leaves the fitted back at {arc_m:.4} m along it: the viewing ray of pixel ({u:.1}, {v:.1}) does not meet the surface; keep the path on the back")]
    OffSurface {
        /// Distance along the path where it happens (metres on the back).
        arc_m: f64,
        /// Column (pixels).
        u: f64,
        /// Row (pixels).
        v: f64,
    },
    /// The back bends more tightly along the path than the pad can follow (a fold or crease).
    #[error("the back bends too tightly for the pad {arc_m:.3} m along the path: its normal turns {turn_deg:.1}° within {window_mm:.0} mm (a {radius_cm:.1} cm bend; the pad follows {min_radius_cm:.1} cm and wider) — a fold or crease of the skin; refusing this path")]
    TightBend {
        /// Where along the path the tightest bend starts (metres on the back).
        arc_m: f64,
        /// How far the tool normal turns there (degrees).
        turn_deg: f64,
        /// Over what length of path (millimetres).
        window_mm: f64,
        /// The bend's radius, window / turn (centimetres).
        radius_cm: f64,
        /// The tightest bend accepted (centimetres).
        min_radius_cm: f64,
    },
    /// The skin beside the path lies at another angle than the tool would be held (a fold or
    /// crease beside the path, parallel to it, that the pad would rest across).
    #[error("the skin beside the path folds {arc_m:.3} m along it: its normal turns {turn_deg:.1}° within {window_mm:.0} mm across the path, and the skin {offset_mm:.0} mm to either side lies {tilt_deg:.1}° off the tool's normal (at most {max_tilt_deg:.0}°) — a fold or crease of the skin the pad would rest across; refusing this path")]
    CreaseBeside {
        /// Where along the path (metres on the back).
        arc_m: f64,
        /// How far the skin's normal turns across the path there (degrees).
        turn_deg: f64,
        /// Over what width across the path (millimetres).
        window_mm: f64,
        /// The angle between the tool's normal and the skin's mean plane there (degrees).
        tilt_deg: f64,
        /// How far to either side of the path the skin's planes were taken (millimetres).
        offset_mm: f64,
        /// The largest angle accepted (degrees).
        max_tilt_deg: f64,
    },
    /// Start and end pixels are (nearly) the same.
    #[error(
        "start and end pixels are {length_px:.2} px apart; a stroke needs at least {min_px} px"
    )]
    DegenerateSegment {
        /// Distance between start and end (pixels).
        length_px: f64,
        /// The minimum accepted.
        min_px: f64,
    },
    /// Too few valid depth samples on the segment.
    #[error("only {valid} valid depth samples on the stroke segment ({total} sampled); at least {required} are needed")]
    TooFewPoints {
        /// Samples with a valid depth.
        valid: usize,
        /// Samples taken.
        total: usize,
        /// Minimum required.
        required: usize,
    },
    /// The depth along the path reads, but outside the accepted range. When the readings
    /// are no metric depth a camera gives (`unit`: beyond [`PLAUSIBLE_DEPTH_M`]), the frame's
    /// unit is wrong (millimetres in a float frame, a wrong `depth_scale`): an input error;
    /// otherwise the path is not on a surface within the range: a fit error.
    #[error("only {valid} valid depth samples along the path ({sampled} sampled): {outside} read {side} than the accepted [{}, {}] m (median {median_m:.3} m) — {hint}", Num(*.min_m), Num(*.max_m))]
    DepthOutOfRange {
        /// Pixels sampled along the path.
        sampled: usize,
        /// Of them, readings within the range.
        valid: usize,
        /// Of them, readings outside the range on the `side` the median lies.
        outside: usize,
        /// `"farther"` or `"nearer"`.
        side: &'static str,
        /// Median of the out-of-range readings (metres, as the frame's unit was taken).
        median_m: f64,
        /// Nearest depth accepted (metres).
        min_m: f64,
        /// Farthest depth accepted (metres).
        max_m: f64,
        /// The readings are no metric depth (the frame's unit).
        unit: bool,
        /// What to check.
        hint: &'static str,
    },
    /// No pixel of the frame holds a depth reading (every one a hole): the wrong stream, the
    /// depth lost in a conversion (metres cast to integers, a zero scale), or the lens
    /// covered. A fit error, as holes on the path are (a real camera gives such frames: the
    /// arm or a hand in front of the lens), with what to check.
    #[error("the depth frame holds no depth at all: all {rows}x{cols} pixels are {holes} (no depth) — {hint}")]
    NoDepth {
        /// Rows of the frame.
        rows: usize,
        /// Columns of the frame.
        cols: usize,
        /// What its pixels hold (`"0"`, or `"0, NaN or negative"` in a float frame).
        holes: &'static str,
        /// What to check.
        hint: &'static str,
    },
    /// Along a stretch of the path the back ends (or something lies on it) nearer than
    /// `edge_margin_m` to one side: the pad would overhang the body's edge.
    #[error("for {length_m:.3} m from {at_m:.3} m along the path the back ends within {edge_margin_m} m of it on the image's {towards} side (no inlier depth farther out): the pad would overhang the back's edge, or touch what lies there — move the path farther onto the back")]
    NearEdge {
        /// Where the stretch begins (metres along the path from its start pixel).
        at_m: f64,
        /// How long it is (metres).
        length_m: f64,
        /// The support required on each side (metres).
        edge_margin_m: f64,
        /// The image direction of the missing side: `left`, `right`, `top` or `bottom`.
        towards: &'static str,
    },
    /// An end of the path lies on the back's edge (or the image's border, or before a hole in
    /// the depth), or past it: inlier depth goes on beyond it, unbroken, for less than
    /// `end_margin_m`, the pad's radius (by default at least 5 mm) the tool's normal there is
    /// averaged over.
    #[error("{}", end_at_edge(.which, *.beyond_m, *.end_margin_m, .edge))]
    EndAtEdge {
        /// `start` or `end`.
        which: &'static str,
        /// How far inlier depth goes on, unbroken, beyond that end of the path (metres);
        /// negative: how far the end itself lies past the data.
        beyond_m: f64,
        /// The support required beyond each end (metres): `SurfaceConfig::end_margin_m`, as
        /// far as the lattice's `margin_m` reaches.
        end_margin_m: f64,
        /// What ends the data there: [`END_AT_BACKS_EDGE`], [`END_AT_IMAGE_BORDER`] or
        /// [`END_AT_HOLE`] (no depth there, the back seen again close beyond it).
        edge: &'static str,
    },
    /// The arm itself hides the back around the path from the camera: the band's pixels there
    /// are the arm's own (the self-filter's veto), so the back's shape and edge are unseen.
    #[error("the arm hides the back from the camera for {length_m:.3} m from {at_m:.3} m along the path, {where_} ({share_pct:.0} % of the band's pixels there are the arm's own, by the self-filter): the camera cannot see the back there — move the arm out of the view, or the path")]
    ArmInView {
        /// Where the stretch begins (metres along the path from its start pixel).
        at_m: f64,
        /// How long it is (metres).
        length_m: f64,
        /// Where: `on the path`, or `on the image's left side of it` (right, top, bottom).
        where_: String,
        /// Share of the stretch's band pixels (on that side) the self-filter vetoed (%).
        share_pct: f64,
    },
    /// The depth around the path is far noisier than a depth camera's stereo noise.
    #[error("the depth around the path is too noisy to trust the back's shape: the surface fit's residual scale is {:.1} mm (at most {:.1} mm; one D435 frame reads about 1 mm at 0.55 m), the path's median depth {depth_m:.2} m — is the path on the back, not on what lies behind it? Else check the camera's view (sunlight, distance, exposure) or average frames", scale_m * 1e3, max_noise_m * 1e3)]
    TooNoisy {
        /// The fit's residual scale (MAD, metres).
        scale_m: f64,
        /// The largest accepted (metres).
        max_noise_m: f64,
        /// The median depth along the path (metres).
        depth_m: f64,
    },
    /// A run of the stroke without depth data is longer than allowed.
    #[error("the profile has a {gap_m:.4} m stretch without depth data (allowed: {max_gap_m:.4} m); the fit would guess the back there")]
    DataGap {
        /// Longest stretch without data (metres along the stroke).
        gap_m: f64,
        /// Allowed maximum (metres).
        max_gap_m: f64,
    },
    /// An end of the stroke lies beyond the data by more than the allowed gap.
    #[error("the stroke's {which} lies {beyond_m:.4} m beyond the last valid depth sample of the back (allowed: {max_gap_m:.4} m); the fit would be extrapolated — move the {which} pixel onto the back")]
    Extrapolation {
        /// `start` or `end`.
        which: &'static str,
        /// Distance from the last data point to the stroke end (metres).
        beyond_m: f64,
        /// Allowed maximum (metres).
        max_gap_m: f64,
    },
    /// The least-squares problem is degenerate or the fitted curve is unusable.
    #[error("degenerate fit: {reason}")]
    DegenerateFit {
        /// Why.
        reason: String,
    },
    /// A pose has no inverse-kinematics solution at all.
    #[error("waypoint {index}: pose is out of reach of the arm ({reason})")]
    Unreachable {
        /// Index of the waypoint (0 for a single pose).
        index: usize,
        /// What failed.
        reason: String,
    },
    /// All solutions of a pose break a joint limit.
    #[error("waypoint {index}: every solution breaks a joint limit (joint {joint}: {position:.4} rad outside [{min:.4}, {max:.4}])")]
    JointLimit {
        /// Index of the waypoint.
        index: usize,
        /// Joint index, 0-based (0 = base).
        joint: usize,
        /// The offending position (rad).
        position: f64,
        /// Lower limit (rad).
        min: f64,
        /// Upper limit (rad).
        max: f64,
    },
    /// The path would need a joint to jump between consecutive waypoints.
    #[error("waypoint {index}: joint {joint} would jump {step_rad:.4} rad from the previous waypoint (allowed: {max_step_rad:.4} rad); no continuous solution")]
    Jump {
        /// Index of the waypoint.
        index: usize,
        /// Joint index, 0-based.
        joint: usize,
        /// Needed step (rad).
        step_rad: f64,
        /// Allowed step (rad).
        max_step_rad: f64,
    },
    /// The path crosses (or grazes) a singular configuration, where staying on one branch
    /// would need a joint to jump.
    #[error("waypoint {index}: the path passes the {which} singularity ({measure_name} = {measure:.2e}); joint {joint} would jump {step_rad:.4} rad (allowed: {max_step_rad:.4} rad)")]
    Singularity {
        /// Index of the waypoint.
        index: usize,
        /// `wrist`, `elbow` or `shoulder`.
        which: &'static str,
        /// What `measure` is, e.g. `|sin q5|`.
        measure_name: &'static str,
        /// Distance from the singularity (0 = singular).
        measure: f64,
        /// Joint index, 0-based, that would jump.
        joint: usize,
        /// Needed step (rad).
        step_rad: f64,
        /// Allowed step (rad).
        max_step_rad: f64,
    },
    /// A pose (a kinematics target, a TCP, or one link's pose along a motion) is not a rigid
    /// transform, as [`crate::frames::rigidity_violation`] finds.
    #[error("{what}[{}] is not a rigid transform: {reason} (deviation {deviation:.3e})", entry(*.index, *.link))]
    NotRigid {
        /// Which argument, e.g. `poses` or `link_poses`.
        what: &'static str,
        /// Index of the pose, or of the configuration along the motion for link poses
        /// (0 for a single one).
        index: usize,
        /// Index of the link within the configuration, for link poses.
        link: Option<usize>,
        /// What is wrong with it.
        reason: &'static str,
        /// How far off it is (NaN for non-finite entries).
        deviation: f64,
    },
    /// A joint configuration holds a non-finite angle.
    #[error("configuration {index}: joint {joint} = {} rad is not finite or beyond ±{} rad", Num(*.value), MAX_ANGLE_RAD)]
    NonFiniteJoint {
        /// Index of the configuration (0 for a single one).
        index: usize,
        /// Joint index, 0-based.
        joint: usize,
        /// The value.
        value: f64,
    },
    /// A coordinate (a point, a vertex, a pose's translation) that is not finite or lies
    /// absurdly far from the robot base: beyond [`MAX_COORDINATE_M`] no geometry the robot
    /// meets is meant, and the geometric queries would lose their precision (a point 1e17 m
    /// away comes out "inside" a body).
    #[error("{what}[{}] holds the coordinate {} m; coordinates must be finite and within ±{} m of the robot base", entry(*.index, *.link), Num(*.value), MAX_COORDINATE_M)]
    Coordinate {
        /// Which argument, e.g. `points` or `vertices`.
        what: &'static str,
        /// Index of the point (or of the configuration, for link poses).
        index: usize,
        /// Index of the link within the configuration, for link poses.
        link: Option<usize>,
        /// The offending coordinate (m).
        value: f64,
    },
    /// A robot model description is not a supported UR-type arm.
    #[error("robot model: {reason}")]
    RobotModel {
        /// Why.
        reason: String,
    },
    /// A motion comes closer to the body than allowed.
    #[error("{what} comes {distance_m:.4} m from the body at sample {index} (clearance required: {clearance_m:.4} m)")]
    Clearance {
        /// Which part of the arm.
        what: String,
        /// Index of the configuration along the motion.
        index: usize,
        /// Its distance to the body (metres; negative inside).
        distance_m: f64,
        /// Required clearance (metres).
        clearance_m: f64,
    },
    /// A body mesh cannot serve for clearance queries (inside and outside must be defined).
    #[error("body mesh: {reason}")]
    BodyMesh {
        /// What is wrong with it.
        reason: String,
    },
    /// An arm shape is malformed or names a link that does not exist.
    #[error("arm shape {index} ({name:?}): {reason}")]
    ArmShape {
        /// Index of the shape in the list.
        index: usize,
        /// Its name.
        name: String,
        /// What is wrong with it.
        reason: String,
    },
}

impl Error {
    /// The family this error belongs to.
    pub fn kind(&self) -> ErrorKind {
        match self {
            Error::Shape { .. }
            | Error::InvalidParameter { .. }
            | Error::NonFinite { .. }
            | Error::PixelOutside { .. }
            | Error::DegenerateSegment { .. }
            | Error::ViaOutside { .. }
            | Error::PathPixelsTooClose { .. }
            | Error::ClosedPath { .. }
            | Error::SharpTurn { .. }
            | Error::SurfaceTooLarge { .. }
            | Error::BandBeyondImage { .. }
            | Error::RobotModel { .. }
            | Error::BodyMesh { .. }
            | Error::ArmShape { .. }
            | Error::NotRigid { .. }
            | Error::NonFiniteJoint { .. }
            | Error::Coordinate { .. }
            | Error::DepthOutOfRange { unit: true, .. } => ErrorKind::Input,
            Error::TooFewPoints { .. }
            | Error::DataGap { .. }
            | Error::Extrapolation { .. }
            | Error::DegenerateFit { .. }
            | Error::OffSurface { .. }
            | Error::TightBend { .. }
            | Error::CreaseBeside { .. }
            | Error::NearEdge { .. }
            | Error::EndAtEdge { .. }
            | Error::ArmInView { .. }
            | Error::TooNoisy { .. }
            | Error::NoDepth { .. }
            | Error::DepthOutOfRange { unit: false, .. } => ErrorKind::Fit,
            Error::Unreachable { .. }
            | Error::JointLimit { .. }
            | Error::Jump { .. }
            | Error::Singularity { .. } => ErrorKind::Kinematics,
            Error::Clearance { .. } => ErrorKind::Safety,
        }
    }
}

/// `index` or `index, link`: where in an array of poses a [`Error::NotRigid`] entry is.
fn entry(index: usize, link: Option<usize>) -> String {
    match link {
        Some(link) => format!("{index}, {link}"),
        None => index.to_string(),
    }
}

/// A number as people read it in a message: plain decimals in the everyday range, scientific
/// notation outside it (Rust's `{}` writes 1e300 as 301 digits).
#[derive(Debug, Clone, Copy)]
pub struct Num(pub f64);

impl std::fmt::Display for Num {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let v = self.0;
        if !v.is_finite() || v == 0.0 || (1e-4..1e7).contains(&v.abs()) {
            write!(f, "{v}")
        } else {
            write!(f, "{v:e}")
        }
    }
}

/// Depths (metres) a depth camera can report: readings outside are no metric depth (a frame
/// in millimetres reads hundreds of "metres", a `depth_scale` ten times too small centimetres).
pub const PLAUSIBLE_DEPTH_M: std::ops::RangeInclusive<f64> = 0.03..=30.0;

/// Result with the core's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;

/// [`Error::EndAtEdge`]'s message.
fn end_at_edge(which: &str, beyond_m: f64, end_margin_m: f64, edge: &str) -> String {
    let margin = format!(
        "the back must go on {end_margin_m} m past each end: the pad's radius, and {} m at least by default",
        crate::surface::END_MARGIN_M
    );
    if edge == END_AT_HOLE {
        let place = if beyond_m > 0.0 {
            format!("{beyond_m:.3} m before a hole in the depth")
        } else if beyond_m == 0.0 {
            "at the edge of a hole in the depth".to_string()
        } else {
            "in a hole in the depth".to_string()
        };
        return format!(
            "the stroke's {which} lies {place} (the back is seen again beyond the hole; {margin}): the tool's normal there would rest on the fit across the hole — move the {which} pixel off the hole, or average more frames to fill it"
        );
    }
    let place = if beyond_m > 0.0 {
        format!("on {edge}: the back goes on only {beyond_m:.3} m beyond it")
    } else if beyond_m < 0.0 {
        format!("{:.3} m past {edge}", -beyond_m)
    } else {
        format!("on {edge}")
    };
    format!(
        "the stroke's {which} lies {place} (no unbroken inlier depth farther out; {margin}): the tool's normal there would reach past what the camera sees — move the {which} pixel farther onto the back"
    )
}

/// [`Error::EndAtEdge`]'s `edge` where the back itself ends.
pub const END_AT_BACKS_EDGE: &str = "the back's edge";
/// [`Error::EndAtEdge`]'s `edge` where the image ends.
pub const END_AT_IMAGE_BORDER: &str = "the image's border";
/// [`Error::EndAtEdge`]'s `edge` for a hole in the depth just past an end (no depth at all,
/// the back seen again close beyond it).
pub const END_AT_HOLE: &str = "a hole in the depth";

pub use crate::checks::{coordinates, joint_angles, within, MAX_ANGLE_RAD, MAX_COORDINATE_M};
pub(crate) use crate::checks::{non_negative, positive};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn huge_values_print_short() {
        let e = Error::InvalidParameter {
            name: "step_m",
            value: 1e300,
            reason: "must be small",
        };
        assert_eq!(e.to_string(), "step_m = 1e300 is invalid: must be small");
        assert_eq!(Num(0.25).to_string(), "0.25");
        assert_eq!(Num(-3e-9).to_string(), "-3e-9");
        assert_eq!(Num(f64::NAN).to_string(), "NaN");
    }
}
