//! The learned Siamese backbone: NanoTrack v2's pretrained ONNX networks run in pure Rust with
//! `tract-onnx`, and a NanoTrack tracker with the paper's D, S, R consistencies on top.
//!
//! The networks do not fit [`crate::features::FeatureExtractor`]: its `extract` cannot report an
//! inference error, and the backbone's output grid (8×8 for 127 pixels, 16×16 for 255) is not
//! `H / cell` for any cell size; the learned head (not a Fourier correlation) then compares the
//! two maps. So [`nano::NanoTracker`] drives [`network::Networks`] directly.

pub mod crop;
pub mod nano;
pub mod network;
