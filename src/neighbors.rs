//! Neighbour search: a linked-cell grid feeds a Verlet list with a skin. The list is rebuilt
//! only when some particle (or wall) has moved more than half the skin. Tangential history is
//! keyed by pair (first < second) and carried across rebuilds by a merge of sorted lists.

use serde::{Deserialize, Serialize};

use crate::error::StepError;
use crate::math::{Real, Vector3};
use crate::particles::ParticleSet;
use crate::walls::WallSet;

/// Walls within reach of one particle at once. The silos need at most three (a sphere in the
/// corner between the hopper, the plug and the insert; a box corner has three walls too). The
/// candidates are listed compactly (only particles near a wall have any), so the bound costs
/// no memory; more are refused with an error that names the particle and the capacity.
pub const MAX_WALL_CONTACTS: usize = 4;

/// Particles per force block: an eighth of the particles, within these bounds (see
/// [`force_block`]).
const FORCE_BLOCK_MIN: usize = 512;
const FORCE_BLOCK_MAX: usize = 4096;

/// Particles per force block for a world of `n` particles. The pair stage runs block by
/// block: a pair whose two particles lie in the same block adds its force to both at once; a
/// pair that reaches into a later block leaves the second particle's half in a deferred slot,
/// gathered by that particle afterwards. The blocks depend on the particle count only (not
/// on the threads), so every particle sums its forces in the same order for any number of
/// threads. Eight or more blocks keep two to four threads busy; large blocks keep most pairs
/// inside one (the deferred halves cost a write and a gather each).
pub fn force_block(n: usize) -> usize {
    (n / 8).clamp(FORCE_BLOCK_MIN, FORCE_BLOCK_MAX)
}

/// One candidate wall contact of a particle: its history and, after a step, its force.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize)]
pub struct WallContact {
    pub wall: u16,
    pub segment: u16,
    pub in_contact: bool,
    /// Tangential spring (history).
    pub spring: Vector3,
    /// Force on the particle this step.
    pub force: Vector3,
    pub normal_force: Real,
}

/// The Verlet list and its contact history: state, saved in checkpoints.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct ContactSet {
    pub skin: Real,
    /// Pair k is (first[k], second[k]), first < second, sorted by (first, second).
    pub first: Vec<u32>,
    pub second: Vec<u32>,
    /// Tangential spring of pair k: in 3D the displacement vector; in planar mode its signed
    /// length along the tangent t = ŷ × n, kept in x ([`crate::contact::Space::spring`]).
    pub spring: Vec<Vector3>,
    /// Pairs whose first particle is i: first_offsets[i]..first_offsets[i+1].
    pub first_offsets: Vec<u32>,
    /// Particles per force block ([`force_block`]).
    pub block_size: usize,
    /// Pairs reaching from one force block into a later one ("deferred"), numbered in pair
    /// order: those of block b are deferred_start[b]..deferred_start[b + 1].
    pub deferred_start: Vec<u32>,
    /// Deferred pairs whose second particle is i:
    /// deferred_of[deferred_offsets[i]..deferred_offsets[i + 1]], ascending.
    pub deferred_offsets: Vec<u32>,
    pub deferred_of: Vec<u32>,
    /// Wall candidates of particle i (at most MAX_WALL_CONTACTS):
    /// wall_contacts[wall_offsets[i]..wall_offsets[i + 1]], `wall_count[i]` of them.
    pub wall_count: Vec<u8>,
    pub wall_offsets: Vec<u32>,
    pub wall_contacts: Vec<WallContact>,
    /// Positions at the last rebuild.
    pub reference_position: Vec<Vector3>,
    /// Largest wall-surface displacement since the last rebuild.
    pub wall_motion: Real,
    /// Force blocks without an active particle at this rebuild
    /// ([`ContactSet::mark_idle_blocks`]): the pair stage skips them. Rebuilt, not saved.
    #[serde(skip)]
    pub idle_blocks: Vec<bool>,
    /// The idle blocks that were not idle before this rebuild: their forces, torques and
    /// health are cleared once ([`crate::world::World`] does it after the rebuild).
    #[serde(skip)]
    pub newly_idle: Vec<u32>,
    /// `idle_blocks` of the rebuild before (scratch of [`ContactSet::mark_idle_blocks`]).
    #[serde(skip)]
    pub(crate) was_idle: Vec<bool>,
    /// False forces a rebuild before the next force evaluation.
    pub valid: bool,
    pub rebuilds: u64,
}

/// Positions at the last rebuild and how far from them a particle may move.
#[derive(Clone, Copy, Debug)]
pub struct DisplacementWatch<'a> {
    pub reference: &'a [Vector3],
    pub limit_sq: Real,
}

/// Scratch of the rebuild (not state).
#[derive(Debug, Default)]
pub struct NeighborScratch {
    cell_start: Vec<u32>,
    cell_particles: Vec<u32>,
    particle_cell: Vec<u32>,
    /// The springs that were not zero before the rebuild (the only history a new list can
    /// inherit), by first particle: (history_second[h], history_spring[h]) for h in
    /// history_offsets[i]..history_offsets[i + 1], ascending in second. Touching pairs are a
    /// fraction of the listed ones, so this costs less than a second copy of the lists.
    history_second: Vec<u32>,
    history_spring: Vec<Vector3>,
    history_offsets: Vec<u32>,
    /// The wall candidates before the rebuild (their springs are carried by wall id).
    old_wall_offsets: Vec<u32>,
    old_wall_contacts: Vec<WallContact>,
}

impl ContactSet {
    pub fn new(skin: Real) -> Self {
        Self {
            skin,
            ..Self::default()
        }
    }

    pub fn pair_count(&self) -> usize {
        self.first.len()
    }

    /// Pairs whose second particle's half is deferred to the gather (see [`force_block`]).
    pub fn deferred_count(&self) -> usize {
        self.deferred_of.len()
    }

    /// Marks the force blocks without an active particle. Such a block has no listed pair and
    /// no wall candidate, and its particles' forces only need to stay zero, as the closing
    /// kick writes them for an inactive particle: on a rank of a decomposed world most blocks
    /// are like that (the particles other ranks own), and their gravity, zeroing and wall loop
    /// cost ~20 ns per particle-step, a third of a live particle's. Skipping them changes no
    /// bit once the newly idle ones are cleared.
    pub(crate) fn mark_idle_blocks(&mut self, flags: &[u8]) {
        let block = self.block_size.max(1);
        std::mem::swap(&mut self.idle_blocks, &mut self.was_idle);
        // The last rebuild's blocks are these blocks only for the same particle count (the
        // block size follows it); its count is still in the reference positions here.
        let same_blocks = self.reference_position.len() == flags.len()
            && self.was_idle.len() == flags.len().div_ceil(block);
        self.idle_blocks.clear();
        self.idle_blocks.extend(
            flags
                .chunks(block)
                .map(|p| p.iter().all(|f| f & crate::particles::flags::ACTIVE == 0)),
        );
        self.newly_idle.clear();
        for (b, &idle) in self.idle_blocks.iter().enumerate() {
            if idle && !(same_blocks && self.was_idle[b]) {
                self.newly_idle.push(b as u32);
            }
        }
    }

    /// Numbers the deferred pairs of lists not made by [`Self::rebuild`] (gathered over ranks,
    /// or restricted to a rank's particles).
    #[cfg_attr(not(feature = "mpi"), allow(dead_code))]
    pub(crate) fn renumber_deferred_pairs(&mut self, n: usize) {
        self.number_deferred_pairs(n, &mut Vec::new());
    }

    /// Numbers the pairs that cross a force-block boundary, and lists them by second particle.
    fn number_deferred_pairs(&mut self, n: usize, cursor: &mut Vec<u32>) {
        let block = force_block(n);
        self.block_size = block;
        let blocks = n.div_ceil(block);
        self.deferred_start.clear();
        self.deferred_offsets.clear();
        self.deferred_offsets.resize(n + 1, 0);
        let mut deferred = 0u32;
        for b in 0..blocks {
            self.deferred_start.push(deferred);
            let end = ((b + 1) * block).min(n);
            let pairs = self.first_offsets[b * block] as usize..self.first_offsets[end] as usize;
            for &j in &self.second[pairs] {
                if j as usize >= end {
                    self.deferred_offsets[j as usize + 1] += 1;
                    deferred += 1;
                }
            }
        }
        self.deferred_start.push(deferred);
        for i in 0..n {
            self.deferred_offsets[i + 1] += self.deferred_offsets[i];
        }
        self.deferred_of.clear();
        self.deferred_of.resize(deferred as usize, 0);
        cursor.clear();
        cursor.extend_from_slice(&self.deferred_offsets[..n]);
        let mut number = 0u32;
        for (k, &j) in self.second.iter().enumerate() {
            let end = ((self.first[k] as usize / block + 1) * block).min(n);
            if j as usize >= end {
                let slot = &mut cursor[j as usize];
                self.deferred_of[*slot as usize] = number;
                *slot += 1;
                number += 1;
            }
        }
    }

    /// What the drift must watch for the list to stay valid: each active particle's
    /// displacement since the last rebuild against half the skin less the walls' motion.
    /// None when the list must be rebuilt anyway.
    pub fn displacement_watch(&self, particles: usize) -> Option<DisplacementWatch<'_>> {
        if !self.valid || self.reference_position.len() != particles {
            return None;
        }
        let budget = 0.5 * self.skin - self.wall_motion;
        (budget > 0.0).then_some(DisplacementWatch {
            reference: &self.reference_position,
            limit_sq: budget * budget,
        })
    }

    /// Rebuilds the pair and wall lists, carrying tangential history over.
    pub fn rebuild(
        &mut self,
        particles: &ParticleSet,
        walls: &WallSet,
        planar: bool,
        scratch: &mut NeighborScratch,
        step: u64,
    ) -> Result<(), StepError> {
        let n = particles.len();
        let had_history = self.keep_history(n, scratch);
        let grid = CellGrid::cover(particles, self.skin, planar);
        scratch.bin(particles, &grid);
        self.list_pairs(particles, &grid, scratch, had_history);
        self.number_deferred_pairs(n, &mut scratch.particle_cell);
        self.mark_idle_blocks(&particles.flags[..n]);
        self.list_wall_candidates(particles, walls, had_history, step, scratch)?;

        self.reference_position.clear();
        self.reference_position
            .extend_from_slice(&particles.position);
        self.wall_motion = 0.0;
        self.valid = true;
        self.rebuilds += 1;
        Ok(())
    }

    /// Bytes the lists hold (their capacity), by item, for the memory budget.
    pub fn heap_items(&self) -> [(&'static str, usize); 5] {
        [
            (
                "pair lists (first, second, spring)",
                heap(&self.first) + heap(&self.second) + heap(&self.spring),
            ),
            ("pair offsets", heap(&self.first_offsets)),
            (
                "deferred-pair lists",
                heap(&self.deferred_start) + heap(&self.deferred_offsets) + heap(&self.deferred_of),
            ),
            (
                "wall candidates",
                heap(&self.wall_count) + heap(&self.wall_offsets) + heap(&self.wall_contacts),
            ),
            ("reference positions", heap(&self.reference_position)),
        ]
    }

    /// Wall candidates of particle `i`, with their history and last forces.
    pub fn wall_candidates(&self, i: usize) -> &[WallContact] {
        &self.wall_contacts[self.wall_offsets[i] as usize..self.wall_offsets[i + 1] as usize]
    }

    /// Copies the pairs' non-zero springs into the scratch (the new list inherits them from
    /// there) and empties the pair lists, keeping their capacity; true when the old lists
    /// belong to the same particles. A spring counts as non-zero by its bits, so a -0.0 is
    /// carried as it was.
    fn keep_history(&mut self, n: usize, scratch: &mut NeighborScratch) -> bool {
        let had_history = self.first_offsets.len() == n + 1;
        scratch.history_second.clear();
        scratch.history_spring.clear();
        scratch.history_offsets.clear();
        if had_history {
            for i in 0..n {
                scratch
                    .history_offsets
                    .push(scratch.history_second.len() as u32);
                let pairs = self.first_offsets[i] as usize..self.first_offsets[i + 1] as usize;
                for k in pairs {
                    let spring = self.spring[k];
                    if spring.iter().any(|c| c.to_bits() != 0) {
                        scratch.history_second.push(self.second[k]);
                        scratch.history_spring.push(spring);
                    }
                }
            }
            scratch
                .history_offsets
                .push(scratch.history_second.len() as u32);
        }
        self.first.clear();
        self.second.clear();
        self.spring.clear();
        self.first_offsets.clear();
        had_history
    }

    /// Lists the pairs (i, j > i) closer than their radii plus the skin from the binned
    /// particles, each particle's partners sorted, and carries the springs of pairs that
    /// persist.
    fn list_pairs(
        &mut self,
        particles: &ParticleSet,
        grid: &CellGrid,
        scratch: &NeighborScratch,
        had_history: bool,
    ) {
        let n = particles.len();
        let [nx, ny, nz] = grid.dims;
        let (ky, ky_span) = if grid.planar {
            (0usize, 0usize)
        } else {
            (1, 1)
        };
        for i in 0..n {
            self.first_offsets.push(self.first.len() as u32);
            let c = scratch.particle_cell[i];
            if c == u32::MAX {
                continue;
            }
            let c = c as usize;
            let (cx, cy, cz) = (c % nx, (c / nx) % ny, c / (nx * ny));
            let start = self.first.len();
            let pi = particles.position[i];
            let ri = particles.radius[i];
            for z in cz.saturating_sub(1)..=(cz + 1).min(nz - 1) {
                for y in cy.saturating_sub(ky)..=(cy + ky_span).min(ny - 1) {
                    for x in cx.saturating_sub(1)..=(cx + 1).min(nx - 1) {
                        let other = (z * ny + y) * nx + x;
                        let range = scratch.cell_start[other] as usize
                            ..scratch.cell_start[other + 1] as usize;
                        for &j in &scratch.cell_particles[range] {
                            if j as usize <= i {
                                continue;
                            }
                            let reach = ri + particles.radius[j as usize] + self.skin;
                            if (pi - particles.position[j as usize]).norm_squared() < reach * reach
                            {
                                self.first.push(i as u32);
                                self.second.push(j);
                            }
                        }
                    }
                }
            }
            self.second[start..].sort_unstable();
            // Carry the springs of pairs that persist (both lists sorted by second).
            let mut old = if had_history {
                scratch.history_offsets[i] as usize..scratch.history_offsets[i + 1] as usize
            } else {
                0..0
            };
            for k in start..self.second.len() {
                let j = self.second[k];
                while old.start < old.end && scratch.history_second[old.start] < j {
                    old.start += 1;
                }
                let carried = if old.start < old.end && scratch.history_second[old.start] == j {
                    scratch.history_spring[old.start]
                } else {
                    Vector3::zeros()
                };
                self.spring.push(carried);
            }
        }
        self.first_offsets.push(self.first.len() as u32);
        trim_capacity(&mut self.first);
        trim_capacity(&mut self.second);
        trim_capacity(&mut self.spring);
    }

    /// Wall candidates, listed compactly, their history carried by wall id from the old
    /// candidates (moved into the scratch).
    fn list_wall_candidates(
        &mut self,
        particles: &ParticleSet,
        walls: &WallSet,
        had_history: bool,
        step: u64,
        scratch: &mut NeighborScratch,
    ) -> Result<(), StepError> {
        let n = particles.len();
        let old_walls = had_history && self.wall_offsets.len() == n + 1;
        std::mem::swap(&mut self.wall_offsets, &mut scratch.old_wall_offsets);
        std::mem::swap(&mut self.wall_contacts, &mut scratch.old_wall_contacts);
        self.wall_offsets.clear();
        self.wall_contacts.clear();
        self.wall_count.clear();
        for i in 0..n {
            self.wall_offsets.push(self.wall_contacts.len() as u32);
            let old = if old_walls {
                &scratch.old_wall_contacts
                    [scratch.old_wall_offsets[i] as usize..scratch.old_wall_offsets[i + 1] as usize]
            } else {
                &[]
            };
            let mut count = 0usize;
            let range = particles.radius[i] + self.skin;
            let in_reach = if particles.is_active(i) {
                walls.walls.as_slice()
            } else {
                &[]
            };
            for (w, wall) in in_reach.iter().enumerate() {
                if !wall.enabled {
                    continue;
                }
                if wall
                    .geometry
                    .closest_point(&particles.position[i], range)
                    .is_none()
                {
                    continue;
                }
                if count == MAX_WALL_CONTACTS {
                    // The lists stay whole (the later particles without candidates); the
                    // run stops on the error.
                    self.wall_count.push(count as u8);
                    self.wall_count.resize(n, 0);
                    self.wall_offsets
                        .resize(n + 1, self.wall_contacts.len() as u32);
                    self.valid = false;
                    return Err(StepError::TooManyWallContacts {
                        step,
                        particle: i,
                        capacity: MAX_WALL_CONTACTS,
                    });
                }
                let mut entry = WallContact {
                    wall: w as u16,
                    ..WallContact::default()
                };
                if let Some(previous) = old.iter().find(|c| c.wall == w as u16) {
                    entry.spring = previous.spring;
                }
                self.wall_contacts.push(entry);
                count += 1;
            }
            self.wall_count.push(count as u8);
        }
        self.wall_offsets.push(self.wall_contacts.len() as u32);
        Ok(())
    }
}

/// Gives back what a list's growth by doubling left unused beyond a few per cent: the pair
/// lists are the largest arrays after the particles' own, and their length moves little
/// between rebuilds.
fn trim_capacity<T>(list: &mut Vec<T>) {
    let keep = list.len() + list.len() / 32 + 64;
    if list.capacity() > keep + list.len() / 8 {
        list.shrink_to(keep);
    }
}

/// The linked-cell grid of one rebuild over the active particles' bounding box: cells of
/// twice the largest radius plus the skin (one cell in y in planar mode).
#[derive(Clone, Copy, Debug)]
struct CellGrid {
    lo: Vector3,
    cell: Real,
    dims: [usize; 3],
    planar: bool,
}

impl CellGrid {
    fn cover(particles: &ParticleSet, skin: Real, planar: bool) -> Self {
        let mut lo = Vector3::repeat(Real::INFINITY);
        let mut hi = Vector3::repeat(Real::NEG_INFINITY);
        let mut max_radius: Real = 0.0;
        for i in 0..particles.len() {
            if particles.is_active(i) {
                lo = lo.inf(&particles.position[i]);
                hi = hi.sup(&particles.position[i]);
                max_radius = max_radius.max(particles.radius[i]);
            }
        }
        let mut cell = 2.0 * max_radius + skin;
        let extent = if lo.x.is_finite() {
            hi - lo
        } else {
            Vector3::zeros()
        };
        let dims = |cell: Real| -> [usize; 3] {
            [
                (extent.x / cell) as usize + 1,
                if planar {
                    1
                } else {
                    (extent.y / cell) as usize + 1
                },
                (extent.z / cell) as usize + 1,
            ]
        };
        // A few far-flung particles must not make the grid huge.
        let n = particles.len();
        while {
            let d = dims(cell);
            d[0] * d[1] * d[2] > 4 * n + 64
        } {
            cell *= 1.5;
        }
        CellGrid {
            lo,
            cell,
            dims: dims(cell),
            planar,
        }
    }

    fn cells(&self) -> usize {
        self.dims[0] * self.dims[1] * self.dims[2]
    }

    fn cell_of(&self, p: &Vector3) -> usize {
        let [nx, ny, nz] = self.dims;
        let cx = (((p.x - self.lo.x) / self.cell) as usize).min(nx - 1);
        let cy = if self.planar {
            0
        } else {
            (((p.y - self.lo.y) / self.cell) as usize).min(ny - 1)
        };
        let cz = (((p.z - self.lo.z) / self.cell) as usize).min(nz - 1);
        (cz * ny + cy) * nx + cx
    }
}

/// Bytes a vector holds (its capacity).
pub(crate) fn heap<T>(v: &Vec<T>) -> usize {
    v.capacity() * std::mem::size_of::<T>()
}

impl NeighborScratch {
    /// Bytes the rebuild's scratch holds, by item, for the memory budget.
    pub fn heap_items(&self) -> [(&'static str, usize); 3] {
        [
            (
                "cell grid (rebuild)",
                heap(&self.cell_start) + heap(&self.cell_particles) + heap(&self.particle_cell),
            ),
            (
                "spring history (rebuild)",
                heap(&self.history_second)
                    + heap(&self.history_spring)
                    + heap(&self.history_offsets),
            ),
            (
                "old wall candidates (rebuild)",
                heap(&self.old_wall_offsets) + heap(&self.old_wall_contacts),
            ),
        ]
    }

    /// Sorts the active particles into the grid's cells (counting sort): the particles of
    /// cell c are cell_particles[cell_start[c]..cell_start[c + 1]], in index order.
    fn bin(&mut self, particles: &ParticleSet, grid: &CellGrid) {
        let n = particles.len();
        let cells = grid.cells();
        self.cell_start.clear();
        self.cell_start.resize(cells + 1, 0);
        self.particle_cell.clear();
        self.particle_cell.resize(n, u32::MAX);
        for i in 0..n {
            if particles.is_active(i) {
                let c = grid.cell_of(&particles.position[i]);
                self.particle_cell[i] = c as u32;
                self.cell_start[c + 1] += 1;
            }
        }
        for c in 0..cells {
            self.cell_start[c + 1] += self.cell_start[c];
        }
        let active = self.cell_start[cells] as usize;
        self.cell_particles.clear();
        self.cell_particles.resize(active, 0);
        // Fill using cell_start as moving cursors, then restore.
        for i in 0..n {
            let c = self.particle_cell[i];
            if c != u32::MAX {
                let slot = &mut self.cell_start[c as usize];
                self.cell_particles[*slot as usize] = i as u32;
                *slot += 1;
            }
        }
        for c in (1..=cells).rev() {
            self.cell_start[c] = self.cell_start[c - 1];
        }
        self.cell_start[0] = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::vec3;
    use crate::particles::ParticleSpec;
    use crate::walls::{Rectangle, Wall, WallGeometry};

    fn sphere(x: Real, z: Real) -> ParticleSpec {
        ParticleSpec {
            position: vec3(x, 0.5, z),
            velocity: Vector3::zeros(),
            radius: 0.003,
            density: 1000.0,
            material: 0,
            layer: 0,
        }
    }

    /// `copies` floors at z = 0 over the unit square.
    fn floors(copies: usize) -> WallSet {
        let mut walls = WallSet::new();
        for k in 0..copies {
            walls.add(Wall::new(
                format!("floor{k}"),
                WallGeometry::Rectangle(Rectangle::new(
                    Vector3::zeros(),
                    Vector3::x(),
                    1.0,
                    Vector3::y(),
                    1.0,
                    1,
                )),
                0,
            ));
        }
        walls
    }

    #[test]
    fn springs_of_pairs_and_walls_survive_a_rebuild_in_the_compact_lists() {
        let mut particles = ParticleSet::new();
        // 0 and 1 touch each other and the floor; 2 is far from both.
        particles.add(sphere(0.5, 0.0029));
        particles.add(sphere(0.5059, 0.0029));
        particles.add(sphere(0.2, 0.5));
        let walls = floors(1);
        let mut contacts = ContactSet::new(0.001);
        let mut scratch = NeighborScratch::default();
        contacts
            .rebuild(&particles, &walls, false, &mut scratch, 0)
            .unwrap();
        assert_eq!(
            (contacts.first.clone(), contacts.second.clone()),
            (vec![0], vec![1])
        );
        assert_eq!(contacts.wall_offsets, vec![0, 1, 2, 2]);
        assert!(contacts.wall_candidates(2).is_empty());
        contacts.spring[0] = vec3(1e-6, -0.0, 2e-6);
        contacts.wall_contacts[1].spring = vec3(3e-6, 0.0, 0.0);
        contacts
            .rebuild(&particles, &walls, false, &mut scratch, 1)
            .unwrap();
        assert_eq!(
            contacts.spring[0].map(Real::to_bits),
            vec3(1e-6, -0.0, 2e-6).map(Real::to_bits)
        );
        assert_eq!(contacts.wall_candidates(0)[0].spring, Vector3::zeros());
        assert_eq!(contacts.wall_candidates(1)[0].spring, vec3(3e-6, 0.0, 0.0));
        // A pair that separates beyond the skin loses its spring; back in reach it starts at 0.
        particles.position[1].x = 0.6;
        contacts
            .rebuild(&particles, &walls, false, &mut scratch, 2)
            .unwrap();
        assert_eq!(contacts.pair_count(), 0);
        particles.position[1].x = 0.5059;
        contacts
            .rebuild(&particles, &walls, false, &mut scratch, 3)
            .unwrap();
        assert_eq!(contacts.spring, vec![Vector3::zeros()]);
        assert_eq!(contacts.wall_candidates(1)[0].spring, vec3(3e-6, 0.0, 0.0));
    }

    #[test]
    fn more_walls_in_reach_than_the_bound_are_refused_and_the_lists_stay_whole() {
        let mut particles = ParticleSet::new();
        particles.add(sphere(0.2, 0.5));
        particles.add(sphere(0.5, 0.0029));
        particles.add(sphere(0.8, 0.5));
        let mut contacts = ContactSet::new(0.001);
        let err = contacts
            .rebuild(
                &particles,
                &floors(MAX_WALL_CONTACTS + 1),
                false,
                &mut NeighborScratch::default(),
                7,
            )
            .unwrap_err();
        assert!(matches!(
            err,
            StepError::TooManyWallContacts {
                step: 7,
                particle: 1,
                capacity: MAX_WALL_CONTACTS
            }
        ));
        assert_eq!(contacts.wall_offsets.len(), 4);
        assert_eq!(contacts.wall_count, vec![0, MAX_WALL_CONTACTS as u8, 0]);
        assert_eq!(contacts.wall_candidates(1).len(), MAX_WALL_CONTACTS);
    }
}
