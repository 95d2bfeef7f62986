//! rotrack: a rotation-adaptive visual object tracker (Rout et al., WACV 2018) served over TraX.
//!
//! # Layout
//! - [`trax`]: the TraX protocol — messages, its region policy, image references, transports, the
//!   server state machine (generic over [`tracking::Tracker`]).
//! - [`geometry`]: points, rectangles, the [`geometry::RotatedRect`] estimate.
//! - [`region`]: the one region type (rectangle, polygon, mask, VOT special code), its text parser
//!   and `%.4f` formatter, conversions to and from [`geometry::RotatedRect`].
//! - [`imaging`]: decoding frames to planar `f32`, rotated and scaled patch sampling.
//! - [`features`]: the [`features::FeatureExtractor`] trait, FHOG, grey and colour channels.
//! - [`fourier`]: FFT plans, windows, labels, correlation, ridge-regression filters, peaks.
//! - [`tracking`]: the tracker trait, parameters and presets, the SiamFC- and CFNet-style bases,
//!   the learned NanoTrack v2 tracker, and the D, S, R consistencies they share.
//! - [`backbone`]: reading ONNX networks and running them in rotrack's own interpreter (plans,
//!   kernels); depends on nothing above [`imaging`].
//! - [`models`]: where the learned presets' network files are looked for, fetched and checked.
//! - [`pool`]: rayon pool helpers (a polling partner worker for a frame's parallel sections).
//! - [`eval`]: datasets (VOT and OTB layouts), VOT-compatible overlap, experiments, metrics,
//!   reports.
//! - [`synth`]: deterministic synthetic sequences with exact ground truth, and camera roll of real ones.
//! - [`cli`]: the `rotrack` subcommands.

pub mod backbone;
pub mod cli;
pub mod eval;
pub mod features;
pub mod fourier;
pub mod geometry;
pub mod imaging;
pub mod models;
pub mod pool;
pub mod region;
pub mod synth;
pub mod tracking;
pub mod trax;
