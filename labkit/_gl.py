"""Placeholder: the render helper replaces this with backend selection."""
