//! The JSON schemas of the channels (MCAP schema encoding `jsonschema`): Foxglove's
//! well-known `foxglove.*` schemas (the fields this crate writes, named as Foxglove defines
//! them) and the plain `ultrapose.*` schemas of the time series a plot panel shows.

use serde_json::{Value, json};

fn num() -> Value {
    json!({"type": "number"})
}

fn time(title: &str) -> Value {
    json!({
        "title": title,
        "type": "object",
        "properties": {
            "sec": {"type": "integer", "minimum": 0},
            "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999}
        }
    })
}

fn vector3() -> Value {
    json!({
        "title": "foxglove.Vector3",
        "type": "object",
        "properties": {"x": num(), "y": num(), "z": num()}
    })
}

fn pose() -> Value {
    json!({
        "title": "foxglove.Pose",
        "type": "object",
        "properties": {
            "position": vector3(),
            "orientation": {
                "title": "foxglove.Quaternion",
                "type": "object",
                "properties": {"x": num(), "y": num(), "z": num(), "w": num()}
            }
        }
    })
}

fn color() -> Value {
    json!({
        "title": "foxglove.Color",
        "type": "object",
        "properties": {"r": num(), "g": num(), "b": num(), "a": num()}
    })
}

fn array_of(v: Value) -> Value {
    json!({"type": "array", "items": v})
}

fn scene_entity() -> Value {
    json!({
        "title": "foxglove.SceneEntity",
        "type": "object",
        "properties": {
            "timestamp": time("time"),
            "frame_id": {"type": "string"},
            "id": {"type": "string"},
            "lifetime": time("duration"),
            "frame_locked": {"type": "boolean"},
            "metadata": array_of(json!({
                "title": "foxglove.KeyValuePair",
                "type": "object",
                "properties": {"key": {"type": "string"}, "value": {"type": "string"}}
            })),
            "arrows": array_of(json!({"title": "foxglove.ArrowPrimitive", "type": "object"})),
            "cubes": array_of(json!({"title": "foxglove.CubePrimitive", "type": "object"})),
            "spheres": array_of(json!({
                "title": "foxglove.SpherePrimitive",
                "type": "object",
                "properties": {"pose": pose(), "size": vector3(), "color": color()}
            })),
            "cylinders": array_of(json!({"title": "foxglove.CylinderPrimitive", "type": "object"})),
            "lines": array_of(json!({
                "title": "foxglove.LinePrimitive",
                "type": "object",
                "properties": {
                    "type": {"title": "foxglove.LineType", "oneOf": [
                        {"title": "LINE_STRIP", "const": 0},
                        {"title": "LINE_LOOP", "const": 1},
                        {"title": "LINE_LIST", "const": 2}
                    ]},
                    "pose": pose(),
                    "thickness": num(),
                    "scale_invariant": {"type": "boolean"},
                    "points": array_of(vector3()),
                    "color": color(),
                    "colors": array_of(color()),
                    "indices": array_of(json!({"type": "integer", "minimum": 0}))
                }
            })),
            "triangles": array_of(json!({"title": "foxglove.TriangleListPrimitive", "type": "object"})),
            "texts": array_of(json!({
                "title": "foxglove.TextPrimitive",
                "type": "object",
                "properties": {
                    "pose": pose(),
                    "billboard": {"type": "boolean"},
                    "font_size": num(),
                    "scale_invariant": {"type": "boolean"},
                    "color": color(),
                    "text": {"type": "string"}
                }
            })),
            "models": array_of(json!({"title": "foxglove.ModelPrimitive", "type": "object"}))
        }
    })
}

/// The schema named `name` as JSON text (`None` for a name this crate does not write).
pub fn schema_text(name: &str) -> Option<String> {
    let v = match name {
        "foxglove.SceneUpdate" => json!({
            "title": "foxglove.SceneUpdate",
            "description": "An update to the entities displayed in a 3D scene",
            "type": "object",
            "properties": {
                "deletions": array_of(json!({
                    "title": "foxglove.SceneEntityDeletion",
                    "type": "object",
                    "properties": {
                        "timestamp": time("time"),
                        "type": {"title": "foxglove.SceneEntityDeletionType", "oneOf": [
                            {"title": "MATCHING_ID", "const": 0},
                            {"title": "ALL", "const": 1}
                        ]},
                        "id": {"type": "string"}
                    }
                })),
                "entities": array_of(scene_entity())
            }
        }),
        "foxglove.PoseInFrame" => json!({
            "title": "foxglove.PoseInFrame",
            "description": "A timestamped pose for an object or reference frame in 3D space",
            "type": "object",
            "properties": {
                "timestamp": time("time"),
                "frame_id": {"type": "string"},
                "pose": pose()
            }
        }),
        "foxglove.PosesInFrame" => json!({
            "title": "foxglove.PosesInFrame",
            "description": "An array of timestamped poses for an object or reference frame in 3D space",
            "type": "object",
            "properties": {
                "timestamp": time("time"),
                "frame_id": {"type": "string"},
                "poses": array_of(pose())
            }
        }),
        "foxglove.Log" => json!({
            "title": "foxglove.Log",
            "description": "A log message",
            "type": "object",
            "properties": {
                "timestamp": time("time"),
                "level": {"title": "foxglove.LogLevel", "oneOf": [
                    {"title": "UNKNOWN", "const": 0},
                    {"title": "DEBUG", "const": 1},
                    {"title": "INFO", "const": 2},
                    {"title": "WARNING", "const": 3},
                    {"title": "ERROR", "const": 4},
                    {"title": "FATAL", "const": 5}
                ]},
                "message": {"type": "string"},
                "name": {"type": "string"},
                "file": {"type": "string"},
                "line": {"type": "integer", "minimum": 0}
            }
        }),
        "ultrapose.Estimate" => json!({
            "title": "ultrapose.Estimate",
            "description": "The estimate's numbers per sample: position (m), its standard deviations (m), NIS",
            "type": "object",
            "properties": {
                "time_s": num(),
                "status": {"type": "string"},
                "position_m": array_of(num()),
                "std_m": array_of(num()),
                "accepted": {"type": "integer"},
                "nis": num(),
                "nis_dof": {"type": "integer"}
            }
        }),
        "ultrapose.Errors" => json!({
            "title": "ultrapose.Errors",
            "description": "Per-axis errors, m: estimate minus truth (simulations), desired minus truth, position minus the joints' nominal position (track with joints)",
            "type": "object",
            "properties": {
                "time_s": num(),
                "estimation_error_m": array_of(num()),
                "tracking_error_m": array_of(num()),
                "kinematic_error_m": array_of(num())
            }
        }),
        "ultrapose.Channels" => json!({
            "title": "ultrapose.Channels",
            "description": "Per microphone, in the order of the names in the metadata 'microphones' of /scene/installation (written once): status (accepted, gated, excluded, missing), and where known the EKF's innovation (measured minus predicted TOF, s) and its predicted STD sqrt(S) (s); null where the reading did not reach the EKF",
            "type": "object",
            "properties": {
                "time_s": num(),
                "status": array_of(json!({"type": "string"})),
                "innovation_s": array_of(json!({"type": ["number", "null"]})),
                "innovation_std_s": array_of(json!({"type": ["number", "null"]}))
            }
        }),
        "ultrapose.Atmosphere" => json!({
            "title": "ultrapose.Atmosphere",
            "description": "The reference filter's atmosphere: n_r (s/m), n_grad (s/m^2), the record's temperature (degC)",
            "type": "object",
            "properties": {
                "time_s": num(),
                "n_r_s_per_m": num(),
                "n_grad_s_per_m2": num(),
                "temperature_c": {"type": ["number", "null"]}
            }
        }),
        "ultrapose.Summary" => json!({
            "title": "ultrapose.Summary",
            "description": "The run's summary as the command prints it with --json",
            "type": "object"
        }),
        _ => return None,
    };
    Some(v.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::channels::Channel;

    #[test]
    fn every_channel_has_a_schema_titled_by_its_name() {
        for c in Channel::ALL {
            let text = schema_text(c.schema_name()).unwrap_or_else(|| panic!("{}", c.topic()));
            let v: Value = serde_json::from_str(&text).unwrap();
            assert_eq!(v["title"], c.schema_name());
        }
        assert!(schema_text("foxglove.Nothing").is_none());
    }
}
