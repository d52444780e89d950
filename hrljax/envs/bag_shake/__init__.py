"""The bag-shaking task of the knot and CQ(lambda) papers.

``grid`` holds the 19 states and legal moves, ``knot`` the force model of the knot
(shared by every backend), ``kinematic`` the default backend (closed-form gripper, a
pendulum bag), ``mjx`` the MuJoCo MJX backend (``env.backend = "mjx"``, imported only
when chosen) with its scene ``bag_shake.xml``, and ``render`` its pictures.
"""

from hrljax.core.registry import register
from hrljax.envs.bag_shake.kinematic import KinematicBagShake

register(KinematicBagShake)

__all__ = ["KinematicBagShake"]
