// segscan_local: the first pass of a segmented scan level (scan, then fix up): each tile of
// WG*ITEMS elements scanned on its own, as if the tile started a segment, into `result` (modes:
// 0 exclusive, 1 inclusive, 2 carry: the value of the monoid product of the tile's earlier
// elements); the tile's product to out_values[g] / out_flags[g] (the next level's input); and
// open[g], how many of the tile's first elements the segment open at the tile's start reaches
// (their outputs lack the carry into the tile, which segscan_fixup adds once the level above is
// done): up to the first head, and in carry mode the head itself.
//
// Each element is read once and written once here; the fix-up touches only the open prefixes,
// so a level moves 12 bytes an element plus 8 per element in open prefixes, against 20 for a
// reduce-then-scan pass pair.
#version 450
#extension GL_GOOGLE_include_directive : require
#include "segscan.glsl"

layout(local_size_x_id = 0) in;
layout(constant_id = 1) const uint ITEMS = 16;
layout(std430, binding = 0) readonly buffer Values { uvec4 values[]; };
layout(std430, binding = 1) readonly buffer Flags { uvec4 flags[]; };
layout(std430, binding = 2) writeonly buffer Output { uvec4 result[]; };
layout(std430, binding = 3) writeonly buffer OutValues { uint out_values[]; };
layout(std430, binding = 4) writeonly buffer OutFlags { uint out_flags[]; };
layout(std430, binding = 5) writeonly buffer Open { uint open[]; };

const uint GROUPS = ITEMS / 4u;

void main() {
    uint g = group_index();
    uint tile = WG * ITEMS;
    if (g * tile >= max(params.n, 1u)) {
        return; // padding of the 2-D grid: the whole workgroup leaves
    }
    uint local_first = gl_LocalInvocationID.x * ITEMS;
    uint first = (g * tile + local_first) / 4u;
    // The invocation's elements, loaded once; their product and first head.
    SegGroup e[GROUPS];
    uint f = 0u;
    uint v = 0u;
    uint first_head = SEG_NO_HEAD;
    for (uint k = 0u; k < GROUPS; ++k) {
        uint at = group_clamped(first + k);
        e[k] = segmented_group(values[at], flags[at], first + k);
        for (uint c = 0u; c < 4u; ++c) {
            bool h = e[k].head[c];
            v = h ? e[k].value[c] : v + e[k].value[c];
            f |= h ? 1u : 0u;
            first_head = h ? min(first_head, local_first + 4u * k + c) : first_head;
        }
    }
    uint tile_first;
    SegPrefix p = segmented_tile_scan(f, v, first_head, tile_first);
    uint running = segmented_before(p, 0u);
    for (uint k = 0u; k < GROUPS; ++k) {
        uvec4 out_value;
        for (uint c = 0u; c < 4u; ++c) {
            uint x = e[k].value[c];
            uint before = running;
            running = e[k].head[c] ? x : running + x;
            out_value[c] = params.mode == SEG_INCLUSIVE ? running
                : params.mode == SEG_EXCLUSIVE ? running - x : before;
        }
        if ((first + k) * 4u < params.n) {
            result[first + k] = out_value;
        }
    }
    if (gl_LocalInvocationID.x == WG - 1u && g * tile < params.n) {
        out_values[g] = p.value;
        out_flags[g] = p.flag;
        uint count = min(tile, params.n - g * tile);
        uint reach = tile_first == SEG_NO_HEAD ? count : tile_first + (params.mode == SEG_CARRY ? 1u : 0u);
        open[g] = min(reach, count);
    }
}
