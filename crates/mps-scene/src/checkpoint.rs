//! Checkpoints: the whole state of a run (particles, walls, clock), the scene it runs and
//! the run's bookkeeping (for `mps run`: frames written; for a validation run: what its
//! observer has gathered), in a little-endian binary form that ends in a checksum. Floats
//! are stored as their bits, so a restarted run continues bitwise where the checkpoint
//! left off. The bookkeeping is JSON: a type whose floats may be NaN or infinite keeps
//! them in the probe rows, which are stored bitwise. Bytes in, bytes out: the caller
//! reads and writes the file.
//!
//! Layout: magic `MPSCKPT1`; then length-prefixed sections: scene text (UTF-8), clock
//! (time, steps), particles (positions, velocities, pressures, number densities,
//! neighbour counts, free-surface flags, kinds), walls (vertices, segment velocities and
//! accelerations), bookkeeping (JSON), probe readings (rows of f64); then the FNV-1a hash
//! of everything before it.

use mps_core::solver::State;
use mps_core::walls::MirrorWall;
use mps_core::{ParticleKind, Particles, Vec2};
use serde::de::DeserializeOwned;
use serde::Serialize;

const MAGIC: &[u8; 8] = b"MPSCKPT1";

/// A checkpoint's contents.
#[derive(Clone, Debug, PartialEq)]
pub struct Checkpoint<B> {
    /// The scene text the run was started from.
    pub scene: String,
    /// The state.
    pub state: State,
    /// What the run has gathered or written so far, as its owner defines it (JSON).
    pub bookkeeping: B,
    /// Probe readings so far: one row per reading, time first.
    pub probe_rows: Vec<Vec<f64>>,
}

/// 64-bit FNV-1a.
pub fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

struct Writer(Vec<u8>);

impl Writer {
    fn u64(&mut self, v: u64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.u64(v.to_bits());
    }
    fn bytes(&mut self, b: &[u8]) {
        self.u64(b.len() as u64);
        self.0.extend_from_slice(b);
    }
    fn vec2s(&mut self, v: &[Vec2]) {
        self.u64(v.len() as u64);
        for x in v {
            self.f64(x.x);
            self.f64(x.y);
        }
    }
}

struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl Reader<'_> {
    fn take(&mut self, n: usize, what: &str) -> Result<&[u8], String> {
        if self.bytes.len() - self.at < n {
            return Err(format!("truncated in {what} (byte {})", self.at));
        }
        let s = &self.bytes[self.at..self.at + n];
        self.at += n;
        Ok(s)
    }
    fn u64(&mut self, what: &str) -> Result<u64, String> {
        Ok(u64::from_le_bytes(
            self.take(8, what)?.try_into().expect("8 bytes"),
        ))
    }
    fn f64(&mut self, what: &str) -> Result<f64, String> {
        self.u64(what).map(f64::from_bits)
    }
    fn len(&mut self, what: &str, size: usize) -> Result<usize, String> {
        let n = self.u64(what)?;
        if n > ((self.bytes.len() - self.at) / size.max(1)) as u64 {
            return Err(format!("{what}: length {n} runs past the end of the file"));
        }
        Ok(n as usize)
    }
    fn bytes(&mut self, what: &str) -> Result<&[u8], String> {
        let n = self.len(what, 1)?;
        self.take(n, what)
    }
    fn vec2s(&mut self, what: &str) -> Result<Vec<Vec2>, String> {
        let n = self.len(what, 16)?;
        (0..n)
            .map(|_| Ok(Vec2::new(self.f64(what)?, self.f64(what)?)))
            .collect()
    }
}

fn kind_byte(k: ParticleKind) -> u8 {
    match k {
        ParticleKind::Fluid => 0,
        ParticleKind::Wall => 1,
        ParticleKind::Dummy => 2,
        ParticleKind::Ghost => 3,
    }
}

impl<B: Serialize> Checkpoint<B> {
    /// The checkpoint as bytes.
    pub fn encode(&self) -> Vec<u8> {
        let mut w = Writer(Vec::new());
        w.0.extend_from_slice(MAGIC);
        w.bytes(self.scene.as_bytes());
        w.f64(self.state.time);
        w.u64(self.state.steps);
        let p = &self.state.particles;
        w.vec2s(&p.position);
        w.vec2s(&p.velocity);
        for v in [&p.pressure, &p.number_density] {
            w.u64(v.len() as u64);
            for &x in v.iter() {
                w.f64(x);
            }
        }
        w.u64(p.neighbour_count.len() as u64);
        for &c in &p.neighbour_count {
            w.u64(u64::from(c));
        }
        w.bytes(
            &p.free_surface
                .iter()
                .map(|&b| u8::from(b))
                .collect::<Vec<_>>(),
        );
        w.bytes(&p.kind.iter().map(|&k| kind_byte(k)).collect::<Vec<_>>());
        w.u64(self.state.walls.len() as u64);
        for wall in &self.state.walls {
            w.vec2s(&wall.polyline);
            w.vec2s(&wall.velocity);
            w.vec2s(&wall.acceleration);
        }
        w.bytes(
            serde_json::to_string(&self.bookkeeping)
                .expect("bookkeeping serialises")
                .as_bytes(),
        );
        w.u64(self.probe_rows.len() as u64);
        for row in &self.probe_rows {
            w.u64(row.len() as u64);
            for &x in row {
                w.f64(x);
            }
        }
        let hash = fnv1a(&w.0);
        w.u64(hash);
        w.0
    }
}

impl<B: DeserializeOwned> Checkpoint<B> {
    /// Reads a checkpoint; errors say what is wrong (not a checkpoint, truncated,
    /// corrupt, inconsistent).
    pub fn decode(bytes: &[u8]) -> Result<Checkpoint<B>, String> {
        if bytes.len() < MAGIC.len() + 8 || &bytes[..MAGIC.len()] != MAGIC {
            return Err("not an mps checkpoint (bad magic bytes)".into());
        }
        let (body, tail) = bytes.split_at(bytes.len() - 8);
        let stored = u64::from_le_bytes(tail.try_into().expect("8 bytes"));
        if fnv1a(body) != stored {
            return Err("checksum mismatch: the file is truncated or corrupt".into());
        }
        let mut r = Reader {
            bytes: body,
            at: MAGIC.len(),
        };
        let scene = String::from_utf8(r.bytes("scene")?.to_vec())
            .map_err(|_| "the scene text is not UTF-8".to_string())?;
        let time = r.f64("time")?;
        let steps = r.u64("steps")?;
        let position = r.vec2s("positions")?;
        let velocity = r.vec2s("velocities")?;
        let mut floats = Vec::new();
        for what in ["pressures", "number densities"] {
            let n = r.len(what, 8)?;
            floats.push((0..n).map(|_| r.f64(what)).collect::<Result<Vec<_>, _>>()?);
        }
        let number_density = floats.pop().expect("two arrays");
        let pressure = floats.pop().expect("two arrays");
        let n = r.len("neighbour counts", 8)?;
        let neighbour_count = (0..n)
            .map(|_| r.u64("neighbour counts").map(|c| c as u32))
            .collect::<Result<Vec<_>, _>>()?;
        let free_surface = r
            .bytes("free-surface flags")?
            .iter()
            .map(|&b| b != 0)
            .collect();
        let kind = r
            .bytes("kinds")?
            .iter()
            .map(|&b| match b {
                0 => Ok(ParticleKind::Fluid),
                1 => Ok(ParticleKind::Wall),
                2 => Ok(ParticleKind::Dummy),
                3 => Ok(ParticleKind::Ghost),
                _ => Err(format!("unknown particle kind code {b}")),
            })
            .collect::<Result<Vec<_>, _>>()?;
        let n = position.len();
        let particles = Particles {
            position,
            velocity,
            pressure,
            number_density,
            neighbour_count,
            free_surface,
            // Recomputed from the velocities at the next step.
            eddy_viscosity: vec![0.0; n],
            turbulent_energy: vec![0.0; n],
            kind,
        };
        let n = particles.position.len();
        for (what, len) in [
            ("velocities", particles.velocity.len()),
            ("pressures", particles.pressure.len()),
            ("number densities", particles.number_density.len()),
            ("neighbour counts", particles.neighbour_count.len()),
            ("free-surface flags", particles.free_surface.len()),
            ("kinds", particles.kind.len()),
        ] {
            if len != n {
                return Err(format!("{n} positions but {len} {what}"));
            }
        }
        let nw = r.len("walls", 24)?;
        let mut walls = Vec::with_capacity(nw);
        for _ in 0..nw {
            walls.push(MirrorWall {
                polyline: r.vec2s("wall vertices")?,
                velocity: r.vec2s("wall velocities")?,
                acceleration: r.vec2s("wall accelerations")?,
            });
        }
        let bookkeeping = serde_json::from_slice(r.bytes("bookkeeping")?)
            .map_err(|e| format!("bookkeeping: {e}"))?;
        let rows = r.len("probe readings", 8)?;
        let mut probe_rows = Vec::with_capacity(rows);
        for _ in 0..rows {
            let n = r.len("probe reading", 8)?;
            probe_rows.push(
                (0..n)
                    .map(|_| r.f64("probe reading"))
                    .collect::<Result<Vec<_>, _>>()?,
            );
        }
        if r.at != body.len() {
            return Err(format!("{} unexpected bytes at the end", body.len() - r.at));
        }
        Ok(Checkpoint {
            scene,
            state: State {
                particles,
                walls,
                time,
                steps,
            },
            bookkeeping,
            probe_rows,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
    struct Bookkeeping {
        next_snapshot: u64,
        wall_time_s: f64,
    }

    fn sample() -> Checkpoint<Bookkeeping> {
        let mut particles = Particles::new();
        particles.push(ParticleKind::Fluid, Vec2::new(0.1, 0.2));
        particles.push(ParticleKind::Wall, Vec2::new(-0.005, 0.0));
        particles.pressure[0] = 123.456;
        particles.velocity[0] = Vec2::new(-0.0, 1e-300);
        particles.free_surface[1] = true;
        Checkpoint {
            scene: "name = \"x\"".into(),
            state: State {
                particles,
                walls: vec![MirrorWall::fixed(vec![Vec2::zeros(), Vec2::new(1.0, 0.0)])],
                time: 0.1 + 0.2,
                steps: 300,
            },
            bookkeeping: Bookkeeping {
                next_snapshot: 3,
                ..Bookkeeping::default()
            },
            probe_rows: vec![vec![0.0, f64::NAN], vec![0.1, 2.0]],
        }
    }

    #[test]
    fn round_trip_is_bitwise() {
        let c = sample();
        let d = Checkpoint::<Bookkeeping>::decode(&c.encode()).unwrap();
        assert_eq!(d.state, c.state);
        assert_eq!(
            d.state.particles.velocity[0].x.to_bits(),
            (-0.0f64).to_bits()
        );
        assert_eq!(d.scene, c.scene);
        assert_eq!(d.bookkeeping, c.bookkeeping);
        assert!(d.probe_rows[0][1].is_nan());
    }

    #[test]
    fn truncated_or_corrupt_files_are_refused() {
        let bytes = sample().encode();
        for cut in [0, 7, 20, bytes.len() - 1] {
            assert!(
                Checkpoint::<Bookkeeping>::decode(&bytes[..cut]).is_err(),
                "cut at {cut}"
            );
        }
        let mut flipped = bytes.clone();
        flipped[40] ^= 1;
        let e = Checkpoint::<Bookkeeping>::decode(&flipped).unwrap_err();
        assert!(e.contains("checksum"), "{e}");
        assert!(
            Checkpoint::<Bookkeeping>::decode(b"hello world, not a checkpoint")
                .unwrap_err()
                .contains("magic")
        );
    }
}
