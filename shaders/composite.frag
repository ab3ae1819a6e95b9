#version 330 core
// Premultiplied colour from the interface layer; blended with (ONE, ONE_MINUS_SRC_ALPHA).
in vec2 v_uv;
uniform sampler2D u_texture;
out vec4 frag_colour;
void main() {
    frag_colour = texture(u_texture, v_uv);
}
