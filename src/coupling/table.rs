//! The per-granule columns of a pipeline: one row per registered granule, in registration
//! order, pushed and retained together so that no column can fall out of step.

use super::contact_forces::{ContactSum, GranuleSphere};
use super::rescale::ShapeKind;
use crate::law::GranuleState;
use crate::rapier::geometry::ColliderHandle;
use crate::rapier::math::Real;

/// The granules' columns (structure of arrays: the gather and the law walk one or two
/// columns at a time).
#[derive(Debug, Clone, Default)]
pub(super) struct GranuleTable {
    /// The granule's collider.
    pub(super) handles: Vec<ColliderHandle>,
    /// Its material's index in the pipeline's table.
    pub(super) material_of: Vec<u32>,
    /// Its law's state.
    pub(super) state: Vec<GranuleState>,
    /// Its shape kind (a ball, or a shape scaled from its registered one).
    pub(super) shape: Vec<ShapeKind>,
    /// Its radius at registration (equal-volume for a non-ball), m.
    pub(super) r0: Vec<f64>,
    /// Its collider's radius now, m.
    pub(super) radius: Vec<f64>,
    /// `(alpha, r0 (alpha_min / alpha)^beta)` for its alpha at the last rescale (NaN before
    /// the first), so that neither the rescale nor the law raises that power again while
    /// alpha has not moved.
    pub(super) law_radius: Vec<(f64, f64)>,
    /// Its mass, kg (fixed at registration).
    pub(super) mass: Vec<f64>,
    /// Its contact sums of the last update.
    pub(super) sums: Vec<ContactSum>,
    /// The pressure its law was last stepped with.
    pub(super) p_this: Vec<f64>,
    /// Its bounding sphere at the last update: world centre, m, and its radius plus its share
    /// of the distance within which a pair may hold solver contacts, m (infinite for
    /// non-balls and new granules: never skipped by the gather).
    pub(super) sphere: Vec<GranuleSphere>,
    /// How far it moved in the last step, m (infinite before its first update).
    pub(super) motion: Vec<Real>,
    /// Its bond strength `sigma_b`, Pa, when it may bond (a ball of a bonded material).
    pub(super) bond_strength: Vec<Option<f64>>,
}

/// What a granule is registered with; the other columns start from it.
pub(super) struct NewGranule {
    pub(super) handle: ColliderHandle,
    pub(super) material_of: u32,
    pub(super) state: GranuleState,
    pub(super) shape: ShapeKind,
    pub(super) r0: f64,
    pub(super) mass: f64,
    pub(super) bond_strength: Option<f64>,
}

impl GranuleTable {
    /// The number of granules.
    pub(super) fn len(&self) -> usize {
        self.handles.len()
    }

    /// Appends one granule: its collider at its registered radius, no contact read yet.
    pub(super) fn push(&mut self, g: NewGranule) {
        self.handles.push(g.handle);
        self.material_of.push(g.material_of);
        self.state.push(g.state);
        self.shape.push(g.shape);
        self.r0.push(g.r0);
        self.radius.push(g.r0);
        self.law_radius.push((f64::NAN, f64::NAN));
        self.mass.push(g.mass);
        self.sums.push(ContactSum::default());
        self.p_this.push(0.0);
        self.sphere.push(GranuleSphere::UNKNOWN);
        self.motion.push(Real::INFINITY);
        self.bond_strength.push(g.bond_strength);
    }

    /// Keeps the granules whose `keep` is true, in order (`keep` has one entry a granule).
    pub(super) fn retain(&mut self, keep: &[bool]) {
        fn column<T>(v: &mut Vec<T>, keep: &[bool]) {
            let mut k = keep.iter();
            v.retain(|_| *k.next().unwrap_or(&true));
        }
        column(&mut self.handles, keep);
        column(&mut self.material_of, keep);
        column(&mut self.state, keep);
        column(&mut self.shape, keep);
        column(&mut self.r0, keep);
        column(&mut self.radius, keep);
        column(&mut self.law_radius, keep);
        column(&mut self.mass, keep);
        column(&mut self.sums, keep);
        column(&mut self.p_this, keep);
        column(&mut self.sphere, keep);
        column(&mut self.motion, keep);
        column(&mut self.bond_strength, keep);
    }
}
