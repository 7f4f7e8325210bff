//! FMI 3.0 names for the FMI 2.0 function and status names in the core's messages. The core
//! words its messages once, with FMI 2.0 names; an FMI 3.0 instance's logger passes each text
//! through [`rename`] so that its master reads the names of the functions it called.

/// FMI 2.0 words whose FMI 3.0 counterpart is not the same word with `fmi3` in front.
const RENAMED: &[(&str, &str)] = &[
    ("fmi2SetupExperiment", "fmi3EnterInitializationMode"),
    ("fmi2Instantiate", "fmi3InstantiateCoSimulation or fmi3InstantiateModelExchange"),
    ("fmi2GetDerivatives", "fmi3GetContinuousStateDerivatives"),
    ("fmi2NewDiscreteStates", "fmi3UpdateDiscreteStates"),
    ("fmi2GetFMUstate", "fmi3GetFMUState"),
    ("fmi2SetFMUstate", "fmi3SetFMUState"),
    ("fmi2FreeFMUstate", "fmi3FreeFMUState"),
    ("fmi2SerializedFMUstateSize", "fmi3SerializedFMUStateSize"),
    ("fmi2SerializeFMUstate", "fmi3SerializeFMUState"),
    ("fmi2DeSerializeFMUstate", "fmi3DeserializeFMUState"),
    ("fmi2LastSuccessfulTime", "lastSuccessfulTime of fmi3DoStep"),
    ("fmi2Terminated", "terminateSimulation"),
    ("fmi2GetReal", "fmi3GetFloat64"),
    ("fmi2SetReal", "fmi3SetFloat64"),
    ("fmi2GetInteger", "fmi3GetInt32"),
    ("fmi2SetInteger", "fmi3SetInt32"),
    ("fmi2ModelExchange", "fmi3ModelExchange"),
    ("fmi2CoSimulation", "fmi3CoSimulation"),
];

/// `text` with every `fmi2` word (a run of letters and digits starting with `fmi2`) in its FMI
/// 3.0 form: from [`RENAMED`], else the same word with `fmi3` in front (fmi2OK, fmi2DoStep,
/// fmi2SetTime, ...). Text without `fmi2` is returned as it is, with no allocation of note.
pub fn rename(text: &str) -> std::borrow::Cow<'_, str> {
    if !text.contains("fmi2") {
        return std::borrow::Cow::Borrowed(text);
    }
    let mut out = String::with_capacity(text.len() + 16);
    let mut rest = text;
    while let Some(at) = rest.find("fmi2") {
        out.push_str(&rest[..at]);
        let word_len = rest[at..].find(|c: char| !c.is_ascii_alphanumeric()).unwrap_or(rest.len() - at);
        let word = &rest[at..at + word_len];
        match RENAMED.iter().find(|(old, _)| *old == word) {
            Some((_, new)) => out.push_str(new),
            None => {
                out.push_str("fmi3");
                out.push_str(&word[4..]);
            }
        }
        rest = &rest[at + word_len..];
    }
    out.push_str(rest);
    std::borrow::Cow::Owned(out)
}

#[cfg(test)]
mod tests {
    use super::rename;

    #[test]
    fn fmi2_words_become_their_fmi3_names() {
        assert_eq!(
            rename("fmi2Error: fmi2DoStep at t = 0 s: step to 2 s goes beyond the stopTime 1 s set in fmi2SetupExperiment"),
            "fmi3Error: fmi3DoStep at t = 0 s: step to 2 s goes beyond the stopTime 1 s set in fmi3EnterInitializationMode"
        );
        assert_eq!(
            rename("fmi2GetDerivatives: 3 derivatives passed"),
            "fmi3GetContinuousStateDerivatives: 3 derivatives passed"
        );
        assert_eq!(rename("no name here"), "no name here");
        assert_eq!(rename("(fmi2DeSerializeFMUstate)"), "(fmi3DeserializeFMUState)");
    }
}
