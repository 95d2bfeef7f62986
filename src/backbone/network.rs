//! The NanoTrack v2 networks run with `tract-onnx`: one backbone file optimised into a 127×127
//! template plan and a 255×255 search plan, plus the correlation/box head, run
//! through reusable states grouped in lanes (one per thread when passes run in parallel).

use std::path::{Path, PathBuf};

use ndarray::{Array3, ArrayView3};
use tract_onnx::prelude::*;

/// Backbone file name inside the model directory.
pub const BACKBONE_FILE: &str = "nanotrack_backbone_sim.onnx";
/// Head file name inside the model directory.
pub const HEAD_FILE: &str = "nanotrack_head_sim.onnx";
/// Side of the template (exemplar) crop fed to the backbone.
pub const EXEMPLAR: usize = 127;
/// Side of the search (instance) crop fed to the backbone.
pub const INSTANCE: usize = 255;
/// Feature channels of the backbone output.
pub const CHANNELS: usize = 48;
/// Side of the template feature map (127 input).
pub const TEMPLATE_CELLS: usize = 8;
/// Side of the search feature map and of the head's score map (255 input).
pub const SCORE_CELLS: usize = 16;

/// Why the networks could not be loaded or run.
#[derive(Debug, thiserror::Error)]
pub enum BackboneError {
    #[error("model directory {0} does not exist (set the model dir parameter or ROTRACK_MODELS)")]
    MissingDir(PathBuf),
    #[error("model file {0} is missing")]
    MissingFile(PathBuf),
    #[error("cannot load {path}: {message}")]
    Load { path: PathBuf, message: String },
    #[error("inference failed in the {stage} network: {message}")]
    Inference {
        stage: &'static str,
        message: String,
    },
    #[error("{stage} input has shape {got:?}, expected {expected:?}")]
    Shape {
        stage: &'static str,
        got: Vec<usize>,
        expected: Vec<usize>,
    },
}

type Plan = Arc<TypedRunnableModel>;
type State = TypedSimpleState;

/// One lane of work: a search-backbone state and a head state. Lanes share the optimised plans;
/// each runs on its own thread when passes run in parallel.
pub struct Lane {
    search: State,
    head: State,
}

/// The optimised plans: template backbone, and one or more [`Lane`]s (search backbone and head).
pub struct Networks {
    template: State,
    search_plan: Plan,
    head_plan: Plan,
    backbone_path: PathBuf,
    head_path: PathBuf,
    lanes: Vec<Lane>,
}

impl std::fmt::Debug for Networks {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "Networks {{ nanotrack v2: template 127, search 255, head; {} lane(s) }}",
            self.lanes.len()
        )
    }
}

/// Output of the head for one template/search pair.
#[derive(Debug, Clone, PartialEq)]
pub struct HeadOutput {
    /// Class logits `(2, 16, 16)`: channel 0 background, channel 1 foreground.
    pub cls: Array3<f32>,
    /// Box distances `(4, 16, 16)`: left, top, right, bottom in search-crop pixels.
    pub loc: Array3<f32>,
}

/// Loads `path` with every input's shape fixed (`with_ignore_value_info`: the file's declared
/// 255×255 input would otherwise clash with the 127×127 template plan) and optimises it.
fn load_plan(path: &Path, inputs: &[[usize; 4]]) -> Result<Plan, BackboneError> {
    let err = |e: TractError| BackboneError::Load {
        path: path.to_path_buf(),
        message: format!("{e:#}"),
    };
    let mut model = tract_onnx::onnx()
        .with_ignore_value_info(true)
        .model_for_path(path)
        .map_err(err)?;
    for (k, shape) in inputs.iter().enumerate() {
        model = model
            .with_input_fact(k, InferenceFact::dt_shape(f32::datum_type(), *shape))
            .map_err(err)?;
    }
    model
        .into_optimized()
        .map_err(err)?
        .into_runnable()
        .map_err(err)
}

/// Input shapes of the head (batch 1: a batch-`n` plan, with the head's literal batch of 1 in its
/// `Reshape` targets turned into 0, ran 1.6× slower than `n` single runs, see `benches/backbone.rs`).
const HEAD_INPUTS: [[usize; 4]; 2] = [
    [1, CHANNELS, TEMPLATE_CELLS, TEMPLATE_CELLS],
    [1, CHANNELS, SCORE_CELLS, SCORE_CELLS],
];

fn spawn(plan: &Plan, path: &Path) -> Result<State, BackboneError> {
    plan.spawn().map_err(|e| BackboneError::Load {
        path: path.to_path_buf(),
        message: format!("{e:#}"),
    })
}

fn check_shape(
    stage: &'static str,
    got: &[usize],
    expected: &[usize],
) -> Result<(), BackboneError> {
    if got == expected {
        Ok(())
    } else {
        Err(BackboneError::Shape {
            stage,
            got: got.to_vec(),
            expected: expected.to_vec(),
        })
    }
}

fn inference(stage: &'static str) -> impl Fn(TractError) -> BackboneError {
    move |e| BackboneError::Inference {
        stage,
        message: format!("{e:#}"),
    }
}

/// `data` (checked to be of shape `shape`) as a `(1, c, h, w)` tensor: one copy, into the
/// tensor's aligned buffer.
fn tensor(
    stage: &'static str,
    data: ArrayView3<f32>,
    shape: [usize; 3],
) -> Result<TValue, BackboneError> {
    check_shape(stage, data.shape(), &shape)?;
    let contiguous = data.as_standard_layout();
    let slice = contiguous.as_slice().ok_or(BackboneError::Inference {
        stage,
        message: "input is not contiguous".into(),
    })?;
    Tensor::from_shape(&[1, shape[0], shape[1], shape[2]], slice)
        .map(TValue::from)
        .map_err(inference(stage))
}

/// A `(1, c, h, w)` output as an array of shape `expected`.
fn output3(
    stage: &'static str,
    v: &TValue,
    expected: [usize; 3],
) -> Result<Array3<f32>, BackboneError> {
    let inf = |message: String| BackboneError::Inference { stage, message };
    let view = v
        .to_plain_array_view::<f32>()
        .map_err(|e| inf(format!("{e:#}")))?;
    let shape = view.shape().to_vec();
    if shape != [1, expected[0], expected[1], expected[2]] {
        return Err(inf(format!(
            "output shape {shape:?}, expected [1, {expected:?}]"
        )));
    }
    let flat: Vec<f32> = match view.as_slice() {
        Some(s) => s.to_vec(),
        None => view.iter().copied().collect(),
    };
    Array3::from_shape_vec(expected, flat).map_err(|e| inf(e.to_string()))
}

/// Runs `state` on `inputs`.
fn run_state(
    stage: &'static str,
    state: &mut State,
    inputs: TVec<TValue>,
) -> Result<TVec<TValue>, BackboneError> {
    state.run(inputs).map_err(inference(stage))
}

fn first_features(
    stage: &'static str,
    out: TVec<TValue>,
    cells: usize,
) -> Result<Array3<f32>, BackboneError> {
    let first = out.first().ok_or(BackboneError::Inference {
        stage,
        message: "no output".into(),
    })?;
    output3(stage, first, [CHANNELS, cells, cells])
}

impl Lane {
    /// Search features `(48, 16, 16)` of a `(3, 255, 255)` crop (raw 0–255, network channel order).
    pub fn search_features(&mut self, crop: ArrayView3<f32>) -> Result<Array3<f32>, BackboneError> {
        let input = tensor("search", crop, [3, INSTANCE, INSTANCE])?;
        let out = run_state("search", &mut self.search, tvec![input])?;
        first_features("search", out, SCORE_CELLS)
    }

    /// Runs the head on template features `(48, 8, 8)` and search features `(48, 16, 16)`.
    pub fn head(
        &mut self,
        template: ArrayView3<f32>,
        search: ArrayView3<f32>,
    ) -> Result<HeadOutput, BackboneError> {
        let z = tensor("head", template, [CHANNELS, TEMPLATE_CELLS, TEMPLATE_CELLS])?;
        let x = tensor("head", search, [CHANNELS, SCORE_CELLS, SCORE_CELLS])?;
        let out = run_state("head", &mut self.head, tvec![z, x])?;
        if out.len() != 2 {
            return Err(BackboneError::Inference {
                stage: "head",
                message: format!("{} outputs, expected 2", out.len()),
            });
        }
        Ok(HeadOutput {
            cls: output3("head", &out[0], [2, SCORE_CELLS, SCORE_CELLS])?,
            loc: output3("head", &out[1], [4, SCORE_CELLS, SCORE_CELLS])?,
        })
    }
}

impl Networks {
    /// Loads and optimises the backbone (twice: 127 and 255 inputs) and the head from `dir`, with
    /// one [`Lane`].
    pub fn load(dir: &Path) -> Result<Self, BackboneError> {
        if !dir.is_dir() {
            return Err(BackboneError::MissingDir(dir.to_path_buf()));
        }
        let (bb, hd) = (dir.join(BACKBONE_FILE), dir.join(HEAD_FILE));
        for f in [&bb, &hd] {
            if !f.is_file() {
                return Err(BackboneError::MissingFile(f.clone()));
            }
        }
        let template = load_plan(&bb, &[[1, 3, EXEMPLAR, EXEMPLAR]])?;
        let search_plan = load_plan(&bb, &[[1, 3, INSTANCE, INSTANCE]])?;
        let head_plan = load_plan(&hd, &HEAD_INPUTS)?;
        let mut nets = Self {
            template: spawn(&template, &bb)?,
            search_plan,
            head_plan,
            backbone_path: bb,
            head_path: hd,
            lanes: Vec::new(),
        };
        nets.set_lanes(1)?;
        Ok(nets)
    }

    /// Makes `n ≥ 1` lanes (new ones share the plans).
    pub fn set_lanes(&mut self, n: usize) -> Result<(), BackboneError> {
        self.lanes.truncate(n.max(1));
        while self.lanes.len() < n.max(1) {
            self.lanes.push(Lane {
                search: spawn(&self.search_plan, &self.backbone_path)?,
                head: spawn(&self.head_plan, &self.head_path)?,
            });
        }
        Ok(())
    }

    /// The lanes (at least one).
    pub fn lanes_mut(&mut self) -> &mut [Lane] {
        &mut self.lanes
    }

    fn lane0(&mut self) -> Result<&mut Lane, BackboneError> {
        self.lanes.first_mut().ok_or(BackboneError::Inference {
            stage: "search",
            message: "no lane".into(),
        })
    }

    /// Template features `(48, 8, 8)` of a `(3, 127, 127)` crop (raw 0–255, network channel order).
    pub fn template_features(
        &mut self,
        crop: ArrayView3<f32>,
    ) -> Result<Array3<f32>, BackboneError> {
        let input = tensor("template", crop, [3, EXEMPLAR, EXEMPLAR])?;
        let out = run_state("template", &mut self.template, tvec![input])?;
        first_features("template", out, TEMPLATE_CELLS)
    }

    /// Search features on the first lane (see [`Lane::search_features`]).
    pub fn search_features(&mut self, crop: ArrayView3<f32>) -> Result<Array3<f32>, BackboneError> {
        self.lane0()?.search_features(crop)
    }

    /// The head on the first lane (see [`Lane::head`]).
    pub fn head(
        &mut self,
        template: ArrayView3<f32>,
        search: ArrayView3<f32>,
    ) -> Result<HeadOutput, BackboneError> {
        self.lane0()?.head(template, search)
    }
}
