// Shading of the lit scene: the GLSL twin of scenes/lighting.py, whose
// glsl_defines() are its constants (MAX_LIGHTS, LIGHT_POSITIONS_LIST,
// LIGHT_INTENSITY, AMBIENT, ALBEDO, GROUND_ALBEDO, REFLECTIVITY, SKY), passed
// to the shader loader as defines. Needs `real` and `real3`.

const real3 LIGHT_POSITIONS[MAX_LIGHTS] = real3[MAX_LIGHTS](LIGHT_POSITIONS_LIST);

// Linear radiance of a surface point: ambient (times ao) plus, for each of
// the first `lights` point lights, Lambert's cosine law times inverse-square
// falloff times the fraction of that light the point sees (visibility[k]).
real3 radianceAt(real3 p, real3 n, bool onGround, int lights, real visibility[MAX_LIGHTS], real ao) {
    real irradiance = AMBIENT * ao;
    for (int k = 0; k < lights; ++k) {
        real3 toLight = LIGHT_POSITIONS[k] - p;
        real d2 = dot(toLight, toLight);
        real cosine = max(dot(n, toLight), real(0)) / sqrt(d2);
        irradiance += (real(1) - AMBIENT) * LIGHT_INTENSITY * cosine / d2 * visibility[k];
    }
    return (onGround ? GROUND_ALBEDO : ALBEDO) * irradiance;
}

// The tetrahedron mirrors REFLECTIVITY of what its reflection ray sees; the ground does not reflect.
real3 mixReflection(real3 local, real3 mirrored, bool onGround) {
    real weight = onGround ? real(0) : REFLECTIVITY;
    return (real(1) - weight) * local + weight * mirrored;
}

// The dielectric tetrahedron (twin of scenes.lighting.mix_refraction): reflectance (Fresnel) of its surface's own
// shading, the rest what the refracted ray brings through; the ground is opaque.
real3 mixRefraction(real3 surface, real3 through, real reflectance, bool onGround) {
    real weight = onGround ? real(0) : real(1) - reflectance;
    return (real(1) - weight) * surface + weight * through;
}

// Exact unpolarised Fresnel reflectance at a dielectric interface (twin of scenes.lighting.dielectric): unit d
// arriving, unit outward normal n of the solid of index ior; entering when d . n < 0. Returns the reflectance
// (1 under total internal reflection) and sets refracted (the mirror direction under total internal reflection).
real dielectric(real3 d, real3 n, real ior, out real3 refracted, out bool entering) {
    real dn = dot(d, n);
    entering = dn < real(0);
    real3 facing = entering ? n : -n;
    real eta = entering ? real(1) / ior : ior;
    real cosI = abs(dn);
    real sin2T = eta * eta * (real(1) - cosI * cosI);
    if (sin2T >= real(1)) {
        refracted = normalize(d + real(2) * cosI * facing);
        return real(1);
    }
    real cosT = sqrt(max(real(1) - sin2T, real(0)));
    real rs = (eta * cosI - cosT) / (eta * cosI + cosT);
    real rp = (cosI - eta * cosT) / (cosI + eta * cosT);
    refracted = normalize(eta * d + (eta * cosI - cosT) * facing);
    return real(0.5) * (rs * rs + rp * rp);
}
