"""The educational demo: a page to play with the comparison, and the fold animation.

Modules, one concept each:

``params``
    Every query parameter declared once (a technique's settings from its ``SETTINGS``) and the one parser of
    the server's queries: ``/api/render``, ``/api/lit``, ``/api/live/shader``.
``limits``
    Every bound in one place, with its reason (what a request may name, its head, client timeouts, the job
    bound and its estimate, the time limit), and ``check_job``, a lit job's cost estimate held to them.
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
    Serving ``static/`` without ever leaving it (Starlette's StaticFiles, stricter).
``webgl``
    The live marcher's WebGL2 shaders, translated from the project's GLSL.
``live``
    The live view's server side: its config, the lit view's bounds, the posted frame validated at the door.
``door``
    What every connection passes before a route: the acceptor (health probes answered on its thread),
    uvicorn's protocol with the head deadline, and the refusals no route makes, all in JSON.
``server``
    The Starlette routes served by uvicorn (``python -m compare serve``).
``timeline`` and ``animation``
    The fold animation (``python -m compare animate``): its steps and captions, and its frames.
``screenshot``
    The page in headless Chromium: the README screenshot and the tests' browser helpers.
"""
