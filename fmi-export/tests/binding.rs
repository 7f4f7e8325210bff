//! The layer's own FMI 2.0 types (src/binding.rs) agree with fmi-sys's bindgen of the
//! standard's headers: sizes, alignments, constants, and the logger's function type.

use fmi_export::binding as ours;
use fmi_sys::fmi2 as theirs;
use std::mem::{align_of, size_of};

#[test]
fn types_and_constants_match_the_headers() {
    assert_eq!(size_of::<ours::fmi2CallbackFunctions>(), size_of::<theirs::fmi2CallbackFunctions>());
    assert_eq!(align_of::<ours::fmi2CallbackFunctions>(), align_of::<theirs::fmi2CallbackFunctions>());
    assert_eq!(size_of::<ours::fmi2Status>(), size_of::<theirs::fmi2Status>());
    assert_eq!(size_of::<ours::fmi2Boolean>(), size_of::<theirs::fmi2Boolean>());
    assert_eq!(size_of::<ours::fmi2ValueReference>(), size_of::<theirs::fmi2ValueReference>());
    let statuses = [
        (ours::fmi2Status_fmi2OK, theirs::fmi2Status_fmi2OK),
        (ours::fmi2Status_fmi2Warning, theirs::fmi2Status_fmi2Warning),
        (ours::fmi2Status_fmi2Discard, theirs::fmi2Status_fmi2Discard),
        (ours::fmi2Status_fmi2Error, theirs::fmi2Status_fmi2Error),
        (ours::fmi2Status_fmi2Fatal, theirs::fmi2Status_fmi2Fatal),
        (ours::fmi2Status_fmi2Pending, theirs::fmi2Status_fmi2Pending),
        (ours::fmi2Type_fmi2ModelExchange, theirs::fmi2Type_fmi2ModelExchange),
        (ours::fmi2Type_fmi2CoSimulation, theirs::fmi2Type_fmi2CoSimulation),
        (ours::fmi2StatusKind_fmi2DoStepStatus, theirs::fmi2StatusKind_fmi2DoStepStatus),
        (ours::fmi2StatusKind_fmi2PendingStatus, theirs::fmi2StatusKind_fmi2PendingStatus),
        (ours::fmi2StatusKind_fmi2LastSuccessfulTime, theirs::fmi2StatusKind_fmi2LastSuccessfulTime),
        (ours::fmi2StatusKind_fmi2Terminated, theirs::fmi2StatusKind_fmi2Terminated),
    ];
    for (a, b) in statuses {
        assert_eq!(a, b);
    }
    assert_eq!((ours::fmi2True as u32, ours::fmi2False as u32), (theirs::fmi2True, theirs::fmi2False));
    // The same function-pointer types: fmi-sys's callbacks fit our struct unchanged.
    let logger: ours::fmi2CallbackLogger = Some(theirs::logger::callback_logger_handler);
    let theirs_logger: theirs::fmi2CallbackLogger = logger;
    assert!(theirs_logger.is_some());
}
