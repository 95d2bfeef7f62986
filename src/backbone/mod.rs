//! Reads and runs the NanoTrack v2 ONNX networks in pure Rust: [`onnx`] reads the file, [`graph`]
//! plans it for fixed input shapes and runs it, [`kernels`] computes the convolutions, and
//! [`network`] wraps the two networks (template/search backbone, head) with reusable states.
//! The tracker built on them is [`crate::tracking::learned`].

pub mod graph;
pub mod kernels;
pub mod network;
pub mod onnx;
