//! The two kinds of failure the README promises apart: a usage error (an argument that cannot be
//! right; exit status 2, as clap's own) and a runtime failure (1), and the one line that reports
//! either.

use std::fmt;

/// A command-line argument that cannot be right: an unknown name, a malformed value. The
/// content of a file the user names is data, its errors are runtime failures.
#[derive(Debug)]
pub struct Usage(pub String);

impl fmt::Display for Usage {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for Usage {}

/// A usage error with this message.
pub fn usage(message: impl Into<String>) -> anyhow::Error {
    anyhow::Error::new(Usage(message.into()))
}

/// 2 for a usage error anywhere in the chain, else 1.
pub fn exit_status(e: &anyhow::Error) -> u8 {
    if e.chain().any(|c| c.is::<Usage>()) {
        2
    } else {
        1
    }
}

/// The chain as one line, "context: cause: ...", each cause once: errors that already print
/// their source ("cannot read F: No such file ...") would otherwise repeat it.
pub fn message(e: &anyhow::Error) -> String {
    let mut text = String::new();
    for cause in e.chain() {
        let part = cause.to_string();
        if text.contains(&part) {
            continue;
        }
        if !text.is_empty() {
            text.push_str(": ");
        }
        text.push_str(&part);
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;
    use anyhow::Context;

    #[test]
    fn a_usage_error_keeps_its_status_under_context() {
        let e = Err::<(), _>(usage("--listen x: not udp://IP:PORT")).context("ipc rig").unwrap_err();
        assert_eq!(exit_status(&e), 2);
        assert_eq!(exit_status(&anyhow::anyhow!("cannot listen")), 1);
    }

    #[test]
    fn a_cause_already_in_the_message_is_not_repeated() {
        #[derive(Debug)]
        struct Read(std::io::Error);
        impl fmt::Display for Read {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                write!(f, "cannot read /nope: {}", self.0)
            }
        }
        impl std::error::Error for Read {
            fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
                Some(&self.0)
            }
        }
        let io = std::io::Error::from(std::io::ErrorKind::NotFound);
        let e = anyhow::Error::new(Read(io)).context("extra binaries");
        let text = message(&e);
        assert_eq!(text.matches("not found").count(), 1, "{text}");
        assert!(text.starts_with("extra binaries: cannot read /nope"), "{text}");
    }
}
