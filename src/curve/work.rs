//! The work of compaction: the areas of the upper punch's force-displacement loop (read off a
//! press record by `CompactionWork::of_rows`, in `press`).

/// The upper punch's work on the compact, J, from a press record: the areas of its force
/// against displacement.
///
/// ```text
/// loading_j           integral of F dx along the held loading curve: from the compression's
///                     first row (force taken as 0) through each held point, trapezoids
/// loading_recorded_j  the same over every compression row with the solver's force
///                     (springs and dashpots): what the punch did at this loading rate,
///                     the rate-dependent stress included
/// elastic_j           integral of F dx over the unloading: from the dwell's last row as the
///                     punch rises, the work the compact gives back
/// net_j               loading_j - elastic_j: the work the compact keeps
/// elastic_fraction    elastic_j / loading_j
/// ```
///
/// `F` is the upper punch force (`upper_force_n`, N) and `x` its travel (mm, taken to m); a
/// dwell does no work. The held curve is the record's check of the bed at rest, the recorded
/// work is what the simulated punch spent; the gap between them is the rate-dependent stress
/// the moving rows carry (`curve::MovingRowExcess`). The "work of compaction" of tabletting
/// is the net work; the elastic fraction is the compact's elastic recovery in energy.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CompactionWork {
    /// Work along the held loading curve, J.
    pub loading_j: f64,
    /// Work over every compression row, the solver's force, J.
    pub loading_recorded_j: f64,
    /// Work given back by the unloading, J.
    pub elastic_j: f64,
    /// `loading_j - elastic_j`, J.
    pub net_j: f64,
    /// `elastic_j / loading_j`, -.
    pub elastic_fraction: f64,
}
