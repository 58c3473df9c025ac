"""iosg: image-driven object searching and grasping.

The package follows the data flow of one decision: a scene is loaded into the
simulator (``sim``), observed as RGB-D and projected to heightmaps
(``geometry``), a policy (``policy``) picks a PUSH or GRASP, and the task
(``tasks``) scores the outcome; ``evaluation`` runs many such trials.
"""

__version__ = "0.1.0"
