//! Whether Rapier stepped since the last update: an update must follow exactly one step.

use super::PowderPipeline;
use crate::error::PowderError;
use crate::rapier::geometry::NarrowPhase;

/// How many resized ball granules an update keeps to tell, at the next update, whether Rapier
/// stepped in between (`PowderPipeline::check_stepped`): one with a contact point suffices,
/// a few cover the ones whose contacts went away.
pub(super) const STEP_PROBES: usize = 4;

impl PowderPipeline {
    /// Refuses an update that follows the last one with no Rapier step between them: the
    /// contacts would be read again, wall contacts from points of the radii before the last
    /// resize, and the granules would compact twice. Rapier keeps no step counter, but a step
    /// recomputes the contact points of every collider whose shape changed: a ball's point
    /// lies on its surface, at its radius from its centre. If every probe of
    /// [`STEP_PROBES`] resized by the last update that has a contact point still has it at
    /// the radius before that resize, the world has not stepped.
    pub(super) fn check_stepped(&self, narrow_phase: &NarrowPhase) -> Result<(), PowderError> {
        let mut stale = None;
        for &(handle, before, after) in &self.step_probes {
            let point = narrow_phase.contact_pairs_with(handle).find_map(|pair| {
                let first = pair.manifolds().iter().find_map(|m| m.points.first())?;
                Some(if pair.collider1 == handle {
                    first.local_p1
                } else {
                    first.local_p2
                })
            });
            let Some(p) = point else { continue };
            let d = p.length() as f64;
            if (d - before).abs() < (d - after).abs() {
                stale.get_or_insert(handle);
            } else {
                return Ok(());
            }
        }
        match stale {
            Some(collider) => Err(PowderError::NotStepped {
                collider: collider.into_raw_parts(),
            }),
            None => Ok(()),
        }
    }
}
