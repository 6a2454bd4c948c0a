//! Parameter files: the shipped presets load; bad files are refused with a message that
//! names the file, the field and the problem.

use crate::common::joints;
use rpp_control::model::params::PHYSICAL_PRESET_YAML;
use rpp_control::model::ModelParams;

fn refuse(edit: impl Fn(&str) -> String, field: &str, problem: &str) {
    let text = edit(PHYSICAL_PRESET_YAML);
    let err = ModelParams::from_yaml_str(&text, "bad.yaml").expect_err("must be refused");
    let msg = err.to_string();
    assert!(msg.contains("bad.yaml"), "names the file: {msg}");
    assert!(msg.contains(field), "names `{field}`: {msg}");
    assert!(msg.contains(problem), "says `{problem}`: {msg}");
}

#[test]
fn presets_load_and_validate() {
    for name in ["physical", "paper"] {
        let p = ModelParams::preset(name).unwrap();
        assert_eq!(p.name, name);
        assert_eq!(p.joint_names(), joints());
    }
    assert!(ModelParams::preset("nope").unwrap_err().to_string().contains("nope"));
}

#[test]
fn negative_mass_is_refused() {
    refuse(
        |t| t.replacen("mass_kg: 2.0", "mass_kg: -2.0", 1),
        "links[2].mass_kg",
        "mass must be > 0",
    );
}

#[test]
fn nan_is_refused() {
    refuse(
        |t| t.replacen("gravity_m_s2: 9.81", "gravity_m_s2: .nan", 1),
        "gravity_m_s2",
        "finite",
    );
}

#[test]
fn non_positive_definite_inertia_is_refused() {
    refuse(
        |t| t.replacen("[0.015, 0.015, 0.02]", "[0.015, 0.0, 0.02]", 1),
        "links[1].inertia_kg_m2",
        "positive definite",
    );
    refuse(
        |t| t.replacen("[0.015, 0.015, 0.02]", "[0.001, 0.001, 0.02]", 1),
        "links[1].inertia_kg_m2",
        "triangle",
    );
}

#[test]
fn lower_limit_above_upper_is_refused() {
    refuse(
        |t| t.replacen("position_min: 0.25", "position_min: 1.5", 1),
        "joints[2].position_min",
        "not below upper",
    );
}

#[test]
fn missing_field_and_wrong_type_are_refused() {
    refuse(
        |t| t.replacen("base_height_m: 0.5\n", "", 1),
        "base_height_m",
        "missing field",
    );
    refuse(
        |t| t.replacen("velocity_max: 3.0", "velocity_max: fast", 1),
        "velocity_max",
        "invalid type",
    );
    refuse(
        |t| t.replacen("gravity_m_s2: 9.81", "gravity_m_s2: 9.81\ngravity: 3", 1),
        "gravity",
        "unknown field",
    );
}

#[test]
fn missing_file_names_the_path() {
    let e = ModelParams::load("/nonexistent/params.yaml").unwrap_err().to_string();
    assert!(e.contains("/nonexistent/params.yaml"), "{e}");
}
