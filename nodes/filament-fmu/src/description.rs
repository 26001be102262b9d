//! The FMU's variables and its `modelDescription.xml`, generated from the filament component's
//! own [`ModelDescription`] (its ports and diagnostics): the FMU describes exactly what the
//! native node does.
//!
//! Value references: 0 is `time`; then one Float64 array per port, in the component's order
//! (a Vec3 port of n elements is 3n values x₀ y₀ z₀ x₁ …; a Marker port is 4n: x y z w); then
//! one Float64 scalar output per diagnostic, named `diagnostics.<name>`; then, for filaments
//! coupled to a fluid, the Float64 output `structure-velocities` (3 values a marker) and the
//! Boolean parameter `iterated` (docs/fmi.md, "Implicit coupling").

use filament_node::component::FilamentComponent;
use interfaces::coupling::Scheme;
use interfaces::lifecycle::{Causality, Component, ModelDescription};
use interfaces::ports::ElementType;
use interfaces::scene::Scene;
use interfaces::thickness::Thickness;
use sha2::{Digest, Sha256};

/// The FMU's `modelIdentifier`: the binary is `binaries/x86_64-linux/filament_fmu.so`.
pub const MODEL_IDENTIFIER: &str = "filament_fmu";
/// The scene inside the FMU, under `resources/`.
pub const SCENE_FILE: &str = "scene.toml";
/// The diagnostics' prefix in the variables' names.
pub const DIAGNOSTIC_PREFIX: &str = "diagnostics.";
/// The structure's velocity at each marker: what no slip asks of the fluid there.
pub const STRUCTURE_VELOCITIES: &str = "structure-velocities";
/// The Boolean parameter a host that iterates the steps sets to true.
pub const ITERATED: &str = "iterated";

/// What a value reference stands for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Slot {
    Time,
    /// A port of the component (its index in the description's ports).
    Port(usize),
    /// A diagnostic (its index in the description's diagnostics).
    Diagnostic(usize),
    /// `structure-velocities`: x + τ F of the last step, for the marker velocities x given
    /// and the forces F sent (τ the forcing's time scale).
    StructureVelocities,
    /// `iterated`, the one Boolean variable.
    Iterated,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Variable {
    pub name: String,
    pub value_reference: u32,
    pub slot: Slot,
    pub causality: Causality,
    /// Values held: 1 for a scalar, the array's length otherwise.
    pub values: usize,
    /// Whether it is an array (with a `<Dimension>`).
    pub array: bool,
    pub description: String,
}

/// The scene as the FMU runs it, and the variables it exposes.
#[derive(Debug, Clone)]
pub struct Layout {
    pub scene: Scene,
    /// The scene's text as stored in `resources/` (the instantiation token is its hash).
    pub scene_text: String,
    pub description: ModelDescription,
    pub variables: Vec<Variable>,
    pub token: String,
}

/// Values per element of a port's type.
pub fn values_per_element(e: ElementType) -> usize {
    match e {
        ElementType::Vec3 => 3,
        ElementType::Marker => 4,
    }
}

impl Layout {
    /// The FMU of the filaments of `scene_text`. Refused, naming the field: a scene without
    /// filaments, and the `nominal` thickness rule, whose slip is computed inside the native
    /// node's own implicit iteration (an FMU's host iterates through Get/SetFMUState and knows
    /// nothing of it). The FMU steps under explicit coupling: one DoStep is one coupled step
    /// of the filaments for the marker velocities given; a host that iterates a step takes it
    /// again from the FMU state of its start.
    pub fn new(scene_text: &str) -> Result<Layout, String> {
        let mut scene = Scene::from_toml(scene_text).map_err(|e| format!("the scene: {e}"))?;
        let Some(fs) = &scene.filaments else {
            return Err("the scene has no [filaments] section: nothing to export".into());
        };
        if fs.thickness == Thickness::Nominal {
            return Err(
                "filaments.thickness = \"nominal\": its slip lives in the filament node's own \
                 implicit iteration, which an FMU host cannot drive; export a \"grid\" scene"
                    .into(),
            );
        }
        scene.coupling.scheme = Scheme::Explicit;
        let component = FilamentComponent::new(&scene).map_err(|e| e.to_string())?;
        let description = component.model_description();
        let mut variables = vec![Variable {
            name: "time".into(),
            value_reference: 0,
            slot: Slot::Time,
            causality: Causality::Parameter,
            values: 1,
            array: false,
            description: "simulated time".into(),
        }];
        for (i, p) in description.ports.iter().enumerate() {
            let per = values_per_element(p.element);
            let layout = match p.element {
                ElementType::Vec3 => "x y z",
                ElementType::Marker => "x y z w",
            };
            variables.push(Variable {
                name: p.name.clone(),
                value_reference: variables.len() as u32,
                slot: Slot::Port(i),
                causality: p.causality,
                values: per * p.count,
                array: true,
                description: format!(
                    "port {} ({} elements of {layout}, one after another; {})",
                    p.name, p.count, p.units
                ),
            });
        }
        for (i, d) in description.diagnostics.iter().enumerate() {
            variables.push(Variable {
                name: format!("{DIAGNOSTIC_PREFIX}{d}"),
                value_reference: variables.len() as u32,
                slot: Slot::Diagnostic(i),
                causality: Causality::Output,
                values: 1,
                array: false,
                description: format!("the diagnostic {d} of the last step"),
            });
        }
        if let Some(m) = description
            .ports
            .iter()
            .find(|p| p.name == interfaces::ports::names::MARKER_VELOCITIES)
        {
            variables.push(Variable {
                name: STRUCTURE_VELOCITIES.into(),
                value_reference: variables.len() as u32,
                slot: Slot::StructureVelocities,
                causality: Causality::Output,
                values: 3 * m.count,
                array: true,
                description: format!(
                    "the structure's velocity at each of the {} markers of the step's start \
                     (x y z, one after another; {}): the marker velocities given plus the \
                     forcing's time scale times the forces sent, what no slip asks of the fluid",
                    m.count, m.units
                ),
            });
            variables.push(Variable {
                name: ITERATED.into(),
                value_reference: variables.len() as u32,
                slot: Slot::Iterated,
                causality: Causality::Parameter,
                values: 1,
                array: false,
                description: "true: each DoStep is one iteration of an implicit coupling that \
                              the host iterates (the cross-sections forced by the rigid part of \
                              the marker velocities, with the implicit scheme's forcing gain); \
                              false: explicit coupling"
                    .into(),
            });
        }
        let token = token(scene_text);
        Ok(Layout {
            scene,
            scene_text: scene_text.into(),
            description,
            variables,
            token,
        })
    }

    /// The Float64 variable of `value_reference`.
    pub fn variable(&self, value_reference: u32) -> Option<&Variable> {
        self.variables
            .get(value_reference as usize)
            .filter(|v| v.slot != Slot::Iterated)
    }

    /// The `modelDescription.xml` of the FMU.
    pub fn model_description_xml(&self) -> String {
        let run = &self.scene.run;
        let mut x = String::new();
        x.push_str("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
        x.push_str(&format!(
            "<fmiModelDescription fmiVersion=\"3.0\" modelName=\"{}\" instantiationToken=\"{}\" \
             description=\"{}\" generationTool=\"cosim fmu export {}\" \
             variableNamingConvention=\"flat\">\n",
            escape(&run.name),
            self.token,
            escape(&format!(
                "{} — the filaments of scene {}, one explicit coupled step per DoStep (one implicit \
                 iteration with iterated = true)",
                self.description.model, run.name
            )),
            env!("CARGO_PKG_VERSION"),
        ));
        x.push_str(&format!(
            "  <CoSimulation modelIdentifier=\"{MODEL_IDENTIFIER}\" \
             canGetAndSetFMUState=\"true\" canSerializeFMUState=\"true\" \
             canHandleVariableCommunicationStepSize=\"false\" fixedInternalStepSize=\"{}\" \
             hasEventMode=\"false\" providesIntermediateUpdate=\"false\" \
             mightReturnEarlyFromDoStep=\"false\" canReturnEarlyAfterIntermediateUpdate=\"false\" \
             canBeInstantiatedOnlyOncePerProcess=\"false\" needsExecutionTool=\"false\" \
             providesDirectionalDerivatives=\"false\" providesAdjointDerivatives=\"false\" \
             maxOutputDerivativeOrder=\"0\"/>\n",
            run.dt
        ));
        x.push_str("  <LogCategories>\n");
        x.push_str(
            "    <Category name=\"logStatusError\" description=\"why a call returned Error or \
             Fatal\"/>\n",
        );
        x.push_str("  </LogCategories>\n");
        x.push_str(&format!(
            "  <DefaultExperiment startTime=\"0\" stopTime=\"{}\" stepSize=\"{}\"/>\n",
            run.steps as f64 * run.dt,
            run.dt
        ));
        x.push_str("  <ModelVariables>\n");
        for v in &self.variables {
            if v.slot == Slot::Iterated {
                x.push_str(&format!(
                    "    <Boolean name=\"{}\" valueReference=\"{}\" causality=\"parameter\" \
                     variability=\"fixed\" start=\"false\" description=\"{}\"/>\n",
                    escape(&v.name),
                    v.value_reference,
                    escape(&v.description)
                ));
                continue;
            }
            let (causality, extra) = match (v.slot, v.causality) {
                (Slot::Time, _) => ("independent", String::new()),
                // Every element's start (FMI 3.0: an array's start lists them all).
                (_, Causality::Input) => (
                    "input",
                    format!(" start=\"{}\"", vec!["0"; v.values].join(" ")),
                ),
                _ => ("output", String::new()),
            };
            let head = format!(
                "    <Float64 name=\"{}\" valueReference=\"{}\" causality=\"{causality}\" \
                 variability=\"continuous\" description=\"{}\"{extra}",
                escape(&v.name),
                v.value_reference,
                escape(&v.description)
            );
            if v.array {
                x.push_str(&format!(
                    "{head}>\n      <Dimension start=\"{}\"/>\n    </Float64>\n",
                    v.values
                ));
            } else {
                x.push_str(&format!("{head}/>\n"));
            }
        }
        x.push_str("  </ModelVariables>\n  <ModelStructure>\n");
        let outputs = self
            .variables
            .iter()
            .filter(|v| v.slot != Slot::Time && v.causality == Causality::Output);
        for v in outputs.clone() {
            x.push_str(&format!(
                "    <Output valueReference=\"{}\" dependencies=\"\"/>\n",
                v.value_reference
            ));
        }
        for v in outputs {
            x.push_str(&format!(
                "    <InitialUnknown valueReference=\"{}\" dependencies=\"\"/>\n",
                v.value_reference
            ));
        }
        x.push_str("  </ModelStructure>\n</fmiModelDescription>\n");
        x
    }
}

/// The instantiation token: the SHA-256 of the scene's text and this crate's version, as a
/// GUID-shaped string, so an FMU whose binary or scene was swapped is refused at instantiation.
pub fn token(scene_text: &str) -> String {
    let mut h = Sha256::new();
    h.update(env!("CARGO_PKG_VERSION").as_bytes());
    h.update([0]);
    h.update(scene_text.as_bytes());
    let d: String = h.finalize()[..16]
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    format!(
        "{{{}-{}-{}-{}-{}}}",
        &d[0..8],
        &d[8..12],
        &d[12..16],
        &d[16..20],
        &d[20..32]
    )
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    pub(crate) const SCENE: &str = include_str!("../../../scenes/quickstart.toml");

    #[test]
    fn the_variables_are_the_components_ports_and_diagnostics_in_order() {
        let l = Layout::new(SCENE).unwrap();
        let scene = Scene::from_toml(SCENE).unwrap();
        let m = scene.marker_count();
        let n = scene.filament_count() * scene.filaments.as_ref().unwrap().nodes;
        let by_name = |name: &str| l.variables.iter().find(|v| v.name == name).unwrap();
        assert_eq!(by_name("marker-velocities").values, 3 * m);
        assert_eq!(by_name("marker-velocities").causality, Causality::Input);
        assert_eq!(by_name("marker-forces").values, 3 * m);
        assert_eq!(by_name("markers").values, 4 * m);
        assert_eq!(by_name("nodes").values, 3 * n);
        assert_eq!(by_name(STRUCTURE_VELOCITIES).values, 3 * m);
        assert_eq!(by_name(STRUCTURE_VELOCITIES).causality, Causality::Output);
        assert_eq!(by_name(ITERATED).slot, Slot::Iterated);
        assert!(l.variable(by_name(ITERATED).value_reference).is_none());
        assert!(l
            .model_description_xml()
            .contains("<Boolean name=\"iterated\""));
        for (k, v) in l.variables.iter().enumerate() {
            assert_eq!(v.value_reference as usize, k);
        }
        let diagnostics: Vec<_> = l
            .variables
            .iter()
            .filter_map(|v| v.name.strip_prefix(DIAGNOSTIC_PREFIX))
            .collect();
        assert_eq!(diagnostics, l.description.diagnostics);
        assert_eq!(l.scene.coupling.scheme, Scheme::Explicit);
    }

    #[test]
    fn the_xml_lists_every_variable_once_and_every_output_in_the_structure() {
        let l = Layout::new(SCENE).unwrap();
        let x = l.model_description_xml();
        for v in &l.variables {
            let tag = format!(
                "name=\"{}\" valueReference=\"{}\"",
                v.name, v.value_reference
            );
            assert_eq!(x.matches(&tag).count(), 1, "{tag}");
            let out = format!(
                "<Output valueReference=\"{}\" dependencies=\"\"/>",
                v.value_reference
            );
            let listed = v.causality == Causality::Output && v.slot != Slot::Time;
            assert_eq!(x.matches(&out).count(), usize::from(listed), "{out}");
        }
        assert!(x.contains("name=\"time\" valueReference=\"0\" causality=\"independent\""));
        let u = l
            .variables
            .iter()
            .find(|v| v.name == "marker-velocities")
            .unwrap();
        let zeros = vec!["0"; u.values].join(" ");
        assert!(x.contains(&format!(
            "name=\"marker-velocities\" valueReference=\"{}\" causality=\"input\"",
            u.value_reference
        )));
        assert!(x.contains(&format!("start=\"{zeros}\">")));
        assert!(x.contains(&format!("instantiationToken=\"{}\"", l.token)));
        assert!(x.contains(&format!("fixedInternalStepSize=\"{}\"", l.scene.run.dt)));
    }

    #[test]
    fn the_token_changes_with_the_scene_and_is_shaped_as_a_guid() {
        let (a, b) = (token("a"), token("b"));
        assert_ne!(a, b);
        assert_eq!(a, token("a"));
        assert_eq!(a.len(), 38);
        assert_eq!(a.matches('-').count(), 4);
    }

    #[test]
    fn a_nominal_scene_and_a_scene_without_filaments_are_refused_by_name() {
        let nominal = SCENE
            .replace("[filaments]", "[filaments]\nthickness = \"nominal\"")
            .replace("ghost_radius = 1.0", "ghost_radius = 0.5")
            .replace("diameter = 0.125", "diameter = 0.0625");
        let e = Layout::new(&nominal).unwrap_err();
        assert!(e.contains("filaments.thickness = \"nominal\""), "{e}");
        let start = SCENE.find("[filaments]").unwrap();
        let e = Layout::new(&SCENE[..start]).unwrap_err();
        assert!(e.contains("no [filaments]"), "{e}");
    }

    #[test]
    fn names_are_escaped_for_xml() {
        assert_eq!(escape("a<b & \"c\">"), "a&lt;b &amp; &quot;c&quot;&gt;");
    }
}
