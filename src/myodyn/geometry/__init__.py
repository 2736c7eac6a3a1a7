from .path import ConditionalPathPoint, MovingPathPoint, Path, PathPoint

__all__ = ["ConditionalPathPoint", "MovingPathPoint", "Path", "PathPoint"]
