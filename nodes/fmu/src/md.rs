//! The parts of an FMI 3.0 `modelDescription.xml` a host needs: the version, the token, the
//! Co-Simulation element (model identifier, state capabilities) and the variables (type,
//! value reference, causality, dimensions, start). Everything else is ignored. An FMU for
//! FMI 2.0 or for Model Exchange only is refused by name.

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Causality {
    Input,
    Output,
    Parameter,
    StructuralParameter,
    CalculatedParameter,
    Local,
    Independent,
}

/// One dimension of an array variable: a fixed length, or the value of a structural parameter.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dimension {
    Start(u64),
    Reference(u32),
}

#[derive(Debug, Clone, PartialEq)]
pub struct Variable {
    pub name: String,
    /// The element name: Float64, UInt64, Boolean, ...
    pub kind: String,
    pub value_reference: u32,
    pub causality: Causality,
    pub dimensions: Vec<Dimension>,
    pub start: Option<String>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct ModelDescription {
    pub model_name: String,
    pub token: String,
    pub model_identifier: String,
    pub can_get_and_set_state: bool,
    pub can_serialize_state: bool,
    pub can_handle_variable_step: bool,
    pub fixed_step: Option<f64>,
    pub variables: Vec<Variable>,
}

fn flag(e: roxmltree::Node, name: &str) -> bool {
    e.attribute(name) == Some("true")
}

impl ModelDescription {
    pub fn parse(xml: &str) -> Result<ModelDescription, String> {
        let doc = roxmltree::Document::parse(xml).map_err(|e| format!("not XML: {e}"))?;
        let root = doc.root_element();
        if root.tag_name().name() != "fmiModelDescription" {
            return Err(format!(
                "the root element is <{}>, not <fmiModelDescription>",
                root.tag_name().name()
            ));
        }
        let version = root.attribute("fmiVersion").unwrap_or("");
        if !version.starts_with("3.") {
            return Err(format!(
                "fmiVersion = \"{version}\": an FMI 3.0 FMU is needed (FMI 2.0 FMUs are not \
                 hosted)"
            ));
        }
        let child = |name: &str| root.children().find(|c| c.has_tag_name(name));
        let Some(cs) = child("CoSimulation") else {
            let kinds: Vec<&str> = ["ModelExchange", "ScheduledExecution"]
                .into_iter()
                .filter(|k| child(k).is_some())
                .collect();
            return Err(format!(
                "no <CoSimulation> element (the FMU is for {}): a Co-Simulation FMU is needed",
                if kinds.is_empty() {
                    "no interface".to_string()
                } else {
                    kinds.join(" and ")
                }
            ));
        };
        let model_identifier = cs
            .attribute("modelIdentifier")
            .ok_or("<CoSimulation> has no modelIdentifier")?
            .to_string();
        let token = root
            .attribute("instantiationToken")
            .ok_or("<fmiModelDescription> has no instantiationToken")?
            .to_string();
        let mut variables = vec![];
        if let Some(vars) = child("ModelVariables") {
            for v in vars.children().filter(|c| c.is_element()) {
                let name = v
                    .attribute("name")
                    .ok_or_else(|| format!("a <{}> variable has no name", v.tag_name().name()))?;
                let vr = v
                    .attribute("valueReference")
                    .and_then(|r| r.parse().ok())
                    .ok_or_else(|| format!("variable {name}: no valid valueReference"))?;
                let causality = match v.attribute("causality").unwrap_or("local") {
                    "input" => Causality::Input,
                    "output" => Causality::Output,
                    "parameter" => Causality::Parameter,
                    "structuralParameter" => Causality::StructuralParameter,
                    "calculatedParameter" => Causality::CalculatedParameter,
                    "independent" => Causality::Independent,
                    "local" => Causality::Local,
                    other => return Err(format!("variable {name}: causality \"{other}\"")),
                };
                let mut dimensions = vec![];
                for d in v.children().filter(|c| c.has_tag_name("Dimension")) {
                    let dim = match (d.attribute("start"), d.attribute("valueReference")) {
                        (Some(s), _) => Dimension::Start(
                            s.parse()
                                .map_err(|_| format!("variable {name}: Dimension start \"{s}\""))?,
                        ),
                        (None, Some(r)) => Dimension::Reference(r.parse().map_err(|_| {
                            format!("variable {name}: Dimension valueReference \"{r}\"")
                        })?),
                        (None, None) => {
                            return Err(format!(
                                "variable {name}: a <Dimension> with neither start nor \
                                 valueReference"
                            ))
                        }
                    };
                    dimensions.push(dim);
                }
                variables.push(Variable {
                    name: name.into(),
                    kind: v.tag_name().name().into(),
                    value_reference: vr,
                    causality,
                    dimensions,
                    start: v.attribute("start").map(str::to_string),
                });
            }
        }
        Ok(ModelDescription {
            model_name: root.attribute("modelName").unwrap_or("").into(),
            token,
            model_identifier,
            can_get_and_set_state: flag(cs, "canGetAndSetFMUState"),
            can_serialize_state: flag(cs, "canSerializeFMUState"),
            can_handle_variable_step: flag(cs, "canHandleVariableCommunicationStepSize"),
            fixed_step: cs
                .attribute("fixedInternalStepSize")
                .and_then(|s| s.parse().ok()),
            variables,
        })
    }

    pub fn variable(&self, name: &str) -> Option<&Variable> {
        self.variables.iter().find(|v| v.name == name)
    }

    /// The number of values of `v`: the product of its dimensions (a structural parameter's
    /// from its start value), 1 for a scalar.
    pub fn values(&self, v: &Variable) -> Result<u64, String> {
        v.dimensions.iter().try_fold(1u64, |n, d| {
            let len = match *d {
                Dimension::Start(s) => s,
                Dimension::Reference(r) => {
                    let p = self
                        .variables
                        .iter()
                        .find(|p| p.value_reference == r)
                        .ok_or_else(|| {
                            format!(
                                "variable {}: its Dimension refers to value reference {r}, \
                                 which no variable has",
                                v.name
                            )
                        })?;
                    p.start
                        .as_deref()
                        .and_then(|s| s.parse().ok())
                        .ok_or_else(|| {
                            format!(
                                "variable {}: its Dimension's structural parameter {} has no \
                             integer start",
                                v.name, p.name
                            )
                        })?
                }
            };
            n.checked_mul(len)
                .ok_or_else(|| format!("variable {}: its size overflows", v.name))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MD: &str = r#"<?xml version="1.0"?>
<fmiModelDescription fmiVersion="3.0" modelName="m" instantiationToken="{t}">
  <CoSimulation modelIdentifier="m_id" canGetAndSetFMUState="true"
      canSerializeFMUState="false" fixedInternalStepSize="0.01"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent"/>
    <UInt64 name="n" valueReference="1" causality="structuralParameter" variability="fixed" start="5"/>
    <Float64 name="x" valueReference="2" causality="input" start="0"><Dimension valueReference="1"/><Dimension start="3"/></Float64>
    <Float64 name="y" valueReference="3" causality="output"/>
  </ModelVariables>
</fmiModelDescription>"#;

    #[test]
    fn the_variables_sizes_and_flags_are_read() {
        let md = ModelDescription::parse(MD).unwrap();
        assert_eq!(md.model_identifier, "m_id");
        assert_eq!(md.token, "{t}");
        assert!(md.can_get_and_set_state && !md.can_serialize_state);
        assert_eq!(md.fixed_step, Some(0.01));
        let x = md.variable("x").unwrap();
        assert_eq!(x.causality, Causality::Input);
        assert_eq!(md.values(x).unwrap(), 15);
        assert_eq!(md.values(md.variable("y").unwrap()).unwrap(), 1);
        assert_eq!(md.variable("n").unwrap().kind, "UInt64");
    }

    #[test]
    fn fmi2_model_exchange_only_and_broken_files_are_refused_by_name() {
        let e = ModelDescription::parse(&MD.replace("fmiVersion=\"3.0\"", "fmiVersion=\"2.0\""))
            .unwrap_err();
        assert!(e.contains("fmiVersion = \"2.0\""), "{e}");
        let me = MD.replace("<CoSimulation", "<ModelExchange");
        let e = ModelDescription::parse(&me).unwrap_err();
        assert!(e.contains("for ModelExchange"), "{e}");
        assert!(ModelDescription::parse("<a")
            .unwrap_err()
            .contains("not XML"));
        let e =
            ModelDescription::parse(&MD.replace(" instantiationToken=\"{t}\"", "")).unwrap_err();
        assert!(e.contains("instantiationToken"), "{e}");
        let bad = MD.replace(
            "<Dimension valueReference=\"1\"/>",
            "<Dimension valueReference=\"9\"/>",
        );
        let md = ModelDescription::parse(&bad).unwrap();
        let e = md.values(md.variable("x").unwrap()).unwrap_err();
        assert!(e.contains("value reference 9"), "{e}");
    }
}
