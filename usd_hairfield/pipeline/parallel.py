"""Work side by side: the meshes in worker processes, a coat's chunks in processes or threads.

A hair's curve depends only on its coat's plan and its index, and every result comes back in
order, so the bytes written never depend on ``--jobs`` or on how a coat is cut into pieces.
"""

from __future__ import annotations

import functools
import os

import numpy as np

from ..groom.coat import GROW_BLOCK, Coat, grow_chunk

#: ``--jobs 0`` uses one process per core, at most this many.
MAX_AUTO_JOBS = 4
#: Coats below this many hairs grow in the main process: forking would cost more than it saves.
MIN_PARALLEL_HAIRS = 50_000
#: Threads that grow one chunk's pieces side by side in the main process, and the fewest hairs
#: worth splitting that way (``benchmarks/RESULTS.md``).
GROW_THREADS = min(os.cpu_count() or 1, 2)
MIN_THREADED_HAIRS = 20_000


def worker_count(jobs: int) -> int:
    """The worker processes ``--jobs`` asks for: ``jobs``, or for 0 one per core up to :data:`MAX_AUTO_JOBS`."""
    return jobs or min(os.cpu_count() or 1, MAX_AUTO_JOBS)


def parallel_map(function, items: list, jobs: int) -> list:
    """``[function(item) for item in items]``, in up to ``jobs`` forked worker processes.

    Results come back in order, so the output never depends on ``jobs``. Each item is pickled to
    the worker that takes it next (so uneven items share the workers well); ``function`` must be a
    module-level function.
    """
    if jobs <= 1 or len(items) <= 1:
        return [function(item) for item in items]
    import multiprocessing

    with multiprocessing.get_context("fork").Pool(min(jobs, len(items))) as pool:
        return pool.map(function, items, chunksize=1)


def grow_chunks(mesh, tangent_field, plan, ranges: list[tuple[int, int]], jobs: int, runner=None):
    """An iterator of the coat chunk of every ``(start, stop)`` range, in order, one at a time,
    grown as it is asked for.

    With a ``runner`` (:class:`.distributed.DaskRunner`) every chunk grows as a task on its
    workers, which get the mesh, field and plan once. Else, with ``jobs`` > 1, the chunks grow in
    forked worker processes. Either way a single large range is cut into as many pieces as there
    are workers, grown side by side and joined. In one process each chunk's blocks grow in
    :data:`GROW_THREADS` threads: numpy releases the GIL on the large array operations of the
    shapes, so the cores share the work without copying anything. There only the iterator holds
    the plan, and it lets the plan go once the last chunk has grown (:func:`in_turn`). (Growing
    the next chunk in a thread while the caller writes one was slower on two cores: the growth's
    two threads already keep them busy, ``benchmarks/RESULTS.md``.)
    """
    hairs = sum(stop - start for start, stop in ranges)
    if runner is None and (jobs <= 1 or hairs < MIN_PARALLEL_HAIRS):
        return in_turn(functools.partial(_grow_threaded, mesh, tangent_field, plan), ranges)
    return _grow_in_workers(mesh, tangent_field, plan, ranges, jobs, runner)


def _grow_in_workers(mesh, tangent_field, plan, ranges: list[tuple[int, int]], jobs: int, runner):
    """:func:`grow_chunks` on a runner's workers, or in ``jobs`` forked processes."""
    hairs = sum(stop - start for start, stop in ranges)
    if runner is not None:
        shared = runner.share((mesh, tangent_field, plan))
        workers = runner.slots

        def imap(pieces: list):
            return runner.imap(_grow_shared, [shared] * len(pieces), pieces)
    else:
        workers = jobs

        def imap(pieces: list):
            return forked_imap(lambda piece: grow_chunk(mesh, tangent_field, plan, *piece), pieces, jobs)
    if len(ranges) == 1 and workers > 1 and hairs >= MIN_PARALLEL_HAIRS:
        yield Coat.join(list(imap(cut_range(*ranges[0], workers))))
    else:
        yield from imap(ranges)


def in_turn(function, items: list[tuple]):
    """Yield ``function(*item)`` for every item, in order, each computed when it is asked for;
    ``function`` (and what it holds) is gone by the time the last result is yielded."""
    for item in items[:-1]:
        yield function(*item)
    if items:
        last = function(*items[-1])
        del function
        yield last


def _grow_shared(shared: tuple, piece: tuple[int, int]):
    """A task of :func:`grow_chunks` on a runner: ``shared`` is ``(mesh, field, plan)``."""
    return grow_chunk(*shared, *piece)


def forked_imap(function, items: list, workers: int):
    """Yield ``function(item)`` for every item, in order, computed in up to ``workers`` forked processes.

    ``function`` and everything it refers to (a mesh, a field, a coat's plan) reach the workers
    through the fork itself, shared copy-on-write and never pickled, so it may be a closure; only
    the results are pickled back. Worker ``w`` computes items ``w, w + workers, …`` in turn and
    each result waits in its pipe until the parent reads it, so the parent holds one result at a
    time however many chunks a coat has.
    """
    import multiprocessing

    context = multiprocessing.get_context("fork")
    workers = max(1, min(workers, len(items)))
    processes, pipes = [], []
    try:
        for worker in range(workers):
            receive, send = context.Pipe(duplex=False)
            process = context.Process(target=_serve, args=(function, items[worker::workers], send),
                                      daemon=True)
            process.start()
            send.close()  # the worker holds the only sending end: its exit ends the pipe
            processes.append(process)
            pipes.append(receive)
        for index in range(len(items)):
            try:
                succeeded, value = pipes[index % workers].recv()
            except EOFError:
                raise RuntimeError("a worker process ended without returning its result") from None
            if not succeeded:
                raise value
            yield value
    finally:
        for process in processes:
            if process.is_alive():
                process.terminate()
            process.join()
        for pipe in pipes:
            pipe.close()


def _serve(function, items: list, send) -> None:
    """A worker's loop: send ``(True, result)`` for every item, or ``(False, exception)`` and stop."""
    try:
        for item in items:
            send.send((True, function(item)))
    except BaseException as exc:  # the parent raises it
        send.send((False, exc))
    finally:
        send.close()


def cut_range(start: int, stop: int, parts: int) -> list[tuple[int, int]]:
    """``[start, stop)`` cut into ``parts`` consecutive ranges of (nearly) equal length."""
    cuts = np.linspace(start, stop, parts + 1).astype(np.int64)
    return [(int(a), int(b)) for a, b in zip(cuts[:-1], cuts[1:])]


def _grow_threaded(mesh, tangent_field, plan, start: int, stop: int):
    """One chunk grown by :data:`GROW_THREADS` threads taking its blocks (of at most ``GROW_BLOCK``
    hairs) in turn."""
    if GROW_THREADS <= 1 or stop - start < MIN_THREADED_HAIRS:
        return grow_chunk(mesh, tangent_field, plan, start, stop)
    from concurrent.futures import ThreadPoolExecutor

    # As many blocks for every thread, of one size (up to GROW_BLOCK): the threads finish together
    # (the mouse's 224,339 hairs: four blocks of 56,085, not three of 65,536 and one of 27,731).
    rounds = -(-(stop - start) // (GROW_THREADS * GROW_BLOCK))
    block = -(-(stop - start) // (GROW_THREADS * rounds))
    with ThreadPoolExecutor(GROW_THREADS) as threads:
        return grow_chunk(mesh, tangent_field, plan, start, stop, block, threads.map)
