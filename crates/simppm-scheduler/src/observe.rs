//! Observers (conformance tests): every buffer of every level read back and
//! handed over between the steps of the schedule.

use crate::backend::Backend;
use crate::levels::*;
use simppm_search::twins::bfs::{self as level, column, node, PHOTON_ELEMENT_WORDS};

/// One buffer of one level, handed to an observer (test mode).
#[derive(Debug)]
pub struct Snapshot<'a> {
    /// Frontier sequence number (levels and batches in schedule order).
    pub step: u32,
    /// Depth of the children the step produced (the root is depth 0).
    pub depth: u32,
    /// Buffer name.
    pub name: &'static str,
    /// Its words.
    pub words: &'a [u32],
    /// The first query of the step's query group: element and node buffers
    /// hold query indices within the group.
    pub query_base: usize,
    /// The first photon of the step's photon group (photon indices in the
    /// element buffers are within the group).
    pub photon_base: usize,
}

/// Hands every buffer of a level's phase A to the observer.
pub(crate) fn observe_partition<B: Backend>(
    backend: &mut B,
    fr: &Frontier<B>,
    part: &Partition<B>,
    sched: &Schedule<'_>,
    obs: &mut dyn FnMut(Snapshot<'_>),
) -> Result<(), B::Error> {
    let (n, q, p) = (fr.n as usize, fr.q as usize, fr.p as usize);
    let children_n = 2 * n;
    let snapshot = |name, words: &[u32], obs: &mut dyn FnMut(Snapshot<'_>)| {
        obs(Snapshot {
            step: sched.step,
            depth: fr.depth,
            name,
            words,
            query_base: sched.query_base,
            photon_base: sched.photon_base,
        });
    };
    let named: [(&'static str, &B::Buffer, usize); 13] = [
        ("left flags", &part.scratch.flags, q),
        ("query heads", &part.scratch.heads, q),
        ("left ranks", &part.scratch.lrank, q),
        ("partitioned query elements", &part.records.qp, 4 * q),
        ("query children", &part.records.qc, q),
        ("child heads", &part.scratch.heads2, q),
        ("split counts", &part.scratch.split, n),
        ("left photon flags", &part.ranks.fl, p),
        ("right photon flags", &part.ranks.frr, p),
        ("left photon ranks", &part.ranks.rl, p),
        ("right photon ranks", &part.ranks.rr, p),
        ("children", &part.records.children, node::WORDS * children_n),
        (
            "child count scan",
            &part.records.scan,
            column::COUNT * children_n + 1,
        ),
    ];
    for (name, buf, len) in named {
        let words = backend.read(buf, 0, len)?;
        snapshot(name, &words, obs);
    }
    // Boxes of empty children are not written by the reduction.
    let mut words = backend.read(&part.scratch.boxes, 0, 6 * children_n)?;
    let cw = backend.read(&part.records.children, 0, node::WORDS * children_n)?;
    for c in 0..children_n {
        if cw[c * node::WORDS + node::Q_CNT] == 0 {
            words[c * 6..c * 6 + 6].fill(0);
        }
    }
    snapshot("child boxes", &words, obs);
    Ok(())
}

/// Hands every buffer of a level's phase B, and the sums so far, to the
/// observer.
pub(crate) fn observe_next<B: Backend>(
    backend: &mut B,
    fr: &Frontier<B>,
    next: &NextLevel<B>,
    acc: &Accumulators<B>,
    nq: usize,
    sched: &Schedule<'_>,
    obs: &mut dyn FnMut(Snapshot<'_>),
) -> Result<(), B::Error> {
    let named: [(&'static str, &B::Buffer, usize); 10] = [
        (
            "next photon elements",
            &next.pe,
            PHOTON_ELEMENT_WORDS * next.p as usize,
        ),
        ("next photon nodes", &next.pn, next.p as usize),
        (
            "leaf photon elements",
            &next.leaf_pe,
            PHOTON_ELEMENT_WORDS * next.leaf_p as usize,
        ),
        ("next query elements", &next.qe, 4 * next.q as usize),
        ("next query nodes", &next.qn, next.q as usize),
        ("next nodes", &next.nodes, node::WORDS * next.n as usize),
        (
            "leaves",
            &next.leaves,
            level::leaf::WORDS * next.leaves_n as usize,
        ),
        ("flux sums", &acc.sums, 4 * nq),
        ("hits", &acc.hits, nq),
        ("pairs tested", &acc.tested, nq),
    ];
    for (name, buf, len) in named {
        let words = backend.read(buf, 0, len)?;
        obs(Snapshot {
            step: sched.step,
            depth: fr.depth,
            name,
            words: &words,
            query_base: sched.query_base,
            photon_base: sched.photon_base,
        });
    }
    Ok(())
}
