#version 410 core
// Solid lines, or dashed ones for a projector whose tracking is lost.

in float v_along;  // distance along the segment (scene units)

uniform vec4 u_colour;  // line colour, sRGB-encoded 0…1, alpha 1
uniform float u_dash;   // dash period (scene units); 0 draws solid lines

out vec4 colour;

void main() {
    if (u_dash > 0.0 && fract(v_along / u_dash) > 0.5) discard;
    colour = u_colour;
}
