//! Evaluation: datasets, VOT-compatible overlap, one-pass and supervised experiments, metrics, reports.
