"""Kept renderers over a camera path: F frames cold and warm, the crossover through the levels, reconciliation.
"""
