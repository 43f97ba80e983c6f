"""The per-pixel status codes every renderer, check and report uses: a pixel is a MISS (its ray leaves the
scene), a HIT (it found the surface), or UNRESOLVED (a marcher ran out of steps or precision before it could
decide: never reported as a miss).
"""
MISS, HIT, UNRESOLVED = 0, 1, 2
STATUS_NAMES = {MISS: "miss", HIT: "hit", UNRESOLVED: "unresolved"}
