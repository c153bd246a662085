//! `modelDescription.xml` (FMI 2.0), written from an instance's variables so
//! that the description and the binary cannot disagree.

use crate::config::FmuKind;
use crate::ffi::LOG_CATEGORIES;
use crate::instance::Instance;
use crate::vars::{Causality, Start, Ty, UNITS};
use std::fmt::Write;

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// A number as XML (round trip: `{:?}` of f64 is the shortest exact form).
fn num(v: f64) -> String {
    format!("{v:?}")
}

/// The model description of the FMU that `inst` is an instance of:
/// `stop_time` and `step` for its `DefaultExperiment`.
pub fn model_description(
    inst: &Instance,
    model_name: &str,
    description: &str,
    stop_time: f64,
    step: f64,
) -> String {
    let c = &inst.config;
    let state = c.kind != FmuKind::Controller;
    let mut x = String::new();
    let w = &mut x;
    let _ = writeln!(w, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
    let _ = writeln!(
        w,
        r#"<fmiModelDescription fmiVersion="2.0" modelName="{}" guid="{}" description="{}" author="motodyn" version="{}" generationTool="motodyn {}" variableNamingConvention="flat" numberOfEventIndicators="0">"#,
        esc(model_name),
        esc(&c.guid),
        esc(description),
        esc(&c.version),
        esc(&c.version)
    );
    let _ = writeln!(
        w,
        r#"  <CoSimulation modelIdentifier="{}" needsExecutionTool="false" canHandleVariableCommunicationStepSize="true" canInterpolateInputs="false" maxOutputDerivativeOrder="0" canRunAsynchronuously="false" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="{state}" canSerializeFMUstate="{state}" providesDirectionalDerivative="false"/>"#,
        esc(&c.model_identifier)
    );
    let used: Vec<&str> = inst.vars.iter().filter_map(|v| v.unit).collect();
    let _ = writeln!(w, "  <UnitDefinitions>");
    for (name, [kg, m, s, rad]) in UNITS.iter().filter(|(n, _)| used.contains(n)) {
        let mut base = String::new();
        for (k, e) in [("kg", kg), ("m", m), ("s", s), ("rad", rad)] {
            if *e != 0 {
                let _ = write!(base, r#" {k}="{e}""#);
            }
        }
        let _ = writeln!(w, r#"    <Unit name="{name}"><BaseUnit{base}/></Unit>"#);
    }
    let _ = writeln!(w, "  </UnitDefinitions>");
    let _ = writeln!(w, "  <LogCategories>");
    for (n, d) in LOG_CATEGORIES {
        let _ = writeln!(w, r#"    <Category name="{n}" description="{}"/>"#, esc(d));
    }
    let _ = writeln!(w, "  </LogCategories>");
    let _ = writeln!(
        w,
        r#"  <DefaultExperiment startTime="0.0" stopTime="{}" stepSize="{}"/>"#,
        num(stop_time),
        num(step)
    );
    let _ = writeln!(w, "  <ModelVariables>");
    for (i, v) in inst.vars.iter().enumerate() {
        let variability = match (v.causality, v.ty) {
            (Causality::Parameter | Causality::CalculatedParameter, _) => "fixed",
            (_, Ty::Real) if c.kind == FmuKind::Controller && v.causality == Causality::Output => {
                "discrete"
            }
            (_, Ty::Real) => "continuous",
            _ => "discrete",
        };
        let initial = match v.causality {
            Causality::Parameter => r#" initial="exact""#,
            Causality::CalculatedParameter | Causality::Output => r#" initial="calculated""#,
            Causality::Input => "",
        };
        let _ = writeln!(w, r#"    <!-- index {} -->"#, i + 1);
        let _ = writeln!(
            w,
            r#"    <ScalarVariable name="{}" valueReference="{i}" description="{}" causality="{}" variability="{variability}"{initial}>"#,
            esc(&v.name),
            esc(&v.description),
            v.causality.xml()
        );
        let mut attrs = String::new();
        if let Some(u) = v.unit {
            let _ = write!(attrs, r#" unit="{u}""#);
        }
        if let Some((lo, hi)) = v.range {
            let _ = write!(attrs, r#" min="{}" max="{}""#, num(lo), num(hi));
        }
        match &v.start {
            Some(Start::Real(s)) => {
                let _ = write!(attrs, r#" start="{}""#, num(*s));
            }
            Some(Start::Integer(s)) => {
                let _ = write!(attrs, r#" start="{s}""#);
            }
            Some(Start::Boolean(s)) => {
                let _ = write!(attrs, r#" start="{s}""#);
            }
            Some(Start::String(s)) => {
                let _ = write!(attrs, r#" start="{}""#, esc(s));
            }
            None => {}
        }
        let _ = writeln!(w, "      <{}{attrs}/>", v.ty.xml());
        let _ = writeln!(w, "    </ScalarVariable>");
    }
    let _ = writeln!(w, "  </ModelVariables>");
    let inputs: Vec<String> = inst
        .vars
        .iter()
        .enumerate()
        .filter(|(_, v)| v.causality == Causality::Input)
        .map(|(i, _)| (i + 1).to_string())
        .collect();
    let _ = writeln!(w, "  <ModelStructure>");
    let _ = writeln!(w, "    <Outputs>");
    for (i, v) in inst.vars.iter().enumerate() {
        if v.causality == Causality::Output {
            let deps = if v.feedthrough {
                inputs.join(" ")
            } else {
                String::new()
            };
            let _ = writeln!(
                w,
                r#"      <Unknown index="{}" dependencies="{deps}"/>"#,
                i + 1
            );
        }
    }
    let _ = writeln!(w, "    </Outputs>");
    let _ = writeln!(w, "    <InitialUnknowns>");
    for (i, v) in inst.vars.iter().enumerate() {
        if matches!(
            v.causality,
            Causality::Output | Causality::CalculatedParameter
        ) {
            let _ = writeln!(w, r#"      <Unknown index="{}"/>"#, i + 1);
        }
    }
    let _ = writeln!(w, "    </InitialUnknowns>");
    let _ = writeln!(w, "  </ModelStructure>");
    let _ = writeln!(w, "</fmiModelDescription>");
    x
}
