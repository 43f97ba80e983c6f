// Where a ray leaves the box lo..hi (0 if it misses it or it lies behind): the lit march's and the raster
// glow's bound on how far a ray is followed. Needs `real` and `real3`.
real boxExit(real3 o, real3 d, real3 lo, real3 hi) {
    real3 inv = real3(1) / mix(d, real3(1e-30), equal(d, real3(0)));  // no 0 * inf
    real3 a = (lo - o) * inv, b = (hi - o) * inv;
    real3 near = min(a, b), far = max(a, b);
    real enter = max(max(near.x, near.y), near.z), leave = min(min(far.x, far.y), far.z);
    return (enter > leave || leave < real(0)) ? real(0) : leave;
}
