"""Groom stage: follicle-like roots, hair types and hair shapes on a triangle mesh (no ``pxr``)."""

from .budget import bytes_per_hair, check_budget, estimate_hairs  # noqa: F401
from .coat import Coat, CoatPlan, grow_chunk, grow_coat, plan_coat  # noqa: F401
from .presets import MOUSE_REGION_DENSITY, PRESETS, HairType, resolve_types  # noqa: F401
from .request import CoatRequest, DensityPrimvar, Region  # noqa: F401
from .summary import CoatSummary, summarize, summarize_coat  # noqa: F401
