//! From alpha to the collider: the effective radius and the rescaled shapes.
//!
//! | quantity | formula | unit |
//! |---|---|---|
//! | effective radius | `r = r0 (alpha_min / alpha)^beta`, `beta` from [`RadiusMapping`](super::RadiusMapping) | m |
//! | registration radius `r0` | the ball's radius, or `(3 V / (4 pi))^(1/3)` for the other shapes | m |
//! | mass | `alpha_min rho_s (4/3) pi r0^3`, fixed at registration | kg |
//! | ball inertia | `2/5 m r^2` (Rapier's, from the fixed mass and the new shape) | kg m^2 |
//!
//! A ball's radius is set in place; a cuboid, capsule, cylinder or convex polyhedron is
//! rebuilt from its shape at registration, scaled uniformly by `r / r0`. A collider is
//! resized only when its radius moves by more than
//! [`CouplingConfig::resize_tolerance`](super::CouplingConfig::resize_tolerance) of itself.

use super::PowderPipeline;
use crate::error::PowderError;
use crate::rapier::geometry::{Collider, ColliderHandle, ColliderSet, ShapeType, SharedShape};
use crate::rapier::math::{Real, Vector};
use crate::rapier::prelude::RigidBodySet;

/// How a granule's collider is rescaled.
#[derive(Debug, Clone)]
pub(super) enum ShapeKind {
    /// A ball: its radius is set in place.
    Ball,
    /// Rebuilt from the shape at registration, scaled by `r / r0`.
    Scaled(SharedShape),
}

impl ShapeKind {
    /// How `co` (the collider `handle`) is rescaled, and its registration radius `r0`, m.
    ///
    /// Errors: a shape other than ball, cuboid, capsule, cylinder or convex polyhedron, or a
    /// radius that is not finite and positive.
    pub(super) fn of(
        co: &Collider,
        handle: ColliderHandle,
    ) -> Result<(ShapeKind, f64), PowderError> {
        let (kind, r0) = match co.shape().shape_type() {
            ShapeType::Ball => {
                let r = co.shape().as_ball().map(|b| b.radius as f64).unwrap_or(0.0);
                (ShapeKind::Ball, r)
            }
            ShapeType::Cuboid
            | ShapeType::Capsule
            | ShapeType::Cylinder
            | ShapeType::ConvexPolyhedron => {
                let volume = co.volume() as f64;
                let r = (3.0 * volume / (4.0 * std::f64::consts::PI)).cbrt();
                (ShapeKind::Scaled(co.shared_shape().clone()), r)
            }
            other => {
                return Err(PowderError::UnsupportedShape {
                    collider: handle.into_raw_parts(),
                    shape: format!("{other:?}"),
                });
            }
        };
        if !(r0.is_finite() && r0 > 0.0) {
            return Err(PowderError::OutOfRange {
                field: "granule radius".into(),
                value: r0,
                allowed: "(0, inf) m".into(),
            });
        }
        Ok((kind, r0))
    }
}

impl PowderPipeline {
    /// Step 5: new radii from alpha; colliders whose radius moved past the tolerance are
    /// rescaled and their bodies woken. Mass is never touched (it is a fixed mass, so the
    /// inertia follows the new shape: `2/5 m r^2` for a ball).
    pub(super) fn rescale(
        &mut self,
        colliders: &mut ColliderSet,
        bodies: &mut RigidBodySet,
    ) -> usize {
        let tol = self.config.resize_tolerance;
        let mut resized = 0;
        self.step_probes.clear();
        for i in 0..self.table.handles.len() {
            let entry = &self.materials[self.table.material_of[i] as usize];
            let alpha = self.table.state[i].alpha();
            let r_new = match self.table.law_radius[i] {
                (a, r) if a == alpha => r,
                _ => {
                    let r = effective_radius(
                        self.table.r0[i],
                        entry.material.alpha_min,
                        alpha,
                        entry.beta,
                    );
                    self.table.law_radius[i] = (alpha, r);
                    r
                }
            };
            if (r_new - self.table.radius[i]).abs() <= tol * self.table.radius[i] {
                continue;
            }
            let Some(co) = colliders.get_mut(self.table.handles[i]) else {
                continue;
            };
            match &self.table.shape[i] {
                ShapeKind::Ball => {
                    if let Some(ball) = co.shape_mut().as_ball_mut() {
                        ball.radius = r_new as Real;
                        if self.step_probes.len() < super::stepped::STEP_PROBES {
                            self.step_probes.push((
                                self.table.handles[i],
                                self.table.radius[i],
                                r_new,
                            ));
                        }
                    }
                }
                ShapeKind::Scaled(base) => {
                    if let Some(shape) = scaled_shape(base, (r_new / self.table.r0[i]) as Real) {
                        co.set_shape(shape);
                    }
                }
            }
            self.table.radius[i] = r_new;
            resized += 1;
            if let Some(rb) = co.parent().and_then(|b| bodies.get_mut(b))
                && rb.is_sleeping()
            {
                rb.wake_up(true);
            }
        }
        resized
    }
}

/// `r0 (alpha_min / alpha)^beta`.
pub fn effective_radius(r0: f64, alpha_min: f64, alpha: f64, beta: f64) -> f64 {
    r0 * (alpha_min / alpha).powf(beta)
}

/// A shape at registration scaled uniformly by `factor`.
fn scaled_shape(base: &SharedShape, factor: Real) -> Option<SharedShape> {
    let s = base.as_ref();
    if let Some(c) = s.as_cuboid() {
        return Some(SharedShape::cuboid(
            c.half_extents.x * factor,
            c.half_extents.y * factor,
            c.half_extents.z * factor,
        ));
    }
    if let Some(c) = s.as_capsule() {
        return Some(SharedShape::capsule(
            c.segment.a * factor,
            c.segment.b * factor,
            c.radius * factor,
        ));
    }
    if let Some(c) = s.as_cylinder() {
        return Some(SharedShape::cylinder(
            c.half_height * factor,
            c.radius * factor,
        ));
    }
    if let Some(c) = s.as_convex_polyhedron() {
        return c
            .clone()
            .scaled(Vector::splat(factor))
            .map(SharedShape::new);
    }
    None
}
