//! Normalised cross-correlation of search features with a masked, unit-norm exemplar (the SiamFC
//! response), shared by the scale lanes and the wide re-detection search: each search loads its
//! spectra, one [`CrossSpectra`] multiplies them with the exemplar bank, and each search turns its
//! cross-spectra into normalised maps.

use ndarray::{Array3, Axis};

use super::sampling::Sampler;
use std::ops::Range;

use crate::fourier::{C32, Fft2, add_cross, join_into, split_into};

/// The search side of the correlation: its spectra and buffers, sized once for one grid.
pub struct Ncc {
    /// Per channel: spectrum of the centred search features, in split layout
    /// ([`split_into`]).
    search: Vec<Vec<f32>>,
    /// The squared search features summed over channels, and their spectrum.
    squares: Vec<f32>,
    power: Vec<C32>,
    /// Local energy of the search features under one exemplar's mask, and its spectrum.
    energy: Vec<f32>,
    energy_spec: Vec<C32>,
    /// One spectrum: a channel's on its way to `search`, or a response gathered from the
    /// [`CrossSpectra`].
    spec: Vec<C32>,
}

impl Ncc {
    /// Buffers for `sampler`'s grid and channels.
    pub fn new(sampler: &Sampler) -> Self {
        let (n, len) = (sampler.gh * sampler.gw, sampler.fft_len());
        Self {
            search: vec![vec![0.0; 2 * len]; sampler.channels()],
            squares: vec![0.0; n],
            power: vec![C32::default(); len],
            energy: vec![0.0; n],
            energy_spec: vec![C32::default(); len],
            spec: vec![C32::default(); len],
        }
    }

    /// Centres each channel of `feat` in place and keeps the spectra of the channels and of
    /// their summed squares.
    pub fn load(&mut self, fft: &mut Fft2, feat: &mut Array3<f32>) {
        centre_channels(feat, None);
        self.squares.iter_mut().for_each(|v| *v = 0.0);
        for (chan, split) in feat.outer_iter().zip(self.search.iter_mut()) {
            let slice = chan.as_slice().unwrap_or(&[]);
            fft.forward(slice, &mut self.spec);
            split_into(&self.spec, split);
            for (e, v) in self.squares.iter_mut().zip(slice) {
                *e += v * v;
            }
        }
        fft.forward(&self.squares, &mut self.power);
    }

    /// The loaded search's correlation with the exemplars `which` of a bank, computed as search
    /// `index` of `cross`, each divided by the search features' local norm under its mask
    /// (spectrum), into the row-major grids `outs` (one per entry of `which`).
    pub fn respond(
        &mut self,
        fft: &mut Fft2,
        cross: &CrossSpectra,
        index: usize,
        masks: &[Vec<C32>],
        which: &[usize],
        outs: &mut [Vec<f32>],
    ) {
        for (slot, (&b, out)) in which.iter().zip(outs.iter_mut()).enumerate() {
            let Some(mask) = masks.get(b) else { continue };
            cross.gather(slot, index, &mut self.spec);
            for ((r, m), x) in self.energy_spec.iter_mut().zip(mask).zip(&self.power) {
                *r = m.conj() * *x;
            }
            fft.inverse(&mut self.energy_spec, &mut self.energy);
            fft.inverse(&mut self.spec, out);
            for (v, e) in out.iter_mut().zip(&self.energy) {
                *v /= e.max(1e-6).sqrt();
            }
        }
    }
}

/// The cross-spectra of several loaded searches (e.g. the scale lanes) with the same exemplars.
///
/// The exemplar bank is the large operand (megabytes: angles × channels × spectrum), so it is read
/// once for all the searches: per channel, each exemplar's spectrum is multiplied into every
/// search's accumulator while it sits in the first-level cache. The two halves of the spectrum go
/// to two rayon tasks. Each accumulator still sums its channels in order, so the spectra are the
/// same for any number of searches or threads.
pub struct CrossSpectra {
    /// `[half][exemplar][search]`, each a split spectrum of the half's bins (the first half: the
    /// first `len / 2` bins; the second: the rest).
    buf: Vec<f32>,
    len: usize,
    searches: usize,
    exemplars: usize,
}

/// Bins `range` of a split spectrum of `len` bins: its real and imaginary parts.
fn bins(split: &[f32], len: usize, range: Range<usize>) -> Option<(&[f32], &[f32])> {
    let im = split.get(len + range.start..len + range.end)?;
    let re = split.get(range)?;
    Some((re, im))
}

impl CrossSpectra {
    /// Buffers for `searches` searches of spectra of `len` bins and `exemplars` exemplars a call
    /// (calls with other counts resize them).
    pub fn new(len: usize, searches: usize, exemplars: usize) -> Self {
        Self {
            buf: vec![0.0; 2 * len * searches * exemplars],
            len,
            searches,
            exemplars,
        }
    }

    /// Cross-correlates the loaded search of every item (`ncc` projects an item to its [`Ncc`])
    /// with the exemplars `which` of `bank` (per bank entry, per channel: a spectrum in split
    /// layout).
    pub fn compute<T: Sync>(
        &mut self,
        items: &[T],
        ncc: impl Fn(&T) -> &Ncc + Sync,
        bank: &[Vec<Vec<f32>>],
        which: &[usize],
    ) {
        let Some(first) = items.first() else { return };
        let len = ncc(first).spec.len();
        let pairs = items.len() * which.len();
        (self.len, self.searches, self.exemplars) = (len, items.len(), which.len());
        self.buf.clear();
        self.buf.resize(2 * len * pairs, 0.0);
        let (lo, hi) = self.buf.split_at_mut(2 * (len / 2) * pairs);
        let half = |acc: &mut [f32], range: Range<usize>| {
            let m = range.len();
            if m == 0 {
                return;
            }
            for c in 0..ncc(first).search.len() {
                let mut accs = acc.chunks_exact_mut(2 * m);
                for &b in which {
                    let z = bank.get(b).and_then(|e| e.get(c));
                    let z = z.and_then(|z| bins(z, len, range.clone()));
                    for item in items {
                        let Some(acc) = accs.next() else { return };
                        let x = ncc(item).search.get(c);
                        if let (Some(z), Some(x)) = (z, x.and_then(|x| bins(x, len, range.clone())))
                        {
                            let (re, im) = acc.split_at_mut(m);
                            add_cross(z, x, (re, im));
                        }
                    }
                }
            }
        };
        rayon::join(|| half(lo, 0..len / 2), || half(hi, len / 2..len));
    }

    /// The spectrum of exemplar `slot` (an index into the last `which`) with search `index`, into
    /// `out` (the spectrum's length); zeros if there is no such pair.
    fn gather(&self, slot: usize, index: usize, out: &mut [C32]) {
        let (len, h) = (self.len, self.len / 2);
        if slot >= self.exemplars || index >= self.searches || out.len() != len {
            out.iter_mut().for_each(|v| *v = C32::default());
            return;
        }
        let pairs = self.searches * self.exemplars;
        let pair = slot * self.searches + index;
        let lo = &self.buf[2 * h * pair..2 * h * (pair + 1)];
        let hi_start = 2 * h * pairs + 2 * (len - h) * pair;
        let hi = &self.buf[hi_start..hi_start + 2 * (len - h)];
        let (out_lo, out_hi) = out.split_at_mut(h);
        join_into(lo, out_lo);
        join_into(hi, out_hi);
    }
}

/// Cosine similarity of two feature maps of one shape (`channels × h × w`) with each of the
/// `h·w` cells weighed by `weights` (row-major), summed in f64; 0 for other shapes or a zero
/// norm.
pub fn weighted_cosine<W: Copy + Into<f64>>(
    a: &Array3<f32>,
    b: &Array3<f32>,
    weights: &[W],
) -> f64 {
    let (_, h, w) = a.dim();
    if a.dim() != b.dim() || h * w != weights.len() || weights.is_empty() {
        return 0.0;
    }
    let (a, b) = (a.as_standard_layout(), b.as_standard_layout());
    let (Some(a), Some(b)) = (a.as_slice(), b.as_slice()) else {
        return 0.0;
    };
    let n = weights.len();
    let (mut ab, mut aa, mut bb) = (0.0f64, 0.0f64, 0.0f64);
    for (ca, cb) in a.chunks_exact(n).zip(b.chunks_exact(n)) {
        for ((&x, &y), &g) in ca.iter().zip(cb).zip(weights) {
            let (x, y, g) = (x as f64, y as f64, g.into());
            ab += g * x * y;
            aa += g * x * x;
            bb += g * y * y;
        }
    }
    let d = (aa * bb).sqrt();
    if d > 0.0 && d.is_finite() {
        ab / d
    } else {
        0.0
    }
}

/// Subtracts each channel's mean (over the whole grid, or under `mask` when given).
pub fn centre_channels(feat: &mut Array3<f32>, mask: Option<&[f32]>) {
    for mut chan in feat.axis_iter_mut(Axis(0)) {
        let mean = match mask {
            Some(m) => {
                let (s, n) = chan.iter().zip(m).fold((0f64, 0f64), |(s, n), (v, w)| {
                    (s + (v * w) as f64, n + *w as f64)
                });
                if n > 0.0 { (s / n) as f32 } else { 0.0 }
            }
            None => chan.mean().unwrap_or(0.0),
        };
        chan.mapv_inplace(|v| v - mean);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weighted_cosine_weighs_cells_and_refuses_other_shapes() {
        let a = Array3::from_shape_vec((2, 1, 2), vec![1.0f32, 0.0, 0.0, 1.0]).unwrap();
        let b = Array3::from_shape_vec((2, 1, 2), vec![1.0f32, 1.0, 0.0, 0.0]).unwrap();
        assert!((weighted_cosine(&a, &a, &[1.0f32, 1.0]) - 1.0).abs() < 1e-12);
        // Uniform: a·b = 1, |a| = |b| = √2. With the second cell unweighed, only the first counts.
        assert!((weighted_cosine(&a, &b, &[1.0f64, 1.0]) - 0.5).abs() < 1e-12);
        assert!((weighted_cosine(&a, &b, &[1.0f64, 0.0]) - 1.0).abs() < 1e-12);
        assert_eq!(weighted_cosine(&a, &b, &[1.0f64]), 0.0);
        assert_eq!(
            weighted_cosine(&a, &Array3::zeros((2, 1, 2)), &[1.0f64, 1.0]),
            0.0
        );
        assert_eq!(
            weighted_cosine(&a, &Array3::zeros((1, 1, 2)), &[1.0f64, 1.0]),
            0.0
        );
    }
}
