//! The JSON of the messages written at every sample (scene updates, poses), appended
//! straight to a reused buffer: the same bytes `serde_json` writes for the `foxglove`
//! structs (checked by the tests below), without its per-key string escaping (the keys
//! are literals here) and with the numbers that repeat within a sample (its time, the
//! estimate's position) formatted once ([`Memo`]).
//!
//! Numbers are formatted by `serde_json`'s own formatter (shortest round-trip text; a
//! non-finite number is `null`, as `serde_json` writes it).

use serde_json::ser::{CompactFormatter, Formatter};

use crate::foxglove::{
    Color, LinePrimitive, Pose, PoseInFrame, Quaternion, SceneEntity, SpherePrimitive,
    TextPrimitive, Timestamp, Vector3,
};

/// Appends `v` as `serde_json` writes an `f64`.
pub(crate) fn f64(b: &mut Vec<u8>, v: f64) {
    if v.is_finite() {
        // Writing into a `Vec` cannot fail.
        let _ = CompactFormatter.write_f64(b, v);
    } else {
        b.extend_from_slice(b"null");
    }
}

/// Appends `v`.
pub(crate) fn u32(b: &mut Vec<u8>, v: u32) {
    let _ = CompactFormatter.write_u32(b, v);
}

/// Appends `s` as a JSON string (escaped as `serde_json` escapes it).
pub(crate) fn string(b: &mut Vec<u8>, s: &str) {
    if s.bytes().all(|c| c >= 0x20 && c != b'"' && c != b'\\') {
        b.push(b'"');
        b.extend_from_slice(s.as_bytes());
        b.push(b'"');
    } else {
        // Writing a string into a `Vec` cannot fail.
        let _ = serde_json::to_writer(&mut *b, s);
    }
}

fn bool(b: &mut Vec<u8>, v: bool) {
    b.extend_from_slice(if v { b"true" } else { b"false" });
}

/// The text of up to [`Memo::SIZE`] numbers of one sample, by their bits: a number written
/// several times (the time on two plot rows, the estimate's position on its pose, its
/// ellipsoid, its plot row and the rays) is formatted once.
#[derive(Debug, Default)]
pub(crate) struct Memo {
    /// (bits, text length, text).
    entries: Vec<(u64, u8, [u8; 32])>,
}

impl Memo {
    const SIZE: usize = 16;

    /// Forgets the numbers (at a new sample).
    pub(crate) fn clear(&mut self) {
        self.entries.clear();
    }

    /// Appends `v` as [`f64()`] does, from the memo when it holds `v`; remembers it when
    /// there is room.
    pub(crate) fn f64(&mut self, b: &mut Vec<u8>, v: f64) {
        let bits = v.to_bits();
        if let Some((_, n, text)) = self.entries.iter().find(|e| e.0 == bits) {
            // A copy of the whole fixed-size text (no call to memcpy), then the length.
            let end = b.len() + usize::from(*n);
            b.extend_from_slice(text);
            b.truncate(end);
            return;
        }
        let start = b.len();
        f64(b, v);
        let n = b.len() - start;
        if self.entries.len() < Self::SIZE && n <= 32 {
            let mut text = [0; 32];
            text[..n].copy_from_slice(&b[start..]);
            self.entries.push((bits, n as u8, text));
        }
    }

    /// Appends `[x, y, z]`.
    pub(crate) fn array3(&mut self, b: &mut Vec<u8>, v: &[f64; 3]) {
        b.push(b'[');
        self.f64(b, v[0]);
        b.push(b',');
        self.f64(b, v[1]);
        b.push(b',');
        self.f64(b, v[2]);
        b.push(b']');
    }
}

/// An encoder of the `foxglove` messages with a [`Memo`] of the sample's numbers and one
/// of the colours' (a few constants, kept for the whole log).
#[derive(Debug, Default)]
pub(crate) struct Encoder {
    /// The sample's repeated numbers.
    pub(crate) memo: Memo,
    /// The colours' components.
    colors: Memo,
}

impl Encoder {
    fn timestamp(b: &mut Vec<u8>, t: Timestamp) {
        b.extend_from_slice(b"{\"sec\":");
        u32(b, t.sec);
        b.extend_from_slice(b",\"nsec\":");
        u32(b, t.nsec);
        b.push(b'}');
    }

    fn vector3(&mut self, b: &mut Vec<u8>, v: &Vector3) {
        b.extend_from_slice(b"{\"x\":");
        self.memo.f64(b, v.x);
        b.extend_from_slice(b",\"y\":");
        self.memo.f64(b, v.y);
        b.extend_from_slice(b",\"z\":");
        self.memo.f64(b, v.z);
        b.push(b'}');
    }

    fn quaternion(b: &mut Vec<u8>, q: &Quaternion) {
        if *q == Quaternion::default() {
            b.extend_from_slice(b"{\"x\":0.0,\"y\":0.0,\"z\":0.0,\"w\":1.0}");
            return;
        }
        b.extend_from_slice(b"{\"x\":");
        f64(b, q.x);
        b.extend_from_slice(b",\"y\":");
        f64(b, q.y);
        b.extend_from_slice(b",\"z\":");
        f64(b, q.z);
        b.extend_from_slice(b",\"w\":");
        f64(b, q.w);
        b.push(b'}');
    }

    fn pose(&mut self, b: &mut Vec<u8>, p: &Pose) {
        b.extend_from_slice(b"{\"position\":");
        self.vector3(b, &p.position);
        b.extend_from_slice(b",\"orientation\":");
        Self::quaternion(b, &p.orientation);
        b.push(b'}');
    }

    fn color(&mut self, b: &mut Vec<u8>, c: &Color) {
        let m = &mut self.colors;
        b.extend_from_slice(b"{\"r\":");
        m.f64(b, c.r);
        b.extend_from_slice(b",\"g\":");
        m.f64(b, c.g);
        b.extend_from_slice(b",\"b\":");
        m.f64(b, c.b);
        b.extend_from_slice(b",\"a\":");
        m.f64(b, c.a);
        b.push(b'}');
    }

    fn list<T>(
        &mut self,
        b: &mut Vec<u8>,
        key: &[u8],
        items: &[T],
        mut put: impl FnMut(&mut Self, &mut Vec<u8>, &T),
    ) {
        b.extend_from_slice(key);
        b.push(b'[');
        for (i, item) in items.iter().enumerate() {
            if i > 0 {
                b.push(b',');
            }
            put(self, b, item);
        }
        b.push(b']');
    }

    fn sphere(&mut self, b: &mut Vec<u8>, s: &SpherePrimitive) {
        b.extend_from_slice(b"{\"pose\":");
        self.pose(b, &s.pose);
        b.extend_from_slice(b",\"size\":");
        self.vector3(b, &s.size);
        b.extend_from_slice(b",\"color\":");
        self.color(b, &s.color);
        b.push(b'}');
    }

    fn line(&mut self, b: &mut Vec<u8>, l: &LinePrimitive) {
        b.extend_from_slice(b"{\"type\":");
        u32(b, u32::from(l.kind));
        b.extend_from_slice(b",\"pose\":");
        self.pose(b, &l.pose);
        b.extend_from_slice(b",\"thickness\":");
        f64(b, l.thickness);
        b.extend_from_slice(b",\"scale_invariant\":");
        bool(b, l.scale_invariant);
        self.list(b, b",\"points\":", &l.points, |e, b, p| e.vector3(b, p));
        b.extend_from_slice(b",\"color\":");
        self.color(b, &l.color);
        if !l.colors.is_empty() {
            self.list(b, b",\"colors\":", &l.colors, |e, b, c| e.color(b, c));
        }
        if !l.indices.is_empty() {
            self.list(b, b",\"indices\":", &l.indices, |_, b, i| u32(b, *i));
        }
        b.push(b'}');
    }

    fn text(&mut self, b: &mut Vec<u8>, t: &TextPrimitive) {
        b.extend_from_slice(b"{\"pose\":");
        self.pose(b, &t.pose);
        b.extend_from_slice(b",\"billboard\":");
        bool(b, t.billboard);
        b.extend_from_slice(b",\"font_size\":");
        f64(b, t.font_size);
        b.extend_from_slice(b",\"scale_invariant\":");
        bool(b, t.scale_invariant);
        b.extend_from_slice(b",\"color\":");
        self.color(b, &t.color);
        b.extend_from_slice(b",\"text\":");
        string(b, &t.text);
        b.push(b'}');
    }

    fn entity(&mut self, b: &mut Vec<u8>, e: &SceneEntity) {
        b.extend_from_slice(b"{\"timestamp\":");
        Self::timestamp(b, e.timestamp);
        b.extend_from_slice(b",\"frame_id\":");
        string(b, e.frame_id);
        b.extend_from_slice(b",\"id\":");
        string(b, &e.id);
        if !e.lifetime.is_zero() {
            b.extend_from_slice(b",\"lifetime\":");
            Self::timestamp(b, e.lifetime);
        }
        if e.frame_locked {
            b.extend_from_slice(b",\"frame_locked\":true");
        }
        if !e.metadata.is_empty() {
            self.list(b, b",\"metadata\":", &e.metadata, |_, b, kv| {
                b.extend_from_slice(b"{\"key\":");
                string(b, &kv.key);
                b.extend_from_slice(b",\"value\":");
                string(b, &kv.value);
                b.push(b'}');
            });
        }
        if !e.spheres.is_empty() {
            self.list(b, b",\"spheres\":", &e.spheres, Self::sphere);
        }
        if !e.lines.is_empty() {
            self.list(b, b",\"lines\":", &e.lines, Self::line);
        }
        if !e.texts.is_empty() {
            self.list(b, b",\"texts\":", &e.texts, Self::text);
        }
        b.push(b'}');
    }

    /// Appends a `foxglove.SceneUpdate` of `entities` (no deletions).
    pub(crate) fn scene_update(&mut self, b: &mut Vec<u8>, entities: &[SceneEntity]) {
        self.list(b, b"{\"entities\":", entities, Self::entity);
        b.push(b'}');
    }

    /// Appends a `foxglove.PoseInFrame`.
    pub(crate) fn pose_in_frame(&mut self, b: &mut Vec<u8>, p: &PoseInFrame) {
        b.extend_from_slice(b"{\"timestamp\":");
        Self::timestamp(b, p.timestamp);
        b.extend_from_slice(b",\"frame_id\":");
        string(b, p.frame_id);
        b.extend_from_slice(b",\"pose\":");
        self.pose(b, &p.pose);
        b.push(b'}');
    }
}

/// The fields of a `/plot/estimate` row.
pub(crate) struct EstimateRow<'a> {
    /// Time, s.
    pub(crate) time_s: f64,
    /// The estimator's status.
    pub(crate) status: &'a str,
    /// The estimate, m.
    pub(crate) position_m: Option<[f64; 3]>,
    /// Its standard deviations, m.
    pub(crate) std_m: Option<[f64; 3]>,
    /// Readings that updated the filter.
    pub(crate) accepted: u32,
    /// NIS and its degrees of freedom.
    pub(crate) nis: Option<(f64, u32)>,
}

/// `/plot/estimate`'s row `f`, appended to `b`: `time_s`, `status`, `position_m`, `std_m`
/// (m), `accepted`, `nis`, `nis_dof` (the optional ones left out when unknown).
pub(crate) fn estimate_row(b: &mut Vec<u8>, m: &mut Memo, f: &EstimateRow<'_>) {
    b.extend_from_slice(b"{\"time_s\":");
    m.f64(b, f.time_s);
    b.extend_from_slice(b",\"status\":");
    string(b, f.status);
    if let Some(p) = &f.position_m {
        b.extend_from_slice(b",\"position_m\":");
        m.array3(b, p);
    }
    if let Some(s) = &f.std_m {
        b.extend_from_slice(b",\"std_m\":");
        m.array3(b, s);
    }
    b.extend_from_slice(b",\"accepted\":");
    u32(b, f.accepted);
    if let Some((nis, dof)) = f.nis {
        b.extend_from_slice(b",\"nis\":");
        f64(b, nis);
        b.extend_from_slice(b",\"nis_dof\":");
        u32(b, dof);
    }
    b.push(b'}');
}

/// `/plot/channels`' row at `time_s` (s), appended to `b`: each microphone's status (its
/// name, plain text: `accepted`, `gated`, ...) and, where given (not empty),
/// `innovation_s` and `innovation_std_s` (s; `null` where unknown), in the order of the
/// microphones (their names are written once, in the metadata `microphones` of
/// `/scene/installation`).
pub(crate) fn channels_row<'s>(
    b: &mut Vec<u8>,
    m: &mut Memo,
    time_s: f64,
    status: impl Iterator<Item = &'s str>,
    innovation_s: &[Option<f64>],
    innovation_std_s: &[Option<f64>],
) {
    b.extend_from_slice(b"{\"time_s\":");
    m.f64(b, time_s);
    b.extend_from_slice(b",\"status\":[");
    for (i, name) in status.enumerate() {
        if i > 0 {
            b.push(b',');
        }
        string(b, name);
    }
    b.push(b']');
    for (key, values) in [
        (&b",\"innovation_s\":["[..], innovation_s),
        (&b",\"innovation_std_s\":["[..], innovation_std_s),
    ] {
        if values.is_empty() {
            continue;
        }
        b.extend_from_slice(key);
        for (i, v) in values.iter().enumerate() {
            if i > 0 {
                b.push(b',');
            }
            match v {
                Some(v) => f64(b, *v),
                None => b.extend_from_slice(b"null"),
            }
        }
        b.push(b']');
    }
    b.push(b'}');
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::foxglove::{KeyValuePair, LINE_LIST, SceneUpdate};

    const C: Color = Color {
        r: 0.2,
        g: 0.8,
        b: 1.0 / 3.0,
        a: 1.0,
    };

    fn entity() -> SceneEntity {
        let mut e = SceneEntity::new(Timestamp::from_ns(12_345_678_901), "base", "r\"ays\n");
        e.spheres.push(SpherePrimitive {
            pose: Pose {
                position: [0.1, -2.5e-7, f64::NAN].into(),
                orientation: Quaternion {
                    x: 0.1,
                    y: -0.2,
                    z: 0.3,
                    w: 0.9,
                },
            },
            size: [1e-3, 1e21, 0.0].into(),
            color: C,
        });
        e.lines.push(LinePrimitive {
            kind: LINE_LIST,
            pose: Pose::default(),
            thickness: 2.0,
            scale_invariant: true,
            points: vec![[0.9, 0.6, 0.4].into(), [1.5, 0.149, 0.0].into()],
            color: C,
            colors: vec![C, C],
            indices: vec![0, 1],
        });
        e.texts.push(TextPrimitive {
            pose: Pose::at([1.0, 2.0, 3.0]),
            billboard: true,
            font_size: 14.0,
            scale_invariant: false,
            color: C,
            text: "M1 é".into(),
        });
        e
    }

    #[test]
    fn scene_updates_are_the_bytes_serde_json_writes() {
        let mut full = entity();
        full.lifetime = Timestamp::from_ns(5);
        full.frame_locked = true;
        full.metadata.push(KeyValuePair {
            key: "microphones".into(),
            value: "[\"M1\"]".into(),
        });
        let mut bare = SceneEntity::new(Timestamp::default(), "base", "x");
        bare.lines.push(LinePrimitive {
            colors: Vec::new(),
            indices: Vec::new(),
            ..entity().lines[0].clone()
        });
        for entities in [vec![entity()], vec![full, bare], vec![]] {
            let want = serde_json::to_vec(&SceneUpdate {
                deletions: [],
                entities: &entities,
            })
            .unwrap();
            let mut got = Vec::new();
            let mut enc = Encoder::default();
            enc.scene_update(&mut got, &entities);
            assert_eq!(
                String::from_utf8(got).unwrap(),
                String::from_utf8(want).unwrap()
            );
            // A second time, from the memo.
            let mut again = Vec::new();
            enc.scene_update(&mut again, &entities);
            let mut got = Vec::new();
            Encoder::default().scene_update(&mut got, &entities);
            assert_eq!(again, got);
        }
    }

    #[test]
    fn poses_are_the_bytes_serde_json_writes() {
        let mut enc = Encoder::default();
        for p in [[0.9, 0.6, 0.4], [-1e-300, f64::INFINITY, 123456.789]] {
            let msg = PoseInFrame {
                timestamp: Timestamp::from_ns(4_000_000_000_001),
                frame_id: "base",
                pose: Pose::at(p),
            };
            let mut got = Vec::new();
            enc.pose_in_frame(&mut got, &msg);
            assert_eq!(got, serde_json::to_vec(&msg).unwrap());
        }
        let mut b = Vec::new();
        string(&mut b, "a\\b\u{1}");
        assert_eq!(b, serde_json::to_vec("a\\b\u{1}").unwrap());
    }
}
