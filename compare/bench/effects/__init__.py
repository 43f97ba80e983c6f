"""The effects benchmark: every technique through every effect, each effect's extra cost and matched sample rays.
"""
