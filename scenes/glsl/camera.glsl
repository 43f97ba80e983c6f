// The camera convention of scenes/camera.py: the GLSL twin of Camera.directions
// (the same operations in the same order, in double as numpy computes; tests
// hold the two to each other).

// The unit ray through the centre of pixel (column, row from the top) of an
// image of `size` pixels, for a camera with frame forward, right, up and
// tan(fov / 2) = tanHalfFov: (f + x r + y u) / sqrt(1 + x^2 + y^2).
dvec3 cameraRay(ivec2 pixel, ivec2 size, double tanHalfFov, dvec3 forward, dvec3 right, dvec3 up) {
    double width = double(size.x), height = double(size.y);
    double x = ((double(pixel.x) + 0.5LF) / width * 2.0LF - 1.0LF) * tanHalfFov * width / height;
    double y = (1.0LF - (double(pixel.y) + 0.5LF) / height * 2.0LF) * tanHalfFov;
    dvec3 d = forward + x * right + y * up;
    return d * (1.0LF / sqrt(1.0LF + x * x + y * y));
}

// The thin lens's ray of that pixel through one lens point (twin of Camera.lens_rays' directions): the pinhole
// ray's image-plane coordinates shifted by shift = aperture * lens point / focus, then made unit.
dvec3 lensRay(ivec2 pixel, ivec2 size, double tanHalfFov, dvec2 shift, dvec3 forward, dvec3 right, dvec3 up) {
    double width = double(size.x), height = double(size.y);
    double x = ((double(pixel.x) + 0.5LF) / width * 2.0LF - 1.0LF) * tanHalfFov * width / height - shift.x;
    double y = (1.0LF - (double(pixel.y) + 0.5LF) / height * 2.0LF) * tanHalfFov - shift.y;
    dvec3 d = forward + x * right + y * up;
    return d / sqrt(1.0LF + x * x + y * y);
}
