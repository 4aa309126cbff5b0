// segbox_downsweep: the segmented box scan of each tile of WG*ITEMS points, continuing the segment
// open at the tile's start with carries[g] (an 8-word box). Mode BOX_SEGMENTS (level 0): the box of
// every segment, written to out[segment] (6 words) at its last element (and at the range's last
// element, where a later chunk may go on with the segment and overwrite it). Mode BOX_CARRY
// (above): out[i] = the 8-word box of the product of elements 0..i-1. Either may carry the
// BOX_CONTINUED bit.
#version 450
#extension GL_GOOGLE_include_directive : require
#extension GL_EXT_control_flow_attributes : require
#include "segbox.glsl"

layout(local_size_x_id = 0) in;
layout(std430, binding = 0) readonly buffer Points { vec4 points[]; };
layout(std430, binding = 1) readonly buffer Flags { uvec4 flags[]; };
layout(std430, binding = 2) readonly buffer Carries { vec4 carries[]; };
// Inclusive scan of the flags (level 0 only): the segment of i is ids[i] - (origin != 0 ? 1 : 0),
// where origin is the flag of element 0 of the whole reduction (this range's own element 0 when
// it is not a later chunk).
layout(std430, binding = 3) readonly buffer SegmentIds { uvec4 ids[]; };
layout(std430, binding = 4) readonly buffer Origin { uint origin; };
layout(std430, binding = 5) writeonly buffer Output { uint result[]; };

void store_words(uint o, vec3 v) {
    result[o] = floatBitsToUint(v.x);
    result[o + 1u] = floatBitsToUint(v.y);
    result[o + 2u] = floatBitsToUint(v.z);
}

void main() {
    uint g = group_index();
    uint tile = WG * ITEMS;
    if (g * tile >= max(params.n, 1u)) {
        return; // padding of the 2-D grid: the whole workgroup leaves
    }
    uint first = g * tile + gl_LocalInvocationID.x * ITEMS;
    uint last = max(params.n, 1u) - 1u;
    uint words = params.stride != 0u ? params.stride : BOX_WORDS;
    bool segments = (params.mode & 1u) == BOX_SEGMENTS;
    // The invocation's points, loaded once, and whether a head follows each (a segment ends there).
    FlagBox e[ITEMS];
    bool ends[ITEMS];
    uint segment[ITEMS];
    FlagBox mine = box_identity();
    uint base = origin != 0u ? 1u : 0u;
    // The flags of the invocation's groups and of the group after them.
    uvec4 fs[ITEMS / 4u + 1u];
    [[unroll]] for (uint k = 0u; k <= ITEMS / 4u; ++k) {
        uint q = first / 4u + k;
        fs[k] = flags[group_clamped(q)] * group_live(q);
    }
    [[unroll]] for (uint k = 0u; k < ITEMS / 4u; ++k) {
        uint q = first / 4u + k;
        uvec4 f = fs[k];
        uvec4 id = ids[group_clamped(q)];
        [[unroll]] for (uint c = 0u; c < 4u; ++c) {
            uint i = q * 4u + c;
            uint at = min(i, last) * (words / 4u);
            vec4 a = points[at];
            vec4 b = vec4(0.0);
            if (params.stride == 0u) {
                b = points[at + 1u];
            }
            uint j = 4u * k + c;
            e[j] = box_element(i, f[c], a, b);
            mine = box_combine(mine, e[j]);
            uint following = c < 3u ? f[c + 1u] : fs[k + 1u].x;
            ends[j] = i < params.n && (i + 1u == params.n || following != 0u);
            segment[j] = id[c] - base;
        }
    }
    FlagBox total;
    FlagBox before = segmented_box_tile_scan(mine, total);
    // The product before this invocation's first point, the tile's carry folded in:
    // (carry) . before, whose box is before's own when it holds a head.
    vec3 carry_lo = carries[2u * g].xyz;
    vec3 carry_hi = carries[2u * g + 1u].xyz;
    vec3 lo = before.flag != 0u ? before.lo : min3(carry_lo, before.lo);
    vec3 hi = before.flag != 0u ? before.hi : max3(carry_hi, before.hi);
    [[unroll]] for (uint j = 0u; j < ITEMS; ++j) {
        uint i = first + j;
        if (!segments && i < params.n) {
            uint o = i * BOX_WORDS;
            store_words(o, lo);
            result[o + 3u] = 0u;
            store_words(o + 4u, hi);
            result[o + 7u] = 0u;
        }
        lo = e[j].flag != 0u ? e[j].lo : min3(lo, e[j].lo);
        hi = e[j].flag != 0u ? e[j].hi : max3(hi, e[j].hi);
        // Inside the output always when the caller's segment count is right; never past it.
        if (segments && ends[j] && segment[j] < uint(result.length()) / 6u) {
            uint o = segment[j] * 6u;
            store_words(o, lo);
            store_words(o + 3u, hi);
        }
    }
}
