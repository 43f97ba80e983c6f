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
