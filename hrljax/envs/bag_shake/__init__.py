"""The bag-shaking task of the knot and CQ(lambda) papers.

``grid`` holds the 19 states and legal moves, ``knot`` the force model of the knot
(shared by every backend), ``kinematic`` the default closed-form backend.
"""

from hrljax.core.registry import register
from hrljax.envs.bag_shake.kinematic import KinematicBagShake

register(KinematicBagShake)

__all__ = ["KinematicBagShake"]
