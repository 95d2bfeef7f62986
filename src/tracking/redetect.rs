//! Re-detection while the target is lost: the template (SiamFC: the exemplar of the current angle,
//! by normalised cross-correlation; CFNet: the frozen correlation filter) is correlated over a
//! search window `lost.search` times wider per side than the normal one, with the same cells and no
//! cosine window around the target and, when that finds nothing, over the next window of a scan
//! that covers the whole frame in turn (at most two windows' cost per lost frame). It moves the
//! estimate only when its peak beats the normal estimate by `lost.margin` (SiamFC: in normalised
//! correlation; CFNet: as a fraction of the estimate's response).

use ndarray::Array3;

use super::ncc::{CrossSpectra, Ncc};
use super::sampling::Sampler;
use crate::features::ensure_shape;
use crate::fourier::{C32, CorrelationFilter, Peak, add_product, find_peak, join_into, split_into};
use crate::geometry::Point;
use crate::imaging::Planar;

/// What is loaded into the wide search.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Loaded {
    /// The SiamFC exemplar of this bank angle.
    Exemplar(usize),
    /// A CFNet correlation filter.
    Filter,
}

/// The wide search and its buffers, all sized at initialisation.
pub struct WideSearch {
    sampler: Sampler,
    /// What is loaded, its per-channel spectra on the wide grid and (exemplar) its mask spectrum.
    loaded: Option<Loaded>,
    template: Vec<Vec<C32>>,
    /// The loaded exemplar's template in split layout, as the correlation reads it.
    exemplar: Vec<Vec<f32>>,
    mask: Vec<C32>,
    /// The wide window's features, their correlation and its map.
    feat: Array3<f32>,
    ncc: Ncc,
    cross: CrossSpectra,
    map: Vec<f32>,
    /// Filter response: one channel's spectrum and the summed response spectrum (wide grid).
    spec: Vec<C32>,
    resp: Vec<C32>,
    /// Spatial scratch: a wide grid, a normal grid and a normal spectrum.
    wide: Vec<f32>,
    small: Vec<f32>,
    small_spec: Vec<C32>,
}

impl WideSearch {
    /// A wide search around `base`'s grid, or `None` when the grid cannot grow (`factor ≤ 1` or
    /// already at `max_cells`).
    pub fn new(base: &Sampler, factor: f64, max_cells: usize) -> Option<Self> {
        let sampler = base.widened(factor, max_cells);
        if sampler.gh == base.gh && sampler.gw == base.gw {
            return None;
        }
        let (n, len) = (sampler.gh * sampler.gw, sampler.fft_len());
        Some(Self {
            loaded: None,
            template: sampler.new_spectra(),
            exemplar: vec![vec![0.0; 2 * len]; sampler.channels()],
            mask: vec![C32::default(); len],
            feat: Array3::zeros((sampler.channels(), sampler.gh, sampler.gw)),
            ncc: Ncc::new(&sampler),
            cross: CrossSpectra::new(len, 1, 1),
            map: vec![0.0; n],
            spec: vec![C32::default(); len],
            resp: vec![C32::default(); len],
            wide: vec![0.0; n],
            small: vec![0.0; base.gh * base.gw],
            small_spec: vec![C32::default(); base.fft_len()],
            sampler,
        })
    }

    /// Loads bank angle `index`: its exemplar spectra and mask (on `base`'s grid) are brought back
    /// to space and centred in the wide grid (both grids share their centre cell).
    pub fn load(&mut self, base: &mut Sampler, index: usize, exemplar: &[Vec<f32>], mask: &[f32]) {
        if self.loaded == Some(Loaded::Exemplar(index)) {
            return;
        }
        for (c, split) in exemplar.iter().enumerate() {
            join_into(split, &mut self.small_spec);
            self.widen(base, c);
            if let (Some(spec), Some(out)) = (self.template.get(c), self.exemplar.get_mut(c)) {
                split_into(spec, out);
            }
        }
        embed(
            mask,
            base.gh,
            base.gw,
            &mut self.wide,
            self.sampler.gh,
            self.sampler.gw,
        );
        self.sampler.fft().forward(&self.wide, &mut self.mask);
        self.loaded = Some(Loaded::Exemplar(index));
    }

    /// Loads a correlation filter trained on `base`'s grid: each channel's kernel is brought back
    /// to space and centred in the wide grid. Always reloads (the filter changes between frames).
    pub fn load_filter(&mut self, base: &mut Sampler, filter: &CorrelationFilter) {
        for c in 0..self.template.len() {
            filter.kernel(c, &mut self.small_spec);
            self.widen(base, c);
        }
        self.loaded = Some(Loaded::Filter);
    }

    /// Template channel `c` from the spectrum in `small_spec` (on `base`'s grid; consumed).
    fn widen(&mut self, base: &mut Sampler, c: usize) {
        base.fft().inverse(&mut self.small_spec, &mut self.small);
        embed(
            &self.small,
            base.gh,
            base.gw,
            &mut self.wide,
            self.sampler.gh,
            self.sampler.gw,
        );
        if let Some(spec) = self.template.get_mut(c) {
            self.sampler.fft().forward(&self.wide, spec);
        }
    }

    /// Searches the wide window at `centre` (window `angle`, target `scale`) with the loaded
    /// template. Returns the peak's frame position when it beats the map's value at `estimate` by
    /// more than `margin` (see the module doc).
    fn search(
        &mut self,
        frame: &Planar,
        centre: Point,
        angle: f64,
        scale: f64,
        estimate: Point,
        margin: f64,
    ) -> Option<Point> {
        let loaded = self.loaded?;
        let peak = self.respond(frame, centre, angle, scale)?;
        let (gh, gw) = (self.sampler.gh, self.sampler.gw);
        // The normal estimate's cell in the wide map.
        let (ey, ex) =
            self.sampler
                .from_frame(estimate.x - centre.x, estimate.y - centre.y, angle, scale);
        let wrap = |v: f64, n: usize| (v.round() as i64).rem_euclid(n as i64) as usize;
        let here = self.map[wrap(ey, gh) * gw + wrap(ex, gw)];
        let needed = match loaded {
            Loaded::Exemplar(_) => margin,
            Loaded::Filter => margin * f64::from(here.abs()),
        };
        if f64::from(peak.value - here) <= needed {
            return None;
        }
        Some(self.position(&peak, centre, angle, scale))
    }

    /// The search of the `lost_frames`-th frame lost in a row (from 1): the wide window around
    /// the target, `window = (centre, angle, scale)`, against the estimate's value in the same
    /// map; failing that, the next window of a whole-frame scan ([`scan_centre`]), whose peak must
    /// beat the estimate's `confidence` by the margin (SiamFC: `confidence + margin` in normalised
    /// correlation; CFNet: `confidence · (1 + margin)`). Returns the peak's frame position when
    /// one does.
    pub fn redetect(
        &mut self,
        frame: &Planar,
        (centre, angle, scale): (Point, f64, f64),
        (estimate, confidence): (Point, f64),
        lost_frames: usize,
        margin: f64,
    ) -> Option<Point> {
        if let Some(found) = self.search(frame, centre, angle, scale, estimate, margin) {
            return Some(found);
        }
        let floor = match self.loaded? {
            Loaded::Exemplar(_) => confidence + margin,
            Loaded::Filter => confidence * (1.0 + margin),
        };
        let (_, h, w) = frame.dim();
        let k = lost_frames.saturating_sub(1);
        let at = scan_centre(w as f64, h as f64, self.extent(scale), k);
        let peak = self.respond(frame, at, angle, scale)?;
        (f64::from(peak.value) > floor).then(|| self.position(&peak, at, angle, scale))
    }

    /// The frame size `(w, h)` the wide window covers (window axes) at target `scale`.
    fn extent(&self, scale: f64) -> (f64, f64) {
        let k = self.sampler.cell_pixels() * scale;
        (self.sampler.gw as f64 * k, self.sampler.gh as f64 * k)
    }

    /// The loaded template's response over the wide window at `centre`, into `map`, and its peak.
    fn respond(&mut self, frame: &Planar, centre: Point, angle: f64, scale: f64) -> Option<Peak> {
        let loaded = self.loaded?;
        let (gh, gw) = (self.sampler.gh, self.sampler.gw);
        let sampled = self.sampler.features(frame, centre, angle, scale);
        ensure_shape(&mut self.feat, sampled.dim());
        self.feat.assign(sampled);
        match loaded {
            Loaded::Exemplar(_) => {
                self.ncc.load(self.sampler.fft(), &mut self.feat);
                let template = std::slice::from_ref(&self.exemplar);
                let ncc = std::slice::from_ref(&self.ncc);
                self.cross.compute(ncc, |n| n, template, &[0]);
                self.ncc.respond(
                    self.sampler.fft(),
                    &self.cross,
                    0,
                    std::slice::from_ref(&self.mask),
                    &[0],
                    std::slice::from_mut(&mut self.map),
                );
            }
            Loaded::Filter => {
                self.resp.iter_mut().for_each(|v| *v = C32::default());
                for (chan, kernel) in self.feat.outer_iter().zip(&self.template) {
                    let slice = chan.as_slice().unwrap_or(&[]);
                    self.sampler.fft().forward(slice, &mut self.spec);
                    add_product(kernel, &self.spec, &mut self.resp);
                }
                self.sampler.fft().inverse(&mut self.resp, &mut self.map);
            }
        }
        Some(find_peak(&self.map, gh, gw))
    }

    /// Frame position of `peak` in the wide window at `centre`.
    fn position(&self, peak: &Peak, centre: Point, angle: f64, scale: f64) -> Point {
        let (gh, gw) = (self.sampler.gh, self.sampler.gw);
        let (dy, dx) = peak.shift(gh, gw);
        let (ox, oy) = self.sampler.to_frame(dy, dx, angle, scale);
        Point::new(centre.x + ox, centre.y + oy)
    }
}

/// The centre of the `k`-th window of a whole-frame scan with windows of `extent` (frame
/// pixels): a grid of `ceil(side / extent)` windows per side, covering the `width × height`
/// frame row by row, then again from the first.
pub(crate) fn scan_centre(width: f64, height: f64, extent: (f64, f64), k: usize) -> Point {
    let count = |side: f64, e: f64| (side / e.max(1.0)).ceil().max(1.0) as usize;
    let (nx, ny) = (count(width, extent.0), count(height, extent.1));
    let k = k % (nx * ny);
    let (i, j) = (k / nx, k % nx);
    let at = |idx: usize, n: usize, side: f64| (idx as f64 + 0.5) * side / n as f64;
    Point::new(at(j, nx, width), at(i, ny, height))
}

/// Copies a `gh × gw` grid into the centre of a zeroed `wh × ww` grid (same centre cell).
fn embed(small: &[f32], gh: usize, gw: usize, wide: &mut [f32], wh: usize, ww: usize) {
    wide.iter_mut().for_each(|v| *v = 0.0);
    let (oy, ox) = ((wh - gh) / 2, (ww - gw) / 2);
    for i in 0..gh {
        wide[(oy + i) * ww + ox..(oy + i) * ww + ox + gw]
            .copy_from_slice(&small[i * gw..(i + 1) * gw]);
    }
}
