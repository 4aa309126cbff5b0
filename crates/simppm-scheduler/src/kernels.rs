//! The level kernels: one table of their shaders (`glsl/<name>.comp`),
//! bindings, workgroup sizes and CPU twins, which the CPU backend runs and
//! the Vulkan backend builds its pipelines from.

use simppm_search::twins::bfs as level;

/// The level kernels, by name (`glsl/<name>.comp`) and CPU twin.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum LevelKernel {
    /// [`level::split`].
    Split,
    /// [`level::query_scatter`].
    QueryScatter,
    /// [`level::photon_flags`].
    PhotonFlags,
    /// [`level::children`].
    Children,
    /// [`level::totals`].
    Totals,
    /// [`level::photon_scatter`].
    PhotonScatter,
    /// [`level::query_compact`].
    QueryCompact,
    /// [`level::node_compact`].
    NodeCompact,
    /// [`level::radiance`].
    Radiance,
    /// [`level::rebase`].
    Rebase,
}

/// Invocations per workgroup of the element kernels.
pub const ELEMENT_WORKGROUP: u32 = 256;
pub use simppm_search::twins::bfs::{RADIANCE_PHOTONS, RADIANCE_WORKGROUP};

impl LevelKernel {
    /// Every level kernel.
    pub const ALL: [LevelKernel; 10] = [
        Self::Split,
        Self::QueryScatter,
        Self::PhotonFlags,
        Self::Children,
        Self::Totals,
        Self::PhotonScatter,
        Self::QueryCompact,
        Self::NodeCompact,
        Self::Radiance,
        Self::Rebase,
    ];

    /// The shader's file stem.
    pub fn name(self) -> &'static str {
        match self {
            Self::Split => "bfs_split",
            Self::QueryScatter => "bfs_query_scatter",
            Self::PhotonFlags => "bfs_photon_flags",
            Self::Children => "bfs_children",
            Self::Totals => "bfs_totals",
            Self::PhotonScatter => "bfs_photon_scatter",
            Self::QueryCompact => "bfs_query_compact",
            Self::NodeCompact => "bfs_node_compact",
            Self::Radiance => "bfs_radiance",
            Self::Rebase => "bfs_rebase",
        }
    }

    /// Storage buffers it binds.
    pub fn bindings(self) -> u32 {
        match self {
            Self::Split => 5,
            Self::QueryScatter => 9,
            Self::PhotonFlags => 8,
            Self::Children => 10,
            Self::Totals => 2,
            Self::PhotonScatter => 11,
            Self::QueryCompact => 6,
            Self::NodeCompact => 4,
            Self::Radiance => 12,
            Self::Rebase => 1,
        }
    }

    /// Its specialization constants, by id: the workgroup size (and, for
    /// [`LevelKernel::Children`], the radiance kernel's, which sizes the
    /// work items it cuts leaves into).
    pub fn specialization(self) -> &'static [u32] {
        match self {
            Self::Radiance => &[RADIANCE_WORKGROUP],
            Self::Children => &[ELEMENT_WORKGROUP, RADIANCE_WORKGROUP],
            _ => &[ELEMENT_WORKGROUP],
        }
    }

    /// Invocations per workgroup (specialization constant 0).
    pub fn workgroup(self) -> u32 {
        match self {
            Self::Radiance => RADIANCE_WORKGROUP,
            _ => ELEMENT_WORKGROUP,
        }
    }

    /// The CPU twin.
    pub fn twin(self) -> simppm_search::twins::Twin {
        match self {
            Self::Split => level::split,
            Self::QueryScatter => level::query_scatter,
            Self::PhotonFlags => level::photon_flags,
            Self::Children => level::children,
            Self::Totals => level::totals,
            Self::PhotonScatter => level::photon_scatter,
            Self::QueryCompact => level::query_compact,
            Self::NodeCompact => level::node_compact,
            Self::Radiance => level::radiance,
            Self::Rebase => level::rebase,
        }
    }
}
