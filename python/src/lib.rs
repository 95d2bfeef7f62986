//! The `rotrack._rotrack` Python extension: an OpenCV-shaped `Tracker` (`init`, `update`) over
//! NumPy `uint8` frames, its `Estimate`, and the preset table; the tracking runs without the GIL.

use ndarray::{ArrayView3, Axis, Ix2, Ix3, s};
use numpy::{PyArray2, PyReadonlyArrayDyn};
use pyo3::exceptions::{PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};
use rotrack::eval::Region;
use rotrack::geometry::{Point, Rect, RotatedRect};
use rotrack::imaging::{Planar, decode};
use rotrack::region::OutputKind;
use rotrack::tracking::{self, Params, TrackError};
use std::path::PathBuf;
use std::sync::Mutex;

/// The parameter that points the learned presets at their ONNX networks (`Tracker(model_dir=...)`).
const MODEL_DIR_KEY: &str = "model_dir";

/// What the tracker reports for a frame.
#[pyclass(module = "rotrack._rotrack", frozen)]
struct Estimate {
    region: RotatedRect,
    #[pyo3(get)]
    confidence: f64,
    #[pyo3(get)]
    lost: bool,
}

#[pymethods]
impl Estimate {
    /// The 4 corners, a 4×2 float64 array of (x, y).
    #[getter]
    fn polygon<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let rows: Vec<Vec<f64>> = self
            .region
            .corners()
            .iter()
            .map(|p| vec![p.x, p.y])
            .collect();
        Ok(PyArray2::from_vec2(py, &rows)?)
    }

    /// The axis-aligned box `(x, y, w, h)` around the target, as `rotrack track` writes it for an
    /// unrotated estimate.
    #[getter]
    fn rect(&self) -> (f64, f64, f64, f64) {
        let b = match Region::from_rotated(&self.region, OutputKind::Rectangle) {
            Region::Rect(b) => b,
            _ => self.region.bounding_rect(),
        };
        (b.x, b.y, b.w, b.h)
    }

    /// The centre `(x, y)`.
    #[getter]
    fn center(&self) -> (f64, f64) {
        (self.region.cx, self.region.cy)
    }

    /// The size `(w, h)` along the target's own axes.
    #[getter]
    fn size(&self) -> (f64, f64) {
        (self.region.w, self.region.h)
    }

    /// The rotation in degrees, in `(-180, 180]`.
    #[getter]
    fn angle_deg(&self) -> f64 {
        self.region.angle.to_degrees()
    }

    fn __repr__(&self) -> String {
        let r = &self.region;
        format!(
            "Estimate(center=({:.2}, {:.2}), size=({:.2}, {:.2}), angle_deg={:.2}, confidence={:.4}, lost={})",
            r.cx,
            r.cy,
            r.w,
            r.h,
            r.angle.to_degrees(),
            self.confidence,
            if self.lost { "True" } else { "False" }
        )
    }
}

/// A single-object tracker: `init(frame, region)`, then `update(frame)` per frame.
#[pyclass(module = "rotrack._rotrack")]
struct Tracker {
    inner: Mutex<Box<dyn tracking::Tracker>>,
    initialized: std::sync::atomic::AtomicBool,
    #[pyo3(get)]
    preset: String,
}

#[pymethods]
impl Tracker {
    #[new]
    #[pyo3(signature = (preset = "default", model_dir = None, **params))]
    fn new(
        preset: &str,
        model_dir: Option<PathBuf>,
        params: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let mut p = Params::preset(preset).map_err(value_error)?;
        if let Some(dir) = model_dir {
            p.set_model_dir(&dir);
        }
        for (key, value) in params.into_iter().flat_map(|d| d.iter()) {
            let key: String = key.extract()?;
            p.set(&key, &param_text(&value)?).map_err(value_error)?;
        }
        let inner = tracking::build(&p).map_err(track_error)?;
        Ok(Self {
            inner: Mutex::new(inner),
            initialized: false.into(),
            preset: preset.to_string(),
        })
    }

    /// Starts tracking `region` in `image`.
    #[pyo3(signature = (image, region, *, bgr = false))]
    fn init(
        &self,
        py: Python<'_>,
        image: &Bound<'_, PyAny>,
        region: &Bound<'_, PyAny>,
        bgr: bool,
    ) -> PyResult<()> {
        let target = parse_region(region)?;
        let array = readonly(image)?;
        let view = frame_view(&array, bgr)?;
        let inner = &self.inner;
        py.detach(|| {
            let frame = to_planar(view)?;
            lock(inner)?.initialize(&frame, target).map_err(track_error)
        })?;
        self.initialized
            .store(true, std::sync::atomic::Ordering::Release);
        Ok(())
    }

    /// Follows the target into `image`.
    #[pyo3(signature = (image, *, bgr = false))]
    fn update(&self, py: Python<'_>, image: &Bound<'_, PyAny>, bgr: bool) -> PyResult<Estimate> {
        if !self.initialized.load(std::sync::atomic::Ordering::Acquire) {
            return Err(PyRuntimeError::new_err(
                "call init(image, region) before update",
            ));
        }
        let array = readonly(image)?;
        let view = frame_view(&array, bgr)?;
        let inner = &self.inner;
        let est = py.detach(|| {
            let frame = to_planar(view)?;
            lock(inner)?.update(&frame).map_err(track_error)
        })?;
        Ok(Estimate {
            region: est.region,
            confidence: est.confidence,
            lost: est.lost,
        })
    }
}

/// Every preset's parameters and defaults, as JSON text `{preset: {dotted.key: value}}`.
#[pyfunction]
fn presets_json() -> PyResult<String> {
    let mut all = serde_json::Map::new();
    for name in tracking::params::PRESETS
        .iter()
        .chain(tracking::params::LEARNED_PRESETS)
    {
        let p = Params::preset(name).map_err(value_error)?;
        let tree = serde_json::to_value(&p).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        let flat: serde_json::Map<String, serde_json::Value> = p
            .keys()
            .into_iter()
            .filter_map(|k| {
                let v = tree.pointer(&format!("/{}", k.replace('.', "/")))?.clone();
                Some((k, v))
            })
            .collect();
        all.insert(name.to_string(), flat.into());
    }
    Ok(serde_json::Value::Object(all).to_string())
}

#[pymodule]
fn _rotrack(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Tracker>()?;
    m.add_class::<Estimate>()?;
    m.add_function(wrap_pyfunction!(presets_json, m)?)?;
    m.add("MODEL_DIR_PARAM", MODEL_DIR_KEY)?;
    Ok(())
}

/// A keyword argument as the text `Params::set` reads: strings as they are, anything else as JSON.
fn param_text(value: &Bound<'_, PyAny>) -> PyResult<String> {
    if value.is_instance_of::<PyString>() {
        return value.extract();
    }
    let json = value.py().import("json")?;
    json.call_method1("dumps", (value,))?.extract()
}

fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

fn track_error(e: TrackError) -> PyErr {
    match e {
        TrackError::Unavailable(_) => PyRuntimeError::new_err(e.to_string()),
        _ => PyValueError::new_err(e.to_string()),
    }
}

fn lock(
    inner: &Mutex<Box<dyn tracking::Tracker>>,
) -> PyResult<std::sync::MutexGuard<'_, Box<dyn tracking::Tracker>>> {
    inner
        .lock()
        .map_err(|_| PyRuntimeError::new_err("the tracker failed in an earlier call"))
}

const IMAGE_KINDS: &str =
    "image must be a numpy uint8 array: H×W×3 (RGB, or BGR with bgr=True), H×W×4, or H×W grey";

fn readonly<'py>(image: &Bound<'py, PyAny>) -> PyResult<PyReadonlyArrayDyn<'py, u8>> {
    image
        .extract::<PyReadonlyArrayDyn<'py, u8>>()
        .map_err(|_| PyTypeError::new_err(IMAGE_KINDS))
}

/// The frame as a `(height, width, channels)` view of the NumPy buffer (no copy): grey arrays
/// get a channel axis, `bgr` reverses the colour channels.
fn frame_view<'a>(
    array: &'a PyReadonlyArrayDyn<'_, u8>,
    bgr: bool,
) -> PyResult<ArrayView3<'a, u8>> {
    let view = array.as_array();
    let hwc = match view.ndim() {
        2 => view
            .into_dimensionality::<Ix2>()
            .map(|v| v.insert_axis(Axis(2))),
        _ => view.into_dimensionality::<Ix3>(),
    }
    .map_err(|_| PyValueError::new_err(IMAGE_KINDS))?;
    let (h, w, c) = hwc.dim();
    if h == 0 || w == 0 || !matches!(c, 1 | 3 | 4) {
        return Err(PyValueError::new_err(format!(
            "{IMAGE_KINDS}; got shape ({h}, {w}, {c})"
        )));
    }
    Ok(if bgr && c >= 3 {
        hwc.slice_move(s![.., .., ..3;-1])
    } else {
        hwc
    })
}

/// The tracker's frame, with the values the image decoder gives for the same pixels.
fn to_planar(view: ArrayView3<'_, u8>) -> PyResult<Planar> {
    decode::from_hwc(view).ok_or_else(|| PyValueError::new_err(IMAGE_KINDS))
}

/// `(x, y, w, h)`, 4 corner points, or 8 numbers, read as `rotrack track` reads a region.
fn parse_region(region: &Bound<'_, PyAny>) -> PyResult<RotatedRect> {
    let bad = || {
        PyValueError::new_err(
            "region must be (x, y, w, h), 4 corner points ((x, y) pairs), or 8 numbers",
        )
    };
    let numbers: Vec<f64> = match region.extract::<Vec<f64>>() {
        Ok(v) => v,
        Err(_) => {
            let points = region.extract::<Vec<Vec<f64>>>().map_err(|_| bad())?;
            if points.iter().any(|p| p.len() != 2) {
                return Err(bad());
            }
            points.concat()
        }
    };
    let region = match numbers.as_slice() {
        [x, y, w, h] => Region::Rect(Rect::new(*x, *y, *w, *h)),
        pts if pts.len() == 8 => Region::Polygon(
            pts.chunks_exact(2)
                .map(|p| Point::new(p[0], p[1]))
                .collect(),
        ),
        _ => return Err(bad()),
    };
    region.to_rotated().map_err(value_error)
}
