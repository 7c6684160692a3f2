"""The orchestration of the stages for one file:

    USD stage → mesh + constraints → field → roots → hairs → USD layer (+ maps)

:func:`process` is the public entry point (the CLI and studio hooks call it). Its parts:
``jobs`` reads each groomed mesh into a picklable job and solves its field and plan, ``parallel``
spreads that work and the growth over processes and threads, and ``process_file`` runs them in
order and hands each mesh's result to ``io.hair_prim``, which authors it.
"""

from .options import ProcessOptions
from .process_file import process
from .results import MeshResult, ProcessResult

__all__ = ["process", "ProcessOptions", "ProcessResult", "MeshResult"]
