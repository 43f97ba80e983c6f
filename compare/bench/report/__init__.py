"""The report: its sections, plots and findings, read from records (never running a case itself). ``writer``
assembles the document; ``costs`` and ``verdicts`` turn sweep records into decided rankings.
"""
