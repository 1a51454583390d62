#version 410 core
// The mock-up's triangles; the same program draws the clay pass and every projector pass,
// so each pass rasterises to exactly the same depths (tested with GL_LEQUAL).

layout(location = 0) in vec3 a_position;  // vertex position, world (scene units)
layout(location = 1) in vec3 a_normal;    // unit vertex normal (or face normal), world

uniform mat4 u_clip_from_world;  // orbit camera: view and perspective projection

out vec3 v_world;   // fragment position, world (scene units)
out vec3 v_normal;  // interpolated normal, world (renormalised in the fragment shader)

invariant gl_Position;

void main() {
    v_world = a_position;
    v_normal = a_normal;
    gl_Position = u_clip_from_world * vec4(a_position, 1.0);
}
