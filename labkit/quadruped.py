"""Placeholder: replaced by the quadruped implementation."""
__all__ = ["Quadruped", "load_quadruped"]
Quadruped = None
load_quadruped = None
