// segscan_reduce: the (flag, value) monoid product of each workgroup's tile:
// out_flags[g] = any head in the tile, out_values[g] = sum of the tile's values after its last head.
#version 450
#extension GL_GOOGLE_include_directive : require
#include "segscan.glsl"

layout(local_size_x_id = 0) in;
layout(std430, binding = 0) readonly buffer Values { uint values[]; };
layout(std430, binding = 1) readonly buffer Flags { uint flags[]; };
layout(std430, binding = 2) writeonly buffer OutValues { uint out_values[]; };
layout(std430, binding = 3) writeonly buffer OutFlags { uint out_flags[]; };

void main() {
    uint g = group_index();
    if (g * WG >= params.n) {
        return; // padding of the 2-D grid: the whole workgroup leaves
    }
    uint i = g * WG + gl_LocalInvocationID.x;
    bool live = i < params.n;
    SegPrefix p = segmented_tile_scan(live ? (flags[i] != 0u ? 1u : 0u) : 0u, live ? values[i] : 0u);
    if (gl_LocalInvocationID.x == WG - 1u) {
        out_values[g] = p.value;
        out_flags[g] = p.flag;
    }
}
