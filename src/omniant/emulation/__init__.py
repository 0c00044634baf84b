"""The emulated robot: a course's world and a simulated plant behind the real drivers' byte protocols.

It sits at the edge, above ``runtime`` (whose loop it runs), ``drivers`` (whose emulators it
serves) and ``sim`` / ``trials`` (the world, the plant and the resolved configuration it is built
from), so that none of those needs to know of it. See :mod:`omniant.emulation.robot`.
"""

from omniant.emulation.robot import EmulatedResult, EmulatedRobot, run_emulated

__all__ = ["EmulatedResult", "EmulatedRobot", "run_emulated"]
