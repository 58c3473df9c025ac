"""Perception: class-agnostic segmenters and similarity backends, found through entry points.

Contracts (see ``registry``):

- a *segmenter* has ``segment(rgb, depth, camera, truth=None) -> list[np.ndarray]``:
  boolean instance masks of the camera image, one per object, class-agnostic;
- a *similarity backend* has ``score(reference, segments) -> np.ndarray``: one
  probability in [0, 1] per segment that it shows the object of the reference.
"""

from iosg_cli.perception.registry import SEGMENTERS, SIMILARITY, load_plugins, plugin_report  # noqa: F401
