//! Wire types shared with every consumer (Rust, Python, C++). Their layout is part of the
//! service contract: change a field and you must change the `type_name` too, so that old
//! consumers fail to open the service instead of misreading memory.

use iceoryx2::prelude::ZeroCopySend;

/// Flag bits of [`ParticleState::flags`]. They are bit-for-bit the solver's
/// [`crate::particles::flags`], so publishing copies the byte unchanged.
pub mod state_flags {
    use crate::particles::flags;

    /// The particle takes part in the simulation: inside the silo, or in free fall below the
    /// outlet until the solver removes it (solver flag `ACTIVE`).
    pub const IN_SILO: u8 = flags::ACTIVE;
    /// The particle left through the outlet and was removed (solver flag `DISCHARGED`).
    pub const DISCHARGED: u8 = flags::DISCHARGED;
    /// The particle has been re-inserted at the top at least once (solver flag `RECIRCULATED`).
    pub const RECIRCULATED: u8 = flags::RECIRCULATED;
}

/// One particle as published in the slice of `silo_dem/<node>/particles`.
///
/// Layout (`#[repr(C)]`, size 88 bytes, alignment 8, no implicit padding):
///
/// | offset | field              | type      |
/// |-------:|--------------------|-----------|
/// |      0 | `position`         | `[f64;3]` m, silo frame (z up, origin at the orifice centre) |
/// |     24 | `velocity`         | `[f64;3]` m/s |
/// |     48 | `angular_velocity` | `[f64;3]` rad/s |
/// |     72 | `radius`           | `f64` m |
/// |     80 | `id`               | `u32` permanent particle tag (insertion order) |
/// |     84 | `layer`            | `u8` colour layer, 0 when unused |
/// |     85 | `flags`            | `u8` see [`state_flags`] |
/// |     86 | `reserved`         | `[u8;2]` always zero |
///
/// The 8-byte fields come first so that no compiler-inserted padding exists; the explicit
/// `reserved` bytes are written as zero so no uninitialised memory reaches other processes.
/// numpy dtype: `[('position','<f8',3),('velocity','<f8',3),('angular_velocity','<f8',3),
/// ('radius','<f8'),('id','<u4'),('layer','u1'),('flags','u1'),('reserved','u1',2)]`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("silo_dem::ParticleState")]
pub struct ParticleState {
    pub position: [f64; 3],
    pub velocity: [f64; 3],
    pub angular_velocity: [f64; 3],
    pub radius: f64,
    pub id: u32,
    pub layer: u8,
    pub flags: u8,
    pub reserved: [u8; 2],
}

/// Value of [`FrameHeader::selection`]: only particles with [`state_flags::IN_SILO`].
pub const SELECTION_ACTIVE: u8 = 0;
/// Value of [`FrameHeader::selection`]: every particle of the set, whatever its flags.
pub const SELECTION_ALL: u8 = 1;

/// User header of every sample of `silo_dem/<node>/particles`.
///
/// Layout (`#[repr(C)]`, size 64 bytes, alignment 8, no implicit padding):
///
/// | offset | field                          | type |
/// |-------:|--------------------------------|------|
/// |      0 | `step`                         | `u64` solver step of this frame |
/// |      8 | `simulation_time`              | `f64` s |
/// |     16 | `frame_counter`                | `u64` frames published before this one by this publisher (gaps = frames the subscriber lost) |
/// |     24 | `insert_vertex_angle_deg`      | `f64` full vertex angle of the inverted cone, degrees |
/// |     32 | `insert_height_above_orifice`  | `f64` m, cone base above the orifice plane |
/// |     40 | `insert_base_radius`           | `f64` m |
/// |     48 | `particle_count`               | `u32` elements in the slice |
/// |     52 | `total_particles`              | `u32` particles in the solver's set (active or not) |
/// |     56 | `insert_enabled`               | `u8` 1 when the insert is present |
/// |     57 | `selection`                    | `u8` [`SELECTION_ACTIVE`] or [`SELECTION_ALL`] |
/// |     58 | `reserved`                     | `[u8;6]` always zero |
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("silo_dem::FrameHeader")]
pub struct FrameHeader {
    pub step: u64,
    pub simulation_time: f64,
    pub frame_counter: u64,
    pub insert_vertex_angle_deg: f64,
    pub insert_height_above_orifice: f64,
    pub insert_base_radius: f64,
    pub particle_count: u32,
    pub total_particles: u32,
    pub insert_enabled: u8,
    pub selection: u8,
    pub reserved: [u8; 6],
}

// Compile-time guard of the documented layout (Python and C++ consumers hard-code it).
const _: () = {
    assert!(std::mem::size_of::<ParticleState>() == 88);
    assert!(std::mem::align_of::<ParticleState>() == 8);
    assert!(std::mem::offset_of!(ParticleState, radius) == 72);
    assert!(std::mem::offset_of!(ParticleState, id) == 80);
    assert!(std::mem::offset_of!(ParticleState, flags) == 85);
    assert!(std::mem::size_of::<FrameHeader>() == 64);
    assert!(std::mem::align_of::<FrameHeader>() == 8);
    assert!(std::mem::offset_of!(FrameHeader, particle_count) == 48);
    assert!(std::mem::offset_of!(FrameHeader, insert_enabled) == 56);
};

impl ParticleState {
    /// Speed |v| in m/s.
    pub fn speed(&self) -> f64 {
        let [x, y, z] = self.velocity;
        (x * x + y * y + z * z).sqrt()
    }

    pub fn is_in_silo(&self) -> bool {
        self.flags & state_flags::IN_SILO != 0
    }
}
