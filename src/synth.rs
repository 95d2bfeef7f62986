//! Deterministic synthetic sequences: a textured target moving, rotating and scaling on texture.
