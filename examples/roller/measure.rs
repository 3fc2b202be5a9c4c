//! What the roller example measures: the layer's density map, its cells' zones against the
//! track, and strips of cells.

use crate::scene::Roller;

/// One cell of the density map: a column of the layer over a square of the tray.
///
/// Its `relative_density` is the one the radius mapping implies: a granule of alpha `a` is
/// a collider of volume `V0 (alpha_min / a)^(3 beta)` holding the solid `alpha_min V0`, and
/// in a bed at the mapping's jammed ball fraction `phi_jam` that is the relative density
/// `a^(3 beta)` (`alpha_min phi_jam` at the fill, 1 fully dense); the cell takes its
/// granules' mass-weighted mean. Why that and not the column's solid volume over its
/// height (kept as `column_density`): a few tens of granules a cell make the column figure
/// noisy (one granule more or less, or one standing proud of the surface, moves it by
/// several per cent), and it cannot tell a densified column from a thinner one whose
/// granules the roller pushed aside; the mapped figure reads the granules' own compaction.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Cell {
    /// Cell centre along the track, mm.
    pub x_mm: f64,
    /// Cell centre across the track, mm (0 on the track's centre line).
    pub z_mm: f64,
    /// Mass-weighted mean of `alpha^(3 beta)` of the granules whose centres lie in the
    /// column (0 for an empty cell).
    pub relative_density: f64,
    /// Granules whose centres lie in the column.
    pub granules: usize,
    /// Mass-weighted mean alpha of those granules (0 for an empty cell).
    pub mean_alpha: f64,
    /// Solid volume of those granules over the column's volume up to the layer's local
    /// height (0 for an empty cell).
    pub column_density: f64,
    /// The layer's local height: the highest granule top in the column, mm.
    pub height_mm: f64,
    /// Solid volume in the column, mm^3 (for strip sums).
    pub solid_volume_mm3: f64,
    /// Column volume up to the local height, mm^3.
    pub column_volume_mm3: f64,
    /// Granule mass in the column, kg (for strip means).
    pub mass_kg: f64,
}

/// Where a cell lies against the track.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Zone {
    /// Wholly under the roller's length, within the part of the track it travelled.
    Under,
    /// Beyond the roller's ends by at least a cell, within its travel.
    Beside,
    /// Neither (at the roller's ends or outside its travel).
    Other,
}

/// Strip figures: a set of cells summed.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct Strip {
    /// Mass-weighted mean of the cells' mapped relative density (see [`Cell`]).
    pub relative_density: f64,
    /// Solid volume over column volume, summed over the strip's cells.
    pub column_density: f64,
    /// Mass-weighted mean alpha over the strip.
    pub mean_alpha: f64,
    /// Granules in the strip.
    pub granules: usize,
    /// Mean local height, mm.
    pub mean_height_mm: f64,
}

impl Strip {
    /// The sums over `cells`.
    pub fn of<'a>(cells: impl IntoIterator<Item = &'a Cell>) -> Strip {
        let (mut solid, mut column, mut mass, mut weighted, mut mapped) = (0.0, 0.0, 0.0, 0.0, 0.0);
        let (mut n, mut h, mut count) = (0, 0.0, 0);
        for c in cells {
            solid += c.solid_volume_mm3;
            column += c.column_volume_mm3;
            mass += c.mass_kg;
            weighted += c.mass_kg * c.mean_alpha;
            mapped += c.mass_kg * c.relative_density;
            n += c.granules;
            h += c.height_mm;
            count += 1;
        }
        let ratio = |a: f64, b: f64| if b > 0.0 { a / b } else { 0.0 };
        Strip {
            relative_density: ratio(mapped, mass),
            column_density: ratio(solid, column),
            mean_alpha: ratio(weighted, mass),
            granules: n,
            mean_height_mm: ratio(h, count as f64),
        }
    }
}

impl Roller {
    /// The layer's density map on square cells of side `cell_mm` from the tray's corner
    /// (x along the track, z across), row by row in x then z.
    pub fn density_map(&self, cell_mm: f64) -> Vec<Cell> {
        let s = &self.scene;
        let nx = (s.tray_length_mm / cell_mm).round().max(1.0) as usize;
        let nz = (s.tray_width_mm / cell_mm).round().max(1.0) as usize;
        let (cx, cz) = (s.tray_length_mm / nx as f64, s.tray_width_mm / nz as f64);
        let mut cells: Vec<Cell> = (0..nx * nz)
            .map(|k| Cell {
                x_mm: -0.5 * s.tray_length_mm + cx * ((k / nz) as f64 + 0.5),
                z_mm: -0.5 * s.tray_width_mm + cz * ((k % nz) as f64 + 0.5),
                relative_density: 0.0,
                granules: 0,
                mean_alpha: 0.0,
                column_density: 0.0,
                height_mm: 0.0,
                solid_volume_mm3: 0.0,
                column_volume_mm3: 0.0,
                mass_kg: 0.0,
            })
            .collect();
        let material = self.powder.material(rapier_powder::MaterialId(0));
        let rho = material.map_or(1.0, |m| m.solid_density);
        let beta = material.map_or(1.0 / 3.0, |m| {
            self.powder.config().radius_mapping.beta(m.alpha_min)
        });
        for g in self.powder.granules() {
            let p = self.world.colliders[g.collider].translation();
            let (x, y, z) = (1e3 * p.x as f64, 1e3 * p.y as f64, 1e3 * p.z as f64);
            let i = ((x + 0.5 * s.tray_length_mm) / cx).floor();
            let k = ((z + 0.5 * s.tray_width_mm) / cz).floor();
            if !(i >= 0.0 && k >= 0.0 && (i as usize) < nx && (k as usize) < nz) {
                continue;
            }
            let c = &mut cells[i as usize * nz + k as usize];
            c.granules += 1;
            c.mass_kg += g.mass;
            c.mean_alpha += g.mass * g.alpha;
            c.relative_density += g.mass * g.alpha.powf(3.0 * beta);
            c.solid_volume_mm3 += 1e9 * g.mass / rho;
            c.height_mm = c.height_mm.max(y + 1e3 * g.radius);
        }
        for c in &mut cells {
            if c.granules > 0 {
                c.mean_alpha /= c.mass_kg;
                c.relative_density /= c.mass_kg;
                c.column_volume_mm3 = cx * cz * c.height_mm;
                c.column_density = c.solid_volume_mm3 / c.column_volume_mm3;
            }
        }
        cells
    }

    /// Where a cell of the map lies against the track.
    pub fn zone(&self, cell: &Cell, cell_mm: f64) -> Zone {
        let (a, b) = self.scene.track_mm();
        let b = b.min(1e3 * self.rolled_to_m);
        if cell.x_mm < a || cell.x_mm > b {
            return Zone::Other;
        }
        self.zone_across(cell, cell_mm)
    }

    /// Where a cell lies across the track, whatever its position along it.
    pub fn zone_across(&self, cell: &Cell, cell_mm: f64) -> Zone {
        let s = &self.scene;
        let half = 0.5 * s.roller_length_mm;
        let edge = cell.z_mm.abs();
        if edge + 0.5 * cell_mm <= half + 1e-9 {
            Zone::Under
        } else if edge - 0.5 * cell_mm >= half + cell_mm - 1e-9 {
            Zone::Beside
        } else {
            Zone::Other
        }
    }
}
