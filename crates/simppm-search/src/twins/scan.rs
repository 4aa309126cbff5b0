//! The scan kernels (`glsl/scan_*.comp`, `glsl/copy_groups.comp`) and their
//! CPU twins: a work-efficient exclusive or inclusive scan, level by level.
//!
//! Push constants of the scan-family kernels (`glsl/common/scan.glsl`):
//! `[n, mode, groups_x, stride]`.

use super::*;

/// Elements in this level.
pub const N: usize = 0;
/// Kernel flavour: 1 inclusive / 0 exclusive for the scans, an output
/// mode for the segmented kernels.
pub const INCLUSIVE: usize = 1;
/// Workgroups per row of the 2-D grid (not used by the twins).
pub const GROUPS_X: usize = 2;
/// Words per input point of the box kernels (0: 6-word boxes).
pub const STRIDE: usize = 3;
/// Push-constant words.
pub const WORDS: u32 = 4;

/// The launch of one level of the scan kernels for `n` elements with tiles
/// of `wg`; `inclusive` selects the downsweep's flavour.
pub fn scan_reduce_launch(n: u32, wg: u32) -> Launch {
    let groups = n.div_ceil(wg);
    Launch {
        buffer_words: vec![n as usize, groups as usize],
        push: vec![n, 0, 0, 0],
        groups,
        prepare: any_input,
    }
}

/// See [`scan_reduce_launch`].
pub fn scan_downsweep_launch(n: u32, wg: u32, inclusive: bool) -> Launch {
    let groups = n.div_ceil(wg).max(1);
    Launch {
        buffer_words: vec![n as usize, groups as usize, n as usize],
        push: vec![n, u32::from(inclusive), 0, 0],
        groups,
        prepare: any_input,
    }
}

/// `scan_reduce.comp`: buffers `[values, partials]`;
/// `partials[g] = Σ values[g·WG .. min(n, g·WG + WG)]` (wrapping).
pub fn scan_reduce(wg: u32, groups: u32, push: &[u32], buffers: &mut [Vec<u32>]) {
    let n = push[scan::N] as usize;
    let wg = wg as usize;
    let (values, rest) = buffers.split_at_mut(1);
    let (values, partials) = (&values[0], &mut rest[0]);
    for g in 0..groups as usize {
        if g * wg >= n {
            continue;
        }
        let end = (g * wg + wg).min(n);
        partials[g] = values[g * wg..end].iter().fold(0u32, |a, &v| a.wrapping_add(v));
    }
}

/// `scan_downsweep.comp`: buffers `[values, offsets, output]`;
/// `output[i] = offsets[g] + Σ values[g·WG ..= i]` (inclusive) or `..< i`.
pub fn scan_downsweep(wg: u32, groups: u32, push: &[u32], buffers: &mut [Vec<u32>]) {
    let n = push[scan::N] as usize;
    let inclusive = push[scan::INCLUSIVE] != 0;
    let wg = wg as usize;
    let (inputs, output) = buffers.split_at_mut(2);
    let (values, offsets, output) = (&inputs[0], &inputs[1], &mut output[0]);
    for g in 0..groups as usize {
        if g * wg >= n.max(1) {
            continue;
        }
        let mut running = offsets[g];
        for i in g * wg..(g * wg + wg).min(n) {
            let before = running;
            running = running.wrapping_add(values[i]);
            output[i] = if inclusive { running } else { before };
        }
    }
}

/// `scan_carry.comp`: buffers `[values, output, carry]`: the carry into the
/// next chunk of a scan longer than one binding, `output[n-1]` plus (for an
/// exclusive scan) `values[n-1]`.
pub fn scan_carry(_wg: u32, _groups: u32, push: &[u32], buffers: &mut [Vec<u32>]) {
    let n = push[scan::N] as usize;
    if n == 0 {
        return;
    }
    let inclusive = push[scan::INCLUSIVE] != 0;
    let add = if inclusive { 0 } else { buffers[0][n - 1] };
    buffers[2][0] = buffers[1][n - 1].wrapping_add(add);
}

/// Launch of [`scan_carry`] on a chunk of `n` elements.
pub fn scan_carry_launch(n: u32, inclusive: bool) -> Launch {
    Launch {
        buffer_words: vec![n.max(1) as usize, n.max(1) as usize, 1],
        push: vec![n, u32::from(inclusive), 0, 0],
        groups: 1,
        prepare: any_input,
    }
}

/// `copy_groups.comp`: buffers `[input, output]`; the first `n` words copied
/// (the bandwidth probe of `simppm bench-kernels`).
pub fn copy_groups(_wg: u32, _groups: u32, push: &[u32], buffers: &mut [Vec<u32>]) {
    let n = push[scan::N] as usize;
    let (input, output) = buffers.split_at_mut(1);
    output[0][..n].copy_from_slice(&input[0][..n]);
}

/// Launch of [`copy_groups`] on `n` words with tiles of `wg`.
pub fn copy_groups_launch(n: u32, wg: u32) -> Launch {
    Launch {
        buffer_words: vec![n as usize, n as usize],
        push: vec![n, 0, 0, 0],
        groups: n.div_ceil(wg),
        prepare: any_input,
    }
}

/// The levels of a device-wide scan of `n` elements with tiles of `wg`:
/// `[n, ⌈n/wg⌉, ⌈n/wg²⌉, …]` down to the first level that fits one tile.
/// Shared by the Vulkan drivers and the twin schedules ([`scan_device`],
/// [`segscan_device`], [`segbox_device`]), so both run the same levels.
pub fn scan_levels(n: u32, wg: u32) -> Vec<u32> {
    let mut levels = vec![n];
    while *levels.last().unwrap_or(&0) > wg {
        let last = *levels.last().unwrap_or(&0);
        levels.push(last.div_ceil(wg));
    }
    levels
}

/// The whole device-wide scan on the CPU, by the same schedule and twins as
/// the GPU: reduce every level, then downsweep from the top. Returns the
/// output and the per-level scanned partials (for intermediate comparisons).
pub fn scan_device(values: &[u32], wg: u32, inclusive: bool) -> (Vec<u32>, Vec<Vec<u32>>) {
    let n = values.len() as u32;
    let levels = scan_levels(n, wg);
    // sums[j] holds level j's values (level 0: the input).
    let mut sums: Vec<Vec<u32>> = vec![values.to_vec()];
    for j in 1..levels.len() {
        let mut bufs = vec![std::mem::take(&mut sums[j - 1]), vec![0u32; levels[j] as usize]];
        scan_reduce(wg, levels[j], &[levels[j - 1], 0, 0, 0], &mut bufs);
        sums[j - 1] = std::mem::take(&mut bufs[0]);
        sums.push(std::mem::take(&mut bufs[1]));
    }
    // Downsweep from the top: scanned[j] = exclusive scan of level j.
    let top = levels.len() - 1;
    let mut offsets = vec![0u32];
    let mut scanned = vec![Vec::new(); levels.len()];
    for j in (0..=top).rev() {
        let groups = levels[j].div_ceil(wg).max(1);
        let incl = j == 0 && inclusive;
        let mut bufs = vec![
            std::mem::take(&mut sums[j]),
            std::mem::take(&mut offsets),
            vec![0u32; levels[j] as usize],
        ];
        scan_downsweep(wg, groups, &[levels[j], u32::from(incl), 0, 0], &mut bufs);
        scanned[j] = std::mem::take(&mut bufs[2]);
        offsets = scanned[j].clone();
    }
    let out = std::mem::take(&mut scanned[0]);
    (out, scanned)
}

/// The sequential oracle: a plain loop.
pub fn scan_sequential(values: &[u32], inclusive: bool) -> Vec<u32> {
    running_sums(values, std::iter::repeat(false), inclusive)
}

/// Running sums restarting at every head: the loop both sequential oracles share.
pub(crate) fn running_sums(values: &[u32], heads: impl Iterator<Item = bool>, inclusive: bool) -> Vec<u32> {
    let mut running = 0u32;
    values
        .iter()
        .zip(heads)
        .map(|(&v, head)| {
            if head {
                running = 0;
            }
            let before = running;
            running = running.wrapping_add(v);
            if inclusive {
                running
            } else {
                before
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn device_scan_twin_matches_the_sequential_loop() {
        for n in [0u32, 1, 7, 255, 256, 257, 65536, 65537, 300_000] {
            let values: Vec<u32> = (0..n).map(|i| i.wrapping_mul(2_654_435_761) >> 7).collect();
            for inclusive in [false, true] {
                let (out, _) = scan_device(&values, 256, inclusive);
                assert_eq!(out, scan_sequential(&values, inclusive), "n = {n}");
            }
        }
        // iota: exclusive scan gives the triangular numbers.
        let iota: Vec<u32> = (0..1000).collect();
        let (out, _) = scan_device(&iota, 64, false);
        assert!(out
            .iter()
            .enumerate()
            .all(|(i, &v)| v as usize == i * i.saturating_sub(1) / 2));
    }
}
