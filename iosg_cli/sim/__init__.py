"""pybullet tabletop: objects, gripper, camera and the environment that ties them."""

from iosg_cli.sim.client import _silenced_stdout

with _silenced_stdout():   # pybullet prints its build time on import (when stdout is a terminal)
    import pybullet  # noqa: F401
