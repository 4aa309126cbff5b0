// Shared body of the box downsweep kernels (segbox_downsweep, segbox_downsweep_far). The
// including kernel declares points[], flags[], carries[], ids[], origin and the output functions
// store_segment_box(segment, lo, hi) (6 words at segment * 6), store_carry_box(i, lo, hi) (8
// words at i * 8) and segment_capacity() (boxes the output holds) first.
#ifndef SIMPPM_SEGBOX_DOWN_GLSL
#define SIMPPM_SEGBOX_DOWN_GLSL

// The downsweep of one tile (see segbox_downsweep.comp).
void box_downsweep() {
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
            store_carry_box(i, lo, hi);
        }
        lo = e[j].flag != 0u ? e[j].lo : min3(lo, e[j].lo);
        hi = e[j].flag != 0u ? e[j].hi : max3(hi, e[j].hi);
        // Inside the output always when the caller's segment count is right; never past it.
        if (segments && ends[j] && segment[j] < segment_capacity()) {
            store_segment_box(segment[j], lo, hi);
        }
    }
}

#endif
