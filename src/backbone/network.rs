//! The NanoTrack v2 networks run with `tract-onnx`: one backbone file optimised into a 127×127
//! template plan and a 255×255 search plan, plus the correlation/box head, with reusable states.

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
    Inference { stage: &'static str, message: String },
    #[error("{stage} input has shape {got:?}, expected {expected:?}")]
    Shape {
        stage: &'static str,
        got: Vec<usize>,
        expected: Vec<usize>,
    },
}

type Plan = Arc<TypedRunnableModel>;
type State = TypedSimpleState;

/// The three optimised plans and one reusable run state each.
pub struct Networks {
    template: State,
    search: State,
    head: State,
}

impl std::fmt::Debug for Networks {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Networks { nanotrack v2: template 127, search 255, head }")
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

fn load_plan(path: &Path, input: Option<[usize; 4]>) -> Result<Plan, BackboneError> {
    let err = |e: TractError| BackboneError::Load {
        path: path.to_path_buf(),
        message: format!("{e:#}"),
    };
    let mut model = tract_onnx::onnx()
        .with_ignore_value_info(true)
        .model_for_path(path)
        .map_err(err)?;
    if let Some(shape) = input {
        model = model
            .with_input_fact(0, InferenceFact::dt_shape(f32::datum_type(), shape))
            .map_err(err)?;
    } else {
        model = model
            .with_input_fact(
                0,
                InferenceFact::dt_shape(f32::datum_type(), [1, CHANNELS, TEMPLATE_CELLS, TEMPLATE_CELLS]),
            )
            .map_err(err)?
            .with_input_fact(
                1,
                InferenceFact::dt_shape(f32::datum_type(), [1, CHANNELS, SCORE_CELLS, SCORE_CELLS]),
            )
            .map_err(err)?;
    }
    model.into_optimized().map_err(err)?.into_runnable().map_err(err)
}

fn spawn(plan: &Plan, path: &Path) -> Result<State, BackboneError> {
    plan.spawn().map_err(|e| BackboneError::Load {
        path: path.to_path_buf(),
        message: format!("{e:#}"),
    })
}

fn check_shape(stage: &'static str, got: &[usize], expected: &[usize]) -> Result<(), BackboneError> {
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

fn tensor(stage: &'static str, data: ArrayView3<f32>) -> Result<TValue, BackboneError> {
    let (c, h, w) = data.dim();
    let contiguous = data.as_standard_layout();
    let slice = contiguous.as_slice().ok_or(BackboneError::Inference {
        stage,
        message: "input is not contiguous".into(),
    })?;
    Tensor::from_shape(&[1, c, h, w], slice)
        .map(TValue::from)
        .map_err(|e| BackboneError::Inference {
            stage,
            message: format!("{e:#}"),
        })
}

fn output3(stage: &'static str, v: &TValue, expected: [usize; 3]) -> Result<Array3<f32>, BackboneError> {
    let inf = |message: String| BackboneError::Inference { stage, message };
    let view = v.to_plain_array_view::<f32>().map_err(|e| inf(format!("{e:#}")))?;
    let shape = view.shape().to_vec();
    if shape != [1, expected[0], expected[1], expected[2]] {
        return Err(inf(format!("output shape {shape:?}, expected [1, {expected:?}]")));
    }
    Array3::from_shape_vec(expected, view.iter().copied().collect()).map_err(|e| inf(e.to_string()))
}

impl Networks {
    /// Loads and optimises the backbone (twice: 127 and 255 inputs) and the head from `dir`.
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
        let template = load_plan(&bb, Some([1, 3, EXEMPLAR, EXEMPLAR]))?;
        let search = load_plan(&bb, Some([1, 3, INSTANCE, INSTANCE]))?;
        let head = load_plan(&hd, None)?;
        Ok(Self {
            template: spawn(&template, &bb)?,
            search: spawn(&search, &bb)?,
            head: spawn(&head, &hd)?,
        })
    }

    /// Template features `(48, 8, 8)` of a `(3, 127, 127)` crop (raw 0–255, network channel order).
    pub fn template_features(&mut self, crop: ArrayView3<f32>) -> Result<Array3<f32>, BackboneError> {
        check_shape("template", crop.shape(), &[3, EXEMPLAR, EXEMPLAR])?;
        let out = self
            .template
            .run(tvec![tensor("template", crop)?])
            .map_err(|e| BackboneError::Inference {
                stage: "template",
                message: format!("{e:#}"),
            })?;
        let first = out.first().ok_or(BackboneError::Inference {
            stage: "template",
            message: "no output".into(),
        })?;
        output3("template", first, [CHANNELS, TEMPLATE_CELLS, TEMPLATE_CELLS])
    }

    /// Search features `(48, 16, 16)` of a `(3, 255, 255)` crop (raw 0–255, network channel order).
    pub fn search_features(&mut self, crop: ArrayView3<f32>) -> Result<Array3<f32>, BackboneError> {
        check_shape("search", crop.shape(), &[3, INSTANCE, INSTANCE])?;
        let out = self
            .search
            .run(tvec![tensor("search", crop)?])
            .map_err(|e| BackboneError::Inference {
                stage: "search",
                message: format!("{e:#}"),
            })?;
        let first = out.first().ok_or(BackboneError::Inference {
            stage: "search",
            message: "no output".into(),
        })?;
        output3("search", first, [CHANNELS, SCORE_CELLS, SCORE_CELLS])
    }

    /// Runs the head on template features `(48, 8, 8)` and search features `(48, 16, 16)`.
    pub fn head(&mut self, template: ArrayView3<f32>, search: ArrayView3<f32>) -> Result<HeadOutput, BackboneError> {
        check_shape("head", template.shape(), &[CHANNELS, TEMPLATE_CELLS, TEMPLATE_CELLS])?;
        check_shape("head", search.shape(), &[CHANNELS, SCORE_CELLS, SCORE_CELLS])?;
        let out = self
            .head
            .run(tvec![tensor("head", template)?, tensor("head", search)?])
            .map_err(|e| BackboneError::Inference {
                stage: "head",
                message: format!("{e:#}"),
            })?;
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
