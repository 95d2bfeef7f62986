//! Fourier-domain machinery: cached 2-D real FFT plans, windows, labels, correlation,
//! ridge-regression correlation filters, response peaks with sub-cell refinement, confidences.
//!
//! Spectra of an `h × w` real map are stored **transposed**: `kw = w/2 + 1` rows of `h` complex
//! values (`spec[k·h + i]` is frequency `(i, k)`), so that the column transforms run on contiguous
//! memory. Element-wise operations do not care; only [`Fft2`] reads the layout.

use std::sync::Arc;

use rustfft::num_complex::Complex32;
use rustfft::{Fft, FftPlanner};

pub use rustfft::num_complex::Complex32 as C32;

/// The smallest `m ≥ n` whose only prime factors are 2 and 3 (`n = 0` gives 1).
pub fn smooth_size(n: usize) -> usize {
    let mut m = n.max(1);
    loop {
        let mut r = m;
        while r.is_multiple_of(2) {
            r /= 2;
        }
        while r.is_multiple_of(3) {
            r /= 3;
        }
        if r == 1 {
            return m;
        }
        m += 1;
    }
}

/// A 2-D real FFT of a fixed size with its plans and scratch, made once and reused every frame.
///
/// Rows are transformed two at a time as one complex signal (`z = a + i·b`, batched in one call to
/// the row plan) and separated by the symmetry of real spectra,
/// `A_k = (Z_k + conj Z_{w−k}) / 2`, `B_k = (Z_k − conj Z_{w−k}) / 2i`; the inverse packs two half
/// spectra the same way.
pub struct Fft2 {
    h: usize,
    w: usize,
    kw: usize,
    row_fwd: Arc<dyn Fft<f32>>,
    row_inv: Arc<dyn Fft<f32>>,
    col_fwd: Arc<dyn Fft<f32>>,
    col_inv: Arc<dyn Fft<f32>>,
    /// Row pairs as complex signals, `⌈h/2⌉ × w`.
    rows: Vec<Complex32>,
    scratch: Vec<Complex32>,
}

impl Fft2 {
    /// Plans the transforms of an `h × w` real map (both at least 1).
    pub fn new(h: usize, w: usize) -> Self {
        let (h, w) = (h.max(1), w.max(1));
        let mut planner = FftPlanner::<f32>::new();
        let (row_fwd, row_inv) = (planner.plan_fft_forward(w), planner.plan_fft_inverse(w));
        let (col_fwd, col_inv) = (planner.plan_fft_forward(h), planner.plan_fft_inverse(h));
        let scratch = [&row_fwd, &row_inv, &col_fwd, &col_inv]
            .iter()
            .map(|p| p.get_inplace_scratch_len())
            .max()
            .unwrap_or(0);
        Self {
            h,
            w,
            kw: w / 2 + 1,
            rows: vec![Complex32::default(); h.div_ceil(2) * w],
            scratch: vec![Complex32::default(); scratch],
            row_fwd,
            row_inv,
            col_fwd,
            col_inv,
        }
    }

    /// Map height.
    pub fn height(&self) -> usize {
        self.h
    }

    /// Map width.
    pub fn width(&self) -> usize {
        self.w
    }

    /// Number of complex values in one spectrum (`h · (w/2 + 1)`).
    pub fn spectrum_len(&self) -> usize {
        self.h * self.kw
    }

    /// Forward transform of a row-major `h × w` map into a (transposed) spectrum.
    pub fn forward(&mut self, input: &[f32], spec: &mut [Complex32]) {
        let (h, w, kw) = (self.h, self.w, self.kw);
        debug_assert!(input.len() >= h * w && spec.len() >= h * kw);
        for (p, z) in self.rows.chunks_exact_mut(w).enumerate() {
            let a = &input[2 * p * w..(2 * p + 1) * w];
            match (2 * p + 1 < h).then(|| &input[(2 * p + 1) * w..(2 * p + 2) * w]) {
                Some(b) => {
                    for ((z, &a), &b) in z.iter_mut().zip(a).zip(b) {
                        *z = Complex32::new(a, b);
                    }
                }
                None => {
                    for (z, &a) in z.iter_mut().zip(a) {
                        *z = Complex32::new(a, 0.0);
                    }
                }
            }
        }
        self.row_fwd
            .process_with_scratch(&mut self.rows, &mut self.scratch);
        for (p, z) in self.rows.chunks_exact(w).enumerate() {
            let (i, second) = (2 * p, 2 * p + 1 < h);
            for k in 0..kw {
                let (zk, zc) = (z[k], z[(w - k) % w].conj());
                let (s, d) = (zk + zc, zk - zc);
                spec[k * h + i] = Complex32::new(0.5 * s.re, 0.5 * s.im);
                if second {
                    spec[k * h + i + 1] = Complex32::new(0.5 * d.im, -0.5 * d.re);
                }
            }
        }
        self.col_fwd
            .process_with_scratch(&mut spec[..h * kw], &mut self.scratch);
    }

    /// Inverse transform (normalised, so `inverse(forward(x)) = x`). `spec` is used as scratch.
    pub fn inverse(&mut self, spec: &mut [Complex32], out: &mut [f32]) {
        let (h, w, kw) = (self.h, self.w, self.kw);
        debug_assert!(out.len() >= h * w && spec.len() >= h * kw);
        self.col_inv
            .process_with_scratch(&mut spec[..h * kw], &mut self.scratch);
        // A real signal has real DC and Nyquist terms; drop the rounding residue.
        let real_bin = |k: usize| k == 0 || (w % 2 == 0 && k == kw - 1);
        for (p, z) in self.rows.chunks_exact_mut(w).enumerate() {
            let (i, second) = (2 * p, 2 * p + 1 < h);
            for k in 0..kw {
                let mut a = spec[k * h + i];
                let mut b = if second {
                    spec[k * h + i + 1]
                } else {
                    Complex32::default()
                };
                if real_bin(k) {
                    (a.im, b.im) = (0.0, 0.0);
                }
                // Z_k = A_k + i·B_k, and Z_{w−k} = conj(A_k) + i·conj(B_k).
                z[k] = Complex32::new(a.re - b.im, a.im + b.re);
                if k > 0 && w - k >= kw {
                    z[w - k] = Complex32::new(a.re + b.im, b.re - a.im);
                }
            }
        }
        self.row_inv
            .process_with_scratch(&mut self.rows, &mut self.scratch);
        let norm = 1.0 / (h * w) as f32;
        for (p, z) in self.rows.chunks_exact(w).enumerate() {
            let i = 2 * p;
            for (o, v) in out[i * w..(i + 1) * w].iter_mut().zip(z) {
                *o = v.re * norm;
            }
            if i + 1 < h {
                for (o, v) in out[(i + 1) * w..(i + 2) * w].iter_mut().zip(z) {
                    *o = v.im * norm;
                }
            }
        }
    }
}

/// Symmetric Hann window of length `n`, zero at both ends (`n ≤ 2` gives ones).
pub fn hann(n: usize) -> Vec<f32> {
    if n <= 2 {
        return vec![1.0; n];
    }
    (0..n)
        .map(|i| {
            (0.5 - 0.5 * (2.0 * std::f64::consts::PI * i as f64 / (n - 1) as f64).cos()) as f32
        })
        .collect()
}

/// Row-major `h × w` 2-D Hann window (outer product).
pub fn hann2(h: usize, w: usize) -> Vec<f32> {
    let (wy, wx) = (hann(h), hann(w));
    wy.iter()
        .flat_map(|a| wx.iter().map(move |b| a * b))
        .collect()
}

/// Row-major `h × w` Gaussian label `exp(-(dy² + dx²) / (2σ²))` peaked at the origin (index 0),
/// with wrapped (circular) distances.
pub fn gaussian_label(h: usize, w: usize, sigma: f64) -> Vec<f32> {
    let s2 = 2.0 * sigma.max(1e-6).powi(2);
    let wrapd = |i: usize, n: usize| {
        let d = i as f64;
        if i > n / 2 { d - n as f64 } else { d }
    };
    let mut out = Vec::with_capacity(h * w);
    for i in 0..h {
        let dy = wrapd(i, h);
        for j in 0..w {
            let dx = wrapd(j, w);
            out.push((-(dy * dy + dx * dx) / s2).exp() as f32);
        }
    }
    out
}

/// Writes the spectrum `spec` in split layout into `out` (`2 · spec.len()` values: the real parts
/// of the bins, then their imaginary parts), the layout [`add_cross`] reads.
pub fn split_into(spec: &[Complex32], out: &mut [f32]) {
    let (re, im) = out.split_at_mut(spec.len().min(out.len()));
    for ((r, i), v) in re.iter_mut().zip(im.iter_mut()).zip(spec) {
        (*r, *i) = (v.re, v.im);
    }
}

/// The inverse of [`split_into`]: the bins of a spectrum in split layout (`2 · out.len()` values)
/// as complex numbers.
pub fn join_into(split: &[f32], out: &mut [Complex32]) {
    let (re, im) = split.split_at(out.len().min(split.len()));
    for ((o, &r), &i) in out.iter_mut().zip(re).zip(im) {
        *o = Complex32::new(r, i);
    }
}

/// `acc += conj(a) · b` element-wise on spectra in split layout (`(re, im)` slices of one
/// length): one channel of a multi-channel cross-correlation `r(τ) = Σ_c Σ_n a_c(n) · b_c(n + τ)`
/// in the Fourier domain. The values are those of the complex product, bit for bit
/// (`re += ar·br + ai·bi`, `im += ar·bi − ai·br`); the split layout lets the loop vectorise
/// without shuffles.
pub fn add_cross(a: (&[f32], &[f32]), b: (&[f32], &[f32]), acc: (&mut [f32], &mut [f32])) {
    let n = acc.0.len().min(acc.1.len());
    let (ar, ai, br, bi) = (&a.0[..n], &a.1[..n], &b.0[..n], &b.1[..n]);
    let (or, oi) = (&mut acc.0[..n], &mut acc.1[..n]);
    for i in 0..n {
        or[i] += ar[i] * br[i] + ai[i] * bi[i];
        oi[i] += ar[i] * bi[i] - ai[i] * br[i];
    }
}

/// `acc += a · b` element-wise.
pub fn add_product(a: &[Complex32], b: &[Complex32], acc: &mut [Complex32]) {
    for ((o, x), y) in acc.iter_mut().zip(a).zip(b) {
        *o += x * y;
    }
}

/// Fills `ramp` (a spectrum of an `h × w` map, layout of [`Fft2::forward`]) with the phase factors
/// that move a map's content by `(dy, dx)` (circularly, sub-cell) when multiplied into its spectrum.
pub fn shift_ramp(h: usize, w: usize, dy: f64, dx: f64, ramp: &mut [Complex32]) {
    let kw = w / 2 + 1;
    let tau = std::f64::consts::TAU;
    for k in 0..kw {
        let px = -tau * k as f64 * dx / w as f64;
        for u in 0..h {
            let fu = if u <= h / 2 {
                u as f64
            } else {
                u as f64 - h as f64
            };
            let ph = px - tau * fu * dy / h as f64;
            if let Some(r) = ramp.get_mut(k * h + u) {
                *r = Complex32::new(ph.cos() as f32, ph.sin() as f32);
            }
        }
    }
}

/// A multi-channel ridge-regression correlation filter with a shared denominator (MOSSE/DSST):
/// `H_c = conj(X_c)·Y / (Σ_c |X_c|² + λ)`, kept as a running numerator and denominator so that the
/// rolling-average model update `model = (1−η)·model + η·new` is exact for both.
pub struct CorrelationFilter {
    /// Per channel numerator `conj(X_c)·Y`, each `spectrum_len` long.
    num: Vec<Vec<Complex32>>,
    /// Shared denominator `Σ_c |X_c|²`.
    den: Vec<f32>,
    /// Label spectrum.
    label: Vec<Complex32>,
    lambda: f32,
    trained: bool,
}

impl CorrelationFilter {
    /// A filter of `channels` spectra of length `fft.spectrum_len()`, trained towards `label`
    /// (a row-major map, usually [`gaussian_label`]), with regulariser `lambda`.
    pub fn new(fft: &mut Fft2, channels: usize, label: &[f32], lambda: f64) -> Self {
        let n = fft.spectrum_len();
        let mut spec = vec![Complex32::default(); n];
        fft.forward(label, &mut spec);
        Self {
            num: vec![vec![Complex32::default(); n]; channels],
            den: vec![0.0; n],
            label: spec,
            lambda: lambda.max(0.0) as f32,
            trained: false,
        }
    }

    /// True once [`train`](Self::train) has run.
    pub fn is_trained(&self) -> bool {
        self.trained
    }

    /// Learns from the spectra of one sample, blending with rate `eta` (the first sample replaces).
    pub fn train(&mut self, spectra: &[Vec<Complex32>], eta: f64) {
        let eta = if self.trained {
            eta.clamp(0.0, 1.0) as f32
        } else {
            1.0
        };
        let keep = 1.0 - eta;
        for d in self.den.iter_mut() {
            *d *= keep;
        }
        for (num, x) in self.num.iter_mut().zip(spectra) {
            for (((n, d), xv), y) in num
                .iter_mut()
                .zip(self.den.iter_mut())
                .zip(x)
                .zip(&self.label)
            {
                *n = *n * keep + xv.conj() * y * eta;
                *d += eta * xv.norm_sqr();
            }
        }
        self.trained = true;
    }

    /// The filter's spectrum for channel `c`, `H_c = num_c / (den + λ)`, written into `out` (zeros
    /// for a channel the filter does not have).
    pub fn kernel(&self, c: usize, out: &mut [Complex32]) {
        match self.num.get(c) {
            Some(num) => {
                for ((o, n), d) in out.iter_mut().zip(num).zip(&self.den) {
                    *o = n / (d + self.lambda);
                }
            }
            None => out.iter_mut().for_each(|v| *v = Complex32::default()),
        }
    }

    /// Response spectrum of a search sample: `Σ_c H_c · Z_c`, written into `out`.
    pub fn respond(&self, spectra: &[Vec<Complex32>], out: &mut [Complex32]) {
        out.iter_mut().for_each(|v| *v = Complex32::default());
        for (num, z) in self.num.iter().zip(spectra) {
            add_product(num, z, out);
        }
        for (o, d) in out.iter_mut().zip(&self.den) {
            *o /= d + self.lambda;
        }
    }
}

/// The peak of a row-major `h × w` response: integer position, value, and the sub-cell position from
/// a parabola fitted per axis through the wrapped neighbours.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Peak {
    pub row: usize,
    pub col: usize,
    pub value: f32,
    /// Sub-cell row, in `row - 0.5 ..= row + 0.5`.
    pub y: f64,
    /// Sub-cell column.
    pub x: f64,
}

impl Peak {
    /// The peak as a signed circular shift `(dy, dx)` from the origin, in `[-h/2, h/2)`.
    pub fn shift(&self, h: usize, w: usize) -> (f64, f64) {
        let wrap = |v: f64, n: usize| {
            let n = n as f64;
            if v >= n / 2.0 { v - n } else { v }
        };
        (wrap(self.y, h), wrap(self.x, w))
    }
}

/// The vertex of the parabola through three equally spaced samples `l`, `c`, `r`, as an offset
/// from the middle one in samples, within ±0.5; 0 unless the parabola opens downwards.
pub fn vertex_offset(l: f64, c: f64, r: f64) -> f64 {
    let den = l - 2.0 * c + r;
    if den < 0.0 {
        (0.5 * (l - r) / den).clamp(-0.5, 0.5)
    } else {
        0.0
    }
}

/// Finds the maximum of a row-major `h × w` map (non-finite values are skipped) and refines it.
pub fn find_peak(map: &[f32], h: usize, w: usize) -> Peak {
    let mut best = (0usize, f32::NEG_INFINITY);
    for (i, &v) in map.iter().enumerate().take(h * w) {
        if v > best.1 {
            best = (i, v);
        }
    }
    let (row, col) = best
        .0
        .checked_div(w)
        .map_or((0, 0), |row| (row, best.0 % w));
    let at = |i: usize, j: usize| map.get(i * w + j).copied().unwrap_or(0.0) as f64;
    let c = at(row, col);
    let dy = if h >= 3 {
        vertex_offset(at((row + h - 1) % h, col), c, at((row + 1) % h, col))
    } else {
        0.0
    };
    let dx = if w >= 3 {
        vertex_offset(at(row, (col + w - 1) % w), c, at(row, (col + 1) % w))
    } else {
        0.0
    };
    Peak {
        row,
        col,
        value: best.1,
        y: row as f64 + dy,
        x: col as f64 + dx,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shift_ramp_moves_content_circularly() {
        let (h, w) = (12, 10);
        let map = noise(h * w, 7);
        let mut fft = Fft2::new(h, w);
        let mut spec = vec![Complex32::default(); fft.spectrum_len()];
        let mut ramp = spec.clone();
        fft.forward(&map, &mut spec);
        shift_ramp(h, w, 3.0, -2.0, &mut ramp);
        for (v, r) in spec.iter_mut().zip(&ramp) {
            *v *= r;
        }
        let mut out = vec![0.0; h * w];
        fft.inverse(&mut spec, &mut out);
        for i in 0..h {
            for j in 0..w {
                let src = ((i + h - 3) % h) * w + (j + 2) % w;
                assert!((out[i * w + j] - map[src]).abs() < 1e-4, "({i},{j})");
            }
        }
    }

    /// Tiny deterministic generator (xorshift) for test data.
    fn noise(n: usize, seed: u64) -> Vec<f32> {
        let mut s = seed.max(1);
        (0..n)
            .map(|_| {
                s ^= s << 13;
                s ^= s >> 7;
                s ^= s << 17;
                (s % 10_000) as f32 / 5_000.0 - 1.0
            })
            .collect()
    }

    #[test]
    fn smooth_sizes_have_only_factors_two_and_three() {
        assert_eq!(smooth_size(50), 54);
        assert_eq!(smooth_size(64), 64);
        assert_eq!(smooth_size(37), 48);
        assert_eq!(smooth_size(0), 1);
    }

    #[test]
    fn forward_inverse_round_trips() {
        for (h, w) in [(6, 8), (9, 7), (1, 5), (12, 12), (5, 1), (7, 9)] {
            let x = noise(h * w, 3);
            let mut f = Fft2::new(h, w);
            let mut spec = vec![C32::default(); f.spectrum_len()];
            f.forward(&x, &mut spec);
            let mut back = vec![0.0; h * w];
            f.inverse(&mut spec, &mut back);
            for (a, b) in x.iter().zip(&back) {
                assert!((a - b).abs() < 1e-4, "{h}x{w}: {a} vs {b}");
            }
        }
    }

    #[test]
    fn forward_equals_the_direct_dft_in_the_transposed_layout() {
        for (h, w) in [(5, 7), (4, 6), (7, 8), (1, 1), (3, 1)] {
            let x = noise(h * w, 5);
            let mut f = Fft2::new(h, w);
            let mut spec = vec![C32::default(); f.spectrum_len()];
            f.forward(&x, &mut spec);
            for k in 0..w / 2 + 1 {
                for u in 0..h {
                    let (mut re, mut im) = (0.0f64, 0.0f64);
                    for i in 0..h {
                        for j in 0..w {
                            let ph = -std::f64::consts::TAU
                                * ((u * i) as f64 / h as f64 + (k * j) as f64 / w as f64);
                            re += x[i * w + j] as f64 * ph.cos();
                            im += x[i * w + j] as f64 * ph.sin();
                        }
                    }
                    let got = spec[k * h + u];
                    assert!(
                        (got.re as f64 - re).abs() < 1e-4 && (got.im as f64 - im).abs() < 1e-4,
                        "{h}x{w} bin ({u},{k}): {got} vs {re}+{im}i"
                    );
                }
            }
        }
    }

    #[test]
    fn fft_correlation_equals_direct_circular_correlation() {
        let (h, w, ch) = (6, 9, 2);
        let a: Vec<Vec<f32>> = (0..ch).map(|c| noise(h * w, 10 + c as u64)).collect();
        let b: Vec<Vec<f32>> = (0..ch).map(|c| noise(h * w, 20 + c as u64)).collect();
        let mut f = Fft2::new(h, w);
        let n = f.spectrum_len();
        let (mut re, mut im) = (vec![0.0; n], vec![0.0; n]);
        for c in 0..ch {
            let (mut sa, mut sb) = (vec![C32::default(); n], vec![C32::default(); n]);
            f.forward(&a[c], &mut sa);
            f.forward(&b[c], &mut sb);
            let (mut za, mut zb) = (vec![0.0; 2 * n], vec![0.0; 2 * n]);
            split_into(&sa, &mut za);
            split_into(&sb, &mut zb);
            add_cross(za.split_at(n), zb.split_at(n), (&mut re, &mut im));
        }
        let mut acc: Vec<C32> = re.iter().zip(&im).map(|(&r, &i)| C32::new(r, i)).collect();
        let mut r = vec![0.0; h * w];
        f.inverse(&mut acc, &mut r);
        for ty in 0..h {
            for tx in 0..w {
                let mut d = 0.0f64;
                for c in 0..ch {
                    for i in 0..h {
                        for j in 0..w {
                            d += a[c][i * w + j] as f64
                                * b[c][((i + ty) % h) * w + (j + tx) % w] as f64;
                        }
                    }
                }
                assert!(
                    (r[ty * w + tx] as f64 - d).abs() < 1e-3,
                    "at {ty},{tx}: {} vs {d}",
                    r[ty * w + tx]
                );
            }
        }
    }

    #[test]
    fn split_cross_product_is_the_complex_conjugate_product_bit_for_bit() {
        let n = 37;
        let (a, b, c) = (noise(2 * n, 1), noise(2 * n, 2), noise(2 * n, 3));
        let cplx = |v: &[f32]| -> Vec<C32> { (0..n).map(|i| C32::new(v[i], v[n + i])).collect() };
        let (ca, cb, cc) = (cplx(&a), cplx(&b), cplx(&c));
        let mut za = vec![0.0; 2 * n];
        split_into(&ca, &mut za);
        assert_eq!(za, a);
        let mut back = vec![C32::default(); n];
        join_into(&za, &mut back);
        assert_eq!(back, ca);
        let mut acc = c.clone();
        let (re, im) = acc.split_at_mut(n);
        add_cross(a.split_at(n), b.split_at(n), (re, im));
        for i in 0..n {
            let want = cc[i] + ca[i].conj() * cb[i];
            assert_eq!(acc[i].to_bits(), want.re.to_bits(), "re {i}");
            assert_eq!(acc[n + i].to_bits(), want.im.to_bits(), "im {i}");
        }
    }

    #[test]
    fn filter_on_its_training_sample_peaks_at_the_label_peak() {
        let (h, w, ch) = (16, 18, 3);
        let mut f = Fft2::new(h, w);
        let n = f.spectrum_len();
        let label = gaussian_label(h, w, 1.5);
        let mut filt = CorrelationFilter::new(&mut f, ch, &label, 1e-3);
        let x: Vec<Vec<C32>> = (0..ch)
            .map(|c| {
                let mut s = vec![C32::default(); n];
                f.forward(&noise(h * w, 40 + c as u64), &mut s);
                s
            })
            .collect();
        filt.train(&x, 0.02);
        assert!(filt.is_trained());
        let mut resp = vec![C32::default(); n];
        filt.respond(&x, &mut resp);
        let mut r = vec![0.0; h * w];
        f.inverse(&mut resp, &mut r);
        let p = find_peak(&r, h, w);
        assert_eq!((p.row, p.col), (0, 0));
        assert!(p.value > 0.5);
        // A circularly shifted sample moves the peak by the same shift.
        let shifted: Vec<Vec<C32>> = (0..ch)
            .map(|c| {
                let src = noise(h * w, 40 + c as u64);
                let mut moved = vec![0.0; h * w];
                for i in 0..h {
                    for j in 0..w {
                        moved[((i + 3) % h) * w + (j + w - 2) % w] = src[i * w + j];
                    }
                }
                let mut s = vec![C32::default(); n];
                f.forward(&moved, &mut s);
                s
            })
            .collect();
        filt.respond(&shifted, &mut resp);
        f.inverse(&mut resp, &mut r);
        let p = find_peak(&r, h, w);
        let (dy, dx) = p.shift(h, w);
        assert!(
            (dy - 3.0).abs() < 0.3 && (dx + 2.0).abs() < 0.3,
            "{dy},{dx}"
        );
    }

    #[test]
    fn sub_cell_refinement_recovers_a_fractional_shift() {
        let (h, w) = (20, 24);
        let (ty, tx) = (4.3f64, -2.6f64);
        let mut map = vec![0.0f32; h * w];
        for i in 0..h {
            for j in 0..w {
                let dy = i as f64 - ty.rem_euclid(h as f64);
                let dx = j as f64 - tx.rem_euclid(w as f64);
                let dy = dy - (dy / h as f64).round() * h as f64;
                let dx = dx - (dx / w as f64).round() * w as f64;
                // A parabola-like bump (exact for the fit) with a wide Gaussian skirt.
                map[i * w + j] = (-(dy * dy + dx * dx) / 8.0).exp() as f32;
            }
        }
        let p = find_peak(&map, h, w);
        let (dy, dx) = p.shift(h, w);
        assert!((dy - ty).abs() < 0.1 && (dx - tx).abs() < 0.1, "{dy},{dx}");
    }

    #[test]
    fn hann_and_label_shapes() {
        let win = hann(5);
        assert_eq!(win[0], 0.0);
        assert!((win[2] - 1.0).abs() < 1e-6);
        assert_eq!(hann2(3, 4).len(), 12);
        let l = gaussian_label(8, 8, 1.0);
        assert_eq!(l[0], 1.0);
        assert!((l[1] - l[7]).abs() < 1e-7 && (l[8] - l[56]).abs() < 1e-7);
    }
}
