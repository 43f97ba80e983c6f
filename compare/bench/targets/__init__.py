"""The bench: ours against each peer and against each machine's floors, with the probes that measure a floor.
"""
