"""Geometry value helpers below every other layer: rotations and unit quaternions.

- :mod:`~teachapp.geometry.rotation`: one function per conversion between rotation matrices,
  quaternions in (x, y, z, w) order (teachapp, pinocchio, ROS) and in (w, x, y, z) order
  (viser), roll-pitch-yaw and rotations about z; the Hamilton product.

It imports nothing of teachapp, so every layer may use it.
"""
