//! Changes a program makes to a scene's text before it is read: keys set from the command
//! line (`mps run scene.toml --set particles.size=0.005`, so that a sweep needs no copied
//! scenes) and walls whose vertices come from a CSV file (`points_file`, the bed of a
//! user's own beach). The files are read by the caller: this crate does no I/O.

use crate::error::{steps, Step};
use crate::SceneError;

/// The scene `text` with each `KEY=VALUE` of `sets` applied in order, as TOML text.
///
/// `KEY` is a dotted path as errors name it (`model.preset`, `probe[2].x`,
/// `wall[0].points[1]`); a table on the way that does not exist is created, an array
/// index must exist. `VALUE` is a TOML value (`0.005`, `[1.0, 2.0]`, `"mirror"`); a word
/// that is no TOML value is taken as a string (`model.walls=mirror`). The scene is then
/// checked as a file would be, with errors naming the key.
///
/// The text returned is the scene's canonical TOML (its comments gone) headed by a
/// comment listing the settings, so that the run's `scene.toml` says how it was made.
pub fn set_keys(text: &str, sets: &[String]) -> Result<String, SceneError> {
    if sets.is_empty() {
        return Ok(text.to_string());
    }
    let mut root: toml::Table = crate::Scene::from_toml(text).and_then(|_| {
        text.parse()
            .map_err(|e: toml::de::Error| SceneError::at("", e.to_string()))
    })?;
    for set in sets {
        let (key, value) = set
            .split_once('=')
            .ok_or_else(|| SceneError::at("", format!("--set `{set}`: expected KEY=VALUE")))?;
        let key = key.trim();
        let path = steps(key);
        if path.is_empty() {
            return Err(SceneError::at(
                "",
                format!("--set `{set}`: the key is empty"),
            ));
        }
        set_at(&mut root, key, &path, parse_value(value.trim()))?;
    }
    let header: String = sets.iter().map(|s| format!("# --set {s}\n")).collect();
    Ok(format!("{header}{root}"))
}

/// The scene `text` with every wall's `points_file` (a CSV file of the bed's vertices,
/// `x, z` in metres, one per row; an optional header; `#` comments) read by `read` (given
/// the file's name as the scene writes it) and written into the wall as its `points`, so
/// that the scene that runs, and every checkpoint of it, holds its whole geometry. A wall
/// with both `points` and `points_file` is an error, and so is a row that is not two
/// finite numbers, naming the file and its line. A scene without files is returned as it
/// is; otherwise the canonical TOML, headed by a comment naming the files.
pub fn inline_point_files(
    text: &str,
    read: impl Fn(&str) -> Result<String, String>,
) -> Result<String, SceneError> {
    let mut root: toml::Table = match text.parse() {
        Ok(t) => t,
        // The scene's own parser gives the located error.
        Err(_) => return crate::Scene::from_toml(text).map(|_| text.to_string()),
    };
    let Some(toml::Value::Array(walls)) = root.get_mut("wall") else {
        return Ok(text.to_string());
    };
    let mut header = String::new();
    for (k, wall) in walls.iter_mut().enumerate() {
        let Some(table) = wall.as_table_mut() else {
            continue;
        };
        let Some(file) = table.remove("points_file") else {
            continue;
        };
        let key = format!("wall[{k}].points_file");
        let Some(name) = file.as_str() else {
            return Err(SceneError::at(key, "must be a file name (a string)").locate_in(text));
        };
        if table.contains_key("points") {
            return Err(
                SceneError::at(key, "a wall takes `points` or `points_file`, not both")
                    .locate_in(text),
            );
        }
        let csv =
            read(name).map_err(|e| SceneError::at(&key, format!("{name}: {e}")).locate_in(text))?;
        let points = parse_points_csv(&csv).map_err(|(line, e)| {
            SceneError::at(&key, format!("{name}, line {line}: {e}")).locate_in(text)
        })?;
        header.push_str(&format!(
            "# wall[{k}].points read from {name} ({} points)\n",
            points.len()
        ));
        table.insert(
            "points".into(),
            toml::Value::Array(
                points
                    .iter()
                    .map(|p| toml::Value::Array(vec![p[0].into(), p[1].into()]))
                    .collect(),
            ),
        );
    }
    if header.is_empty() {
        return Ok(text.to_string());
    }
    Ok(format!("{header}{root}"))
}

/// The vertices of a CSV polyline: two numbers a row (x, z), `#` comments and blank lines
/// skipped, a first row that is not numbers taken as a header; at least two points.
/// Errors give the 1-based line.
pub fn parse_points_csv(text: &str) -> Result<Vec<[f64; 2]>, (usize, String)> {
    let mut points = Vec::new();
    let mut seen_row = false;
    for (k, raw) in text.lines().enumerate() {
        let line = raw.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        let numbers: Vec<Option<f64>> = fields.iter().map(|f| f.parse().ok()).collect();
        if !seen_row && numbers.iter().all(Option::is_none) {
            seen_row = true; // a header
            continue;
        }
        seen_row = true;
        if fields.len() != 2 {
            return Err((
                k + 1,
                format!("expected 2 columns (x, z), got {}", fields.len()),
            ));
        }
        let mut p = [0.0; 2];
        for c in 0..2 {
            p[c] = match numbers[c] {
                Some(v) if v.is_finite() => v,
                Some(v) => return Err((k + 1, format!("`{}` is not finite ({v})", fields[c]))),
                None => return Err((k + 1, format!("`{}` is not a number", fields[c]))),
            };
        }
        points.push(p);
    }
    if points.len() < 2 {
        return Err((
            text.lines().count().max(1),
            format!("a polyline needs at least 2 points, got {}", points.len()),
        ));
    }
    Ok(points)
}

/// A TOML value, or the text as a string when it is none.
fn parse_value(text: &str) -> toml::Value {
    format!("v = {text}")
        .parse::<toml::Table>()
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(text.to_string()))
}

fn set_at(
    root: &mut toml::Table,
    key: &str,
    path: &[Step<'_>],
    value: toml::Value,
) -> Result<(), SceneError> {
    let fail = |message: String| SceneError::at(key, format!("--set: {message}"));
    let Step::Key(first) = path[0] else {
        return Err(fail("a key starts with a name".into()));
    };
    let mut here = root
        .entry(first.to_string())
        .or_insert_with(|| toml::Value::Table(toml::Table::new()));
    let mut name = first.to_string();
    for step in &path[1..] {
        here = match (step, here) {
            (Step::Key(k), toml::Value::Table(t)) => {
                name = format!("{name}.{k}");
                t.entry(k.to_string())
                    .or_insert_with(|| toml::Value::Table(toml::Table::new()))
            }
            (Step::Index(i), toml::Value::Array(a)) => {
                let len = a.len();
                name = format!("{name}[{i}]");
                a.get_mut(*i)
                    .ok_or_else(|| fail(format!("`{name}` does not exist: the scene has {len}")))?
            }
            (Step::Key(k), _) => {
                return Err(fail(format!("`{name}` is not a table, so it has no `{k}`")))
            }
            (Step::Index(i), _) => {
                return Err(fail(format!(
                    "`{name}` is not an array, so it has no [{i}]"
                )))
            }
        };
    }
    *here = value;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const SCENE: &str = include_str!("../../../validation/scenes/hydrostatic.toml");

    fn set(sets: &[&str]) -> Result<crate::Simulation, SceneError> {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        crate::load(&set_keys(SCENE, &sets)?)
    }

    #[test]
    fn set_changes_values_in_tables_and_arrays_of_tables() {
        let sim = set(&[
            "particles.size=0.02",
            "model.walls=fixed_particles",
            "probe[0].point=[0.1, 0.05]",
        ])
        .unwrap();
        assert_eq!(sim.params.particle_size, 0.02);
        assert_eq!(
            sim.scene.model.walls,
            crate::format::WallTreatment::FixedParticles
        );
        match &sim.scene.probes[0] {
            crate::format::ProbeSpec::Pressure { point, .. } => assert_eq!(*point, [0.1, 0.05]),
            other => panic!("{other:?}"),
        }
        // The same scene without settings is the file itself.
        assert_eq!(set_keys(SCENE, &[]).unwrap(), SCENE);
        // The text says how it was made.
        assert!(set_keys(SCENE, &["particles.size=0.02".into()])
            .unwrap()
            .starts_with("# --set particles.size=0.02\n"));
    }

    #[test]
    fn a_wall_may_read_its_points_from_a_csv_file() {
        let scene = SCENE.replace(
            "points = [[0.0, 0.44], [0.0, 0.0], [0.4, 0.0], [0.4, 0.44]]",
            "points_file = \"tank.csv\"",
        );
        assert_ne!(scene, SCENE);
        let csv = "x [m], z [m]\n# the tank\n0.0, 0.44\n0.0, 0.0\n\n0.4, 0.0 # the far corner\n0.4, 0.44\n";
        let read = |name: &str| match name {
            "tank.csv" => Ok(csv.to_string()),
            other => Err(format!("no file {other}")),
        };
        let text = inline_point_files(&scene, read).unwrap();
        assert!(
            text.starts_with("# wall[0].points read from tank.csv (4 points)"),
            "{text}"
        );
        let from_file = crate::load(&text).unwrap();
        let inline = crate::load(SCENE).unwrap();
        assert_eq!(from_file.scene.walls, inline.scene.walls);
        assert_eq!(
            from_file.state.particles.position,
            inline.state.particles.position
        );
        // A scene without files is unchanged.
        assert_eq!(inline_point_files(SCENE, read).unwrap(), SCENE);
        // Errors name the key, the file and its line.
        let bad = |csv: &'static str| {
            inline_point_files(&scene, move |_: &str| Ok(csv.to_string())).unwrap_err()
        };
        let e = bad("0.0, 0.44\n0.0, oops\n");
        assert_eq!(e.key, "wall[0].points_file");
        assert!(
            e.message.contains("tank.csv, line 2") && e.message.contains("oops"),
            "{}",
            e.message
        );
        assert!(e.location.is_some());
        assert!(bad("0.0, 0.44, 1.0\n0.0, 0.0\n")
            .message
            .contains("line 1: expected 2 columns"));
        assert!(bad("0.0, 0.44\n").message.contains("at least 2 points"));
        assert!(bad("0.0, inf\n1.0, 0.0\n").message.contains("not finite"));
        let e = inline_point_files(&scene, |name: &str| Err(format!("cannot read {name}")))
            .unwrap_err();
        assert!(e.message.contains("cannot read tank.csv"), "{}", e.message);
        let both = scene.replace(
            "points_file",
            "points = [[0.0, 0.0], [1.0, 0.0]]\npoints_file",
        );
        let e = inline_point_files(&both, read).unwrap_err();
        assert!(e.message.contains("not both"), "{}", e.message);
    }

    #[test]
    fn set_errors_name_the_key() {
        let e = set(&["particles.size=-1"]).unwrap_err();
        assert_eq!(e.key, "particles.size");
        let e = set(&["particles.sise=0.01"]).unwrap_err();
        assert!(e.to_string().contains("sise"), "{e}");
        let e = set(&["probe[3].x=1"]).unwrap_err();
        assert_eq!(e.key, "probe[3].x");
        assert!(e.message.contains("the scene has 1"), "{}", e.message);
        let e = set(&["name.first=1"]).unwrap_err();
        assert!(e.message.contains("not a table"), "{}", e.message);
        let e = set(&["particles.size"]).unwrap_err();
        assert!(e.message.contains("KEY=VALUE"), "{}", e.message);
    }
}
