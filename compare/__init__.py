"""The library a user imports: the scorer (score), metrics, maps, checks and tolerances, statistics, I/O.
``compare.bench`` is the benchmark harness built on it and ``compare.cli`` the command line on top of both;
neither is imported by the library.
"""
