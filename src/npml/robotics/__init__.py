"""Robot models for learned task-space control (report §3).  So far: Barrett WAM kinematics."""

from ._kinematics import BarrettWAM, dh_transform

__all__ = ["BarrettWAM", "dh_transform"]
