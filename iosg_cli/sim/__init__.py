"""pybullet tabletop: objects, gripper, camera and the environment that ties them.

Importing this package does not import pybullet (scene specs such as ``CameraSpec`` live here
and are used without a simulator); the modules that drive pybullet import it quietly through
``iosg_cli.sim.client.pybullet_module``.
"""
