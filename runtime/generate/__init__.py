"""Scene generator (docs/generator.md)."""
