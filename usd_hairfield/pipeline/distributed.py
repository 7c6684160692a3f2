"""Run the pipeline's tasks here or on a running Dask distributed scheduler (SPEC §10).

A runner has two operations: ``share(value)`` sends read-only data once (the hair at rest, a mesh
and its coat's plan), ``map(function, *iterables)`` runs ``function`` on every item and returns the
results in order; :class:`DaskRunner`'s ``imap`` does the same lazily, handing over one result at a
time (a coat's chunks, too large to hold together; locally they grow in forks or threads,
``parallel.grow_chunks``). Results come back in order, so the output never depends on where the
tasks ran. :class:`LocalRunner` runs them in this process; :class:`DaskRunner` submits them
to a scheduler (``pip install "usd_hairfield[distributed]"``).
"""

from __future__ import annotations

from collections import deque
from itertools import islice

from ..errors import SchedulerError

#: Seconds to wait for the scheduler before giving up (then nothing has been written).
CONNECT_TIMEOUT = 10
#: Frames a Dask run keeps in flight (their skins are read here, their hair is posed on the workers).
DASK_FRAMES_IN_FLIGHT = 16
#: Tasks :meth:`DaskRunner.imap` keeps submitted ahead of the one being read: the workers hold
#: their results until the client asks for them, so this bounds the workers' memory too.
DASK_TASKS_AHEAD = 4


class LocalRunner:
    """Runs every task in this process, one frame at a time (the least memory)."""

    frames_in_flight = 1

    def share(self, value):
        return value

    def map(self, function, *iterables) -> list:
        return list(map(function, *iterables))

    def close(self) -> None:
        pass


class DaskRunner:
    """Runs tasks on the Dask scheduler at ``address`` (e.g. ``tcp://10.0.0.5:8786``).

    Raises
    ------
    SchedulerError
        ``distributed`` is not installed, or the scheduler does not answer within
        :data:`CONNECT_TIMEOUT` seconds.
    """

    frames_in_flight = DASK_FRAMES_IN_FLIGHT

    def __init__(self, address: str):
        try:
            from distributed import Client
        except ImportError:
            raise SchedulerError('--scheduler needs Dask: pip install "usd_hairfield[distributed]"') from None
        try:
            self.client = Client(address, timeout=CONNECT_TIMEOUT, set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:
            raise SchedulerError(f"cannot reach the Dask scheduler at {address} "
                                 f"({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else 'no answer'})"
                                 ) from None

    def share(self, value):
        return self.client.scatter(value, broadcast=True, hash=False)

    @property
    def slots(self) -> int:
        """Tasks the cluster runs at once (its workers' threads)."""
        return max(1, sum(self.client.nthreads().values()))

    def map(self, function, *iterables) -> list:
        return self.client.gather(self.client.map(function, *iterables, pure=False))

    def imap(self, function, *iterables):
        """Yield ``function(*item)`` in order; only the result being yielded is in this process."""
        items = zip(*iterables)
        pending = deque(self.client.submit(function, *args, pure=False)
                        for args in islice(items, DASK_TASKS_AHEAD + 1))
        while pending:
            result = pending.popleft().result()  # its future goes: the worker may drop the result
            pending.extend(self.client.submit(function, *args, pure=False) for args in islice(items, 1))
            yield result

    def close(self) -> None:
        self.client.close()


def runner(scheduler: str | None):
    """The runner for ``scheduler`` (None: this process)."""
    return DaskRunner(scheduler) if scheduler else LocalRunner()
