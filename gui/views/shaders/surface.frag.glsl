#version 410 core
// Clay pass (u_projected false): two-sided Lambert + ambient under a head light, as
// gui.model.surface.shade. Projector pass (u_projected true): projective texturing of the
// projector's displayed frame, only where the engine's ray cast says that pixel hits
// this fragment; elsewhere the fragment is discarded and the clay shows.

in vec3 v_world;   // fragment position, world (scene units)
in vec3 v_normal;  // interpolated normal, world

uniform vec3 u_light;      // unit vector towards the head light, world
uniform vec3 u_clay;       // surface colour, sRGB-encoded 0…1
uniform float u_ambient;   // ambient share of the clay shading, 0…1
uniform bool u_projected;  // false: clay pass; true: projector pass

uniform sampler2D u_image;     // RGBA8 projector image (display mode, overlay); alpha 0 off the object
uniform sampler2D u_distance;  // R32F ray distance of each pixel's hit (scene units), +inf: no hit
uniform mat3 u_device_from_world;  // Rᵀ of the projector pose the frame was solved at
uniform vec3 u_centre;             // projector centre, world (scene units)
uniform vec4 u_intrinsics;  // fx, fy, cx, cy in pixels of the frame (pixel centres at integers)
uniform vec4 u_distortion;  // OpenCV k1, k2, p1, p2
uniform float u_k3;         // OpenCV k3
uniform float u_tolerance;  // accepted |range − hit distance|, in pixel footprints, at normal incidence
uniform float u_min_cos;    // floor of |cos incidence|: caps the oblique allowance

out vec4 colour;

void main() {
    vec3 n = normalize(v_normal);
    float lambert = abs(dot(n, u_light));
    if (!u_projected) {
        colour = vec4(u_clay * (u_ambient + (1.0 - u_ambient) * lambert), 1.0);
        return;
    }
    vec3 d = u_device_from_world * (v_world - u_centre);
    if (d.z <= 0.0) discard;
    vec2 xy = d.xy / d.z;
    float r2 = dot(xy, xy);
    float radial = 1.0 + r2 * (u_distortion.x + r2 * (u_distortion.y + r2 * u_k3));
    vec2 xyd = xy * radial + vec2(2.0 * u_distortion.z * xy.x * xy.y + u_distortion.w * (r2 + 2.0 * xy.x * xy.x),
                                  u_distortion.z * (r2 + 2.0 * xy.y * xy.y) + 2.0 * u_distortion.w * xy.x * xy.y);
    ivec2 pixel = ivec2(floor(u_intrinsics.xy * xyd + u_intrinsics.zw + 0.5));
    if (any(lessThan(pixel, ivec2(0))) || any(greaterThanEqual(pixel, textureSize(u_distance, 0)))) discard;
    float range = length(v_world - u_centre);
    // the footprint from this fragment's own range: finite, so a +inf texel never matches
    float footprint = range / min(u_intrinsics.x, u_intrinsics.y);
    // ~0.7 px beside its pixel's ray, the fragment's range differs from the hit's by up to
    // 0.7·tan(incidence) footprints on an oblique face: allow tan(incidence) more
    float cosine = max(abs(dot(n, (v_world - u_centre) / range)), u_min_cos);
    float allowed = (u_tolerance + sqrt(1.0 - cosine * cosine) / cosine) * footprint;
    if (!(abs(range - texelFetch(u_distance, pixel, 0).r) <= allowed)) discard;
    vec4 texel = texelFetch(u_image, pixel, 0);
    if (texel.a < 0.5) discard;
    // relief as in the software view: the shape stays readable under the projected image
    colour = vec4(texel.rgb * (0.6 + 0.4 * lambert), 1.0);
}
