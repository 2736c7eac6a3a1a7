from .tree import Body, Coordinate, PinJoint, Skeleton

__all__ = ["Body", "Coordinate", "PinJoint", "Skeleton"]
