//! Every config key docs/commands.md documents can be set, both by `--set` and in a
//! config file, to a value other than its default, and the resolved config holds it
//! (issue 44: three documented keys were refused as unknown while at their defaults). A
//! key added to the docs without working fails here.

use simoun_train::TrainConfig;
use std::path::Path;

/// Values for the keys whose default is no number or bool to step from (strings, lists,
/// tables, unset keys): a valid value other than the default, as a TOML literal.
const VALUES: &[(&str, &str)] = &[
    ("task", "\"reacher-easy\""),
    ("observation", "\"state\""),
    ("render_quality", "\"fast\""),
    ("driving.env_id", "\"highway-v0\""),
    ("drawer.texture", "\"fabric\""),
    ("drawer.texture_image", "\"table.png\""),
    ("drawer.camera", "\"topview\""),
    ("drawer.render", "\"fast\""),
    ("eval_textures", "[\"grid\", \"fabric\"]"),
    ("distraction.mode", "\"color-hard\""),
    ("distraction.videos", "\"clips\""),
    ("eval_modes", "[\"train\", \"video-hard\"]"),
    ("backend", "\"ndarray\""),
    ("on_nonfinite", "\"skip-update\""),
    ("agent.transition_target", "\"online\""),
    ("agent.transition_reduction", "\"mean\""),
    ("agent.contrastive_similarity", "\"dot\""),
    ("agent.contrastive_pairing", "\"augmented-views\""),
    ("agent.actor_state", "\"before-critic-step\""),
    ("agent.actor_head", "\"own\""),
    ("agent.augmentation", "\"shift\""),
    ("agent.rl_augmentation", "\"shift\""),
    ("agent.svea", "{ alpha = 0.25, beta = 0.75 }"),
    ("agent.curiosity", "\"icm\""),
    ("agent.curiosity_scale", "\"rms\""),
    ("agent.encoder.architecture", "\"stacked\""),
    ("agent.encoder.interaction_attention", "\"one-map\""),
    ("agent.encoder.motion_input", "\"optical-flow\""),
    ("agent.encoder.channels", "64"),
    ("agent.encoder.interaction", "\"gated-r1\""),
    ("agent.encoder.beta", "{ fixed = 0.5 }"),
    ("agent.encoder.interaction_key_dim", "16"),
    ("agent.encoder.interaction_positions", "{ pooled = 5 }"),
    ("agent.encoder.interaction_scale", "\"sqrt-d\""),
    ("agent.encoder.interaction_outer", "\"mean\""),
    ("agent.encoder.interaction_axis", "\"queries\""),
    ("agent.encoder.fusion", "\"bilinear\""),
    (
        "agent.encoder.conv",
        "{ implementation = \"burn\", direct_kernels = false }",
    ),
    ("algorithm", "\"spr\""),
    (
        "spr.priority_beta",
        "{ initial = 0.5, last = 0.9, start = 1000, end = 50000 }",
    ),
];

/// The keys of the config tables of docs/commands.md (the `### Config keys` section):
/// each row's first cell, `.x` after a key meaning the same table's `x`; each with its
/// documented default where the cell holds one TOML literal per key (`0.5, 3` for two
/// keys; what follows ` (` is a note).
fn documented_keys() -> Vec<(String, Option<toml::Value>)> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/commands.md");
    let text = std::fs::read_to_string(&path).unwrap();
    let start = text
        .find("### Config keys")
        .expect("the config keys section");
    let section = &text[start..];
    let end = section[4..].find("\n## ").map_or(section.len(), |i| i + 4);
    let mut keys = Vec::new();
    for line in section[..end].lines() {
        let mut cells = line.split(" | ");
        let Some(first) = cells.next().and_then(|c| c.strip_prefix("| `")) else {
            continue;
        };
        let default = cells.next().unwrap_or_default().replace('`', "");
        let default = default.split(" (").next().unwrap_or_default();
        let defaults: Vec<Option<toml::Value>> =
            default.split(", ").map(|d| try_parse(d.trim())).collect();
        let first = format!("`{first}");
        let names: Vec<&str> = first
            .split('`')
            .enumerate()
            .filter(|(i, _)| i % 2 == 1)
            .map(|(_, n)| n)
            .collect();
        let Some(head) = names.first() else { continue };
        let table = head.rsplit_once('.').map_or("", |(t, _)| t);
        for (i, name) in names.iter().enumerate() {
            let key = match name.strip_prefix('.') {
                Some(leaf) => format!("{table}.{leaf}"),
                None => name.to_string(),
            };
            let default = (defaults.len() == names.len())
                .then(|| defaults[i].clone())
                .flatten();
            keys.push((key, default));
        }
    }
    keys
}

/// The value at dotted `key` of a config's TOML tree.
fn lookup<'a>(tree: &'a toml::Value, key: &str) -> Option<&'a toml::Value> {
    key.split('.').try_fold(tree, |node, part| node.get(part))
}

/// A value for `key` other than its default `current`: from [`VALUES`], or the number one
/// step off, or the other bool.
fn new_value(key: &str, current: Option<&toml::Value>) -> Option<String> {
    if let Some((_, v)) = VALUES.iter().find(|(k, _)| *k == key) {
        return Some(v.to_string());
    }
    match current? {
        toml::Value::Integer(n) => Some((n + 1).to_string()),
        toml::Value::Float(f) if *f == 0.0 => Some("0.25".into()),
        toml::Value::Float(f) => Some(format!("{:?}", f * 0.5)),
        toml::Value::Boolean(b) => Some((!b).to_string()),
        _ => None,
    }
}

/// Sets dotted `key` to `value` in a TOML tree, making the tables on the way.
fn set(tree: &mut toml::Value, key: &str, value: toml::Value) {
    let parts: Vec<&str> = key.split('.').collect();
    let mut node = tree;
    for part in &parts[..parts.len() - 1] {
        let table = node.as_table_mut().unwrap();
        node = table
            .entry(part.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
    }
    node.as_table_mut()
        .unwrap()
        .insert(parts[parts.len() - 1].to_string(), value);
}

/// Whether two TOML values are the same setting: numbers by value (an integer literal
/// for a float key, an f32 key's rounding), tables and arrays element by element.
fn same(a: &toml::Value, b: &toml::Value) -> bool {
    use toml::Value::{Array, Float, Integer, Table};
    let number = |v: &toml::Value| match v {
        Integer(n) => Some(*n as f64),
        Float(f) => Some(*f),
        _ => None,
    };
    match (a, b) {
        (Table(x), Table(y)) => {
            x.len() == y.len() && x.iter().all(|(k, v)| y.get(k).is_some_and(|w| same(v, w)))
        }
        (Array(x), Array(y)) => x.len() == y.len() && x.iter().zip(y).all(|(v, w)| same(v, w)),
        _ => match (number(a), number(b)) {
            (Some(x), Some(y)) => (x - y).abs() <= 1e-6 * x.abs().max(y.abs()),
            _ => a == b,
        },
    }
}

fn try_parse(literal: &str) -> Option<toml::Value> {
    toml::from_str::<toml::Table>(&format!("v = {literal}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
}

fn parse(literal: &str) -> toml::Value {
    try_parse(literal).unwrap_or_else(|| panic!("`{literal}` is no TOML literal"))
}

#[test]
fn every_documented_key_is_settable_by_set_and_in_a_file() {
    let keys = documented_keys();
    assert!(keys.len() > 100, "read the key tables: {keys:?}");
    let base = TrainConfig::for_task("cartpole-swingup").unwrap();
    let base_tree = toml::Value::try_from(&base).unwrap();
    let dir = std::env::temp_dir().join(format!("simoun-documented-keys-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut failures = Vec::new();
    for (key, documented) in &keys {
        // A key left out of the config at its default has the documented default.
        let current = lookup(&base_tree, key).or(documented.as_ref());
        let Some(literal) = new_value(key, current) else {
            failures.push(format!("{key}: no test value (add one to VALUES)"));
            continue;
        };
        let want = parse(&literal);
        if current.is_some_and(|c| same(c, &want)) {
            failures.push(format!("{key}: the test value {literal} is the default"));
            continue;
        }
        // By --set.
        match base.clone().with_overrides(&[format!("{key}={literal}")]) {
            Ok(c) => {
                let tree = toml::Value::try_from(&c).unwrap();
                if !lookup(&tree, key).is_some_and(|v| same(v, &want)) {
                    failures.push(format!("--set {key}={literal}: not in the resolved config"));
                }
            }
            Err(e) => failures.push(format!("--set {key}={literal}: {e}")),
        }
        // In a config file.
        let mut tree = base_tree.clone();
        set(&mut tree, key, want.clone());
        let file = dir.join("config.toml");
        std::fs::write(&file, toml::to_string(&tree).unwrap()).unwrap();
        match TrainConfig::from_file(&file) {
            Ok(c) => {
                let tree = toml::Value::try_from(&c).unwrap();
                if !lookup(&tree, key).is_some_and(|v| same(v, &want)) {
                    failures.push(format!(
                        "file {key} = {literal}: not in the resolved config"
                    ));
                }
            }
            Err(e) => failures.push(format!("file {key} = {literal}: {e}")),
        }
    }
    std::fs::remove_dir_all(&dir).ok();
    assert!(
        failures.is_empty(),
        "{} of {} keys:\n{}",
        failures.len(),
        keys.len(),
        failures.join("\n")
    );
}
