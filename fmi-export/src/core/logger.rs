//! Logging through the master's callback (FMI 2.0's `fmi2CallbackLogger` or FMI 3.0's
//! `fmi3LogMessageCallback`), honouring `loggingOn` and the categories.

use super::status::{ERROR, OK, WARNING};
use super::Status;
use crate::binding::{fmi2CallbackLogger, fmi2ComponentEnvironment};
use crate::fmi3::binding::{fmi3InstanceEnvironment, fmi3LogMessageCallback};
use crate::variables::LOG_CATEGORIES;
use std::cell::Cell;
use std::ffi::CString;

/// A category given to `fmi2SetDebugLogging` that the FMU does not declare.
#[derive(Debug, thiserror::Error)]
#[error("unknown log category \"{name}\" (known: {known})", known = known_categories())]
pub struct UnknownCategory {
    pub name: String,
}

fn known_categories() -> String {
    LOG_CATEGORIES.iter().map(|d| d.name).collect::<Vec<_>>().join(", ")
}

/// Index of a category in [`LOG_CATEGORIES`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Category {
    Events = 0,
    StatusWarning = 1,
    StatusDiscard = 2,
    StatusError = 3,
    StatusFatal = 4,
    All = 5,
}

impl Category {
    fn name(self) -> &'static str {
        LOG_CATEGORIES[self as usize].name
    }
}

/// Where messages go: the callback of the FMI version the instance was created through.
enum Sink {
    /// FMI 2.0: variadic, with the instance name; the message is passed as the argument of "%s".
    Fmi2 { callback: fmi2CallbackLogger, environment: fmi2ComponentEnvironment },
    /// FMI 3.0: no varargs, no instance name; the core's FMI 2.0 function and status names in
    /// the text are renamed to FMI 3.0's ([`crate::fmi3::names::rename`]).
    Fmi3 { callback: fmi3LogMessageCallback, environment: fmi3InstanceEnvironment },
}

/// The master's logger and what it wants to hear.
pub struct Logger {
    sink: Sink,
    instance_name: CString,
    enabled: [bool; 6],
    /// Categories the master switched off by name (fmi2SetDebugLogging with that category):
    /// only those silence [`Logger::alert`], which `loggingOn = false` alone does not.
    silenced: [bool; 6],
    /// A warning was raised during the current FMI call: the call returns fmi2Warning (see
    /// [`Logger::warning`]), whether or not logStatusWarning reaches the master.
    warned: Cell<bool>,
}

// The callback and environment pointer belong to the master, which guarantees they stay valid
// for the lifetime of the instance.
unsafe impl Send for Logger {}

impl Logger {
    /// Errors and fatal errors are always reported (unless the master switches those categories
    /// off explicitly); the rest only with `loggingOn`.
    pub fn new(
        callback: fmi2CallbackLogger,
        environment: fmi2ComponentEnvironment,
        instance_name: &str,
        logging_on: bool,
    ) -> Logger {
        Self::with_sink(Sink::Fmi2 { callback, environment }, instance_name, logging_on)
    }

    /// The logger of an FMI 3.0 instance (`fmi3Instantiate*`'s `logMessage`).
    pub fn new_fmi3(
        callback: fmi3LogMessageCallback,
        environment: fmi3InstanceEnvironment,
        instance_name: &str,
        logging_on: bool,
    ) -> Logger {
        Self::with_sink(Sink::Fmi3 { callback, environment }, instance_name, logging_on)
    }

    fn with_sink(sink: Sink, instance_name: &str, logging_on: bool) -> Logger {
        let mut enabled = [logging_on; 6];
        enabled[Category::StatusError as usize] = true;
        enabled[Category::StatusFatal as usize] = true;
        Logger { sink, instance_name: c_string(instance_name), enabled, silenced: [false; 6], warned: Cell::new(false) }
    }

    /// `fmi2SetDebugLogging`: with no categories, applies to all of them.
    pub fn set_debug_logging(&mut self, logging_on: bool, categories: &[String]) -> Result<(), UnknownCategory> {
        if categories.is_empty() {
            // Same meaning as loggingOn at instantiation: switching "everything" off keeps
            // errors and fatal errors (name those categories to silence them).
            self.enabled = [logging_on; 6];
            self.enabled[Category::StatusError as usize] = true;
            self.enabled[Category::StatusFatal as usize] = true;
            self.silenced = [false; 6];
            return Ok(());
        }
        let mut indices = Vec::with_capacity(categories.len());
        for c in categories {
            match LOG_CATEGORIES.iter().position(|d| d.name == c.as_str()) {
                Some(i) => indices.push(i),
                None => return Err(UnknownCategory { name: c.clone() }),
            }
        }
        for i in indices {
            self.enabled[i] = logging_on;
            self.silenced[i] = !logging_on;
        }
        Ok(())
    }

    pub fn is_enabled(&self, category: Category) -> bool {
        self.enabled[category as usize] || (category != Category::All && self.enabled[Category::All as usize])
    }

    /// Send `message` in `category` with `status`, if that category is on.
    pub fn log(&self, status: Status, category: Category, message: &str) {
        if !self.is_enabled(category) {
            return;
        }
        self.send(status, category.name(), message);
    }

    fn send(&self, status: Status, category: &str, message: &str) {
        match self.sink {
            Sink::Fmi2 { callback: Some(cb), environment } => {
                let category = c_string(category);
                let message = c_string(message);
                // The message is passed as an argument of "%s" so that a '%' in it is not a format.
                unsafe {
                    cb(
                        environment,
                        self.instance_name.as_ptr(),
                        status,
                        category.as_ptr(),
                        c"%s".as_ptr(),
                        message.as_ptr(),
                    );
                }
            }
            Sink::Fmi3 { callback: Some(cb), environment } => {
                let category = c_string(category);
                let message = c_string(&crate::fmi3::names::rename(message));
                unsafe { cb(environment, status, category.as_ptr(), message.as_ptr()) }
            }
            _ => {}
        }
    }

    pub fn error(&self, message: &str) {
        self.log(ERROR, Category::StatusError, message);
    }
    /// Something is not quite right but the computation goes on: logged under
    /// logStatusWarning, and the FMI call in progress returns fmi2Warning (the category's
    /// meaning: "calls that returned fmi2Warning"). Expected behaviour of the model (a force
    /// limit reached, a contact event) is not a warning: log it with [`Logger::event`].
    pub fn warning(&self, message: &str) {
        self.warned.set(true);
        self.log(WARNING, Category::StatusWarning, message);
    }
    /// An event inside the model that the user should notice but that the model has handled
    /// as specified (a hardware fault answered by the safe state): category logEvents, sent
    /// with status fmi2Warning so that masters show it prominently; the call returns fmi2OK,
    /// as its result is what the model promises.
    pub fn notice(&self, message: &str) {
        self.log(WARNING, Category::Events, message);
    }
    /// A safety transition the user must hear of even with logging off (a hardware fault put
    /// the model in its safe state, or it left it): FMI 2.0 lets an FMU call the logger for
    /// warnings whatever `loggingOn` says, so this is sent with status fmi2Warning in category
    /// logEvents unless the master switched logEvents off by name. The call still returns
    /// fmi2OK: the model handled the transition as specified.
    pub fn alert(&self, message: &str) {
        if self.silenced[Category::Events as usize] {
            return;
        }
        self.send(WARNING, Category::Events.name(), message);
    }
    /// Start of an FMI call: no warning yet.
    pub(crate) fn begin_call(&self) {
        self.warned.set(false);
    }
    /// Whether [`Logger::warning`] was called since [`Logger::begin_call`].
    pub(crate) fn warned(&self) -> bool {
        self.warned.get()
    }
    /// Whether event messages reach the master: check before formatting one on a hot path.
    pub fn events_enabled(&self) -> bool {
        self.is_enabled(Category::Events)
    }
    pub fn event(&self, message: &str) {
        self.log(OK, Category::Events, message);
    }
    pub fn call(&self, message: &str) {
        self.log(OK, Category::All, message);
    }
}

/// C string from Rust text; an interior NUL is shown as U+FFFD rather than cutting the text.
pub fn c_string(s: &str) -> CString {
    CString::new(s.replace('\0', "\u{FFFD}")).expect("NUL bytes were replaced")
}
