"""Data engine: RGB-D demonstration episodes → 3D point-flow training samples (docs/data-engine.md)."""
