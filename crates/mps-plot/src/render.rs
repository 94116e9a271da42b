//! `cargo xtask render`: a picture of one frame of an `mps run` output folder, fluid
//! particles coloured by a field, for reports and the README.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use vtkio::model::{Attribute, DataSet, Piece, Vtk};

use crate::chart::{field_panels, FieldPanel};

/// Options of `render`.
#[derive(Debug)]
pub struct RenderOptions {
    /// The run's output folder (holding `particles.pvd`).
    pub run: PathBuf,
    /// Simulated time of the frame to draw (the nearest frame is taken).
    pub time: f64,
    /// Point array that colours the particles.
    pub field: String,
    /// Crop in x, metres.
    pub x_range: Option<(f64, f64)>,
    /// The SVG to write.
    pub out: PathBuf,
}

/// Parses `RUN_DIR --time T [--field NAME] [--x-range A:B] --out FILE.svg`.
pub fn parse(args: &[String]) -> Result<RenderOptions> {
    let mut run = None;
    let (mut time, mut field, mut x_range, mut out) = (None, "pressure".to_string(), None, None);
    let mut it = args.iter();
    while let Some(a) = it.next() {
        let mut value = |name: &str| {
            it.next()
                .cloned()
                .with_context(|| format!("{name} needs a value"))
        };
        match a.as_str() {
            "--time" => {
                let v = value("--time")?;
                time = Some(
                    v.parse()
                        .with_context(|| format!("--time {v}: not a number"))?,
                );
            }
            "--field" => field = value("--field")?,
            "--x-range" => {
                let v = value("--x-range")?;
                let (a, b) = v
                    .split_once(':')
                    .with_context(|| format!("--x-range {v}: use A:B"))?;
                x_range = Some((
                    a.parse().with_context(|| format!("--x-range {v}"))?,
                    b.parse().with_context(|| format!("--x-range {v}"))?,
                ));
            }
            "--out" => out = Some(PathBuf::from(value("--out")?)),
            s if s.starts_with("--") => bail!("unknown option {s}"),
            s => run = Some(PathBuf::from(s)),
        }
    }
    Ok(RenderOptions {
        run: run.context("name the run's output folder")?,
        time: time.context("--time is required")?,
        field,
        x_range,
        out: out.context("--out FILE.svg is required")?,
    })
}

/// The particle frames of a collection: (time, file).
fn frames(pvd: &Path) -> Result<Vec<(f64, String)>> {
    let text =
        std::fs::read_to_string(pvd).with_context(|| format!("reading {}", pvd.display()))?;
    let attr = |line: &str, key: &str| -> Option<String> {
        let start = line.find(&format!("{key}=\""))? + key.len() + 2;
        let end = line[start..].find('"')? + start;
        Some(line[start..end].to_string())
    };
    let mut out = Vec::new();
    for line in text.lines().filter(|l| l.contains("<DataSet")) {
        if attr(line, "part").as_deref() != Some("0") {
            continue;
        }
        let (Some(t), Some(file)) = (attr(line, "timestep"), attr(line, "file")) else {
            bail!(
                "{}: a DataSet without timestep or file: {line}",
                pvd.display()
            );
        };
        out.push((t.parse().with_context(|| format!("timestep {t}"))?, file));
    }
    if out.is_empty() {
        bail!("{} lists no particle frames", pvd.display());
    }
    Ok(out)
}

/// Draws the frame.
pub fn render(o: &RenderOptions) -> Result<()> {
    let frames = frames(&o.run.join("particles.pvd"))?;
    let (time, file) = frames
        .iter()
        .min_by(|a, b| (a.0 - o.time).abs().total_cmp(&(b.0 - o.time).abs()))
        .expect("frames is not empty");
    let path = o.run.join(file);
    let vtk = Vtk::import(&path).map_err(|e| anyhow::anyhow!("{}: {e:?}", path.display()))?;
    let DataSet::UnstructuredGrid { pieces, .. } = vtk.data else {
        bail!("{} is not an unstructured grid", path.display());
    };
    let Some(Piece::Inline(piece)) = pieces.first() else {
        bail!("{} has no inline piece", path.display());
    };
    let array = |name: &str| -> Result<Vec<f64>> {
        piece
            .data
            .point
            .iter()
            .find_map(|a| match a {
                Attribute::DataArray(d) if d.name == name => d.data.cast_into::<f64>(),
                _ => None,
            })
            .with_context(|| format!("{} has no point array `{name}`", path.display()))
    };
    let kind = array("kind")?;
    let value = array(&o.field)?;
    let points: Vec<f64> = piece
        .points
        .cast_into::<f64>()
        .context("points are not numbers")?;
    let (mut x, mut y, mut v) = (Vec::new(), Vec::new(), Vec::new());
    for i in 0..kind.len() {
        let (px, py) = (points[3 * i], points[3 * i + 1]);
        let inside = o.x_range.is_none_or(|(a, b)| px >= a && px <= b);
        if kind[i] == 0.0 && inside {
            x.push(px);
            y.push(py);
            v.push(value[i]);
        }
    }
    if x.is_empty() {
        bail!("no fluid particle in the chosen range");
    }
    // Markers one particle size across, from the run's own scene.
    let text = std::fs::read_to_string(o.run.join("scene.toml"))
        .with_context(|| format!("reading {}", o.run.join("scene.toml").display()))?;
    let scene = mps_scene::Scene::from_toml(&text)
        .map_err(|e| anyhow::anyhow!("{}: {e}", o.run.join("scene.toml").display()))?;
    let l0 = scene.particles.size;
    let unit = if o.field == "pressure" { " [Pa]" } else { "" };
    field_panels(
        &o.out,
        &scene.name,
        &format!("{}{unit}", o.field),
        None,
        l0,
        &[FieldPanel {
            title: format!("{} at t = {time:.2} s, l0 = {l0} m", o.field),
            x,
            y,
            value: v,
        }],
    )?;
    println!("wrote {} (frame {file}, t = {time:.4} s)", o.out.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_of_part_zero_are_listed_in_order() {
        let dir = std::env::temp_dir().join(format!("xtask-render-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let pvd = dir.join("particles.pvd");
        std::fs::write(
            &pvd,
            "<VTKFile type=\"Collection\">\n<Collection>\n\
             <DataSet timestep=\"0.0\" group=\"\" part=\"0\" file=\"particles_000000.vtu\"/>\n\
             <DataSet timestep=\"0.0\" group=\"\" part=\"1\" file=\"walls_000000.vtu\"/>\n\
             <DataSet timestep=\"0.5\" group=\"\" part=\"0\" file=\"particles_000001.vtu\"/>\n\
             </Collection>\n</VTKFile>\n",
        )
        .unwrap();
        let f = frames(&pvd).unwrap();
        assert_eq!(
            f,
            vec![
                (0.0, "particles_000000.vtu".to_string()),
                (0.5, "particles_000001.vtu".to_string())
            ]
        );
        std::fs::write(&pvd, "<VTKFile/>").unwrap();
        assert!(frames(&pvd)
            .unwrap_err()
            .to_string()
            .contains("no particle frames"));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn options_are_checked() {
        let args = |s: &str| s.split_whitespace().map(String::from).collect::<Vec<_>>();
        let o = parse(&args("out/x --time 2.5 --x-range 1.0:1.5 --out a.svg")).unwrap();
        assert_eq!(o.x_range, Some((1.0, 1.5)));
        assert_eq!(o.field, "pressure");
        assert!(parse(&args("out/x --out a.svg")).is_err());
        assert!(parse(&args("out/x --time x --out a.svg")).is_err());
        assert!(parse(&args("out/x --time 1 --x-range 1 --out a.svg")).is_err());
    }
}
