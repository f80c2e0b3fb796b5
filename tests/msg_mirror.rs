#![cfg(feature = "record")]
//! The Rust message types mirror `msg/*.msg` (and the embedded standard definitions) field for
//! field. Two independent checks, so neither the hand-written reflection (`MsgDef::fields`) nor
//! the serde layout can drift silently:
//! 1. the reflection equals the field list parsed from the definition text;
//! 2. a value with distinct field values, CDR-encoded by serde, is decoded by a small CDR
//!    reader driven only by the parsed definition, and must equal the serde_json view of the
//!    same value (names from serde, order and types from the .msg).

use std::collections::BTreeMap;
use std::path::Path;

use serde::Serialize;
use serde_json::{json, Value};
use silo_dem::msg::{self, *};

#[derive(Debug, Clone, PartialEq)]
struct Field {
    /// The type as written, e.g. `float64[]`, `std_msgs/Header`.
    written: String,
    base: String,
    array: Array,
    name: String,
}

#[derive(Debug, Clone, PartialEq)]
enum Array {
    None,
    Unbounded,
    Bounded,
    Fixed(usize),
}

/// Parses a .msg text: field lines only; constants (`TYPE NAME=value`) and comments skipped.
fn parse_msg(text: &str) -> Vec<Field> {
    let mut fields = Vec::new();
    for raw in text.lines() {
        let line = raw.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let mut parts = line.split_whitespace();
        let written = parts.next().expect("type").to_string();
        let rest: String = parts.collect::<Vec<_>>().join(" ");
        if rest.contains('=') {
            continue; // constant
        }
        let name = rest
            .split_whitespace()
            .next()
            .expect("field name")
            .to_string();
        let (base, array) = match written.find('[') {
            None => (written.clone(), Array::None),
            Some(i) => {
                let inside = &written[i + 1..written.len() - 1];
                let array = if inside.is_empty() {
                    Array::Unbounded
                } else if inside.starts_with("<=") {
                    Array::Bounded
                } else {
                    Array::Fixed(inside.parse().expect("array size"))
                };
                (written[..i].to_string(), array)
            }
        };
        // Bounded strings (`string<=10`) are strings on the wire.
        let base = base.split("<=").next().unwrap_or("").to_string();
        fields.push(Field {
            written,
            base,
            array,
            name,
        });
    }
    fields
}

fn is_primitive(base: &str) -> bool {
    matches!(
        base,
        "bool"
            | "byte"
            | "char"
            | "int8"
            | "uint8"
            | "int16"
            | "uint16"
            | "int32"
            | "uint32"
            | "int64"
            | "uint64"
            | "float32"
            | "float64"
            | "string"
    )
}

/// `pkg/Type` → `pkg/msg/Type`; a bare `Type` is in the owner's package.
fn resolve(base: &str, owner: &str) -> String {
    let owner_pkg = owner.split('/').next().unwrap_or("");
    match base.split_once('/') {
        Some((pkg, ty)) => format!("{pkg}/msg/{ty}"),
        None => format!("{owner_pkg}/msg/{base}"),
    }
}

struct Cdr<'a> {
    buf: &'a [u8],
    pos: usize,
}

impl<'a> Cdr<'a> {
    fn take(&mut self, n: usize) -> &'a [u8] {
        // Alignment counts from the start of the payload after the encapsulation header.
        let pad = (n.min(8) - self.pos % n.min(8)) % n.min(8);
        self.pos += pad;
        assert!(
            self.pos + n <= self.buf.len(),
            "CDR payload too short at byte {}",
            self.pos
        );
        let s = &self.buf[self.pos..self.pos + n];
        self.pos += n;
        s
    }
    fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.take(4).try_into().unwrap())
    }
    fn primitive(&mut self, base: &str) -> Value {
        macro_rules! num {
            ($t:ty, $n:expr) => {
                json!(<$t>::from_le_bytes(self.take($n).try_into().unwrap()))
            };
        }
        match base {
            "bool" => {
                let b = self.take(1)[0];
                assert!(b <= 1, "bool byte {b}");
                json!(b == 1)
            }
            "byte" | "char" | "uint8" => json!(self.take(1)[0]),
            "int8" => json!(self.take(1)[0] as i8),
            "int16" => num!(i16, 2),
            "uint16" => num!(u16, 2),
            "int32" => num!(i32, 4),
            "uint32" => num!(u32, 4),
            "int64" => num!(i64, 8),
            "uint64" => num!(u64, 8),
            "float32" => json!(f32::from_le_bytes(self.take(4).try_into().unwrap()) as f64),
            "float64" => num!(f64, 8),
            "string" => {
                let len = self.u32() as usize;
                assert!(len >= 1, "string without terminator");
                let pos = self.pos;
                assert!(pos + len <= self.buf.len(), "string beyond the payload");
                let bytes = &self.buf[pos..pos + len];
                self.pos += len;
                assert_eq!(bytes[len - 1], 0, "string not NUL-terminated");
                json!(std::str::from_utf8(&bytes[..len - 1]).expect("utf-8"))
            }
            other => panic!("not a primitive: {other}"),
        }
    }
    fn element(&mut self, base: &str, owner: &str, defs: &Defs) -> Value {
        if is_primitive(base) {
            self.primitive(base)
        } else {
            self.message(&resolve(base, owner), defs)
        }
    }
    fn message(&mut self, type_name: &str, defs: &Defs) -> Value {
        let fields = defs
            .get(type_name)
            .unwrap_or_else(|| panic!("no definition of {type_name}"));
        let mut out = serde_json::Map::new();
        for f in fields {
            let v = match f.array {
                Array::None => self.element(&f.base, type_name, defs),
                Array::Fixed(n) => Value::Array(
                    (0..n)
                        .map(|_| self.element(&f.base, type_name, defs))
                        .collect(),
                ),
                Array::Unbounded | Array::Bounded => {
                    let n = self.u32() as usize;
                    assert!(
                        n <= self.buf.len(),
                        "sequence length {n} beyond the payload"
                    );
                    Value::Array(
                        (0..n)
                            .map(|_| self.element(&f.base, type_name, defs))
                            .collect(),
                    )
                }
            };
            out.insert(f.name.clone(), v);
        }
        Value::Object(out)
    }
}

type Defs = BTreeMap<String, Vec<Field>>;

/// Parsed field lists of every definition: silo_dem ones from the files on disk.
fn parsed_definitions() -> Defs {
    let mut defs = Defs::new();
    for def in msg::all_definitions() {
        defs.insert(def.type_name.to_string(), parse_msg(def.definition));
    }
    for (name, text) in msg_files() {
        defs.insert(format!("silo_dem/msg/{name}"), parse_msg(&text));
    }
    defs
}

fn msg_files() -> Vec<(String, String)> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("msg");
    let mut out = Vec::new();
    for entry in std::fs::read_dir(&dir).expect("msg/ directory") {
        let path = entry.unwrap().path();
        if path.extension().and_then(|e| e.to_str()) == Some("msg") {
            let stem = path.file_stem().unwrap().to_string_lossy().into_owned();
            out.push((stem, std::fs::read_to_string(&path).unwrap()));
        }
    }
    out.sort();
    out
}

#[test]
fn every_msg_file_has_a_mirrored_type_with_its_text() {
    let files = msg_files();
    assert!(files.len() >= 3, "msg/ holds {} files", files.len());
    for (stem, text) in &files {
        let name = format!("silo_dem/msg/{stem}");
        let def =
            msg::definition(&name).unwrap_or_else(|| panic!("msg/{stem}.msg has no Rust type"));
        assert_eq!(
            def.definition, text,
            "{name}: embedded text differs from msg/{stem}.msg"
        );
    }
    for def in msg::all_definitions() {
        if let Some(stem) = def.type_name.strip_prefix("silo_dem/msg/") {
            assert!(
                files.iter().any(|(s, _)| s == stem),
                "{} has no msg/{stem}.msg",
                def.type_name
            );
        }
    }
}

#[test]
fn reflection_matches_the_definitions() {
    let defs = parsed_definitions();
    for def in msg::all_definitions() {
        let parsed = &defs[def.type_name];
        let parsed: Vec<(&str, &str)> = parsed
            .iter()
            .map(|f| (f.name.as_str(), f.written.as_str()))
            .collect();
        assert_eq!(
            def.fields,
            parsed.as_slice(),
            "{}: FIELDS differ from its definition",
            def.type_name
        );
        // Every message-typed field is a declared dependency, so the schema text is complete.
        for f in &defs[def.type_name] {
            if !is_primitive(&f.base) {
                let dep = resolve(&f.base, def.type_name);
                assert!(
                    def.deps.iter().any(|d| d.type_name == dep),
                    "{}: field {} uses {dep}, not among its dependencies",
                    def.type_name,
                    f.name
                );
            }
        }
    }
}

#[test]
fn schema_text_holds_every_dependency_once() {
    let sep = "=".repeat(80);
    for def in msg::all_definitions() {
        let text = def.schema_text();
        let sections: Vec<&str> = text.split(&format!("\n{sep}\n")).collect();
        assert_eq!(sections[0].trim_end(), def.definition.trim_end());
        let mut names = vec![def.type_name.to_string()];
        for s in &sections[1..] {
            let (first, body) = s.split_once('\n').expect("MSG: line");
            let name = first.strip_prefix("MSG: ").expect("MSG: prefix");
            assert!(
                !names.contains(&name.to_string()),
                "{name} twice in {}",
                def.type_name
            );
            let dep = msg::definition(name).expect("known dependency");
            assert_eq!(body.trim_end(), dep.definition.trim_end());
            names.push(name.to_string());
        }
        // Closed under dependencies.
        for n in names.clone() {
            for d in msg::definition(&n).unwrap().deps {
                assert!(
                    names.contains(&d.type_name.to_string()),
                    "{} misses {}",
                    def.type_name,
                    d.type_name
                );
            }
        }
    }
}

fn round_trip<T: RosMessage + Serialize>(value: &T, defs: &Defs) {
    let name = T::type_name();
    let bytes = msg::encode_cdr(value).expect("encode");
    assert_eq!(&bytes[..4], &CDR_LE_HEADER, "{name}: encapsulation header");
    let mut reader = Cdr {
        buf: &bytes[4..],
        pos: 0,
    };
    let decoded = reader.message(name, defs);
    assert_eq!(
        reader.pos,
        bytes.len() - 4,
        "{name}: {} bytes left over",
        bytes.len() - 4 - reader.pos
    );
    let expected = serde_json::to_value(value).unwrap();
    assert_eq!(
        decoded, expected,
        "{name}: CDR decoded by the .msg differs from the Rust value"
    );
}

fn header(seed: i32) -> Header {
    Header {
        stamp: Time {
            sec: seed,
            nanosec: seed as u32 + 1,
        },
        frame_id: format!("frame{seed}"),
    }
}

fn parameter(seed: u8) -> Parameter {
    let s = seed as i64;
    Parameter {
        name: format!("p{seed}"),
        value: ParameterValue {
            r#type: seed,
            bool_value: true,
            integer_value: s + 1,
            double_value: s as f64 + 2.5,
            string_value: format!("s{seed}"),
            byte_array_value: vec![seed, seed + 1],
            bool_array_value: vec![true, false, true],
            integer_array_value: vec![s + 3, -(s + 4)],
            double_array_value: vec![s as f64 + 5.5],
            string_array_value: vec!["a".into(), format!("b{seed}")],
        },
    }
}

#[test]
fn cdr_layout_follows_the_definitions() {
    let defs = parsed_definitions();
    round_trip(
        &WallPressure {
            header: header(7),
            segment_centre_m: vec![1.5, 2.5],
            left_pressure_pa: vec![3.5, 4.5, 5.5],
            right_pressure_pa: vec![6.5],
            left_normal_force_n: vec![7.5, 8.5, 9.5, 10.5],
            right_normal_force_n: vec![11.5, 12.5, 13.5, 14.5, 15.5],
            window_s: 16.5,
        },
        &defs,
    );
    round_trip(
        &DischargeRate {
            header: header(3),
            particles_per_s: 1.25,
            mass_kg_per_s: 2.25,
            cumulative_particles: 3,
            cumulative_mass_kg: 4.25,
            particles_in_silo: 5,
        },
        &defs,
    );
    round_trip(
        &InsertState {
            header: header(9),
            target_vertex_angle_deg: 1.5,
            vertex_angle_deg: 2.5,
            target_height_above_orifice_m: 3.5,
            height_above_orifice_m: 4.5,
            base_radius_m: 5.5,
            enabled: true,
            moving: false,
            force_n: Vector3 {
                x: 6.5,
                y: 7.5,
                z: 8.5,
            },
        },
        &defs,
    );
    round_trip(
        &FlowControl {
            header: header(4),
            setpoint_mass_kg_per_s: 1.5,
            mass_kg_per_s: 2.5,
            error_kg_per_s: -1.0,
            command_height_above_orifice_m: 3.5,
            height_above_orifice_m: 4.5,
            command_min_m: 0.5,
            command_max_m: 5.5,
            saturated: true,
        },
        &defs,
    );
    round_trip(
        &Clock {
            clock: Time { sec: 5, nanosec: 6 },
        },
        &defs,
    );
    round_trip(&header(4), &defs);
    round_trip(
        &Vector3 {
            x: 1.0,
            y: 2.0,
            z: 3.0,
        },
        &defs,
    );
    round_trip(
        &ParameterEvent {
            stamp: Time { sec: 1, nanosec: 2 },
            node: "/silo_dem".into(),
            new_parameters: vec![parameter(1)],
            changed_parameters: vec![parameter(2), parameter(3)],
            deleted_parameters: vec![parameter(4)],
        },
        &defs,
    );
    let cloud = PointCloud2::from_particles(
        header(2),
        &[[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]],
        &[7.0, 8.0],
        &[9, 10],
    )
    .unwrap();
    round_trip(&cloud, &defs);
    round_trip(
        &PointField {
            name: "x".into(),
            offset: 1,
            datatype: 2,
            count: 3,
        },
        &defs,
    );
    let state = |id: u8| LifecycleState {
        id,
        label: format!("state{id}"),
    };
    let transition = LifecycleTransition {
        id: 7,
        label: "shutdown".into(),
    };
    round_trip(&state(3), &defs);
    round_trip(&transition, &defs);
    round_trip(
        &TransitionDescription {
            transition: transition.clone(),
            start_state: state(3),
            goal_state: state(12),
        },
        &defs,
    );
    round_trip(
        &TransitionEvent {
            timestamp: 0x0102_0304_0506_0708,
            transition,
            start_state: state(12),
            goal_state: state(4),
        },
        &defs,
    );
}

#[cfg(feature = "ros")]
#[test]
fn lifecycle_constants_match_the_definitions() {
    // The ids the state machine uses are the constants of lifecycle_msgs' definitions.
    use silo_dem::ros::lifecycle::{state, transition};
    let constants = |type_name: &str| -> BTreeMap<String, u8> {
        msg::definition(type_name)
            .unwrap()
            .definition
            .lines()
            .filter_map(|l| {
                let (lhs, value) = l.split_once('=')?;
                let name = lhs.split_whitespace().nth(1)?.to_string();
                Some((name, value.trim().parse().ok()?))
            })
            .collect()
    };
    let s = constants("lifecycle_msgs/msg/State");
    for (name, id) in [
        ("PRIMARY_STATE_UNKNOWN", state::UNKNOWN),
        ("PRIMARY_STATE_UNCONFIGURED", state::UNCONFIGURED),
        ("PRIMARY_STATE_INACTIVE", state::INACTIVE),
        ("PRIMARY_STATE_ACTIVE", state::ACTIVE),
        ("PRIMARY_STATE_FINALIZED", state::FINALIZED),
        ("TRANSITION_STATE_CONFIGURING", state::CONFIGURING),
        ("TRANSITION_STATE_CLEANINGUP", state::CLEANINGUP),
        ("TRANSITION_STATE_SHUTTINGDOWN", state::SHUTTINGDOWN),
        ("TRANSITION_STATE_ACTIVATING", state::ACTIVATING),
        ("TRANSITION_STATE_DEACTIVATING", state::DEACTIVATING),
        ("TRANSITION_STATE_ERRORPROCESSING", state::ERRORPROCESSING),
    ] {
        assert_eq!(s.get(name), Some(&id), "State.{name}");
    }
    let t = constants("lifecycle_msgs/msg/Transition");
    for (name, id) in [
        ("TRANSITION_CREATE", transition::CREATE),
        ("TRANSITION_CONFIGURE", transition::CONFIGURE),
        ("TRANSITION_CLEANUP", transition::CLEANUP),
        ("TRANSITION_ACTIVATE", transition::ACTIVATE),
        ("TRANSITION_DEACTIVATE", transition::DEACTIVATE),
        (
            "TRANSITION_UNCONFIGURED_SHUTDOWN",
            transition::UNCONFIGURED_SHUTDOWN,
        ),
        (
            "TRANSITION_INACTIVE_SHUTDOWN",
            transition::INACTIVE_SHUTDOWN,
        ),
        ("TRANSITION_ACTIVE_SHUTDOWN", transition::ACTIVE_SHUTDOWN),
        ("TRANSITION_DESTROY", transition::DESTROY),
        (
            "TRANSITION_ON_CONFIGURE_SUCCESS",
            transition::ON_CONFIGURE_SUCCESS,
        ),
        (
            "TRANSITION_ON_CONFIGURE_FAILURE",
            transition::ON_CONFIGURE_FAILURE,
        ),
        (
            "TRANSITION_ON_CONFIGURE_ERROR",
            transition::ON_CONFIGURE_ERROR,
        ),
        (
            "TRANSITION_ON_CLEANUP_SUCCESS",
            transition::ON_CLEANUP_SUCCESS,
        ),
        (
            "TRANSITION_ON_CLEANUP_FAILURE",
            transition::ON_CLEANUP_FAILURE,
        ),
        ("TRANSITION_ON_CLEANUP_ERROR", transition::ON_CLEANUP_ERROR),
        (
            "TRANSITION_ON_ACTIVATE_SUCCESS",
            transition::ON_ACTIVATE_SUCCESS,
        ),
        (
            "TRANSITION_ON_ACTIVATE_FAILURE",
            transition::ON_ACTIVATE_FAILURE,
        ),
        (
            "TRANSITION_ON_ACTIVATE_ERROR",
            transition::ON_ACTIVATE_ERROR,
        ),
        (
            "TRANSITION_ON_DEACTIVATE_SUCCESS",
            transition::ON_DEACTIVATE_SUCCESS,
        ),
        (
            "TRANSITION_ON_DEACTIVATE_FAILURE",
            transition::ON_DEACTIVATE_FAILURE,
        ),
        (
            "TRANSITION_ON_DEACTIVATE_ERROR",
            transition::ON_DEACTIVATE_ERROR,
        ),
        (
            "TRANSITION_ON_SHUTDOWN_SUCCESS",
            transition::ON_SHUTDOWN_SUCCESS,
        ),
        (
            "TRANSITION_ON_SHUTDOWN_FAILURE",
            transition::ON_SHUTDOWN_FAILURE,
        ),
        (
            "TRANSITION_ON_SHUTDOWN_ERROR",
            transition::ON_SHUTDOWN_ERROR,
        ),
        ("TRANSITION_ON_ERROR_SUCCESS", transition::ON_ERROR_SUCCESS),
        ("TRANSITION_ON_ERROR_FAILURE", transition::ON_ERROR_FAILURE),
        ("TRANSITION_ON_ERROR_ERROR", transition::ON_ERROR_ERROR),
    ] {
        assert_eq!(t.get(name), Some(&id), "Transition.{name}");
    }
}

#[test]
fn parser_sees_a_reordering() {
    // The checks above must be able to fail: a swapped definition is detected by the decoder.
    let mut defs = parsed_definitions();
    defs.get_mut("silo_dem/msg/DischargeRate")
        .unwrap()
        .swap(1, 2);
    let value = DischargeRate {
        particles_per_s: 1.0,
        mass_kg_per_s: 2.0,
        ..Default::default()
    };
    let result = std::panic::catch_unwind(|| round_trip(&value, &defs));
    assert!(result.is_err());
}
