"""Seed 003's object-specific hand primitives as a planner (docs/primitives.md)."""

from planners.primitives.model import PrimitivesModel, fit_model, resolve_model
from planners.primitives.planner import PrimitivesPlanner

__all__ = ["PrimitivesModel", "PrimitivesPlanner", "fit_model", "resolve_model"]
