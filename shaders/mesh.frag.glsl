#version 430 core
// MeshRenderer: writes colour (texture or flat Lambert of a per-face grey), face id and metric
// camera z into three colour attachments. With NO_FACE_ID_OUTPUT (GlLikelihood's representative
// view) the face id is not written and depth goes to attachment 1: both backends then shade the
// model identically, so they see the same texture and geometry edges.
in float v_depth;
in vec2 v_uv;
flat in int v_face;
flat in vec3 v_normal;

layout(location = 0) out vec4 out_colour;
#ifdef NO_FACE_ID_OUTPUT
layout(location = 1) out float out_depth;
#else
layout(location = 1) out int out_face;
layout(location = 2) out float out_depth;
#endif

// Per face: 1 -> sample u_texture, 0 -> flat shading.
layout(std430, binding = 0) readonly buffer FaceUseTexture { uint face_use_texture[]; };

uniform sampler2D u_texture;
uniform vec3 u_light;       // unit vector towards the light, camera frame
uniform float u_ambient;
uniform bool u_light_textured;

// Golden-ratio sequence: consecutive face ids get well separated greys in [0.35, 0.9].
float faceAlbedo(int face) { return 0.35 + 0.55 * fract(float(face) * 0.6180339887 + 0.1); }

void main() {
  float diffuse = max(dot(normalize(v_normal), u_light), 0.0);
  float shade = u_ambient + (1.0 - u_ambient) * diffuse;
  vec3 colour;
  if (face_use_texture[v_face] != 0u) {
    colour = texture(u_texture, v_uv).rgb;
    if (u_light_textured) colour *= shade;
  } else {
    colour = vec3(faceAlbedo(v_face) * shade);
  }
  out_colour = vec4(colour, 1.0);
#ifndef NO_FACE_ID_OUTPUT
  out_face = v_face;
#endif
  out_depth = v_depth;
}
