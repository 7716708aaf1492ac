"""Placeholder: replaced by the exercise/submission machinery."""
__all__ = ["exercise"]
exercise = None
