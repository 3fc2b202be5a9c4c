//! Bonds that form under pressure: solid bridges between compacted granules, carried by
//! Rapier impulse joints that the plugin creates, reads and removes.
//!
//! # The rule
//!
//! | quantity | formula | unit |
//! |---|---|---|
//! | pair compaction | `omega_ij = (omega_i + omega_j) / 2`, `omega = (alpha - alpha_min) / (1 - alpha_min)` | - |
//! | formation | two ball granules whose materials both bond ([`Material::bond_strength_pa`](crate::Material::bond_strength_pa)) touch (`r_i + r_j > |c_i - c_j|`) with `omega_ij > 0`: the bond is pending, its contact carrying the pair's load | - |
//! | setting | a pending bond's contact opens (`r_i + r_j <= |c_i - c_j|`, the bed unloading) at least [`BOND_SETTLE_S`] (5 ms) after the pair last compacted (its `omega_ij` rising faster than [`BOND_COMPACTING_RATE`], 2 /s): its joint is made with the pair as it stands, no stretch and no shear | - |
//! | parting | a pending bond's contact opens sooner: the pair slid apart as the bed rearranged, and the bond is lost ([`BondBreak::Parted`]) | - |
//! | bonded area | `A_ij = omega_ij,max pi r*^2`, `r* = 2 r0_i r0_j / (r0_i + r0_j)`, the largest `omega_ij` the pair reached while touching | m^2 |
//! | bond strength | `sigma_b = min(sigma_b,i, sigma_b,j)` | Pa |
//! | bond stretch | anchors at the two surfaces on the bond's axis, `e = x_2 - x_1`; normal part `e_n = e . n` (tension positive), shear part `e_t = e - e_n n` | m |
//! | tension | `F_n = max(0, lambda_n) n_sub / dt` while `e_n > 0`, else 0; `lambda_n` the joint's normal-limit impulse of the step's last substep, `n_sub` the substeps | N (simulated) |
//! | shear | `F_t = |(lambda_y, lambda_z)| n_sub / dt`, the locked shear axes' impulses | N (simulated) |
//! | breaks by tension | `F_n > s sigma_b A_ij` | - |
//! | breaks by shear | `F_t > s sigma_b A_ij` (the shear strength is the tensile one) | - |
//! | breaks by range | `sqrt(max(0, e_n)^2 + |e_t|^2) > 0.05 min(r_i, r_j)` | - |
//! | law's force | `F_i = sum contact springs - sum_bonds F_n`: a granule whose bonds pull reads a negative pressure | N |
//!
//! A bond carries load only once set: while its pair is pressed the contact carries the load
//! and its friction the shear, as in an unbonded bed, so the compaction curve is the unbonded
//! one (a bond locked while the bed still rearranges under the punch would take the
//! rearrangement as shear and break; measured, the default scene broke 95% of its bonds so,
//! and bonds set by contacts that opened mid-stroke held the bed 3.5% less dense at 100 MPa).
//!
//! `s` is the stiffness scale (`CouplingConfig::stiffness_scale`): a bond breaks at the physical
//! force `sigma_b A_ij`, which the simulation carries as `s sigma_b A_ij`, as it carries every
//! contact force. A broken bond stays broken: its pair bonds again only once `omega_ij` passes
//! the pair's largest `omega_ij` at the break by 1% (new compaction, "new pressure"), not on
//! touching again.
//!
//! # The route into Rapier
//!
//! A solver contact never pulls (rapier3d 0.36.1 clamps its normal impulse at zero), so a bond
//! is an impulse joint (`GenericJoint`): its two shear axes and its rotation locked, its normal
//! axis limited to `(-(r_i + r_j), 0]` so that it pulls once the surfaces separate and lets the
//! contact carry compression. The locked rotation makes the bond a rigid bridge, holding
//! rolling and twisting as well as sliding, as a solid bridge does; the moment it carries does
//! not enter the break rule. Each joint is a soft constraint of the contacts' own frequency and
//! damping ratio
//! (`IntegrationParameters::contact_softness`), solved implicitly with the contacts in every
//! substep: a bond of the contacts' frequency is stable at the press's step, where an explicit
//! pair force added between steps is not (`2 pi f dt` is 10 at the defaults, and an explicit
//! spring is unstable above 2: tests/bonds.rs). The forces above are the solver's: Rapier 0.36.1 writes each
//! joint row's impulse of the last substep back into the joint (`ImpulseJoint::impulses`,
//! `JointLimits::impulse`), and without joint warm-starting (Rapier's default) each substep
//! solves its own, so the force is that impulse over the substep (tests/bonds.rs reads a held
//! pull of 0.1 N as 0.1 N on both axes). A joint's static stiffness is not `m_eff (2 pi f)^2`:
//! the same pair reads its stretch times that spring as 1.46 times the force it holds, so the
//! rule reads forces, not stretches. The joints carry [`BOND_JOINT_TAG`] in their `user_data`.
//!
//! The anchors follow the granules' radii: whenever a granule's collider is resized, its
//! bonds' anchors move onto the new surface along the bond's axis in each body, keeping the
//! shear the bond has taken (anchors left on an old surface would let a dilated pair's contact
//! push while its bond pulls).
//!
//! # Limits
//!
//! Only balls bond (a bonded material on another shape is refused at registration). A bond
//! resists bending and twisting through its locked rotation, but breaks by its normal and
//! shear forces alone. There is no moisture, lubricant, air or sintering
//! in the rule: `sigma_b` is a number calibrated against a measured tensile strength, not a
//! measured interface strength.

use std::collections::{HashMap, HashSet};

use crate::rapier::dynamics::{
    GenericJoint, ImpulseJointHandle, ImpulseJointSet, JointAxesMask, JointAxis, RigidBodyHandle,
    RigidBodySet, SpringCoefficients,
};
use crate::rapier::geometry::{ColliderHandle, ColliderSet};
use crate::rapier::math::{Pose, Real, Rotation, Vector};

use super::contact_forces::GranuleSphere;
use super::handle_index::HandleIndex;

/// The `user_data` of every joint the plugin creates for a bond.
pub const BOND_JOINT_TAG: u128 = 0x7261_7069_6572_2d70_6f77_6465_722d_626f;

/// A bond breaks when its anchors separate by more than this fraction of the smaller radius.
pub const BOND_RANGE: f64 = 0.05;

/// A pending bond is set when its contact opens at least this long after the pair last
/// compacted (its `omega_ij` rising faster than [`BOND_COMPACTING_RATE`]), s; sooner, the pair
/// parted while the bed rearranged, and the bond is lost. 5 ms is 100 steps at the default
/// 5e-5 s, half the dwell. Times, not step counts, so that a halved step keeps the rule.
pub const BOND_SETTLE_S: f64 = 5e-3;

/// A pair compacts while its `omega_ij` rises faster than this, 1/s (a bed pressed at the
/// default's 20 /s gains about 20 /s; at rest it creeps far slower): 1e-4 a step at 5e-5 s.
pub const BOND_COMPACTING_RATE: f64 = 2.0;

/// A broken pair bonds again once its `omega_ij` passes the one at the break by this factor.
pub const REBOND_FACTOR: f64 = 1.01;

/// Why a bond broke.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BondBreak {
    /// Its tensile force passed `s sigma_b A`.
    Tension,
    /// Its shear force passed `s sigma_b A`.
    Shear,
    /// Its anchors separated past [`BOND_RANGE`] of the smaller radius.
    Range,
    /// One of its granules (or their bodies, or the joint) left the world.
    Removed,
    /// Pending, its contact opened less than [`BOND_SETTLE_S`] after the pair
    /// last compacted: the pair parted while the bed still rearranged.
    Parted,
}

/// One bond as the last update left it ([`crate::PowderPipeline::bonds`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BondInfo {
    /// The two granules' colliders.
    pub colliders: [ColliderHandle; 2],
    /// Its joint in the world's `ImpulseJointSet` once set (`None` while its pair is still
    /// pressed).
    pub joint: Option<ImpulseJointHandle>,
    /// Bonded area `A`, m^2.
    pub area_m2: f64,
    /// Bond strength `sigma_b`, Pa.
    pub strength_pa: f64,
    /// The physical force at which it breaks, `sigma_b A`, N.
    pub breaking_force_n: f64,
    /// Its tensile force at the last update, physical N (`F_n / s`).
    pub tension_n: f64,
    /// Its shear force at the last update, physical N (`F_t / s`).
    pub shear_n: f64,
}

/// Bonds formed and broken by one update.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct BondCounts {
    /// Bonds standing after the update.
    pub standing: usize,
    /// Bonds formed by the update (pending: their pair still pressed).
    pub formed: usize,
    /// Pending bonds set by the update (their contact opened; their joints made).
    pub set: usize,
    /// Bonds broken by tension.
    pub broken_tension: usize,
    /// Bonds broken by shear.
    pub broken_shear: usize,
    /// Bonds broken by range.
    pub broken_range: usize,
    /// Bonds removed with a granule, a body or the joint.
    pub removed: usize,
    /// Pending bonds lost as their pair parted while still compacting.
    pub parted: usize,
}

impl BondCounts {
    /// Every bond the update broke or removed.
    pub fn broken(&self) -> usize {
        self.broken_tension + self.broken_shear + self.broken_range + self.removed + self.parted
    }
}

#[derive(Debug, Clone)]
struct Bond {
    colliders: [ColliderHandle; 2],
    /// The joint and its frames once the bond is set (`None` while the pair is pressed).
    set: Option<SetBond>,
    area: f64,
    /// The largest `omega_ij` reached while touching.
    omega: f64,
    /// The network's update count when `omega` last rose.
    rose_at: u64,
    strength: f64,
    tension: f64,
    shear: f64,
}

/// A set bond's joint and its frames.
#[derive(Debug, Clone)]
struct SetBond {
    bodies: [RigidBodyHandle; 2],
    joint: ImpulseJointHandle,
    /// The bond's axis in each body's frame, unit, pointing from granule 0 to granule 1.
    axis: [Vector; 2],
    /// The joint frames' rotations in each body's frame (X along `axis`), one frame in the
    /// world when set.
    rotation: [Rotation; 2],
    /// Each collider's centre in its body's frame, m.
    centre: [Vector; 2],
    /// The radii the anchors were last set at, m.
    anchor_radius: [f64; 2],
    /// Half the gap between the surfaces when the bond was set, m: each anchor stands this
    /// far past its surface, so the bond is set without stretch.
    half_gap: f64,
}

/// One bond's reading after a step.
#[derive(Debug, Clone, Copy)]
enum Reading {
    /// Still pressed, or its contact has just opened (`open`: the bond is set at the commit).
    Pending {
        omega: f64,
        area: f64,
        open: bool,
        rose: bool,
    },
    /// Set: its forces (simulated N) and its largest omega and area.
    Set {
        tension: f64,
        shear: f64,
        omega: f64,
        area: f64,
    },
}

/// A bond to form at the commit.
#[derive(Debug, Clone, Copy)]
struct NewBond {
    granules: [usize; 2],
    omega: f64,
    area: f64,
    strength: f64,
}

/// What the read pass found, applied at the commit (nothing is changed before it).
#[derive(Debug, Clone, Default)]
pub(crate) struct BondStep {
    /// Per granule, the sum of its bonds' tensile forces, N (simulated).
    pub(crate) tension: Vec<f64>,
    /// Per bond, its reading or the reason it breaks.
    readings: Vec<Result<Reading, BondBreak>>,
    forms: Vec<NewBond>,
}

/// The pipeline's bonds: the standing ones and the pairs whose bond broke.
#[derive(Debug, Clone, Default)]
pub(crate) struct BondNetwork {
    bonds: Vec<Bond>,
    /// The pairs of `bonds`, kept with them.
    bonded: HashSet<(u64, u64)>,
    /// Pair key -> the pair's largest `omega_ij` when its bond broke.
    broken: HashMap<(u64, u64), f64>,
    counts: BondCounts,
    /// Updates committed so far.
    updates: u64,
    /// Total breaks per granule collider key (the broken bonds a granule took part in).
    breaks_of: HashMap<u64, u32>,
}

fn key_of(h: ColliderHandle) -> u64 {
    let (i, g) = h.into_raw_parts();
    ((g as u64) << 32) | i as u64
}

fn pair_key(a: ColliderHandle, b: ColliderHandle) -> (u64, u64) {
    let (ka, kb) = (key_of(a), key_of(b));
    if ka < kb { (ka, kb) } else { (kb, ka) }
}

fn to_f64(v: Vector) -> [f64; 3] {
    v.to_array().map(|x| x as f64)
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// The per-granule figures the bond passes read.
pub(crate) struct BondGranules<'a> {
    pub(crate) index: &'a HandleIndex,
    pub(crate) handles: &'a [ColliderHandle],
    /// Whether the granule may bond (a ball of a bonded material), with its `sigma_b`, Pa.
    pub(crate) strength: &'a [Option<f64>],
    pub(crate) omega: &'a [f64],
    pub(crate) radius: &'a [f64],
    pub(crate) r0: &'a [f64],
    /// Centres at this update.
    pub(crate) spheres: &'a [GranuleSphere],
}

/// The step's constants for the bond passes.
pub(crate) struct BondContext<'a> {
    pub(crate) granules: BondGranules<'a>,
    pub(crate) bodies: &'a RigidBodySet,
    pub(crate) colliders: &'a ColliderSet,
    /// Substeps over `dt`, 1/s: a joint's impulse of the last substep times this is its force.
    pub(crate) substeps_over_dt: f64,
    /// The step, s.
    pub(crate) dt: f64,
    /// [`BOND_SETTLE_S`] in updates of this step.
    pub(crate) settle_updates: u64,
    /// The stiffness scale `s`.
    pub(crate) stiffness_scale: f64,
}

impl BondNetwork {
    /// Bonds standing (set or pending).
    pub(crate) fn len(&self) -> usize {
        self.bonds.len()
    }

    pub(crate) fn counts(&self) -> BondCounts {
        self.counts
    }

    /// How many broken bonds the collider's granule took part in.
    pub(crate) fn breaks_of(&self, collider: ColliderHandle) -> u32 {
        self.breaks_of.get(&key_of(collider)).copied().unwrap_or(0)
    }

    pub(crate) fn infos(&self, stiffness_scale: f64) -> impl Iterator<Item = BondInfo> + '_ {
        self.bonds.iter().map(move |b| BondInfo {
            colliders: b.colliders,
            joint: b.set.as_ref().map(|s| s.joint),
            area_m2: b.area,
            strength_pa: b.strength,
            breaking_force_n: b.strength * b.area,
            tension_n: b.tension / stiffness_scale,
            shear_n: b.shear / stiffness_scale,
        })
    }

    /// The pairs of granule indices bonded, for cluster queries.
    pub(crate) fn granule_pairs<'a>(
        &'a self,
        index: &'a HandleIndex,
    ) -> impl Iterator<Item = [usize; 2]> + 'a {
        self.bonds
            .iter()
            .filter_map(|b| Some([index.get(b.colliders[0])?, index.get(b.colliders[1])?]))
    }

    /// Reads every bond after the step, finds the breaks, the bonds to set and the new bonds
    /// among the gather's pairs (`candidates`: `[edge, granule, granule]`), into `out`.
    /// Changes nothing of the network or the world.
    pub(crate) fn read(
        &self,
        cx: &BondContext<'_>,
        joints: &ImpulseJointSet,
        candidates: &[[u32; 3]],
        out: &mut BondStep,
    ) {
        let g = &cx.granules;
        out.tension.clear();
        out.tension.resize(g.handles.len(), 0.0);
        out.readings.clear();
        out.forms.clear();
        for bond in &self.bonds {
            let reading = self.read_bond(bond, cx, joints);
            if let (Ok(Reading::Set { tension, .. }), Some(a), Some(b)) = (
                reading,
                g.index.get(bond.colliders[0]),
                g.index.get(bond.colliders[1]),
            ) {
                out.tension[a] += tension;
                out.tension[b] += tension;
            }
            out.readings.push(reading);
        }
        for c in candidates {
            let (a, b) = (c[1], c[2]);
            if a == u32::MAX || b == u32::MAX {
                continue;
            }
            let (a, b) = (a as usize, b as usize);
            let (Some(sa), Some(sb)) = (g.strength[a], g.strength[b]) else {
                continue;
            };
            let omega = 0.5 * (g.omega[a] + g.omega[b]);
            if omega <= 0.0 || !touching(g, a, b) {
                continue;
            }
            let key = pair_key(g.handles[a], g.handles[b]);
            if self.bonded.contains(&key) {
                continue;
            }
            if self
                .broken
                .get(&key)
                .is_some_and(|&at_break| omega <= at_break * REBOND_FACTOR)
            {
                continue;
            }
            out.forms.push(NewBond {
                granules: [a, b],
                omega,
                area: omega * reduced_area(g.r0[a], g.r0[b]),
                strength: sa.min(sb),
            });
        }
    }

    /// One bond's reading after the step, or why it breaks.
    fn read_bond(
        &self,
        bond: &Bond,
        cx: &BondContext<'_>,
        joints: &ImpulseJointSet,
    ) -> Result<Reading, BondBreak> {
        let g = &cx.granules;
        let (Some(a), Some(b)) = (
            g.index.get(bond.colliders[0]),
            g.index.get(bond.colliders[1]),
        ) else {
            return Err(BondBreak::Removed);
        };
        if cx.colliders.get(bond.colliders[0]).is_none()
            || cx.colliders.get(bond.colliders[1]).is_none()
        {
            return Err(BondBreak::Removed);
        }
        let touches = touching(g, a, b);
        let (mut omega, mut area) = (bond.omega, bond.area);
        let pair_omega = 0.5 * (g.omega[a] + g.omega[b]);
        let rose = pair_omega > omega + BOND_COMPACTING_RATE * cx.dt && touches;
        if pair_omega > omega && touches {
            omega = pair_omega;
            area = omega * reduced_area(g.r0[a], g.r0[b]);
        }
        let Some(set) = &bond.set else {
            if !touches && self.updates - bond.rose_at < cx.settle_updates {
                return Err(BondBreak::Parted);
            }
            return Ok(Reading::Pending {
                omega,
                area,
                open: !touches,
                rose,
            });
        };
        let (Some(rb1), Some(rb2)) = (cx.bodies.get(set.bodies[0]), cx.bodies.get(set.bodies[1]))
        else {
            return Err(BondBreak::Removed);
        };
        let (p1, p2) = (rb1.position(), rb2.position());
        let (f1, f2) = set.frames();
        let x1 = to_f64(p1.transform_point(f1.translation));
        let x2 = to_f64(p2.transform_point(f2.translation));
        let n = to_f64(p1.rotation * set.axis[0]);
        let e: [f64; 3] = std::array::from_fn(|k| x2[k] - x1[k]);
        let e_n = dot(e, n);
        let e_t: [f64; 3] = std::array::from_fn(|k| e[k] - e_n * n[k]);
        let shear_len = dot(e_t, e_t).sqrt();
        let separation = (e_n.max(0.0).powi(2) + shear_len * shear_len).sqrt();
        if separation > BOND_RANGE * g.radius[a].min(g.radius[b]) {
            return Err(BondBreak::Range);
        }
        // The solver's own force: the joint's impulses of the step's last substep (the
        // limit's on the normal axis, the locked axes' in shear) over the substep. The normal
        // impulse is read only while the anchors are apart (the limit row is then active).
        let Some(joint) = joints.get(set.joint) else {
            return Err(BondBreak::Removed);
        };
        let per_substep = cx.substeps_over_dt;
        let tension = if e_n > 0.0 {
            (joint.data.limits[0].impulse as f64 * per_substep).max(0.0)
        } else {
            0.0
        };
        let shear = (joint.impulses[1] as f64).hypot(joint.impulses[2] as f64) * per_substep;
        let breaking = cx.stiffness_scale * bond.strength * area;
        if tension > breaking {
            return Err(BondBreak::Tension);
        }
        if shear > breaking {
            return Err(BondBreak::Shear);
        }
        Ok(Reading::Set {
            tension,
            shear,
            omega,
            area,
        })
    }

    /// Applies what [`BondNetwork::read`] found: the breaks remove their joints, the bonds
    /// whose contact opened get theirs, the new bonds stand pending.
    pub(crate) fn commit(
        &mut self,
        step: &BondStep,
        cx: &BondContext<'_>,
        softness: SpringCoefficients<Real>,
        joints: &mut ImpulseJointSet,
    ) {
        let mut counts = BondCounts::default();
        let mut readings = step.readings.iter();
        let (broken, breaks_of, bonded) = (&mut self.broken, &mut self.breaks_of, &mut self.bonded);
        let now = self.updates;
        self.bonds.retain_mut(|bond| {
            let reading = readings.next().copied().unwrap_or(Err(BondBreak::Removed));
            let cause = match reading {
                Ok(Reading::Set {
                    tension,
                    shear,
                    omega,
                    area,
                }) => {
                    (bond.tension, bond.shear, bond.omega, bond.area) =
                        (tension, shear, omega, area);
                    return true;
                }
                Ok(Reading::Pending {
                    omega,
                    area,
                    open,
                    rose,
                }) => {
                    (bond.omega, bond.area) = (omega, area);
                    if rose {
                        bond.rose_at = now;
                    }
                    if !open {
                        return true;
                    }
                    match set_bond(bond.colliders, cx, softness, joints) {
                        Some(set) => {
                            bond.set = Some(set);
                            counts.set += 1;
                            return true;
                        }
                        None => BondBreak::Removed,
                    }
                }
                Err(cause) => cause,
            };
            match cause {
                BondBreak::Tension => counts.broken_tension += 1,
                BondBreak::Shear => counts.broken_shear += 1,
                BondBreak::Range => counts.broken_range += 1,
                BondBreak::Removed => counts.removed += 1,
                BondBreak::Parted => counts.parted += 1,
            }
            if let Some(set) = &bond.set {
                joints.remove(set.joint, true);
            }
            let key = pair_key(bond.colliders[0], bond.colliders[1]);
            bonded.remove(&key);
            broken.insert(key, bond.omega);
            for h in bond.colliders {
                *breaks_of.entry(key_of(h)).or_insert(0) += 1;
            }
            false
        });
        for new in &step.forms {
            let g = &cx.granules;
            let colliders = [g.handles[new.granules[0]], g.handles[new.granules[1]]];
            self.bonded.insert(pair_key(colliders[0], colliders[1]));
            self.bonds.push(Bond {
                colliders,
                set: None,
                area: new.area,
                omega: new.omega,
                rose_at: self.updates,
                strength: new.strength,
                tension: 0.0,
                shear: 0.0,
            });
            counts.formed += 1;
        }
        counts.standing = self.bonds.len();
        self.counts = counts;
        self.updates += 1;
    }

    /// Moves the anchors of the set bonds whose granules were resized onto the new surfaces.
    pub(crate) fn follow_radii(
        &mut self,
        index: &HandleIndex,
        radius: &[f64],
        joints: &mut ImpulseJointSet,
    ) {
        for bond in &mut self.bonds {
            let Some(set) = &mut bond.set else {
                continue;
            };
            let (Some(a), Some(b)) = (index.get(bond.colliders[0]), index.get(bond.colliders[1]))
            else {
                continue;
            };
            let now = [radius[a], radius[b]];
            if now == set.anchor_radius {
                continue;
            }
            let Some(joint) = joints.get_mut(set.joint, false) else {
                continue;
            };
            set.anchor_radius = now;
            let (f1, f2) = set.frames();
            joint.data.set_local_frame1(f1);
            joint.data.set_local_frame2(f2);
        }
    }
}

impl SetBond {
    /// The joint frames: each at its granule's surface (plus half the gap it was set at) on
    /// the bond's axis, X along it.
    fn frames(&self) -> (Pose, Pose) {
        let reach = |s: usize| (self.anchor_radius[s] + self.half_gap) as Real;
        (
            Pose::from_parts(self.centre[0] + self.axis[0] * reach(0), self.rotation[0]),
            Pose::from_parts(self.centre[1] - self.axis[1] * reach(1), self.rotation[1]),
        )
    }
}

/// Whether two ball granules overlap (centres closer than the radii's sum).
fn touching(g: &BondGranules<'_>, a: usize, b: usize) -> bool {
    let (ca, cb) = (g.spheres[a].centre, g.spheres[b].centre);
    let d2: f64 = (0..3).map(|k| (ca[k] as f64 - cb[k] as f64).powi(2)).sum();
    let reach = g.radius[a] + g.radius[b];
    d2 < reach * reach
}

/// `pi r*^2` with `r* = 2 r_a r_b / (r_a + r_b)`, m^2.
fn reduced_area(ra: f64, rb: f64) -> f64 {
    let r = 2.0 * ra * rb / (ra + rb);
    std::f64::consts::PI * r * r
}

/// The joint of a bond whose contact has opened, inserted into `joints`, its anchors at the
/// pair's surfaces as they stand; `None` when the pair cannot take one (a granule without a
/// body, both on one body, coincident centres).
fn set_bond(
    colliders: [ColliderHandle; 2],
    cx: &BondContext<'_>,
    softness: SpringCoefficients<Real>,
    joints: &mut ImpulseJointSet,
) -> Option<SetBond> {
    let g = &cx.granules;
    let (a, b) = (g.index.get(colliders[0])?, g.index.get(colliders[1])?);
    let (ca, cb) = (
        cx.colliders.get(colliders[0])?,
        cx.colliders.get(colliders[1])?,
    );
    let (ba, bb) = (ca.parent()?, cb.parent()?);
    if ba == bb {
        return None;
    }
    let (pa, pb) = (cx.bodies.get(ba)?.position(), cx.bodies.get(bb)?.position());
    let (wa, wb) = (ca.position().translation, cb.position().translation);
    let d = wb - wa;
    let len = d.length();
    if len.is_nan() || len <= 0.0 {
        return None;
    }
    let n = d / len;
    // Frame 1 takes X onto the axis in body 1; frame 2 is the same world frame in body 2, so
    // the locked rotation starts without error.
    let rot1 = Rotation::from_rotation_arc(Vector::X, pa.rotation.inverse() * n);
    let rot2 = (pb.rotation.inverse() * pa.rotation * rot1).normalize();
    let (ra, rb) = (g.radius[a], g.radius[b]);
    let set = SetBond {
        bodies: [ba, bb],
        joint: ImpulseJointHandle::invalid(),
        axis: [rot1 * Vector::X, rot2 * Vector::X],
        rotation: [rot1, rot2],
        centre: [
            pa.inverse_transform_point(wa),
            pb.inverse_transform_point(wb),
        ],
        anchor_radius: [ra, rb],
        half_gap: (0.5 * (len as f64 - ra - rb)).max(0.0),
    };
    let (f1, f2) = set.frames();
    let mut joint =
        GenericJoint::new(JointAxesMask::LIN_Y | JointAxesMask::LIN_Z | JointAxesMask::ANG_AXES);
    joint.set_local_frame1(f1).set_local_frame2(f2);
    joint.set_limits(JointAxis::LinX, [-((ra + rb) as Real), 0.0]);
    joint.softness = softness;
    joint.user_data = BOND_JOINT_TAG;
    let handle = joints.insert(ba, bb, joint, true);
    Some(SetBond {
        joint: handle,
        ..set
    })
}

/// The largest set of granules joined by standing bonds: its members' indices among `mass`'s
/// granules and its share of their total mass (1 for one granule alone, 0 for none).
pub(crate) fn largest_cluster(
    pairs: impl Iterator<Item = [usize; 2]>,
    mass: &[f64],
) -> (Vec<usize>, f64) {
    let n = mass.len();
    if n == 0 {
        return (Vec::new(), 0.0);
    }
    let mut parent: Vec<usize> = (0..n).collect();
    fn root(parent: &mut [usize], mut i: usize) -> usize {
        while parent[i] != i {
            parent[i] = parent[parent[i]];
            i = parent[i];
        }
        i
    }
    for [a, b] in pairs {
        let (ra, rb) = (root(&mut parent, a), root(&mut parent, b));
        if ra != rb {
            parent[ra.max(rb)] = ra.min(rb);
        }
    }
    let mut cluster_mass = vec![0.0; n];
    for (i, m) in mass.iter().enumerate() {
        let r = root(&mut parent, i);
        cluster_mass[r] += m;
    }
    let (best, &best_mass) = cluster_mass
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))
        .expect("at least one granule");
    let members = (0..n).filter(|&i| root(&mut parent, i) == best).collect();
    let total: f64 = mass.iter().sum();
    (members, if total > 0.0 { best_mass / total } else { 0.0 })
}
