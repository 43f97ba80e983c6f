"""The educational demo: a page to play with the comparison, and the fold animation.

Modules, one concept each:

``params``
    One ``/api/render`` query string -> a validated, bounded :class:`~compare.demo.params.ViewRequest`.
``cache``
    A thread-safe LRU, bounded by entries and bytes (renders, reference frames).
``worker``
    The one thread that owns the GL context and runs renders from a bounded queue.
``comparison``
    What one request renders: the method's frame against the exact reference, as PNGs and figures.
``images``
    PNG encoding and the march step-count heatmap.
``static_files``
    Serving ``static/`` without ever leaving it.
``server``
    The HTTP routes (``python -m compare serve``).
``timeline`` and ``animation``
    The fold animation (``python -m compare animate``): its steps and captions, and its frames.
``screenshot``
    The page in headless Chromium: the README screenshot and the tests' browser helpers.
"""
