"""The conversion of a production's dumps into its run store, beside LIGGGHTS or after it.

LIGGGHTS writes (and flushes) one block per dump interval; the store's writer reads them in the
same order. Run in a thread while LIGGGHTS runs, it follows the growing dumps and is done a moment
after LIGGGHTS exits, instead of starting then: the parse and write (seconds for a demo case) leave
the case's critical path. It needs a core LIGGGHTS does not use, so it runs beside LIGGGHTS only
when the process may use more cores than the ranks (``beside``); otherwise after, as before.

The store stays atomic either way (``dem_cases.store.write_store`` writes a ``.partial`` and
renames it last): a failed or stopped run abandons the conversion and leaves no store and no
partial file. The parse runs in numba without the GIL; the store's HDF5 writes take it briefly.
"""
from __future__ import annotations

import threading
import time


class Abandoned(Exception):
    """The run the conversion followed did not finish: nothing is to be stored."""


class Conversion:
    """``write(finished, late)`` converts the dumps (``dem_cases.store.write_store`` with those two
    keywords); :meth:`start` before LIGGGHTS, then :meth:`finish` with what the run produced, or
    :meth:`abandon` when it failed."""

    def __init__(self, write, beside: bool):
        self._write = write
        self.beside = beside
        self._finished = threading.Event()
        self._late = None
        self._result = None
        self._error: BaseException | None = None
        self._thread: threading.Thread | None = None
        self.thread_cpu_s = 0.0  # CPU seconds of the conversion (beside: spent while LIGGGHTS ran)

    def start(self) -> "Conversion":
        if self.beside:
            self._thread = threading.Thread(target=self._work, args=(self._finished,), name="dump-conversion",
                                            daemon=True)
            self._thread.start()
        return self

    def _work(self, finished):
        t0 = time.thread_time()
        try:
            self._result = self._write(finished, self._late_values)
        except BaseException as exc:  # handed to the thread that waits on the result
            self._error = exc
        finally:
            self.thread_cpu_s = time.thread_time() - t0

    def _late_values(self):
        if self._late is None:
            raise Abandoned("the run did not finish")
        return self._late

    def finish(self, attrs: dict, thermo: dict | None) -> dict:
        """The writer has exited normally: hand over what it left (attrs, thermo) and return the
        store's summary once the last frame is written (raises what the conversion raised)."""
        self._late = (attrs, thermo)
        if self._thread is None:
            self._work(None)
        else:
            self._finished.set()
            self._thread.join()
        if self._error is not None:
            raise self._error
        return self._result

    @property
    def left_open(self) -> bool:
        """The conversion failed on a full file system and left its HDF5 file open (closing it would
        crash HDF5): the process must end without HDF5's finalisers (``exit_immediately``)."""
        return bool(getattr(self._error, "exit_immediately", False))

    def abandon(self):
        """The run failed or was stopped: end the conversion (its partial file removed); a no-op
        once :meth:`finish` has returned."""
        self._finished.set()
        if self._thread is not None:
            self._thread.join()
