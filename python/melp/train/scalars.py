"""TensorBoard scalars of a training run, when ``tensorboard`` is installed.

    from melp.train.scalars import ScalarLog

    log = ScalarLog.open("runs/a/tensorboard", first_step=0)   # a no-op without tensorboard
    log.add(step, {"mean_return": 812.0, "falls": 3})
    # tensorboard --logdir runs/a/tensorboard

Rules that matter:

* Optional: ``pip install melp[tensorboard]``; without it (or with
  ``enabled=False``) every call does nothing.
* Written with TensorBoard's own event-file writer (no TensorFlow or torch).
* A resumed run opens a new event file that starts with a purge marker at
  its first step, so TensorBoard drops the steps a killed session had logged
  past its last checkpoint.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from pathlib import Path


class ScalarLog:
    """Scalars by step into one TensorBoard event file (or nothing)."""

    def __init__(self, writer=None):
        self._writer = writer

    @classmethod
    def open(cls, directory: str | Path, first_step: int, enabled: bool = True) -> ScalarLog:
        if not enabled:
            return cls()
        try:
            from tensorboard.compat.proto.event_pb2 import Event, SessionLog
            from tensorboard.summary.writer.event_file_writer import EventFileWriter
        except ImportError:
            return cls()
        Path(directory).mkdir(parents=True, exist_ok=True)
        writer = EventFileWriter(str(directory))
        if first_step > 0:
            start = SessionLog(status=SessionLog.START)
            writer.add_event(Event(wall_time=time.time(), step=first_step, session_log=start))
        return cls(writer)

    @property
    def enabled(self) -> bool:
        return self._writer is not None

    def add(self, step: int, values: Mapping[str, float]) -> None:
        """One scalar per entry of ``values`` (tag ``train/<name>``) at ``step``; flushed."""
        if self._writer is None:
            return
        from tensorboard.compat.proto.event_pb2 import Event
        from tensorboard.compat.proto.summary_pb2 import Summary

        summary = Summary(value=[Summary.Value(tag=f"train/{name}", simple_value=float(v))
                                 for name, v in values.items() if name != "iteration"])  # fmt: skip
        self._writer.add_event(Event(wall_time=time.time(), step=int(step), summary=summary))
        self._writer.flush()

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()
