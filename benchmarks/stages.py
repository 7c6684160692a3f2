"""Per-stage wall times, CPU seconds and page faults of one ``usd_hairfield.process`` run, as a whole process.

Run from the repository root: ``python benchmarks/stages.py FILE [HAIR_LAYER]``. Prints one JSON line
``{"import": s, "read": s, "field": s, "plan": s, "grow": s, "write": s, "save": s, "total": s,
"cpu": {stage: s}, "faults": {stage: n}}``: wall seconds per stage, then the CPU seconds of all the
process's threads and the minor page faults (fresh memory touched) during each stage.

The stages are timed by wrapping the very functions ``usd_hairfield.process`` calls, so the numbers are
those of the real pipeline, not of a copy of it.
"""

from __future__ import annotations

import json
import resource
import sys
import time
from collections import defaultdict
from pathlib import Path

START = time.perf_counter()
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from usd_hairfield.io import hair_prim, layers  # noqa: E402
from usd_hairfield.pipeline import jobs, parallel, process, process_file  # noqa: E402

TIMES: dict = defaultdict(float)
CPU: dict = defaultdict(float)
FAULTS: dict = defaultdict(int)


def _faults() -> int:
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt


def _timed(stage: str, function):
    def wrapper(*args, **kwargs):
        begin, cpu, faults = time.perf_counter(), time.process_time(), _faults()
        try:
            return function(*args, **kwargs)
        finally:
            TIMES[stage] += time.perf_counter() - begin
            CPU[stage] += time.process_time() - cpu
            FAULTS[stage] += _faults() - faults
    return wrapper


def main(argv: list[str]) -> int:
    imported = time.perf_counter()
    # Each function is wrapped in the module that calls it.
    for module, name, stage in ((process_file, "read_job", "read"), (jobs, "solve_field", "field"),
                                (jobs, "plan_coat", "plan"), (parallel, "grow_chunk", "grow"),
                                (hair_prim, "define_curves", "write"), (layers, "save_layers", "save")):
        setattr(module, name, _timed(stage, getattr(module, name)))
    process(argv[0], argv[1] if len(argv) > 1 else None)
    end = time.perf_counter()
    # define_curves authors into the in-memory layer; the points of static coats are part of it.
    stages = ("read", "field", "plan", "grow", "write", "save")
    result = {"import": imported - START, **{k: TIMES[k] for k in stages}, "total": end - START}
    print(json.dumps({**{k: round(v, 4) for k, v in result.items()},
                      "cpu": {k: round(CPU[k], 3) for k in stages}, "faults": {k: FAULTS[k] for k in stages}}))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
