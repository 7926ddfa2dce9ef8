"""A dask worker plugin for tests/test_batch.py: every view a worker writes and marks
done is logged as a line ``scene view pid`` (workers import this module by name: a
spawned process gets its parent's sys.path, which holds tests/)."""
import os

from distributed.diagnostics.plugin import WorkerPlugin


class LogWrites(WorkerPlugin):
    def __init__(self, path: str):
        self.path = path

    def setup(self, worker) -> None:
        from raycaster.batch import work

        path = self.path

        def written(s: int, v: int) -> None:
            fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT)
            try:
                os.write(fd, f"{s} {v} {os.getpid()}\n".encode())
            finally:
                os.close(fd)

        work.view_written = written
