"""Placeholder: replaced by the grading package."""
check = None
