// segscan_reduce: the (flag, value) monoid product of each workgroup's tile of WG*ITEMS elements:
// out_flags[g] = any head in the tile, out_values[g] = sum of the tile's values after its last head.
#version 450
#extension GL_GOOGLE_include_directive : require
#include "segscan.glsl"

layout(local_size_x_id = 0) in;
layout(constant_id = 1) const uint ITEMS = 16;
layout(std430, binding = 0) readonly buffer Values { uvec4 values[]; };
layout(std430, binding = 1) readonly buffer Flags { uvec4 flags[]; };
layout(std430, binding = 2) writeonly buffer OutValues { uint out_values[]; };
layout(std430, binding = 3) writeonly buffer OutFlags { uint out_flags[]; };

void main() {
    uint g = group_index();
    uint tile = WG * ITEMS;
    if (g * tile >= params.n) {
        return; // padding of the 2-D grid: the whole workgroup leaves
    }
    // The monoid is not commutative: each invocation combines its own
    // consecutive elements in order.
    uint first = (g * tile + gl_LocalInvocationID.x * ITEMS) / 4u;
    uint f = 0u;
    uint v = 0u;
    for (uint k = 0u; k < ITEMS / 4u; ++k) {
        uint at = group_clamped(first + k);
        SegGroup e = segmented_group(values[at], flags[at], first + k);
        for (uint c = 0u; c < 4u; ++c) {
            v = e.head[c] ? e.value[c] : v + e.value[c];
            f |= e.head[c] ? 1u : 0u;
        }
    }
    SegPrefix p = segmented_tile_scan(f, v);
    if (gl_LocalInvocationID.x == WG - 1u) {
        out_values[g] = p.value;
        out_flags[g] = p.flag;
    }
}
