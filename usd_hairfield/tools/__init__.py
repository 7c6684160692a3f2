"""The console tools that read a groomed stage back: ``usdhair inspect`` and ``usdhair preview``.

:mod:`.inspect_coat` reports what a groomed file holds (:func:`~.inspect_coat.inspect_file`);
:mod:`.preview` renders it to a picture (:func:`~.preview.render_preview`). They sit on the top
floor beside the authoring API: they read what the stages wrote and nothing below imports them.
"""
