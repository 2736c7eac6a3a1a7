from .path import Path, PathPoint

__all__ = ["Path", "PathPoint"]
