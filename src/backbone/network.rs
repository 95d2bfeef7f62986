//! The NanoTrack v2 networks run by rotrack's own interpreter ([`super::graph`]): one backbone
//! file planned for a 127×127 template and a 255×255 search input, plus the correlation/box head,
//! run through reusable states grouped in lanes (one per thread when passes run in parallel).

use std::path::{Path, PathBuf};
use std::sync::Arc;

use ndarray::{Array3, ArrayView3};

use super::graph::{GraphError, Plan, State};
use super::onnx;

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

/// A plan and the state it runs in.
struct Runner {
    plan: Arc<Plan>,
    state: State,
}

impl Runner {
    fn new(plan: &Arc<Plan>) -> Self {
        Self {
            plan: Arc::clone(plan),
            state: plan.state(),
        }
    }

    /// Runs the plan on `inputs` (each a standard-layout view checked to be of its `(c, h, w)`
    /// shape) and copies its output into `out`, which takes the shape `output` (no allocation once
    /// `out` has it).
    fn run_into<const N: usize>(
        &mut self,
        stage: &'static str,
        inputs: [(ArrayView3<f32>, [usize; 3]); N],
        output: [usize; 3],
        out: &mut Array3<f32>,
    ) -> Result<(), BackboneError> {
        let mut slices: [&[f32]; N] = [&[]; N];
        for (slice, (view, shape)) in slices.iter_mut().zip(&inputs) {
            check_shape(stage, view.shape(), shape)?;
            *slice = view.as_slice().ok_or_else(|| BackboneError::Inference {
                stage,
                message: "input is not in standard layout".into(),
            })?;
        }
        self.plan
            .run(&mut self.state, &slices)
            .map_err(inference(stage))?;
        let result = self
            .plan
            .output(&self.state, 0)
            .ok_or_else(|| BackboneError::Inference {
                stage,
                message: "no output".into(),
            })?;
        if out.shape() != output {
            *out = Array3::zeros(output);
        }
        let dst = out.as_slice_mut().filter(|d| d.len() == result.len());
        let dst = dst.ok_or_else(|| BackboneError::Inference {
            stage,
            message: format!("output has {} values, expected {output:?}", result.len()),
        })?;
        dst.copy_from_slice(result);
        Ok(())
    }
}

/// One lane of work: states for the search backbone and the head's two branches. Lanes share
/// the plans; each runs on its own thread when passes run in parallel.
pub struct Lane {
    search: Runner,
    cls: Runner,
    loc: Runner,
}

/// The plans: template backbone, and one or more [`Lane`]s (search backbone and head).
pub struct Networks {
    template: Runner,
    search_plan: Arc<Plan>,
    /// The head's classification branch (`output1`) and box branch (`output2`): they share only
    /// the inputs, so each can run alone.
    cls_plan: Arc<Plan>,
    loc_plan: Arc<Plan>,
    lanes: Vec<Lane>,
    /// See [`Networks::set_split`].
    split: bool,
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

/// Plans `graph` (read from `path`) for the named `(1, c, h, w)` inputs, computing the named
/// outputs (all when `names` is empty), and checks that they have the `(1, c, h, w)` shapes
/// `outputs`.
fn plan(
    graph: &onnx::Graph,
    path: &Path,
    inputs: &[(&str, [usize; 4])],
    names: &[&str],
    outputs: &[[usize; 4]],
) -> Result<Arc<Plan>, BackboneError> {
    let err = |message: String| BackboneError::Load {
        path: path.to_path_buf(),
        message,
    };
    let shapes: Vec<(&str, &[usize])> = inputs.iter().map(|(n, s)| (*n, &s[..])).collect();
    let plan = Plan::new(graph, &shapes, names).map_err(|e| err(e.to_string()))?;
    let got: Vec<Option<&[usize]>> = (0..plan.output_count())
        .map(|k| plan.output_shape(k))
        .collect();
    let want: Vec<Option<&[usize]>> = outputs.iter().map(|s| Some(&s[..])).collect();
    if got != want {
        return Err(err(format!("output shapes {got:?}, expected {want:?}")));
    }
    Ok(Arc::new(plan))
}

fn read(path: &Path) -> Result<onnx::Graph, BackboneError> {
    onnx::read_model(path).map_err(|e| BackboneError::Load {
        path: path.to_path_buf(),
        message: e.to_string(),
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

fn inference(stage: &'static str) -> impl Fn(GraphError) -> BackboneError {
    move |e| BackboneError::Inference {
        stage,
        message: e.to_string(),
    }
}

const TEMPLATE_FEATURES: [usize; 3] = [CHANNELS, TEMPLATE_CELLS, TEMPLATE_CELLS];
const SEARCH_FEATURES: [usize; 3] = [CHANNELS, SCORE_CELLS, SCORE_CELLS];
/// Shape of [`HeadOutput::cls`].
pub const CLASSES: [usize; 3] = [2, SCORE_CELLS, SCORE_CELLS];
/// Shape of [`HeadOutput::loc`].
pub const BOXES: [usize; 3] = [4, SCORE_CELLS, SCORE_CELLS];

impl Lane {
    /// Search features `(48, 16, 16)` of a `(3, 255, 255)` crop (raw 0–255, network channel
    /// order), into `out`.
    pub fn search_features(
        &mut self,
        crop: ArrayView3<f32>,
        out: &mut Array3<f32>,
    ) -> Result<(), BackboneError> {
        let input = [(crop, [3, INSTANCE, INSTANCE])];
        self.search.run_into("search", input, SEARCH_FEATURES, out)
    }

    /// Runs the head on template features `(48, 8, 8)` and search features `(48, 16, 16)`.
    pub fn head(
        &mut self,
        template: ArrayView3<f32>,
        search: ArrayView3<f32>,
    ) -> Result<HeadOutput, BackboneError> {
        let mut out = HeadOutput {
            cls: Array3::zeros(CLASSES),
            loc: Array3::zeros(BOXES),
        };
        self.classify(template, search, &mut out.cls)?;
        self.boxes(template, search, &mut out.loc)?;
        Ok(out)
    }

    /// The head's classification branch alone ([`HeadOutput::cls`]), into `out`.
    pub fn classify(
        &mut self,
        template: ArrayView3<f32>,
        search: ArrayView3<f32>,
        out: &mut Array3<f32>,
    ) -> Result<(), BackboneError> {
        branch(&mut self.cls, template, search, CLASSES, out)
    }

    /// The head's box branch alone ([`HeadOutput::loc`]), into `out`.
    pub fn boxes(
        &mut self,
        template: ArrayView3<f32>,
        search: ArrayView3<f32>,
        out: &mut Array3<f32>,
    ) -> Result<(), BackboneError> {
        branch(&mut self.loc, template, search, BOXES, out)
    }
}

/// Runs one branch of the head (its plan in `runner`), whose output has shape `output`.
fn branch(
    runner: &mut Runner,
    template: ArrayView3<f32>,
    search: ArrayView3<f32>,
    output: [usize; 3],
    out: &mut Array3<f32>,
) -> Result<(), BackboneError> {
    let inputs = [(template, TEMPLATE_FEATURES), (search, SEARCH_FEATURES)];
    runner.run_into("head", inputs, output, out)
}

impl Networks {
    /// Reads the backbone and the head from `dir` and plans them (the backbone twice: 127 and
    /// 255 inputs), with one [`Lane`].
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
        let (backbone, head) = (read(&bb)?, read(&hd)?);
        let template = plan(
            &backbone,
            &bb,
            &[("input", [1, 3, EXEMPLAR, EXEMPLAR])],
            &[],
            &[[1, CHANNELS, TEMPLATE_CELLS, TEMPLATE_CELLS]],
        )?;
        let search_plan = plan(
            &backbone,
            &bb,
            &[("input", [1, 3, INSTANCE, INSTANCE])],
            &[],
            &[[1, CHANNELS, SCORE_CELLS, SCORE_CELLS]],
        )?;
        let head_inputs = [
            ("input1", [1, CHANNELS, TEMPLATE_CELLS, TEMPLATE_CELLS]),
            ("input2", [1, CHANNELS, SCORE_CELLS, SCORE_CELLS]),
        ];
        let branch = |name: &str, [c, h, w]: [usize; 3]| {
            plan(&head, &hd, &head_inputs, &[name], &[[1, c, h, w]])
        };
        let mut nets = Self {
            template: Runner::new(&template),
            search_plan,
            cls_plan: branch("output1", CLASSES)?,
            loc_plan: branch("output2", BOXES)?,
            lanes: Vec::new(),
            split: false,
        };
        nets.set_lanes(1);
        Ok(nets)
    }

    /// Makes `n ≥ 1` lanes (new ones share the plans).
    pub fn set_lanes(&mut self, n: usize) {
        self.lanes.truncate(n.max(1));
        while self.lanes.len() < n.max(1) {
            let mut search = Runner::new(&self.search_plan);
            search.state.set_split(self.split);
            self.lanes.push(Lane {
                search,
                cls: Runner::new(&self.cls_plan),
                loc: Runner::new(&self.loc_plan),
            });
        }
    }

    /// Whether the backbone passes (template, and search on every lane) split their large
    /// convolutions over two threads of the current rayon pool (see [`State::set_split`]; the
    /// results are the same either way).
    pub fn set_split(&mut self, split: bool) {
        self.split = split;
        self.template.state.set_split(split);
        for lane in &mut self.lanes {
            lane.search.state.set_split(split);
        }
    }

    /// The lanes (at least one).
    pub fn lanes_mut(&mut self) -> &mut [Lane] {
        &mut self.lanes
    }

    fn lane0(&mut self) -> Result<&mut Lane, BackboneError> {
        self.lanes
            .first_mut()
            .ok_or_else(|| BackboneError::Inference {
                stage: "search",
                message: "no lane".into(),
            })
    }

    /// Template features `(48, 8, 8)` of a `(3, 127, 127)` crop (raw 0–255, network channel order).
    pub fn template_features(
        &mut self,
        crop: ArrayView3<f32>,
    ) -> Result<Array3<f32>, BackboneError> {
        let mut out = Array3::zeros(TEMPLATE_FEATURES);
        let input = [(crop, [3, EXEMPLAR, EXEMPLAR])];
        self.template
            .run_into("template", input, TEMPLATE_FEATURES, &mut out)?;
        Ok(out)
    }

    /// Search features on the first lane (see [`Lane::search_features`]).
    pub fn search_features(&mut self, crop: ArrayView3<f32>) -> Result<Array3<f32>, BackboneError> {
        let mut out = Array3::zeros(SEARCH_FEATURES);
        self.lane0()?.search_features(crop, &mut out)?;
        Ok(out)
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
