//! ParaView output: VTK XML unstructured grids (`.vtu`), one per frame, and the `.pvd`
//! collection that orders them in time.
//!
//! Particles are vertices (cell type 1) with point data; walls are poly-lines (cell type 4).
//! Two encodings, both exact: ASCII, each float in Rust's shortest round-trip form,
//! readable by people as well as by ParaView; and inline binary (`format="binary"`:
//! base64 of a UInt64 byte count and the little-endian values, as VTK writes it), the
//! default for scenes above [`BINARY_ABOVE`] particles (`output.encoding` in the scene
//! format). Measured on the composite beach at l0 = 0.005 m (83,573 particles, every
//! field): 11.4 MB and 0.049 s per frame binary, 15.6 MB and 0.111 s ASCII.

use std::fmt::Write;

use mps_core::walls::MirrorWall;
use mps_core::{ParticleKind, Particles};
use mps_scene::format::Field;

/// Kind codes written to the `kind` array.
pub fn kind_code(kind: ParticleKind) -> i32 {
    match kind {
        ParticleKind::Fluid => 0,
        ParticleKind::Wall => 1,
        ParticleKind::Dummy => 2,
        ParticleKind::Ghost => 3,
    }
}

/// How the arrays of a VTU file are written.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Encoding {
    /// Text.
    Ascii,
    /// Inline base64 binary.
    Binary,
}

/// Scenes with more particles than this write binary frames unless they ask for ASCII.
pub const BINARY_ABOVE: usize = 4000;

/// A value of a data array: its text and its little-endian bytes.
trait Value: std::fmt::Display {
    fn put_le(&self, out: &mut Vec<u8>);
}

impl Value for F {
    fn put_le(&self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.0.to_le_bytes());
    }
}

macro_rules! value {
    ($($t:ty),*) => {$(
        impl Value for $t {
            fn put_le(&self, out: &mut Vec<u8>) {
                out.extend_from_slice(&self.to_le_bytes());
            }
        }
    )*};
}
value!(i32, i64, u8);

fn array<T: Value>(
    out: &mut String,
    encoding: Encoding,
    name: &str,
    ty: &str,
    components: usize,
    values: impl Iterator<Item = T>,
) {
    let format = match encoding {
        Encoding::Ascii => "ascii",
        Encoding::Binary => "binary",
    };
    let _ = write!(
        out,
        "        <DataArray type=\"{ty}\" Name=\"{name}\" NumberOfComponents=\"{components}\" format=\"{format}\">\n          "
    );
    match encoding {
        Encoding::Ascii => {
            for (k, v) in values.enumerate() {
                if k > 0 {
                    out.push(if k % (6 * components) == 0 { '\n' } else { ' ' });
                }
                let _ = write!(out, "{v}");
            }
        }
        Encoding::Binary => {
            use base64::Engine as _;
            let mut bytes = vec![0u8; 8];
            for v in values {
                v.put_le(&mut bytes);
            }
            let len = (bytes.len() - 8) as u64;
            bytes[..8].copy_from_slice(&len.to_le_bytes());
            base64::engine::general_purpose::STANDARD.encode_string(&bytes, out);
        }
    }
    out.push_str("\n        </DataArray>\n");
}

/// Writes `f64` so that NaN and infinities stay parseable (VTK reads `nan`, `inf`).
struct F(f64);

impl std::fmt::Display for F {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.0.is_nan() {
            f.write_str("nan")
        } else if self.0.is_infinite() {
            f.write_str(if self.0 > 0.0 { "inf" } else { "-inf" })
        } else {
            write!(f, "{:?}", self.0)
        }
    }
}

/// The particles as a VTU document, with the chosen fields and the simulated time as
/// field data (`TimeValue`).
pub fn particles_vtu(p: &Particles, fields: &[Field], time: f64, encoding: Encoding) -> String {
    let n = p.len();
    let mut out = String::with_capacity(64 * n + 1024);
    out.push_str("<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n  <UnstructuredGrid>\n");
    let _ = writeln!(
        out,
        "    <FieldData>\n      <DataArray type=\"Float64\" Name=\"TimeValue\" NumberOfTuples=\"1\" format=\"ascii\">{}</DataArray>\n    </FieldData>",
        F(time)
    );
    let _ = writeln!(
        out,
        "    <Piece NumberOfPoints=\"{n}\" NumberOfCells=\"{n}\">"
    );
    out.push_str("      <PointData>\n");
    for field in fields {
        match field {
            Field::Pressure => array(
                &mut out,
                encoding,
                "pressure",
                "Float64",
                1,
                p.pressure.iter().map(|&v| F(v)),
            ),
            Field::Velocity => array(
                &mut out,
                encoding,
                "velocity",
                "Float64",
                3,
                p.velocity.iter().flat_map(|v| [F(v.x), F(v.y), F(0.0)]),
            ),
            Field::Kind => array(
                &mut out,
                encoding,
                "kind",
                "Int32",
                1,
                p.kind.iter().map(|&k| kind_code(k)),
            ),
            Field::FreeSurface => array(
                &mut out,
                encoding,
                "free_surface",
                "UInt8",
                1,
                p.free_surface.iter().map(|&b| u8::from(b)),
            ),
            Field::NumberDensity => array(
                &mut out,
                encoding,
                "number_density",
                "Float64",
                1,
                p.number_density.iter().map(|&v| F(v)),
            ),
            Field::TurbulentEnergy => array(
                &mut out,
                encoding,
                "turbulent_energy",
                "Float64",
                1,
                p.turbulent_energy.iter().map(|&v| F(v)),
            ),
            Field::EddyViscosity => array(
                &mut out,
                encoding,
                "eddy_viscosity",
                "Float64",
                1,
                p.eddy_viscosity.iter().map(|&v| F(v)),
            ),
        }
    }
    out.push_str("      </PointData>\n      <Points>\n");
    array(
        &mut out,
        encoding,
        "Points",
        "Float64",
        3,
        p.position.iter().flat_map(|x| [F(x.x), F(x.y), F(0.0)]),
    );
    out.push_str("      </Points>\n      <Cells>\n");
    array(&mut out, encoding, "connectivity", "Int64", 1, 0..n as i64);
    array(&mut out, encoding, "offsets", "Int64", 1, 1..=n as i64);
    let types = std::iter::repeat_n(1u8, n);
    array(&mut out, encoding, "types", "UInt8", 1, types);
    out.push_str("      </Cells>\n    </Piece>\n  </UnstructuredGrid>\n</VTKFile>\n");
    out
}

/// Moving-particle walls as poly-lines in a VTU document.
pub fn walls_vtu(walls: &[MirrorWall]) -> String {
    // A few points: always text.
    let encoding = Encoding::Ascii;
    let points: Vec<_> = walls.iter().flat_map(|w| w.polyline.iter()).collect();
    let mut out = String::new();
    out.push_str("<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n  <UnstructuredGrid>\n");
    let _ = writeln!(
        out,
        "    <Piece NumberOfPoints=\"{}\" NumberOfCells=\"{}\">",
        points.len(),
        walls.len()
    );
    out.push_str("      <Points>\n");
    array(
        &mut out,
        encoding,
        "Points",
        "Float64",
        3,
        points.iter().flat_map(|x| [F(x.x), F(x.y), F(0.0)]),
    );
    out.push_str("      </Points>\n      <Cells>\n");
    array(
        &mut out,
        encoding,
        "connectivity",
        "Int64",
        1,
        0..points.len() as i64,
    );
    let mut end = 0i64;
    let offsets: Vec<i64> = walls
        .iter()
        .map(|w| {
            end += w.polyline.len() as i64;
            end
        })
        .collect();
    array(
        &mut out,
        encoding,
        "offsets",
        "Int64",
        1,
        offsets.into_iter(),
    );
    array(
        &mut out,
        encoding,
        "types",
        "UInt8",
        1,
        std::iter::repeat_n(4u8, walls.len()),
    );
    out.push_str("      </Cells>\n    </Piece>\n  </UnstructuredGrid>\n</VTKFile>\n");
    out
}

/// A frame of the collection: time, part (0 particles, 1 walls) and file name.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Frame {
    /// Simulated time, seconds.
    pub time: f64,
    /// Part index.
    pub part: u32,
    /// File name relative to the collection.
    pub file: String,
}

/// The `.pvd` collection of frames.
pub fn pvd(frames: &[Frame]) -> String {
    let mut out = String::from("<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"1.0\" byte_order=\"LittleEndian\">\n  <Collection>\n");
    for f in frames {
        let _ = writeln!(
            out,
            "    <DataSet timestep=\"{}\" group=\"\" part=\"{}\" file=\"{}\"/>",
            F(f.time),
            f.part,
            f.file
        );
    }
    out.push_str("  </Collection>\n</VTKFile>\n");
    out
}
