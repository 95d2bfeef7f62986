//! The learned Siamese backbone: NanoTrack v2's pretrained ONNX networks run in pure Rust by an
//! own interpreter ([`onnx`] reads the file, [`graph`] plans and runs it, [`kernels`] computes),
//! and a NanoTrack tracker with the paper's D, S, R consistencies on top.
//!
//! The networks do not fit [`crate::features::FeatureExtractor`]: its `extract` cannot report an
//! inference error, and the backbone's output grid (8×8 for 127 pixels, 16×16 for 255) is not
//! `H / cell` for any cell size; the learned head (not a Fourier correlation) then compares the
//! two maps. So [`nano::NanoTracker`] drives [`network::Networks`] directly.
//!
//! # Accuracy against OpenCV's `TrackerNano` (2026-12-14, issue #5)
//!
//! Plain `nano` with `configv2.yaml`'s constants trailed OpenCV's port of the same networks
//! (harness, 20 dev sequences: mean IoU 0.699 vs 0.713). Re-derived from the listed differences
//! (`tests/backbone_devset.rs`, 20 sequences, mean IoU / zero-overlap frames / polygon-annotated
//! 7): configv2 with BGR 0.698 / 199 / 0.725, RGB 0.702 / 175 / 0.722; window influence 0.455,
//! k 0.055, lr 0.37 with BGR 0.703 / 208 / 0.728, with RGB 0.708 / 161 / 0.739; plus the
//! square-root window 0.710 / 152 / 0.745; plus padding with each frame's mean 0.710 / 150 /
//! 0.747. The presets now use all of these (see [`crate::tracking::nano::preset`]). Not measured:
//! OpenCV's integer crop arithmetic (the crops stay sub-pixel, centred at `x + (w − 1)/2` as
//! NanoTrack's); OpenCV's position-for-size scale penalty was not copied. Harness (`../shared/bench/harness.py
//! --mode both`, 20 sequences; AUC / mean IoU / failures, mean IoU on the 7 polygon-annotated):
//! `nano` 0.688 / 0.699 / 3 / 0.725 before, 0.699 / 0.710 / 4 / 0.746 after; OpenCV NanoTrack
//! 0.702 / 0.713 / 3 / 0.743. `nano-dsr`: see the README's "Learned backbone" section.
//!
//! R still costs accuracy with the learned head, on the rotated sequences too: `nano-r` 0.682 /
//! 149 / 0.712 with the new constants against `nano` 0.710 / 150 / 0.747. Of what was tried
//! (numbers under [`crate::tracking::nano::RotationParams`]), the confidence gate
//! (`rotation.min_score` 0.9) helped a little and is in the presets, and so is the single-angle
//! map (`rotation.sigma` 0: `nano-dsr` through the harness 0.645 → 0.672 AUC, 3 → 2 failures);
//! an evidence moving average did not help; a restarting evidence sum came close to `nano` on the
//! dev set but lost the synthetic rotating target (`tests/backbone_synth.rs`).
//!
//! # Cost per frame (measured 2026-12-13 on the shared 2-core machine, load 2.5–3.5: noisy;
//! `configv2.yaml` constants, before the changes above)
//!
//! `tests/backbone_devset.rs` on the 20 dev sequences (5911 updates), one lane (`lanes = 1`, every
//! pass in turn), ms per update; "IoU" is the mean rotated-box IoU, "0-ov." the frames without
//! overlap, "poly" the mean IoU on the 7 sequences annotated with polygons.
//!
//! | preset | crop | backbone (passes) | head (passes) | post | update | IoU | 0-ov. | poly |
//! |---|---|---|---|---|---|---|---|---|
//! | `nano` | 1.72 | 9.08 (1) | 3.96 (1) | 0.03 | 14.8 | 0.698 | 199 | 0.725 |
//! | `nano-d` | 2.12 | 9.40 (1) | 4.16 (1) | 0.05 | 15.8 | 0.695 | 196 | 0.726 |
//! | `nano-ds` | 4.99 | 23.8 (3) | 9.80 (3) | 0.09 | 38.7 | 0.695 | 208 | 0.725 |
//! | `nano-r` | 1.62 | 7.89 (1) | 13.5 (5) | 0.12 | 23.1 | 0.668 | 203 | 0.704 |
//! | `nano-dsr` (R penalty 0.5) | 5.58 | 23.3 (3) | 20.0 (7) | 0.14 | 49.1 | 0.675 | 151 | 0.697 |
//!
//! A pass costs about the same in every preset (backbone ≈ 8–9 ms, head ≈ 3 ms at this load;
//! 3.8 and 1.6 ms idle), so the update is ≈ passes × pass cost: `nano-dsr` is 3 backbone and 7
//! head passes. What changed it:
//! - the crop samples the frame through raw slices (bit-identical output): 3.7 → 1.1 ms per
//!   255² crop (`benches/backbone.rs`, same load);
//! - `lanes = 2` runs a frame's independent passes on two rayon threads, R's heads starting as
//!   soon as the middle search pass is done (estimates identical for every lane and thread count,
//!   `tests/backbone_lanes.rs`);
//! - `benches/backbone.rs` at load ≈ 1.7: crop 1.16 ms, backbone 3.90 ms, two backbone passes on
//!   two lanes 4.24 ms, head 1.66 ms, five heads 8.19 ms in turn and 5.08 ms on two lanes;
//! - through the TraX server (`../shared/bench/harness.py --mode ope`, Bird2, MotorRolling, book,
//!   tir_horse, 785 updates, load ≈ 1.8, FPS with decoding): `nano-dsr` with `lanes = 1` 30.7 /
//!   27.1, `lanes = 2` 53.7 (≈ 1.85×); fixed phases (all search passes, then all heads) 44.7 /
//!   46.0 against 55.8 / 53.5 for R's heads starting early (≈ 1.2×); OpenCV's NanoTrack 221 / 233
//!   on the same sequences, so `nano-dsr` runs at ≈ 0.24× its speed (10 passes against 2);
//! - measured and not kept: a batch-5 head plan (bit-identical, the head's `Reshape` batch of 1
//!   turned into 0) took 14.0 ms against 8.9 ms for five single runs, batch 2 6.2 against 3.3;
//!   S without its passes (`scales.passes = false`, size hypotheses on one pass) lost robustness
//!   then (235 zero-overlap frames against 151; `nano-dr` 190), with the `configv2.yaml`
//!   constants and R's penalty 0.5.
//!
//! # Since (2026-12-18)
//!
//! With the presets' present constants, S as size hypotheses measured better and is in the
//! presets: `rotrack bench`, 20 sequences, `--mode both`, AUC / failures / FPS, and the 7
//! polygon-annotated (mean IoU): `nano-dsr` 0.667 / 4 / 35 / 0.698 with passes, 0.670 / 2 / 65 /
//! 0.703 without; `nano-ds` 0.699 / 2 / 46 → 0.699 / 3 / 124. So `nano-dsr` is 1 backbone and 5
//! head passes a frame. The crop now goes through [`crate::imaging::warp::sample_into`] with a
//! constant border, and the frame mean is vectorised: `nano` tracker time on one thread (Dog1 +
//! MotorRolling, three alternating rounds) 7.59 / 7.63 / 7.27 → 7.22 / 6.90 / 6.78 ms; `perf` on
//! Dog1: crop and mean 11.8 % → 5.5 % of a frame, tract's depthwise convolutions 38 %, its matrix
//! products about 25 %.

//!
//! # rotrack's own inference (2026-12-18)
//!
//! tract is replaced by [`onnx`], [`graph`] and [`kernels`]; the head's branches run as separate
//! passes and R's rotated templates only their classification branch
//! ([`crate::tracking::nano::RotationParams::shared_boxes`]). Cost and the effect of D, S, R on
//! the 20 dev sequences (`tests/backbone_devset.rs`, ms a frame; crop / backbone / head summed
//! over two lanes, update wall time; mean IoU, zero-overlap frames, polygon-annotated 7): `nano`
//! 0.67 / 3.24 / 1.64 / 5.06 ms, 0.710 / 154 / 0.747; `nano-d` 0.709 / 152 / 0.745; `nano-ds`
//! 0.709 / 148 / 0.745; `nano-r` 0.685 / 199 / 0.709; `nano-dsr` 0.69 / 3.29 / 4.54 (5 class
//! passes, 1 box pass) / 7.15 ms, 0.682 / 135 / 0.710. Details: `benches/RESULTS.md`, thirteenth
//! pass.
//!
//! # The learned template (2026-12-20)
//!
//! The head's template is no longer fixed: a moving average of the search features at each
//! estimate, sampled on the template grid, is blended with the first frame's
//! ([`crate::tracking::nano::NanoParams::template_lr`], preset `nano-t`, under every D/S/R preset);
//! `nano-dsr` through the harness 0.698 / 3 → 0.710 / 2 (AUC / failures; NanoTrack 0.702 / 3).
//! Measurements: [`crate::tracking::nano::preset`] and `benches/RESULTS.md`, sixteenth pass.

pub mod crop;
pub mod graph;
pub mod kernels;
pub mod nano;
pub mod network;
pub mod onnx;
