"""Grasp planners behind one small estimator-style interface (see docs/architecture.md)."""
