"""The effects benchmark: one module per effect (its ``UNIT``: judge, pass or fail, matrix rows, tables, claims),
listed in ``units.UNITS``; every technique through every unit's rows, each effect's extra cost and matched sample rays.
"""
