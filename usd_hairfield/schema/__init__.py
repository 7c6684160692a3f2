"""Schemas, the ground floor: every USD name (``tokens``), every value's rule (``rules``), plugin
registration (``plugin``).

Nothing is imported here on purpose: the numpy-only stages import ``tokens`` and ``rules`` and must
not pull in ``pxr`` with them. Use ``usd_hairfield.schema.plugin`` directly; the authoring API is
``usd_hairfield.authoring``.
"""
