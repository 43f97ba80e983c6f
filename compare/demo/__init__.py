"""The educational demo: a page to play with the comparison, and the fold animation.

Modules, one concept each:

``params``
    One ``/api/render`` query string -> a validated, bounded :class:`~compare.demo.params.ViewRequest`.
``limits``
    The server's own limits in one place (client timeouts, the job bound and its estimate, the time limit,
    the handler pool), and ``check_job``, a lit job's cost estimate held to them.
``cache``
    A thread-safe LRU, bounded by entries and bytes (renders, reference frames).
``worker``
    The one thread that runs renders from a bounded queue, and the child process that owns the GL context
    (killed and started again past a job's time limit).
``jobs``
    What that process runs: a view against the exact reference, the lit view, the browser's frame judged.
``comparison``
    What one request renders: the method's frame against the exact reference, as PNGs and figures.
``images``
    PNG encoding and the march step-count heatmap.
``static_files``
    Serving ``static/`` without ever leaving it.
``webgl``
    The live marcher's WebGL2 shaders, translated from the project's GLSL.
``live``
    The live view's requests: its shaders, the lit view, the posted frame, validated at the door.
``server``
    The HTTP routes (``python -m compare serve``).
``timeline`` and ``animation``
    The fold animation (``python -m compare animate``): its steps and captions, and its frames.
``screenshot``
    The page in headless Chromium: the README screenshot and the tests' browser helpers.
"""
