// segscan_downsweep: the segmented scan of each tile of WG*ITEMS elements, continuing the segment
// open at the tile's start with carry = offsets[g]. Modes (params.mode): 0 exclusive, 1 inclusive,
// 2 carry (the value of the monoid product of all earlier elements).
#version 450
#extension GL_GOOGLE_include_directive : require
#include "segscan.glsl"

layout(local_size_x_id = 0) in;
layout(constant_id = 1) const uint ITEMS = 16;
layout(std430, binding = 0) readonly buffer Values { uvec4 values[]; };
layout(std430, binding = 1) readonly buffer Flags { uvec4 flags[]; };
layout(std430, binding = 2) readonly buffer Offsets { uint offsets[]; };
layout(std430, binding = 3) writeonly buffer Output { uvec4 result[]; };

void main() {
    uint g = group_index();
    uint tile = WG * ITEMS;
    if (g * tile >= max(params.n, 1u)) {
        return; // padding of the 2-D grid: the whole workgroup leaves
    }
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
    uint running = segmented_before(p, offsets[g]);
    for (uint k = 0u; k < ITEMS / 4u; ++k) {
        uint q = first + k;
        uint at = group_clamped(q);
        SegGroup e = segmented_group(values[at], flags[at], q);
        uvec4 out_value;
        for (uint c = 0u; c < 4u; ++c) {
            uint before = running;
            running = e.head[c] ? e.value[c] : running + e.value[c];
            out_value[c] = params.mode == SEG_INCLUSIVE ? running
                : params.mode == SEG_EXCLUSIVE ? running - e.value[c] : before;
        }
        if (q * 4u < params.n) {
            result[q] = out_value;
        }
    }
}
