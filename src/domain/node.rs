//! `silo-dem node` under `mpirun`: the ROS 2 node on rank 0, the silo over the ranks.
//!
//! Rank 0 runs the node as one process does; its solver thread steps the silo with
//! [`NodeRanks`]. Ranks ≥ 1 start no DDS participant: they run [`follow`], the same
//! [`Solver`] methods driven by rank 0's orders instead of the node's commands.
//!
//! # The protocol
//! Before anything changes the silo, rank 0 broadcasts a fixed-size order, `[u64; 4]`:
//! the kind (step, gather, set, reset, stop), whether the state is gathered after the step,
//! the length of a change payload and the order's sequence number (a follower that counts
//! another is out of step and stops with an error). A set order is followed by its payload:
//! the accepted parameter changes, serialized (key, type, value), which every rank applies
//! before the next step, so the insert moves alike everywhere. While rank 0 is paused the
//! followers wait in the broadcast, testing it with a sleep between tests once it has been
//! pending for a while (an idle follower does not spin a core).
//!
//! # A managed node
//! Its solvers come and go with the transitions, so the followers wait over the node's life,
//! not one solver's: a configure order carries the configuration rank 0 fills with
//! (serialized with bincode, reals by their bits: parameters may have been set while
//! unconfigured), and every rank fills and decomposes it; the solver's stop (cleanup) drops
//! the silo on every rank, and they wait for the next configure; a shutdown order, sent by
//! rank 0 once its last solver has stopped, ends them. One sequence of orders runs over the
//! node's life ([`ORDERS`]), across its solvers.
//!
//! # What is gathered when
//! The wall tallies are reduced to rank 0 every step (as `simulate` does); the particles are
//! gathered to rank 0 only after the steps whose outputs read them: the telemetry instants
//! (particles in the silo, kinetic energy and touching pairs for `/diagnostics`) and the
//! `shm.publish_every_steps` frames.

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use log::info;

use mpi::topology::SimpleCommunicator;
use mpi::traits::*;

use crate::config::{Config, ContactConfig, ParameterValue, PresetBase};
use crate::ros::solver::{Among, Order, SiloRanks, Solver, SolverError};
use crate::scenario::silo::{FillCache, Silo};
use crate::simulate::Partners;

use super::simulate::{check, Ranks};

/// How `silo-dem node` runs over the ranks, for rank 0's solver.
pub const AMONG: Among = Among {
    ranks: rank_zero,
    check: refusal,
    shutdown: shutdown_ranks,
};

fn rank_zero() -> Box<dyn SiloRanks> {
    Box::new(NodeRanks::new(SimpleCommunicator::world()))
}

fn refusal(config: &Config) -> Result<(), String> {
    check(config).map_err(|e| e.to_string())
}

fn shutdown_ranks() {
    NodeRanks::new(SimpleCommunicator::world()).tell(&Order::Shutdown);
}

/// Words of an order.
const ORDER: usize = 4;

const STEP: u64 = 1;
const GATHER: u64 = 2;
const SET: u64 = 3;
const RESET: u64 = 4;
const STOP: u64 = 5;
const CONFIGURE: u64 = 6;
const SHUTDOWN: u64 = 7;

/// Orders this process told (rank 0) or received (followers) so far: the sequence number of
/// the next. Process-wide because a managed node's solvers, each with its own [`NodeRanks`]
/// on its own thread, follow one another over one communicator.
static ORDERS: AtomicU64 = AtomicU64::new(0);

/// How long a follower spins on a pending order before it sleeps between tests: longer than
/// rank 0's work between two steps' orders (a telemetry sample), so that a running silo
/// never waits for a sleep.
const SPIN: Duration = Duration::from_millis(20);
const NAP: Duration = Duration::from_millis(1);

/// This rank's part of the node's silo.
pub struct NodeRanks {
    ranks: Ranks,
    rank: usize,
    /// Orders told by this solver's ranks (rank 0), for the log.
    told: u64,
    payload: Vec<u8>,
    /// Rank 0: wall seconds in the orders' broadcasts (waiting for the followers included).
    order_seconds: f64,
}

impl NodeRanks {
    pub fn new(comm: SimpleCommunicator) -> NodeRanks {
        let rank = comm.rank() as usize;
        NodeRanks {
            ranks: Ranks::new(comm),
            rank,
            told: 0,
            payload: Vec::new(),
            order_seconds: 0.0,
        }
    }

    /// Broadcasts `words` from rank 0; the others test it, sleeping once it has been pending
    /// for [`SPIN`].
    fn broadcast_order(&self, words: &mut [u64; ORDER]) {
        let root = self.ranks.communicator().process_at_rank(0);
        mpi::request::scope(|scope| {
            let mut request = root.immediate_broadcast_into(scope, &mut words[..]);
            if self.rank == 0 {
                request.wait();
                return;
            }
            let since = Instant::now();
            loop {
                match request.test() {
                    Ok(_) => return,
                    Err(pending) => request = pending,
                }
                if since.elapsed() > SPIN {
                    std::thread::sleep(NAP);
                }
            }
        });
    }
}

impl SiloRanks for NodeRanks {
    fn fill_cache(&mut self, config: &Config) -> FillCache {
        self.ranks.fill_cache(config)
    }

    fn decompose(&mut self, silo: &mut Silo) -> Result<(), SolverError> {
        self.ranks
            .decompose(&mut silo.world)
            .map_err(|e| SolverError::Ranks(e.to_string()))
    }

    fn tell(&mut self, order: &Order) {
        if self.rank != 0 {
            return;
        }
        let mut words = [0; ORDER];
        match order {
            Order::Step { gather } => words[..2].copy_from_slice(&[STEP, u64::from(*gather)]),
            Order::Gather => words[0] = GATHER,
            Order::Set(changes) => {
                words[0] = SET;
                encode(changes, &mut self.payload);
                words[2] = self.payload.len() as u64;
            }
            Order::Reset => words[0] = RESET,
            Order::Stop => words[0] = STOP,
            Order::Configure(config) => {
                words[0] = CONFIGURE;
                encode_config(config, &mut self.payload);
                words[2] = self.payload.len() as u64;
            }
            Order::Shutdown => words[0] = SHUTDOWN,
        }
        words[3] = ORDERS.fetch_add(1, Ordering::Relaxed);
        self.told += 1;
        let clock = Instant::now();
        self.broadcast_order(&mut words);
        if matches!(words[0], SET | CONFIGURE) {
            let root = self.ranks.communicator().process_at_rank(0);
            root.broadcast_into(&mut self.payload[..]);
        }
        self.order_seconds += clock.elapsed().as_secs_f64();
        if words[0] == STOP {
            info!(
                "over {} MPI ranks: {} orders, {:.1} µs each on rank 0 (waiting for the followers included)",
                self.ranks.communicator().size(),
                self.told,
                1e6 * self.order_seconds / self.told as f64
            );
        }
    }

    fn next_order(&mut self) -> Result<Order, SolverError> {
        let mut words = [0; ORDER];
        self.broadcast_order(&mut words);
        let rank = self.rank;
        let out_of_step = |what: String| SolverError::Ranks(format!("rank {rank}: {what}"));
        let expected = ORDERS.load(Ordering::Relaxed);
        if words[3] != expected {
            return Err(out_of_step(format!(
                "order {} received, {expected} expected: out of step with rank 0",
                words[3]
            )));
        }
        ORDERS.store(expected + 1, Ordering::Relaxed);
        let payload = |payload: &mut Vec<u8>| {
            payload.resize(words[2] as usize, 0);
            let root = self.ranks.communicator().process_at_rank(0);
            root.broadcast_into(&mut payload[..]);
        };
        Ok(match words[0] {
            STEP => Order::Step {
                gather: words[1] != 0,
            },
            GATHER => Order::Gather,
            SET => {
                payload(&mut self.payload);
                Order::Set(decode(&self.payload).map_err(out_of_step)?)
            }
            RESET => Order::Reset,
            STOP => Order::Stop,
            CONFIGURE => {
                payload(&mut self.payload);
                Order::Configure(Box::new(decode_config(&self.payload).map_err(out_of_step)?))
            }
            SHUTDOWN => Order::Shutdown,
            kind => return Err(out_of_step(format!("unknown order kind {kind}"))),
        })
    }

    fn step(&mut self, silo: &mut Silo) -> Result<(), SolverError> {
        self.ranks
            .step_silo(silo)
            .map_err(|e| SolverError::Ranks(e.to_string()))
    }

    fn gather(&mut self, silo: &mut Silo) -> u64 {
        // Before the gather: each rank counts with its own flags.
        let contacts = self.ranks.touching_pairs(&silo.world);
        self.ranks.gather(&mut silo.world.particles);
        contacts
    }

    fn release(&mut self, silo: &mut Silo) {
        self.ranks.release(&mut silo.world.particles);
    }

    fn active(&self, _silo: &Silo) -> u64 {
        self.ranks.active()
    }
}

/// Ranks ≥ 1 of `silo-dem node`: fills the silo of `config` with rank 0, then does what
/// rank 0 orders until it says stop. A managed node (`config.lifecycle`) fills nothing at
/// start: each configure order brings the configuration of a silo, followed until its stop,
/// until the shutdown order. Collective with rank 0's solvers.
pub fn follow(config: Config) -> Result<(), SolverError> {
    let world = SimpleCommunicator::world;
    if !config.lifecycle {
        let mut solver = Solver::start_among(config, NodeRanks::new(world()))?;
        return solver.follow();
    }
    let mut unconfigured = NodeRanks::new(world());
    loop {
        match unconfigured.next_order()? {
            // A new partner per silo, as rank 0 has one per solver thread.
            Order::Configure(config) => {
                Solver::start_among(*config, NodeRanks::new(world()))?.follow()?;
            }
            Order::Shutdown => return Ok(()),
            order => {
                return Err(SolverError::Ranks(format!(
                    "rank {}: a {} order while unconfigured: out of step with rank 0",
                    unconfigured.rank,
                    order.kind()
                )))
            }
        }
    }
}

/// A configure order's payload: the configuration, and what a softened one fills with (not
/// a key, so not in the configuration's own serialization); bincode, reals by their bits.
fn encode_config(config: &Config, out: &mut Vec<u8>) {
    out.clear();
    let base = config
        .preset_base
        .as_ref()
        .map(|b| (&b.contact, b.time_step_s));
    bincode::serialize_into(out, &(config, base)).expect("a configuration serializes");
}

/// [`encode_config`]'s configuration back.
fn decode_config(bytes: &[u8]) -> Result<Config, String> {
    let (mut config, base): (Config, Option<(ContactConfig, f64)>) =
        bincode::deserialize(bytes).map_err(|e| format!("a configure payload: {e}"))?;
    config.preset_base = base.map(|(contact, time_step_s)| PresetBase {
        contact,
        time_step_s,
    });
    Ok(config)
}

const BOOL: u8 = 0;
const INTEGER: u8 = 1;
const DOUBLE: u8 = 2;
const STRING: u8 = 3;
const DOUBLE_ARRAY: u8 = 4;

/// The changes as bytes: per change the key (length, UTF-8), the type and the value, little
/// endian; reals by their bits (every rank applies the same value).
fn encode(changes: &[(String, ParameterValue)], out: &mut Vec<u8>) {
    out.clear();
    let bytes = |out: &mut Vec<u8>, b: &[u8]| {
        out.extend_from_slice(&(b.len() as u64).to_le_bytes());
        out.extend_from_slice(b);
    };
    for (key, value) in changes {
        bytes(out, key.as_bytes());
        match value {
            ParameterValue::Bool(b) => out.extend_from_slice(&[BOOL, u8::from(*b)]),
            ParameterValue::Integer(i) => {
                out.push(INTEGER);
                out.extend_from_slice(&i.to_le_bytes());
            }
            ParameterValue::Double(d) => {
                out.push(DOUBLE);
                out.extend_from_slice(&d.to_bits().to_le_bytes());
            }
            ParameterValue::String(s) => {
                out.push(STRING);
                bytes(out, s.as_bytes());
            }
            ParameterValue::DoubleArray(v) => {
                out.push(DOUBLE_ARRAY);
                out.extend_from_slice(&(v.len() as u64).to_le_bytes());
                for d in v {
                    out.extend_from_slice(&d.to_bits().to_le_bytes());
                }
            }
        }
    }
}

/// [`encode`]'s changes back.
fn decode(mut b: &[u8]) -> Result<Vec<(String, ParameterValue)>, String> {
    fn take<'a>(b: &mut &'a [u8], n: usize) -> Result<&'a [u8], String> {
        if b.len() < n {
            return Err("a truncated change payload".into());
        }
        let (head, rest) = b.split_at(n);
        *b = rest;
        Ok(head)
    }
    fn word(b: &mut &[u8]) -> Result<u64, String> {
        Ok(u64::from_le_bytes(take(b, 8)?.try_into().expect("8 bytes")))
    }
    fn text(b: &mut &[u8]) -> Result<String, String> {
        let n = word(b)? as usize;
        String::from_utf8(take(b, n)?.to_vec()).map_err(|e| e.to_string())
    }
    let mut changes = Vec::new();
    while !b.is_empty() {
        let key = text(&mut b)?;
        let value = match take(&mut b, 1)?[0] {
            BOOL => ParameterValue::Bool(take(&mut b, 1)?[0] != 0),
            INTEGER => ParameterValue::Integer(word(&mut b)? as i64),
            DOUBLE => ParameterValue::Double(f64::from_bits(word(&mut b)?)),
            STRING => ParameterValue::String(text(&mut b)?),
            DOUBLE_ARRAY => {
                let n = word(&mut b)? as usize;
                let v: Result<Vec<f64>, String> =
                    (0..n).map(|_| Ok(f64::from_bits(word(&mut b)?))).collect();
                ParameterValue::DoubleArray(v?)
            }
            kind => return Err(format!("unknown value type {kind} in a change payload")),
        };
        changes.push((key, value));
    }
    Ok(changes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_change_payload_reads_back_bitwise() {
        let changes = vec![
            (
                "insert.height_above_orifice_m".to_string(),
                ParameterValue::Double(0.1 + 0.2),
            ),
            ("insert.enabled".into(), ParameterValue::Bool(true)),
            ("measure.x".into(), ParameterValue::Integer(-7)),
            ("preset".into(), ParameterValue::String("fast".into())),
            ("a.b".into(), ParameterValue::DoubleArray(vec![1.5, -0.0])),
        ];
        let mut bytes = Vec::new();
        encode(&changes, &mut bytes);
        let back = decode(&bytes).unwrap();
        assert_eq!(back, changes);
        let ParameterValue::Double(d) = back[0].1 else {
            panic!()
        };
        assert_eq!(d.to_bits(), (0.1f64 + 0.2).to_bits());
        assert!(decode(&bytes[..bytes.len() - 3]).is_err());
    }

    #[test]
    fn a_configure_payload_reads_back_bitwise_with_its_preset_base() {
        let mut config = Config::paper();
        config.insert.height_above_orifice_m = 0.1 + 0.2;
        config.lifecycle = true;
        config.preset = crate::config::Preset::Live;
        let config = config.with_preset_applied().unwrap();
        assert!(config.preset_base.is_some());
        let mut bytes = Vec::new();
        encode_config(&config, &mut bytes);
        let back = decode_config(&bytes).unwrap();
        assert_eq!(back, config);
        assert_eq!(
            back.insert.height_above_orifice_m.to_bits(),
            (0.1f64 + 0.2).to_bits()
        );
        assert!(decode_config(&bytes[..bytes.len() - 1]).is_err());
    }
}
