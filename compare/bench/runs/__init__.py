"""Cases run in fresh processes and the records they leave: the sweep, one case, Dask workers, code identity; also
what a sweep needs before it starts (march's eps matched to an error budget) and how its records are read back and
split by machine.
"""
