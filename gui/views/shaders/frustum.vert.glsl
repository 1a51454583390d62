#version 410 core
// Frustum edges as GL_LINES, depth-tested against the mock-up.

layout(location = 0) in vec3 a_position;  // segment end, world (scene units)
layout(location = 1) in float a_along;    // distance from the segment's start (scene units)

uniform mat4 u_clip_from_world;  // orbit camera: view and perspective projection

out float v_along;  // distance along the segment, interpolated, for dashes

void main() {
    v_along = a_along;
    gl_Position = u_clip_from_world * vec4(a_position, 1.0);
}
