// segscan_fixup: the second pass of a segmented scan level: the carry into each tile of WG*ITEMS
// elements (carries[g], the next level's carry-mode output, or the chunk carry at the top) added
// to the open[g] first outputs of the tile, those the segment open at its start reaches.
// Groups are strided across the workgroup (consecutive invocations, consecutive 16 bytes); only
// groups that hold open elements are read and written.
#version 450
#extension GL_GOOGLE_include_directive : require
#include "scan.glsl"

layout(local_size_x_id = 0) in;
layout(constant_id = 1) const uint ITEMS = 16;
layout(std430, binding = 0) readonly buffer Carries { uint carries[]; };
layout(std430, binding = 1) readonly buffer Open { uint open[]; };
layout(std430, binding = 2) buffer Output { uvec4 result[]; };

void main() {
    uint g = group_index();
    uint tile = WG * ITEMS;
    if (g * tile >= params.n) {
        return; // padding of the 2-D grid (or nothing to fix)
    }
    uint carry = carries[g];
    uint reach = g * tile + min(open[g], tile);
    if (carry == 0u) {
        return; // nothing to add
    }
    // Only the strided rounds that reach open groups (usually the first alone).
    uint end = min(reach, params.n);
    uint rounds = (end - g * tile + 4u * WG - 1u) / (4u * WG);
    for (uint k = 0u; k < rounds; ++k) {
        uint q = g * (tile / 4u) + k * WG + gl_LocalInvocationID.x;
        uvec4 index = uvec4(q * 4u) + uvec4(0u, 1u, 2u, 3u);
        uvec4 add = uvec4(lessThan(index, uvec4(end))) * carry;
        if (q * 4u < end) {
            result[q] += add;
        }
    }
}
