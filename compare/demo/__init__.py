"""The educational demo: a page to play with the comparison (``python -m compare serve``), the live marcher in the
viewer's browser, and the fold animation (``python -m compare animate``). One concept a module, each saying what
it holds; docs/demo-and-api.md ("How it is built") walks through them.
"""
