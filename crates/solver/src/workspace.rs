//! Factorizations a caller keeps between the solves of a sequence of nearby equations.

use crate::kernel::direct;

/// What [`care_lyap_in`](crate::care_lyap_in) and [`lyap_in`](crate::lyap_in) keep between
/// calls: the factors of the direct kernel's last Kronecker operator and its stability
/// certificate ([`Kernel::Direct`](crate::Kernel::Direct), orders up to 6). A later solve
/// whose operator is near (the passes of an iteration that converges: equivalent
/// linearization) refines on them instead of factoring again, and factors afresh, keeping
/// its own, when they are too far; its answer agrees with a solve without the workspace to
/// rounding and is checked as that one is. The same calls in the same order on a workspace
/// give the same bits, so a workspace per independent task (one design point) keeps a
/// parallel computation deterministic; sharing one between unrelated problems is correct,
/// only slower.
#[derive(Default)]
pub struct Workspace {
    pub(crate) factors: direct::Factors,
}

impl Workspace {
    /// An empty workspace (the first solve factors).
    pub fn new() -> Self {
        Self::default()
    }
}
