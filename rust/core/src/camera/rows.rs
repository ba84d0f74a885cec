//! The per-row kernel of the frame back-projection: `(x, y, z) = (ray_x·z, ray_y·z, z)` for every
//! pixel of a row, NaN where the depth is a hole or out of range.
//!
//! The work is store-bound (12 output bytes per 2 input bytes), so what matters is writing whole
//! vectors of interleaved `x y z x y z …` instead of one float at a time. Wheels are built for
//! baseline x86-64, so the AVX-512 and AVX2 versions are picked by run-time CPU detection; the
//! scalar version is the reference (the wide ones are bit-identical to it) and does the tails.

use std::mem::MaybeUninit;

#[cfg(target_arch = "x86_64")]
use std::arch::x86_64::*;

/// What one row needs besides its depth samples.
#[derive(Debug, Clone, Copy)]
pub(super) struct RowSpec<'a> {
    /// `(u - ppx) / fx` per column.
    pub ray_x: &'a [f32],
    /// `(v - ppy) / fy` of this row.
    pub ray_y: f32,
    /// Metres per sample unit (1 for metres).
    pub scale: f32,
    /// Nearest accepted depth (metres), raised to the smallest positive float so 0 is a hole.
    pub lo_m: f32,
    /// Farthest accepted depth (metres).
    pub hi_m: f32,
}

/// The instruction set a frame is written with. Only [`Kernel::detect`] (and, for tests,
/// [`Kernel::available`]) make one, so a wide kernel exists only where the CPU runs it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct Kernel(Isa);

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Isa {
    Scalar,
    #[cfg(target_arch = "x86_64")]
    Avx2,
    #[cfg(target_arch = "x86_64")]
    Avx512,
}

impl Kernel {
    /// The widest kernel this CPU runs.
    pub fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            if is_x86_feature_detected!("avx512f") {
                return Kernel(Isa::Avx512);
            }
            if is_x86_feature_detected!("avx2") {
                return Kernel(Isa::Avx2);
            }
        }
        Kernel(Isa::Scalar)
    }

    /// Every kernel this CPU runs (for tests comparing them).
    #[cfg(test)]
    pub fn available() -> Vec<Self> {
        let mut all = vec![Kernel(Isa::Scalar)];
        #[cfg(target_arch = "x86_64")]
        {
            if is_x86_feature_detected!("avx2") {
                all.push(Kernel(Isa::Avx2));
            }
            if is_x86_feature_detected!("avx512f") {
                all.push(Kernel(Isa::Avx512));
            }
        }
        all
    }

    /// Writes one row (`dst.len() == 3 * src.len() == 3 * spec.ray_x.len()`); returns whether
    /// the row holds an infinite depth (the row is written in full either way).
    pub fn write_row<T: DepthSample>(
        self,
        dst: &mut [MaybeUninit<f32>],
        src: &[T],
        spec: &RowSpec,
    ) -> bool {
        assert!(dst.len() == 3 * src.len() && src.len() == spec.ray_x.len());
        match self.0 {
            Isa::Scalar => row_scalar(dst, src, spec, 0),
            // SAFETY: a wide Isa is only made by detect()/available() after seeing the CPU
            // feature, and the lengths were checked above.
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => unsafe { row_avx2(dst, src, spec) },
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => unsafe { row_avx512(dst, src, spec) },
        }
    }
}

/// A depth sample the kernels read: raw `u16` units or `f32` metres.
pub(super) trait DepthSample: Copy {
    /// Depth in metres (raw 0 stays 0, which the range test then rejects).
    fn metres(self, scale: f32) -> f32;

    /// Eight depths in metres from `p`.
    ///
    /// # Safety
    /// AVX2 must be available and `p..p+8` readable.
    #[cfg(target_arch = "x86_64")]
    unsafe fn load8_m(p: *const Self, scale: __m256) -> __m256;

    /// Sixteen depths in metres from `p`.
    ///
    /// # Safety
    /// AVX-512F must be available and `p..p+16` readable.
    #[cfg(target_arch = "x86_64")]
    unsafe fn load16_m(p: *const Self, scale: __m512) -> __m512;
}

impl DepthSample for u16 {
    #[inline(always)]
    fn metres(self, scale: f32) -> f32 {
        self as f32 * scale
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    #[inline]
    unsafe fn load8_m(p: *const u16, scale: __m256) -> __m256 {
        let raw = _mm256_cvtepu16_epi32(_mm_loadu_si128(p as *const __m128i));
        _mm256_mul_ps(_mm256_cvtepi32_ps(raw), scale)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    #[inline]
    unsafe fn load16_m(p: *const u16, scale: __m512) -> __m512 {
        let raw = _mm512_cvtepu16_epi32(_mm256_loadu_si256(p as *const __m256i));
        _mm512_mul_ps(_mm512_cvtepi32_ps(raw), scale)
    }
}

impl DepthSample for f32 {
    #[inline(always)]
    fn metres(self, _scale: f32) -> f32 {
        self
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    #[inline]
    unsafe fn load8_m(p: *const f32, _scale: __m256) -> __m256 {
        _mm256_loadu_ps(p)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    #[inline]
    unsafe fn load16_m(p: *const f32, _scale: __m512) -> __m512 {
        _mm512_loadu_ps(p)
    }
}

/// Columns `from..` of a row, one pixel at a time.
fn row_scalar<T: DepthSample>(
    dst: &mut [MaybeUninit<f32>],
    src: &[T],
    spec: &RowSpec,
    from: usize,
) -> bool {
    let mut infinite = false;
    let pixels = src[from..].iter().zip(&spec.ray_x[from..]);
    for ((&d, &rx), px) in pixels.zip(dst[3 * from..].chunks_exact_mut(3)) {
        let z = d.metres(spec.scale);
        infinite |= z.is_infinite();
        // NaN fails both tests, and a NaN z carries into x and y.
        let z = if z >= spec.lo_m && z <= spec.hi_m {
            z
        } else {
            f32::NAN
        };
        px[0].write(rx * z);
        px[1].write(spec.ray_y * z);
        px[2].write(z);
    }
    infinite
}

/// Output float `k` of interleaved vector `j` (of `lanes` floats) is component `(lanes·j+k) % 3`
/// of pixel `(lanes·j+k) / 3`: the gather index and which component goes there.
#[cfg(target_arch = "x86_64")]
const fn interleave_pixel(lanes: usize, j: usize, k: usize) -> (usize, usize) {
    ((lanes * j + k) / 3, (lanes * j + k) % 3)
}

#[cfg(target_arch = "x86_64")]
const fn avx2_index(j: usize) -> [i32; 8] {
    let mut idx = [0; 8];
    let mut k = 0;
    while k < 8 {
        idx[k] = interleave_pixel(8, j, k).0 as i32;
        k += 1;
    }
    idx
}

#[cfg(target_arch = "x86_64")]
const fn avx2_mask(j: usize, component: usize) -> i32 {
    let mut mask = 0;
    let mut k = 0;
    while k < 8 {
        if interleave_pixel(8, j, k).1 == component {
            mask |= 1 << k;
        }
        k += 1;
    }
    mask
}

/// AVX2: eight pixels → three 8-float stores (each a gather of x, y, z by lane, then 2 blends).
///
/// # Safety
/// AVX2 must be available; lengths as [`Kernel::write_row`] checks.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn row_avx2<T: DepthSample>(
    dst: &mut [MaybeUninit<f32>],
    src: &[T],
    spec: &RowSpec,
) -> bool {
    let w = src.len();
    const IDX: [[i32; 8]; 3] = [avx2_index(0), avx2_index(1), avx2_index(2)];
    let idx = IDX.map(|i| _mm256_loadu_si256(i.as_ptr() as *const __m256i));
    let scale = _mm256_set1_ps(spec.scale);
    let (lo, hi) = (_mm256_set1_ps(spec.lo_m), _mm256_set1_ps(spec.hi_m));
    let (ray_y, nan) = (_mm256_set1_ps(spec.ray_y), _mm256_set1_ps(f32::NAN));
    let (magnitude_bits, inf) = (
        _mm256_castsi256_ps(_mm256_set1_epi32(i32::MAX)),
        _mm256_set1_ps(f32::INFINITY),
    );
    let mut infinite = _mm256_setzero_ps();
    let out = dst.as_mut_ptr() as *mut f32;
    let mut c = 0;
    while c + 8 <= w {
        let z = T::load8_m(src.as_ptr().add(c), scale);
        let magnitude = _mm256_and_ps(z, magnitude_bits);
        infinite = _mm256_or_ps(infinite, _mm256_cmp_ps::<_CMP_EQ_OQ>(magnitude, inf));
        let ok = _mm256_and_ps(
            _mm256_cmp_ps::<_CMP_GE_OQ>(z, lo),
            _mm256_cmp_ps::<_CMP_LE_OQ>(z, hi),
        );
        let z = _mm256_blendv_ps(nan, z, ok);
        let x = _mm256_mul_ps(_mm256_loadu_ps(spec.ray_x.as_ptr().add(c)), z);
        let y = _mm256_mul_ps(ray_y, z);
        macro_rules! store {
            ($j:literal) => {{
                let gx = _mm256_permutevar8x32_ps(x, idx[$j]);
                let gy = _mm256_permutevar8x32_ps(y, idx[$j]);
                let gz = _mm256_permutevar8x32_ps(z, idx[$j]);
                let v = _mm256_blend_ps::<{ avx2_mask($j, 1) }>(gx, gy);
                let v = _mm256_blend_ps::<{ avx2_mask($j, 2) }>(v, gz);
                _mm256_storeu_ps(out.add(3 * c + 8 * $j), v);
            }};
        }
        store!(0);
        store!(1);
        store!(2);
        c += 8;
    }
    let wide_inf = _mm256_movemask_ps(infinite) != 0;
    row_scalar(dst, src, spec, c) | wide_inf
}

/// Index vectors for `_mm512_permutex2var_ps`: first x/y (table 0..16 = x, 16..32 = y, z slots
/// filled with x as a placeholder), then that result with z (16..32 = z).
#[cfg(target_arch = "x86_64")]
const fn avx512_index(j: usize, with_z: bool) -> [i32; 16] {
    let mut idx = [0; 16];
    let mut k = 0;
    while k < 16 {
        let (p, comp) = interleave_pixel(16, j, k);
        idx[k] = match (with_z, comp) {
            (false, 1) => 16 + p as i32,
            (false, _) => p as i32,
            (true, 2) => 16 + p as i32,
            (true, _) => k as i32,
        };
        k += 1;
    }
    idx
}

/// AVX-512: sixteen pixels → three 16-float stores, each two two-table permutes.
///
/// # Safety
/// AVX-512F must be available; lengths as [`Kernel::write_row`] checks.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn row_avx512<T: DepthSample>(
    dst: &mut [MaybeUninit<f32>],
    src: &[T],
    spec: &RowSpec,
) -> bool {
    let w = src.len();
    // Constants, so the tables are built at compile time, not once per row.
    const XY: [[i32; 16]; 3] = [
        avx512_index(0, false),
        avx512_index(1, false),
        avx512_index(2, false),
    ];
    const XYZ: [[i32; 16]; 3] = [
        avx512_index(0, true),
        avx512_index(1, true),
        avx512_index(2, true),
    ];
    let load = |i: [i32; 16]| _mm512_loadu_si512(i.as_ptr() as *const __m512i);
    let (xy, xyz) = (XY.map(load), XYZ.map(load));
    let scale = _mm512_set1_ps(spec.scale);
    let (lo, hi) = (_mm512_set1_ps(spec.lo_m), _mm512_set1_ps(spec.hi_m));
    let (ray_y, nan) = (_mm512_set1_ps(spec.ray_y), _mm512_set1_ps(f32::NAN));
    let inf = _mm512_set1_ps(f32::INFINITY);
    let mut infinite: __mmask16 = 0;
    let out = dst.as_mut_ptr() as *mut f32;
    let mut c = 0;
    while c + 16 <= w {
        let z = T::load16_m(src.as_ptr().add(c), scale);
        infinite |= _mm512_cmp_ps_mask::<_CMP_EQ_OQ>(_mm512_abs_ps(z), inf);
        let ok = _mm512_cmp_ps_mask::<_CMP_GE_OQ>(z, lo) & _mm512_cmp_ps_mask::<_CMP_LE_OQ>(z, hi);
        let z = _mm512_mask_blend_ps(ok, nan, z);
        let x = _mm512_mul_ps(_mm512_loadu_ps(spec.ray_x.as_ptr().add(c)), z);
        let y = _mm512_mul_ps(ray_y, z);
        for j in 0..3 {
            let v = _mm512_permutex2var_ps(_mm512_permutex2var_ps(x, xy[j], y), xyz[j], z);
            _mm512_storeu_ps(out.add(3 * c + 16 * j), v);
        }
        c += 16;
    }
    row_scalar(dst, src, spec, c) | (infinite != 0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write_all<T: DepthSample>(kernel: Kernel, src: &[T], spec: &RowSpec) -> (Vec<u32>, bool) {
        let mut out = vec![MaybeUninit::new(-7.0f32); 3 * src.len()];
        let inf = kernel.write_row(&mut out, src, spec);
        // SAFETY: initialised above (and overwritten by the kernel).
        let bits = out
            .iter()
            .map(|v| unsafe { v.assume_init() }.to_bits())
            .collect();
        (bits, inf)
    }

    fn spec(ray_x: &[f32], scale: f32) -> RowSpec<'_> {
        RowSpec {
            ray_x,
            ray_y: -0.37,
            scale,
            lo_m: 0.1,
            hi_m: 3.0,
        }
    }

    /// Widths around every vector length, so the tails and full blocks both run.
    const WIDTHS: [usize; 9] = [1, 7, 8, 9, 15, 16, 17, 33, 851];

    #[test]
    fn wide_kernels_equal_the_scalar_one_bit_for_bit_on_raw_rows() {
        for w in WIDTHS {
            let ray_x: Vec<f32> = (0..w).map(|u| (u as f32 - 424.5) / 421.0).collect();
            // Holes (0), too near, too far, and valid depths in every lane position.
            let src: Vec<u16> = (0..w)
                .map(|u| [0, 50, 550, 3001, 1234, 65535][u % 6])
                .collect();
            let s = spec(&ray_x, 0.001);
            let reference = write_all(Kernel(Isa::Scalar), &src, &s);
            assert!(!reference.1);
            for k in Kernel::available() {
                assert_eq!(write_all(k, &src, &s), reference, "{k:?}, width {w}");
            }
        }
    }

    #[test]
    fn wide_kernels_equal_the_scalar_one_on_metres_and_all_report_infinity() {
        for w in WIDTHS {
            let ray_x: Vec<f32> = (0..w).map(|u| u as f32 * 0.01 - 1.0).collect();
            let values = [0.0, f32::NAN, 0.55, -0.4, 2.9, 3.5, 0.1, 1e-42];
            let src: Vec<f32> = (0..w).map(|u| values[u % values.len()]).collect();
            let s = spec(&ray_x, 1.0);
            let reference = write_all(Kernel(Isa::Scalar), &src, &s);
            for k in Kernel::available() {
                assert_eq!(write_all(k, &src, &s), reference, "{k:?}, width {w}");
            }
            for at in [0, w / 2, w - 1] {
                for bad in [f32::INFINITY, f32::NEG_INFINITY] {
                    let mut with_inf = src.clone();
                    with_inf[at] = bad;
                    for k in Kernel::available() {
                        assert!(write_all(k, &with_inf, &s).1, "{k:?}, width {w}, at {at}");
                    }
                }
            }
        }
    }
}
