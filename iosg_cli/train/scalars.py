"""Training scalars for TensorBoard (optional: ``pip install 'iosg[tensorboard]'``), in RUN/tensorboard/.

    with ScalarLog(run_dir) as scalars:          # on when tensorboard is installed, else every call does nothing
        scalars.add(iteration, {"loss": 0.4, "epsilon": 0.3})      # train/loss, train/epsilon at that step

Only finite numbers are written (NaN, infinities, text such as a CSV's empty cell are skipped). The event file is
opened on the first value, so a log that never gets one makes no folder. ``tensorboard --logdir RUN/tensorboard``
shows the curves.
"""

from __future__ import annotations

import math
from pathlib import Path

from iosg_cli.errors import IosgError

FOLDER = "tensorboard"


def tensorboard_available() -> bool:
    """True when ``torch.utils.tensorboard`` imports (the tensorboard package is installed)."""
    try:
        import torch.utils.tensorboard  # noqa: F401
    except ImportError:
        return False
    return True


def _finite(value) -> float | None:
    """A number's value if it is finite; None for text (a stage name, a CSV cell), NaN and infinities."""
    from iosg_cli.charts import number

    if isinstance(value, (str, bytes, bytearray)):
        return None
    number_ = number(value)
    return number_ if math.isfinite(number_) else None


class ScalarLog:
    """Scalars of a run as TensorBoard events in ``run_dir/tensorboard/``.

    ``enabled``: None = on when tensorboard is installed; True = on (an error naming the fix when it is not
    installed); False = off (every call does nothing, nothing is written). ``purge_step``: a resumed run passes the
    step it restarts from, so TensorBoard hides the events an interrupted run wrote past its last checkpoint.
    """

    def __init__(self, run_dir: str | Path, enabled: bool | None = None, *, purge_step: int | None = None,
                 flush_secs: int = 120):
        self.folder = Path(run_dir) / FOLDER
        available = tensorboard_available()
        if enabled and not available:
            raise IosgError("TensorBoard logging was asked for, but tensorboard is not installed",
                            source=str(self.folder), fix="pip install 'iosg[tensorboard]', or leave it off")
        self.enabled = available if enabled is None else bool(enabled)
        self.purge_step = purge_step
        self.flush_secs = int(flush_secs)
        self._writer = None

    def _open(self):
        if self._writer is None:
            from torch.utils.tensorboard import SummaryWriter

            self._writer = SummaryWriter(log_dir=str(self.folder), purge_step=self.purge_step,
                                         flush_secs=self.flush_secs)
            self.purge_step = None          # purged once, by the first event file of this log
        return self._writer

    def add(self, step: int, values: dict[str, float], prefix: str = "train") -> int:
        """Write each finite value of ``values`` as the scalar ``prefix/name`` at ``step``; returns how many."""
        if not self.enabled:
            return 0
        finite = {name: v for name, v in ((str(k), _finite(v)) for k, v in values.items()) if v is not None}
        if not finite:
            return 0
        writer = self._open()
        for name, value in finite.items():
            writer.add_scalar(f"{prefix}/{name}" if prefix else name, value, global_step=int(step))
        return len(finite)

    def flush(self) -> None:
        if self._writer is not None:
            self._writer.flush()

    def close(self) -> None:
        """Flush and close the event file; a later ``add`` opens a new one in the same folder."""
        if self._writer is not None:
            self._writer.close()
            self._writer = None

    def __enter__(self) -> "ScalarLog":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
