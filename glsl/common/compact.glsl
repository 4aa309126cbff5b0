// Shared body of the fused compaction kernels (compact_downsweep, compact_downsweep_far): the scan
// downsweep of a tile of WG*ITEMS flags (0 or 1) from its offset, each set flag handed to
// keep(position, index) as the scan finds it, and the count after the tile holding element n - 1.
// The including kernel declares flags[], offsets[], count[] and keep() first.
#ifndef SIMPPM_COMPACT_GLSL
#define SIMPPM_COMPACT_GLSL

// `base`: the index of this range's element 0 (a chunk's start).
void compact_tile(uint base) {
    uint g = group_index();
    uint tile = WG * ITEMS;
    if (g * tile >= max(params.n, 1u)) {
        return; // padding of the 2-D grid: the whole workgroup leaves
    }
    uint first = (g * tile + gl_LocalInvocationID.x * ITEMS) / 4u;
    uvec4 x[ITEMS / 4u];
    uint total = 0u;
    [[unroll]] for (uint k = 0u; k < ITEMS / 4u; ++k) {
        x[k] = flags[group_clamped(first + k)] * group_live(first + k);
        total += x[k].x + x[k].y + x[k].z + x[k].w;
    }
    uint running = offsets[g] + tile_exclusive_sum(total);
    [[unroll]] for (uint k = 0u; k < ITEMS / 4u; ++k) {
        [[unroll]] for (uint c = 0u; c < 4u; ++c) {
            if (x[k][c] != 0u) {
                keep(running, base + (first + k) * 4u + c);
            }
            running += x[k][c];
        }
    }
    uint last = max(params.n, 1u) - 1u;
    if (last >= first * 4u && last < first * 4u + ITEMS) {
        count[0] = running; // everything up to this invocation's end, which holds element n - 1
    }
}

#endif
