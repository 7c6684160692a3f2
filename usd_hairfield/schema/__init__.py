"""Schemas: every USD name (``tokens``), plugin registration (``plugin``), authoring (``authoring``).

Nothing is imported here on purpose: the numpy-only stages import ``tokens`` and must not pull in
``pxr`` with it. Use ``usd_hairfield.schema.plugin`` and ``usd_hairfield.schema.authoring`` directly.
"""
