//! Bit-identical results for any thread count, and a bitwise checkpoint round trip.

mod common;

use common::*;
use silo_dem::World;
use silo_dem::WorldBuilder;

fn bed(threads: usize) -> World {
    let (particles, walls) = dense_bed(600, 7, false);
    WorldBuilder::new(settings(5.2711e-6, 9.81))
        .particles(particles)
        .walls(walls)
        .materials(paper_materials())
        .threads(threads)
        .build()
        .unwrap()
}

fn bits(world: &World) -> Vec<u64> {
    world
        .particles
        .position
        .iter()
        .chain(&world.particles.velocity)
        .chain(&world.particles.angular_velocity)
        .flat_map(|v| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>())
        .collect()
}

#[test]
fn one_and_two_threads_give_identical_bits() {
    let mut one = bed(1);
    let mut two = bed(2);
    assert_eq!(two.threads(), 2);
    for _ in 0..20_000 {
        one.step().unwrap();
        two.step().unwrap();
    }
    let in_contact = one
        .contacts
        .spring
        .iter()
        .filter(|s| s.norm() > 0.0)
        .count();
    println!(
        "{} listed pairs, {in_contact} with tangential history",
        one.contacts.pair_count()
    );
    assert!(in_contact > 40, "tangential history in use: {in_contact}");
    assert_eq!(bits(&one), bits(&two));
}

#[test]
fn checkpoint_round_trip_is_bitwise() {
    let dir = std::env::temp_dir().join(format!("silo-dem-ckpt-{}", std::process::id()));
    let path = dir.join("bed.ckpt");
    let mut straight = bed(2);
    for _ in 0..1500 {
        straight.step().unwrap();
    }
    straight.save_checkpoint(&path).unwrap();
    let mut resumed = World::load_checkpoint(&path, 1).unwrap();
    assert_eq!(bits(&straight), bits(&resumed));
    for _ in 0..1500 {
        straight.step().unwrap();
        resumed.step().unwrap();
    }
    assert_eq!(straight.time.to_bits(), resumed.time.to_bits());
    assert_eq!(bits(&straight), bits(&resumed));
    std::fs::remove_dir_all(&dir).ok();
    // A file that is not a checkpoint is refused with the path named.
    std::fs::create_dir_all(&dir).unwrap();
    let junk = dir.join("junk.ckpt");
    std::fs::write(&junk, b"not a checkpoint").unwrap();
    let err = World::load_checkpoint(&junk, 1).unwrap_err().to_string();
    assert!(err.contains("junk.ckpt"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}
