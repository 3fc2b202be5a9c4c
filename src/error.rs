//! The crate's one error type.
//!
//! Every variant is structured: it names the field (or keyword, or file), the value that was
//! given, and what would have been accepted, so a caller can both show it to a user and match
//! on it. Nothing in this crate panics on user input; it returns one of these instead.

use std::borrow::Cow;
use std::path::PathBuf;

/// Everything that can go wrong in rapier-powder.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PowderError {
    /// A number outside the range its field accepts.
    #[error("{field} = {value} is out of range: allowed {allowed}")]
    OutOfRange {
        /// The field, with its owner (`material.alpha_min`, `settings.pressure_avg_time`).
        field: Cow<'static, str>,
        /// The value that was given.
        value: f64,
        /// The allowed range, in interval notation (`(0, 1)`, `[0, inf)`).
        allowed: Cow<'static, str>,
    },

    /// A field that the chosen model needs was left out.
    #[error("{field} is required {because}")]
    MissingField {
        /// The field that is missing.
        field: &'static str,
        /// Why the model needs it (`because use_hardening is base`).
        because: String,
    },

    /// A non-finite number passed to an update (NaN or infinite). The state is unchanged.
    #[error("{quantity} = {value} is not finite: an update needs finite input")]
    NonFinite {
        /// What the number is (`p_this`, `dt`).
        quantity: &'static str,
        /// The value that was given.
        value: f64,
    },

    /// A granule whose update input is not finite: its collider's position, or the force or
    /// stiffness its contacts sum to (a body, a contact or an integration parameter went
    /// NaN or infinite). The update changed nothing.
    #[error(
        "collider {collider:?} (index, generation): its {quantity} = {value} is not finite; \
         the update changed nothing"
    )]
    NonFiniteGranule {
        /// The granule collider's (index, generation).
        collider: (u32, u32),
        /// What is not finite (`centre`, `contact force`, `contact stiffness`).
        quantity: &'static str,
        /// The value read.
        value: f64,
    },

    /// An update that follows the last one with no Rapier step between them: the collider's
    /// contacts are still those of its radius before the last update's resize, or its moving
    /// body has not moved. Call `update` (or `update_world`) once after every step, or
    /// `step_world` for both.
    #[error(
        "collider {collider:?} (index, generation): the world was not stepped since the last \
         update (the collider's contacts still read its radius before that update's resize, \
         or its moving body has not moved): update once after every step, or call \
         step_world (this update changed nothing)"
    )]
    NotStepped {
        /// A granule collider that tells: resized by the last update, or on a moving body.
        collider: (u32, u32),
    },

    /// A collider handle that is not in the collider set.
    #[error("collider {collider:?} (index, generation) is not in the collider set")]
    UnknownCollider {
        /// The handle's (index, generation).
        collider: (u32, u32),
    },

    /// A granule collider must be attached to a rigid body (its mass moves with it): at
    /// registration, and at every update (a body removed without its colliders).
    #[error(
        "collider {collider:?} (index, generation) has no parent rigid body; granules need \
         one (a body removed without its colliders leaves them standalone: remove the collider \
         too, and the next update drops the granule)"
    )]
    NoParentBody {
        /// The handle's (index, generation).
        collider: (u32, u32),
    },

    /// A collider registered twice.
    #[error("collider {collider:?} (index, generation) is already a granule")]
    AlreadyGranule {
        /// The handle's (index, generation).
        collider: (u32, u32),
    },

    /// A shape the plugin cannot rescale.
    #[error(
        "collider {collider:?} has shape {shape}; granules may be Ball, Cuboid, Capsule, Cylinder or ConvexPolyhedron"
    )]
    UnsupportedShape {
        /// The handle's (index, generation).
        collider: (u32, u32),
        /// The shape type found.
        shape: String,
    },

    /// A granule of a bonded material whose shape is not a ball: only balls bond.
    #[error(
        "collider {collider:?} has shape {shape} and its material sets material.bond_strength_pa: only Ball granules bond"
    )]
    BondedShape {
        /// The handle's (index, generation).
        collider: (u32, u32),
        /// The shape type found.
        shape: String,
    },

    /// An update without the world's impulse joints while granules may bond.
    #[error(
        "granules of a bonded material (material.bond_strength_pa) need the world's impulse joints: RapierSets::impulse_joints is None"
    )]
    BondsNeedJoints,

    /// A material id that was never registered.
    #[error("material id {id} is not registered")]
    UnknownMaterial {
        /// The id.
        id: usize,
    },

    /// A `fix ... powder/update` command line that does not parse.
    #[error("fix command: {0}")]
    FixCommand(#[from] FixCommandError),

    /// A RON file or string that does not parse into the type it should.
    #[error("{}: {source}", path.as_ref().map_or("RON input".to_string(), |p| p.display().to_string()))]
    Ron {
        /// The file, when the input came from one.
        path: Option<PathBuf>,
        /// What RON said, with line and column.
        #[source]
        source: Box<ron::error::SpannedError>,
    },

    /// An output file (CSV, plot) that could not be written.
    #[error("{}: {message}", path.display())]
    Output {
        /// The file.
        path: PathBuf,
        /// What the writer said.
        message: String,
    },

    /// An input table (CSV) that does not hold what it should: a missing column, a cell that
    /// is not a number.
    #[error("{}{}: {message}", path.display(), line.map_or(String::new(), |l| format!(" line {l}")))]
    Input {
        /// The file.
        path: PathBuf,
        /// The line, when the problem has one (1 is the header).
        line: Option<u64>,
        /// What is wrong, naming the column and the value.
        message: String,
    },

    /// A file that could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What the operating system said.
        #[source]
        source: std::io::Error,
    },
}

/// What is wrong with a `fix ID group powder/update keyword value ...` line.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum FixCommandError {
    /// The line starts with `fix` but not with `fix ID group powder/update`.
    #[error("expected `fix ID group powder/update keyword value ...`, found style `{found}`")]
    WrongStyle {
        /// The token found where `powder/update` should be (empty when the line ended early).
        found: String,
    },
    /// A keyword the command does not have.
    #[error("unknown keyword `{keyword}`; allowed: {allowed}")]
    UnknownKeyword {
        /// The keyword as written.
        keyword: String,
        /// The keywords the command has.
        allowed: &'static str,
    },
    /// A keyword at the end of the line with no value after it.
    #[error("keyword `{keyword}` has no value; expected {expected}")]
    MissingValue {
        /// The keyword.
        keyword: String,
        /// What its value should be.
        expected: &'static str,
    },
    /// A value that its keyword does not accept.
    #[error("keyword `{keyword}` has bad value `{value}`; expected {expected}")]
    BadValue {
        /// The keyword.
        keyword: String,
        /// The value as written.
        value: String,
        /// What its value should be.
        expected: &'static str,
    },
    /// The same keyword given twice in one line.
    #[error("keyword `{keyword}` is given twice")]
    Duplicate {
        /// The keyword.
        keyword: String,
    },
}
