"""The work split over forked processes and threads: results in order, inputs inherited, errors raised."""

import functools
import os
import threading
import weakref

import pytest

from usd_hairfield.errors import InputError
from usd_hairfield.pipeline.parallel import cut_range, forked_imap, in_turn, parallel_map


def test_forked_results_come_back_in_order_from_other_processes():
    parent = os.getpid()
    results = list(forked_imap(lambda item: (item * item, os.getpid()), list(range(7)), 3))
    assert [square for square, _ in results] == [i * i for i in range(7)]
    assert parent not in {pid for _, pid in results}
    assert len({pid for _, pid in results}) == 3


def test_forked_workers_inherit_what_cannot_be_pickled():
    lock = threading.Lock()  # a pickled copy would raise: the workers must inherit it via the fork
    assert list(forked_imap(lambda item: (item, lock.locked()), [1, 2], 2)) == [(1, False), (2, False)]


def test_a_worker_error_is_raised_in_the_parent():
    def fail_on_two(item):
        if item == 2:
            raise InputError("two is refused")
        return item

    results = forked_imap(fail_on_two, [0, 1, 2, 3], 2)
    assert next(results) == 0 and next(results) == 1
    with pytest.raises(InputError, match="two is refused"):
        next(results)


def test_parallel_map_keeps_the_order_for_any_jobs():
    items = list(range(5))
    assert parallel_map(abs, items, 1) == parallel_map(abs, items, 3) == items


def test_cut_range_covers_the_range_once():
    pieces = cut_range(10, 17, 3)
    assert pieces[0][0] == 10 and pieces[-1][1] == 17
    assert all(a[1] == b[0] for a, b in zip(pieces, pieces[1:])) and len(pieces) == 3


def test_in_turn_lets_the_function_go_before_the_last_result():
    class Plan:
        """Stands for a coat's plan: what the function holds."""

    plan = Plan()
    gone = weakref.ref(plan)
    asked = []
    results = in_turn(functools.partial(lambda plan, a, b: asked.append(a) or a + b, plan),
                      [(0, 1), (1, 2), (2, 3)])
    del plan
    assert next(results) == 1 and asked == [0]          # each grown when it is asked for
    assert next(results) == 3 and gone() is not None    # the last item is still to come
    assert next(results) == 5
    assert gone() is None                               # gone before the last result is used
    assert list(results) == [] and list(in_turn(abs, [])) == []
