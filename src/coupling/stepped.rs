//! Whether Rapier stepped since the last update: an update must follow exactly one step.

use super::PowderPipeline;
use crate::error::PowderError;
use crate::rapier::dynamics::{RigidBodyHandle, RigidBodySet};
use crate::rapier::geometry::{ColliderSet, NarrowPhase};
use crate::rapier::math::{Real, Vector};

/// How many resized ball granules, and how many moving granule bodies, an update keeps to
/// tell, at the next update, whether Rapier stepped in between
/// (`PowderPipeline::check_stepped`): one that still reads suffices, a few cover the ones
/// whose contacts went away or whose bodies were removed.
pub(super) const STEP_PROBES: usize = 4;

/// How many granules, spread evenly over the table, an update looks at for moving bodies:
/// the look costs a body lookup each, so it is bounded whatever the bed's size.
const MOTION_CANDIDATES: usize = 64;

/// A granule body's travel in the last step, against the size of its position and radius,
/// above which it moved by many rounding units: 1e-5 (f32 rounds at 6e-8). A body whose
/// velocity says it moves may not (one held still by a joint against a force keeps the
/// velocity the solver's bias removal leaves it), so a probe is chosen by what it travelled.
const MOVING: f64 = 1e-5;

/// A candidate body's translation at the last update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct SeenBody {
    body: RigidBodyHandle,
    translation: Vector,
}

/// A dynamic granule body as the last update left it, after a step that moved it: the next
/// step moves it again.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct MotionProbe {
    body: RigidBodyHandle,
    collider: crate::rapier::geometry::ColliderHandle,
    translation: Vector,
    linvel: Vector,
}

impl PowderPipeline {
    /// Refuses an update that follows the last one with no Rapier step between them: the
    /// contacts would be read again, wall contacts from points of the radii before the last
    /// resize, and the granules would compact twice. Rapier keeps no step counter, but a step
    /// recomputes the contact points of every collider whose shape changed: a ball's point
    /// lies on its surface, at its radius from its centre. If every probe of
    /// [`STEP_PROBES`] resized by the last update that has a contact point still has it at
    /// the radius before that resize, the world has not stepped. A step also moves every
    /// awake dynamic body that is moving: if every granule body that the step before the
    /// last update moved ([`PowderPipeline::record_motion_probes`]) still has the position
    /// and velocity it had then, bit for bit, the world has not stepped. A world where the
    /// last update resized nothing and no granule body moved in the step before it cannot
    /// tell (a repeat there reads the same contacts at rest), nor can the first update's
    /// repeat when it resized nothing.
    pub(super) fn check_stepped(
        &self,
        narrow_phase: &NarrowPhase,
        bodies: &RigidBodySet,
    ) -> Result<(), PowderError> {
        let mut stale = None;
        for probe in &self.motion_probes {
            let Some(body) = bodies.get(probe.body) else {
                continue;
            };
            if body.is_sleeping() || !body.is_enabled() {
                continue;
            }
            if body.translation() == probe.translation && body.linvel() == probe.linvel {
                stale.get_or_insert(probe.collider);
            } else {
                return Ok(());
            }
        }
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

impl PowderPipeline {
    /// Keeps up to [`STEP_PROBES`] granule bodies that a step must move (dynamic, awake, and
    /// moved by the step before this update by many rounding units, [`MOVING`]), from
    /// [`MOTION_CANDIDATES`] granules spread over the table, with their position and velocity
    /// as this update leaves them; and the candidates' translations, for the next update's
    /// choice.
    pub(super) fn record_motion_probes(&mut self, colliders: &ColliderSet, bodies: &RigidBodySet) {
        self.motion_probes.clear();
        // The last update's candidates move to the spare buffer, this update's fill the other
        // (both kept: no allocation a step).
        std::mem::swap(&mut self.motion_seen, &mut self.motion_seen_before);
        self.motion_seen.clear();
        let seen_before = &self.motion_seen_before;
        let n = self.table.handles.len();
        let stride = n.div_ceil(MOTION_CANDIDATES).max(1);
        for i in (0..n).step_by(stride) {
            let handle = self.table.handles[i];
            let Some(parent) = colliders.get(handle).and_then(|co| co.parent()) else {
                continue;
            };
            let Some(body) = bodies.get(parent) else {
                continue;
            };
            if !body.is_dynamic() || !body.is_enabled() || body.is_sleeping() {
                continue;
            }
            let translation = body.translation();
            self.motion_seen.push(SeenBody {
                body: parent,
                translation,
            });
            let Some(before) = seen_before.iter().find(|s| s.body == parent) else {
                continue;
            };
            let reach = (translation.length() + self.table.radius[i] as Real) as f64;
            let travel = (translation - before.translation).length() as f64;
            if self.motion_probes.len() >= STEP_PROBES || travel <= MOVING * reach {
                continue;
            }
            self.motion_probes.push(MotionProbe {
                body: parent,
                collider: handle,
                translation: body.translation(),
                linvel: body.linvel(),
            });
        }
    }
}
