//! The stream compaction kernels (`glsl/compact_*.comp`) and their CPU twins.

use super::*;

/// `compact_scatter.comp`: buffers `[flags, offsets, indices, count]`; every
/// flagged element writes its index to `indices[offsets[i]]` (offsets: the
/// exclusive scan of the flags as 0/1), and `count[0]` the number kept.
pub fn compact_scatter(wg: u32, groups: u32, push: &[u32], buffers: &mut [Vec<u32>]) {
    let n = push[scan::N] as usize;
    let wg = wg as usize;
    let (inputs, outputs) = buffers.split_at_mut(2);
    let (flags, offsets) = (&inputs[0], &inputs[1]);
    let (indices, count) = outputs.split_at_mut(1);
    if n == 0 {
        count[0][0] = 0;
        return;
    }
    for g in 0..groups as usize {
        for i in g * wg..(g * wg + wg).min(n) {
            let keep = flags[i] != 0;
            if keep && (offsets[i] as usize) < n {
                indices[0][offsets[i] as usize] = i as u32;
            }
            if i == n - 1 {
                count[0][0] = offsets[i].wrapping_add(u32::from(keep));
            }
        }
    }
}

/// `compact_downsweep.comp`: buffers `[flags, offsets, indices, count]`;
/// the scan downsweep of the flags (0 or 1) from the tile offsets of the
/// level above, each set flag writing its index at its offset (never past
/// `n`), and at the last tile the count (its offset plus its flags).
pub fn compact_downsweep(wg: u32, groups: u32, push: &[u32], buffers: &mut [Vec<u32>]) {
    let n = push[scan::N];
    let (inputs, outputs) = buffers.split_at_mut(2);
    let (indices, count) = outputs.split_at_mut(1);
    compact_tiles(
        wg,
        groups,
        n,
        0,
        n,
        &inputs[0],
        &inputs[1],
        &mut indices[0],
        &mut count[0],
    );
}

/// `compact_downsweep_far.comp`: buffers `[flags, offsets, target, count,
/// indices]`, where `target` holds the device address of `indices` (not
/// read here) and its length in words (word 2): one chunk of a compaction
/// past one binding, its indices starting at push word `STRIDE`.
pub fn compact_downsweep_far(wg: u32, groups: u32, push: &[u32], buffers: &mut [Vec<u32>]) {
    let n = push[scan::N];
    let base = push[scan::STRIDE];
    let capacity = buffers[2][2];
    let (inputs, outputs) = buffers.split_at_mut(3);
    let (count, indices) = outputs.split_at_mut(1);
    compact_tiles(
        wg,
        groups,
        n,
        base,
        capacity,
        &inputs[0],
        &inputs[1],
        &mut indices[0],
        &mut count[0],
    );
}

/// The tiles of the fused compaction kernels: kept element i goes to
/// `indices[position]` as `base + i` when the position is below `capacity`.
#[allow(clippy::too_many_arguments)]
fn compact_tiles(
    wg: u32,
    groups: u32,
    n: u32,
    base: u32,
    capacity: u32,
    flags: &[u32],
    offsets: &[u32],
    indices: &mut [u32],
    count: &mut [u32],
) {
    let (n, wg) = (n as usize, wg as usize);
    for g in 0..groups as usize {
        if g * wg >= n.max(1) {
            continue;
        }
        let mut running = offsets[g];
        for (i, &f) in flags.iter().enumerate().take((g * wg + wg).min(n)).skip(g * wg) {
            if f != 0 && running < capacity {
                indices[running as usize] = base.wrapping_add(i as u32);
            }
            running = running.wrapping_add(f);
        }
        if n == 0 || (g * wg + wg) >= n {
            count[0] = running;
        }
    }
}

/// Launch of [`compact_downsweep`] on `n` flags: one level (offsets zero).
pub fn compact_downsweep_launch(n: u32, wg: u32) -> Launch {
    let groups = n.div_ceil(wg).max(1);
    Launch {
        buffer_words: vec![n as usize, groups as usize, n.max(1) as usize, 1],
        push: vec![n, 0, 0, 0],
        groups,
        prepare: |buffers, tile| {
            for f in buffers[0].iter_mut() {
                *f = u32::from(*f % 3 == 0);
            }
            // Tile offsets consistent with the flags: the exclusive scan of the tile counts.
            let sums: Vec<u32> = buffers[0]
                .chunks(tile.max(1) as usize)
                .map(|c| c.iter().sum())
                .collect();
            let scanned = scan_sequential(&sums, false);
            for (o, s) in buffers[1]
                .iter_mut()
                .zip(scanned.iter().chain(std::iter::repeat(&0)))
            {
                *o = *s;
            }
        },
    }
}

/// Launch of [`compact_scatter`] on `n` flags; `prepare` makes the offsets
/// the exclusive scan of the flags, as the compaction driver does.
pub fn compact_scatter_launch(n: u32, wg: u32) -> Launch {
    Launch {
        buffer_words: vec![n as usize, n as usize, n.max(1) as usize, 1],
        push: vec![n, 0, 0, 0],
        groups: n.div_ceil(wg).max(1),
        prepare: |buffers, _| {
            let flags: Vec<u32> = buffers[0].iter().map(|&f| u32::from(f != 0)).collect();
            buffers[1] = scan_sequential(&flags, false);
        },
    }
}

/// The sequential oracle of stream compaction: the indices of the flagged elements.
pub fn compact_sequential(flags: &[u32]) -> Vec<u32> {
    (0..flags.len() as u32)
        .filter(|&i| flags[i as usize] != 0)
        .collect()
}
