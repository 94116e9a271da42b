//! Scene keys set from the command line (`mps run scene.toml --set particles.size=0.005`),
//! so that a sweep needs no copied scenes.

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
