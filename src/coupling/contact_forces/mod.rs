//! Contact manifolds in, per-granule normal-force sums out (the gather).
//!
//! One pass over the narrow phase's contact pairs after a Rapier step. For every pair with at
//! least one granule, the normal force of each manifold the solver actually used
//! ([`ContactPair::solver_manifolds`], which are the contact clusters when clustering merged
//! manifolds) is the sum of the impulses of that manifold's *solver contacts* divided by the
//! full step `dt`:
//!
//! | quantity | formula | unit |
//! |---|---|---|
//! | pair normal force | `F_ij = sum_solver_contacts impulse / dt` | N |
//! | pair elastic force | a pair with a non-ball granule: `S_ij = sum_p k_p delta_p` over its solver contacts `p`, `delta_p = max(0, -(x2 - x1) . n)` the point's overlap at the end of the step; a ball granule's pair: `k_ij delta_ij`, `delta_ij = r_i + r_j - |c_i - c_j|` for two balls, else the deepest `delta_p` | N |
//! | granule force sum | `F_i = sum_j S_ij` ([`LawForce::Spring`], default) or `sum_j F_ij` ([`LawForce::Impulse`]), compression positive | N |
//! | point stiffness | `k_p = r_p (2 pi f)^2`, `r_p = 1 / (n . (M1^-1 + M2^-1) n + t1 . I1^-1 t1 + t2 . I2^-1 t2)` the point's projected mass, `t = (x_p - c) x n` (no terms for a fixed or kinematic side) | N/m |
//! | contact stiffness | `k_ij = m_eff (2 pi f)^2`, `m_eff = m_i m_j / (m_i + m_j)` (`m_i` for a fixed or kinematic `j`): a ball's one point (its own lever arm is along `n`), and the relief's | N/m |
//! | relief stiffness | `K_i = kappa sum_j k_ij (1 + [j is a granule])`, `kappa` = [`CouplingConfig::relief_factor`](crate::CouplingConfig::relief_factor) | N/m |
//! | overlap | `r_i + r_j - |c_i - c_j|` for two balls, else `max(0, -(x2 - x1) . n)` of the solver contact points; over the smaller granule radius | - |
//! | force on a boundary collider | `sum_pairs S_ij n + friction impulse / dt` ([`BoundaryForce::force`], the law's reading of each pair along its normal `n`: the springs by default, `F_ij n` under [`LawForce::Impulse`]) | N |
//! | the same, the solver's | `sum (impulse n + friction impulse) / dt` ([`BoundaryForce::impulse_force`]; friction: substeps x the last substep's, see below) | N |
//!
//! Facts about rapier3d 0.36.1 this relies on (checked in its source): `ContactData::impulse`
//! of a solver contact is the normal impulse of the whole step, summed over substeps; only the
//! points referenced by the manifold's `solver_contacts` were solved this step (others may
//! hold stale impulses); contacts with a fixed body use `static_contact_softness`, all others
//! (kinematic punches included) `contact_softness`. The frequency `f` is the softness's
//! natural frequency. Each solver contact is its own soft constraint, whose compliance is
//! `cfm_coeff / r_p` (`SpringCoefficients::cfm_coeff`), with `r_p` built from the bodies'
//! effective inverse masses and world inverse inertias and the point's lever arms
//! `ContactData::solver_dp1`, `solver_dp2` (frozen at the pair's last full narrow-phase
//! update): a spring `k_p` per point. A face resting on a face holds up to four solver contacts
//! in a manifold (a capsule on a floor may hold two at one spot), and their lever arms make
//! each point softer than the pair's reduced mass would: the four points of a cuboid of half
//! extents 1.2 : 0.6 : 0.9 resting on another add up to 0.73 of `m_eff (2 pi f)^2`
//! (tests/shape_statics.rs reads a column of each shape to its weight). Rapier's soft contact is the spring `k_ij` with a dashpot
//! `2 zeta sqrt(k_ij m_eff)` (`SpringCoefficients::cfm_coeff`): at rest `F_ij = S_ij`, and while
//! the bed is squeezed `F_ij` also carries the dashpot's share, which grows with the squeeze
//! rate. The law is rate independent, so it reads `S_ij` by default: fed `F_ij`, the granules
//! would compact under the dashpot's share too (docs/coupling.md, "Why the spring reading",
//! has the measurement). `K_i` is what the granule's own shrink `dr` relieves: each contact
//! loses `k_ij dr`, twice that when the neighbour is a granule that shrinks alike in the same
//! step, if nothing else moves; the bed closes in behind the shrink, so the return mapping
//! takes the fraction `kappa` of it.
//!
//! ## Reading only the pairs that can touch
//!
//! The narrow phase holds a pair for every overlap of two collider AABBs, and in a packed bed
//! fewer than half of them touch. Reading a pair's manifold is a cache miss, so the pass skips
//! a pair of two ball granules whose centres are provably too far apart for it to hold a
//! solver contact, and reads every other pair:
//!
//! `|c_i - c_j| > r_i + r_j + (skin_i + 2 m_i) + (skin_j + 2 m_j) + d_pred + d_recycle`,
//!
//! with `m` the larger of the granule's travel in this step and the last, `d_pred` the
//! prediction distance and `d_recycle` the contact recycle distance. Rapier 0.36.1 gives a
//! pair a solver contact only within `d_pred` plus the skins (or within one step's closing
//! speed), and a recycled pair keeps its solver contacts only while its relative pose drifts
//! less than `d_recycle`: the test skips no pair that holds one. Granules of other shapes,
//! granules before their first update and every pair with a non-granule are always read. A
//! unit test checks on a falling, bouncing, pressed bed that the sums are bit-identical with
//! and without skipping. The remaining pairs are read in three short passes (walk and
//! skip; keep the pairs with solver contacts; read), each asking the CPU ahead of time for
//! the memory of later pairs, because the pass is bound by memory latency, not arithmetic.
//!
//! Under the spring reading a pair of two balls with solver contacts is read without its
//! contact points: its law force `k_ij delta_ij` and its relief stiffness follow from the
//! centres, radii and masses (packed per granule, `GranuleSphere`), and its impulses enter
//! neither the law nor a boundary force. Only the pairs with a granule of another shape or a
//! non-granule collider have their solver contacts read. The sums are those of reading
//! every pair in full, bit for bit (the same values added in the same order); the overlap
//! statistic of such a pair is its overlap from the centres whether or not its solver
//! pushed this step.
//!
//! ## The solver's own pair list (patched Rapier)
//!
//! Rapier 0.36.1 keeps the exact list of the manifolds its solver solved, but only for its
//! own use. `patches/` holds a change that makes it public
//! (`NarrowPhase::solver_contact_manifolds`); built against it with
//! `--cfg rapier_solver_pairs`, the gather reads that list instead of walking the contact
//! graph (no skip test and no pass over the pairs without solver contacts), and falls back to
//! the walk when the list is not current. Its gain is measured in docs/performance.md.

use crate::rapier::geometry::{ColliderHandle, ColliderSet, ContactPair, NarrowPhase};
use crate::rapier::math::{Real, Vector};
use crate::rapier::prelude::{FrictionModel, IntegrationParameters, RigidBodyHandle, RigidBodySet};
use serde::{Deserialize, Serialize};

use super::handle_index::{HandleIndex, NONE};

mod select;
use super::rescale::ShapeKind;
#[cfg(rapier_solver_pairs)]
use select::select_from_solver;
use select::{PREFETCH_AHEAD, prefetch, select_by_walk};

/// Which normal force of a contact the law reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LawForce {
    /// The contact spring's elastic force `k_ij delta_ij` from the overlap at the end of the
    /// step: equal to the solver's force at rest, free of the dashpot's share while contacts
    /// move (rate independent, as the law is). The default. It needs the overlap resolved by
    /// the bodies' f32 positions: with a step so small that a body moves less than the f32
    /// spacing of its position (a ball resting at 1e-6 s, 5 cm from the origin), bodies
    /// placed exactly touching never press into each other and the springs read nothing
    /// while the solver's velocity constraint carries the load; read the impulses there.
    #[default]
    Spring,
    /// The solver's normal impulse over the step divided by `dt` (spring and dashpot).
    Impulse,
}

/// The force on one collider that is not a granule, from the granules touching it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoundaryForce {
    /// The collider (a wall, a punch, any non-granule body's collider).
    pub collider: ColliderHandle,
    /// The total contact force (normal and friction) the granules exert on it, N, world
    /// frame, its normal part read as the law reads a contact ([`LawForce`]): by default the
    /// contact springs' elastic force, so that a wall or punch reads what the granules
    /// touching it read; the friction is the solver's.
    pub force: [f64; 3],
    /// The same force with its normal part the solver's impulse over the step divided by
    /// `dt` (spring and dashpot), N, world frame: equal to [`force`](Self::force) at rest,
    /// larger while the granules are squeezed against the collider.
    pub impulse_force: [f64; 3],
    /// The sum of the normal-force magnitudes, read as [`force`](Self::force), N.
    pub normal_force_sum: f64,
    /// How many solver contacts carried it.
    pub contacts: usize,
}

/// What one gather pass measured, besides the per-granule arrays.
#[derive(Debug, Clone, Default)]
pub(crate) struct GatherOutput {
    pub(crate) boundary: Vec<BoundaryForce>,
    pub(crate) max_overlap: f64,
    pub(crate) overlap_sum: f64,
    pub(crate) overlap_count: usize,
}

/// The per-granule inputs of the gather.
pub(crate) struct GranuleView<'a> {
    pub(crate) index: &'a HandleIndex,
    /// How each granule is rescaled: a ball, or another shape (whose pairs read each solver
    /// contact's spring).
    pub(super) shape: &'a [ShapeKind],
    pub(crate) mass: &'a [f64],
    pub(crate) radius: &'a [f64],
    /// Per granule, the world centre at this update, m, and the radius of the skip test's
    /// sphere, m: the granule's radius plus its reach (infinite: never skipped).
    pub(crate) sphere: &'a [GranuleSphere],
    /// Whether the skip test runs at all (a test switches it off to compare).
    pub(crate) skip: bool,
}

impl GranuleView<'_> {
    /// Whether two ball granules are provably too far apart to hold a solver contact (see
    /// the module docs), so their pair need not be read.
    #[inline]
    pub(crate) fn apart(&self, a: usize, b: usize, margin: Real) -> bool {
        let (sa, sb) = (&self.sphere[a], &self.sphere[b]);
        let (ca, cb) = (sa.centre, sb.centre);
        let d2 = (ca[0] - cb[0]).powi(2) + (ca[1] - cb[1]).powi(2) + (ca[2] - cb[2]).powi(2);
        let reach = sa.reach + sb.reach + margin;
        // Infinite reach never skips; NaN centres compare false.
        self.skip && reach.is_finite() && d2 > reach * reach
    }
}

impl GranuleView<'_> {
    /// Whether both granules are balls with known centres (their overlap follows from the
    /// centres).
    #[inline]
    fn both_balls(&self, a: usize, b: usize) -> bool {
        self.sphere[a].reach.is_finite() && self.sphere[b].reach.is_finite()
    }
}

/// The spring reading of a pair of two ball granules with solver contacts: the overlap
/// `r_a + r_b - |c_a - c_b|` from the centres and the spring `m_eff (2 pi f)^2`; the solver's
/// impulses are not read (they enter neither the law's force nor a boundary force).
#[inline]
fn ball_pair_reading(a: usize, b: usize, cx: &PairContext<'_>) -> BallReading {
    let (ba, bb) = (&cx.granules.sphere[a], &cx.granules.sphere[b]);
    let d = (ba.centre[0] as f64 - bb.centre[0] as f64).powi(2)
        + (ba.centre[1] as f64 - bb.centre[1] as f64).powi(2)
        + (ba.centre[2] as f64 - bb.centre[2] as f64).powi(2);
    let deepest = (ba.radius + bb.radius - d.sqrt()).max(0.0);
    let (m1, m2) = (ba.mass, bb.mass);
    let k = m1 * m2 / (m1 + m2) * cx.omega_dynamic;
    BallReading {
        law_force: k * deepest,
        relief: 2.0 * cx.relief_factor * k,
        overlap: deepest / ba.radius.min(bb.radius),
    }
}

/// What a pair of two ball granules contributes (see [`PairReading`]): both granules get
/// `law_force` and `relief`; no boundary force.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct BallReading {
    law_force: f64,
    relief: f64,
    overlap: f64,
}

/// `max(0, r_a + r_b - |c_a - c_b|)` of two ball granules, m.
#[inline]
fn ball_overlap(granules: &GranuleView<'_>, a: usize, b: usize) -> f64 {
    let (ca, cb) = (granules.sphere[a].centre, granules.sphere[b].centre);
    let d = (ca[0] as f64 - cb[0] as f64).powi(2)
        + (ca[1] as f64 - cb[1] as f64).powi(2)
        + (ca[2] as f64 - cb[2] as f64).powi(2);
    (granules.sphere[a].radius + granules.sphere[b].radius - d.sqrt()).max(0.0)
}

/// One granule as the gather's hot loops read it, packed so that a pair's two granules
/// are two memory reads.
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C)]
pub(crate) struct GranuleSphere {
    /// World centre at this update, m.
    pub(crate) centre: [Real; 3],
    /// The radius of the skip test's sphere, m: the granule's radius plus its reach
    /// (infinite: never skipped).
    pub(crate) reach: Real,
    /// The granule's radius, m.
    pub(crate) radius: f64,
    /// The granule's mass, kg.
    pub(crate) mass: f64,
}

impl GranuleSphere {
    /// A granule with no known centre (never skipped).
    pub(crate) const UNKNOWN: GranuleSphere = GranuleSphere {
        centre: [Real::NAN; 3],
        reach: Real::INFINITY,
        radius: 0.0,
        mass: 0.0,
    };
}

/// One granule's contact sums, side by side because every pair adds to both.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct ContactSum {
    /// The normal-force sum the law reads, N.
    pub(crate) force: f64,
    /// The relief stiffness `K_i`, N/m.
    pub(crate) stiffness: f64,
}

/// What one contact pair contributes.
#[derive(Debug, Clone)]
pub(crate) struct PairReading {
    granules: [Option<u32>; 2],
    /// What the law reads: the solver's normal force, or the springs' elastic part
    /// `k_ij delta_ij`.
    law_force: f64,
    relief: f64,
    overlap: f64,
    boundary: Option<BoundaryReading>,
}

/// What one pair contributes to a boundary collider's force.
#[derive(Debug, Clone)]
struct BoundaryReading {
    collider: ColliderHandle,
    /// Normal part as the law reads it, plus friction, N.
    force: [f64; 3],
    /// Normal part the solver's impulse, plus friction, N.
    impulse_force: [f64; 3],
    contacts: usize,
}

/// The step's constants for reading pairs.
struct PairContext<'a> {
    granules: &'a GranuleView<'a>,
    colliders: &'a ColliderSet,
    bodies: &'a RigidBodySet,
    inv_dt: f64,
    omega_dynamic: f64,
    omega_static: f64,
    substeps: Real,
    per_point_friction: bool,
    spring: bool,
    relief_factor: f64,
}

/// Reads one pair's solver contacts (`None` when they carry nothing the gather needs): what
/// its contacts carry ([`read_solver_contacts`]), the pair's spring ([`pair_spring`]), and
/// with one side a boundary collider, its force ([`boundary_reading`]).
fn read_pair(
    pair: &ContactPair,
    g1: Option<usize>,
    g2: Option<usize>,
    cx: &PairContext<'_>,
    others: &mut Vec<(ColliderHandle, f64, bool)>,
) -> Option<PairReading> {
    let granules = cx.granules;
    // Two balls with known centres: their overlap is r1 + r2 - |c1 - c2| (no body lookups).
    let balls = match (g1, g2) {
        (Some(a), Some(b)) => granules.both_balls(a, b),
        _ => false,
    };
    // A pair with a granule of another shape reads each solver contact's own spring (see
    // `point_compliance`): a face or an edge resting on another touches at several points,
    // whose lever arms make each point's spring softer than the pair's reduced mass would.
    let scaled =
        |g: Option<usize>| g.is_some_and(|i| matches!(granules.shape[i], ShapeKind::Scaled(_)));
    let per_point = scaled(g1) || scaled(g2);
    let mut read = read_solver_contacts(pair, cx, balls, per_point)?;
    let normal_force = read.impulse * cx.inv_dt;
    if let (true, true, Some(a), Some(b)) = (read.pushes || cx.spring, balls, g1, g2) {
        read.deepest = ball_overlap(granules, a, b);
    }

    // Overlap relative to the smaller granule radius of the pair.
    let r = match (g1, g2) {
        (Some(a), Some(b)) => granules.radius[a].min(granules.radius[b]),
        (Some(a), None) | (None, Some(a)) => granules.radius[a],
        (None, None) => unreachable!("skipped above"),
    };
    let overlap = if read.pushes { read.deepest / r } else { 0.0 };

    let (k, omega) = pair_spring(pair, g1, g2, cx, others);
    // The springs' elastic force: what the contacts carry at rest, without the dashpot's
    // share of a moving contact (Rapier's soft contact is a spring and the dashpot
    // `2 zeta sqrt(k m_eff)`, see `SpringCoefficients::cfm_coeff`). A ball granule touches
    // at one point on the line from its centre, whose spring is `k`; a pair with a granule
    // of another shape sums its points' springs.
    let law_force = match (cx.spring, per_point) {
        (false, _) => normal_force,
        (true, false) => k * read.deepest,
        (true, true) => omega * read.spring_sum,
    };
    let relief = if g1.is_some() && g2.is_some() {
        2.0 * cx.relief_factor * k
    } else {
        cx.relief_factor * k
    };
    // A boundary collider gets the force the granule pushes it with: the impulse on
    // collider 1 is along -normal, on collider 2 along +normal.
    let boundary = match (g1, g2) {
        (Some(_), None) => Some((pair.collider2, 1.0)),
        (None, Some(_)) => Some((pair.collider1, -1.0)),
        _ => None,
    };
    let boundary = boundary.map(|(collider, sign)| {
        boundary_reading(&read, collider, sign, law_force, omega, per_point, cx)
    });
    Some(PairReading {
        granules: [g1.map(|g| g as u32), g2.map(|g| g as u32)],
        law_force,
        relief,
        overlap,
        boundary,
    })
}

/// What a pair's solver contacts carry over the step.
struct SolverContacts {
    /// The normal impulses' sum, N s.
    impulse: f64,
    /// The normal impulses along their manifolds' normals, N s.
    impulse_vector: [f64; 3],
    /// The solver contacts read.
    contacts: usize,
    /// The deepest penetration, m, and its normal (the balls' overlap is set by the caller).
    deepest: f64,
    deepest_normal: [f64; 3],
    /// The friction impulse (the last substep's times the substeps), N s.
    friction: [f64; 3],
    /// Whether a contact pushed (a positive impulse).
    pushes: bool,
    /// Per-point springs (`per_point` pairs): `sum -separation / compliance` and the same
    /// along the normals, before the frequency.
    spring_sum: f64,
    spring_vector: [f64; 3],
}

/// One pass over a pair's solver contacts; `None` without any.
#[inline]
fn read_solver_contacts(
    pair: &ContactPair,
    cx: &PairContext<'_>,
    balls: bool,
    per_point: bool,
) -> Option<SolverContacts> {
    let bodies = cx.bodies;
    let mut r = SolverContacts {
        impulse: 0.0,
        impulse_vector: [0.0; 3],
        contacts: 0,
        deepest: 0.0,
        deepest_normal: [0.0; 3],
        friction: [0.0; 3],
        pushes: false,
        spring_sum: 0.0,
        spring_vector: [0.0; 3],
    };
    let mut sides: Option<[InverseMass; 2]> = None;
    for manifold in pair.solver_manifolds() {
        let normal: Vector = manifold.data.normal;
        let sides = match (per_point, sides) {
            (false, _) => None,
            (true, Some(s)) => Some(s),
            (true, None) => {
                let attached1 = manifold.data.relative_dominance > 0;
                let attached2 = manifold.data.relative_dominance < 0;
                let s = [
                    InverseMass::of(bodies, manifold.data.rigid_body1, attached1),
                    InverseMass::of(bodies, manifold.data.rigid_body2, attached2),
                ];
                sides = Some(s);
                Some(s)
            }
        };
        let mut first_point = true;
        for contact in &manifold.data.solver_contacts {
            let id = contact.contact_indices()[0] as usize;
            let Some(point) = manifold.points.get(id) else {
                continue;
            };
            let j = point.data.impulse as f64;
            r.impulse += j;
            // Friction: Rapier 0.36.1 keeps the last substep's friction impulse as a world
            // vector (`warmstart_tangent_world`) but not the step's total (the Simplified
            // model writes no `tangent_impulse`, and the Coulomb model's is in a basis it
            // does not store). The step's total is estimated as substeps x the last
            // substep's: exact at steady state, as in quasi-static loading. The Simplified
            // model solves one friction impulse per manifold and copies it to every point.
            if cx.per_point_friction || first_point {
                let t = point.data.warmstart_tangent_world * cx.substeps;
                for (a, v) in r.friction.iter_mut().zip(t.to_array()) {
                    *a += v as f64;
                }
            }
            first_point = false;
            for (a, n) in r.impulse_vector.iter_mut().zip(normal.to_array()) {
                *a += j * n as f64;
            }
            r.contacts += 1;
            // Only a contact that pushes can overlap at rest: skip the pose arithmetic for
            // the predictive contacts that carry nothing (the spring reading needs every
            // penetration).
            r.pushes |= j > 0.0;
            if (j > 0.0 || cx.spring) && !balls {
                let (p1, p2) = manifold.data.solver_contact_world_points(contact, bodies);
                let separation = (p2 - p1).dot(normal) as f64;
                if -separation > r.deepest {
                    r.deepest = -separation;
                    r.deepest_normal = normal.to_array().map(|n| n as f64);
                }
                if let (Some([s1, s2]), true) = (sides, cx.spring && separation < 0.0) {
                    // The point's projected mass `r_p`; its spring is `r_p (2 pi f)^2`, the
                    // frequency applied once the pair's softness is known.
                    let compliance = point_compliance(&s1, &s2, normal, &point.data);
                    if compliance > 0.0 {
                        r.spring_sum -= separation / compliance;
                        for (a, n) in r.spring_vector.iter_mut().zip(normal.to_array()) {
                            *a -= separation / compliance * n as f64;
                        }
                    }
                }
            }
        }
    }
    (r.contacts > 0).then_some(r)
}

/// The pair's spring `(k, w)`: `w = (2 pi f)^2` of the solver's softness (the static one
/// when a side is fixed) and `k = m_eff w`, `m_eff` the pair's reduced mass. A boundary collider's body
/// is looked up once per gather (a die holds a few of them) and kept in `others`.
#[inline]
fn pair_spring(
    pair: &ContactPair,
    g1: Option<usize>,
    g2: Option<usize>,
    cx: &PairContext<'_>,
    others: &mut Vec<(ColliderHandle, f64, bool)>,
) -> (f64, f64) {
    let (colliders, bodies) = (cx.colliders, cx.bodies);
    let mut other_mass_and_fixed = |h: ColliderHandle| -> (f64, bool) {
        if let Some(&(_, m, fixed)) = others.iter().find(|o| o.0 == h) {
            return (m, fixed);
        }
        let body = colliders
            .get(h)
            .and_then(|c| c.parent())
            .and_then(|b| bodies.get(b));
        let (m, fixed) = match body {
            Some(b) if b.is_dynamic() && !b.is_sleeping() => (b.mass() as f64, false),
            Some(b) if b.is_kinematic() => (f64::INFINITY, false),
            _ => (f64::INFINITY, true),
        };
        if others.len() < MAX_CACHED_OTHERS {
            others.push((h, m, fixed));
        }
        (m, fixed)
    };
    let mut mass_of = |g: Option<usize>, h: ColliderHandle| match g {
        Some(i) => (cx.granules.mass[i], false),
        None => other_mass_and_fixed(h),
    };
    let (m1, fixed1) = mass_of(g1, pair.collider1);
    let (m2, fixed2) = mass_of(g2, pair.collider2);
    let m_eff = if m1.is_infinite() {
        m2
    } else if m2.is_infinite() {
        m1
    } else {
        m1 * m2 / (m1 + m2)
    };
    let omega = if fixed1 || fixed2 {
        cx.omega_static
    } else {
        cx.omega_dynamic
    };
    (m_eff * omega, omega)
}

/// The force on a boundary collider from one pair: the normal part as the law reads it (the
/// springs along their points' normals) and as the solver applied it, each with the friction;
/// `sign` +1 when the boundary is the pair's collider 2.
#[inline]
fn boundary_reading(
    read: &SolverContacts,
    collider: ColliderHandle,
    sign: f64,
    law_force: f64,
    omega: f64,
    per_point: bool,
    cx: &PairContext<'_>,
) -> BoundaryReading {
    let impulse_normal = read.impulse_vector.map(|j| j * cx.inv_dt);
    let law_normal = match (cx.spring, per_point) {
        (false, _) => impulse_normal,
        (true, false) => read.deepest_normal.map(|n| law_force * n),
        (true, true) => read.spring_vector.map(|f| omega * f),
    };
    // The stored friction impulse points opposite to the normal convention (checked by the
    // press's force balance: upper = lower + wall friction).
    let with_friction = |normal: [f64; 3]| {
        std::array::from_fn(|a| sign * (normal[a] - read.friction[a] * cx.inv_dt))
    };
    BoundaryReading {
        collider,
        force: with_friction(law_normal),
        impulse_force: with_friction(impulse_normal),
        contacts: read.contacts,
    }
}

/// One side of a contact as the solver sees it: its inverse mass per axis and its world
/// inverse inertia (zero for a fixed, sleeping or world-attached body, as in Rapier 0.36.1's
/// `SolverBodies`), in f64.
#[derive(Debug, Clone, Copy, Default)]
struct InverseMass {
    linear: [f64; 3],
    /// The symmetric inverse inertia `m11, m12, m13, m22, m23, m33`, 1/(kg m^2).
    angular: [f64; 6],
}

impl InverseMass {
    fn of(
        bodies: &RigidBodySet,
        handle: Option<RigidBodyHandle>,
        world_attached: bool,
    ) -> InverseMass {
        let Some(rb) = handle
            .filter(|_| !world_attached)
            .and_then(|h| bodies.get(h))
        else {
            return InverseMass::default();
        };
        if !(rb.is_dynamic() || rb.is_kinematic()) || rb.is_sleeping() {
            return InverseMass::default();
        }
        let mp = rb.mass_properties();
        let im = mp.effective_inv_mass.to_array();
        let ii = &mp.effective_world_inv_inertia;
        InverseMass {
            linear: im.map(|v| v as f64),
            angular: [ii.m11, ii.m12, ii.m13, ii.m22, ii.m23, ii.m33].map(|v| v as f64),
        }
    }

    /// `n . (im n) + t . (I^-1 t)` for the lever arm `arm` (`t = arm x n`).
    fn along(&self, n: [f64; 3], arm: [f64; 3]) -> f64 {
        let t = [
            arm[1] * n[2] - arm[2] * n[1],
            arm[2] * n[0] - arm[0] * n[2],
            arm[0] * n[1] - arm[1] * n[0],
        ];
        let [m11, m12, m13, m22, m23, m33] = self.angular;
        let linear: f64 = (0..3).map(|i| self.linear[i] * n[i] * n[i]).sum();
        linear
            + m11 * t[0] * t[0]
            + m22 * t[1] * t[1]
            + m33 * t[2] * t[2]
            + 2.0 * (m12 * t[0] * t[1] + m13 * t[0] * t[2] + m23 * t[1] * t[2])
    }
}

/// The inverse of a solver contact's projected mass `r_p`, 1/kg: what Rapier 0.36.1's
/// contact constraint builds from the bodies' inverse masses and inertias and the point's
/// lever arms (`ContactData::solver_dp1`, `solver_dp2`, frozen at the pair's last full
/// narrow-phase update). Its soft constraint is a spring `r_p (2 pi f)^2` per point
/// (`SpringCoefficients::cfm_coeff`: the compliance is `cfm_coeff / r_p`), so the points of
/// one face share a load in proportion to their projected masses, not equally.
fn point_compliance(
    s1: &InverseMass,
    s2: &InverseMass,
    normal: Vector,
    data: &crate::rapier::geometry::ContactData,
) -> f64 {
    let n = normal.to_array().map(|v| v as f64);
    let dp1 = data.solver_dp1.to_array().map(|v| v as f64);
    let dp2 = data.solver_dp2.to_array().map(|v| v as f64);
    s1.along(n, dp1) + s2.along(n, dp2)
}

/// How many boundary colliders' bodies one gather remembers (the rest are looked up per pair).
const MAX_CACHED_OTHERS: usize = 32;

/// What the gather reads: the granules, Rapier's sets after the step, the law's choices.
pub(crate) struct GatherContext<'a> {
    pub(crate) granules: GranuleView<'a>,
    /// The narrow phase after the step (contact impulses).
    pub(crate) narrow_phase: &'a NarrowPhase,
    pub(crate) colliders: &'a ColliderSet,
    pub(crate) bodies: &'a RigidBodySet,
    /// The step's parameters (`dt`, contact softness, prediction and recycle distances).
    pub(crate) params: &'a IntegrationParameters,
    pub(crate) law_force: LawForce,
    /// `kappa` of the relief stiffness, in (0, 1].
    pub(crate) relief_factor: f64,
    /// Whether to read the solver's own list of solved manifolds where Rapier offers it
    /// (`--cfg rapier_solver_pairs`); `false` walks the contact graph.
    #[cfg_attr(not(rapier_solver_pairs), allow(dead_code))]
    pub(crate) solver_list: bool,
}

/// What the gather writes: the per-granule sums and its reusable pair list.
pub(crate) struct GranuleSums<'a> {
    /// Per granule, the normal-force sum the law reads and the relief stiffness.
    pub(crate) sums: &'a mut [ContactSum],
    /// The pairs to read, kept between steps to reuse the allocation.
    pub(crate) candidates: &'a mut Vec<[u32; 3]>,
    /// The readings of the ball pairs among them, in their order, kept likewise.
    pub(crate) ball_readings: &'a mut Vec<BallReading>,
}

/// Zeroes the sums and fills them from the narrow phase, in the narrow phase's pair order
/// (one serial pass: the sums are the same on every run). Pairs of two balls that are
/// provably apart are not read (see the module docs).
pub(crate) fn gather(gx: &GatherContext<'_>, sums: GranuleSums<'_>) -> GatherOutput {
    let (granules, narrow_phase, params) = (&gx.granules, gx.narrow_phase, gx.params);
    let GranuleSums {
        sums,
        candidates,
        ball_readings,
    } = sums;
    sums.iter_mut().for_each(|s| *s = ContactSum::default());
    let mut out = GatherOutput::default();
    if params.dt <= 0.0 {
        return out;
    }
    let omega = |f: Real| (2.0 * std::f64::consts::PI * f as f64).powi(2);
    let cx = PairContext {
        granules,
        colliders: gx.colliders,
        bodies: gx.bodies,
        inv_dt: 1.0 / params.dt as f64,
        omega_dynamic: omega(params.contact_softness.natural_frequency),
        omega_static: omega(params.static_contact_softness.natural_frequency),
        substeps: params.num_solver_iterations.max(1) as Real,
        per_point_friction: params.friction_model == FrictionModel::Coulomb,
        spring: gx.law_force == LawForce::Spring,
        relief_factor: gx.relief_factor,
    };
    let edges = narrow_phase.contact_graph().raw_graph().raw_edges();
    let unslot = |g: u32| (g != NONE).then_some(g as usize);
    // The pairs to read: the solver's own list where Rapier offers it, else a walk of the
    // contact graph.
    #[cfg(rapier_solver_pairs)]
    let selected = gx.solver_list
        && narrow_phase
            .solver_contact_manifolds()
            .map(|refs| select_from_solver(refs, narrow_phase, granules, candidates))
            .is_some();
    #[cfg(not(rapier_solver_pairs))]
    let selected = false;
    if !selected {
        // Beyond the prediction distance a pair gets no new solver contact, and a recycled
        // pair keeps its old ones only while its pose drifts less than the recycle distance.
        let margin = params.prediction_distance() + params.contact_recycle_distance();
        select_by_walk(narrow_phase, granules, margin, candidates);
    }
    // The ball pairs' readings first, in one loop whose iterations do not depend on each
    // other (the CPU overlaps their square roots and divisions); then every pair is added in
    // the candidates' order, the others read contact by contact, asking ahead for their
    // contact buffers.
    let ball = |c: &[u32; 3]| {
        cx.spring
            && c[1] != NONE
            && c[2] != NONE
            && granules.both_balls(c[1] as usize, c[2] as usize)
    };
    ball_readings.clear();
    ball_readings.extend(
        candidates
            .iter()
            .filter(|c| ball(c))
            .map(|c| ball_pair_reading(c[1] as usize, c[2] as usize, &cx)),
    );
    let mut next_ball = ball_readings.iter();
    let mut others = Vec::new();
    for (k, c) in candidates.iter().enumerate() {
        if let Some(ahead) = candidates.get(k + 2 * PREFETCH_AHEAD).filter(|a| !ball(a)) {
            for m in edges[ahead[0] as usize].weight.solver_manifolds() {
                prefetch(m);
            }
        }
        if let Some(ahead) = candidates.get(k + PREFETCH_AHEAD).filter(|a| !ball(a)) {
            for m in edges[ahead[0] as usize].weight.solver_manifolds() {
                prefetch(m.data.solver_contacts.as_ptr());
                prefetch(m.points.as_ptr());
            }
        }
        if ball(c) {
            let reading = next_ball.next().expect("one reading per ball pair");
            out.max_overlap = out.max_overlap.max(reading.overlap);
            out.overlap_sum += reading.overlap;
            out.overlap_count += 1;
            for g in [c[1], c[2]] {
                let sum = &mut sums[g as usize];
                sum.force += reading.law_force;
                sum.stiffness += reading.relief;
            }
            continue;
        }
        let pair = &edges[c[0] as usize].weight;
        if let Some(reading) = read_pair(pair, unslot(c[1]), unslot(c[2]), &cx, &mut others) {
            apply_reading(&reading, sums, &mut out);
        }
    }
    out.boundary.sort_by_key(|b| b.collider.into_raw_parts());
    out
}

/// Adds one pair's reading to the granules' sums and the boundary forces.
fn apply_reading(reading: &PairReading, sums: &mut [ContactSum], out: &mut GatherOutput) {
    out.max_overlap = out.max_overlap.max(reading.overlap);
    out.overlap_sum += reading.overlap;
    out.overlap_count += 1;
    for g in reading.granules.into_iter().flatten() {
        let sum = &mut sums[g as usize];
        sum.force += reading.law_force;
        sum.stiffness += reading.relief;
    }
    if let Some(r) = &reading.boundary {
        let normal_force = reading.law_force;
        match out.boundary.iter_mut().find(|b| b.collider == r.collider) {
            Some(b) => {
                for a in 0..3 {
                    b.force[a] += r.force[a];
                    b.impulse_force[a] += r.impulse_force[a];
                }
                b.normal_force_sum += normal_force;
                b.contacts += r.contacts;
            }
            None => out.boundary.push(BoundaryForce {
                collider: r.collider,
                force: r.force,
                impulse_force: r.impulse_force,
                normal_force_sum: normal_force,
                contacts: r.contacts,
            }),
        }
    }
}

#[cfg(test)]
mod tests;
