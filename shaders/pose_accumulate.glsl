// pose_accumulate.glsl — a layer's accumulation of its contributors (Q2, Q3) and the L6
// pass-through read of last tick's pose, shared by sample_blend_joint (pose_sample_blend.glsl) and
// pose_one_layer.comp so that both make the same operations. After pose_common.glsl and
// pose_math.glsl.

// Q2: acc = w*v for the first contributor, then acc += w*v.
vec3 add_linear(vec3 acc, vec3 v, float w, bool first) {
  precise vec3 o = first ? w * v : acc + w * v;
  return o;
}

// Q3: acc += w * (dot(acc, q) < 0 ? -q : q); the first contributor sets acc = w*q.
vec4 add_rotation(vec4 acc, vec4 q, float w, bool first) {
  if (first) {
    precise vec4 f = w * q;
    return f;
  }
  float sw = quat_dot(acc, q) < 0.0 ? -w : w;
  precise vec4 o = acc + sw * q;
  return o;
}

vec3 v3(float a[3]) { return vec3(a[0], a[1], a[2]); }
vec4 v4(float a[4]) { return vec4(a[0], a[1], a[2], a[3]); }

// Last tick's pose (L6), read where a property first passes through (one override layer).
void read_pass_through(inout bool read, uint idx, inout vec3 t, inout vec4 r, inout vec3 s) {
  if (read) return;
  PoseTransform q = local_poses[idx];
  t = v3(q.t);
  r = v4(q.r);
  s = v3(q.s);
  read = true;
}
