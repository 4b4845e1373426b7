"""Pseudo-rigid-body simulator of the three-segment pneumatic soft snake (docs: docs/model.md)."""
